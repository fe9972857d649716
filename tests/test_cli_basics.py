"""CLI basics a new user reaches for: --version, -h, --quiet, shell completion."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from ilccf_cli import __version__
from ilccf_cli.cli import app
from ilccf_cli.storage import read_run

from .conftest import CONFIGS

runner = CliRunner()


def test_version_prints_the_package_version() -> None:
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.stdout.strip() == f"ilccf {__version__}"


def test_dash_h_is_help_for_the_tool_and_for_a_command() -> None:
    for args in (["-h"], ["learn", "-h"], ["fuzzy", "eval", "-h"]):
        result = runner.invoke(app, args)
        assert result.exit_code == 0 and "Usage:" in result.stdout, args


def test_quiet_prints_nothing_on_standard_output_and_still_writes_the_run(tmp_path: Path) -> None:
    exp = tmp_path / "exp.toml"
    text = (CONFIGS / "experiments/case1_fixed_rho025.toml").read_text()
    exp.write_text(text.replace('"../', f'"{CONFIGS}/').replace("iterations = 6", "iterations = 1"))
    out = tmp_path / "q.h5"
    result = runner.invoke(app, ["--quiet", "learn", str(exp), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert result.stdout == ""
    assert len(read_run(out).executions) == 2
    # --json output still prints under --quiet: it is the command's result, not chatter
    result = runner.invoke(app, ["-q", "report", str(out), "--json"])
    assert result.exit_code == 0 and result.stdout.lstrip().startswith("{")


def test_shell_completion_can_be_installed() -> None:
    result = runner.invoke(app, ["--help"])
    assert "--install-completion" in result.stdout and "--show-completion" in result.stdout
