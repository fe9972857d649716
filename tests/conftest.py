"""Shared fixtures: the standard robot and the paper's path, built once per test session."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ilccf_cli.path import DesiredPath, build_path, circle_from, contour_task, scurve
from ilccf_cli.robot import Robot, load_model

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
SEED_Q = np.array([-0.011, -1.415, 0.632, 0.0, -0.787, 0.0])


@pytest.fixture(scope="session")
def robot() -> Robot:
    return Robot(load_model(CONFIGS / "robots" / "ra610.urdf"), "tool")


@pytest.fixture(scope="session")
def paper_path(robot: Robot) -> DesiredPath:
    circle = circle_from(np.array([14.14214, 1278.14214, 153.0]) * 1e-3, 0.02, np.ones(3))
    task = contour_task(circle, np.array([0.0, 0.0, -1.0]), 0.0, robot.m)
    feedrate = scurve(circle.circumference, 0.1, 0.3, 1.485, 1e-3)
    return build_path(robot, task, feedrate, SEED_Q)
