"""Executions and learning runs: plant, contour error, regulator and online learner together.

An execution j applies r_j (T, m) to the plant. At each sample k + 1 the controller measures
y(k + 1), forms eps(k + 1) and J(k + 1), asks the regulator for Theta(k + 1) and lets the online
learner compute row k: r_{j+1}(k) = r_j(k) + Delta r(k). The learner only ever sees data up to
sample k + 1 when it produces row k, so it can run after the plant pass of the execution in sample
order with the same result as interleaved with it; the simulation does that (it lets the
regulator and the contour error be evaluated in batches), and `check-timing` measures the
per-sample work as it would run interleaved on a real controller.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ilccf_cli.config import GuardConfig
from ilccf_cli.designs import Design, LearningStep
from ilccf_cli.errors import DivergenceError
from ilccf_cli.fuzzy import Regulator
from ilccf_cli.learning import DivergenceFlags, LocalDivergence
from ilccf_cli.path import (
    contour_errors_from_poses,
    orientation_contour_error,
    position_contour_error,
)
from ilccf_cli.plant import (
    IdealMeasurement,
    Measurement,
    Plant,
    PlantResponse,
    make_plant,
)
from ilccf_cli.robot import Admissibility, admissibility, limit_checks
from ilccf_cli.scenario import Scenario

FloatArray = NDArray[np.float64]


@dataclass
class Execution:
    """Signals and metrics of one execution (see the README's HDF5 layout for the shapes)."""

    index: int
    time: FloatArray
    r: FloatArray
    response: PlantResponse
    eps: FloatArray
    e_position_mm: FloatArray
    e_orientation_rad: FloatArray
    e_position_true_mm: FloatArray
    e_orientation_true_rad: FloatArray
    local_divergence_m1: NDArray[np.bool_] | None
    local_divergence_m2: NDArray[np.bool_]
    theta: FloatArray | None = None
    r_next: FloatArray | None = None
    firing: FloatArray | None = None
    fallback: NDArray[np.bool_] | None = None
    diverged: str = ""
    universes: FloatArray | None = None
    metrics: dict[str, float] = field(default_factory=dict)
    update_time_s: float | None = None
    e_tangential_mm: FloatArray | None = None
    admissibility: Admissibility | None = None
    checks: dict[str, Any] = field(default_factory=dict)
    #: (T + 1, m) the encoder readings at k = 0..T, before the controller's filter (rad): what
    #: a robot's controller logs, and what ``ilccf step`` reads back.
    encoder: FloatArray | None = None


def metrics(
    e_position_mm: FloatArray,
    e_orientation_rad: FloatArray,
    e_tangential_mm: FloatArray | None = None,
) -> dict[str, float]:
    """RMS and max of the contour errors over k = 1..T, and the RMS tangential error if given."""
    out = {
        "rms_position_mm": float(np.sqrt(np.mean(e_position_mm**2))),
        "max_position_mm": float(np.max(e_position_mm)),
        "rms_orientation_rad": float(np.sqrt(np.mean(e_orientation_rad**2))),
        "max_orientation_rad": float(np.max(e_orientation_rad)),
        # the last samples, where a filtered measurement is blind (issue 21)
        "max_position_mm_last20": float(np.max(e_position_mm[-20:])),
    }
    if e_tangential_mm is not None:
        out["rms_tangential_mm"] = float(np.sqrt(np.mean(e_tangential_mm**2)))
    return out


def tangential_error_mm(scenario: Scenario, P: FloatArray) -> FloatArray:
    """Tangential error t(k)·(P(y(k)) − P_d(k)) (T,) in mm at the tool positions P (T, 3), k = 1..T.

    The error along the path (timing), which the contour error ignores and joint-space ILC
    learns (issue 17).
    """
    path = scenario.path
    return 1e3 * np.einsum("ij,ij->i", path.tangent[1:], P - path.P[1:])


def reported(scenario: Scenario, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Position (mm) and orientation (rad) contour errors (N,) at joint positions q (N, m)."""
    e_position, e_orientation, _ = _reported(scenario, q)
    return e_position, e_orientation


def _reported(scenario: Scenario, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`reported` and the tool positions P (N, 3), m."""
    task = scenario.path.task
    robot = scenario.true_robot
    P, R = robot.tool_poses(q)
    O = np.ascontiguousarray(R[:, :, 2])  # contiguous, as the products below had it
    e_position = 1e3 * position_contour_error(task, P)
    axis = task.tool_axis if scenario.path.axis is None else scenario.path.axis[1:]
    return e_position, orientation_contour_error(axis, O), P


def measured_errors(
    scenario: Scenario, y: FloatArray, tangential: bool
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """At the measured y(1..T): eps (T, p), J (T, p, m) and the reported errors (T,) mm, rad.

    One kinematics evaluation per sample serves the learning (eps, J) and the report (P, O).
    """
    eps, J, e_position, e_orientation, _ = _measured_errors_and_poses(scenario, y, tangential)
    return eps, J, e_position, e_orientation


#: The former private name (kept for the modules that still use it).
_measured_errors = measured_errors


def _measured_errors_and_poses(
    scenario: Scenario, y: FloatArray, tangential: bool
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`measured_errors` and the tool positions P (T, 3), m."""
    path = scenario.path
    robot, task = scenario.true_robot, path.task
    yk = y[1:]
    P, R, J6 = robot.kinematics_batch(yk)
    s_d = path.theta[1:] if task.local else None  # a curve: foot points near s(k)
    axes = None if path.axis is None else path.axis[1:]  # a tool axis that varies along the path
    if tangential:
        eps, J = contour_errors_from_poses(
            task, yk, P, R, J6, path.P[1:], path.tangent[1:], s_d, axes=axes
        )
    elif task.local:
        eps, J = contour_errors_from_poses(task, yk, P, R, J6, path.P[1:], None, s_d, axes=axes)
    else:
        eps, J = contour_errors_from_poses(task, yk, P, R, J6, axes=axes)
    O = R[:, :, 2]
    e_position = 1e3 * position_contour_error(task, P)
    axis = task.tool_axis if axes is None else axes
    return eps, J, e_position, orientation_contour_error(axis, O), P


@dataclass(frozen=True)
class RunSettings:
    """How executions follow each other."""

    executions: int
    learn: bool
    start: str  # "rest" | "continuous"
    substeps: int
    guard: GuardConfig
    universes_from_baseline: bool = False
    floor_mm: float = 1e-3
    universe_floor: FloatArray = field(default_factory=lambda: np.full(5, 1e-9))
    engine: str = "pinocchio"


def run(
    scenario: Scenario,
    settings: RunSettings,
    design: Design | None,
    regulator: Regulator | None,
    on_execution: Callable[[Execution], None],
    measurement: Measurement | None = None,
    on_sample: Callable[[int, int], None] | None = None,
    plant: Plant | None = None,
) -> list[Execution]:
    """Run ``settings.executions`` executions; learn between them if ``settings.learn``.

    Parameters
    ----------
    scenario : Scenario
        Robots, gains and the desired path.
    settings : RunSettings
        Number of executions, learning on/off, start mode, guard, the floor of the local
        divergence definitions M1 and M2 (``floor_mm``).
    design : Design or None
        The learning design (needed when learning).
    regulator : Regulator or None
        The Theta regulator (needed when learning).
    on_execution : callable
        Called with each completed execution, in order (to store it at once).
    measurement : Measurement, optional
        The measurement stage (ideal if omitted).
    on_sample : callable, optional
        Progress callback (execution index, sample).
    plant : Plant, optional
        The plant to run on (default: the scenario's, on ``settings.engine``); a sweep's batch
        hands each run its member of a :class:`~ilccf_cli.plant.Lockstep`.

    Raises
    ------
    DivergenceError
        When the plant state leaves the joint limits or is not finite (the execution is dropped),
        or when a contour error exceeds the guard, or, with ``guard.limits = "stop"``, when an
        execution is not admissible (the execution is passed to ``on_execution`` with
        ``diverged`` set before the error is raised).
    """
    path = scenario.path
    T = path.samples
    measurement = measurement or IdealMeasurement()
    if plant is None:
        plant = make_plant(scenario, settings.substeps, settings.engine)
    time = np.arange(T + 1, dtype=float) * scenario.ts
    r = path.q[:T].copy()
    q0, v0 = path.q[0].copy(), np.zeros(scenario.true_robot.m)
    tangential = design.tangential if design is not None else False
    limits = scenario.true_robot.limits
    done: list[Execution] = []
    divergence = LocalDivergence(settings.floor_mm)  # M1 and M2 (SPEC §8), execution by execution
    for j in range(settings.executions):
        if settings.start == "rest" or j == 0:
            q0, v0 = path.q[0].copy(), np.zeros(scenario.true_robot.m)
        measurement.reset(q0, v0, T)
        progress = (lambda k, j=j: on_sample(j, k)) if on_sample is not None else None
        try:
            response = plant.run(r, q0, v0, measurement, progress)
        except DivergenceError as exc:
            raise DivergenceError(f"execution {j}: {exc}") from None
        seen = measured(scenario, settings, response.y, tangential)
        eps, J, e_pos, e_ori, e_tan = (
            seen.eps,
            seen.J,
            seen.e_position_mm,
            seen.e_orientation_rad,
            seen.e_tangential_mm,
        )
        if np.array_equal(response.y, response.q):
            e_pos_true, e_ori_true, e_tan_true = e_pos, e_ori, e_tan
        else:
            e_pos_true, e_ori_true, P_true = _reported(scenario, response.q[1:])
            e_tan_true = tangential_error_mm(scenario, P_true)
        flags = divergence.add(e_pos, e_pos_true)
        execution = Execution(
            j, time, r, response, eps, e_pos, e_ori, e_pos_true, e_ori_true, flags.m1, flags.m2
        )
        execution.e_tangential_mm = e_tan
        execution.encoder = measurement.readings(response.q)
        execution.metrics = dict(seen.metrics)
        true_metrics = metrics(e_pos_true, e_ori_true, e_tan_true)
        execution.metrics.update({f"{k}_true": v for k, v in true_metrics.items()})
        execution.metrics.update(divergence_metrics(flags))
        checked = admissibility(limits, response.tau_demand, response.qdot, r)
        execution.admissibility = checked
        execution.checks = limit_checks(limits, checked, r, None, path.q[0])
        bound = _guard(settings.guard, e_pos, e_ori)
        if not bound and settings.guard.limits == "stop" and not checked.admissible:
            bound = "not admissible: " + checked.first_violation(
                limits, scenario.true_robot.joint_names
            )
        if bound:
            execution.diverged = bound
            on_execution(execution)
            done.append(execution)
            raise DivergenceError(f"execution {j}: {bound}")
        if (
            settings.learn
            and design is not None
            and (regulator is not None or not design.per_sample)
        ):
            learnt = learn_next(j, r, response.y, eps, J, path, design, regulator, settings)
            regulator = learnt.regulator
            execution.theta, execution.firing = learnt.theta, learnt.firing
            execution.fallback, execution.r_next = learnt.fallback, learnt.r_next
            if learnt.universes is not None:
                execution.universes = learnt.universes
            if learnt.update_time_s is not None:  # an update between executions
                execution.update_time_s = learnt.update_time_s
                execution.metrics["update_time_s"] = learnt.update_time_s
            if not np.all(np.isfinite(execution.r_next)):
                execution.diverged = "the learnt command is not finite"
                on_execution(execution)
                raise DivergenceError(f"execution {j}: the learnt command is not finite")
            execution.checks = limit_checks(limits, checked, r, execution.r_next, path.q[0])
        on_execution(execution)
        done.append(execution)
        if execution.r_next is not None:
            r = execution.r_next
        q0, v0 = response.q[-1].copy(), response.qdot[-1].copy()
    return done


def divergence_metrics(flags: DivergenceFlags) -> dict[str, float]:
    """The per-execution attributes of M1 and M2: counts and shares of T (M1 only if known)."""
    out: dict[str, float] = {}
    for name, count in (("m1", flags.m1_count), ("m2", flags.m2_count)):
        if count is not None:
            out[f"local_divergence_{name}_count"] = count
            out[f"local_divergence_{name}_share"] = float(flags.share(count) or 0.0)
    return out


@dataclass(frozen=True)
class Measured:
    """What the learning measurement y of one execution gives, before any learning.

    Attributes
    ----------
    eps : (T, p) contour error components at y(1..T); J : (T, p, m) their Jacobian.
    e_position_mm, e_orientation_rad, e_tangential_mm : (T,) the reported errors at y(1..T).
    metrics : the measured metrics.
    """

    eps: FloatArray
    J: FloatArray
    e_position_mm: FloatArray
    e_orientation_rad: FloatArray
    e_tangential_mm: FloatArray
    metrics: dict[str, float]


def measured(
    scenario: Scenario,
    settings: RunSettings,
    y: FloatArray,
    tangential: bool,
) -> Measured:
    """An execution as its learning measurement y (T + 1, m) gives it (``run`` and ``step``).

    Local divergence (M1, M2) needs the executions before it: the caller's
    :class:`~ilccf_cli.learning.LocalDivergence` gives it.
    """
    eps, J, e_pos, e_ori, P = _measured_errors_and_poses(scenario, y, tangential)
    e_tan = tangential_error_mm(scenario, P)
    return Measured(eps, J, e_pos, e_ori, e_tan, metrics(e_pos, e_ori, e_tan))


@dataclass(frozen=True)
class Learnt:
    """r_{j+1} learnt from execution j, and what the regulator gave on the way.

    Attributes
    ----------
    r_next : (T, m) the next command, rad.
    regulator : the regulator for the executions that follow (its universes set from the
        baseline, if asked).
    theta, firing, fallback : Θ (T, p), the rules' firing and the Sugeno fallbacks (T,) of a
        design that learns at every sample (None otherwise).
    universes : the universes taken from this, the baseline, execution (or None).
    update_time_s : the time of an update between executions (None for a per-sample design).
    """

    r_next: FloatArray
    regulator: Regulator | None
    theta: FloatArray | None = None
    firing: FloatArray | None = None
    fallback: NDArray[np.bool_] | None = None
    universes: FloatArray | None = None
    update_time_s: float | None = None


def learn_next(
    j: int,
    r: FloatArray,
    y: FloatArray,
    eps: FloatArray,
    J: FloatArray,
    path: Any,
    design: Design,
    regulator: Regulator | None,
    settings: RunSettings,
) -> Learnt:
    """r_{j+1} (T, m) from execution j: Θ from the regulator (per-sample designs), the update.

    The one learning step of ``learn`` (:func:`run`) and ``step`` (a real robot's recording):
    ``r`` (T, m) the command of execution j, ``y`` (T + 1, m) its learning measurement, ``eps``
    (T, p) and ``J`` (T, p, m) the contour error and its Jacobian at y(1..T).
    """
    theta = firing = fallback = universes = None
    if design.per_sample:  # Θ from the regulator, at every sample
        if regulator is None:
            raise ValueError(f"design {design.name} learns at every sample: it needs a regulator")
        regulator, universes = _universes(regulator, settings, j, eps, path)
        out = regulator.evaluate(eps[:, :5])
        theta = held_theta(regulator, eps, out.theta, len(path.task.held))
        if design.tangential:  # Theta_t = 1: learning leaves the timing along the path alone
            theta = np.hstack([theta, np.ones((len(eps), 1))])
        firing, fallback = out.firing, out.fallback
    step = LearningStep(path.q, r, y, eps, J, theta)
    started = _time.perf_counter()
    r_next = design.update(step)
    elapsed = None if design.per_sample else _time.perf_counter() - started
    return Learnt(r_next, regulator, theta, firing, fallback, universes, elapsed)


def _universes(
    regulator: Regulator, settings: RunSettings, j: int, eps: FloatArray, path: Any
) -> tuple[Regulator, FloatArray | None]:
    """The regulator with its universes from the baseline (j = 0), if asked; and those."""
    if j != 0 or not settings.universes_from_baseline:
        return regulator, None
    n_held = len(path.task.held)
    observed = np.max(np.abs(eps[:, :5]), axis=0)
    if n_held > 1:  # one q6 universe for every held joint: the largest of them
        observed[4] = np.max(np.abs(eps[:, 4 : 4 + n_held]))
    regulator = regulator.with_universes(np.maximum(observed, settings.universe_floor))
    return regulator, regulator.universes


def held_theta(
    regulator: Regulator, eps: FloatArray, theta5: FloatArray, n_held: int
) -> FloatArray:
    """Theta (T, 4 + n_held) of the components without eps_t, from the regulator's five.

    The regulator works on the paper's five inputs (eps_p1, eps_p2, eps_o1, eps_o2, eps_q6).
    Every further held joint i gets the q6 system (Table 3 for ILCCfi) applied to its own error:
    the regulator is evaluated with eps_q<i> in the fifth input, and its fifth output is that
    joint's entry. With one held joint this is ``theta5`` itself. The firing strengths stored
    with a run are those of the first held joint.
    """
    if n_held == 1:
        return theta5
    columns = [theta5]
    for h in range(1, n_held):
        inputs = np.hstack([eps[:, :4], eps[:, 4 + h : 5 + h]])
        columns.append(regulator.evaluate(inputs).theta[:, 4:5])
    return np.hstack(columns)


def _guard(guard: GuardConfig, e_pos: FloatArray, e_ori: FloatArray) -> str:
    """The guard's verdict on one execution: "" or what was exceeded."""
    if not (np.all(np.isfinite(e_pos)) and np.all(np.isfinite(e_ori))):
        return "the contour error is not finite"
    k = int(np.argmax(e_pos))
    if e_pos[k] > guard.max_position_error_mm:
        return (
            f"position contour error {e_pos[k]:.4g} mm at sample {k + 1} exceeds the guard "
            f"{guard.max_position_error_mm:g} mm"
        )
    k = int(np.argmax(e_ori))
    if e_ori[k] > guard.max_orientation_error_rad:
        return (
            f"orientation contour error {e_ori[k]:.4g} rad at sample {k + 1} exceeds the guard "
            f"{guard.max_orientation_error_rad:g} rad"
        )
    return ""
