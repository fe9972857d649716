"""The robot: pinocchio models of the true and the nominal arm, tool kinematics and dynamics.

Conventions: q, v, a, tau are arrays of shape (m,) in rad, rad/s, rad/s^2 and N m; positions of the
tool P are in metres in the base frame; the tool axis O is the unit z-axis of the tool frame.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ilccf_cli.errors import InputError
from ilccf_cli.robot._limits import JointLimits

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Kinematics:
    """Tool pose and Jacobian at one configuration.

    Attributes
    ----------
    P : (3,) tool position, m.
    R : (3, 3) tool orientation (columns: tool axes in the base frame).
    J : (6, m) base-frame Jacobian of the tool origin: rows 0-2 linear (m/rad), 3-5 angular.
    """

    P: FloatArray
    R: FloatArray
    J: FloatArray

    @property
    def Jv(self) -> FloatArray:  # noqa: N802 - named like the maths
        """(3, m) linear velocity Jacobian, m/rad."""
        return self.J[:3]

    @property
    def Jw(self) -> FloatArray:  # noqa: N802
        """(3, m) angular velocity Jacobian, 1."""
        return self.J[3:]


class Robot:
    """A pinocchio model with a tool frame; forward kinematics, Jacobians and rigid-body dynamics.

    Parameters
    ----------
    model : pinocchio.Model
        The kinematic tree with inertial parameters.
    tool_frame : str
        Name of the tool frame in ``model``.
    limits : JointLimits, optional
        Joint limits; default: those of ``model`` (the URDF's).
    """

    def __init__(
        self, model: pin.Model, tool_frame: str, limits: JointLimits | None = None
    ) -> None:
        if not model.existFrame(tool_frame):
            names = [f.name for f in model.frames if f.name != "universe"]
            close = difflib.get_close_matches(tool_frame, names, n=3, cutoff=0.5)
            hint = (
                f"did you mean {' or '.join(repr(c) for c in close)}?"
                if close
                else f"the model's {len(names)} frames include {', '.join(names[-5:])}"
            )
            raise InputError(f"tool frame '{tool_frame}' not in the model; {hint}")
        self.model = model
        self.data = model.createData()
        self.tool_frame = tool_frame
        self.tool_id = model.getFrameId(tool_frame)
        self.m = model.nv
        self.joint_names = tuple(model.names[i] for i in range(1, model.njoints))
        self.limits = limits if limits is not None else JointLimits.from_model(model)

    @property
    def lower(self) -> FloatArray:
        """(m,) lower joint position limits, rad."""
        return self.limits.lower

    @property
    def upper(self) -> FloatArray:
        """(m,) upper joint position limits, rad."""
        return self.limits.upper

    # --- kinematics -----------------------------------------------------------------------------
    def tool_pose(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Return the tool position P (3,) in m and orientation R (3, 3) at q."""
        pin.framesForwardKinematics(self.model, self.data, q)
        placement = self.data.oMf[self.tool_id]
        return placement.translation.copy(), placement.rotation.copy()

    def kinematics(self, q: FloatArray) -> Kinematics:
        """Return the tool pose and its base-frame Jacobians at q."""
        J = pin.computeFrameJacobian(
            self.model, self.data, q, self.tool_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        placement = self.data.oMf[self.tool_id]
        return Kinematics(placement.translation.copy(), placement.rotation.copy(), J)

    def kinematics_batch(self, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Tool positions P (N, 3), orientations R (N, 3, 3) and Jacobians J (N, 6, m) at q (N, m).

        The same quantities as :meth:`kinematics`, one configuration after the other, gathered
        into arrays for vectorised use.
        """
        N = len(q)
        P = np.empty((N, 3))
        R = np.empty((N, 3, 3))
        J = np.empty((N, 6, self.m))
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for k in range(N):
            J[k] = pin.computeFrameJacobian(self.model, self.data, q[k], self.tool_id, frame)
            placement = self.data.oMf[self.tool_id]
            P[k] = placement.translation
            R[k] = placement.rotation
        return P, R, J

    # --- dynamics -------------------------------------------------------------------------------
    def rnea(self, q: FloatArray, v: FloatArray, a: FloatArray) -> FloatArray:
        """Inverse dynamics M(q) a + C(q, v) + G(q), N m."""
        return pin.rnea(self.model, self.data, q, v, a).copy()

    def aba(self, q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
        """Forward dynamics: joint accelerations (m,) for torques tau."""
        return pin.aba(self.model, self.data, q, v, tau).copy()

    def mass_matrix(self, q: FloatArray) -> FloatArray:
        """Joint-space inertia matrix M(q), (m, m), symmetric."""
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    def nonlinear_effects(self, q: FloatArray, v: FloatArray) -> FloatArray:
        """C(q, v) + G(q), N m."""
        return pin.nonLinearEffects(self.model, self.data, q, v).copy()


def load_model(urdf: Path) -> pin.Model:
    """Build a pinocchio model from a URDF file; a file that does not parse is an InputError."""
    if not urdf.is_file():
        raise InputError(f"{urdf}: URDF file not found")
    try:
        model = pin.buildModelFromUrdf(str(urdf))
    except (RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"{urdf}: URDF does not parse: {first}") from None
    if model.nv == 0:
        raise InputError(f"{urdf}: URDF has no movable joint")
    if model.nq != model.nv:
        raise InputError(
            f"{urdf}: expected revolute or prismatic joints only (nq = nv), found nq = "
            f"{model.nq}, nv = {model.nv}"
        )
    return model


def perturbed_model(
    model: pin.Model, rule: str, delta: float, rng: np.random.Generator | None = None
) -> pin.Model:
    """Return a copy of ``model`` whose inertial parameters differ by the uncertainty rule.

    Parameters
    ----------
    model : pinocchio.Model
        The true robot.
    rule : {"uniform", "per-link"}
        ``uniform``: every link's mass, first moment and rotational inertia scaled by 1 + delta
        (the centre of mass stays). ``per-link``: each link scaled by its own factor 1 + d_i, d_i
        drawn uniformly from [-delta, delta] with ``rng``.
    delta : float
        Relative size of the perturbation, for example 0.05 for 5 %.
    rng : numpy.random.Generator, optional
        Required for ``per-link``.
    """
    nominal = model.copy()
    for i in range(1, model.njoints):
        if rule == "uniform":
            factor = 1.0 + delta
        elif rule == "per-link":
            if rng is None:
                raise ValueError("per-link uncertainty needs a seeded generator")
            factor = 1.0 + rng.uniform(-delta, delta)
        else:
            raise InputError(f"uncertainty rule: expected 'uniform' or 'per-link', found {rule!r}")
        inertia = model.inertias[i]
        # Scaling mass and inertia together keeps the centre of mass and scales m, m c and I.
        nominal.inertias[i] = pin.Inertia(
            inertia.mass * factor, inertia.lever.copy(), inertia.inertia * factor
        )
    return nominal
