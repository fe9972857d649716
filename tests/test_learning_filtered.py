"""The filtered design (issue 11) against its lifted reference, and the findings it answers.

F4 (learning through the causal filter amplifies the band above ~45 Hz) is checked here as a
frequency-domain statement on each joint loop, and its answer (learning through F* F = |F|²) with
it; F6 (wind-up of a sub-count offset at the start) and F7 (steps of Θ) on small lifted problems.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from pydantic import ValidationError
from scipy.signal import lfilter

from ilccf_cli.config._models import ExperimentConfig
from ilccf_cli.designs import samples_within_one_count
from ilccf_cli.errors import InputError
from ilccf_cli.learning import (
    FilteredLearner,
    TruncatedLearner,
    hann_window,
    impulse_response,
    joint_transfer,
    lifted_filtered_gain,
    lifted_gains,
    sampled_data_loop,
    smoothed_theta,
    surrogate_loop,
)
from ilccf_cli.plant._measurement import butterworth

from .loops import KD, KP, LOOPS, TS
from .test_learning_online import schedule

B50, A50 = butterworth(50.0, 2, 1000.0)
F50 = impulse_response(B50, A50, 50)


def surrogate() -> object:
    return surrogate_loop(sampled_data_loop(KP, KD, TS))


def learner(fir: np.ndarray, h: int, offset: int = 0, dead_zone: float = 0.0) -> FilteredLearner:
    return FilteredLearner(
        TruncatedLearner(surrogate(), 30, 6), fir, hann_window(h), 0, np.full(6, dead_zone), offset
    )


def test_impulse_response_equals_scipy_lfilter_of_a_unit_impulse() -> None:
    impulse = np.zeros(80)
    impulse[0] = 1.0
    np.testing.assert_allclose(
        impulse_response(B50, A50, 80), lfilter(B50, A50, impulse), atol=1e-15
    )
    # d = 50 is enough: the tail beyond it is below 5e-5 of the peak, the taps sum to 1 to 2e-5
    tail = impulse_response(B50, A50, 400)[50:]
    assert np.abs(tail).max() < 5e-5 * np.abs(F50).max()
    assert abs(F50.sum() - 1.0) < 2e-5


@pytest.mark.slow
@pytest.mark.parametrize("h, offset", [(0, 0), (3, 0), (6, 0), (3, -2)])
@pytest.mark.parametrize("name", ["sampled-data", "surrogate"])
def test_online_filtered_learner_equals_the_lifted_product(name: str, h: int, offset: int) -> None:
    loop = LOOPS[name]() if name == "surrogate" else surrogate_loop(LOOPS[name]())
    T, p = 40, 6
    eps, Js, thetas = schedule(30 + h, T, p)
    fir = impulse_response(B50, A50, 7)
    if offset:
        fir = np.convolve(hann_window(-offset), fir)
    online = FilteredLearner(
        TruncatedLearner(loop, 30, p), fir, hann_window(h), 0, np.zeros(p), offset
    )
    dr = online.execution(eps, Js, thetas)
    L = lifted_filtered_gain(loop, Js, thetas, 30, fir, hann_window(h), offset)
    reference = (L @ eps.reshape(-1)).reshape(T, -1)
    assert dr.shape == (T, KP.size)
    assert np.abs(dr - reference).max() <= 1e-10 * np.abs(reference).max()


def test_one_tap_and_no_smoothing_is_the_robust_learner_exactly() -> None:
    T, p = 30, 6
    eps, Js, thetas = schedule(7, T, p)
    robust = TruncatedLearner(surrogate(), 30, p)
    expected = np.array([robust.step(eps[k], Js[k], thetas[k]) for k in range(T)])
    np.testing.assert_array_equal(learner(np.ones(1), 0).execution(eps, Js, thetas), expected)


def test_rows_are_final_lag_samples_later_and_finish_returns_the_rest() -> None:
    T, p = 70, 6
    eps, Js, thetas = schedule(8, T, p)
    online = learner(F50, 25)
    assert online.lag == 49
    online.reset()
    out = [online.step(eps[k], Js[k], thetas[k]) for k in range(T)]
    assert all(row is None for row in out[:49]) and all(row is not None for row in out[49:])
    assert online.finish().shape == (49, KP.size)


def test_smoothing_turns_a_step_of_theta_into_a_ramp_within_its_range() -> None:
    # F7: a Sugeno fallback makes Theta jump 0.3 -> 0.9 between neighbouring samples
    theta = np.where(np.arange(200) < 100, 0.3, 0.9)[:, None] * np.ones((1, 6))
    smooth = smoothed_theta(theta, hann_window(25))
    assert smooth.min() >= 0.3 - 1e-12 and smooth.max() <= 0.9 + 1e-12
    step = np.abs(np.diff(smooth[:, 0])).max()
    assert step < 0.6 / 20  # the jump is spread over the 51-sample window
    np.testing.assert_allclose(smooth[:60], 0.3)  # far from the step nothing changes
    np.testing.assert_allclose(hann_window(25).sum(), 1.0)
    np.testing.assert_allclose(hann_window(25), hann_window(25)[::-1])


def test_theta_steps_no_longer_become_command_doublets() -> None:
    # One joint-like problem (identity Jacobians): constant error, a step of Theta at k = 20.
    T, p = 60, 6
    Js = np.repeat(np.eye(6)[None], T, axis=0)
    eps = np.full((T, p), 1e-5)
    theta = np.where(np.arange(T) < 20, 0.3, 0.9)[:, None] * np.ones((1, p))
    raw = learner(np.ones(1), 0).execution(eps, Js, theta)
    smooth = learner(np.ones(1), 10).execution(eps, Js, theta)
    jump = lambda dr: np.abs(np.diff(dr[10:50, 2])).max()  # noqa: E731
    assert jump(smooth) < jump(raw) / 5


def test_learning_through_the_filter_amplifies_above_45_hz_and_through_f_star_f_nowhere() -> None:
    # F4 and its answer, per joint loop, nominal model (plant = sampled-data servo at 1 kHz,
    # design = its R1 surrogate), measurement = the 50 Hz Butterworth: the measured error at
    # frequency w is multiplied per iteration by 1 - (1 - rho) F P / P_hat (F*)
    w = np.linspace(1e-3, 0.98 * np.pi, 4000)
    z = np.exp(1j * w)
    F = np.polyval(B50[::-1], 1 / z) / np.polyval(A50[::-1], 1 / z)
    F_star = sum(f * z**s for s, f in enumerate(F50))
    plant, design = sampled_data_loop(KP, KD, TS), surrogate()
    for j in range(6):
        (b1, b2), den = joint_transfer(plant, j)
        (c1, _), den_hat = joint_transfer(design, j)
        ratio = (b1 * z + b2) / np.polyval(den, z) / (c1 * z / np.polyval(den_hat, z))
        for rho in (1 / 6, 0.25, 0.3, 5 / 6):
            causal = np.abs(1 - (1 - rho) * F * ratio)
            filtered = np.abs(1 - (1 - rho) * F * ratio * F_star)
            assert filtered.max() <= 1.0 + 1e-4, (j, rho)  # truncation of F* at d = 50: 1e-5
            if rho == 0.25 and j == 0:
                assert causal.max() > 1.2  # F4: 1.24 at 63 Hz on joint 1
                band = (w * 500 / np.pi > 45) & (w * 500 / np.pi < 120)
                assert causal[band].min() > 1.0


def test_five_percent_model_error_on_a_lifted_joint_4_loop_does_not_grow_in_30_iterations() -> None:
    # The infinite-time condition fails at joint 4's resonance (3.3 Hz, damping 0.017) with a 5 %
    # gain error; over one short execution the lifted map does not amplify (README, theory).
    T, j, rho = 300, 3, 0.3
    design = surrogate()
    true = sampled_data_loop(KP * 1.05, KD * 1.05, TS)

    def toeplitz(loop: object) -> np.ndarray:
        h = np.array([loop.markov(s)[j, j] for s in range(T)])  # type: ignore[attr-defined]
        return scipy.linalg.toeplitz(h, np.r_[h[0], np.zeros(T - 1)])

    F = scipy.linalg.toeplitz(impulse_response(B50, A50, T), np.r_[F50[0], np.zeros(T - 1)])
    F_star = np.triu(F.T, 0) - np.triu(F.T, 50)
    G = F @ toeplitz(true) @ scipy.linalg.solve_triangular(toeplitz(design), F_star, lower=True)
    E = np.eye(T) - (1 - rho) * G
    assert np.linalg.norm(np.linalg.matrix_power(E, 30), 2) < 1.1


def test_a_sub_count_offset_at_rest_is_not_learnt_a_real_error_is() -> None:
    # F6: at rest a joint reads within half a count of its position; the start dead zone of half a
    # count through |J| keeps that offset out of r(0), an error beyond it is learnt.
    T, p = 80, 6
    Js = np.repeat(np.eye(6)[None], T, axis=0)
    theta = np.full((T, p), 0.25)
    half = 0.5 * 2 * np.pi / 2**17

    def run(eps: np.ndarray) -> np.ndarray:
        online = FilteredLearner(
            TruncatedLearner(surrogate(), 30, p), F50, hann_window(0), T, np.zeros(p), 0, half
        )
        return online.execution(eps, Js, theta)

    assert np.all(run(np.full((T, p), 0.9 * half)) == 0.0)
    assert np.abs(run(np.full((T, p), 3.0 * half))[0]).max() > 0.0


def test_the_dead_zone_leaves_errors_within_it_alone_and_shrinks_the_rest() -> None:
    T, p = 70, 6
    eps, Js, thetas = schedule(9, T, p)  # errors ~1e-4
    assert np.all(learner(F50, 0, dead_zone=1.0).execution(eps, Js, thetas) == 0.0)
    assert np.abs(learner(F50, 0, dead_zone=1e-6).execution(eps, Js, thetas)).max() > 0.0


def test_start_samples_count_until_every_moving_joint_has_moved_one_count() -> None:
    step = 1e-3
    k = np.arange(101)[:, None]
    q = np.hstack([k * 2e-5, k * 1e-4, np.zeros_like(k, dtype=float)])  # 50, 10 samples, never
    assert samples_within_one_count(q, step) == 50
    assert samples_within_one_count(np.zeros((10, 3)), step) == 0


def test_lifted_filtered_gain_with_one_tap_is_the_robust_gain() -> None:
    T, p = 12, 6
    _, Js, thetas = schedule(3, T, p)
    np.testing.assert_allclose(
        lifted_filtered_gain(surrogate(), Js, thetas, 30, np.ones(1), hann_window(0)),
        lifted_gains(surrogate(), Js, thetas, 30),
        atol=0.0,
    )


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"fir": np.ones((2, 2))}, "fir must have shape"),
        ({"theta_window": np.ones(4)}, "odd length"),
        ({"dead_zone": -1.0}, "dead_zone must be finite and >= 0"),
        ({"start_samples": -1}, "start_samples must be >= 0"),
        ({"fir_offset": 1}, "fir_offset must be <= 0"),
    ],
)
def test_bad_filtered_learner_arguments_are_refused(kwargs: dict, match: str) -> None:
    args = {
        "fir": F50,
        "theta_window": hann_window(2),
        "start_samples": 0,
        "dead_zone": 0.0,
        "fir_offset": 0,
    } | kwargs
    with pytest.raises(InputError, match=match):
        FilteredLearner(TruncatedLearner(surrogate(), 30, 6), **args)


def test_the_theta_window_must_fit_in_the_lag() -> None:
    base = {
        "name": "x",
        "robot": "r.toml",
        "path": "p.toml",
        "regulator": {"kind": "fixed", "rho": 0.25},
    }
    learning = {"design": "filtered", "filter_taps": 20, "theta_half_width": 25}
    with pytest.raises(ValidationError, match="theta_half_width must be at most filter_taps - 1"):
        ExperimentConfig.model_validate(base | {"learning": learning})
    with pytest.raises(ValidationError, match="extra"):
        ExperimentConfig.model_validate(base | {"learning": learning | {"q": 1}})
    ok = ExperimentConfig.model_validate(base | {"learning": learning | {"theta_half_width": 19}})
    assert ok.learning.design == "filtered" and ok.learning.dead_zone == 1.0


@pytest.mark.slow
def test_check_timing_does_the_filtered_work_and_learns_the_runs_command() -> None:
    # The lagged learner inside the timed per-sample loop gives the simulation's r_{j+1}.
    from ilccf_cli.analysis import TimingInputs, time_online_work
    from ilccf_cli.config import load_experiment
    from ilccf_cli.experiment import Execution, prepare, run

    from .conftest import CONFIGS

    prepared = prepare(load_experiment(CONFIGS / "experiments/case1_fixed_rho025_30.toml"))
    scenario, design = prepared.scenario, prepared.design
    assert design.name == "filtered" and design.learner.lag == 76  # d - 1 + hz + n_s = 49 + 25 + 2
    done: list[Execution] = []
    run(
        scenario,
        prepared.settings(1, True),
        design,
        prepared.regulator,
        done.append,
        prepared.measurement(),
    )
    e, path = done[0], scenario.path
    inputs = TimingInputs(
        scenario.true_robot,
        scenario.nominal_robot,
        path.task,
        design.learner,
        prepared.regulator,
        e.response.y,
        e.response.qdot,
        e.r,
        scenario.kp,
        scenario.kd,
        path.P,
        path.tangent,
    )
    result = time_online_work(inputs, passes=1, warmup=0)
    assert e.r_next is not None
    np.testing.assert_allclose(result.r_next, e.r_next, rtol=0.0, atol=1e-12)


@pytest.mark.slow
def test_validate_states_the_lag_of_the_filtered_design() -> None:
    from typer.testing import CliRunner

    from ilccf_cli.cli import app

    from .conftest import CONFIGS

    result = CliRunner().invoke(
        app, ["validate", str(CONFIGS / "experiments/case4_ilccfi_30.toml")]
    )
    assert result.exit_code == 0, result.output
    assert "update lag: 76 samples (76 ms)" in result.output


def test_floor_universes_without_a_measurement_floor_are_refused_with_the_line(
    tmp_path,
) -> None:
    from typer.testing import CliRunner

    from ilccf_cli.cli import app

    from .conftest import CONFIGS

    text = (CONFIGS / "experiments/case4_ilccfi_30.toml").read_text()
    text = text.split("\n[measurement]")[0].replace('"../', f'"{CONFIGS}/')
    (tmp_path / "ideal.toml").write_text(text)
    result = CliRunner().invoke(app, ["validate", str(tmp_path / "ideal.toml")])
    assert result.exit_code == 2
    assert "field 'regulator.universes': 'floor' needs a learning measurement" in result.output
    assert "ideal.toml:" in result.output


def test_floor_universes_are_the_factor_times_the_component_floor() -> None:
    from ilccf_cli.config import load_experiment
    from ilccf_cli.experiment import prepare
    from ilccf_cli.plant._floors import component_floor

    from .conftest import CONFIGS

    prepared = prepare(load_experiment(CONFIGS / "experiments/case4_ilccfi_30.toml"))
    config = prepared.loaded.config
    floor = component_floor(config.measurement, prepared.scenario, config.seed)
    assert np.all(floor > 0.0)
    np.testing.assert_allclose(prepared.regulator.universes, 10.0 * floor)
    assert not prepared.universes_from_baseline


@pytest.mark.slow
def test_with_the_filter_in_the_loop_the_error_transition_is_i_minus_gamma_f_f_star() -> None:
    # Lifted, nominal model, constant Jacobians: the measured error is F Γ P r, and the filtered
    # learner gives eps_{j+1} = (I + F Γ P L_Ne(Θ) F*) eps_j = (I − (1 − ρ) F F*) eps_j, whose
    # 2-norm is one with the exact adjoint Fᵀ: monotonic convergence (Bristow et al. 2006).
    T, p, rho = 60, 6, 0.25
    loop = surrogate()
    rng = np.random.default_rng(4)
    J = np.linalg.qr(rng.standard_normal((6, 6)))[0] @ np.diag(rng.uniform(0.5, 2.0, 6))
    Js = np.repeat(J[None], T, axis=0)
    thetas = np.full((T, p), rho)
    from ilccf_cli.learning import lifted_markov, lifted_reversed_filter

    f = impulse_response(B50, A50, T)
    F = np.kron(scipy.linalg.toeplitz(f, np.r_[f[0], np.zeros(T - 1)]), np.eye(p))
    Gamma = scipy.linalg.block_diag(*Js)
    L = lifted_filtered_gain(loop, Js, thetas, 30, F50, hann_window(0))
    Q = np.eye(T * p) + F @ Gamma @ lifted_markov(loop, T) @ L
    F_star = lifted_reversed_filter(F50, T, p)
    np.testing.assert_allclose(Q, np.eye(T * p) - (1 - rho) * F @ F_star, atol=1e-9)
    # F F* is symmetric (so the map a contraction) but for the edges: ε(T) held beyond the end
    # and F starting from rest make it 1.04 in one step; over 30 iterations nothing grows.
    assert np.linalg.norm(Q, 2) < 1.05
    assert np.linalg.norm(np.linalg.matrix_power(Q, 30), 2) < 1.1
    F_star_exact = np.kron(np.triu(scipy.linalg.toeplitz(f).T), np.eye(p))  # Fᵀ, no edges
    Q_exact = np.eye(T * p) - (1 - rho) * F @ F_star_exact
    assert np.linalg.norm(Q_exact, 2) <= 1.0 + 1e-12  # the exact adjoint: a contraction
