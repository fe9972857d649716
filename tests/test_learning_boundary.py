"""The ends of an execution as boundaries of the filtered design's learning (issue 21).

The finding, on the smallest lifted problem that shows it (one joint of the RA610, the sampled-
data servo as plant, its surrogate as design model, the 50 Hz filter and F* with ε(T) held, a
17-bit encoder, a path still moving at the last sample): the learning piles corrections onto the
last commands and the true error rises over the last samples, because the command r(T − 1) only
reaches the measured record through f(0)·CB (the filter has not reported the last samples' error
when the execution ends). The boundary zones of ``boundary_samples`` (the samples F takes to
report 99 % of an error's energy) take the correction of the last (first) learnt row instead.
"""

from __future__ import annotations

import numpy as np
import pytest

from ilccf_cli.errors import InputError
from ilccf_cli.learning import (
    FilteredLearner,
    TruncatedLearner,
    boundary_samples,
    boundary_zones,
    hann_window,
    impulse_response,
    lifted_boundary_hold,
    lifted_filtered_gain,
    lifted_markov,
    lifted_reversed_filter,
    moved_joints,
    sampled_data_loop,
    surrogate_loop,
)
from ilccf_cli.plant import butterworth

from .loops import KD, KP, TS
from .test_learning_online import schedule

B50, A50 = butterworth(50.0, 2, 1000.0)
F50 = impulse_response(B50, A50, 50)


def test_boundary_samples_are_where_the_filter_has_reported_99_percent_of_the_energy() -> None:
    n = boundary_samples(F50)
    energy = np.cumsum(F50**2) / np.sum(F50**2)
    assert n == 11  # 50 Hz, order 2, 1 kHz: the main lobe of f ends at 14 samples
    assert energy[n - 1] >= 0.99 > energy[n - 2]
    assert boundary_samples(np.ones(1)) == 0  # no filter, no zone: the robust design
    b1, a1 = butterworth(50.0, 1, 1000.0)
    assert boundary_samples(impulse_response(b1, a1, 50)) == 8
    with pytest.raises(InputError, match="fraction"):
        boundary_samples(F50, 1.0)
    loop = surrogate_loop(sampled_data_loop(KP, KD, TS))
    assert boundary_zones(loop, F50) == (2, 11)  # the loop's order per joint, the filter's report
    assert boundary_zones(loop, np.ones(1)) == (0, 0)


def zoned(start: int, end: int, h: int = 3) -> FilteredLearner:
    loop = surrogate_loop(sampled_data_loop(KP, KD, TS))
    return FilteredLearner(
        TruncatedLearner(loop, 30, 6),
        F50,
        hann_window(h),
        0,
        np.zeros(6),
        start_zone=start,
        end_zone=end,
    )


@pytest.mark.slow
@pytest.mark.parametrize("start, end", [(0, 0), (2, 0), (0, 11), (11, 11)])
def test_online_learner_with_zones_equals_the_lifted_hold_of_the_lifted_gain(start, end) -> None:
    T, p, h = 90, 6, 3
    eps, Js, thetas = schedule(30 + h, T, p)
    dr = zoned(start, end, h).execution(eps, Js, thetas)
    loop = surrogate_loop(sampled_data_loop(KP, KD, TS))
    L = lifted_filtered_gain(loop, Js, thetas, 30, F50, hann_window(h))
    reference = (lifted_boundary_hold(T, KP.size, start, end) @ L @ eps.reshape(-1)).reshape(T, -1)
    assert np.abs(dr - reference).max() <= 1e-10 * np.abs(reference).max()
    if start:
        assert np.all(dr[:start] == dr[start])
    if end:
        assert np.all(dr[T - end :] == dr[T - end - 1])


def test_a_start_zone_adds_to_the_lag_and_rows_come_out_in_order() -> None:
    T, p = 120, 6
    eps, Js, thetas = schedule(33, T, p)
    online = zoned(11, 11)
    assert online.lag == 49 + 11 and online.zones == (11, 11)
    online.reset()
    out = [online.step(eps[k], Js[k], thetas[k]) for k in range(T)]
    assert all(row is None for row in out[:60]) and all(row is not None for row in out[60:])
    tail = online.finish()
    assert tail.shape == (60, KP.size)
    whole = zoned(11, 11).execution(eps, Js, thetas)
    np.testing.assert_array_equal(np.vstack([*out[60:], tail]), whole)


def test_zones_that_do_not_fit_are_refused() -> None:
    with pytest.raises(InputError, match="end_zone 60 must not exceed the lag 49"):
        zoned(0, 60)
    with pytest.raises(InputError, match="start_zone and end_zone must be >= 0"):
        zoned(-1, 0)
    eps, Js, thetas = schedule(33, 20, 6)
    with pytest.raises(InputError, match="not longer than its boundary zones"):
        zoned(11, 11).execution(eps, Js, thetas)


def one_joint_lifted_runs(start: int, end: int, iterations: int = 30):
    """The minimal case: joint 3 of the RA610 (Kp 160, Kd 1.5), T = 400, ρ = 0.25.

    Plant: the sampled-data servo, lifted; design: its surrogate; the measured error F(Q(y) − y)
    + F e (F the 50 Hz filter from rest, Q the 17-bit encoder); learning Δr = Z L_Ne F*_d ε with
    ε(T) held. The path starts at rest and still moves at 0.09 rad/s at k = T (as the RA610's
    joints do at the end of the circle: the robot lags along the path). Returns the true error e
    (T,) and the learnt command correction r − q_d (T,) of the last iteration.
    """
    T, rho = 400, 0.25
    base = sampled_data_loop(KP[2:3], KD[2:3], TS)
    loop = surrogate_loop(base)
    P = lifted_markov(base, T)
    f = impulse_response(B50, A50, T)
    F = np.array([[f[k - i] if i <= k else 0.0 for i in range(T)] for k in range(T)])
    # L_Ne(Θ) F*_d with J = 1, fixed ρ, no smoothing: the surrogate's inverse is FIR (R1), so
    # the N_e = 30 truncation is exact and L_Ne = (ρ − 1) P̂⁻¹
    L = (rho - 1.0) * np.linalg.solve(lifted_markov(loop, T), lifted_reversed_filter(F50, T, 1))
    ZL = lifted_boundary_hold(T, 1, start, end) @ L
    t = np.arange(T + 1) * TS
    u = np.clip(t / 0.15, 0.0, 1.0)
    v = (0.09 + 0.05 * np.sin(2 * np.pi * 3 * t)) * u**4 * (35 - 84 * u + 70 * u**2 - 20 * u**3)
    qd = np.concatenate([[0.0], np.cumsum(v[1:]) * TS])
    step = 2 * np.pi / 2**17
    r = qd[:T].copy()
    for _ in range(iterations + 1):
        y = qd[0] + P @ (r - qd[0])
        e = y - qd[1:]
        eps = F @ (np.round(y / step) * step - y) + F @ e
        r = r + ZL @ eps
    return e, (r - ZL @ eps) - qd[:T], P, F


@pytest.mark.slow
def test_the_minimal_lifted_case_shows_the_kick_at_the_end_and_why() -> None:
    e, d, P, F = one_joint_lifted_runs(0, 0)
    # the true error rises over the last samples, the commands there pile up
    assert np.abs(e).argmax() >= 395 and np.abs(e).max() > 4.0 * np.abs(e[:-20]).max()
    assert np.abs(d[-20:]).max() > 3.0 * np.abs(d[:-20]).max()
    # why: r(k) reaches the measured record of samples k + 1 … T through (F P)[:, k]; for the
    # last commands that is f(0)·CB and a few more taps, < 1 % of an interior command's reach
    reach = np.linalg.norm(F @ P, axis=0)
    assert reach[-1] < 1e-3 * reach[200] and reach[-11] < 0.02 * reach[200]
    assert P[0, 0] == pytest.approx(KP[2] * TS**2 / 2, rel=0.02)  # CB ≈ Kp Ts² / 2


@pytest.mark.slow
def test_the_boundary_zones_remove_the_kick_in_the_minimal_lifted_case() -> None:
    n = boundary_samples(F50)
    e, d, _, _ = one_joint_lifted_runs(n, n)
    assert np.abs(e).max() <= 1.5 * np.abs(e[:-20]).max()
    assert np.abs(d[-20:]).max() <= 1.5 * np.abs(d[:-20]).max()


def test_moved_joints_follow_the_reading_from_the_first_change_on() -> None:
    count = 1e-3
    y = np.zeros((8, 3))
    y[3:, 0] = count  # joint 1 reads one count more from k = 3
    y[5, 1] = 0.3 * count  # joint 2 flickers once (filtered reading): moved from then on
    moved = moved_joints(y, count)
    assert moved.shape == (7, 3)
    assert moved[:, 0].tolist() == [False, False, True, True, True, True, True]
    assert moved[:, 1].tolist() == [False, False, False, False, True, True, True]
    assert not moved[:, 2].any()


def test_start_dead_zone_from_the_reading_leaves_a_resting_joint_s_offset_and_learns_the_rest():
    # F6 through the joints that have not moved: a sub-count offset on every joint is not learnt
    # while no joint has moved, at any sample; once a joint's reading has changed its error is.
    T, p = 80, 6
    Js = np.repeat(np.eye(6)[None], T, axis=0)
    theta = np.full((T, p), 0.25)
    count = 2 * np.pi / 2**17
    online = FilteredLearner(
        TruncatedLearner(surrogate_loop(sampled_data_loop(KP, KD, TS)), 30, p),
        F50,
        hann_window(0),
        0,
        np.zeros(p),
        0,
        0.5 * count,
        start_from_reading=True,
    )
    eps = np.full((T, p), 0.45 * count)
    y = np.zeros((T + 1, 6))
    assert np.all(online.execution(eps, Js, theta, y) == 0.0)  # nothing moved: no learning
    y[40:, 2] = count  # joint 3 reads one count more from k = 40
    dr = online.execution(eps, Js, theta, y)
    assert np.abs(dr[:, 2]).max() > 0.0 and np.all(dr[:, [0, 1, 3, 4, 5]] == 0.0)
    assert online.moved(y) is not None and online.moved(y)[39:, 2].all()
