"""The simulated plant against the closed-loop models, and the run loop's start modes."""

from __future__ import annotations

import numpy as np
import pytest

from ilccf_cli.config import load_experiment
from ilccf_cli.config._models import GuardConfig, RobustDesign, UntruncatedDesign
from ilccf_cli.designs import make_design
from ilccf_cli.errors import DivergenceError
from ilccf_cli.experiment import Execution, RunSettings, run
from ilccf_cli.fuzzy import FixedRegulator
from ilccf_cli.learning import DiscreteLoop, sampled_data_loop, zoh_loop
from ilccf_cli.plant import PinocchioPlant as Plant
from ilccf_cli.plant._measurement import IdealMeasurement
from ilccf_cli.scenario import Scenario, build_scenario

from .conftest import CONFIGS


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return build_scenario(load_experiment(CONFIGS / "experiments/case1_fixed_rho025.toml"))


def linear_response(loop: DiscreteLoop, r: np.ndarray, q0: np.ndarray) -> np.ndarray:
    x = np.concatenate([q0, np.zeros_like(q0)])
    y = [loop.C @ x]
    for rk in r:
        x = loop.A @ x + loop.B @ rk
        y.append(loop.C @ x)
    return np.array(y)


def plant_response(scenario: Scenario, servo_ticks: int, substeps: int) -> np.ndarray:
    plant = Plant(
        scenario.true_robot,
        scenario.nominal_robot,
        scenario.kp,
        scenario.kd,
        scenario.ts,
        servo_ticks,
        substeps,
    )
    T = scenario.path.samples
    return plant.run(scenario.path.q[:T], scenario.path.q[0], np.zeros(6), IdealMeasurement()).y


@pytest.mark.slow
def test_plant_follows_the_sampled_data_model_of_a_servo_at_the_learning_rate(
    scenario: Scenario,
) -> None:
    y = plant_response(scenario, servo_ticks=1, substeps=1)
    T = scenario.path.samples
    sd = linear_response(
        sampled_data_loop(scenario.kp, scenario.kd, scenario.ts),
        scenario.path.q[:T],
        scenario.path.q[0],
    )
    zoh = linear_response(
        zoh_loop(scenario.kp, scenario.kd, scenario.ts), scenario.path.q[:T], scenario.path.q[0]
    )
    tracking = np.abs(y - scenario.path.q).max()
    # With an exact nominal model the loop is linear up to the change of M(q) over one hold.
    assert np.abs(y - sd).max() < 2e-3 * tracking
    # The paper's design model (continuous loop + ZOH) is off by more: SPEC reports 4e-4 rad.
    assert np.abs(y - zoh).max() > 10 * np.abs(y - sd).max()
    assert 1e-4 < np.abs(y - zoh).max() < 1e-3


@pytest.mark.slow
def test_faster_servo_approaches_the_continuous_loop(scenario: Scenario) -> None:
    T = scenario.path.samples
    zoh = linear_response(
        zoh_loop(scenario.kp, scenario.kd, scenario.ts), scenario.path.q[:T], scenario.path.q[0]
    )
    at_1k = np.abs(plant_response(scenario, 1, 1) - zoh).max()
    at_10k = np.abs(plant_response(scenario, 10, 1) - zoh).max()
    assert at_10k < at_1k / 8  # first order in the servo period


@pytest.mark.slow
def test_rk4_substeps_do_not_change_the_response(scenario: Scenario) -> None:
    # Within a tick the torque is held and the free dynamics are slow: one RK4 step suffices.
    diff = np.abs(plant_response(scenario, 1, 1) - plant_response(scenario, 1, 4)).max()
    assert diff < 1e-10


def _run(scenario: Scenario, start: str, executions: int = 3) -> list[Execution]:
    loaded = load_experiment(CONFIGS / "experiments/case1_fixed_rho025.toml")
    design = make_design(loaded.config.learning, scenario)
    settings = RunSettings(executions, True, start, 1, GuardConfig())
    stored: list[Execution] = []
    run(scenario, settings, design, FixedRegulator(0.25), stored.append)
    return stored


@pytest.mark.slow
def test_rest_start_begins_every_execution_at_rest_on_the_path_start(scenario: Scenario) -> None:
    runs = _run(scenario, "rest")
    for e in runs:
        np.testing.assert_array_equal(e.response.q[0], scenario.path.q[0])
        np.testing.assert_array_equal(e.response.qdot[0], 0.0)
    for before, after in zip(runs, runs[1:], strict=False):
        np.testing.assert_array_equal(after.r, before.r_next)


@pytest.mark.slow
def test_continuous_start_carries_the_end_state_into_the_next_execution(
    scenario: Scenario,
) -> None:
    runs = _run(scenario, "continuous")
    for before, after in zip(runs, runs[1:], strict=False):
        np.testing.assert_array_equal(after.response.q[0], before.response.q[-1])
        np.testing.assert_array_equal(after.response.qdot[0], before.response.qdot[-1])
    assert np.abs(runs[1].response.qdot[0]).max() > 1e-6  # the ringing of F3 is carried along


def _two_executions(scenario: Scenario, learning) -> tuple[list[Execution], str]:
    done: list[Execution] = []
    design = make_design(learning, scenario)
    try:
        run(
            scenario,
            RunSettings(2, True, "rest", 1, GuardConfig()),
            design,
            FixedRegulator(0.25),
            done.append,
        )
    except DivergenceError as exc:
        return done, str(exc)
    return done, ""


@pytest.mark.slow
def test_robust_truncated_design_equals_the_untruncated_law_on_the_robot(scenario) -> None:
    # R1: the surrogate's inverse is FIR, so keeping N_e = 30 gains per row loses nothing.
    robust, _ = _two_executions(scenario, RobustDesign(design="robust"))
    full, _ = _two_executions(scenario, UntruncatedDesign(design="untruncated"))
    np.testing.assert_allclose(robust[0].r_next, full[0].r_next, rtol=0, atol=1e-11)


@pytest.mark.slow
def test_without_the_tangential_component_the_first_update_diverges_f2(scenario) -> None:
    # SPEC F2: with five components H+ moves the robot along the path, even untruncated and
    # with R1; the guard stops the first learning execution.
    for learning in (
        UntruncatedDesign(design="untruncated", tangential=False),
        UntruncatedDesign(design="untruncated", tangential=False, surrogate=False, model="zoh"),
    ):
        done, message = _two_executions(scenario, learning)
        assert "execution 1" in message and "exceeds the guard" in message
        assert done[1].metrics["rms_position_mm"] > 2 * done[0].metrics["rms_position_mm"]


@pytest.mark.slow
def test_tangential_component_alone_converges_when_nothing_is_truncated(scenario) -> None:
    # F1 is about truncation: with the sampling zero kept but the law untruncated, R2 suffices.
    done, message = _two_executions(
        scenario, UntruncatedDesign(design="untruncated", surrogate=False)
    )
    assert message == ""
    assert done[1].metrics["rms_position_mm"] < 0.4 * done[0].metrics["rms_position_mm"]
