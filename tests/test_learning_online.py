"""Online learners against the lifted reference, and finding F1 / answer R1 on the joint-1 loop."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import ortho_group

from ilccf_cli.errors import InputError
from ilccf_cli.learning import (
    DiscreteLoop,
    StateSpaceLearner,
    TruncatedLearner,
    lifted_gains,
    surrogate_loop,
    zoh_loop,
)

from .loops import KD, KP, LOOPS, TS

Learner = TruncatedLearner | StateSpaceLearner


def random_jacobians(rng: np.random.Generator, T: int, p: int, m: int) -> np.ndarray:
    """(T, p, m) Jacobians U diag(s) Vᵀ with singular values in [0.5, 2] (condition <= 4)."""
    Js = np.empty((T, p, m))
    for k in range(T):
        U = ortho_group.rvs(p, random_state=rng)
        V = ortho_group.rvs(m, random_state=rng)[:p]
        Js[k] = U @ np.diag(rng.uniform(0.5, 2.0, p)) @ V
    return Js


def run(learner: Learner, eps: np.ndarray, Js: np.ndarray, thetas: np.ndarray) -> np.ndarray:
    """One execution: Δr(0 … T−1) stacked, (T, m), from ε(1 … T), J(1 … T), Θ(1 … T)."""
    learner.reset()
    return np.array([learner.step(eps[k], Js[k], thetas[k]) for k in range(eps.shape[0])])


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def schedule(seed: int, T: int, p: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    Js = random_jacobians(rng, T, p, KP.size)
    thetas = rng.uniform(0.1, 0.9, (T, p))
    eps = rng.standard_normal((T, p)) * 1e-4
    return eps, Js, thetas


@pytest.mark.parametrize("n_e", [1, 2, 7, 30])
@pytest.mark.parametrize("p", [5, 6])
@pytest.mark.parametrize("name", list(LOOPS))
def test_truncated_learner_online_equals_truncated_lifted_gain(name: str, p: int, n_e: int) -> None:
    loop = LOOPS[name]()
    T = 24
    eps, Js, thetas = schedule(20 + p, T, p)
    dr = run(TruncatedLearner(loop, n_e, p), eps, Js, thetas)
    assert dr.shape == (T, KP.size)
    L_ne = lifted_gains(loop, Js, thetas, n_e=n_e)
    assert rel_err(dr.ravel(), L_ne @ eps.ravel()) <= 1e-10


@pytest.mark.parametrize("p", [5, 6])
@pytest.mark.parametrize("name", list(LOOPS))
def test_state_space_learner_online_equals_full_lifted_gain(name: str, p: int) -> None:
    loop = LOOPS[name]()
    T = 24
    eps, Js, thetas = schedule(30 + p, T, p)
    dr = run(StateSpaceLearner(loop, p), eps, Js, thetas)
    assert rel_err(dr.ravel(), lifted_gains(loop, Js, thetas) @ eps.ravel()) <= 1e-10


@pytest.mark.parametrize("n_e", [40, 41, 100])
@pytest.mark.parametrize("p", [5, 6])
def test_truncated_learner_with_window_at_least_t_equals_state_space_learner(
    p: int, n_e: int
) -> None:
    loop = zoh_loop(KP, KD, TS)
    T = 40
    eps, Js, thetas = schedule(40 + p, T, p)
    a = run(TruncatedLearner(loop, n_e, p), eps, Js, thetas)
    b = run(StateSpaceLearner(loop, p), eps, Js, thetas)
    assert rel_err(a, b) <= 1e-10


def test_reset_starts_a_new_execution() -> None:
    loop = surrogate_loop(zoh_loop(KP, KD, TS))
    eps, Js, thetas = schedule(5, 15, 6)
    for learner in (TruncatedLearner(loop, 5, 6), StateSpaceLearner(loop, 6)):
        first = run(learner, eps, Js, thetas)
        assert learner.samples == 15
        np.testing.assert_array_equal(run(learner, eps, Js, thetas), first)


def test_step_rejects_wrong_shapes() -> None:
    loop = zoh_loop(KP, KD, TS)
    for learner in (TruncatedLearner(loop, 30, 5), StateSpaceLearner(loop, 5)):
        with pytest.raises(InputError, match=r"sample 1: expected eps \(5,\), J \(5, 6\), theta"):
            learner.step(np.zeros(6), np.zeros((6, 6)), np.zeros(6))


def test_step_rejects_rank_deficient_jacobian_naming_the_sample() -> None:
    loop = zoh_loop(KP, KD, TS)
    J = np.hstack([np.eye(5), np.zeros((5, 1))])
    for learner in (TruncatedLearner(loop, 30, 5), StateSpaceLearner(loop, 5)):
        learner.step(np.ones(5), J, np.full(5, 0.5))
        J_bad = J.copy()
        J_bad[4] = J_bad[3]
        with pytest.raises(InputError, match="sample 2: H = J C B loses row rank"):
            learner.step(np.ones(5), J_bad, np.full(5, 0.5))


def test_learners_reject_bad_construction() -> None:
    loop = zoh_loop(KP, KD, TS)
    with pytest.raises(InputError, match="n_components must be in 1..6"):
        TruncatedLearner(loop, 30, 7)
    with pytest.raises(InputError, match="n_e must be an integer >= 1"):
        TruncatedLearner(loop, 0, 6)
    with pytest.raises(InputError, match="loop must be a DiscreteLoop"):
        StateSpaceLearner(np.eye(2), 1)  # type: ignore[arg-type]


def test_surrogate_exact_inverse_impulse_response_is_fir() -> None:
    # column ε(1) of the untruncated L on the joint-1 surrogate: l(k, 1) = 0 for k >= 3
    loop = surrogate_loop(zoh_loop(KP[:1], KD[:1], TS))
    T = 40
    eps = np.zeros((T, 1))
    eps[0] = 1.0
    g = run(StateSpaceLearner(loop, 1), eps, np.ones((T, 1, 1)), np.full((T, 1), 0.25))[:, 0]
    assert abs(g[1]) > 0.5 * abs(g[0]) and abs(g[2]) > 0.5 * abs(g[0])
    np.testing.assert_allclose(g[3:] / g[0], 0.0, rtol=0, atol=1e-12)


# --- F1 and R1 on the joint-1 loop alone (m = 1, Kp = 185, Kd = 1, J = 1, θ = 0.25) ------------

T_F1 = 1792  # the paper's period, 1.792 s at 1 ms


def joint1_reference() -> np.ndarray:
    """q_d(0 … T), (T + 1,) rad: rest to rest, out by 0.009 rad and back, quintic time law."""
    s = np.arange(T_F1 + 1) / T_F1
    sigma = 10 * s**3 - 15 * s**4 + 6 * s**5
    return 0.0045 * (1.0 - np.cos(2 * np.pi * sigma))


def simulate(loop: DiscreteLoop, r: np.ndarray) -> np.ndarray:
    """y(1 … T) = P r from x(0) = 0, (T, m)."""
    x = np.zeros(loop.n_states)
    y = np.empty((r.shape[0], loop.n_joints))
    for k in range(r.shape[0]):
        x = loop.A @ x + loop.B @ r[k]
        y[k] = loop.C @ x
    return y


def iterate(plant: DiscreteLoop, learner: Learner, iterations: int) -> tuple[list[float], list]:
    """RMS error per iteration and the updates: e_{j+1} = e_j + P Δr_j, Δr_j from the learner."""
    qd = joint1_reference()
    e = simulate(plant, qd[:-1, None]) - qd[1:, None]  # r_0 = q_d, ε = y − y_d
    Js = np.ones((T_F1, 1, 1))
    thetas = np.full((T_F1, 1), 0.25)
    rms = [float(np.sqrt(np.mean(e**2)))]
    updates = []
    for _ in range(iterations):
        dr = run(learner, e, Js, thetas)
        updates.append(dr)
        e = e + simulate(plant, dr)
        rms.append(float(np.sqrt(np.mean(e**2))))
    return rms, updates


@pytest.mark.slow
def test_f1_paper_design_with_truncation_diverges_on_joint1_loop() -> None:
    # SPEC F1 (prototype: 7.2e-4 → 14 → 6e5); measured here: 7.33e-4 → 27.5 → 1.09e6
    zoh = zoh_loop(KP[:1], KD[:1], TS)
    rms, _ = iterate(zoh, TruncatedLearner(zoh, 30, 1), 2)
    assert 1e-4 < rms[0] < 1e-3
    assert rms[1] > 10 * rms[0] and rms[2] > 10 * rms[1]
    assert rms[2] > 1e4 * rms[0]
    # the truncation is the culprit: untruncated, the exact model learns by ρ per iteration
    rms_full, _ = iterate(zoh, StateSpaceLearner(zoh, 1), 2)
    np.testing.assert_allclose(np.array(rms_full[1:]) / rms_full[:-1], 0.25, rtol=1e-3)


@pytest.mark.slow
def test_r1_surrogate_design_truncation_is_exact_and_converges_on_zoh_plant() -> None:
    zoh = zoh_loop(KP[:1], KD[:1], TS)
    sur = surrogate_loop(zoh)
    rms, updates = iterate(zoh, TruncatedLearner(sur, 30, 1), 2)
    rms_full, updates_full = iterate(zoh, StateSpaceLearner(sur, 1), 2)
    for a, b in zip(updates, updates_full, strict=True):
        assert rel_err(a, b) <= 1e-10
    # each frequency is learnt by |1 − (1 − ρ) cos(ω/2) e^{−iω/2}| ≈ ρ at low frequency
    assert rms[1] < 0.3 * rms[0] and rms[2] < 0.3 * rms[1]
    np.testing.assert_allclose(rms, rms_full, rtol=1e-9)


def reference_truncated(
    loop: DiscreteLoop, n_e: int, p: int, eps: np.ndarray, Js: np.ndarray, thetas: np.ndarray
) -> np.ndarray:
    """The truncated learner as it was written before issue 13: fresh arrays and ``@``."""
    from scipy.linalg import lapack

    A, B, CA, CB = loop.A, loop.B, loop.C @ loop.A, loop.C @ loop.B
    w = n_e - 1
    V = np.zeros((loop.n_states, w))
    head = 0
    rows = []
    for e, Jk, th in zip(eps, Js, thetas, strict=True):
        rhs = np.zeros((p, w + 1))
        rhs[:, :w] = Jk @ (CA @ V)
        rhs[:, w] = (th - 1.0) * e
        H = Jk @ CB
        if p == H.shape[1]:
            _, _, W, _ = lapack.dgesv(H, rhs)
        else:
            qr, tau, _, _ = lapack.dgeqrf(H.T)
            y, _ = lapack.dtrtrs(qr[:p], rhs, lower=0, trans=1)
            Q, _, _ = lapack.dorgqr(qr, tau)
            W = Q @ y
        rows.append(W[:, w] - W[:, :w].sum(axis=1))
        if w:
            V[:] = A @ V - B @ W[:, :w]
            V[:, head] = B @ W[:, w]
            head = (head + 1) % w
            np.copyto(V, 0.0, where=np.abs(V) < 1e-250)
    return np.array(rows)


@pytest.mark.parametrize("n_e", [1, 2, 30, 60])
@pytest.mark.parametrize("p", [5, 6])
@pytest.mark.parametrize("name", list(LOOPS))
def test_truncated_learner_fast_path_equals_the_plain_reference_bit_for_bit(
    name: str, p: int, n_e: int
) -> None:
    # The work arrays, out= products, ndarray.dot and the in-place LU of the per-sample path
    # must not change a bit of Δr (issue 13, target 5), flushed subnormals included.
    loop = LOOPS[name]()
    eps, Js, thetas = schedule(40 + p, 90, p)
    eps[50:] *= 1e-200  # small states reach the flush threshold
    fast = run(TruncatedLearner(loop, n_e, p), eps, Js, thetas)
    assert np.array_equal(fast, reference_truncated(loop, n_e, p, eps, Js, thetas))


@pytest.mark.slow
@pytest.mark.parametrize("n_e", [1, 2, 30])
@pytest.mark.parametrize("p", [5, 6])
@pytest.mark.parametrize("name", list(LOOPS))
def test_rows_of_an_execution_are_the_steps_bit_for_bit(name: str, p: int, n_e: int) -> None:
    """``rows`` (one call per execution, the fast path for a square H) = ``step`` per sample."""
    loop = LOOPS[name]()
    T = 80
    for learner in (TruncatedLearner(loop, n_e, p), StateSpaceLearner(loop, p)):
        for seed in (1, 2):  # twice: rows resets the learner (no state from the last execution)
            eps, Js, thetas = schedule(seed + p, T, p)
            eps[5:9] *= 1e-260  # states that decay past the flush threshold
            expected = run(learner, eps, Js, thetas)
            got = learner.rows(eps, Js, thetas)
            assert got.dtype == expected.dtype and got.shape == expected.shape
            assert np.array_equal(got, expected)
            assert learner.samples == T


@pytest.mark.parametrize("p", [5, 6])
def test_rows_name_the_first_sample_whose_h_loses_rank(p: int) -> None:
    loop = zoh_loop(KP, KD, TS)
    eps, Js, thetas = schedule(7, 12, p)
    for bad in (0, 4, 11):
        J_bad = Js.copy()
        J_bad[bad, p - 1] = J_bad[bad, p - 2]
        J_bad[bad + 1 :, p - 1] = 0.0  # later samples lose rank too: the first one is named
        for learner in (TruncatedLearner(loop, 30, p), StateSpaceLearner(loop, p)):
            with pytest.raises(InputError, match=f"sample {bad + 1}: H = J C B loses row rank"):
                learner.rows(eps, J_bad, thetas)
    with pytest.raises(InputError, match=r"expected eps \(T, 6\), J \(T, 6, 6\)"):
        TruncatedLearner(loop, 30, 6).rows(eps[:, :5], Js, thetas)
