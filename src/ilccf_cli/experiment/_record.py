"""The run file's layout, built from the execution records (``learn``, the sweep, the API).

The format-level code (HDF5 groups, atomic replacement, locks, verification) is
:mod:`ilccf_cli.storage`; this module decides what goes into a run file: the root attributes
(the experiment, its config texts and overrides, the design and the regulator), the ``/path``
and ``/limits`` groups, the labels of the signal axes, and per execution its signals and
metrics (see the docs' "Run files" page for the layout).

:func:`record_run` runs a prepared experiment into a run file: the file is written execution
by execution, a divergence keeps the completed executions (status ``diverged``), a signal keeps
them too (status ``interrupted``, :mod:`ilccf_cli._signals`), any other error marks the file
``failed``; a run without a completed execution leaves no file.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ilccf_cli._signals import INTERRUPTS
from ilccf_cli.errors import DivergenceError
from ilccf_cli.experiment._prepare import Prepared
from ilccf_cli.experiment._run import Execution, RunSettings, run
from ilccf_cli.plant import Plant
from ilccf_cli.storage import RunWriter


def execution_datasets(e: Execution) -> dict[str, Any]:
    """The signals of one execution as stored under ``/executions/<index>``."""
    data: dict[str, Any] = {
        "time": e.time,
        "r": e.r,
        "y": e.response.y,
        **({"encoder": e.encoder} if e.encoder is not None else {}),
        "q": e.response.q,
        "qdot": e.response.qdot,
        "tau": e.response.tau,
        "tau_demand": e.response.tau_demand,
        "eps": e.eps,
        "e_position": e.e_position_mm,
        "e_orientation": e.e_orientation_rad,
        "e_position_true": e.e_position_true_mm,
        "e_orientation_true": e.e_orientation_true_rad,
        "local_divergence_m2": e.local_divergence_m2,
    }
    if e.local_divergence_m1 is not None:  # absent (not zero) without the true error
        data["local_divergence_m1"] = e.local_divergence_m1
    for name in ("theta", "r_next", "firing", "fallback"):
        value = getattr(e, name)
        if value is not None:
            data[name] = value
    return data


def execution_attrs(e: Execution) -> dict[str, Any]:
    """The attributes of one execution: index, kind, metrics, limit checks, divergence."""
    attrs: dict[str, Any] = {
        "index": e.index,
        "kind": "learning" if e.index else "baseline",
    }
    attrs.update(e.metrics)
    attrs.update(e.checks)
    attrs["diverged"] = e.diverged
    if e.fallback is not None:
        attrs["fallback_count"] = int(e.fallback.sum())
    return attrs


def _universes_source(config: Any, regulator: Any) -> str:
    """Where the universes stored with the run come from: file, floor or none (baseline: later)."""
    if not regulator or regulator.universes is None:
        return "none"
    return "floor" if getattr(config.regulator, "universes", "file") == "floor" else "file"


def _path_shape(task: Any, path: Any) -> dict[str, Any]:
    """The /path entries that describe the contour: the circle, or a curve's local frame.

    A curve stores ``kind = "segments"``, its frame (normal, binormal per sample), its centroid
    as ``center_m``, the plane's normal (or the first binormal) as ``normal`` and
    ``radius_m = 0`` (no circle: figures draw the desired points P instead).
    """
    if task.circle is not None:
        return {
            "center_m": task.circle.center,
            "radius_m": task.circle.radius,
            "normal": task.circle.normal,
        }
    plane = task.curve.plane_normal()
    return {
        "kind": "segments",
        "center_m": path.P.mean(axis=0),
        "radius_m": 0.0,
        "normal": plane if plane is not None else path.binormal[0],
        "frame_normal": path.normal,
        "frame_binormal": path.binormal,
    }


@dataclass
class RunLayout:
    """Everything of a run file but its executions (see :func:`run_layout`)."""

    attrs: dict[str, Any]
    path: dict[str, Any]
    limits: dict[str, Any]
    labels: dict[str, list[str]]


def run_layout(prepared: Prepared, learn: bool, settings: RunSettings) -> RunLayout:
    """Root attributes, ``/path``, ``/limits`` and axis labels of a run of ``prepared``."""
    loaded, scenario = prepared.loaded, prepared.scenario
    config = loaded.config
    design = prepared.design if learn else None
    regulator = prepared.regulator if learn else None
    path = scenario.path
    task = path.task
    attrs = {
        "name": config.name,
        "description": config.description,
        "experiment_file": str(loaded.file),
        "seed": config.seed,
        "mode": "learn" if learn else "simulate",
        "design": design.name if design else "none",
        "components": json.dumps(list(task.components(design.tangential if design else False))),
        "regulator": regulator.kind if regulator else "none",
        "rule_names": json.dumps(list(regulator.rule_names) if regulator else []),
        "universes": np.asarray(
            regulator.universes if regulator and regulator.universes is not None else []
        ),
        "universes_source": _universes_source(config, regulator),
        "config_files": json.dumps(loaded.texts),
        "overrides": json.dumps([o.text for o in loaded.overrides]),
        "measurement_floor_mm": prepared.floor_mm,
        "local_divergence_floor_mm": settings.floor_mm,
    }
    path_group = {
        "time": np.arange(path.samples + 1) * path.ts,
        "P": path.P,
        "tangent": path.tangent,
        "q": path.q,
        **_path_shape(task, path),
        "tool_axis": task.tool_axis,
        "q6_rad": task.q6,
        "joint_names": json.dumps(list(scenario.true_robot.joint_names)),
    }
    if path.axis is not None:  # a tool axis interpolated between keys
        path_group["axis"] = path.axis
    if len(task.held) > 1 or scenario.locked:
        path_group["held_joints"] = json.dumps(list(scenario.held_names))
        path_group["held_rad"] = task.held_values
        path_group["locked_joints"] = json.dumps(scenario.locked or {})
    limits = scenario.true_robot.limits
    limit_group = {
        "lower": limits.lower,
        "upper": limits.upper,
        "velocity": limits.velocity,
        "effort": limits.effort,
    }
    labels = {
        "joint": list(scenario.true_robot.joint_names),
        "component": list(task.components(design.tangential if design else False)),
        "rule": list(regulator.rule_names) if regulator else [],
    }
    return RunLayout(attrs, path_group, limit_group, labels)


@dataclass
class RunOutcome:
    """How a recorded run ended.

    Attributes
    ----------
    status : "complete" or "diverged" (an interrupt or another error is raised instead).
    executions : the completed executions, in order (those kept in the file).
    kept : whether a run file was written (a run without a completed execution leaves none).
    message : the divergence message ("" for a complete run).
    error : the DivergenceError of a diverged run, or None.
    """

    status: str
    executions: list[Execution] = field(default_factory=list)
    kept: bool = True
    message: str = ""
    error: DivergenceError | None = None


class _NoFile:
    """What :func:`record_run` writes to without a run file: it counts the executions.

    For a sweep point whose run file is not kept: its row is summarized from the execution
    records (the numbers of the file read back, ``tests/test_throughput.py``), so the file,
    about a tenth of a point's CPU, need not be written.
    """

    def __init__(self) -> None:
        self.count = 0

    def add(self, index: int, datasets: dict[str, Any], attrs: dict[str, Any]) -> None:
        self.count += 1

    def set_root(self, key: str, value: Any) -> None:
        """Nothing to set."""

    def finish(self, status: str, message: str = "") -> bool:
        return self.count > 0

    def abandon(self) -> str:
        return "no run file written (none asked for)"


def record_run(
    prepared: Prepared,
    output: Path | None,
    learn: bool,
    executions: int,
    on_sample: Callable[[int, int], None] | None = None,
    on_execution: Callable[[Execution], None] | None = None,
    plant: Plant | None = None,
) -> RunOutcome:
    """Run ``executions`` executions of a prepared experiment into the run file ``output``.

    Parameters
    ----------
    prepared : Prepared
        The experiment, ready to run (:func:`~ilccf_cli.experiment.prepare`).
    output : Path or None
        The run file (replaced atomically when the run ends; see :class:`RunWriter`); None
        writes none (the outcome's executions are the records; ``kept`` says whether an
        execution completed).
    learn : bool
        Learn between executions (``learn``), or run them all with r = q_d (``simulate``).
    executions : int
        Executions to run (the baseline included).
    on_sample, on_execution : callable, optional
        Progress: (execution index, sample) during a pass; each execution once it is stored.
    plant : Plant, optional
        The plant to run on (default: the scenario's; see :func:`run`).

    Returns
    -------
    RunOutcome
        "complete", or "diverged" with the message (the completed executions are kept).

    Raises
    ------
    KeyboardInterrupt
        On a signal (the file keeps the completed executions, status "interrupted"; the
        exception's ``detail`` says what was kept).
    """
    config = prepared.loaded.config
    design = prepared.design if learn else None
    regulator = prepared.regulator if learn else None
    settings = prepared.settings(executions, learn)
    measurement = prepared.measurement()
    done: list[Execution] = []
    INTERRUPTS.check()
    writer: RunWriter | _NoFile
    if output is None:
        writer = _NoFile()
    else:
        layout = run_layout(prepared, learn, settings)
        writer = RunWriter(output, layout.attrs, layout.path, layout.limits, layout.labels)
    to_file = output is not None
    # A signal waits for the next safe point (INTERRUPTS.check); a second one stops at once and
    # leaves the file readable, also while it is being closed below.
    INTERRUPTS.hook(writer.abandon)

    def stored(e: Execution) -> None:
        if e.universes is not None:
            writer.set_root("universes", np.asarray(e.universes))
            writer.set_root("universes_source", "baseline")
        if to_file:
            writer.add(e.index, execution_datasets(e), execution_attrs(e))
        else:
            writer.add(e.index, {}, {})
        done.append(e)
        if on_execution is not None:
            on_execution(e)
        INTERRUPTS.check()

    try:
        run(prepared.scenario, settings, design, regulator, stored, measurement, on_sample, plant)
    except DivergenceError as exc:
        message = f"{config.name}: diverged: {exc}"
        kept = writer.finish("diverged", message)
        return RunOutcome("diverged", done, kept, message, exc)
    except KeyboardInterrupt as exc:
        kept = writer.finish("interrupted", "interrupted by a signal")
        detail = (
            f"kept {len(done)} completed execution(s) in {output}, status 'interrupted'"
            if kept
            else "no execution completed, no file written"
        )
        exc.detail = detail  # type: ignore[attr-defined]
        raise
    except BaseException:
        writer.finish("failed", "stopped by an error")
        raise
    writer.finish("complete")
    return RunOutcome("complete", done)
