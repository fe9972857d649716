"""Path: feedrate limits, inverse kinematics round trips, contour error and its Jacobian."""

from __future__ import annotations

import numpy as np
import pytest

from ilccf_cli.errors import InputError
from ilccf_cli.path import (
    DesiredPath,
    build_path,
    circle_from,
    contour_errors,
    contour_task,
    jacobian_rank,
    reported_errors,
    scurve,
)
from ilccf_cli.robot import Robot

from .conftest import SEED_Q


def test_scurve_respects_limits_covers_length_and_rests_at_both_ends() -> None:
    length = 2 * np.pi * 0.02
    f = scurve(length, 0.1, 0.3, 1.485, 1e-3)
    assert f.samples == 1792
    assert f.period == pytest.approx(1.792, abs=1e-12)
    assert f.s[0] == 0.0 and f.s[-1] == length
    assert f.v[0] == f.v[-1] == 0.0 and f.a[0] == f.a[-1] == 0.0
    assert np.all(np.diff(f.s) >= 0.0)
    assert np.max(np.abs(f.v)) <= 0.1 * (1 + 1e-9)
    assert np.max(np.abs(f.a)) <= 0.3 * (1 + 1e-9)
    assert np.max(np.abs(f.jerk())) <= 1.485 * (1 + 1e-9)
    # The speed is the derivative of the arc length (trapezoid of v over each sample).
    np.testing.assert_allclose(np.diff(f.s), 0.5 * (f.v[1:] + f.v[:-1]) * 1e-3, atol=1e-9)


def test_scurve_rejects_non_positive_limits() -> None:
    with pytest.raises(InputError, match="a_max must be positive, found 0.0"):
        scurve(0.1, 0.1, 0.0, 1.0, 1e-3)


@pytest.mark.slow
def test_desired_path_has_zero_contour_error(robot: Robot, paper_path: DesiredPath) -> None:
    path = paper_path
    assert np.max(path.ik_residual) < 1e-10
    eps, _ = contour_errors(robot, path.task, path.q, path.P, path.tangent)
    assert np.max(np.abs(eps)) < 1e-10
    e_pos_mm, e_ori = reported_errors(robot, path.task, path.q)
    assert np.max(e_pos_mm) < 1e-9
    assert np.max(e_ori) < 1e-10
    assert np.all((path.q >= robot.lower) & (path.q <= robot.upper))
    assert np.max(np.abs(np.diff(path.q, axis=0))) < 1e-3  # continuous from sample to sample


def test_contour_jacobian_matches_finite_differences(robot: Robot, paper_path: DesiredPath) -> None:
    rng = np.random.default_rng(3)
    task = paper_path.task
    h = 1e-7
    for _ in range(10):
        k = int(rng.integers(paper_path.samples))
        q = paper_path.q[k] + rng.normal(scale=0.05, size=6)
        Pd, t = paper_path.P[k], paper_path.tangent[k]
        _, J = task.error(robot.kinematics(q), q, Pd, t)
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = h
            ep, _ = task.error(robot.kinematics(q + dq), q + dq, Pd, t)
            em, _ = task.error(robot.kinematics(q - dq), q - dq, Pd, t)
            np.testing.assert_allclose(J[:, i], (ep - em) / (2 * h), rtol=1e-6, atol=1e-9)


def test_position_contour_error_matches_eps_to_first_order(
    robot: Robot, paper_path: DesiredPath
) -> None:
    rng = np.random.default_rng(4)
    task = paper_path.task
    for scale in (1e-5, 1e-6):
        for k in rng.integers(paper_path.samples, size=5):
            q = paper_path.q[k] + rng.normal(scale=scale, size=6)
            eps, _ = task.error(robot.kinematics(q), q)
            e_mm, _ = reported_errors(robot, task, q[None])
            # radial error ~ eps_p1 / 2R, axial error = eps_p2
            first_order = np.hypot(eps[0] / (2 * task.circle.radius), eps[1]) * 1e3
            assert e_mm[0] == pytest.approx(first_order, rel=50 * scale)


@pytest.mark.slow
def test_ik_round_trip_on_seeded_random_circles(robot: Robot) -> None:
    rng = np.random.default_rng(5)
    centre = np.array([14.14214, 1278.14214, 153.0]) * 1e-3
    for _ in range(4):
        c = centre + rng.uniform([-0.1, -0.1, -0.05], [0.1, 0.03, 0.1])
        normal = np.array([0.0, 0.0, 1.0]) + rng.uniform(-1.0, 1.0, size=3)
        circle = circle_from(c, rng.uniform(0.01, 0.04), normal)
        task = contour_task(circle, np.array([0.0, 0.0, -1.0]), rng.uniform(-0.5, 0.5), robot.m)
        feedrate = scurve(circle.circumference, 0.1, 0.3, 1.5, 1e-2)
        path = build_path(robot, task, feedrate, SEED_Q)
        for q, P in zip(path.q, path.P, strict=True):
            position, R = robot.tool_pose(q)
            np.testing.assert_allclose(position, P, atol=1e-11)
            np.testing.assert_allclose(R[:, 2], task.tool_axis, atol=1e-11)
            assert q[5] == pytest.approx(task.q6, abs=1e-11)


def test_unreachable_path_names_the_sample(robot: Robot) -> None:
    circle = circle_from(np.array([0.0, 3.0, 0.2]), 0.02, np.ones(3))
    task = contour_task(circle, np.array([0.0, 0.0, -1.0]), 0.0, robot.m)
    feedrate = scurve(circle.circumference, 0.1, 0.3, 1.5, 1e-2)
    with pytest.raises(
        InputError, match=r"path sample 0 is out of reach .*P = \(-8.165, 2991.835, 216.330\) mm"
    ):
        build_path(robot, task, feedrate, SEED_Q)


def test_jacobian_rank_names_dependent_components() -> None:
    names = ("eps_p1", "eps_p2", "eps_o1", "eps_o2", "eps_q6")
    J = np.eye(5, 6)[None].copy()
    J[0, 4] = J[0, 2]  # eps_q6 row equals eps_o1 row
    with pytest.raises(InputError, match="components eps_o1, eps_q6 are dependent"):
        jacobian_rank(J, names)
    J0 = np.eye(5, 6)[None].copy()
    J0[0, 3] = 0.0
    with pytest.raises(InputError, match="eps_o2 has zero gradient"):
        jacobian_rank(J0, names)


def test_batch_contour_errors_equal_the_per_sample_reference(
    robot: Robot, paper_path: DesiredPath
) -> None:
    rng = np.random.default_rng(6)
    q = paper_path.q[::50] + rng.normal(scale=1e-3, size=paper_path.q[::50].shape)
    Pd, t = paper_path.P[::50], paper_path.tangent[::50]
    for tangential in (False, True):
        batch_eps, batch_J = contour_errors(
            robot, paper_path.task, q, Pd if tangential else None, t if tangential else None
        )
        for k, qk in enumerate(q):
            eps, J = paper_path.task.error(
                robot.kinematics(qk),
                qk,
                Pd[k] if tangential else None,
                t[k] if tangential else None,
            )
            np.testing.assert_allclose(batch_eps[k], eps, rtol=1e-13, atol=1e-16)
            np.testing.assert_allclose(batch_J[k], J, rtol=1e-12, atol=1e-15)
