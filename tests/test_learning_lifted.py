"""Lifted learning matrices: P, the gains (36)-(37), Q = blockdiag(Θ), the F1 gain decay."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import block_diag
from scipy.stats import ortho_group

from ilccf_cli.errors import InputError
from ilccf_cli.learning import (
    DiscreteLoop,
    error_transition,
    lifted_gains,
    lifted_markov,
    right_inverse,
    surrogate_loop,
    zoh_loop,
)

from .loops import KD, KP, LOOPS, TS


def random_jacobians(rng: np.random.Generator, T: int, p: int, m: int) -> np.ndarray:
    """(T, p, m) Jacobians U diag(s) Vᵀ with singular values in [0.5, 2] (condition <= 4)."""
    Js = np.empty((T, p, m))
    for k in range(T):
        U = ortho_group.rvs(p, random_state=rng) if p > 1 else np.ones((1, 1))
        V = ortho_group.rvs(m, random_state=rng)[:p]
        Js[k] = U @ np.diag(rng.uniform(0.5, 2.0, p)) @ V
    return Js


def test_lifted_markov_equals_state_recursion_from_rest() -> None:
    rng = np.random.default_rng(0)
    loop = zoh_loop(KP, KD, TS)
    T, m = 20, KP.size
    r = rng.standard_normal((T, m))
    x = np.zeros(loop.n_states)
    y = np.empty((T, m))  # y[k] = y(k + 1)
    for k in range(T):
        x = loop.A @ x + loop.B @ r[k]
        y[k] = loop.C @ x
    P = lifted_markov(loop, T)
    assert P.shape == (T * m, T * m)
    np.testing.assert_allclose(P @ r.ravel(), y.ravel(), rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(np.triu(P, m), 0.0)  # causal: zero above the block diagonal


@pytest.mark.parametrize("p", [5, 6])
@pytest.mark.parametrize("name", list(LOOPS))
def test_error_transition_of_full_gain_is_blockdiag_theta(name: str, p: int) -> None:
    rng = np.random.default_rng(10 + p)
    loop = LOOPS[name]()
    # T = 16: with p = 5 and random J the full ZOH gain grows fast with T (to ~6e6 here), and the
    # identity holds to eps·|Γ||P||L|; with p = 6 it holds to ~1e-12 at T = 40
    T, m = 16, KP.size
    Js = random_jacobians(rng, T, p, m)
    thetas = rng.uniform(0.1, 0.9, (T, p))
    L = lifted_gains(loop, Js, thetas)
    assert L.shape == (T * m, T * p)
    Q = error_transition(loop, Js, thetas, L)
    np.testing.assert_allclose(Q, np.diag(thetas.ravel()), rtol=0, atol=1e-9)


def test_lifted_gains_are_block_lower_triangular_with_diagonal_block_36() -> None:
    rng = np.random.default_rng(2)
    loop = zoh_loop(KP, KD, TS)
    T, p, m = 10, 5, KP.size
    Js = random_jacobians(rng, T, p, m)
    thetas = rng.uniform(0.1, 0.9, (T, p))
    L = lifted_gains(loop, Js, thetas)
    CB = loop.markov(0)
    for k in range(T):
        diag_block = L[k * m : (k + 1) * m, k * p : (k + 1) * p]  # l(k, k+1)
        expected = right_inverse(Js[k] @ CB) @ (np.diag(thetas[k]) - np.eye(p))
        np.testing.assert_allclose(diag_block, expected, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(L[k * m : (k + 1) * m, (k + 1) * p :], 0.0)


@pytest.mark.parametrize("n_e", [1, 3, 7])
def test_truncated_gains_keep_exact_blocks_inside_window_and_zero_outside(n_e: int) -> None:
    rng = np.random.default_rng(3)
    loop = zoh_loop(KP, KD, TS)
    T, p, m = 12, 6, KP.size
    Js = random_jacobians(rng, T, p, m)
    thetas = rng.uniform(0.1, 0.9, (T, p))
    L = lifted_gains(loop, Js, thetas)
    L_ne = lifted_gains(loop, Js, thetas, n_e=n_e)
    for k in range(T):
        for i in range(1, T + 1):
            blk = (slice(k * m, (k + 1) * m), slice((i - 1) * p, i * p))
            if i <= k + 1 and k + 1 - i < n_e:
                np.testing.assert_array_equal(L_ne[blk], L[blk])
            else:
                np.testing.assert_array_equal(L_ne[blk], 0.0)


@pytest.mark.slow
def test_zoh_exact_inverse_gain_29_samples_later_is_3_96_times_the_first() -> None:
    # SPEC F1 on the joint-1 loop alone (m = 1, J = 1, θ = 0.25). The ratio computed is
    # |l(29, 1)| / |l(0, 1)|: the gain that maps the error ε(1) into the command r(29), 29 samples
    # after the first command r(0) it reaches, over the first one l(0, 1) = (θ − 1)/(C B). It is
    # the last block a window N_e = 30 keeps (k + 1 − i = 29). Measured: 3.9607.
    loop = zoh_loop(KP[:1], KD[:1], TS)
    T = 40
    L = lifted_gains(loop, np.ones((T, 1, 1)), np.full((T, 1), 0.25))
    ratio = abs(L[29, 0]) / abs(L[0, 0])
    assert abs(ratio - 3.96) < 0.03 * 3.96
    # ... and it hardly decays: the exact inverse has a pole at the sampling zero −0.99967
    assert abs(L[39, 0]) / abs(L[29, 0]) > 0.99


def test_surrogate_exact_inverse_is_fir_in_the_reference_gains() -> None:
    # R1: with the zero at the origin the gains l(k, i) vanish beyond k + 1 − i = 2. The plain
    # formula (37) cancels sums of Markov parameters up to ~150 C B (2/(ωn Ts) on joint 1), so its
    # zeros are zero only to ~1e-12 of l(0, 1); the state recursion of the online learners gives
    # 1e-16 (test_learning_online.py::test_surrogate_exact_inverse_impulse_response_is_fir).
    loop = surrogate_loop(zoh_loop(KP[:1], KD[:1], TS))
    T = 40
    L = lifted_gains(loop, np.ones((T, 1, 1)), np.full((T, 1), 0.25))
    first = abs(L[0, 0])
    assert abs(L[1, 0]) > 0.5 * first and abs(L[2, 0]) > 0.5 * first
    np.testing.assert_allclose(L[3:, 0] / first, 0.0, rtol=0, atol=1e-11)


def test_right_inverse_is_a_right_inverse_of_a_wide_matrix() -> None:
    rng = np.random.default_rng(4)
    H = rng.standard_normal((5, 6))
    Hp = right_inverse(H)
    assert Hp.shape == (6, 5)
    np.testing.assert_allclose(H @ Hp, np.eye(5), atol=1e-12)
    np.testing.assert_allclose(Hp, np.linalg.pinv(H), atol=1e-12)


def test_right_inverse_of_rank_deficient_matrix_raises_input_error() -> None:
    rng = np.random.default_rng(5)
    H = rng.standard_normal((5, 6))
    H[4] = H[0] + 2 * H[1]
    with pytest.raises(InputError, match=r"H \(5×6\) loses row rank: smallest singular value"):
        right_inverse(H)
    with pytest.raises(InputError, match="no more rows than columns"):
        right_inverse(rng.standard_normal((6, 5)))


def test_lifted_gains_with_rank_deficient_jacobian_raises_input_error() -> None:
    loop = zoh_loop(KP, KD, TS)
    Js = np.zeros((4, 5, 6))
    Js[:, :, :5] = np.eye(5)
    Js[2, 4] = 0.0
    with pytest.raises(InputError, match="loses row rank"):
        lifted_gains(loop, Js, np.full((4, 5), 0.5))


def test_lifted_functions_reject_bad_shapes() -> None:
    loop = zoh_loop(KP, KD, TS)
    with pytest.raises(InputError, match=r"Js must have shape \(T, p, 6\)"):
        lifted_gains(loop, np.ones((4, 5, 5)), np.ones((4, 5)))
    with pytest.raises(
        InputError, match=r"thetas must have shape \(T, p\) = \(4, 5\), found \(4, 6\)"
    ):
        lifted_gains(loop, np.ones((4, 5, 6)), np.ones((4, 6)))
    with pytest.raises(InputError, match="n_e must be None or an integer >= 1"):
        lifted_gains(loop, np.ones((4, 1, 6)), np.ones((4, 1)), n_e=0)
    with pytest.raises(InputError, match="execution length T must be an integer >= 1"):
        lifted_markov(loop, 0)
    with pytest.raises(InputError, match=r"L must have shape \(T m, T p\) = \(24, 20\)"):
        error_transition(loop, np.ones((4, 5, 6)), np.ones((4, 5)), np.ones((20, 24)))


def test_error_transition_of_truncated_zoh_gain_is_not_blockdiag_theta() -> None:
    # the identity needs the whole of L: with N_e = 3 on the ZOH loop it fails visibly
    loop: DiscreteLoop = zoh_loop(KP[:1], KD[:1], TS)
    T = 20
    Js = np.ones((T, 1, 1))
    thetas = np.full((T, 1), 0.25)
    Q = error_transition(loop, Js, thetas, lifted_gains(loop, Js, thetas, n_e=3))
    assert np.abs(Q - block_diag(*[np.diag(t) for t in thetas])).max() > 0.1
