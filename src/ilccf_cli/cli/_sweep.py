"""``ilccf sweep``: run the points of a sweep file on Dask distributed into one results table.

Each point runs on a worker as ``ilccf learn EXPERIMENT --set …`` would: the experiment is loaded
with the point's overrides, prepared, and run by ``experiment.record_run`` (hence the same ``run``),
and its row is summarized from the execution records as ``ilccf report --json`` summarizes a run
file (the same numbers: ``tests/test_throughput.py``). The run file is written, into a temporary
folder, only with ``--keep-runs`` (``tests/test_batch.py``: the rows are the same without it).
Points that share the true robot run as one batch (:func:`run_batch`).
"""

from __future__ import annotations

import errno
import json
import logging
import os
import re
import shutil
import signal
import socket
import stat
import sys
import tempfile
import time
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from threadpoolctl import threadpool_limits

from ilccf_cli._signals import INTERRUPTS
from ilccf_cli.cli._app import app, console, err_console, handle_errors
from ilccf_cli.cli._set import examples
from ilccf_cli.config import load_experiment, parse_overrides
from ilccf_cli.errors import InputError, StorageError
from ilccf_cli.experiment import prepare, process_preparation, record_run
from ilccf_cli.plant import Lockstep, batchable, make_plant, run_together, same_plant
from ilccf_cli.report import load_run, run_from_executions, summarize
from ilccf_cli.storage import remove_stale, temporary_name
from ilccf_cli.sweep import (
    CSV,
    FINAL,
    META,
    PARQUET,
    PointTask,
    Sweep,
    base_row,
    config_hash,
    failed_row,
    load_sweep,
    metrics_row,
    plan,
    read_meta,
    read_table,
    run_sweep,
    write_table,
)

SweepArg = Annotated[
    Path,
    typer.Argument(
        help="Sweep TOML (configs/sweeps/...).", metavar="SWEEP.toml", show_default=False
    ),
]


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextmanager
def _quiet() -> Iterator[None]:
    """Silence the run's console output on a worker (the driver shows the sweep's progress)."""
    saved = console.quiet, err_console.quiet
    console.quiet = err_console.quiet = True
    try:
        yield
    finally:
        console.quiet, err_console.quiet = saved


#: ``ILCCF_NO_BATCH`` values that leave batching on (any other value turns it off).
_BATCH_ON_VALUES = frozenset({"", "0", "false", "no", "off"})


def _no_batch() -> bool:
    """``ILCCF_NO_BATCH=1``: run every point alone (to compare; the results are the same).

    Read as ``ILCCF_NO_CACHE`` is: unset, empty, ``0``, ``false``, ``no`` or ``off`` (any case)
    leave batching on, any other value turns it off.
    """
    return os.environ.get("ILCCF_NO_BATCH", "").strip().lower() not in _BATCH_ON_VALUES


def _point_prefix() -> str:
    """``ilccf-point-<pid>-``: the point folders of a killed worker are found and removed."""
    remove_stale(Path(tempfile.gettempdir()), prefix="ilccf-point-")
    return f"ilccf-point-{os.getpid()}-"


def run_point(task: PointTask) -> dict[str, Any]:
    """Run one point on a worker and return its row (a failure is a row, not an exception).

    The run is what ``ilccf learn EXPERIMENT --set …`` does, on one BLAS thread (as
    ``handle_errors`` runs every command), with its console output silenced.
    """
    start, cpu = time.perf_counter(), time.process_time()
    with (
        threadpool_limits(limits=1, user_api="blas"),
        _quiet(),
        tempfile.TemporaryDirectory(prefix=_point_prefix()) as folder,
    ):
        ready = _ready(task, start)
        row = ready if isinstance(ready, dict) else _run_ready(task, ready, Path(folder))
    return _timed(row, time.perf_counter() - start, time.process_time() - cpu, 1)


def run_batch(tasks: Sequence[PointTask]) -> list[dict[str, Any]]:
    """Run several points on a worker as one batch; their rows in order (failures are rows).

    The points whose plants share the true robot (:func:`~ilccf_cli.plant.same_plant`) and the
    path length run in lockstep, one plant pass per tick for all (``plant.Lockstep``); the
    others run alone after them. Each point's run, file and row are those it gets alone (its
    signals bit for bit); the batch's wall and CPU time are shared equally by its points.
    """
    start, cpu = time.perf_counter(), time.process_time()
    rows: list[dict[str, Any] | None] = [None] * len(tasks)
    with (
        threadpool_limits(limits=1, user_api="blas"),
        _quiet(),
        tempfile.TemporaryDirectory(prefix=_point_prefix()) as folder,
    ):
        ready: dict[int, Any] = {}
        for i, task in enumerate(tasks):
            got = _ready(task, start)
            if isinstance(got, dict):
                rows[i] = got
            else:
                ready[i] = got
        together, plants = _compatible(ready)
        if len(together) > 1:
            lockstep = Lockstep(plants)
            works = [
                (lambda i=i, n=n: _run_ready(tasks[i], ready[i], Path(folder), lockstep.member(n)))
                for n, i in enumerate(together)
            ]
            for i, got in zip(together, run_together(lockstep, works), strict=True):
                rows[i] = (
                    got
                    if isinstance(got, dict)
                    else failed_row(tasks[i], f"{type(got).__name__}: {got}")
                )
        for i in ready:
            if rows[i] is None:
                rows[i] = _run_ready(tasks[i], ready[i], Path(folder))
    n = len(tasks)
    wall, spent = time.perf_counter() - start, time.process_time() - cpu
    return [_timed(row, wall / n, spent / n, n) for row in rows if row is not None]


def _compatible(ready: dict[int, Any]) -> tuple[list[int], list[Any]]:
    """The points that can run in lockstep with the first batchable one, and their plants."""
    together: list[int] = []
    plants: list[Any] = []
    for i, prepared in ready.items():
        sim = prepared.loaded.config.simulation
        plant: Any = make_plant(prepared.scenario, sim.substeps, sim.engine)
        if not batchable(plant):
            continue
        samples = prepared.scenario.path.samples
        if not plants or (
            same_plant(plants[0], plant) and samples == ready[together[0]].scenario.path.samples
        ):
            together.append(i)
            plants.append(plant)
    return together, plants


def _ready(task: PointTask, start: float) -> Any:
    """The prepared point of ``task``, or its failed row (bad input, another config)."""
    try:
        loaded = load_experiment(Path(task.experiment), parse_overrides(task.overrides))
        # Robot, path and floors are shared with the worker's earlier points where their
        # config content agrees (experiment._shared); the regulator files go to loaded.texts.
        prepared = prepare(loaded, process_preparation())
    except Exception as exc:  # a failed point is a row; the sweep goes on
        return failed_row(task, f"{type(exc).__name__}: {exc}", time.perf_counter() - start)
    digest = config_hash(loaded.texts)
    if digest != task.config_hash:
        return failed_row(
            task,
            f"the config files on worker {socket.gethostname()} differ from those where "
            f"the sweep started (hash {digest}, expected {task.config_hash}): workers "
            "need the same files at the same paths",
            time.perf_counter() - start,
        )
    return prepared


def _run_ready(task: PointTask, prepared: Any, folder: Path, plant: Any = None) -> dict[str, Any]:
    """Run a prepared point into a run file in ``folder`` and summarize it as its row."""
    start = time.perf_counter()
    row: dict[str, Any] = base_row(task)
    try:
        own = folder / str(task.index)  # a batch's points share the worker's folder
        own.mkdir(exist_ok=True)
        out = own / f"{task.name}.h5"
        executions = prepared.loaded.config.learning.iterations + 1
        # Without --keep-runs no run file is written: the row comes from the execution records
        # (the numbers of the file read back), and a run with no completed execution is the
        # same missing file either way.
        kept = out if task.keep_run else None
        outcome = record_run(prepared, kept, learn=True, executions=executions, plant=plant)
        summary = summarize(_recorded(prepared, out, outcome))
        floor = float(prepared.floor_mm)  # the run file's measurement_floor_mm
        row |= {"status": summary.status, "message": summary.message}
        row |= metrics_row(summary, floor)
        if task.keep_run:
            row["run_file"] = out.read_bytes()
    except Exception as exc:  # a failed point is a row; the sweep goes on
        return failed_row(task, f"{type(exc).__name__}: {exc}", time.perf_counter() - start)
    return row


def _timed(row: dict[str, Any], wall: float, cpu: float, points: int) -> dict[str, Any]:
    """``row`` with its worker-side timing (a failed row keeps the time it had)."""
    if row.get("status") == "failed":
        return row | {"batch_points": points}
    return row | {
        "wall_time_s": wall,
        "cpu_time_s": cpu,
        "worker": socket.gethostname(),
        "finished_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "batch_points": points,
    }


_ADDRESS = re.compile(
    r"^(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?"
    r"(?P<host>[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?|\[[0-9A-Fa-f:.]+\]):(?P<port>\d{1,5})$"
)
#: Schemes of a Dask scheduler another process can reach.
_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")


def check_scheduler(address: str) -> str:
    """``address`` if it is a scheduler's (``tcp://host:8786``, ``host:8786``); else InputError.

    Checked before anything is created or started: a bad address refuses the sweep at once.
    """
    match = _ADDRESS.match(address.strip())
    scheme = (match.group("scheme") or "tcp").lower() if match else ""
    if match is None or scheme not in _SCHEMES or not 0 < int(match.group("port")) < 65536:
        found = f"the scheme {scheme}://" if match and scheme not in _SCHEMES else repr(address)
        raise InputError(
            f"--scheduler {address}: expected a Dask scheduler address such as "
            f"tcp://host:8786 ({', '.join(_SCHEMES)}; host:port means tcp), found {found}"
        )
    return address.strip()


def _recorded(prepared: Any, out: Path, outcome: Any) -> Any:
    """The run just recorded into ``out``, as :func:`load_run` would read it back.

    From the execution records the file was written from (the same numbers, without reading
    and verifying the whole file again); read from the file when none was kept.
    """
    if not outcome.kept:
        return load_run(out)  # no file: the same error as reading it
    scenario = prepared.scenario
    return run_from_executions(
        out,
        prepared.loaded.config.name,
        outcome.status,
        outcome.message,
        True,
        outcome.executions,
        scenario.true_robot.limits,
        scenario.path.q[0],
    )


def _client(scheduler: str | None, workers: int | None) -> tuple[Any, Any]:
    """A Client on ``scheduler`` or on a new LocalCluster, and that cluster (or None)."""
    import dask
    from distributed import Client, LocalCluster

    _quiet_distributed()
    if scheduler is not None:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, ValueError, TypeError) as exc:
            reason = " ".join(str(exc).split())[:200] or type(exc).__name__
            raise InputError(f"--scheduler {scheduler}: cannot connect: {reason}") from None
    # The workers' statistical profiler samples every task's stack 100 times a second (for the
    # dashboard, which a sweep does not start): off, it leaves that CPU and GIL to the points.
    dask.config.set({"distributed.worker.profile.enabled": False})
    cluster = LocalCluster(
        n_workers=workers or _cores(),
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        # No dashboard, but the scheduler still serves HTTP (health, metrics) on port 8787 by
        # default and warns on standard error when another sweep has it: any free local port.
        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
        silence_logs=logging.CRITICAL,
    )
    return Client(cluster), cluster


def _quiet_distributed() -> None:
    """No log line of Dask's on the terminal (a killed worker is a failed row, said once).

    Also keeps the multiprocessing resource tracker of a stopped sweep from printing its
    "leaked semaphore" warning: its process inherits the warning filters from here.
    """
    for name in ("distributed", "distributed.scheduler", "distributed.nanny", "distributed.worker"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    quiet = "ignore::UserWarning:multiprocessing.resource_tracker"
    if quiet not in sys.warnoptions:
        sys.warnoptions.append(quiet)
    warnings.filterwarnings("ignore", category=UserWarning, module="multiprocessing")


def _meta(sweep: Sweep, tasks: Sequence[PointTask]) -> dict[str, Any]:
    spec = sweep.spec
    return {
        "name": spec.name,
        "description": spec.description,
        "kind": spec.kind,
        "file": str(sweep.file),
        "experiment": str(sweep.experiment),
        "axes": list(sweep.axes),
        "set": {k: v for k, v in spec.set.items()},
        "points": len(tasks),
    }


def _first_columns(sweep: Sweep) -> list[str]:
    params = (["draw"] if sweep.spec.kind == "monte-carlo" else []) + list(sweep.axes)
    return ["point", *params, "name", "config_hash", "status", "message"]


@app.command(
    epilog=examples(
        "ilccf sweep configs/sweeps/case1_rho.toml --workers 2",
        "ilccf report sweeps/case1_rho --plots sweeps/case1_rho/figures",
    )
)
@handle_errors
def sweep(
    sweep_file: SweepArg,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            help="Address of a running Dask scheduler (tcp://host:8786). Default: a local "
            "cluster of one single-threaded worker process per core.",
        ),
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers", "-w", min=1, help="Workers of the local cluster (default: cores)."
        ),
    ] = None,
    folder: Annotated[
        Path | None,
        typer.Option("--dir", "-d", help="Folder of the results (default: sweeps/<name>)."),
    ] = None,
    keep_runs: Annotated[
        bool, typer.Option("--keep-runs", help="Keep every point's HDF5 run file in DIR/runs/.")
    ] = False,
) -> None:
    """Run every point of a sweep file; write DIR/results.parquet and results.csv.

    A rerun of the same command resumes: points whose config hash is already in the table with
    status complete or diverged are skipped, failed ones run again.
    """
    loaded = load_sweep(sweep_file)
    if scheduler is not None and workers is not None:
        raise InputError("--workers sets the size of the local cluster; omit it with --scheduler")
    if scheduler is not None:
        scheduler = check_scheduler(scheduler)  # before anything is created or started
    tasks = plan(loaded, keep_runs)  # every point validated before a worker starts
    out = folder if folder is not None else Path("sweeps") / loaded.spec.name
    _check_folder(out, tasks)
    made = _Made(out)  # what this sweep creates, removed if it ends before its first row
    lock = made.lock()

    def kept() -> str:
        if made.undo():
            return f"nothing recorded, {out} removed"
        return (
            f"{len(read_table(out))} of {len(tasks)} point(s) in {out / PARQUET}; rerun the same "
            "command to resume"
        )

    # SIGINT/SIGTERM stop the sweep at once (the process-wide policy, ilccf_cli._signals): the
    # table is written atomically after every point, so it is whole whenever the stop comes.
    try:
        with INTERRUPTS.cleanup(lock.close), INTERRUPTS.telling(kept):
            _sweep_into(out, loaded, tasks, scheduler, workers, keep_runs)
    except KeyboardInterrupt:  # signals not taken over (in-process use): Python's default
        err_console.print(f"interrupted: {kept()}")
        raise typer.Exit(130) from None
    except BaseException:
        lock.close()
        made.undo()
        raise
    finally:
        lock.close()


def _local_processes(client: Any) -> list[tuple[int, int]]:
    """(nanny, worker) pids of every worker of a local cluster (empty if they cannot be asked)."""
    try:
        found = client.run(lambda: (os.getppid(), os.getpid()))
    except Exception:  # noqa: BLE001 - only a faster stop is lost
        return []
    return [tuple(pids) for pids in found.values()]


def _stop_local(processes: Sequence[tuple[int, int]]) -> None:
    """On a stop at once: end the local workers and remove their points' temporary folders.

    They would end with the driver anyway (their nannies watch it), but a worker killed in the
    middle of a point leaves that point's folder; done here, a stopped sweep leaves none.
    """
    for nanny, worker in processes:
        for pid in (nanny, worker):
            if pid in (os.getpid(), os.getppid(), 1):  # a local nanny lives in this process
                continue
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
    folder = Path(tempfile.gettempdir())
    for _, worker in processes:
        for stale in folder.glob(f"ilccf-point-{worker}-*"):
            shutil.rmtree(stale, ignore_errors=True)


def _check_folder(out: Path, tasks: Sequence[PointTask]) -> None:
    """Refuse a --dir that is not a folder, or holds what is not this sweep's (read only)."""
    if out.exists() and not out.is_dir():
        raise InputError(f"--dir {out}: exists and is not a folder")
    lock = out / ".lock"
    if lock.is_symlink() or (lock.exists() and not lock.is_file()):
        raise InputError(f"--dir {out}: {lock} exists and is not a regular file")
    if not out.is_dir():
        return
    rows = read_table(out)
    hashes = {t.config_hash for t in tasks}
    other = [r for r in rows if r.get("config_hash") not in hashes]
    if other:
        name = "another sweep"
        if (out / META).is_file():
            try:
                name = f"the sweep {read_meta(out).get('name')!r}"
            except InputError:
                pass
        raise InputError(
            f"--dir {out}: holds {len(other)} row(s) of {name} that are not points of this one "
            "(another sweep, or the sweep file changed); refusing to mix or drop them: choose "
            "another --dir"
        )


class _Made:
    """The folder, lock and files a sweep creates, to be removed if it records no row."""

    def __init__(self, out: Path) -> None:
        self.out = out
        top = out
        while not top.parent.exists() and top.parent != top:
            top = top.parent
        self.top = None if out.exists() else top  # the first folder this sweep creates
        self.files = [
            out / name for name in (".lock", "sweep.toml", META) if not (out / name).exists()
        ]
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"--dir {out}: cannot create the folder ({exc.strerror})") from None

    def lock(self) -> Any:
        try:
            return _lock(self.out)
        except BaseException:
            self.undo()
            raise

    def undo(self) -> bool:
        """Remove what this sweep created, if it has no table yet; True if it did."""
        if (self.out / PARQUET).exists():
            return False
        if self.top is not None:
            shutil.rmtree(self.top, ignore_errors=True)
            return True
        for file in self.files:
            try:
                file.unlink(missing_ok=True)
            except OSError:
                pass
        return False


def _lock(folder: Path) -> Any:
    """Hold an exclusive lock on ``folder``/.lock (released when closed, or when killed)."""
    try:  # never through a link, never waiting on a FIFO; held for the whole sweep
        flags = os.O_WRONLY | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK
        fd = os.open(folder / ".lock", flags, 0o644)
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise IsADirectoryError(errno.EISDIR, "not a regular file")
        handle = os.fdopen(fd, "w")
    except OSError as exc:
        raise InputError(
            f"--dir {folder}: cannot create the lock {folder / '.lock'} ({exc.strerror})"
        ) from None
    try:
        import fcntl
    except ImportError:  # not on a POSIX system: no lock
        return handle
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        raise InputError(f"{folder}: another ilccf sweep is writing this folder") from None
    return handle


def _write_text(file: Path, text: str) -> None:
    """Replace ``file`` with ``text`` atomically; StorageError on a full disk."""
    tmp = file.with_name(temporary_name(file.name, "tmp"))
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, file)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        error = StorageError if exc.errno == errno.ENOSPC else InputError
        raise error(f"{file}: cannot write ({exc.strerror or exc})") from None


def _sweep_into(
    out: Path,
    loaded: Sweep,
    tasks: list[PointTask],
    scheduler: str | None,
    workers: int | None,
    keep_runs: bool,
) -> None:
    """Run the sweep's points not yet in ``out``'s table; print the outcome (exit 1 on failures)."""
    remove_stale(out)  # temporaries of a sweep killed while writing (table, meta, kept runs)
    if keep_runs:
        remove_stale(out / "runs")
    previous = read_table(out)
    _check_folder(out, tasks)  # again, under the lock
    hashes = {t.config_hash for t in tasks}
    first = _first_columns(loaded)
    counts = {"complete": 0, "diverged": 0, "failed": 0}

    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(bar_width=30),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
        TextColumn("{task.fields[counts]}"),
    )

    def counts_text() -> str:
        return f"[red]{counts['failed']} failed[/] · [yellow]{counts['diverged']} diverged[/]"

    start = time.perf_counter()
    final = {r["config_hash"] for r in previous if r.get("status") in FINAL}
    todo = [t for t in tasks if t.config_hash not in final]
    client, cluster = _client(scheduler, workers) if todo else (None, None)
    try:
        # Written once the scheduler answered: a refused sweep leaves no folder behind.
        _write_text(out / "sweep.toml", loaded.text)
        _write_text(out / META, json.dumps(_meta(loaded, tasks), indent=2))
        n_workers = len(client.scheduler_info().get("workers", {})) if client else 0
        where = scheduler or f"local cluster, {n_workers} worker process(es)"
        where = where if client else "no worker (every point is in the table)"
        console.print(f"[bold]{loaded.spec.name}[/]: {len(tasks)} point(s) on {where} → {out}")
        with Progress(*columns, console=console, transient=False) as progress:
            bar = progress.add_task(loaded.spec.name, total=len(tasks), counts=counts_text())

            def on_start(total: int, skipped: int) -> None:
                for row in previous:
                    if row.get("config_hash") in hashes and row.get("status") in counts:
                        if row["status"] != "failed":
                            counts[row["status"]] += 1
                progress.update(bar, completed=skipped, counts=counts_text())
                if skipped:
                    progress.console.print(
                        f"resuming: {skipped} of {total} point(s) already in {out / PARQUET}"
                    )

            def on_row(row: dict[str, Any]) -> None:
                status = str(row.get("status"))
                counts[status] = counts.get(status, 0) + 1
                progress.update(bar, advance=1, counts=counts_text())
                if status == "failed":
                    progress.console.print(
                        f"[red]point {row['point']} failed:[/] {row.get('message', '')}"
                    )

            local = _local_processes(client) if cluster is not None else []
            with INTERRUPTS.cleanup(lambda: _stop_local(local)):
                outcome = run_sweep(
                    client,
                    tasks,
                    run_point,
                    previous,
                    lambda rows: write_table(out, rows, first),
                    on_row,
                    on_start,
                    runs=out / "runs" if keep_runs else None,
                    run_batch=None if _no_batch() else run_batch,
                    workers=max(n_workers, 1),
                )
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    elapsed = time.perf_counter() - start
    rows = list(outcome.rows.values())
    by_status = {s: sum(1 for r in rows if r.get("status") == s) for s in counts}
    rate = f", {60.0 * outcome.ran / elapsed:.3g} points/minute" if outcome.ran else ""
    console.print(
        f"{len(rows)} point(s): {by_status['complete']} complete, {by_status['diverged']} "
        f"diverged, {by_status['failed']} failed; ran {outcome.ran} in {elapsed:.1f} s{rate}"
    )
    console.print(f"wrote {out / PARQUET} and {out / CSV}")
    if by_status["failed"]:
        err_console.print(
            f"error: {by_status['failed']} point(s) failed (their rows hold the messages); "
            "rerun the same command to retry them"
        )
        raise typer.Exit(1)
