"""CLI basics a new user reaches for: --version, -h, --quiet, shell completion."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from ilccf_cli import __version__
from ilccf_cli.cli import app
from ilccf_cli.storage import read_run

from .conftest import CONFIGS

runner = CliRunner()


def test_version_prints_the_package_version() -> None:
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.stdout.strip() == f"ilccf {__version__}"


@pytest.mark.slow
def test_dash_h_is_help_for_the_tool_and_for_a_command() -> None:
    for args in (["-h"], ["learn", "-h"], ["fuzzy", "eval", "-h"]):
        result = runner.invoke(app, args)
        assert result.exit_code == 0 and "Usage:" in result.stdout, args


@pytest.mark.slow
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


def test_the_console_scripts_list_of_commands_is_the_commands_own_help() -> None:
    # `ilccf --help` lists the commands from COMMANDS without importing them (start-up time):
    # every registered command is there, in its module, with its own one-line help.
    import click
    import typer.main

    from ilccf_cli.cli import COMMANDS

    group = typer.main.get_command(app)
    ctx = click.Context(group)
    assert set(group.list_commands(ctx)) == set(COMMANDS)
    for name in group.list_commands(ctx):
        command = group.get_command(ctx, name)
        module, short = COMMANDS[name]
        assert command.get_short_help_str(limit=300) == short, name
        callback = getattr(command, "callback", None)
        if callback is not None:
            assert callback.__module__ == f"ilccf_cli.cli.{module}", name


@pytest.mark.slow
def test_help_and_version_start_without_the_numerical_core(tmp_path: Path) -> None:
    import subprocess
    import sys

    code = (
        "import sys; sys.argv = ['ilccf', '--version']\n"
        "from ilccf_cli.cli import main\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "heavy = [m for m in ('pinocchio', 'h5py', 'scipy', 'ilccf_cli.experiment') "
        "if m in sys.modules]\n"
        "print('loaded:', heavy)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert f"ilccf {__version__}" in out.stdout
    assert "loaded: []" in out.stdout, out.stdout
