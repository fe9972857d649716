"""Path: circle and segment geometry, jerk-limited feedrate, inverse kinematics, contour error."""

from ilccf_cli.path._circle import Circle, circle_from
from ilccf_cli.path._contour import (
    COMPONENT_UNITS,
    COMPONENTS,
    ContourTask,
    component_unit,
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
from ilccf_cli.path._orientation import check_keys, slerp_axes
from ilccf_cli.path._segments import (
    Arc,
    Curve,
    Line,
    Piece,
    Spline,
    arc_from_center,
    arc_through,
    blended_polyline,
    chain,
    line,
    local_frames,
    spline_through,
)

__all__ = [
    "COMPONENTS",
    "COMPONENT_UNITS",
    "Arc",
    "Circle",
    "ContourTask",
    "Curve",
    "DesiredPath",
    "Feedrate",
    "Line",
    "Piece",
    "Spline",
    "arc_from_center",
    "arc_through",
    "blended_polyline",
    "build_path",
    "chain",
    "check_keys",
    "circle_from",
    "component_unit",
    "contour_errors",
    "contour_errors_from_poses",
    "contour_task",
    "jacobian_rank",
    "line",
    "local_frames",
    "orientation_contour_error",
    "path_ik",
    "position_contour_error",
    "reported_errors",
    "scurve",
    "slerp_axes",
    "solve_pose",
    "spline_through",
]
