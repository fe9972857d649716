"""What a researcher meets after the first run (issue 25): messages, `--set` values, `report DIR`.

Each test runs the CLI and checks the exit code and the text of the one-line error or the
output.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.config import load_experiment, parse_overrides
from ilccf_cli.config._models import ExperimentConfig
from ilccf_cli.config._overrides import parse_override
from ilccf_cli.config._toml import field_names
from ilccf_cli.errors import InputError

from .conftest import CONFIGS

runner = CliRunner()
ROOT = CONFIGS.parent
CASE1 = CONFIGS / "experiments/case1_fixed_rho025.toml"


def error_of(*args: str, code: int = 2) -> str:
    """The one-line error of a command that must fail with ``code`` (and no traceback)."""
    result = runner.invoke(app, list(args))
    assert result.exit_code == code, result.output
    lines = result.output.strip().splitlines()
    assert [ln for ln in lines if ln.startswith("error")] == lines[-1:], result.output
    assert "Traceback" not in result.output
    return lines[-1]


# --- item 3: a bare value that is not TOML is a string --------------------------------------
@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("robot=configs/robots/ur5.toml", "configs/robots/ur5.toml"),
        ("robot=../robots/ur5.toml", "../robots/ur5.toml"),
        ('robot="configs/robots/ur5.toml"', "configs/robots/ur5.toml"),
        ("description=my first run", "my first run"),
        ("learning.design=robust", "robust"),
        ("regulator.rho=0.3", 0.3),
        ('regulator.rho="0.3"', "0.3"),
    ],
)
def test_a_bare_value_that_is_not_toml_is_the_string_written(text: str, value: object) -> None:
    assert parse_override(text).value == value


@pytest.mark.parametrize("text", ["a=[1,", 'a="open', "a={b = 1", "a='x"])
def test_a_value_that_starts_like_toml_but_is_not_is_an_error(text: str) -> None:
    with pytest.raises(InputError, match=r"^--set .*expected a TOML value"):
        parse_override(text)


def test_a_file_given_with_set_is_relative_to_the_current_folder(monkeypatch) -> None:
    monkeypatch.chdir(ROOT)
    given = parse_overrides(["robot=configs/robots/ur5.toml"], Path.cwd())
    assert given[0].value == str(ROOT / "configs/robots/ur5.toml")
    loaded = load_experiment(CONFIGS / "experiments/ur5_case1_fixed_rho025.toml", given)
    assert loaded.robot_file == ROOT / "configs/robots/ur5.toml"
    # the run name keeps the path as written
    assert loaded.config.name.endswith("__robot-configs_robots_ur5.toml")
    # a sweep file's overrides (no cwd) stay relative to the experiment, like its own keys
    assert parse_overrides(["robot=../robots/ur5.toml"])[0].value == "../robots/ur5.toml"


@pytest.mark.slow
def test_validate_accepts_a_bare_robot_path(monkeypatch) -> None:
    monkeypatch.chdir(ROOT)
    exp = "configs/experiments/ur5_case1_fixed_rho025.toml"
    result = runner.invoke(app, ["validate", exp, "--set", "robot=configs/robots/ur5.toml"])
    assert result.exit_code == 0, result.output
    assert "set   robot=configs/robots/ur5.toml" in result.output
    out = error_of("validate", exp, "--set", "robot=configs/robots/nope.toml")
    assert (
        "error: --set robot=configs/robots/nope.toml: field 'robot': expected a TOML file, " in out
    )
    assert str(ROOT / "configs/robots/nope.toml") in out


# --- item 9: did you mean, and a URDF given as the experiment ----------------------------
@pytest.mark.parametrize(
    ("argument", "expected"),
    [
        ("regulator.rhoo=0.3", "field 'regulator.rhoo': unknown key; did you mean 'rho'?"),
        ("learning.n_ee=30", "field 'learning.n_ee': unknown key; did you mean 'n_e'?"),
        ("seeed=3", "field 'seeed': unknown key; did you mean 'seed'?"),
        (
            "measurement.filter.cutof_hz=50",
            "field 'measurement.filter.cutof_hz': unknown key; did you mean 'cutoff_hz'?",
        ),
        ("robot.gains.kpp=1", "field 'gains.kpp': unknown key; did you mean 'kp'?"),
        ("regulator.zzz=1", "field 'regulator.zzz': unknown key (misspelt?)"),
    ],
)
def test_a_misspelt_key_gets_a_suggestion(argument: str, expected: str) -> None:
    out = error_of("validate", str(CASE1), "--set", argument)
    assert out.startswith(f"error: --set {argument}: ") and expected in out, out


def test_a_misspelt_key_in_a_toml_file_gets_a_suggestion(tmp_path: Path) -> None:
    text = CASE1.read_text().replace('"../', f'"{CONFIGS}/').replace("rho = 0.25", "rhoo = 0.25")
    exp = tmp_path / "exp.toml"
    exp.write_text(text)
    line = next(n for n, ln in enumerate(text.splitlines(), 1) if ln.startswith("rhoo"))
    out = error_of("validate", str(exp))
    assert f"{exp}:{line}: field 'regulator.rhoo': unknown key; did you mean 'rho'?" in out, out


def test_field_names_follow_tagged_unions() -> None:
    assert "rho" in field_names(ExperimentConfig, ("regulator", "fixed"))
    assert "floor_factor" in field_names(ExperimentConfig, ("regulator", "fuzzy"))
    assert "n_e" in field_names(ExperimentConfig, ("learning", "robust"))
    assert field_names(ExperimentConfig, ("seed",)) == []  # not a table


@pytest.mark.parametrize("command", ["validate", "learn", "analyze", "check-timing"])
def test_a_urdf_given_as_the_experiment_is_one_clear_line(command: str) -> None:
    urdf = CONFIGS / "robots/ra610.urdf"
    out = error_of(command, str(urdf))
    assert (
        out == f"error: {urdf}: this is a URDF (XML) file (a robot TOML names it in its urdf "
        "field); expected a TOML config file"
    )


def test_a_run_file_given_as_the_experiment_is_named(standard_runs) -> None:
    run = next(iter(standard_runs.values()))
    out = error_of("learn", str(run))
    assert f"error: {run}: this is an HDF5 file (a run file?" in out


# --- item 8: report's errors and folders -----------------------------------------------------
def test_report_of_an_experiment_says_to_learn_it_first() -> None:
    out = error_of("report", str(CASE1))
    assert out == (
        f"error: {CASE1}: this is an experiment file, not a run: run `ilccf learn {CASE1}` on "
        "it first, then report the run file it writes (runs/<name>.h5)"
    )


def test_report_of_other_files_names_what_they_are(tmp_path: Path) -> None:
    out = error_of("report", str(CONFIGS / "robots/ra610.toml"))
    assert "this is a robot config file (TOML), not a run; expected a run file (HDF5)" in out
    out = error_of("report", str(CONFIGS / "robots/ra610.urdf"))
    assert "this is a URDF (XML) file, not a run" in out
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    out = error_of("report", str(other))
    expected = "an HDF5 file but not an ilccf run (expected format 'ilccf-run-1', found None)"
    assert out == f"error: {other}: {expected}"
    assert "not a readable HDF5 file" not in out  # it is readable: it is not a run


def test_report_of_a_folder_reports_its_runs_in_natural_order(standard_runs, tmp_path) -> None:
    sources = list(standard_runs.values())[:3]
    folder = tmp_path / "runs"
    folder.mkdir()
    for source, name in zip(sources, ("run_10", "run_2", "run_1"), strict=True):
        shutil.copy(source, folder / f"{name}.h5")
    (folder / "notes.txt").write_text("not a run")
    result = runner.invoke(app, ["report", str(folder), "--json"])
    assert result.exit_code == 0, result.output
    files = [Path(r["file"]).name for r in json.loads(result.stdout)["runs"]]
    assert files == ["run_1.h5", "run_2.h5", "run_10.h5"]
    result = runner.invoke(app, ["report", str(folder)])
    assert result.exit_code == 0, result.output
    out = error_of("report", str(tmp_path))  # no run file in it
    assert f"error: {tmp_path}: expected run files (*.h5) or a sweep folder" in out


# --- item 10: --help -----------------------------------------------------------------------
HELPS = [
    ["validate"],
    ["schema"],
    ["learn"],
    ["simulate"],
    ["report"],
    ["analyze"],
    ["check-timing"],
    ["export"],
    ["sweep"],
    ["fuzzy", "show"],
    ["fuzzy", "eval"],
]


@pytest.mark.slow
@pytest.mark.parametrize("command", HELPS, ids=" ".join)
def test_every_command_help_shows_flags_as_flags_and_an_example(command: list[str]) -> None:
    result = runner.invoke(app, [*command, "--help"], env={"COLUMNS": "100"})
    assert result.exit_code == 0, result.output
    text = result.stdout
    assert "<bool>" not in text
    assert "Examples:" in text
    examples = text[text.index("Examples:") :]
    assert f"ilccf {' '.join(command)} " in examples, examples
    assert "--help" in text and "-h" in text


def test_flags_show_without_a_type() -> None:
    text = runner.invoke(app, ["report", "--help"], env={"COLUMNS": "100"}).stdout
    line = next(ln for ln in text.splitlines() if "--json" in ln)
    assert line.split("--json", 1)[1].split()[0] == "Print", line


@pytest.mark.parametrize("command", ["analyze", "check-timing", "validate"])
def test_commands_that_write_no_run_do_not_promise_a_run_name(command: str) -> None:
    text = runner.invoke(app, [command, "--help"]).stdout.replace("│", " ")
    assert "--set" in text and "suffix" not in " ".join(text.split())


@pytest.mark.parametrize("command", ["learn", "simulate"])
def test_commands_that_write_a_run_say_its_name_gets_a_suffix(command: str) -> None:
    text = runner.invoke(app, [command, "--help"], env={"COLUMNS": "100"}).stdout
    assert "The run name gets a suffix" in " ".join(text.replace("│", " ").split())


# --- item 12: fuzzy show --experiment ----------------------------------------------------------
def _universes_shown(text: str) -> list[float]:
    """The eps_max column of the "Universes" table, or [] when there is no such table."""
    lines = text.splitlines()
    start = next((i for i, ln in enumerate(lines) if ln.startswith("Universes [0, eps_max]")), None)
    if start is None:
        return []
    end = next(i for i in range(start, len(lines)) if lines[i].startswith("└"))
    rows = [ln for ln in lines[start:end] if ln.startswith("│ eps_")]
    return [float(ln.split("│")[2]) for ln in rows]


def test_fuzzy_show_experiment_shows_the_universes_the_run_uses(standard_runs) -> None:
    exp = CONFIGS / "experiments/case4_ilccfi_30.toml"
    result = runner.invoke(app, ["fuzzy", "show", "--experiment", str(exp)], env={"COLUMNS": "120"})
    assert result.exit_code == 0, result.output
    assert "universes: floor (10 x the learning measurement's floor" in result.stdout
    assert "regulator file: " in result.stdout and "ilccfi_paper.toml" in result.stdout
    shown = _universes_shown(result.stdout)
    with h5py.File(standard_runs["case4_ilccfi_30"]) as f:
        stored = [float(v) for v in f.attrs["universes"]]
        assert f.attrs["universes_source"] == "floor"
    assert shown == stored  # what learn stored with the run, to the last bit
    regulator = CONFIGS / "fuzzy/ilccfi_paper.toml"
    plain = runner.invoke(app, ["fuzzy", "show", str(regulator)], env={"COLUMNS": "120"})
    assert _universes_shown(plain.stdout) != shown  # the file's own universes differ


def test_fuzzy_show_experiment_with_baseline_universes_shows_none_yet() -> None:
    exp = CONFIGS / "experiments/case4_ilccfi.toml"
    result = runner.invoke(app, ["fuzzy", "show", "-e", str(exp)], env={"COLUMNS": "120"})
    assert result.exit_code == 0, result.output
    assert "universes: baseline (set from the largest |eps_i| of the baseline" in result.stdout
    assert _universes_shown(result.stdout) == []


def test_fuzzy_show_needs_one_regulator_or_experiment() -> None:
    out = error_of("fuzzy", "show")
    assert out == "error: fuzzy show: give a regulator TOML or --experiment EXPERIMENT.toml"
    regulator = str(CONFIGS / "fuzzy/ilccfi_paper.toml")
    out = error_of("fuzzy", "show", regulator, "-e", str(CASE1))
    assert out.startswith("error: fuzzy show: give a regulator TOML or --experiment")


# --- item 6: xarray opens every group of a run with named dimensions ---------------------------
@pytest.mark.slow
def test_xarray_opens_path_limits_and_executions_with_named_dimensions(tmp_path: Path) -> None:
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    import warnings

    from .conftest import short_experiment

    out = tmp_path / "run.h5"
    result = runner.invoke(app, ["simulate", str(short_experiment(tmp_path)), "-o", str(out)])
    assert result.exit_code == 0, result.output
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no phony_dim warning
        path = xr.open_dataset(out, engine="h5netcdf", group="path")
        limits = xr.open_dataset(out, engine="h5netcdf", group="limits")
        execution = xr.open_dataset(out, engine="h5netcdf", group="executions/0")
    assert path["P"].dims == ("time", "xyz") and path["q"].dims == ("time", "joint")
    assert path["center_m"].dims == ("xyz",)
    assert list(path["xyz"].values) == ["x", "y", "z"]
    assert list(path["joint"].values) == [f"joint_{i}" for i in range(1, 7)]
    assert limits["effort"].dims == ("joint",)
    assert execution["q"].dims == ("time", "joint")
    with h5py.File(out) as f:  # the values are the run's, not a copy
        assert (path["q"].values == f["path/q"][()]).all()


# --- item 13: entries (joints) count from 1 in messages, as in the tables ------------------------
def test_a_list_entry_in_an_error_counts_from_one() -> None:
    out = error_of(
        "validate", str(CASE1), "--set", "robot.gains.kp=[1.0, 2.0, -3.0, 1.0, 1.0, 1.0]"
    )
    assert "field 'gains.kp' entry 3: expected greater than or equal to 0.001, found -3.0" in out


def test_field_text_names_entries_from_one() -> None:
    from ilccf_cli.config._toml import field_text

    assert field_text(("gains", "kp", 2)) == "'gains.kp' entry 3"
    assert field_text(("segments", 1, "radius_mm")) == "'segments' entry 2, key 'radius_mm'"
    assert field_text(("regulator", "rho")) == "'regulator.rho'"
