"""Every table a person reads fits 80 columns: no number is broken across lines or cut.

The commands' tables are captured as they are printed, rendered again at 80 columns, and every
cell that holds a number must appear whole on one line of the rendering.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from rich.console import Console
from rich.table import Table
from rich.text import Text
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.cli._app import console

from .conftest import CONFIGS

runner = CliRunner()
NUMBER = re.compile(r"[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?")


def captured_tables(monkeypatch: pytest.MonkeyPatch, *args: str) -> list[Table]:
    tables: list[Table] = []
    original = console.print

    def record(*objects, **kwargs):
        tables.extend(o for o in objects if isinstance(o, Table))
        return original(*objects, **kwargs)

    monkeypatch.setattr(console, "print", record)
    result = runner.invoke(app, list(args))
    assert result.exit_code in (0, 3), result.output
    assert tables
    return tables


def numbers_cut_at(table: Table, width: int) -> list[str]:
    """The numeric cells of ``table`` that do not appear whole on a line when rendered."""
    out = Console(width=width, record=True, file=open("/dev/null", "w"))  # noqa: SIM115
    out.print(table)
    lines = out.export_text().splitlines()
    cut = []
    for column in table.columns:
        for cell in column._cells:
            text = cell.plain if isinstance(cell, Text) else Text.from_markup(str(cell)).plain
            for token in text.split():
                if NUMBER.fullmatch(token.strip("*%×()")) and not any(token in ln for ln in lines):
                    cut.append(token)
    return cut


def assert_fits(tables: list[Table], width: int = 80) -> None:
    for table in tables:
        cut = numbers_cut_at(table, width)
        assert not cut, f"{table.title}: numbers broken or cut at {width} columns: {cut[:5]}"


def test_learn_tables_fit_80_columns(monkeypatch, tmp_path: Path) -> None:
    exp = CONFIGS / "experiments/case3_ilccfu.toml"  # the widest: fallback column, diverges
    assert_fits(captured_tables(monkeypatch, "learn", str(exp), "-o", str(tmp_path / "a.h5")))


def test_report_tables_fit_80_columns(monkeypatch, standard_runs) -> None:
    files = [str(f) for f in standard_runs.values()]
    tables = captured_tables(monkeypatch, "report", *files)
    assert len(tables) >= 5
    assert_fits(tables)


def test_validate_tables_fit_80_columns(monkeypatch) -> None:
    exp = CONFIGS / "experiments/case5_fixed_rho030_noisy.toml"
    assert_fits(captured_tables(monkeypatch, "validate", str(exp)))


def test_check_timing_table_fits_80_columns(monkeypatch) -> None:
    exp = CONFIGS / "experiments/case4_ilccfi.toml"
    assert_fits(captured_tables(monkeypatch, "check-timing", str(exp)))


def test_the_check_finds_a_cut_number() -> None:
    # The check itself: a table that cannot fit must be reported.
    table = Table()
    for i in range(12):
        table.add_column(f"c{i}", no_wrap=True)
    table.add_row(*[f"{1.23456789e-5 * (i + 1):.6e}" for i in range(12)])
    assert numbers_cut_at(table, 80)
