"""Joint limits of a robot: position, velocity and effort, from the URDF or overridden.

Each limit is an array of shape (m,), one entry per joint in the model's order: ``lower`` and
``upper`` in rad, ``velocity`` in rad/s (bound on abs(qdot)), ``effort`` in N m (bound on abs(tau),
where the drive saturates). ``inf`` removes a limit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class JointLimits:
    """Position, velocity and effort limits, each (m,).

    Attributes
    ----------
    lower, upper : joint position limits, rad.
    velocity : largest abs(qdot), rad/s.
    effort : largest abs(tau) the drive delivers, N m.
    """

    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray
    effort: FloatArray

    @classmethod
    def from_model(cls, model: pin.Model) -> JointLimits:
        """The limits a pinocchio model carries (read from the URDF's ``<limit>`` tags).

        Position limits are per joint coordinate (see :mod:`ilccf_cli.robot._model`): a
        continuous joint (two configuration entries, one coordinate) has none (-inf, inf).
        """
        if model.nq == model.nv:
            lower = np.array(model.lowerPositionLimit, dtype=float)
            upper = np.array(model.upperPositionLimit, dtype=float)
        else:
            lower, upper = np.full(model.nv, -np.inf), np.full(model.nv, np.inf)
            for i in range(1, model.njoints):
                joint = model.joints[i]
                if joint.nq == 1:
                    lower[joint.idx_v] = model.lowerPositionLimit[joint.idx_q]
                    upper[joint.idx_v] = model.upperPositionLimit[joint.idx_q]
        return cls(
            lower,
            upper,
            np.array(model.velocityLimit, dtype=float),
            np.array(model.effortLimit, dtype=float),
        )

    def overridden(self, **values: float | Sequence[float] | None) -> JointLimits:
        """A copy with some limits replaced: a number applies to every joint, a list per joint.

        Keys are the attribute names (``lower``, ``upper``, ``velocity``, ``effort``); None keeps
        the current value. The caller checks list lengths (it knows the config file to name).
        """
        current = {
            "lower": self.lower,
            "upper": self.upper,
            "velocity": self.velocity,
            "effort": self.effort,
        }
        for key, value in values.items():
            if value is not None:
                current[key] = np.broadcast_to(
                    np.asarray(value, dtype=float), self.lower.shape
                ).copy()
        return JointLimits(**current)

    def saturate(self, tau: FloatArray) -> FloatArray:
        """Torque (m,) clipped to +-effort as a drive delivers it (unchanged where effort = inf)."""
        return np.minimum(np.maximum(tau, -self.effort), self.effort)


@dataclass(frozen=True)
class Admissibility:
    """What one execution asked of the robot, against its limits.

    Attributes
    ----------
    saturated : (T, m) the torque demanded at sample k exceeded the effort limit (the drive
        saturated), k = 0..T-1.
    over_velocity : (T + 1, m) abs(qdot(k)) above the velocity limit, k = 0..T.
    outside : (T, m) command r(k) outside the joint position limits, k = 0..T-1.
    max_tau_demand : (m,) largest abs(torque) the control law demanded, N m.
    """

    saturated: NDArray[np.bool_]
    over_velocity: NDArray[np.bool_]
    outside: NDArray[np.bool_]
    max_tau_demand: FloatArray

    @property
    def admissible(self) -> bool:
        """No saturated torque, no speed above its limit and no command outside the limits."""
        return not (self.saturated.any() or self.over_velocity.any() or self.outside.any())

    def attrs(self, limits: JointLimits) -> dict[str, int | float | bool | FloatArray]:
        """The counts as stored with an execution (HDF5 attributes) and shown in tables.

        ``*_samples`` count the samples where any joint is affected, ``*_per_joint`` (m,) each
        joint's samples; ``max_effort_ratio`` is max_i max abs(tau_demand_i) / effort_i (0 where
        the effort is unlimited).
        """
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(np.isfinite(limits.effort), self.max_tau_demand / limits.effort, 0.0)
        return {
            "admissible": self.admissible,
            "saturated_samples": int(self.saturated.any(axis=1).sum()),
            "saturated_samples_per_joint": self.saturated.sum(axis=0).astype(np.int64),
            "max_tau_demand_nm": self.max_tau_demand,
            "max_effort_ratio": float(np.max(ratio)),
            "velocity_samples": int(self.over_velocity.any(axis=1).sum()),
            "velocity_samples_per_joint": self.over_velocity.sum(axis=0).astype(np.int64),
            "command_outside_samples": int(self.outside.any(axis=1).sum()),
            "command_outside_samples_per_joint": self.outside.sum(axis=0).astype(np.int64),
        }

    def first_violation(self, limits: JointLimits, joint_names: Sequence[str]) -> str:
        """The earliest violation in words ("" when admissible), naming the joint and the sample."""
        found: list[tuple[int, str]] = []
        if self.saturated.any():
            k, i = _first(self.saturated)
            found.append(
                (
                    k,
                    f"{joint_names[i]} demanded torque beyond its effort limit "
                    f"{limits.effort[i]:g} N m at sample {k}",
                )
            )
        if self.over_velocity.any():
            k, i = _first(self.over_velocity)
            found.append(
                (
                    k,
                    f"{joint_names[i]} speed beyond its limit {limits.velocity[i]:g} "
                    f"rad/s at sample {k}",
                )
            )
        if self.outside.any():
            k, i = _first(self.outside)
            found.append(
                (
                    k,
                    f"{joint_names[i]} command outside its limits "
                    f"[{limits.lower[i]:g}, {limits.upper[i]:g}] rad at sample {k}",
                )
            )
        return min(found)[1] if found else ""


def _first(mask: NDArray[np.bool_]) -> tuple[int, int]:
    """(sample, joint) of the first True of a (N, m) mask, earliest sample first."""
    k = int(np.argmax(mask.any(axis=1)))
    return k, int(np.argmax(mask[k]))


def admissibility(
    limits: JointLimits,
    tau_demand: FloatArray,
    qdot: FloatArray,
    r: FloatArray,
) -> Admissibility:
    """Check one execution against the limits.

    Parameters
    ----------
    limits : JointLimits
        The robot's limits.
    tau_demand : ndarray, shape (T, m)
        Torque the control law demanded (before saturation), N m.
    qdot : ndarray, shape (T + 1, m)
        True joint velocities, rad/s.
    r : ndarray, shape (T, m)
        Commands of the execution, rad.
    """
    abs_tau = np.abs(tau_demand)
    return Admissibility(
        saturated=abs_tau > limits.effort,
        over_velocity=np.abs(qdot) > limits.velocity,
        outside=(r < limits.lower) | (r > limits.upper),
        max_tau_demand=np.max(abs_tau, axis=0),
    )


def limit_checks(
    limits: JointLimits,
    checked: Admissibility,
    r: FloatArray,
    r_next: FloatArray | None,
    q_start: FloatArray,
) -> dict[str, int | float | bool | FloatArray]:
    """What is stored and shown of an execution against the limits.

    The keys of :meth:`Admissibility.attrs`, plus ``max_update_rad``, the largest
    abs(r_{j+1}(k) - r_j(k)) learnt in the execution (0 without learning), and ``r0_drift_rad``,
    max abs(r_j(0) - q_d(0)) (the command at the start, which no learning can move the robot by
    when it starts at rest on q_d(0)).
    """
    out = checked.attrs(limits)
    out["max_update_rad"] = 0.0 if r_next is None else float(np.max(np.abs(r_next - r)))
    out["r0_drift_rad"] = float(np.max(np.abs(r[0] - q_start)))
    return out
