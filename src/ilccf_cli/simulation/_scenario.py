"""Build the numerical objects of an experiment from its loaded configs: robots and desired path."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ilccf_cli.config import LoadedExperiment, check_joint_count
from ilccf_cli.config._models import MAX_SAMPLES
from ilccf_cli.errors import InputError
from ilccf_cli.path import DesiredPath, build_path, circle_from, contour_task, scurve
from ilccf_cli.robot import JointLimits, Robot, load_model, perturbed_model

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Scenario:
    """Everything an execution needs that does not change from one execution to the next.

    Attributes
    ----------
    true_robot : the simulated arm.
    nominal_robot : the model used by the computed torque (equal to the true one unless
        uncertainty is configured).
    kp, kd : (m,) PD gains.
    path : the desired path.
    servo_ticks : servo ticks per learning sample.
    """

    true_robot: Robot
    nominal_robot: Robot
    kp: FloatArray
    kd: FloatArray
    path: DesiredPath
    servo_ticks: int

    @property
    def ts(self) -> float:
        """Learning sample time, s."""
        return self.path.ts


def check_dynamics(robot: Robot, q: FloatArray, rng: np.random.Generator) -> None:
    """Self-check along the joint path q (N, m): M(q) symmetric positive definite, RNEA = M a + nle.

    Raises InputError naming the first sample where a check fails.
    """
    for k, qk in enumerate(q):
        M = robot.mass_matrix(qk)
        if not np.all(np.linalg.eigvalsh(M) > 0.0):
            raise InputError(f"mass matrix not positive definite at path sample {k}: bad inertias?")
        v, a = rng.standard_normal(robot.m), rng.standard_normal(robot.m)
        lhs = robot.rnea(qk, v, a)
        rhs = M @ a + robot.nonlinear_effects(qk, v)
        if not np.allclose(lhs, rhs, rtol=1e-9, atol=1e-9):
            raise InputError(f"RNEA differs from M a + C + G at path sample {k}")


_LIMIT_FIELDS = (
    ("lower", "lower_rad", "lower position limit"),
    ("upper", "upper_rad", "upper position limit"),
    ("velocity", "velocity_rad_s", "velocity limit"),
    ("effort", "effort_nm", "effort limit"),
)


def joint_limits(
    loaded: LoadedExperiment, model_limits: JointLimits, names: tuple[str, ...]
) -> JointLimits:
    """The URDF's limits with the robot TOML's ``[limits]`` applied, checked joint by joint.

    Raises InputError for a ``[limits]`` list without one entry per joint, a lower limit not below
    the upper one, or a velocity or effort limit that is not positive (URDFs often write
    ``effort="0"`` for "unknown": such a joint needs a ``[limits]`` entry, ``inf`` for none).
    """
    config = loaded.robot.limits
    values: dict[str, float | list[float] | None] = {}
    for key, field, _ in _LIMIT_FIELDS:
        value = getattr(config, field)
        if isinstance(value, list) and len(value) != len(names):
            where = loaded.line_of(loaded.robot_file, ("limits", field))
            raise InputError(
                f"{where}: field 'limits.{field}': expected {len(names)} entries (one per joint "
                f"of {loaded.urdf_file.name}) or one number, found {len(value)}"
            )
        values[key] = value
    limits = model_limits.overridden(**values)
    for key, field, what in _LIMIT_FIELDS[2:]:
        bad = np.flatnonzero(~(getattr(limits, key) > 0.0))
        if bad.size:
            j = int(bad[0])
            raise InputError(
                f"{loaded.urdf_file}: joint '{names[j]}': expected a positive {what}, found "
                f"{getattr(limits, key)[j]:g}; set limits.{field} in {loaded.robot_file} "
                f"(inf for none)"
            )
    bad = np.flatnonzero(~(limits.lower < limits.upper))
    if bad.size:
        j = int(bad[0])
        raise InputError(
            f"{loaded.robot_file}: joint '{names[j]}': expected a lower position limit below the "
            f"upper one, found [{limits.lower[j]:g}, {limits.upper[j]:g}]"
        )
    return limits


def build_scenario(loaded: LoadedExperiment) -> Scenario:
    """Load the URDF, build true and nominal robots, sample the path and check it."""
    robot_cfg, path_cfg = loaded.robot, loaded.path
    model = load_model(loaded.urdf_file)
    try:
        true_robot = Robot(model, robot_cfg.tool_frame)
    except InputError as exc:
        where = loaded.line_of(loaded.robot_file, ("tool_frame",))
        raise InputError(f"{where}: field 'tool_frame': {exc} ({loaded.urdf_file})") from None
    check_joint_count(loaded, true_robot.m)
    limits = joint_limits(loaded, true_robot.limits, true_robot.joint_names)
    true_robot = Robot(model, robot_cfg.tool_frame, limits)
    u = robot_cfg.uncertainty
    if u.rule == "none":
        nominal_robot = Robot(model.copy(), robot_cfg.tool_frame, limits)
    else:
        rng = np.random.default_rng(u.seed)
        nominal = perturbed_model(model, u.rule, u.delta, rng)
        nominal_robot = Robot(nominal, robot_cfg.tool_frame, limits)

    ts = path_cfg.sample_time_s
    learning_rate = 1.0 / ts
    servo_rate = robot_cfg.servo.rate_hz or learning_rate
    ticks = servo_rate / learning_rate
    if abs(ticks - round(ticks)) > 1e-9 or round(ticks) < 1:
        raise InputError(
            f"{loaded.line_of(loaded.robot_file, ('servo', 'rate_hz'))}: field 'servo.rate_hz': "
            f"expected a whole multiple of the learning rate {learning_rate:g} Hz, "
            f"found {servo_rate:g}"
        )

    c = path_cfg.circle
    circle = circle_from(np.array(c.center_mm) * 1e-3, c.radius_mm * 1e-3, np.array(c.normal))
    o = path_cfg.orientation
    task = contour_task(circle, np.array(o.tool_axis), o.q6_rad, true_robot.m)
    f = path_cfg.feedrate
    try:
        feedrate = scurve(
            circle.circumference,
            f.v_max_mm_s * 1e-3,
            f.a_max_mm_s2 * 1e-3,
            f.j_max_mm_s3 * 1e-3,
            ts,
            max_samples=MAX_SAMPLES,
        )
    except InputError as exc:
        where = loaded.line_of(loaded.path_file, ("feedrate", "v_max_mm_s"))
        raise InputError(
            f"{where}: field 'feedrate': {str(exc).removeprefix('feedrate: ')}"
        ) from None
    try:
        path = build_path(true_robot, task, feedrate, np.array(path_cfg.ik.seed_rad))
    except InputError as exc:
        if "path sample 0 " in str(exc):  # the first sample is solved from the seed
            where = loaded.line_of(loaded.path_file, ("ik", "seed_rad"))
            raise InputError(f"{where}: field 'ik.seed_rad': {exc}") from None
        raise InputError(f"{loaded.path_file}: {exc}") from None
    except np.linalg.LinAlgError as exc:  # numerical failure of the IK (a seed far off, say)
        where = loaded.line_of(loaded.path_file, ("ik", "seed_rad"))
        raise InputError(
            f"{where}: field 'ik.seed_rad': the inverse kinematics failed numerically ({exc})"
        ) from None
    check = np.random.default_rng(0)
    stride = max(1, path.samples // 32)
    for robot, what in ((true_robot, "URDF"), (nominal_robot, "nominal model (uncertainty)")):
        try:
            check_dynamics(robot, path.q[::stride], check)
        except InputError as exc:
            source = loaded.urdf_file if robot is true_robot else loaded.robot_file
            raise InputError(f"{source}: {what}: {exc}") from None
    return Scenario(
        true_robot,
        nominal_robot,
        np.array(robot_cfg.gains.kp),
        np.array(robot_cfg.gains.kd),
        path,
        int(round(ticks)),
    )
