"""Closed-loop models: ZOH against the continuous loop, sampled-data servo, R1 surrogate."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import cont2discrete

from ilccf_cli.errors import InputError
from ilccf_cli.learning import (
    DiscreteLoop,
    continuous_loop,
    discrete_zeros,
    joint_transfer,
    natural_frequency_damping,
    sampled_data_loop,
    surrogate_loop,
    zoh_loop,
)

from .loops import KD, KP, TS


def _transfer_at(loop: DiscreteLoop, z: complex) -> np.ndarray:
    """C (zI − A)⁻¹ B, (m, m) complex."""
    n = loop.n_states
    return loop.C @ np.linalg.solve(z * np.eye(n) - loop.A, loop.B)


def _loops() -> list[DiscreteLoop]:
    zoh = zoh_loop(KP, KD, TS)
    return [
        zoh,
        sampled_data_loop(KP, KD, TS),
        sampled_data_loop(KP, KD, TS, 4),
        surrogate_loop(zoh),
    ]


def test_zoh_loop_equals_scipy_cont2discrete_zoh() -> None:
    Ac, Bc = continuous_loop(KP, KD)
    m = KP.size
    C = np.hstack([np.eye(m), np.zeros((m, m))])
    Ad, Bd, _, _, _ = cont2discrete((Ac, Bc, C, np.zeros((m, m))), TS, method="zoh")
    loop = zoh_loop(KP, KD, TS)
    np.testing.assert_allclose(loop.A, Ad, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(loop.B, Bd, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(loop.C, C)
    assert loop.name == "zoh" and loop.ts == TS


def test_zoh_step_response_equals_continuous_closed_form_at_sample_instants() -> None:
    # unit step on every r_i from rest: q_i(t) = 1 − e^{−ζωt} (cos ω_d t + ζ/√(1−ζ²) sin ω_d t)
    wn, zeta = natural_frequency_damping(KP, KD)
    assert np.all(zeta < 1.0)  # the paper's gains are all underdamped
    loop = zoh_loop(KP, KD, TS)
    N = 400
    x = np.zeros(loop.n_states)
    y = np.empty((N, KP.size))
    for k in range(N):
        x = loop.A @ x + loop.B @ np.ones(KP.size)
        y[k] = loop.C @ x
    t = TS * np.arange(1, N + 1)[:, None]
    wd = wn * np.sqrt(1.0 - zeta**2)
    q = 1.0 - np.exp(-zeta * wn * t) * (
        np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * t)
    )
    np.testing.assert_allclose(y, q, rtol=0, atol=1e-11)


def test_cb_is_diagonal_and_about_kp_ts2_over_2() -> None:
    for loop in (zoh_loop(KP, KD, TS), sampled_data_loop(KP, KD, TS)):
        CB = loop.markov(0)
        np.testing.assert_array_equal(CB - np.diag(np.diag(CB)), 0.0)
        # joints 1-4 are slow against 1 kHz: CB within 0.1 % of Kp Ts²/2
        np.testing.assert_allclose(np.diag(CB)[:4], KP[:4] * TS**2 / 2, rtol=1e-3)
    np.testing.assert_allclose(
        np.diag(sampled_data_loop(KP, KD, TS).markov(0)), KP * TS**2 / 2, rtol=1e-14
    )


def test_sampled_data_loop_equals_tick_by_tick_servo_simulation() -> None:
    ticks = 3
    h = TS / ticks
    loop = sampled_data_loop(KP, KD, TS, servo_ticks=ticks)
    rng = np.random.default_rng(1)
    r = rng.uniform(-0.1, 0.1, (25, KP.size))
    q = np.zeros(KP.size)
    v = np.zeros(KP.size)
    x = np.zeros(loop.n_states)
    for k in range(r.shape[0]):
        for _ in range(ticks):
            u = KP * (r[k] - q) - KD * v
            q, v = q + h * v + h * h / 2 * u, v + h * u
        x = loop.A @ x + loop.B @ r[k]
        np.testing.assert_allclose(x, np.concatenate([q, v]), rtol=1e-10, atol=1e-12)


def test_sampled_data_loop_approaches_zoh_loop_as_servo_ticks_grow() -> None:
    zoh = zoh_loop(KP, KD, TS)
    errors = []
    for ticks in (10, 100, 1000):
        sd = sampled_data_loop(KP, KD, TS, ticks)
        errors.append(
            max(
                np.linalg.norm(sd.A - zoh.A) / np.linalg.norm(zoh.A),
                np.linalg.norm(sd.B - zoh.B) / np.linalg.norm(zoh.B),
            )
        )
    assert errors[2] < 1e-3
    # first order in the tick h
    assert errors[0] / errors[1] > 9.0 and errors[1] / errors[2] > 9.0


def test_zoh_sampling_zero_of_joint1_is_minus_0_99967() -> None:
    zeros = discrete_zeros(zoh_loop(KP, KD, TS))
    assert zeros.shape == (6,)
    assert abs(zeros[0] - (-0.99967)) < 1e-5  # SPEC F1
    assert np.all((zeros > -1.0) & (zeros < -0.9))


def test_sampled_data_zeros_are_exactly_minus_one_for_one_tick() -> None:
    np.testing.assert_allclose(
        discrete_zeros(sampled_data_loop(KP, KD, TS)), -1.0, rtol=0, atol=1e-12
    )


def test_surrogate_has_zero_at_origin_base_poles_and_unit_dc_gain() -> None:
    for base in (zoh_loop(KP, KD, TS), sampled_data_loop(KP, KD, TS)):
        sur = surrogate_loop(base)
        assert sur.name == f"surrogate({base.name})"
        np.testing.assert_allclose(discrete_zeros(sur), 0.0, atol=1e-12)
        np.testing.assert_allclose(
            np.sort_complex(np.linalg.eigvals(sur.A)),
            np.sort_complex(np.linalg.eigvals(base.A)),
            rtol=0,
            atol=1e-12,
        )
        n = base.n_states
        for loop in (base, sur):
            # DC gain = sum of all Markov parameters = C (I − A)⁻¹ B = num(1)/den(1)
            dc = loop.C @ np.linalg.solve(np.eye(n) - loop.A, loop.B)
            np.testing.assert_allclose(dc, np.eye(KP.size), atol=1e-9)
            for j in range(KP.size):
                num, den = joint_transfer(loop, j)
                assert abs(np.polyval(num, 1.0) / np.polyval(den, 1.0) - 1.0) < 1e-9
        for j in range(KP.size):
            num_b, den_b = joint_transfer(base, j)
            num_s, den_s = joint_transfer(sur, j)
            np.testing.assert_allclose(den_s, den_b, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(num_s, [num_b.sum(), 0.0], rtol=1e-12, atol=1e-18)


def test_joint_transfer_equals_state_space_frequency_response() -> None:
    for loop in _loops():
        for z in (1.3, np.exp(0.7j), -0.5 + 0.2j):
            G = _transfer_at(loop, z)
            np.testing.assert_allclose(G - np.diag(np.diag(G)), 0.0, atol=1e-12)
            for j in range(KP.size):
                num, den = joint_transfer(loop, j)
                np.testing.assert_allclose(
                    np.polyval(num, z) / np.polyval(den, z), G[j, j], rtol=1e-9
                )


def test_joint_transfer_rejects_coupled_loop_and_bad_joint() -> None:
    base = zoh_loop(KP, KD, TS)
    A = np.array(base.A)
    A[0, 1] = 1e-3  # joint 1 position driven by joint 2 position
    coupled = DiscreteLoop(A=A, B=base.B, C=base.C, ts=TS, name="coupled")
    with pytest.raises(InputError, match="joint 0 is not decoupled"):
        joint_transfer(coupled, 0)
    with pytest.raises(InputError, match=r"joint must be in 0\.\.5"):
        joint_transfer(base, 6)


def test_natural_frequency_and_damping_of_paper_gains() -> None:
    wn, zeta = natural_frequency_damping(KP, KD)
    np.testing.assert_allclose(wn, np.sqrt(KP))
    np.testing.assert_allclose(zeta, KD / (2 * np.sqrt(KP)))
    assert abs(zeta[0] - 0.0368) < 1e-4  # "damping ratio about 0.04 on joint 1" (SPEC F3)


def test_markov_equals_c_a_power_b() -> None:
    loop = zoh_loop(KP, KD, TS)
    np.testing.assert_allclose(loop.markov(3), loop.C @ loop.A @ loop.A @ loop.A @ loop.B)
    with pytest.raises(InputError, match="lag s must be an integer >= 0"):
        loop.markov(-1)


def test_loop_arrays_are_read_only() -> None:
    loop = zoh_loop(KP, KD, TS)
    with pytest.raises(ValueError, match="read-only"):
        loop.A[0, 0] = 1.0


def test_bad_gains_and_sample_time_raise_input_error() -> None:
    with pytest.raises(InputError, match=r"Kd must have the shape of Kp \(6,\), found \(5,\)"):
        zoh_loop(KP, KD[:5], TS)
    with pytest.raises(InputError, match="Kp must be finite and > 0"):
        zoh_loop(-KP, KD, TS)
    with pytest.raises(InputError, match="Kp must be a 1-D array"):
        zoh_loop(np.diag(KP), np.diag(KD), TS)
    with pytest.raises(InputError, match="sample time ts must be a positive"):
        zoh_loop(KP, KD, 0.0)
    with pytest.raises(InputError, match="servo_ticks must be an integer >= 1, found 0"):
        sampled_data_loop(KP, KD, TS, 0)


def test_discrete_loop_rejects_inconsistent_shapes() -> None:
    with pytest.raises(InputError, match=r"C must be \(1, 2\), found \(2, 2\)"):
        DiscreteLoop(A=np.eye(2), B=np.ones((2, 1)), C=np.eye(2), ts=TS, name="bad")
    with pytest.raises(InputError, match="A must be a square"):
        DiscreteLoop(A=np.ones((2, 3)), B=np.ones((2, 1)), C=np.ones((1, 2)), ts=TS, name="bad")
