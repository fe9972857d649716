"""Any arm: locked, mimic and continuous joints, held joints, package:// URDFs, shipped arms."""

from __future__ import annotations

import shutil
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from typer.testing import CliRunner

from ilccf_cli.analysis._timing import TimingInputs, _sample_work
from ilccf_cli.cli import app
from ilccf_cli.config import load_experiment
from ilccf_cli.config._load import resolve_urdf
from ilccf_cli.errors import InputError
from ilccf_cli.path import circle_from, contour_task, solve_pose
from ilccf_cli.plant import PinocchioPlant as Plant
from ilccf_cli.plant._measurement import IdealMeasurement
from ilccf_cli.robot import Robot, load_arm
from ilccf_cli.scenario._build import build_scenario
from ilccf_cli.storage import read_run

from .conftest import CONFIGS

ROBOTS = "package://example-robot-data/robots/"
runner = CliRunner()


def urdf(path: str) -> Path:
    return resolve_urdf(CONFIGS / "robots/ur5.toml", ROBOTS + path)


KINOVA = "kinova_description/robots/kinova.urdf"  # j2s6s200: joints 1, 4, 6 are continuous
PANDA = "panda_description/urdf/panda.urdf"  # 7 arm joints, 2 fingers (finger_joint2 mimics)


# --- URDFs -------------------------------------------------------------------------------------
def test_package_address_resolves_to_a_file_of_the_installed_distribution() -> None:
    file = urdf("ur_description/urdf/ur5_robot.urdf")
    assert file.is_file() and "example-robot-data" in str(file)


def test_package_address_of_a_missing_distribution_names_it() -> None:
    with pytest.raises(InputError, match="'no-such-dist', which is not installed"):
        resolve_urdf(CONFIGS / "robots/ur5.toml", "package://no-such-dist/a.urdf")


def test_continuous_joints_load_with_one_unwrapped_coordinate_each() -> None:
    model, locked = load_arm(urdf(KINOVA))
    assert (model.nq, model.nv) == (9, 6) and locked == {}
    robot = Robot(model, "j2s6s200_end_effector")
    assert robot.m == 6 and robot.continuous == (0, 3, 5)
    assert np.all(np.isinf(robot.lower[[0, 3, 5]])) and np.all(np.isfinite(robot.lower[[1, 2, 4]]))
    q = np.array([7.0, 2.0, 3.0, -8.0, 2.5, 0.3])  # unwrapped: 7 rad is one turn and a bit
    x = robot.configuration(q)
    assert np.allclose(x[0:2], [np.cos(7.0), np.sin(7.0)])
    P, _ = robot.tool_pose(q)
    P_wrapped, _ = robot.tool_pose(q - np.array([2 * np.pi, 0, 0, -4 * np.pi, 0, 0]))
    assert np.allclose(P, P_wrapped, atol=1e-12)
    rows = np.array([q, q + 0.1, q - 0.2])
    Ps, Rs = robot.tool_poses(rows)  # the batch gives pinocchio the configuration too
    for k, qk in enumerate(rows):
        assert np.array_equal(Ps[k], robot.tool_pose(qk)[0])
        assert np.array_equal(Rs[k], robot.tool_pose(qk)[1])


def test_integrate_and_difference_of_pinocchio_are_plain_arithmetic_in_joint_coordinates() -> None:
    """The plant's RK4 (q + h v) and velocity by difference are pinocchio's, continuous or not."""
    robot = Robot(load_arm(urdf(KINOVA))[0], "j2s6s200_end_effector")
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-4.0, 4.0, 6)
        dq = rng.uniform(-1.0, 1.0, 6)
        x = pin.integrate(robot.model, robot.configuration(q), dq)
        assert np.allclose(x, robot.configuration(q + dq), atol=1e-14)
        d = pin.difference(robot.model, robot.configuration(q), robot.configuration(q + dq))
        assert np.allclose(d, dq, atol=1e-12)


def test_plant_runs_an_arm_with_continuous_joints_and_holds_a_pose() -> None:
    model, _ = load_arm(urdf(KINOVA))
    robot = Robot(model, "j2s6s200_end_effector")
    kp = np.full(6, 400.0)
    kd = np.full(6, 40.0)
    q0 = np.array([7.0, 2.0, 3.0, -8.0, 2.5, 0.3])
    r = np.tile(q0 + 0.01, (200, 1))
    out = Plant(robot, robot, kp, kd, 1e-3).run(r, q0, np.zeros(6), IdealMeasurement())
    assert np.all(np.isfinite(out.q)) and np.allclose(out.q[-1], q0 + 0.01, atol=1e-3)


def test_check_timing_servo_gives_pinocchio_the_configuration_of_continuous_joints() -> None:
    # The timed servo is the plant's: RNEA on (cos, sin) of a continuous joint, not its angle.
    model, _ = load_arm(urdf(KINOVA))
    robot = Robot(model, "j2s6s200_end_effector")
    q = np.tile(np.array([7.0, 2.0, 3.0, -8.0, 2.5, 0.3]), (3, 1))
    kp, kd = np.full(6, 400.0), np.full(6, 40.0)
    task = SimpleNamespace(held=(), local=False, error=None)  # the servo needs none of them
    regulator = SimpleNamespace(evaluate_one=None)
    fields: list[Any] = [robot, robot, task, None, regulator, q, 0 * q, q[:2] + 0.01, kp, kd]
    inputs = TimingInputs(*fields)
    servo = _sample_work(inputs, np.zeros((2, 6)))[3]
    servo(0)  # raised ValueError (9 coordinates expected, 6 given) before
    u = kp * ((q[1] + 0.01) - q[1]) - kd * np.zeros(6)  # the servo's u = Kp (r - q) - Kd qdot
    expected = pin.rnea(model, model.createData(), robot.configuration(q[1]), np.zeros(6), u)
    assert np.array_equal(robot.data.tau, expected)


def test_mimic_joint_whose_leader_moves_is_refused_by_name() -> None:
    with pytest.raises(InputError, match="'panda_finger_joint2' mimics 'panda_finger_joint1'"):
        load_arm(urdf(PANDA))


def test_locking_the_leader_locks_its_mimic_joint_too() -> None:
    model, locked = load_arm(urdf(PANDA), {"panda_finger_joint1": 0.01})
    assert model.nv == 7 and locked == {"panda_finger_joint1": 0.01, "panda_finger_joint2": 0.01}
    assert [model.names[i] for i in range(1, 8)] == [f"panda_joint{i}" for i in range(1, 8)]


def test_locked_joint_the_urdf_does_not_have_is_named_with_a_suggestion() -> None:
    with pytest.raises(InputError, match="locked joint 'panda_finger_joint3' .*did you mean"):
        load_arm(urdf(PANDA), {"panda_finger_joint3": 0.0})


def test_locked_value_outside_the_joint_limits_is_refused() -> None:
    with pytest.raises(InputError, match="locked joint 'panda_finger_joint1' = 0.5 is outside"):
        load_arm(urdf(PANDA), {"panda_finger_joint1": 0.5})


# --- held joints --------------------------------------------------------------------------------
@pytest.fixture
def configs(tmp_path: Path) -> Path:
    target = tmp_path / "configs"
    shutil.copytree(CONFIGS, target)
    return target


def edit(file: Path, old: str, new: str) -> None:
    text = file.read_text()
    assert old in text, f"{old!r} not in {file}"
    file.write_text(text.replace(old, new, 1))


def scenario_error(configs: Path, experiment: str) -> str:
    with pytest.raises(InputError) as info:
        build_scenario(load_experiment(configs / f"experiments/{experiment}.toml"))
    return " ".join(str(info.value).split())


def test_more_held_joints_than_the_redundancy_allows_is_one_line_error(configs: Path) -> None:
    edit(configs / "robots/panda.toml", '"panda_joint3", ', '"panda_joint2", "panda_joint3", ')
    message = scenario_error(configs, "panda_case1_fixed_rho025")
    assert "7 joints allow exactly 2 held joints" in message and "found 3" in message
    assert "\n" not in message


def test_seven_joints_without_held_joints_say_how_many_to_name(configs: Path) -> None:
    edit(configs / "robots/panda.toml", 'held_joints = ["panda_joint3", "panda_joint7"]', "")
    message = scenario_error(configs, "panda_case1_fixed_rho025")
    assert "7 joints need 2 held joints" in message and "held_joints" in message


def test_held_joint_that_is_not_a_joint_is_named(configs: Path) -> None:
    edit(configs / "robots/panda.toml", '"panda_joint3"', '"panda_joint33"')
    assert "'panda_joint33' is not a movable joint" in scenario_error(
        configs, "panda_case1_fixed_rho025"
    )


def test_held_values_need_one_entry_per_held_joint(configs: Path) -> None:
    edit(configs / "paths/panda_circle_r20.toml", "held_rad = [0.0, 0.7854]", "held_rad = [0.0]")
    assert "expected 2 entries (one per held joint" in scenario_error(
        configs, "panda_case1_fixed_rho025"
    )


def test_panda_ik_is_square_and_holds_joints_3_and_7() -> None:
    model, _ = load_arm(urdf(PANDA), {"panda_finger_joint1": 0.0})
    robot = Robot(model, "panda_hand_tcp")
    centre = np.array([0.45, 0.1, 0.35])
    circle = circle_from(centre, 0.02, np.ones(3))
    task = contour_task(circle, np.array([0, 0, -1.0]), np.array([0.0, 0.7854]), 7, (2, 6))
    P = circle.point(np.array([0.3]))[0]
    q, residual, J = solve_pose(robot, task, P, np.array([0.2, -0.28, 0, -2.3, 0, 2.0, 0.78]))
    assert residual < 1e-10 and J.shape == (6, 7)
    P_q, R_q = robot.tool_pose(q)
    assert np.allclose(P_q, P, atol=1e-10) and np.allclose(R_q[:, 2], [0, 0, -1], atol=1e-10)
    assert q[2] == pytest.approx(0.0, abs=1e-12) and q[6] == pytest.approx(0.7854, abs=1e-12)
    assert task.components(tangential=True) == (
        "eps_p1",
        "eps_p2",
        "eps_o1",
        "eps_o2",
        "eps_q3",
        "eps_q7",
        "eps_t",
    )


@pytest.mark.slow
def test_validate_prints_held_and_locked_joints_components_and_rank_of_h() -> None:
    result = runner.invoke(
        app, ["validate", str(CONFIGS / "experiments/panda_case1_fixed_rho025.toml")]
    )
    assert result.exit_code == 0, result.output
    out = " ".join(result.output.split())
    assert "held: panda_joint3, panda_joint7" in out
    assert "locked: panda_finger_joint1 = 0, panda_finger_joint2 = 0" in out
    assert "eps_p1, eps_p2, eps_o1, eps_o2, eps_q3, eps_q7, eps_t" in out
    assert "rank of H = J C B along the path: 7 of 7" in out


# --- shipped arms and paths, learnt in CI (standard_runs runs every configs/experiments file) ---
def rms(file: Path) -> list[float]:
    return [e.attrs["rms_position_mm"] for e in read_run(file).executions]


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    ["ur5_case1_fixed_rho025", "panda_case1_fixed_rho025", "square_r5_case1_fixed_rho025"],
)
def test_case1_design_converges_on_the_shipped_arms_and_the_rounded_square(
    standard_runs: dict[str, Path], name: str
) -> None:
    values = rms(standard_runs[name])
    assert read_run(standard_runs[name]).attrs["status"] == "complete"
    assert len(values) == 7
    # Each of the first four iterations removes most of the error, as rho = 0.25 predicts...
    for before, after in zip(values[:4], values[1:5], strict=True):
        assert after < 0.4 * before, values
    # ... and the best is at least 100 times below the baseline, near the encoder's floor.
    assert min(values) < values[0] / 100.0 and min(values) < 0.03, values


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ur5_case4_ilccfi", "panda_case4_ilccfi"])
def test_case4_runs_on_the_shipped_arms_and_its_error_falls_every_iteration(
    standard_runs: dict[str, Path], name: str
) -> None:
    values = rms(standard_runs[name])
    assert len(values) == 7 and all(b < a for a, b in zip(values, values[1:], strict=False))


@pytest.mark.slow
def test_rounded_square_baseline_error_is_largest_on_the_corner_arcs(
    standard_runs: dict[str, Path],
) -> None:
    """RMS over the corner arcs 5.59 mm against 4.60 mm on the lines (the maxima are alike)."""
    import h5py

    with h5py.File(standard_runs["square_r5_case1_fixed_rho025"], "r") as h5:
        P = h5["path/P"][1:]
        e = h5["executions/0/e_position"][()]
    arc = on_corner_arcs(P)
    assert 0.1 < arc.mean() < 0.2  # 4 x 7.85 mm of 191.4 mm, taken at the slow start and stop too
    assert np.sqrt(np.mean(e[arc] ** 2)) > 1.15 * np.sqrt(np.mean(e[~arc] ** 2))


def on_corner_arcs(P: np.ndarray) -> np.ndarray:
    """Samples of the square_r5 path on a corner blend: 20 mm from the centre on both axes."""
    d = np.abs(P[:, :2] - np.array([14.14214, 1278.14214]) * 1e-3)
    return (d[:, 0] > 0.020) & (d[:, 1] > 0.020)


FLOATING = """<robot name="float">
  <link name="base"/>
  <link name="body"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0"
    iyz="0"/></inertial></link>
  <joint name="free_base" type="floating"><parent link="base"/><child link="body"/></joint>
</robot>
"""


def test_unsupported_joint_is_refused_by_name_with_what_is_supported(tmp_path: Path) -> None:
    file = tmp_path / "float.urdf"
    file.write_text(FLOATING)
    with pytest.raises(
        InputError,
        match="joint 'free_base' is a JointModelFreeFlyer joint; "
        "ilccf supports revolute, prismatic and continuous joints",
    ):
        load_arm(file)


def test_every_held_joint_gets_the_q6_system_applied_to_its_own_error() -> None:
    from ilccf_cli.config._fuzzy import load_regulator
    from ilccf_cli.experiment import held_theta

    regulator = load_regulator(CONFIGS / "fuzzy/ilccfi_paper.toml")
    rng = np.random.default_rng(5)
    eps = rng.uniform(-1, 1, (50, 7)) * np.array([2.5e-5, 1.2e-3, 5e-5, 1.2e-3, 3.1e-4, 3e-4, 1])
    theta5 = regulator.evaluate(eps[:, :5]).theta
    theta = held_theta(regulator, eps, theta5, n_held=2)
    assert theta.shape == (50, 6) and np.array_equal(theta[:, :5], theta5)
    own = regulator.evaluate(np.hstack([eps[:, :4], eps[:, 5:6]])).theta[:, 4]
    assert np.array_equal(theta[:, 5], own)  # Table 3 on eps_q7, not a copy of rho_q3
    assert not np.allclose(theta[:, 5], theta[:, 4])
    assert held_theta(regulator, eps[:, :6], theta5, n_held=1) is theta5  # six joints: as before


@pytest.mark.slow
def test_designs_have_m_minus_1_or_m_components_on_the_panda(tmp_path: Path) -> None:
    from ilccf_cli.experiment import prepare

    loaded = load_experiment(CONFIGS / "experiments/panda_case1_fixed_rho025.toml")
    assert prepare(loaded).design.components == 7  # robust: 6 + eps_t, H is 7 x 7
    text = (CONFIGS / "experiments/case1_paper_design.toml").read_text()
    text = text.replace('"../robots/ra610.toml"', f'"{CONFIGS}/robots/panda.toml"')
    text = text.replace('"../paths/circle_r20.toml"', f'"{CONFIGS}/paths/panda_circle_r20.toml"')
    (tmp_path / "paper.toml").write_text(text)
    assert prepare(load_experiment(tmp_path / "paper.toml")).design.components == 6


#: RMS position contour error per execution of the RA610 circle before held joints, locked and
#: continuous joints and paths of segments existed (main at 0debc46): the generalisation kept every
#: dataset of the eight RA610 runs bit-identical; these two pin it (to 1e-12, for other BLAS).
RA610_BEFORE = {
    "case1_fixed_rho025": [
        5.017014440710252,
        1.6313491266115243,
        0.4769413786011019,
        0.12796029441746778,
        0.03621256660772296,
        0.018026071025656,
        0.015032688288468588,
    ],
    "case4_ilccfi": [
        5.017014440710252,
        2.4598415253050256,
        1.7847679652355015,
        1.3909131370819783,
        1.1088409831761357,
        0.8959690618923971,
        0.7362091912495573,
    ],
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(RA610_BEFORE))
def test_the_ra610_circle_gives_the_results_it_gave_before_any_arm(
    standard_runs: dict[str, Path], name: str
) -> None:
    assert rms(standard_runs[name]) == pytest.approx(RA610_BEFORE[name], rel=1e-12, abs=0)


@pytest.mark.slow
def test_rounded_square_with_a_tilting_tool_axis_converges(standard_runs) -> None:
    values = rms(standard_runs["square_r5_tilted_case1_fixed_rho025"])
    assert min(values) < values[0] / 100.0 and min(values) < 0.03, values
