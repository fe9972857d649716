"""Joint limits: read from the URDF or overridden, the drive's saturation, admissibility counts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.config import load_experiment
from ilccf_cli.errors import InputError
from ilccf_cli.plant import PinocchioPlant as Plant
from ilccf_cli.plant._measurement import IdealMeasurement
from ilccf_cli.robot import JointLimits, admissibility, limit_checks, load_model
from ilccf_cli.scenario import build_scenario
from ilccf_cli.storage import read_run

from .conftest import CONFIGS, UNLIMITED

runner = CliRunner()
URDF_EFFORT = [2000.0, 2000.0, 1000.0, 500.0, 500.0, 200.0]


def small_limits() -> JointLimits:
    return JointLimits(
        lower=np.array([-1.0, -2.0]),
        upper=np.array([1.0, 2.0]),
        velocity=np.array([3.0, np.inf]),
        effort=np.array([10.0, 5.0]),
    )


def test_limits_come_from_the_urdf() -> None:
    limits = JointLimits.from_model(load_model(CONFIGS / "robots/ra610.urdf"))
    np.testing.assert_array_equal(limits.effort, URDF_EFFORT)
    np.testing.assert_array_equal(limits.velocity, [3.0, 3.0, 3.0, 5.0, 5.0, 8.0])
    np.testing.assert_array_equal(limits.lower[:3], [-2.8792, -2.1812, -0.9597])
    np.testing.assert_array_equal(limits.upper[:3], [2.8792, 1.4832, 3.2282])


def test_override_takes_a_number_for_every_joint_or_a_list() -> None:
    limits = small_limits().overridden(effort=np.inf, velocity=[1.0, 2.0], lower=None)
    np.testing.assert_array_equal(limits.effort, [np.inf, np.inf])
    np.testing.assert_array_equal(limits.velocity, [1.0, 2.0])
    np.testing.assert_array_equal(limits.lower, [-1.0, -2.0])  # None keeps the value


def test_saturation_clips_at_the_effort_and_is_the_identity_without_limits() -> None:
    limits = small_limits()
    np.testing.assert_array_equal(limits.saturate(np.array([12.0, -7.0])), [10.0, -5.0])
    np.testing.assert_array_equal(limits.saturate(np.array([-3.0, 4.0])), [-3.0, 4.0])
    tau = np.random.default_rng(1).standard_normal(6) * 1e4
    unlimited = JointLimits(*(np.full(6, v) for v in (-np.inf, np.inf, np.inf, np.inf)))
    assert unlimited.saturate(tau).tobytes() == tau.tobytes()  # bit for bit


def test_admissibility_counts_a_hand_made_execution() -> None:
    limits = small_limits()
    T = 4
    tau_demand = np.zeros((T, 2))
    tau_demand[1] = [11.0, 6.0]  # both joints saturate at sample 1
    tau_demand[3, 1] = -5.5  # joint 2 again at sample 3
    qdot = np.zeros((T + 1, 2))
    qdot[2, 0] = -3.5  # joint 1 too fast at sample 2; joint 2 has no velocity limit
    qdot[2, 1] = 1e9
    r = np.zeros((T, 2))
    r[0, 1] = 2.5  # a command outside joint 2's limits at sample 0
    checked = admissibility(limits, tau_demand, qdot, r)
    assert not checked.admissible
    attrs = limit_checks(limits, checked, r, r + 0.25, np.zeros(2))
    assert attrs["saturated_samples"] == 2
    assert list(attrs["saturated_samples_per_joint"]) == [1, 2]
    np.testing.assert_array_equal(attrs["max_tau_demand_nm"], [11.0, 6.0])
    assert attrs["max_effort_ratio"] == pytest.approx(1.2)
    assert attrs["velocity_samples"] == 1 and list(attrs["velocity_samples_per_joint"]) == [1, 0]
    assert attrs["command_outside_samples"] == 1
    assert attrs["max_update_rad"] == 0.25 and attrs["r0_drift_rad"] == 2.5
    names = ("a", "b")
    assert checked.first_violation(limits, names) == (
        "b command outside its limits [-2, 2] rad at sample 0"
    )
    r[0, 1] = 0.0
    again = admissibility(limits, tau_demand, qdot, r)
    assert again.first_violation(limits, names).startswith("a demanded torque beyond")


def test_an_execution_within_every_limit_is_admissible() -> None:
    limits = small_limits()
    checked = admissibility(limits, np.ones((3, 2)), np.ones((4, 2)), np.zeros((3, 2)))
    assert checked.admissible and checked.first_violation(limits, ("a", "b")) == ""


def test_the_plant_saturates_its_torque_at_the_effort_limit() -> None:
    scenario = build_scenario(load_experiment(CONFIGS / "experiments/case1_fixed_rho025.toml"))
    robot = scenario.true_robot
    T = 400
    r = scenario.path.q[:T].copy()
    r[100:110, 2] += 5.0  # a command pulse (a doublet of F7) demanding over 1000 N m on joint 3

    def respond(limits: JointLimits):
        robot.limits, saved = limits, robot.limits
        try:
            plant = Plant(robot, scenario.nominal_robot, scenario.kp, scenario.kd, scenario.ts)
            return plant.run(r, scenario.path.q[0], np.zeros(6), IdealMeasurement())
        finally:
            robot.limits = saved

    limited = respond(robot.limits)
    free = respond(robot.limits.overridden(effort=np.inf))
    effort = robot.limits.effort
    assert np.all(np.abs(limited.tau) <= effort)
    assert np.abs(limited.tau_demand[:, 2]).max() > effort[2]  # the law demanded more
    saturated = np.abs(limited.tau_demand) > effort
    np.testing.assert_array_equal(
        limited.tau[saturated], (np.sign(limited.tau_demand) * effort)[saturated]
    )
    # Without limits the drive applies what the law demands, and the response differs.
    np.testing.assert_array_equal(free.tau, free.tau_demand)
    np.testing.assert_array_equal(free.q[:101], limited.q[:101])  # identical until the step
    assert np.abs(free.q - limited.q).max() > 1e-4


# --- configs -------------------------------------------------------------------------------------


def experiment(tmp_path: Path, robot_extra: str = "", experiment_extra: str = "") -> Path:
    """Case 1 with 2 learning iterations on a copy of the RA610 robot TOML plus ``robot_extra``."""
    robot = (CONFIGS / "robots/ra610.toml").read_text()
    robot = robot.replace('urdf = "', f'urdf = "{CONFIGS}/robots/')
    (tmp_path / "robot.toml").write_text(robot + robot_extra)
    text = (CONFIGS / "experiments/case1_fixed_rho025.toml").read_text()
    text = text.replace('"../', f'"{CONFIGS}/').replace(
        f'"{CONFIGS}/robots/ra610.toml"', '"robot.toml"'
    )
    text = text.replace("iterations = 6", "iterations = 2")
    file = tmp_path / "exp.toml"
    file.write_text(text + experiment_extra)
    return file


@pytest.mark.slow
def test_limits_table_overrides_the_urdf(tmp_path: Path) -> None:
    file = experiment(
        tmp_path, "\n[limits]\neffort_nm = [1, 2, 3, 4, 5, inf]\nvelocity_rad_s = 7\n"
    )
    robot = build_scenario(load_experiment(file)).true_robot
    np.testing.assert_array_equal(robot.limits.effort, [1, 2, 3, 4, 5, np.inf])
    np.testing.assert_array_equal(robot.limits.velocity, [7.0] * 6)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ("effort_nm = [1, 2]", r"robot.toml:\d+: field 'limits.effort_nm': expected 6 entries"),
        ("effort_nm = 0", r"expected a positive number or inf, found 0"),
        ("velocity_rad_s = -1", r"expected a positive number or inf, found -1"),
        ("effort_nm = nan", r"expected a number or inf, found nan"),
        ("lower_rad = 3\nupper_rad = 1", r"joint 'joint_1': expected a lower position limit below"),
        ("speed = 1", r"unknown key"),
    ],
)
def test_bad_limits_are_one_line_errors(tmp_path: Path, extra: str, message: str) -> None:
    file = experiment(tmp_path, f"\n[limits]\n{extra}\n")
    with pytest.raises(InputError, match=message):
        build_scenario(load_experiment(file))


@pytest.mark.slow
def test_a_urdf_without_effort_limit_asks_for_a_limits_entry(tmp_path: Path) -> None:
    urdf = (CONFIGS / "robots/ra610.urdf").read_text().replace('effort="500"', 'effort="0"', 1)
    (tmp_path / "robot.urdf").write_text(urdf)
    file = experiment(tmp_path)
    robot = (
        (tmp_path / "robot.toml")
        .read_text()
        .replace(f'"{CONFIGS}/robots/ra610.urdf"', '"robot.urdf"')
    )
    (tmp_path / "robot.toml").write_text(robot)
    with pytest.raises(
        InputError,
        match=r"joint 'joint_4': expected a positive effort limit, found 0; set limits.effort_nm",
    ):
        build_scenario(load_experiment(file))
    (tmp_path / "robot.toml").write_text(
        robot + "\n[limits]\neffort_nm = [2000, 2000, 1000, inf, 500, 200]\n"
    )
    assert build_scenario(load_experiment(file)).true_robot.limits.effort[3] == np.inf


# --- the guard: count or stop --------------------------------------------------------------------

# Joint 2 demands 304 N m in the baseline and 449 N m in the first learning iteration of Case 1
# (measured): an effort limit of 400 N m saturates the first iteration only.
LOW_JOINT_2 = "\n[limits]\neffort_nm = [2000, 400, 1000, 500, 500, 200]\n"


@pytest.mark.slow
def test_a_saturating_execution_is_counted_and_the_run_goes_on(tmp_path: Path) -> None:
    file = experiment(tmp_path, LOW_JOINT_2)
    out = tmp_path / "count.h5"
    result = runner.invoke(app, ["learn", str(file), "-o", str(out)])
    assert result.exit_code == 0, result.output
    run = read_run(out)
    assert [e.index for e in run.executions] == [0, 1, 2]
    base, first = run.executions[0].attrs, run.executions[1].attrs
    assert base["admissible"] and not first["admissible"]
    assert first["saturated_samples"] > 0
    assert list(first["saturated_samples_per_joint"] > 0) == [False, True] + [False] * 4
    text = " ".join(result.output.split())
    assert "not physically admissible: execution(s) 1" in text


@pytest.mark.slow
def test_a_saturating_execution_stops_the_run_under_the_stop_guard(tmp_path: Path) -> None:
    file = experiment(tmp_path, LOW_JOINT_2, '\n[guard]\nlimits = "stop"\n')
    out = tmp_path / "stop.h5"
    result = runner.invoke(app, ["learn", str(file), "-o", str(out)])
    assert result.exit_code == 3, result.output
    text = " ".join(result.output.split())
    assert (
        "execution 1: not admissible: joint_2 demanded torque beyond its effort limit 400" in text
    )
    run = read_run(out)
    assert run.attrs["status"] == "diverged"
    assert [e.index for e in run.executions] == [0, 1]  # the baseline and the saturating one
    assert run.executions[0].attrs["diverged"] == ""
    assert run.executions[1].attrs["diverged"].startswith("not admissible: joint_2")


@pytest.mark.slow
def test_with_every_limit_at_inf_a_run_is_bit_identical_to_one_within_its_limits(tmp_path: Path):
    # Case 1 with two iterations stays within the URDF limits, so removing them changes nothing.
    out_a, out_b = tmp_path / "a.h5", tmp_path / "b.h5"
    a = tmp_path / "a"
    b = tmp_path / "b"
    a.mkdir()
    b.mkdir()
    for folder, extra, out in ((a, "", out_a), (b, UNLIMITED, out_b)):
        result = runner.invoke(app, ["learn", str(experiment(folder, extra)), "-o", str(out)])
        assert result.exit_code == 0, result.output
    for ea, eb in zip(read_run(out_a).executions, read_run(out_b).executions, strict=True):
        assert ea.attrs["admissible"]
        for name in ("y", "q", "qdot", "tau", "tau_demand", "r", "r_next", "eps"):
            assert ea.signal(name).tobytes() == eb.signal(name).tobytes(), name
