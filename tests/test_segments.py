"""Path segments and the local contour error: geometry, joins, the circle's two forms, Jacobians."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from ilccf_cli.config import load_experiment
from ilccf_cli.errors import InputError
from ilccf_cli.path import (
    arc_from_center,
    arc_through,
    blended_polyline,
    chain,
    circle_from,
    contour_errors,
    contour_errors_from_poses,
    contour_task,
    line,
    spline_through,
)
from ilccf_cli.robot import Robot
from ilccf_cli.scenario._build import build_scenario

from .conftest import CONFIGS

MM = 1e-3
SQUARE = [
    np.array(p) * MM for p in ([0, -25, 0], [25, -25, 0], [25, 25, 0], [-25, 25, 0], [-25, -25, 0])
] + [np.array([0, -25, 0]) * MM]


def test_rounded_square_has_four_40_mm_lines_and_four_quarter_arcs() -> None:
    pieces = blended_polyline(SQUARE, 5 * MM)
    curve = chain([(f"piece {i}", p) for i, p in enumerate(pieces)])
    assert curve.length == pytest.approx((4 * 40 + 2 * np.pi * 5) * MM, rel=1e-12)
    assert [type(p).__name__ for p in pieces] == ["Line", "Arc"] * 4 + ["Line"]
    s = np.linspace(0, curve.length, 20001)
    t = curve.tangent(s)
    assert np.max(np.linalg.norm(np.diff(t, axis=0), axis=1)) < 1e-2  # G1: no kink anywhere
    P = curve.point(s)
    assert np.max(np.abs(P[:, :2])) <= 25 * MM + 1e-12  # inside the square ...
    corner = np.array([25, 25]) * MM
    assert np.min(np.linalg.norm(P[:, :2] - corner, axis=1)) == pytest.approx(
        (np.sqrt(2) - 1) * 5 * MM, rel=1e-6
    )  # ... and the corner is cut by the 5 mm arc


def test_arc_through_three_points_equals_the_arc_about_its_centre() -> None:
    a, p, b = np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([-1.0, 0, 0])
    through = arc_through(a, p, b)
    about = arc_from_center(a, b, np.zeros(3), np.array([0, 0, 1.0]))
    s = np.linspace(0, np.pi, 7)
    assert through.length == pytest.approx(np.pi)
    assert np.allclose(through.point(s), about.point(s), atol=1e-12)


def test_periodic_spline_passes_through_its_points_and_closes() -> None:
    t = np.linspace(0, 2 * np.pi, 17)
    points = np.stack([np.sin(t), np.sin(t) * np.cos(t), 0 * t], axis=1) * 25 * MM
    points[-1] = points[0]
    spline = spline_through(list(points))
    assert np.allclose(spline.point(np.array([0.0, spline.length])), points[[0, 0]], atol=1e-9)
    assert np.allclose(
        spline.tangent(np.array([0.0]))[0], spline.tangent(np.array([spline.length]))[0]
    )


def test_segment_that_does_not_join_the_previous_one_is_refused_by_name() -> None:
    first = line(np.zeros(3), np.array([1.0, 0, 0]))
    second = line(np.array([1.0, 0.001, 0]), np.array([2.0, 0.001, 0]))
    with pytest.raises(InputError, match=r"segments\[1\] .*does not join segments\[0\]"):
        chain([("segments[0]", first), ("segments[1]", second)])


def test_corner_without_a_blend_is_refused() -> None:
    first = line(np.zeros(3), np.array([1.0, 0, 0]))
    second = line(np.array([1.0, 0, 0]), np.array([1.0, 1.0, 0]))
    with pytest.raises(InputError, match="turns by 90 deg .*blend_radius_mm"):
        chain([("a", first), ("b", second)])


def test_blend_radius_larger_than_a_segment_allows_is_refused() -> None:
    with pytest.raises(
        InputError,
        match=r"blend radius 30 mm is too large for line 0 \(points 0 to 1, 25 mm long\)",
    ):
        blended_polyline(SQUARE, 30 * MM)


@pytest.mark.slow
def test_local_and_sphere_plane_forms_agree_to_first_order_on_a_circle() -> None:
    """eps_p1 = -2 R eps_n + O(|delta|^2) and eps_p2 = eps_b on a circle of radius R."""
    R = 20 * MM
    centre = np.array([0.1, 0.2, 0.3])
    normal = np.array([1.0, 1.0, 1.0]) / np.sqrt(3)
    circle = circle_from(centre, R, normal)
    start = circle.point(np.array([0.0]))[0]
    curve = chain([("circle", arc_from_center(start, start, centre, normal))])
    axis = np.array([0, 0, -1.0])
    sphere = contour_task(circle, axis, 0.0, 3, (2,))
    local = contour_task(curve, axis, 0.0, 3, (2,))
    rng = np.random.default_rng(0)
    N = 200
    s = rng.uniform(0.005, curve.length - 0.005, N)
    for size in (1e-4, 1e-5):
        delta = rng.standard_normal((N, 3)) * size
        P = curve.point(s) + delta
        q = np.zeros((N, 3))
        Rm = np.broadcast_to(np.eye(3), (N, 3, 3))
        J6 = np.broadcast_to(np.vstack([np.eye(3), np.zeros((3, 3))]), (N, 6, 3))
        e_sphere, _ = contour_errors_from_poses(sphere, q, P, Rm, J6)
        e_local, _ = contour_errors_from_poses(local, q, P, Rm, J6, s_desired=s)
        residual = e_sphere[:, 0] - (-2 * R * e_local[:, 0])
        # residual = |P - C|^2 exactly (C the foot point), at most |delta|^2: second order.
        assert np.all(residual >= -1e-15)
        assert np.all(residual <= np.sum(delta**2, axis=1) * (1 + 1e-6) + 1e-15)
        assert np.allclose(e_sphere[:, 1], e_local[:, 1], atol=1e-10)


@pytest.fixture(scope="module")
def square(tmp_path_factory: pytest.TempPathFactory):
    configs = tmp_path_factory.mktemp("c") / "configs"
    shutil.copytree(CONFIGS, configs)
    loaded = load_experiment(configs / "experiments/square_r5_case1_fixed_rho025.toml")
    return build_scenario(loaded)


@pytest.mark.slow
def test_local_contour_jacobian_matches_finite_differences_on_the_robot(square) -> None:
    robot: Robot = square.true_robot
    path = square.path
    task = path.task
    rng = np.random.default_rng(1)
    for k in (10, 600, 1541, 2200, 3300):  # on lines, at a line-arc joint, on arcs
        q = path.q[k] + rng.standard_normal(6) * 1e-5  # about 10 um off the path
        args = (path.P[k : k + 1], path.tangent[k : k + 1], path.theta[k : k + 1])
        eps, J = contour_errors(robot, task, q[None], *args)
        h = 1e-7
        fd = np.empty_like(J[0])
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = h
            up, _ = contour_errors(robot, task, (q + dq)[None], *args)
            down, _ = contour_errors(robot, task, (q - dq)[None], *args)
            fd[:, j] = (up[0] - down[0]) / (2 * h)
        # eps_n, eps_b and the orientation rows: exact gradients (n, b at the foot point).
        assert np.allclose(fd[:5], J[0, :5], atol=1e-6, rtol=1e-4), (k, fd - J[0])
        # eps_t = s* - s(k): its gradient is t / (1 - kappa n.(P - C)), t on the curve; 10 um
        # off a 5 mm arc that is 0.2 % more than t.
        assert np.allclose(fd[5], J[0, 5], atol=1e-6, rtol=3e-3), (k, fd - J[0])


@pytest.mark.slow
def test_square_frame_is_continuous_through_lines_and_arcs(square) -> None:
    n, b = square.path.frame
    assert np.allclose(b, [0, 0, 1])  # planar: the binormal is the plane's normal
    assert np.max(np.linalg.norm(np.diff(n, axis=0), axis=1)) < 0.02


def test_path_segments_config_errors_name_the_segment(tmp_path: Path) -> None:
    configs = tmp_path / "configs"
    shutil.copytree(CONFIGS, configs)
    file = configs / "paths/square_r5.toml"
    file.write_text(file.read_text().replace("blend_radius_mm = 5.0", "blend_radius_mm = 40.0"))
    with pytest.raises(InputError, match=r"segments\[0\] \(polyline\): blend radius 40 mm"):
        build_scenario(load_experiment(configs / "experiments/square_r5_case1_fixed_rho025.toml"))


BROKEN = """sample_time_s = 0.001

[[segments]]
kind = "line"
start_mm = [0.0, 1253.0, 153.0]
end_mm = [30.0, 1253.0, 153.0]

[[segments]]
kind = "line"
start_mm = [30.0, 1254.0, 153.0]
end_mm = [60.0, 1254.0, 153.0]

[feedrate]
v_max_mm_s = 50.0
a_max_mm_s2 = 300.0
j_max_mm_s3 = 1485.0

[ik]
seed_rad = [-0.011, -1.415, 0.632, 0.0, -0.787, 0.0]
"""


@pytest.mark.slow
def test_validate_says_in_one_line_which_segment_does_not_join(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from ilccf_cli.cli import app

    configs = tmp_path / "configs"
    shutil.copytree(CONFIGS, configs)
    (configs / "paths/square_r5.toml").write_text(BROKEN)
    result = CliRunner().invoke(
        app, ["validate", str(configs / "experiments/square_r5_case1_fixed_rho025.toml")]
    )
    assert result.exit_code == 2
    lines = [line for line in result.output.splitlines() if line.strip()]
    text = " ".join(result.output.split())
    assert "segments[1] (line) does not join segments[0] (line)" in text and "1 mm from" in text
    assert len(lines) <= 3  # one message (wrapped by the terminal width at most)


# --- a tool axis interpolated between keys (slerp) -------------------------------------------
KEYS = (
    np.array([0.0, 0.5, 1.0]),
    np.array([[0.0, 0.0, -1.0], [np.sin(0.2), 0.0, -np.cos(0.2)], [0.0, 0.0, -1.0]]),
)


def test_slerp_axes_pass_through_the_keys_on_great_circles_and_stop_turning_at_them() -> None:
    from ilccf_cli.path import check_keys, slerp_axes

    at, axes = check_keys(*KEYS)
    x = np.linspace(0.0, 1.0, 2001)
    O = slerp_axes(x, at, axes)
    assert np.allclose(np.linalg.norm(O, axis=1), 1.0)
    assert np.allclose(slerp_axes(at, at, axes), axes, atol=1e-15)
    assert np.allclose(O[:, 1], 0.0)  # on the great circle through the keys (the x-z plane)
    angle = np.arctan2(O[:, 0], -O[:, 2])
    assert angle[500] == pytest.approx(0.1, abs=1e-12)  # halfway: half the angle (smoothstep 1/2)
    rate = np.diff(angle) / np.diff(x)
    assert abs(rate[0]) < 1e-2 and abs(rate[999]) < 1e-2 and abs(rate[-1]) < 1e-2  # at the keys
    assert np.all(np.diff(angle[:1001]) >= -1e-15)  # monotone between two keys


def test_orientation_keys_that_do_not_run_from_0_to_1_or_turn_back_are_refused() -> None:
    from ilccf_cli.path import check_keys

    with pytest.raises(InputError, match="'at' to run from 0 to 1, strictly increasing"):
        check_keys(np.array([0.0, 0.7, 0.6, 1.0]), np.ones((4, 3)))
    with pytest.raises(InputError, match=r"keys\[0\] and keys\[1\]: opposite tool axes"):
        check_keys(np.array([0.0, 1.0]), np.array([[0, 0, 1.0], [0, 0, -1.0]]))


TILT = """[orientation]
q6_rad = 0.0
keys = [
    { at = 0.0, tool_axis = [0.0, 0.0, -1.0] },
    { at = 0.5, tool_axis = [0.19867, 0.0, -0.98007] },
    { at = 1.0, tool_axis = [0.0, 0.0, -1.0] },
]"""


@pytest.fixture(scope="module")
def tilted(tmp_path_factory: pytest.TempPathFactory):
    configs = tmp_path_factory.mktemp("t") / "configs"
    shutil.copytree(CONFIGS, configs)
    file = configs / "paths/square_r5.toml"
    text = file.read_text()
    file.write_text(text.replace("[orientation]\ntool_axis = [0.0, 0.0, -1.0]\nq6_rad = 0.0", TILT))
    return build_scenario(
        load_experiment(configs / "experiments/square_r5_case1_fixed_rho025.toml")
    )


@pytest.mark.slow
def test_path_with_key_axes_is_solved_with_the_interpolated_axis_at_every_sample(tilted) -> None:
    path, robot = tilted.path, tilted.true_robot
    assert path.axis is not None and path.axis.shape == path.P.shape
    for k in range(0, len(path.q), 300):
        P, R = robot.tool_pose(path.q[k])
        assert np.allclose(R[:, 2], path.axis[k], atol=1e-10) and np.allclose(P, path.P[k])
    k_mid = int(np.argmin(np.abs(path.theta - 0.5 * path.theta[-1])))
    assert np.degrees(np.arccos(-path.axis[k_mid, 2])) == pytest.approx(11.46, abs=0.01)


@pytest.mark.slow
def test_orientation_rows_against_key_axes_match_finite_differences(tilted) -> None:
    path, robot, task = tilted.path, tilted.true_robot, tilted.path.task
    k = 2100
    q = path.q[k] + np.random.default_rng(2).standard_normal(6) * 1e-5
    args = dict(s_desired=path.theta[k : k + 1], axes=path.axis[k : k + 1])
    eps, J = contour_errors(robot, task, q[None], path.P[k : k + 1], None, **args)
    h = 1e-7
    fd = np.empty_like(J[0])
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        up, _ = contour_errors(robot, task, (q + dq)[None], path.P[k : k + 1], None, **args)
        down, _ = contour_errors(robot, task, (q - dq)[None], path.P[k : k + 1], None, **args)
        fd[:, j] = (up[0] - down[0]) / (2 * h)
    assert np.allclose(fd, J[0], atol=1e-6, rtol=1e-4)
    assert abs(eps[0, 2]) < 1e-3 and abs(eps[0, 3]) < 1e-3  # small: q is near the path


def test_tool_axis_and_keys_together_are_refused(tmp_path: Path) -> None:
    configs = tmp_path / "configs"
    shutil.copytree(CONFIGS, configs)
    file = configs / "paths/square_r5.toml"
    file.write_text(file.read_text().replace("q6_rad = 0.0", TILT.split("\n", 1)[1], 1))
    with pytest.raises(InputError, match="expected either tool_axis or keys, found both"):
        load_experiment(configs / "experiments/square_r5_case1_fixed_rho025.toml")
