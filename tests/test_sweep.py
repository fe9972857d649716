"""Sweeps: sweep files, the results table, and `ilccf sweep` on a LocalCluster of 2 workers.

The must-show claims of issue 16 are tests here: a 4-point sweep gives every point bit-identical
metrics to `ilccf learn` with the same `--set` overrides; a sweep killed with SIGKILL resumes to
the table of an uninterrupted run without running a finished point again; a diverging point (the
paper's design) is a `diverged` row while the other points complete.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.errors import InputError
from ilccf_cli.report import load_run, summarize
from ilccf_cli.sweep import RUN_COLUMNS, load_sweep, metrics_row, plan, read_table, write_table

from .conftest import CONFIGS

runner = CliRunner()
CASE1 = CONFIGS / "experiments/case1_fixed_rho025.toml"
PAPER = CONFIGS / "experiments/case1_paper_design.toml"

TINY = f"""
name = "tiny"
experiment = "{CASE1}"
kind = "grid"

[set]
learning.iterations = 1

[axes]
"regulator.rho" = [0.2, 0.4]
learning.n_e = [20, 30]
"""


def write(folder: Path, name: str, text: str) -> Path:
    file = folder / name
    file.write_text(text)
    return file


def ilccf(*args: str, **kwargs: object) -> subprocess.Popen[str]:
    """`ilccf ARGS` in a new process group (so that a test can kill it with its workers)."""
    code = "from ilccf_cli.cli import main; main()"
    return subprocess.Popen(
        [sys.executable, "-c", code, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
        **kwargs,  # type: ignore[arg-type]
    )


def sweep(file: Path, folder: Path, *options: str, code: int = 0) -> str:
    proc = ilccf("sweep", str(file), "-d", str(folder), *options)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == code, out
    return out


def results(rows: list[dict]) -> list[dict]:
    """The rows without the columns that differ between two runs of one point."""
    return [{k: v for k, v in r.items() if k not in RUN_COLUMNS} for r in rows]


# --- sweep files ---------------------------------------------------------------------------------
def test_range_values_are_rounded_and_include_stop(tmp_path: Path) -> None:
    text = TINY.replace("[0.2, 0.4]", "{ start = 0.1, stop = 0.9, step = 0.1 }")
    text = text.replace("[20, 30]", "{ start = 10, stop = 60, step = 25 }")
    loaded = load_sweep(write(tmp_path, "s.toml", text))
    rho = sorted({p.params["regulator.rho"] for p in loaded.points})
    assert rho == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    n_e = sorted({p.params["learning.n_e"] for p in loaded.points})
    assert n_e == [10, 35, 60] and all(isinstance(v, int) for v in n_e)


def test_grid_is_the_product_with_the_last_axis_fastest(tmp_path: Path) -> None:
    loaded = load_sweep(write(tmp_path, "s.toml", TINY))
    assert [tuple(p.params.values()) for p in loaded.points] == [
        (0.2, 20),
        (0.2, 30),
        (0.4, 20),
        (0.4, 30),
    ]
    assert loaded.points[1].overrides == (
        "learning.iterations=1",
        "regulator.rho=0.2",
        "learning.n_e=30",
    )


def test_zip_pairs_values_and_refuses_unequal_lengths(tmp_path: Path) -> None:
    loaded = load_sweep(write(tmp_path, "s.toml", TINY.replace('"grid"', '"zip"')))
    assert [tuple(p.params.values()) for p in loaded.points] == [(0.2, 20), (0.4, 30)]
    bad = TINY.replace('"grid"', '"zip"').replace("[20, 30]", "[20, 30, 40]")
    with pytest.raises(InputError, match=r"axes of one length .* regulator.rho: 2, "):
        load_sweep(write(tmp_path, "b.toml", bad))


MONTE_CARLO = f"""
name = "mc"
experiment = "{CASE1}"
kind = "monte-carlo"
draws = 5
seed = 11

[axes]
"robot.uncertainty.seed" = {{ distribution = "seed" }}
"regulator.rho" = {{ distribution = "uniform", low = 0.2, high = 0.4 }}
"""


def test_monte_carlo_draws_are_seeded(tmp_path: Path) -> None:
    a = load_sweep(write(tmp_path, "a.toml", MONTE_CARLO)).points
    b = load_sweep(write(tmp_path, "b.toml", MONTE_CARLO)).points
    c = load_sweep(write(tmp_path, "c.toml", MONTE_CARLO.replace("seed = 11", "seed = 12"))).points
    assert a == b and a != c
    assert [p.params["draw"] for p in a] == list(range(5))
    assert all(0.2 <= p.params["regulator.rho"] < 0.4 for p in a)
    assert all(isinstance(p.params["robot.uncertainty.seed"], int) for p in a)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ('kind = "grid"', 'kind = "cartesian"', r"s.toml:4: field 'kind': expected one of grid"),
        ("[0.2, 0.4]", "{ start = 0.5, stop = 0.1, step = 0.1 }", r"expected stop >= start"),
        ("[0.2, 0.4]", "{ start = 0.1, stop = 0.5 }", r"exactly one of step and num"),
        ("learning.iterations = 1", '"regulator.rho" = 0.3', r"'set.regulator.rho': the key is"),
        ('experiment = "', 'experimnt = "', r"field 'experimnt': unknown key"),
    ],
)
def test_bad_sweep_file_is_one_error(tmp_path: Path, old: str, new: str, match: str) -> None:
    with pytest.raises(InputError, match=match):
        load_sweep(write(tmp_path, "s.toml", TINY.replace(old, new)))


def test_bad_axis_value_names_the_point_and_the_override(tmp_path: Path) -> None:
    file = write(tmp_path, "s.toml", TINY.replace("[0.2, 0.4]", "[0.2, 1.5]"))
    result = runner.invoke(app, ["sweep", str(file), "-d", str(tmp_path / "out")])
    assert result.exit_code == 2
    out = " ".join(result.output.split())
    assert "s.toml: point 2: --set regulator.rho=1.5: field 'regulator.rho'" in out, out
    assert not (tmp_path / "out").exists()  # nothing started


def test_config_hash_is_of_the_effective_config(tmp_path: Path) -> None:
    tasks = plan(load_sweep(write(tmp_path, "s.toml", TINY)))
    assert len({t.config_hash for t in tasks}) == 4
    again = plan(load_sweep(write(tmp_path, "t.toml", TINY.replace('"tiny"', '"other"'))))
    assert [t.config_hash for t in tasks] == [t.config_hash for t in again]


def test_config_hash_does_not_depend_on_where_the_configs_lie(tmp_path: Path) -> None:
    # The effective config of an overridden point starts with a comment naming the experiment's
    # absolute path; a moved checkout must still resume its sweep folders.
    moved = tmp_path / "moved" / "configs"
    shutil.copytree(CONFIGS, moved)
    here = plan(load_sweep(write(tmp_path, "a.toml", TINY)))
    there_text = TINY.replace(str(CASE1), str(moved / "experiments/case1_fixed_rho025.toml"))
    there = plan(load_sweep(write(tmp_path, "b.toml", there_text)))
    assert [t.config_hash for t in here] == [t.config_hash for t in there]
    assert len({t.config_hash for t in here}) == 4


def test_table_round_trips_and_leaves_no_temporary_file(tmp_path: Path) -> None:
    rows = [
        {"point": 1, "x": 0.5, "status": "complete", "list": [1.0, None], "flag": None},
        {"point": 0, "x": 0.25, "status": "diverged", "list": [2.0], "flag": True},
    ]
    write_table(tmp_path, rows, ["point", "x"])
    back = read_table(tmp_path)
    assert back == sorted(rows, key=lambda r: r["point"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.csv", "results.parquet"]
    header = (tmp_path / "results.csv").read_text().splitlines()[0]
    assert header.startswith("point,x,")


# --- ilccf sweep on a LocalCluster of 2 workers --------------------------------------------------
@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    """The 4-point sweep TINY run once, uninterrupted, on 2 workers: (sweep file, dir, output)."""
    folder = tmp_path_factory.mktemp("tiny")
    file = write(folder, "tiny.toml", TINY)
    out = sweep(file, folder / "out", "--workers", "2", "--keep-runs")
    return file, folder / "out", out


@pytest.mark.slow
def test_sweep_metrics_are_bit_identical_to_learn_with_the_same_overrides(
    tiny_sweep: tuple[Path, Path, str], tmp_path: Path
) -> None:
    file, folder, out = tiny_sweep
    assert "4 complete, 0 diverged, 0 failed" in " ".join(out.split())
    rows = read_table(folder)
    assert [r["point"] for r in rows] == [0, 1, 2, 3]
    assert (folder / "results.csv").is_file()
    for point, row in zip(load_sweep(file).points, rows, strict=True):
        args = ["learn", str(CASE1), "-d", str(tmp_path)]
        for o in point.overrides:
            args += ["--set", o]
        result = runner.invoke(app, args)
        assert result.exit_code == 0, result.output
        run_file = tmp_path / f"{row['name']}.h5"
        summary = summarize(load_run(run_file))
        with h5py.File(run_file, "r") as f:
            floor = float(f.attrs["measurement_floor_mm"])
        expected = metrics_row(summary, floor)
        got = {k: row[k] for k in expected}
        assert got == expected  # exact: == on every float, list and count
        document = json.loads(runner.invoke(app, ["report", "--json", str(run_file)]).output)
        assert row["best_rms_position_mm"] == document["runs"][0]["best"]["rms_position_mm"]
        assert row["status"] == "complete" and math.isfinite(row["wall_time_s"])
        # --keep-runs: the point's own run file is kept beside the table, named per point
        assert row["run_file"].startswith(f"runs/{point.index}_{row['name']}_")
        kept = summarize(load_run(folder / row["run_file"]))
        assert metrics_row(kept, floor) == expected


@pytest.mark.slow
def test_killed_sweep_resumes_to_the_uninterrupted_table_without_rerunning_a_point(
    tiny_sweep: tuple[Path, Path, str], tmp_path: Path
) -> None:
    file, uninterrupted, _ = tiny_sweep
    folder = tmp_path / "out"
    # --keep-runs as in the uninterrupted sweep: the table's run_file column says where each
    # point's run file is kept, so both tables must be made with the same option
    proc = ilccf("sweep", str(file), "-d", str(folder), "--workers", "1", "--keep-runs")
    deadline = time.monotonic() + 240
    killed: list[dict] = []
    while time.monotonic() < deadline and proc.poll() is None:
        killed = read_table(folder) if (folder / "results.parquet").exists() else []
        if killed:
            os.killpg(proc.pid, signal.SIGKILL)  # the driver, its scheduler and its workers
            break
        time.sleep(0.02)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, "the sweep ended before it could be killed"
    assert 1 <= len(killed) < 4
    killed = read_table(folder)  # the table as the kill left it: whole, readable
    print(f"killed with {len(killed)} of 4 points in the table")

    out = " ".join(sweep(file, folder, "--workers", "2", "--keep-runs").split())
    assert f"resuming: {len(killed)} of 4 point(s) already in" in out
    assert f"ran {4 - len(killed)} in" in out
    final = read_table(folder)
    assert results(final) == results(read_table(uninterrupted))
    for before in killed:  # a finished point was not run again: same worker-side timing
        assert final[before["point"]] == before


@pytest.mark.slow
def test_finished_sweep_reruns_nothing_and_keeps_its_table(
    tiny_sweep: tuple[Path, Path, str], tmp_path: Path
) -> None:
    file, done, _ = tiny_sweep
    shutil.copytree(done, tmp_path / "out")
    result = runner.invoke(app, ["sweep", str(file), "-d", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    out = " ".join(result.output.split())
    assert "no worker (every point is in the table)" in out and "ran 0 in" in out
    assert read_table(tmp_path / "out") == read_table(done)


@pytest.mark.slow
def test_diverging_and_failing_points_are_rows_and_the_others_complete(tmp_path: Path) -> None:
    text = f"""
name = "designs"
experiment = "{PAPER}"
kind = "zip"
set = {{ "learning.iterations" = 1 }}

[axes]
"learning.design" = ["paper", "robust", "robust"]
"measurement.learning" = [[], [], ["filter"]]
"measurement.filter.cutoff_hz" = [50.0, 50.0, 800.0]   # above the 500 Hz Nyquist: fails
"""
    file = write(tmp_path, "designs.toml", text)
    out = " ".join(sweep(file, tmp_path / "out", "--workers", "2", code=1).split())
    assert "1 complete, 1 diverged, 1 failed" in out
    assert "point 2 failed: InputError: --set measurement.filter.cutoff_hz=800.0" in out
    paper, robust, failed = read_table(tmp_path / "out")
    assert paper["status"] == "diverged" and "left its limits" in paper["message"]
    assert paper["executions"] >= 1 and paper["best_iteration"] is None
    assert robust["status"] == "complete" and robust["best_iteration"] == 1
    assert robust["best_rms_position_mm"] < robust["baseline_rms_position_mm"]
    assert failed["status"] == "failed" and "Nyquist" in failed["message"]
    # a rerun runs the failed point again, and only it
    again = " ".join(sweep(file, tmp_path / "out", "--workers", "1", code=1).split())
    assert "resuming: 2 of 3 point(s)" in again and "ran 1 in" in again


def test_a_sweep_folder_in_use_is_refused(tmp_path: Path) -> None:
    from ilccf_cli.cli._sweep import _lock

    file = write(tmp_path, "s.toml", TINY)
    (tmp_path / "out").mkdir()
    held = _lock(tmp_path / "out")
    try:
        result = runner.invoke(app, ["sweep", str(file), "-d", str(tmp_path / "out")])
    finally:
        held.close()
    assert result.exit_code == 2
    assert "another ilccf sweep is writing this folder" in " ".join(result.output.split())


# --- ilccf report SWEEP_DIR ----------------------------------------------------------------------
def fake_sweep(folder: Path, kind: str, axes: list[str], rows: list[dict]) -> Path:
    """A sweep folder with a given table (no run): what `ilccf sweep` writes."""
    folder.mkdir(parents=True, exist_ok=True)
    write_table(folder, rows, ["point", *axes])
    meta = {"name": "fake", "kind": kind, "axes": axes, "points": len(rows)}
    (folder / "sweep.json").write_text(json.dumps(meta))
    return folder


def fake_row(point: int, best: float | None, status: str = "complete", **extra: object) -> dict:
    per = [5.0, 2.0, best] if best is not None else [5.0]
    return {
        "point": point,
        "status": status,
        "message": "" if status == "complete" else "execution 1: guard",
        "baseline_rms_position_mm": 5.0,
        "best_rms_position_mm": best,
        "last_rms_position_mm": per[-1],
        "measurement_floor_mm": 0.01,
        "rms_position_mm_per_execution": per,
        "rms_position_mm_true_per_execution": [p * 1.01 for p in per],
        **extra,
    }


@pytest.mark.slow
def test_report_of_a_sweep_folder_is_sorted_by_best_rms(tmp_path: Path) -> None:
    rows = [
        fake_row(0, 0.9, **{"regulator.rho": 0.1}),
        fake_row(1, None, "diverged", **{"regulator.rho": 0.5}),
        fake_row(2, 0.3, **{"regulator.rho": 0.9}),
    ]
    folder = fake_sweep(tmp_path / "s", "grid", ["regulator.rho"], rows)
    result = runner.invoke(app, ["report", str(folder), "--json"])
    assert result.exit_code == 0, result.output
    assert [r["point"] for r in json.loads(result.output)["rows"]] == [2, 0, 1]
    plots = tmp_path / "plots"
    result = runner.invoke(app, ["report", str(folder), "--plots", str(plots)])
    assert result.exit_code == 0, result.output
    assert "point 1: diverged: execution 1: guard" in " ".join(result.output.split())
    assert (plots / "sweep_regulator.rho.png").stat().st_size > 10_000


@pytest.mark.slow
def test_report_plots_the_monte_carlo_quantile_band(tmp_path: Path) -> None:
    rows = [
        fake_row(i, 0.2 + 0.01 * i, draw=i, **{"robot.uncertainty.seed": 7 * i}) for i in range(9)
    ]
    rows.append(fake_row(9, None, "diverged", draw=9, **{"robot.uncertainty.seed": 1}))
    folder = fake_sweep(tmp_path / "mc", "monte-carlo", ["robot.uncertainty.seed"], rows)
    result = runner.invoke(app, ["report", str(folder), "--plots", str(tmp_path / "p")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "p" / "sweep_quantiles.png").stat().st_size > 10_000


def test_report_refuses_a_folder_that_is_not_a_sweep(tmp_path: Path) -> None:
    # A folder is a sweep folder or a folder of run files; this one is neither.
    result = runner.invoke(app, ["report", str(tmp_path)])
    assert result.exit_code == 2
    assert (
        f"error: {tmp_path}: expected run files (*.h5) or a sweep folder (results.parquet and "
        "sweep.json written by ilccf sweep), found neither"
    ) in " ".join(result.output.split())


@pytest.mark.slow
def test_sweep_runs_on_an_existing_scheduler(tmp_path: Path) -> None:
    """--scheduler: a dask scheduler and a worker started as the README shows, on one host."""
    info = tmp_path / "scheduler.json"
    dask = [str(Path(sys.executable).parent / "dask")]
    common = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "start_new_session": True}
    scheduler = subprocess.Popen(
        [*dask, "scheduler", "--port", "0", "--no-dashboard", "--scheduler-file", str(info)],
        **common,  # type: ignore[call-overload]
    )
    worker = None
    try:
        deadline = time.monotonic() + 60
        while not info.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        worker = subprocess.Popen(
            [*dask, "worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
            **common,  # type: ignore[call-overload]
        )
        text = TINY.replace("[20, 30]", "[30]")
        file = write(tmp_path, "s.toml", text)
        out = " ".join(sweep(file, tmp_path / "out", "--scheduler", address).split())
        assert f"2 point(s) on {address}" in out and "2 complete" in out
        rows = read_table(tmp_path / "out")
        assert [r["status"] for r in rows] == ["complete", "complete"]
    finally:
        for proc in (worker, scheduler):
            if proc is not None:
                os.killpg(proc.pid, signal.SIGTERM)
                proc.wait(timeout=30)


# --- the engine with a stand-in for the run ------------------------------------------------------
def fake_point(task):  # type: ignore[no-untyped-def]
    """Stand-in for run_point: a row from the parameters, a failure for x = 3."""
    from ilccf_cli.sweep import base_row

    if task.params["x"] == 3:
        raise RuntimeError("boom")
    return {**base_row(task), "status": "complete", "message": "", "y": 2 * task.params["x"]}


@pytest.mark.slow
def test_engine_skips_done_points_shares_equal_configs_and_records_failures() -> None:
    from distributed import Client

    from ilccf_cli.sweep import PointTask, run_sweep

    def task(i: int, x: int, digest: str) -> PointTask:
        return PointTask(i, {"x": x}, (f"x={x}",), "e.toml", f"n{x}", digest)

    tasks = [task(0, 1, "h1"), task(1, 2, "h2"), task(2, 2, "h2"), task(3, 3, "h3")]
    previous = [{"point": 9, "x": 1, "name": "n1", "config_hash": "h1", "status": "complete"}]
    tables: list[list[dict]] = []
    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None) as c:
        outcome = run_sweep(c, tasks, fake_point, previous, lambda rows: tables.append(list(rows)))
    rows = outcome.rows
    assert (outcome.ran, outcome.skipped) == (2, 1)
    assert rows[0]["point"] == 0 and rows[0]["status"] == "complete" and "y" not in rows[0]
    assert rows[1]["y"] == rows[2]["y"] == 4 and [rows[1]["point"], rows[2]["point"]] == [1, 2]
    assert rows[3]["status"] == "failed" and rows[3]["message"] == "RuntimeError: boom"
    assert [r["point"] for r in tables[-1]] == [0, 1, 2, 3]  # recorded in point order
    assert len(tables) == 3  # the skipped rows, then after each of the two tasks
