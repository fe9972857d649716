"""The desired path of an execution: feedrate, points, tangents and joint angles per sample."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ilccf_cli.path._circle import Circle
from ilccf_cli.path._contour import ContourTask
from ilccf_cli.path._feedrate import Feedrate
from ilccf_cli.path._ik import path_ik
from ilccf_cli.path._orientation import slerp_axes
from ilccf_cli.path._segments import local_frames
from ilccf_cli.robot import Robot

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DesiredPath:
    """Desired signals at samples k = 0..T (arrays of T + 1 rows).

    Attributes
    ----------
    task : the contour constraints.
    feedrate : the arc-length profile.
    theta : (T + 1,) circle angle, rad (arc length over the radius; for a curve: its arc length,
        m).
    P : (T + 1, 3) desired tool position, m.
    tangent : (T + 1, 3) unit path tangent.
    q : (T + 1, m) desired joint positions q_d, rad (the first command r_0(k) = q_d(k)).
    ik_residual : (T + 1,) residual norm of the inverse kinematics.
    sigma_min : (T + 1,) smallest singular value of the row-normalised constraint Jacobian
        (the components without eps_t).
    normal, binormal : (T + 1, 3) local frame (n, b) for a curve's eps_n, eps_b; None for the
        circle.
    axis : (T + 1, 3) desired tool axis per sample when it is interpolated between keys; None
        when it is fixed (``task.tool_axis``).
    """

    task: ContourTask
    feedrate: Feedrate
    theta: FloatArray
    P: FloatArray
    tangent: FloatArray
    q: FloatArray
    ik_residual: FloatArray
    sigma_min: FloatArray
    normal: FloatArray | None = None
    binormal: FloatArray | None = None
    axis: FloatArray | None = None

    @property
    def axes(self) -> FloatArray:
        """(T + 1, 3) desired tool axis of every sample (the fixed one repeated, or ``axis``)."""
        if self.axis is not None:
            return self.axis
        return np.broadcast_to(self.task.tool_axis, (len(self.P), 3))

    @property
    def frame(self) -> tuple[FloatArray, FloatArray] | None:
        """(normal, binormal), each (T + 1, 3), for a curve; None for the circle."""
        if self.normal is None or self.binormal is None:
            return None
        return self.normal, self.binormal

    @property
    def samples(self) -> int:
        """Number of commands T of one execution."""
        return self.feedrate.samples

    @property
    def ts(self) -> float:
        """Sample time, s."""
        return self.feedrate.ts


def build_path(
    robot: Robot, task: ContourTask, feedrate: Feedrate, seed: FloatArray
) -> DesiredPath:
    """Sample the path along the feedrate, solve the inverse kinematics and check the rank.

    Raises InputError for a sample out of reach, outside the limits, or where the constraint
    Jacobian loses rank.
    """
    axis = None
    if task.axis_keys is not None:
        axis = slerp_axes(feedrate.s / feedrate.s[-1], *task.axis_keys)
    if task.circle is not None:
        circle: Circle = task.circle
        theta = feedrate.s / circle.radius
        P = circle.point(theta)
        tangent = circle.tangent(theta)
        q, residual, sigma = path_ik(robot, task, P, seed, axes=axis)
        return DesiredPath(task, feedrate, theta, P, tangent, q, residual, sigma, None, None, axis)
    curve = task.curve
    assert curve is not None  # a task has a circle or a curve
    s = feedrate.s
    P = curve.point(s)
    tangent = curve.tangent(s)
    normal, binormal = local_frames(tangent, P, curve.plane_normal())
    q, residual, sigma = path_ik(robot, task, P, seed, s_desired=s, axes=axis)
    return DesiredPath(task, feedrate, s, P, tangent, q, residual, sigma, normal, binormal, axis)
