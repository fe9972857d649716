"""The fast plant loop and the batched learning measurement against their readable references.

Plant.run must give Plant.run_reference's signals bit for bit (issue 13: signals stay
bit-identical), Measurement.positions the values of position(k, q[k]) sample by sample, and
LowPass.filter those of one call per sample: compared byte for byte, never with a tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest

from ilccf_cli.config import load_experiment
from ilccf_cli.config._models import FilterConfig, MeasurementConfig
from ilccf_cli.errors import DivergenceError
from ilccf_cli.plant import PinocchioPlant as Plant
from ilccf_cli.plant import PlantResponse
from ilccf_cli.plant._measurement import (
    IdealMeasurement,
    LowPass,
    Measurement,
    build_measurement,
)
from ilccf_cli.robot import JointLimits, Robot, load_arm
from ilccf_cli.scenario import Scenario, build_scenario

from .conftest import CONFIGS
from .test_arms import KINOVA, urdf

SIGNALS = ("q", "qdot", "y", "tau", "tau_demand")
T = 300  # samples per execution in these tests: enough for the filters and the servo to act

NOISY = MeasurementConfig(
    learning=["noise", "quantization", "filter"], servo=["noise", "quantization"]
)
EVERYWHERE = MeasurementConfig(
    learning=["noise", "quantization", "filter"],
    servo=["noise", "quantization", "filter"],
    velocity="difference",
    filter=FilterConfig(cutoff_hz=400.0, order=2),
)
CASES = {
    "ideal": None,
    "case1 stages": MeasurementConfig(learning=["quantization", "filter"], servo=["quantization"]),
    "noisy": NOISY,
    "every stage, differenced velocity": EVERYWHERE,
    "filter of order 1 on the servo only": MeasurementConfig(
        learning=["noise"], servo=["filter"], filter=FilterConfig(cutoff_hz=300.0, order=1)
    ),
    "differenced true reading": MeasurementConfig(
        learning=["noise"], servo=[], velocity="difference"
    ),
}


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return build_scenario(load_experiment(CONFIGS / "experiments/case1_fixed_rho025.toml"))


def plant_of(scenario: Scenario, ticks: int, substeps: int, true: Robot | None = None) -> Plant:
    return Plant(
        true or scenario.true_robot,
        scenario.nominal_robot,
        scenario.kp,
        scenario.kd,
        scenario.ts,
        ticks,
        substeps,
    )


def measurement_of(config: MeasurementConfig | None, m: int, ticks: int) -> Measurement:
    if config is None:
        return IdealMeasurement()
    return build_measurement(config, m, 1e-3, ticks, seed=4)


def both(
    plant: Plant, r: np.ndarray, q0: np.ndarray, v0: np.ndarray, config: MeasurementConfig | None
) -> tuple[PlantResponse, PlantResponse]:
    """The fast and the reference response, each with a fresh measurement stage."""
    out = []
    for run in (plant.run, plant.run_reference):
        measurement = measurement_of(config, len(q0), plant.servo_ticks)
        measurement.reset(q0, v0, len(r))
        out.append(run(r, q0, v0, measurement))
    return out[0], out[1]


def assert_bit_identical(fast: PlantResponse, reference: PlantResponse) -> None:
    for name in SIGNALS:
        a, b = getattr(fast, name), getattr(reference, name)
        assert a.shape == b.shape and a.dtype == b.dtype, name
        assert a.tobytes() == b.tobytes(), f"{name} differs from the reference"


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize(("ticks", "substeps"), [(1, 1), (2, 1), (1, 2), (3, 2)])
def test_fast_plant_gives_the_reference_signals_bit_for_bit(
    scenario: Scenario, case: str, ticks: int, substeps: int
) -> None:
    plant = plant_of(scenario, ticks, substeps)
    r = scenario.path.q[:T]
    fast, reference = both(plant, r, scenario.path.q[0], np.zeros(6), CASES[case])
    assert_bit_identical(fast, reference)


@pytest.mark.slow
def test_fast_plant_is_bit_identical_from_a_moving_start(scenario: Scenario) -> None:
    plant = plant_of(scenario, 2, 1)
    v0 = np.linspace(-0.05, 0.05, 6)
    fast, reference = both(plant, scenario.path.q[100 : 100 + T], scenario.path.q[100], v0, NOISY)
    assert_bit_identical(fast, reference)


@pytest.mark.slow
def test_fast_plant_is_bit_identical_while_the_drives_saturate(scenario: Scenario) -> None:
    limits = scenario.true_robot.limits
    weak = JointLimits(limits.lower, limits.upper, limits.velocity, limits.effort / 5.0)
    true = Robot(scenario.true_robot.model, scenario.true_robot.tool_frame, weak)
    r = scenario.path.q[:T] + np.where(np.arange(T) >= 20, 0.05, 0.0)[:, None]  # a step
    for ticks in (1, 3):
        fast, reference = both(plant_of(scenario, ticks, 1, true), r, r[0], np.zeros(6), NOISY)
        assert np.any(np.abs(fast.tau) < np.abs(fast.tau_demand))  # the clip is exercised
        assert_bit_identical(fast, reference)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("ticks", "case"), [(1, "ideal"), (2, "every stage, differenced velocity")]
)
def test_fast_plant_is_bit_identical_on_an_arm_with_continuous_joints(
    ticks: int, case: str
) -> None:
    robot = Robot(load_arm(urdf(KINOVA))[0], "j2s6s200_end_effector")
    assert robot.continuous  # the configuration mapping is exercised
    kp, kd = np.full(6, 400.0), np.full(6, 40.0)
    plant = Plant(robot, robot, kp, kd, 1e-3, ticks, 1)
    q0 = np.array([7.0, 2.0, 3.0, -8.0, 2.5, 0.3])
    r = q0 + np.linspace(0.0, 0.3, T)[:, None]  # joints 1, 4 and 6 turn on, unwrapped
    fast, reference = both(plant, r, q0, np.zeros(6), CASES[case])
    assert_bit_identical(fast, reference)


def test_fast_plant_reports_the_same_divergence_as_the_reference(scenario: Scenario) -> None:
    plant = plant_of(scenario, 1, 1)
    r = scenario.path.q[:T].copy()
    r[50:, 1] = 3.0  # a command far outside joint_2's range: the arm leaves its limits
    messages = []
    for run in (plant.run, plant.run_reference):
        with pytest.raises(DivergenceError, match="left its limits at sample") as err:
            run(r, r[0], np.zeros(6), IdealMeasurement())
        messages.append(str(err.value))
    assert messages[0] == messages[1]


@pytest.mark.parametrize("case", [c for c in CASES if CASES[c] is not None])
@pytest.mark.parametrize("ticks", [1, 4])
def test_positions_of_an_execution_equal_position_sample_by_sample(case: str, ticks: int) -> None:
    rng = np.random.default_rng(7)
    q = np.cumsum(rng.standard_normal((401, 6)) * 1e-3, axis=0)
    batch, single = (build_measurement(CASES[case], 6, 1e-3, ticks, seed=2) for _ in range(2))
    for measurement in (batch, single):  # a second execution: the noise has moved on
        measurement.reset(q[0], np.zeros(6), 400)
        measurement.reset(q[0], np.zeros(6), 400)
    expected = np.array([single.position(k, qk) for k, qk in enumerate(q)])
    assert batch.positions(q).tobytes() == expected.tobytes()


def test_ideal_positions_are_a_copy_of_q() -> None:
    q = np.arange(12.0).reshape(2, 6)
    y = IdealMeasurement().positions(q)
    assert y.tobytes() == q.tobytes() and not np.shares_memory(y, q)


@pytest.mark.parametrize("order", [1, 2])
def test_lowpass_filter_of_a_block_equals_one_call_per_sample(order: int) -> None:
    x = np.random.default_rng(order).standard_normal((500, 3))
    block, single = LowPass(50.0, order, 1000.0, 3), LowPass(50.0, order, 1000.0, 3)
    block.reset(x[0])
    single.reset(x[0])
    expected = np.array([single(xk) for xk in x])
    assert block.filter(x).tobytes() == expected.tobytes()
    assert block.z.tobytes() == single.z.tobytes()  # the state carries on the same


def test_servo_sees_the_true_state_only_without_servo_stages() -> None:
    assert IdealMeasurement().servo_exact
    assert build_measurement(MeasurementConfig(learning=["noise"]), 6, 1e-3, 1, 0).servo_exact
    for config in (NOISY, EVERYWHERE, CASES["differenced true reading"]):
        assert not build_measurement(config, 6, 1e-3, 1, 0).servo_exact
