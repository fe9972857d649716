"""Path: circle geometry, jerk-limited feedrate, inverse kinematics and the contour error."""

from ilccf_cli.path._circle import Circle, circle_from
from ilccf_cli.path._contour import (
    COMPONENT_UNITS,
    COMPONENTS,
    ContourTask,
    contour_errors,
    contour_errors_from_poses,
    contour_task,
    jacobian_rank,
    orientation_contour_error,
    position_contour_error,
    reported_errors,
)
from ilccf_cli.path._desired import DesiredPath, build_path
from ilccf_cli.path._feedrate import Feedrate, scurve
from ilccf_cli.path._ik import path_ik, solve_pose

__all__ = [
    "COMPONENTS",
    "COMPONENT_UNITS",
    "Circle",
    "ContourTask",
    "DesiredPath",
    "Feedrate",
    "build_path",
    "circle_from",
    "contour_errors",
    "contour_errors_from_poses",
    "contour_task",
    "jacobian_rank",
    "orientation_contour_error",
    "path_ik",
    "position_contour_error",
    "reported_errors",
    "scurve",
    "solve_pose",
]
