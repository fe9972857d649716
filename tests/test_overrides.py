"""`--set KEY=VALUE`: parsing, routing into the files, validation errors, run names, run files."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import h5py
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.config import load_experiment, parse_overrides
from ilccf_cli.config._overrides import dump_toml, parse_override, run_suffix
from ilccf_cli.errors import InputError

from .conftest import CONFIGS

runner = CliRunner()
CASE1 = CONFIGS / "experiments/case1_fixed_rho025.toml"


def one_line(text: str) -> str:
    return " ".join(text.split())


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("regulator.rho=0.3", 0.3),
        ("learning.n_e=60", 60),
        ("learning.design=robust", "robust"),
        ('learning.design="robust"', "robust"),
        ("robot.limits.effort_nm=inf", math.inf),
        ("measurement.learning=['noise', 'filter']", ["noise", "filter"]),
        ("guard.limits = stop", "stop"),
    ],
)
def test_value_is_parsed_as_toml_or_a_bare_word(text: str, value: object) -> None:
    assert parse_override(text).value == value


def test_keys_are_routed_to_the_file_they_name() -> None:
    robot, path, experiment = parse_overrides(
        ["robot.uncertainty.seed=7", "path.circle.radius_mm=10", "robot=other.toml"]
    )
    assert (robot.target, robot.loc) == ("robot", ("uncertainty", "seed"))
    assert (path.target, path.loc) == ("path", ("circle", "radius_mm"))
    assert (experiment.target, experiment.loc) == ("experiment", ("robot",))


@pytest.mark.parametrize("text", ["rho", "=0.3", "a..b=1", "regulator.rho=", "a=[1,"])
def test_malformed_argument_is_one_error_naming_it(text: str) -> None:
    with pytest.raises(InputError, match=r"^--set "):
        parse_override(text)


def test_overrides_reach_the_experiment_robot_and_path_models() -> None:
    given = parse_overrides(
        [
            "regulator.rho=0.3",
            "learning.n_e=60",
            "robot.uncertainty.seed=7",
            "measurement.filter.cutoff_hz=80",
            "path.feedrate.v_max_mm_s=90",
        ]
    )
    loaded = load_experiment(CASE1, given)
    assert loaded.config.regulator.rho == 0.3
    assert loaded.config.learning.n_e == 60
    assert loaded.config.measurement.filter.cutoff_hz == 80.0
    assert loaded.robot.uncertainty.seed == 7
    assert loaded.path.feedrate.v_max_mm_s == 90.0
    assert loaded.config.name == (
        "case1_fixed_rho025__rho-0.3__n_e-60__seed-7__cutoff_hz-80__v_max_mm_s-90"
    )


def test_effective_config_is_stored_and_reloads_to_the_same_models() -> None:
    given = parse_overrides(["regulator.rho=0.3", "robot.uncertainty.seed=7"])
    loaded = load_experiment(CASE1, given)
    experiment = tomllib.loads(loaded.texts[str(CASE1)])
    assert experiment["regulator"]["rho"] == 0.3
    robot = tomllib.loads(loaded.texts[str(loaded.robot_file)])
    assert robot["uncertainty"]["seed"] == 7
    # the path file is not overridden: stored as written, comments and all
    assert loaded.texts[str(loaded.path_file)] == loaded.path_file.read_text()


def test_dump_toml_round_trips_every_shipped_config() -> None:
    for file in sorted(CONFIGS.rglob("*.toml")):
        data = tomllib.loads(file.read_text())
        assert tomllib.loads(dump_toml(data)) == data, file


def test_a_name_override_sets_the_name_without_a_suffix() -> None:
    loaded = load_experiment(CASE1, parse_overrides(["name=mine", "regulator.rho=0.5"]))
    assert loaded.config.name == "mine"


def test_suffix_uses_the_whole_key_where_last_parts_clash() -> None:
    suffix = run_suffix(parse_overrides(["seed=3", "robot.uncertainty.seed=7"]))
    assert suffix == "__seed-3__robot.uncertainty.seed-7"


def test_suffix_of_many_overrides_is_a_bounded_hash() -> None:
    given = parse_overrides([f"measurement.noise.frequencies_hz=[{'1.0, ' * 40}1.0]"])
    assert len(run_suffix(given)) < 40


@pytest.mark.parametrize(
    ("argument", "expected"),
    [
        ("regulator.rho=1.5", "--set regulator.rho=1.5: field 'regulator.rho': "),
        ("regulator.rhoo=0.5", "--set regulator.rhoo=0.5: field 'regulator.rhoo': unknown key"),
        ("learning.n_e=0", "--set learning.n_e=0: field 'learning.n_e': "),
        ("regulator.rho.x=1", "--set regulator.rho.x=1: field 'regulator.rho': expected a table"),
        ("robot.uncertainty.delta=2", "--set robot.uncertainty.delta=2: field 'uncertainty.delta"),
        (
            "measurement.filter.cutoff_hz=800",
            "--set measurement.filter.cutoff_hz=800: field 'measurement.filter.cutoff_hz': "
            "expected a cutoff below the Nyquist frequency 500 Hz",
        ),
        (
            "robot.gains.kp=[1.0, 2.0]",
            "--set robot.gains.kp=[1.0, 2.0]: field 'gains.kp': expected 6 entries",
        ),
        (
            "learning.design=untruncated",
            "field 'learning.n_e': unknown key (misspelt?) "
            "(with --set learning.design=untruncated)",
        ),
    ],
)
def test_bad_override_is_one_line_naming_the_argument(argument: str, expected: str) -> None:
    result = runner.invoke(app, ["validate", str(CASE1), "--set", argument])
    assert result.exit_code == 2, result.output
    out = one_line(result.output)
    assert out.startswith("error: ") and expected in out, out


@pytest.mark.slow
def test_learn_records_overrides_and_names_the_run(tmp_path: Path) -> None:
    args = ["--set", "learning.iterations=1", "--set", "regulator.rho=0.3"]
    result = runner.invoke(app, ["learn", str(CASE1), "-d", str(tmp_path), *args])
    assert result.exit_code == 0, result.output
    file = tmp_path / "case1_fixed_rho025__iterations-1__rho-0.3.h5"
    with h5py.File(file) as f:
        assert json.loads(f.attrs["overrides"]) == ["learning.iterations=1", "regulator.rho=0.3"]
        stored = json.loads(f.attrs["config_files"])
        assert list(f["executions"]) == ["0", "1"]
    experiment = tomllib.loads(stored[str(CASE1)])
    assert experiment["regulator"]["rho"] == 0.3
    assert experiment["name"] == file.stem


@pytest.mark.slow
def test_simulate_and_check_timing_accept_set(tmp_path: Path) -> None:
    result = runner.invoke(app, ["simulate", str(CASE1), "-d", str(tmp_path), "--set", "seed=4"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "case1_fixed_rho025__seed-4.h5").is_file()
    result = runner.invoke(
        app, ["check-timing", str(CASE1), "--repeats", "1", "--set", "regulator.rho=2"]
    )
    assert result.exit_code == 2
    assert "--set regulator.rho=2: field 'regulator.rho'" in one_line(result.output)


@pytest.mark.slow
def test_analyze_accepts_set() -> None:
    result = runner.invoke(app, ["analyze", str(CASE1), "--set", "learning.n_e=0"])
    assert result.exit_code == 2
    assert "--set learning.n_e=0: field 'learning.n_e'" in one_line(result.output)
    result = runner.invoke(app, ["analyze", str(CASE1), "--json", "--set", "regulator.rho=0.5"])
    assert result.exit_code == 0, result.output
