"""Joint-space ILC and norm-optimal ILC (issue 17): the lifted numerics on small T."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError
from scipy.linalg import toeplitz
from scipy.signal import lfilter

from ilccf_cli.config._models import JointILCDesign, NormOptimalDesign
from ilccf_cli.learning import (
    JointILC,
    joint_ilc_factor,
    joint_transfer,
    lifted_output_map,
    loop_with_filter,
    norm_optimal_dense,
    norm_optimal_iteration_matrix,
    norm_optimal_spectrum,
    norm_optimal_update,
    sampled_data_loop,
    surrogate_loop,
)
from ilccf_cli.plant._measurement import butterworth

KP = np.array([185.0, 210.0, 160.0, 420.0, 14500.0, 290000.0])
KD = np.array([1.0, 2.0, 1.5, 0.7, 55.0, 250.0])
TS = 1e-3


def _simulate(A, B, C, r):
    x = np.zeros(A.shape[0])
    y = np.empty((len(r), C.shape[0]))
    for k, rk in enumerate(r):
        x = A @ x + B @ rk
        y[k] = C @ x
    return y


def test_filtered_loop_is_the_loop_followed_by_the_filter():
    loop = sampled_data_loop(KP, KD, TS)
    b, a = butterworth(50.0, 2, 1000.0)
    aug = loop_with_filter(loop, b, a)
    r = np.random.default_rng(0).standard_normal((60, 6))
    y = _simulate(loop.A, loop.B, loop.C, r)
    y_f = lfilter(b, a, np.vstack([np.zeros(6), y]), axis=0)[1:]  # y(0) = 0, at rest
    np.testing.assert_allclose(_simulate(aug.A, aug.B, aug.C, r), y_f, atol=1e-12)


@pytest.mark.parametrize("w_delta", [1e-6, 1e-2, 1.0])  # 0: the exact inverse, below
@pytest.mark.parametrize("varying", [False, True])
def test_riccati_solve_equals_the_dense_lifted_norm_optimal_update(w_delta, varying):
    rng = np.random.default_rng(1)
    b, a = butterworth(50.0, 2, 1000.0)
    loop = loop_with_filter(sampled_data_loop(KP, KD, TS), b, a)
    T, m = 30, 6
    if varying:  # contour output: D(k) = J(k) C with a J that changes along the path
        J = np.eye(6) + 0.3 * rng.standard_normal((T, 6, 6))
        D = J @ loop.C
        w_e = np.array([1.0 / 0.04**2, 1.0, 1.0, 2.0, 1.0, 0.5])
    else:
        D = np.broadcast_to(loop.C, (T, 6, loop.n_states))
        w_e = np.ones(6)
    e = 1e-3 * rng.standard_normal((T, m))
    fast = norm_optimal_update(loop.A, loop.B, D, e, w_e, w_delta)
    dense = norm_optimal_dense(lifted_output_map(loop.A, loop.B, D), e, w_e, w_delta)
    np.testing.assert_allclose(fast, dense, rtol=1e-6, atol=1e-9 * np.abs(dense).max())


def test_norm_optimal_without_weight_on_the_change_is_the_exact_inverse():
    loop = sampled_data_loop(KP, KD, TS)
    T = 40
    D = np.broadcast_to(loop.C, (T, 6, loop.n_states))
    e = np.random.default_rng(2).standard_normal((T, 6)) * 1e-3
    dr = norm_optimal_update(loop.A, loop.B, D, e, np.ones(6), 0.0)
    np.testing.assert_allclose(_simulate(loop.A, loop.B, loop.C, dr), e, atol=1e-9)


def test_norm_optimal_spectrum_is_that_of_the_lifted_iteration_matrix():
    loop = sampled_data_loop(KP, KD, TS)
    T, joint, w_e, w_delta = 60, 2, 2.0, 1e-4
    markov = np.array([loop.markov(s)[joint, joint] for s in range(T)])
    G = toeplitz(markov, np.zeros(T))
    M = norm_optimal_iteration_matrix(G, np.array([w_e]), w_delta)
    eig = np.sort(np.linalg.eigvals(M).real)
    np.testing.assert_allclose(norm_optimal_spectrum(markov, w_e, w_delta), eig, atol=1e-9)
    assert 0.0 < eig.min() and eig.max() <= 1.0


def _joint_ilc(gamma: float, lead: int, cutoff: float | None) -> JointILC:
    surrogate = surrogate_loop(sampled_data_loop(KP, KD, TS))
    b, a = butterworth(cutoff, 2, 1000.0) if cutoff else (None, None)
    return JointILC(surrogate, gamma, lead, "inverse", b, a)


def test_surrogate_inverse_inverts_the_surrogate_away_from_the_end():
    ilc = _joint_ilc(1.0, 0, None)
    loop = ilc.surrogate
    r = np.random.default_rng(3).standard_normal((80, 6))
    y = _simulate(loop.A, loop.B, loop.C, r)
    np.testing.assert_allclose(ilc.learning_filter(y)[:-1], r[:-1], rtol=1e-9, atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("joint", "gamma", "lead", "cutoff"),
    [(0, 0.5, 0, 100.0), (2, 0.75, 3, 40.0), (5, 0.7, 4, 20.0)],
)
def test_joint_ilc_factor_per_frequency_matches_the_closed_form_within_5_percent(
    joint, gamma, lead, cutoff
):
    """Lifted (T = 1000), one joint: one iteration of δr_{j+1} = Q(δr_j + L e_j), e = −P δr.

    The plant is the true sampled-data loop (zero at −1), L the inverse of its R1 surrogate; a
    Hann-windowed sinusoid at each frequency goes through one iteration of the implementation,
    and its amplitude ratio at that frequency is compared with |Q (1 − L P)|.
    """
    T = 1000
    ilc = _joint_ilc(gamma, lead, cutoff)
    true = sampled_data_loop(KP, KD, TS)
    markov = np.array([true.markov(s)[joint, joint] for s in range(T)])
    P = toeplitz(markov, np.zeros(T))
    num, den = joint_transfer(true, joint)
    k = np.arange(T)
    window = np.hanning(T)
    checked = 0
    for f_hz in (3.0, 10.0, 25.0, 60.0, 120.0, 250.0, 400.0):
        w = 2 * np.pi * f_hz * TS
        dr = np.zeros((T, 6))
        dr[:, joint] = window * np.cos(w * k)
        e = np.zeros((T, 6))
        e[:, joint] = -(P @ dr[:, joint])
        out = ilc.update(dr, np.zeros((T, 6)), e)[:, joint]
        basis = window * np.exp(-1j * w * k)
        measured = abs(out @ basis) / abs(dr[:, joint] @ basis)
        z = np.exp(1j * w)
        Pz = (num[0] * z + num[1]) / (z**2 + den[1] * z + den[2])
        L, Q = ilc.response(np.array([w]), joint)
        closed = float(joint_ilc_factor(L, Q, np.array([Pz]))[0])
        if closed < 1e-2:  # below the leakage of a 1000-sample window: nothing to compare
            continue
        assert measured == pytest.approx(closed, rel=0.05), f"{f_hz} Hz"
        checked += 1
    assert checked >= 4


def test_joint_ilc_settings_are_validated():
    with pytest.raises(ValidationError, match="lead >= 1"):
        JointILCDesign(design="joint-ilc", law="lead", lead=0)
    with pytest.raises(ValidationError, match="gamma"):
        JointILCDesign(design="joint-ilc", gamma=0.0)
    with pytest.raises(ValidationError, match="at least 6 items"):
        NormOptimalDesign(design="norm-optimal", w_e=[1.0, 2.0])
    with pytest.raises(ValidationError, match="greater than 0"):
        NormOptimalDesign(design="norm-optimal", w_e=[1.0, 2.0, 3.0, 4.0, 5.0, 0.0])
    with pytest.raises(ValidationError, match="output"):
        NormOptimalDesign(design="norm-optimal", output="cartesian")
    with pytest.raises(ValidationError, match="w_delta"):
        NormOptimalDesign(design="norm-optimal", w_delta=-1.0)


@pytest.mark.slow
def test_norm_optimal_default_weights_follow_the_contour_and_the_held_joints():
    # On a curve there is no sphere component: every weight is 1 (the offsets are in m); on the
    # circle the sphere's m² is scaled by 1/(2R)². One weight per component, eps_t included.
    from ilccf_cli.config import load_experiment
    from ilccf_cli.designs import contour_weights
    from ilccf_cli.scenario import build_scenario

    from .conftest import CONFIGS

    square = build_scenario(
        load_experiment(CONFIGS / "experiments/square_r5_case1_fixed_rho025.toml")
    )
    np.testing.assert_array_equal(contour_weights(square), np.ones(6))
    circle = build_scenario(load_experiment(CONFIGS / "experiments/case1_fixed_rho025.toml"))
    np.testing.assert_allclose(contour_weights(circle), [1 / 0.04**2, 1, 1, 1, 1, 1])
