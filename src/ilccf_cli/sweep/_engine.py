"""Run the points of a sweep as tasks on Dask distributed, resuming from the results table.

The engine knows nothing of how a point is run: it is given a function ``run_point(task) -> row``
(the CLI's, which loads the experiment with the point's overrides and calls the same ``run`` as
``ilccf learn``), submits one task per point to a ``distributed.Client``, and records each row
as it arrives. Decisions written once here:

- **Identity of a point** is the content hash of its effective config (every file it reads,
  after the overrides; the experiment's name, which carries the override suffix, included). A
  resumed sweep skips a point whose hash already has a final row (complete or diverged); rows
  that failed are run again. Two points with one config (a repeated Monte Carlo choice) run once
  and share the row.
- **The table is rewritten after every point**, atomically (see ``_table``): a killed sweep
  keeps every finished point and never a half-written file. A sweep of n points rewrites it n
  times, which is nothing beside a run.
- **A failed task is a row**: an exception in a task, or a worker that died under it (Dask
  retries a task whose worker dies, then raises ``KilledWorker``), becomes a ``failed`` row with
  the message; the other points go on.
- **Points that share the true robot run as one batch** when a ``run_batch`` is given: one task
  runs them in lockstep, one plant pass per tick for all of them (``plant._batch``; each point's
  signals are those of the point alone, bit for bit). :func:`batch_key` says which points may
  share a batch, :func:`batches` cuts them into batches (at most :data:`MAX_BATCH` points, and at
  least two batches per worker, so that no worker idles while another runs everything and a
  killed sweep keeps the batches finished before it). The rows of a batch are recorded one by
  one when it ends; a point of a batch that fails or diverges is its own row, as alone.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from ilccf_cli.config import (
    EFFECTIVE_HEADER,
    LoadedExperiment,
    load_experiment,
    load_regulator,
    parse_overrides,
    resolve,
)
from ilccf_cli.errors import InputError, StorageError
from ilccf_cli.storage import remove_stale, safe_name, temporary_name
from ilccf_cli.sweep._spec import Sweep
from ilccf_cli.sweep._table import FINAL

Row = dict[str, Any]


@dataclass(frozen=True)
class PointTask:
    """What a worker needs to run one point (small and picklable).

    Attributes
    ----------
    index : the point's position in the sweep.
    params : axis KEY -> value.
    overrides : ``--set`` arguments of the point.
    experiment : absolute path of the base experiment (workers read the same files: a shared
        file system, or the same checkout at the same path).
    name : the run name (experiment name + override suffix).
    config_hash : content hash of the effective config, as computed where the sweep started.
    keep_run : return the run file's bytes with the row.
    batch_key : points with the same non-empty key may run in one batch (:func:`batch_key`).
    """

    index: int
    params: dict[str, Any]
    overrides: tuple[str, ...]
    experiment: str
    name: str
    config_hash: str
    keep_run: bool = False
    batch_key: str = ""


def config_hash(texts: dict[str, str]) -> str:
    """Content hash (16 hex digits) of the texts of every file of an effective config.

    Only the contents count, not the paths they were read from, so a sweep folder resumes when
    the sweep is started from another directory or the checkout has moved: the header comment of
    an effective config (``# effective config: /abs/path with ...``) names a path and is left out
    (the overrides it names are in the TOML below it).
    """
    contents = [_without_header(text) for text in texts.values()]
    blob = json.dumps(sorted(contents), ensure_ascii=False).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def _without_header(text: str) -> str:
    """``text`` without the first line when it is an effective config's header comment."""
    if text.startswith(EFFECTIVE_HEADER):
        return text.partition("\n")[2]
    return text


def effective_texts(loaded: LoadedExperiment) -> dict[str, str]:
    """Every file a point reads: the loaded texts and, for a fuzzy regulator, its file and tables.

    The same set ``prepare`` stores in a run, without building the scenario.
    """
    texts = dict(loaded.texts)
    ref = loaded.config.regulator
    if ref.kind == "fuzzy":
        load_regulator(resolve(loaded.file, ref.file), texts=texts)
    return texts


#: Points of one batch at most: the plant pass of 9 Case 1 points is 1.74x faster than 9 single
#: ones, of 16 only 1.86x; a batch's runs are all in memory at once (each run keeps its executions,
#: about 1 MB each for Case 1) and a batch is the unit a killed sweep loses.
MAX_BATCH = 9


def batch_key(loaded: LoadedExperiment) -> str:
    """Key of the true robot a point simulates: points with one key may share a batch ("" never).

    The URDF's bytes, every robot field but ``gains`` and ``uncertainty`` (which enter the servo
    and the nominal model, per point in a batch), every path field (its length and sample time)
    and the simulation section. Only the pinocchio engine batches. The worker checks the plants
    themselves again (:func:`~ilccf_cli.plant.same_plant`) and runs a point that does not fit
    alone: the key only groups, it never decides a result.
    """
    config = loaded.config
    if config.simulation.engine != "pinocchio":
        return ""
    robot = loaded.robot.model_dump(mode="python", exclude={"gains", "uncertainty"})
    digest = hashlib.sha256(loaded.urdf_file.read_bytes()).hexdigest()
    blob = json.dumps(
        [
            digest,
            robot,
            loaded.path.model_dump(mode="python"),
            config.simulation.model_dump(mode="python"),
        ],
        sort_keys=True,
        default=repr,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def batches(
    tasks: Sequence[PointTask], workers: int, cap: int = MAX_BATCH
) -> list[list[PointTask]]:
    """The tasks cut into batches: same ``batch_key``, in point order, evenly sized.

    A key's n points become max(min(n, 2 workers), ceil(n / cap)) batches of sizes differing by
    at most one (at least two batches per worker while there are points for them, at most
    ``cap`` points a batch); a task without a key is a batch of its own. Batches come in the
    order of their first point.
    """
    groups: dict[str, list[PointTask]] = {}
    out: list[list[PointTask]] = []
    for task in tasks:
        if task.batch_key:
            groups.setdefault(task.batch_key, []).append(task)
        else:
            out.append([task])
    for same in groups.values():
        n = len(same)
        count = max(min(n, 2 * max(workers, 1)), -(-n // cap))
        size, extra = divmod(n, count)
        start = 0
        for i in range(count):
            end = start + size + (1 if i < extra else 0)
            out.append(same[start:end])
            start = end
    return sorted(out, key=lambda batch: batch[0].index)


def plan(sweep: Sweep, keep_runs: bool = False) -> list[PointTask]:
    """Load and validate every point of ``sweep`` (InputError naming the point) and hash it."""
    experiment = sweep.experiment.resolve()
    tasks = []
    for point in sweep.points:
        try:
            loaded = load_experiment(experiment, parse_overrides(point.overrides))
            texts = effective_texts(loaded)
        except InputError as exc:
            raise InputError(f"{sweep.file}: point {point.index}: {exc}") from None
        tasks.append(
            PointTask(
                point.index,
                dict(point.params),
                point.overrides,
                str(experiment),
                loaded.config.name,
                config_hash(texts),
                keep_run=keep_runs,
                batch_key=batch_key(loaded),
            )
        )
    return tasks


def base_row(task: PointTask) -> Row:
    """The identifying columns of a point's row."""
    return {"point": task.index, **task.params, "name": task.name, "config_hash": task.config_hash}


def failed_row(task: PointTask, message: str, wall_time_s: float | None = None) -> Row:
    """The row of a point that did not produce a run."""
    return {
        **base_row(task),
        "status": "failed",
        "message": message,
        "wall_time_s": wall_time_s,
        "worker": socket.gethostname(),
        "finished_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    }


def _relabel(row: Row, task: PointTask) -> Row:
    """``row`` as the row of ``task`` (same config, maybe another point)."""
    return {**row, **base_row(task)}


@dataclass
class Outcome:
    """What a sweep did: rows by point, how many ran now and how many were already done."""

    rows: dict[int, Row]
    ran: int
    skipped: int


def run_sweep(
    client: Any,
    tasks: Sequence[PointTask],
    run_point: Callable[[PointTask], Row],
    previous: Iterable[Row],
    record: Callable[[Sequence[Row]], None],
    on_row: Callable[[Row], None] = lambda row: None,
    on_start: Callable[[int, int], None] = lambda total, skipped: None,
    runs: Path | None = None,
    run_batch: Callable[[Sequence[PointTask]], list[Row]] | None = None,
    workers: int = 1,
) -> Outcome:
    """Run the tasks not already in ``previous`` on ``client``; record the table after each.

    Parameters
    ----------
    client : distributed.Client
        Where the tasks run.
    tasks : sequence of PointTask
        The sweep's points (from :func:`plan`).
    run_point : callable
        Runs one task on a worker and returns its row (must be importable there).
    previous : iterable of dict
        Rows of the table as found (from a killed or finished earlier run of the sweep).
    record : callable
        Called with every row so far, in point order, after each point (writes the table).
    on_row : callable
        Called with each new row (progress).
    on_start : callable
        Called once with the number of points and of points already done.
    runs : Path, optional
        Folder for the run files the tasks return (``keep_run``), one per point
        (:func:`run_file_name`); the row's ``run_file`` names it.
    run_batch : callable, optional
        Runs several tasks in one batch on a worker and returns their rows in order (must be
        importable there); None runs every point alone.
    workers : int
        Workers of ``client`` (the batches are cut for them, :func:`batches`).

    Returns
    -------
    Outcome
    """
    from distributed import as_completed

    done = {row["config_hash"]: row for row in previous if row.get("status") in FINAL}
    by_hash: dict[str, list[PointTask]] = {}
    for task in tasks:
        by_hash.setdefault(task.config_hash, []).append(task)
    rows: dict[int, Row] = {}
    rows_files: dict[int, str] = {}  # point -> its kept run file, relative to the sweep folder
    pending: list[PointTask] = []
    for digest, same in by_hash.items():
        if digest in done:
            rows.update({t.index: _relabel(done[digest], t) for t in same})
        else:
            pending.append(same[0])
    on_start(len(tasks), len(rows))
    if rows:
        record([rows[i] for i in sorted(rows)])
    futures: dict[Any, list[PointTask]] = {}
    for batch in batches(pending, workers) if run_batch is not None else [[t] for t in pending]:
        first = batch[0]
        if len(batch) == 1:
            key = f"ilccf-point-{first.index}-{first.config_hash}"
            futures[client.submit(run_point, first, key=key)] = batch
        else:
            digest = hashlib.sha256("".join(t.config_hash for t in batch).encode()).hexdigest()
            key = f"ilccf-batch-{first.index}-{len(batch)}-{digest[:16]}"
            futures[client.submit(run_batch, batch, key=key)] = batch
    for future in as_completed(futures) if futures else ():
        batch = futures[future]
        try:
            result = future.result()
            got = [result] if len(batch) == 1 else list(result)
        except Exception as exc:  # the task raised, or its worker died (KilledWorker)
            got = [failed_row(task, f"{type(exc).__name__}: {exc}") for task in batch]
        finally:
            future.release()
        for task, row in zip(batch, got, strict=True):
            _take(task, row, by_hash, rows, rows_files, runs, len(tasks))
            record([rows[i] for i in sorted(rows)])
            on_row(row)
    ran = sum(len(by_hash[t.config_hash]) for t in pending)
    return Outcome(rows, ran=len(pending), skipped=len(tasks) - ran)


def _take(
    task: PointTask,
    row: Row,
    by_hash: dict[str, list[PointTask]],
    rows: dict[int, Row],
    rows_files: dict[int, str],
    runs: Path | None,
    points: int,
) -> None:
    """Enter ``task``'s row (and its kept run file) for every point of its config."""
    blob = row.pop("run_file", None)
    if blob is not None and runs is not None:
        for t in by_hash[task.config_hash]:
            kept = write_run_file(runs, run_file_name(t, points), blob)
            rows_files[t.index] = f"{runs.name}/{kept.name}"
    for t in by_hash[task.config_hash]:
        rows[t.index] = _relabel(row, t)
        if t.index in rows_files:
            rows[t.index]["run_file"] = rows_files[t.index]


def run_file_name(task: PointTask, points: int) -> str:
    """The kept run file of a point: ``<point>_<name>_<hash>.h5``, unique per point.

    The point's index (zero-padded to the sweep's width) comes first, so that files sort in
    point order and two points never share a file, whatever their names sanitise to; the name
    is made safe (:func:`~ilccf_cli.storage.safe_name`, at most 80 characters here); the first
    8 digits of the config hash tell points of another sweep in the same folder apart.
    """
    width = len(str(max(points - 1, 0)))
    return f"{task.index:0{width}d}_{safe_name(task.name)[:80]}_{task.config_hash[:8]}.h5"


def write_run_file(folder: Path, name: str, data: bytes) -> Path:
    """Write a point's run file bytes to ``folder``/``name`` atomically; never over another file.

    A file of that name already there is the same point of the same config (the name holds both),
    hence the same run (runs are reproducible): it is kept as it is. A write that fails leaves
    nothing (StorageError on a full disk).
    """
    out = folder / name
    tmp = folder / temporary_name(name, "tmp")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        remove_stale(folder, only=name)
        if out.exists():
            return out
        with open(tmp, "xb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.link(tmp, out)  # fails if a file of that name appeared meanwhile: nothing replaced
    except FileExistsError:
        pass
    except OSError as exc:
        raise StorageError(
            f"{out}: cannot keep the point's run file ({exc.strerror or exc}); the table as "
            "last written is kept"
        ) from None
    finally:
        tmp.unlink(missing_ok=True)
    return out
