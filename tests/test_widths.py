"""Every table of every command is readable at 80 columns and piped: nothing is broken.

Each command runs with the console at a given width; the tables it prints are recorded as rich
Table objects (the data) and found again in the text it wrote (what a reader sees). The check
parses that text: every row of a table must be one line whose cells read back exactly the cells
of the data (so no number or name is broken across lines, folded or cut with an ellipsis), every
header must read back its words in order (wrapped only between words), and no line of a table
may be wider than the console. `ilccf report` also runs as a subprocess with its output piped.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import h5py
import pytest
from rich.cells import cell_len
from rich.table import Table
from rich.text import Text
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.cli._app import console
from ilccf_cli.cli._tables import Column, fitted

from .conftest import CONFIGS, short_experiment

runner = CliRunner()
WIDTHS = (80, 120)


@dataclass
class Parsed:
    """A table as read back from the text: header lines and body rows, split into cells."""

    header: list[list[str]]
    rows: list[list[str]]
    lines: list[str]


def _cells(line: str, bar: str) -> list[str]:
    inner = line.strip()[1:-1]
    return [c.strip() for c in inner.split(bar)]


def parse_tables(text: str) -> list[Parsed]:
    """Every boxed table in ``text``, in order."""
    lines = text.splitlines()
    out: list[Parsed] = []
    i = 0
    while i < len(lines):
        if not lines[i].lstrip().startswith(("┏", "┌")):
            i += 1
            continue
        table = Parsed([], [], [lines[i]])
        i += 1
        while i < len(lines) and not lines[i].lstrip().startswith("└"):
            line = lines[i].strip()
            table.lines.append(lines[i])
            if line.startswith("┃"):
                table.header.append(_cells(line, "┃"))
            elif line.startswith("│"):
                table.rows.append(_cells(line, "│"))
            i += 1
        if i < len(lines):
            table.lines.append(lines[i])
        out.append(table)
        i += 1
    return out


def _plain(cell: object) -> str:
    text = cell if isinstance(cell, Text) else Text.from_markup(str(cell))
    return text.plain.strip()


def broken(table: Table, parsed: Parsed, width: int) -> list[str]:
    """What is wrong with ``parsed`` as the rendering of ``table`` at ``width`` columns."""
    problems = []
    rows = list(zip(*(column._cells for column in table.columns), strict=True))
    if len(parsed.rows) != len(rows):
        problems.append(f"{len(rows)} rows printed on {len(parsed.rows)} lines")
    for row, line in zip(rows, parsed.rows, strict=False):
        expected = [_plain(c) for c in row]
        if line != expected:
            problems.append(f"row {expected} reads back as {line}")
    if table.show_header:
        for n, column in enumerate(table.columns):
            words = " ".join(h[n] for h in parsed.header if n < len(h) and h[n])
            if words != " ".join(_plain(column.header).split()):
                problems.append(f"header {column.header!r} reads back as {words!r}")
    wide = [ln for ln in parsed.lines if cell_len(ln.rstrip()) > width]
    if wide:
        problems.append(f"{len(wide)} line(s) wider than {width} columns")
    return problems


def run_at(
    monkeypatch: pytest.MonkeyPatch, width: int, *args: str, codes: tuple[int, ...] = (0, 3)
) -> tuple[list[Table], str]:
    """Run the CLI with the console ``width`` columns wide; its tables and its standard output."""
    tables: list[Table] = []
    original = console.print

    def record(*objects, **kwargs):
        tables.extend(o for o in objects if isinstance(o, Table))
        return original(*objects, **kwargs)

    with monkeypatch.context() as patch:
        patch.setattr(console, "print", record)
        patch.setattr(console, "_width", width)
        result = runner.invoke(app, list(args))
    assert result.exit_code in codes, result.output
    assert tables, result.output
    return tables, result.stdout


def assert_readable(tables: list[Table], text: str, width: int) -> None:
    parsed = parse_tables(text)
    assert len(parsed) == len(tables), f"{len(tables)} tables recorded, {len(parsed)} in the text"
    for table, read in zip(tables, parsed, strict=True):
        problems = broken(table, read, width)
        assert not problems, f"{table.title} at {width} columns: {problems[:3]}"


def check(monkeypatch: pytest.MonkeyPatch, *args: str, widths=WIDTHS, codes=(0, 3)) -> None:
    for width in widths:
        tables, text = run_at(monkeypatch, width, *args, codes=codes)
        assert_readable(tables, text, width)


# --- the check itself ------------------------------------------------------------------------
def test_the_check_finds_a_number_broken_across_lines() -> None:
    table = Table()
    for i in range(12):
        table.add_column(f"c{i}", overflow="fold")
    table.add_row(*[f"{1.23456789e-5 * (i + 1):.6e}" for i in range(12)])
    out = Console80()
    out.print(table)
    assert broken(table, parse_tables(out.export_text())[0], 80)


def test_the_check_finds_a_name_cut_with_an_ellipsis() -> None:
    table = Table()
    table.add_column("run", no_wrap=True)
    for i in range(6):
        table.add_column(f"value {i}", no_wrap=True)
    table.add_row("case1_fixed_rho025__rho-0.3__n_e-60", *["0.0123456"] * 6)
    out = Console80()
    out.print(table)
    assert broken(table, parse_tables(out.export_text())[0], 80)


def Console80():  # noqa: N802 - a console that records at 80 columns
    from rich.console import Console

    return Console(width=80, record=True, file=open(os.devnull, "w"))  # noqa: SIM115


def test_fitted_splits_a_wide_table_into_parts_that_repeat_the_first_column() -> None:
    columns = [Column("run", justify="left"), *(Column(f"value number {i}") for i in range(9))]
    rows = [
        [f"run_{r}", *(f"{(r + 1) * 1.2345e-5 * (i + 1):.5e}" for i in range(9))] for r in (1, 2)
    ]
    tables = fitted("Wide", columns, rows, 80)
    assert len(tables) > 1
    assert all(str(t.columns[0].header) == "run" for t in tables)
    assert sum(len(t.columns) - 1 for t in tables) == 9  # every value column once
    out = Console80()
    for t in tables:
        out.print(t)
    assert_readable(tables, out.export_text(), 80)


# --- the commands ------------------------------------------------------------------------------
@pytest.mark.slow
def test_learn_and_simulate_tables_are_whole(monkeypatch, tmp_path: Path) -> None:
    exp = CONFIGS / "experiments/case3_ilccfu.toml"  # the widest: fallback column, diverges
    check(monkeypatch, "learn", str(exp), "-o", str(tmp_path / "a.h5"), "--force", widths=(80,))
    short = short_experiment(tmp_path)
    check(monkeypatch, "simulate", str(short), "-n", "2", "-o", str(tmp_path / "b.h5"), "--force")


def test_report_tables_are_whole(monkeypatch, standard_runs) -> None:
    files = [str(f) for f in standard_runs.values()]
    check(monkeypatch, "report", *files)


def test_report_of_long_run_names_numbers_them_with_a_key(
    monkeypatch, standard_runs, tmp_path: Path
) -> None:
    # Overridden runs have long names (case1_fixed_rho025__rho-0.3__…): never broken.
    files = []
    for n, source in enumerate(list(standard_runs.values())[:3]):
        copy = tmp_path / f"long_{n}.h5"
        shutil.copy(source, copy)
        with h5py.File(copy, "r+") as f:
            f.attrs["name"] = f"{f.attrs['name']}__rho-0.3__n_e-60__seed-7__cutoff_hz-80_{n}"
        files.append(str(copy))
    check(monkeypatch, "report", *files)
    _, text = run_at(monkeypatch, 80, "report", *files)
    assert "run 1 = " in text and "__cutoff_hz-80_0" in text


def test_report_piped_keeps_every_table_whole(standard_runs) -> None:
    files = [str(f) for f in list(standard_runs.values())[:4]]
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")}
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1] / "src")
    proc = subprocess.run(
        [sys.executable, "-c", "from ilccf_cli.cli import main; main()", "report", *files],
        capture_output=True,
        text=True,
        env=env,
        stdin=subprocess.DEVNULL,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    parsed = parse_tables(proc.stdout)
    assert len(parsed) >= 8
    for table in parsed:
        assert all(cell_len(ln.rstrip()) <= 80 for ln in table.lines), table.lines[:3]
    names = []
    for file in files:
        with h5py.File(file) as f:
            names.append(str(f.attrs["name"]))
    first = [row[0] for row in parsed[0].rows]  # the position table: one line per run
    if first == names:
        return
    assert first == [str(n + 1) for n in range(len(names))], first  # numbered, with a key
    lines = proc.stdout.splitlines()
    for n, name in enumerate(names, start=1):
        assert f"run {n} = {name}" in lines


def sweep_folder(folder: Path, runs: dict[str, Path], kind: str) -> Path:
    """A sweep folder as `ilccf sweep` writes it, its rows from real runs (standard_runs)."""
    from ilccf_cli.report import load_run, summarize
    from ilccf_cli.sweep import metrics_row, write_table

    axes = ["regulator.rho", "measurement.filter.cutoff_hz"] if kind == "grid" else []
    rows = []
    for point, file in enumerate(list(runs.values())[:9]):
        summary = summarize(load_run(file))
        with h5py.File(file) as f:
            floor = float(f.attrs.get("measurement_floor_mm", 0.0))
        row = {"point": point, "name": summary.name, "config_hash": f"{point:012x}"}
        if kind == "grid":
            row |= {"regulator.rho": 0.1 * (point + 1), "measurement.filter.cutoff_hz": 50.0}
        else:
            row["draw"] = point
        row |= {"status": summary.status, "message": summary.message}
        row |= metrics_row(summary, floor)
        row["wall_time_s"] = 123.4 + point
        rows.append(row)
    first = ["point", *(["draw"] if kind != "grid" else axes), "name", "config_hash", "status"]
    folder.mkdir()
    write_table(folder, rows, first)
    meta = {"name": f"{kind}_sweep", "kind": kind, "axes": axes, "points": len(rows)}
    (folder / "sweep.json").write_text(json.dumps(meta))
    return folder


@pytest.mark.parametrize("kind", ["grid", "monte-carlo"])
def test_sweep_report_tables_are_whole(monkeypatch, standard_runs, tmp_path, kind) -> None:
    folder = sweep_folder(tmp_path / "sweep", standard_runs, kind)
    check(monkeypatch, "report", str(folder))


@pytest.mark.slow
def test_validate_tables_are_whole(monkeypatch) -> None:
    for name in ("case5_fixed_rho030_noisy", "panda_case4_ilccfi"):  # panda: 7 long joint names
        check(monkeypatch, "validate", str(CONFIGS / f"experiments/{name}.toml"))


@pytest.mark.slow
def test_check_timing_table_is_whole(monkeypatch) -> None:
    exp = CONFIGS / "experiments/case4_ilccfi.toml"
    check(monkeypatch, "check-timing", str(exp), "--repeats", "1", widths=(80,))


@pytest.mark.slow
@pytest.mark.parametrize(
    "name", ["case1_fixed_rho025", "case1_norm_optimal_joint_30", "case5_norm_optimal_contour_30"]
)
def test_analyze_tables_are_whole(monkeypatch, name: str) -> None:
    check(monkeypatch, "analyze", str(CONFIGS / f"experiments/{name}.toml"), widths=(80,))


@pytest.mark.slow
@pytest.mark.parametrize("regulator", ["ilccfi_paper", "ilccfu_paper", "ilccfi_noisy"])
def test_fuzzy_show_tables_are_whole(monkeypatch, regulator: str) -> None:
    check(monkeypatch, "fuzzy", "show", str(CONFIGS / f"fuzzy/{regulator}.toml"))
