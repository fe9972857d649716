"""``ilccf fuzzy show`` and ``ilccf fuzzy eval`` through typer's CliRunner."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.config._fuzzy import load_regulator

CONFIGS = Path(__file__).resolve().parents[1] / "configs" / "fuzzy"
ILCCFI = str(CONFIGS / "ilccfi_paper.toml")
ILCCFU = str(CONFIGS / "ilccfu_paper.toml")
UNIVERSES = np.array([2.5e-5, 1.2e-3, 5.0e-5, 1.2e-3, 3.1e-4])

runner = CliRunner()


def copy_configs(tmp_path: Path, table: str | None = None, text: str | None = None) -> Path:
    """Copy the shipped configs into tmp_path, replacing one table file's text."""
    for path in CONFIGS.iterdir():
        (tmp_path / path.name).write_text(path.read_text())
    if table is not None and text is not None:
        (tmp_path / table).write_text(text)
    return tmp_path


def replace_line(name: str, old: str, new: str) -> str:
    text = (CONFIGS / name).read_text()
    assert old in text
    return text.replace(old, new)


# --- show ------------------------------------------------------------------------------------


def test_show_ilccfi_prints_the_three_tables() -> None:
    result = runner.invoke(app, ["fuzzy", "show", ILCCFI])
    assert result.exit_code == 0, result.output
    out = result.stdout
    for text in (
        "Table 1",
        "Table 2",
        "Table 3",
        "eps_p1 \\ eps_p2",
        "eps_o1 \\ eps_o2",
        "max aggregation",
        "exact centroid over [rho_min, rho_max]",
        "2.5e-05",
        "reachable [0.1667, 0.8333]",
    ):
        assert text in out
    assert "│ VS              │ VL │ VL │ L │ M │ M  │" in out  # Table 1, first row


def test_show_ilccfu_warns_about_uncovered_inputs() -> None:
    result = runner.invoke(app, ["fuzzy", "show", ILCCFU])
    assert result.exit_code == 0, result.output
    assert "Table 4" in result.stdout
    assert (
        "warning: the rule base leaves inputs uncovered: no rule fires at "
        "|eps| / eps_max = (0, 0, 0, 0, 1), i.e. |eps| = (0, 0, 0, 0, 0.00031)"
    ) in result.stdout


@pytest.mark.slow
@pytest.mark.parametrize("config", [ILCCFI, ILCCFU])
def test_show_plot_writes_a_png(tmp_path: Path, config: str) -> None:
    png = tmp_path / "fuzzy.png"
    result = runner.invoke(app, ["fuzzy", "show", config, "--plot", str(png)])
    assert result.exit_code == 0, result.output
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 50_000


def test_show_plot_refuses_a_fixed_regulator(tmp_path: Path) -> None:
    config = tmp_path / "fixed.toml"
    config.write_text('kind = "fixed"\nrho = 0.8\n')
    result = runner.invoke(app, ["fuzzy", "show", str(config), "--plot", str(tmp_path / "x.png")])
    assert result.exit_code == 2
    assert "kind: fixed, Theta = rho I with rho = 0.8" in result.stdout
    assert "error: --plot: a fixed regulator has no fuzzy sets to plot" in result.stderr


# --- table errors through the CLI ------------------------------------------------------------


def test_unknown_label_names_file_line_cell_token_and_allowed(tmp_path: Path) -> None:
    text = replace_line(
        "position.txt", "M               | L   M   M   S   S", "M               | L   M   MM  S   S"
    )
    directory = copy_configs(tmp_path, "position.txt", text)
    result = runner.invoke(app, ["fuzzy", "show", str(directory / "ilccfi_paper.toml")])
    assert result.exit_code == 2
    line = text.splitlines().index("M               | L   M   MM  S   S") + 1
    assert result.stderr.strip() == (
        f"error: {directory / 'position.txt'}:{line}: cell (row M, column M): unknown label "
        "'MM'; allowed: VS, S, M, L, VL"
    )


def test_duplicated_row_label(tmp_path: Path) -> None:
    text = replace_line(
        "orientation.txt",
        "L               | L   M   S   S   S",
        "S               | L   M   S   S   S",
    )
    directory = copy_configs(tmp_path, "orientation.txt", text)
    result = runner.invoke(
        app, ["fuzzy", "eval", str(directory / "ilccfi_paper.toml")], input="0,0,0,0,0\n"
    )
    assert result.exit_code == 2
    assert "orientation.txt:" in result.stderr
    assert "row label 'S' is duplicated (first on line" in result.stderr
    assert result.stdout == ""


def test_duplicated_column_label(tmp_path: Path) -> None:
    text = replace_line(
        "position.txt",
        "eps_p1 \\ eps_p2 | VS  S   M   L   VL",
        "eps_p1 \\ eps_p2 | VS  S   M   M   VL",
    )
    directory = copy_configs(tmp_path, "position.txt", text)
    result = runner.invoke(app, ["fuzzy", "show", str(directory / "ilccfi_paper.toml")])
    assert result.exit_code == 2
    assert "header column 4: label 'M' is duplicated" in result.stderr


def test_incomplete_grid(tmp_path: Path) -> None:
    text = replace_line("q6.txt", "L      | S\n", "")
    directory = copy_configs(tmp_path, "q6.txt", text)
    result = runner.invoke(app, ["fuzzy", "show", str(directory / "ilccfi_paper.toml")])
    assert result.exit_code == 2
    assert result.stderr.strip() == (
        f"error: {directory / 'q6.txt'}: incomplete grid: no row for L "
        "(rows needed: VS, S, M, L, VL)"
    )


def test_row_with_wrong_number_of_cells(tmp_path: Path) -> None:
    text = replace_line(
        "position.txt", "VL              | M   S   S   S   VS", "VL              | M   S   S   S"
    )
    directory = copy_configs(tmp_path, "position.txt", text)
    result = runner.invoke(app, ["fuzzy", "show", str(directory / "ilccfi_paper.toml")])
    assert result.exit_code == 2
    assert "row VL has 4 cells, expected 5 (columns VS S M L VL)" in result.stderr


def test_unified_rule_with_every_input_dont_care(tmp_path: Path) -> None:
    text = replace_line(
        "unified.txt",
        "4    | -      -      -      -      L      | S",
        "4    | -      -      -      -      -      | S",
    )
    directory = copy_configs(tmp_path, "unified.txt", text)
    result = runner.invoke(app, ["fuzzy", "show", str(directory / "ilccfu_paper.toml")])
    assert result.exit_code == 2
    assert "unified.txt:" in result.stderr
    assert "rule 4 names no input (all five are '-')" in result.stderr


def test_missing_config_file(tmp_path: Path) -> None:
    result = runner.invoke(app, ["fuzzy", "show", str(tmp_path / "nope.toml")])
    assert result.exit_code == 2
    assert "nope.toml: TOML file not found" in result.stderr


# --- eval ------------------------------------------------------------------------------------


def parse_rows(stdout: str) -> np.ndarray:
    return np.array([[float(v) for v in line.split(",")] for line in stdout.splitlines()])


@pytest.mark.parametrize("config", [ILCCFI, ILCCFU])
def test_eval_output_parses_back_to_the_regulator_values(tmp_path: Path, config: str) -> None:
    rng = np.random.default_rng(11)
    eps = rng.uniform(0.0, 1.2, (25, 5)) * UNIVERSES  # magnitudes: a negative one is refused
    csv = tmp_path / "eps.csv"
    csv.write_text(
        "eps_p1,eps_p2,eps_o1,eps_o2,eps_q6\n"
        + "\n".join(",".join(repr(v) for v in row) for row in eps.tolist())
        + "\n"
    )
    result = runner.invoke(app, ["fuzzy", "eval", config, str(csv)])
    assert result.exit_code == 0, result.output
    expected = load_regulator(config).evaluate(eps).theta
    np.testing.assert_array_equal(parse_rows(result.stdout), expected)  # repr round-trips


def test_eval_hand_values_from_stdin() -> None:
    rows = "0,0,0,0,0\n2.5e-5,1.2e-3,5e-5,1.2e-3,3.1e-4\n0 0 0 0 3.875e-5\n"
    for args in (["fuzzy", "eval", ILCCFI], ["fuzzy", "eval", ILCCFI, "-"]):
        result = runner.invoke(app, args, input=rows)
        assert result.exit_code == 0, result.output
        values = parse_rows(result.stdout)
        np.testing.assert_allclose(values[0], 5 / 6, atol=1e-15)
        np.testing.assert_allclose(values[1], 1 / 6, atol=1e-15)
        assert values[2, 4] == pytest.approx(11 / 15, abs=1e-15)  # eps_q6 = max / 8
        assert result.stdout.splitlines()[0] == ",".join([repr(5 / 6)] * 5)


def test_eval_reports_fallback_on_stderr_only() -> None:
    result = runner.invoke(app, ["fuzzy", "eval", ILCCFU], input="2.5e-5,0,5e-5,0,0\n")
    assert result.exit_code == 0
    assert result.stdout == "0.9,0.9,0.9,0.9,0.9\n"
    assert "1 of 1 inputs fired no rule; rho_max used (input rows 1)" in result.stderr


def test_eval_baseline_universes_need_the_option(tmp_path: Path) -> None:
    text = (CONFIGS / "ilccfi_paper.toml").read_text()
    start, end = text.index("[universes]"), text.index("[output]")
    directory = copy_configs(
        tmp_path, "base.toml", text[:start] + 'universes = "baseline"\n' + text[end:]
    )
    config = str(directory / "base.toml")
    result = runner.invoke(app, ["fuzzy", "eval", config], input="0,0,0,0,0\n")
    assert result.exit_code == 2
    assert result.stderr.strip() == (
        f'error: {config}: universes = "baseline": give them with --universes a,b,c,d,e '
        "(eps_p1,eps_p2,eps_o1,eps_o2,eps_q6)"
    )
    result = runner.invoke(
        app, ["fuzzy", "eval", config, "--universes", "1,1,1,1,1"], input="0.5,0.5,0.5,0.5,0.5\n"
    )
    assert result.exit_code == 0, result.output
    np.testing.assert_allclose(parse_rows(result.stdout), 0.5, atol=1e-15)


@pytest.mark.parametrize(
    ("option", "message"),
    [
        ("1,1,1,1", "error: --universes: found 4 values in '1,1,1,1'; expected 5"),
        ("1,1,x,1,1", "error: --universes: eps_o1: found 'x'; expected a number > 0"),
        ("1,1,1,0,1", "error: --universes: universes: eps_o2 must be a finite number > 0"),
    ],
)
def test_eval_bad_universes_option(option: str, message: str) -> None:
    result = runner.invoke(app, ["fuzzy", "eval", ILCCFI, "--universes", option], input="")
    assert result.exit_code == 2
    assert result.stderr.startswith(message)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "0,0,0,0,0\n1,2,abc,4,5\n",
            "error: <stdin>:2: column 3 (eps_o1): found 'abc'; expected a finite number",
        ),
        ("# eps\n0,0,0,0\n", "error: <stdin>:2: found 4 values; expected 5"),
        ("0,0,nan,0,0\n", "error: <stdin>:1: column 3 (eps_o1): found 'nan'; expected a finite"),
        ("a,b,c\n", "error: <stdin>:1: header has 3 columns; expected 5"),
        ("0,0,,0,0\n", "error: <stdin>:1: column 3 (eps_o1): found ''; expected a finite number"),
    ],
)
def test_eval_bad_csv_names_line_and_column(text: str, message: str) -> None:
    result = runner.invoke(app, ["fuzzy", "eval", ILCCFI], input=text)
    assert result.exit_code == 2
    assert result.stderr.startswith(message)
    assert result.stdout == ""


def test_eval_missing_csv_file(tmp_path: Path) -> None:
    result = runner.invoke(app, ["fuzzy", "eval", ILCCFI, str(tmp_path / "none.csv")])
    assert result.exit_code == 2
    assert "none.csv: CSV file not found" in result.stderr


def test_eval_fixed_regulator(tmp_path: Path) -> None:
    config = tmp_path / "fixed.toml"
    config.write_text('kind = "fixed"\nrho = 0.25\n')
    result = runner.invoke(app, ["fuzzy", "eval", str(config)], input="1,2,3,4,5\n\n0,0,0,0,0\n")
    assert result.exit_code == 0
    assert result.stdout == "0.25,0.25,0.25,0.25,0.25\n" * 2


def test_fuzzy_eval_prints_a_header_row_on_request() -> None:
    result = runner.invoke(
        app,
        ["fuzzy", "eval", str(CONFIGS / "ilccfi_paper.toml"), "-", "--header"],
        input="0,0,0,0,0\n",
    )
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert lines[0] == "theta_p1,theta_p2,theta_o1,theta_o2,theta_q6"
    assert len(lines[1].split(",")) == 5
