"""MuJoCo as the true robot: the cross-check with pinocchio, the drive effects in both engines,
and what `validate` refuses (docs: "True-robot engines and drive effects")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.config import load_experiment, parse_overrides
from ilccf_cli.experiment import measured_errors, prepare
from ilccf_cli.plant import MujocoPlant, PinocchioPlant, make_plant

from .conftest import CONFIGS

CASE1 = CONFIGS / "experiments/case1_fixed_rho025_30.toml"
FRICTION = CONFIGS / "experiments/case1_mujoco_friction_30.toml"


def _prepared(file: Path, *sets: str):
    return prepare(load_experiment(file, parse_overrides(list(sets))))


def _baseline(prepared, engine: str):
    """One execution of r = q_d (the baseline) on the named engine, with the experiment's
    measurement: (response, RMS position contour error mm of the true path)."""
    scenario = prepared.scenario
    plant = make_plant(scenario, prepared.loaded.config.simulation.substeps, engine)
    r = scenario.path.q[:-1].copy()
    q0, v0 = scenario.path.q[0].copy(), np.zeros(scenario.true_robot.m)
    measurement = prepared.measurement()
    measurement.reset(q0, v0, len(r))
    response = plant.run(r, q0, v0, measurement)
    _, _, e_pos, _ = measured_errors(scenario, response.q, True)[:4]
    return response, float(np.sqrt(np.mean(e_pos**2)))


@pytest.fixture(scope="module")
def case1_both():
    prepared = _prepared(CASE1)
    return {engine: _baseline(prepared, engine) for engine in ("pinocchio", "mujoco")}


@pytest.mark.slow
def test_make_plant_picks_the_engine_of_the_experiment_file() -> None:
    prepared = _prepared(FRICTION)
    assert prepared.loaded.config.simulation.engine == "mujoco"
    assert prepared.settings(1, False).engine == "mujoco"
    assert isinstance(make_plant(prepared.scenario, 1, "mujoco"), MujocoPlant)
    assert isinstance(make_plant(prepared.scenario, 1, "pinocchio"), PinocchioPlant)


@pytest.mark.slow
def test_case1_baseline_on_mujoco_is_pinocchio_s_to_rounding(case1_both) -> None:
    # Both engines: RK4 at the servo tick (1 ms) on the same rigid body under the same servo and
    # 17-bit servo reading; only the acceleration's arithmetic differs (ABA vs MuJoCo's M solve).
    (pin, rms_pin), (mj, rms_mj) = case1_both["pinocchio"], case1_both["mujoco"]
    assert np.abs(pin.q - mj.q).max() < 1e-9  # rad; measured 4.4e-16
    assert np.abs(pin.qdot - mj.qdot).max() < 1e-9
    assert np.abs(pin.tau - mj.tau).max() < 1e-6  # N m
    assert abs(rms_mj / rms_pin - 1.0) < 1e-6  # the bound: 1 %
    assert np.array_equal(pin.y, mj.y)  # the same encoder counts


@pytest.mark.slow
@pytest.mark.parametrize(
    "sets",
    [
        (),  # the friction of ra610_friction.toml, tanh law
        ("robot.true_robot.armature_kg_m2=[0.5, 0.8, 0.3, 0.05, 0.05, 0.01]",),
        ("robot.servo.rate_hz=4000", "robot.true_robot.delay_ticks=2"),
    ],
    ids=["friction", "friction+armature", "friction+delay"],
)
def test_drive_effects_give_the_same_trajectory_on_both_engines(sets) -> None:
    prepared = _prepared(FRICTION, *sets)
    (pin, rms_pin), (mj, rms_mj) = (_baseline(prepared, e) for e in ("pinocchio", "mujoco"))
    assert np.abs(pin.q - mj.q).max() < 1e-9  # measured 1e-16 .. 2e-15 rad
    assert abs(rms_mj / rms_pin - 1.0) < 1e-6


@pytest.mark.slow
def test_friction_raises_the_baseline_and_armature_enters_the_true_model_only(case1_both) -> None:
    prepared = _prepared(FRICTION, "robot.true_robot.armature_kg_m2=0.25")
    scenario = prepared.scenario
    q = scenario.path.q[100]
    extra = scenario.true_robot.mass_matrix(q) - scenario.nominal_robot.mass_matrix(q)
    assert np.allclose(extra, 0.25 * np.eye(6), rtol=0, atol=1e-12)
    _, rms_friction = _baseline(_prepared(FRICTION), "mujoco")
    # ra610_friction.toml: 2.5 % of the Puma 560's joint friction, +14 % (at least +10 %)
    assert rms_friction > 1.10 * case1_both["mujoco"][1]


@pytest.mark.slow
def test_mujoco_dry_friction_is_another_law_than_tanh_but_the_same_size() -> None:
    (tanh, rms_tanh), (dry, rms_dry) = (
        _baseline(_prepared(FRICTION, f"robot.true_robot.coulomb_law={law}"), "mujoco")
        for law in ("tanh", "frictionloss")
    )
    difference = np.abs(tanh.q - dry.q).max()
    assert 1e-5 < difference < 2e-3  # rad: the laws differ at the reversals (measured 5.5e-4)
    assert abs(rms_dry / rms_tanh - 1.0) < 0.02


def _validate(*args: str):
    return CliRunner().invoke(app, ["validate", str(FRICTION), *args])


@pytest.mark.slow
def test_validate_refuses_a_delay_that_makes_the_servo_unstable() -> None:
    # joint 6 (Kp = 2.9e5, Kd = 250) at 1 kHz: pole radius 1.11 with one tick of delay
    result = _validate("--set", "robot.true_robot.delay_ticks=1")
    assert result.exit_code == 2
    assert "field 'true_robot.delay_ticks'" in result.output
    assert "joint_6 is stable at 1000 Hz, found 1 ticks" in result.output
    assert "tolerate at most 0 ticks" in result.output
    four = ("--set", "robot.servo.rate_hz=4000")
    assert _validate(*four, "--set", "robot.true_robot.delay_ticks=2").exit_code == 0
    refused = _validate(*four, "--set", "robot.true_robot.delay_ticks=3")
    assert refused.exit_code == 2 and "tolerate at most 2 ticks (joint_6)" in refused.output


@pytest.mark.slow
def test_validate_refuses_mujoco_dry_friction_on_pinocchio_and_a_short_list() -> None:
    result = _validate(
        "--set", "robot.true_robot.coulomb_law=frictionloss", "--set", "simulation.engine=pinocchio"
    )
    assert result.exit_code == 2 and 'needs simulation.engine = "mujoco"' in result.output
    short = _validate("--set", "robot.true_robot.coulomb_nm=[1.0, 2.0]")
    assert short.exit_code == 2
    assert "field 'true_robot.coulomb_nm': expected 6 entries" in short.output


@pytest.mark.slow
def test_analyze_reports_the_tolerated_delay_and_why_coulomb_friction_is_not_in_its_model():
    from ilccf_cli.analysis import analyze_experiment

    prepared = _prepared(CONFIGS / "experiments/case1_mujoco_friction_delay_30.toml")
    result = analyze_experiment(prepared)
    assert "torque delayed 2 ticks (0.5 ms; the servo is stable up to 2 ticks" in result.true_loop
    assert "limited by joint_6" in result.true_loop
    note = next(n for n in result.notes if n.startswith("Coulomb friction is not in the linear"))
    assert "below 1, so friction" in note  # its steepest linearisation leaves the factor < 1
    # the delay is in the true loop: the factor exceeds 1 only far above the error band
    band = max(r.factor_error_band for j in result.joints for r in j.per_rho.values())
    assert band < 0.26
    above = [b for j in result.joints for r in j.per_rho.values() for b in r.bands_above_1_hz]
    assert above and min(b[0] for b in above) > 100.0  # Hz; measured 227-486 Hz on joint 6
