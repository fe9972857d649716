"""`ilccf validate` and `ilccf schema` through typer's CliRunner: summary and every bad input."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app

from .conftest import CONFIGS

runner = CliRunner()
CASE1 = "experiments/case1_fixed_rho025.toml"


@pytest.fixture
def configs(tmp_path: Path) -> Path:
    """A private copy of configs/ that a test may edit."""
    target = tmp_path / "configs"
    shutil.copytree(CONFIGS, target)
    return target


def edit(file: Path, old: str, new: str) -> None:
    text = file.read_text()
    assert old in text, f"{old!r} not in {file}"
    file.write_text(text.replace(old, new, 1))


def run_validate(configs: Path) -> tuple[int, str]:
    result = runner.invoke(app, ["validate", str(configs / CASE1)])
    return result.exit_code, " ".join(result.output.split())


@pytest.mark.slow
def test_validate_prints_summary_of_the_standard_experiment() -> None:
    result = runner.invoke(app, ["validate", str(CONFIGS / CASE1)])
    assert result.exit_code == 0, result.output
    out = result.output
    assert "joint_1" in out and "-0.99967" in out  # the ZOH sampling zero of joint 1 (SPEC F1)
    assert re.search(r"samples T\s+│\s+1792", out)
    assert "1.7920 s" in out and "125.66371 mm" in out
    assert "valid" in out


def test_schema_is_json_with_every_section() -> None:
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    schema = json.loads(result.output)
    assert {"robot", "path", "learning", "regulator", "guard"} <= set(schema["properties"])


def test_misspelt_key_names_file_line_and_key(configs: Path) -> None:
    edit(configs / "paths/circle_r20.toml", "radius_mm = 20.0", "radius_mn = 20.0")
    code, out = run_validate(configs)
    assert code == 2
    assert re.search(r"circle_r20\.toml:5: field 'circle\.radius_mn': unknown key", out), out
    assert "did you mean 'radius_mm'?" in out
    assert "Traceback" not in out


def test_wrong_type_names_the_value_found(configs: Path) -> None:
    edit(configs / "paths/circle_r20.toml", "radius_mm = 20.0", 'radius_mm = "twenty"')
    code, out = run_validate(configs)
    assert code == 2
    assert "circle_r20.toml:5: field 'circle.radius_mm'" in out and "'twenty'" in out, out


def test_missing_file_is_named(configs: Path) -> None:
    edit(configs / CASE1, '"../robots/ra610.toml"', '"../robots/nope.toml"')
    code, out = run_validate(configs)
    assert code == 2 and "field 'robot': expected a TOML file, found no such file" in out, out
    assert "nope.toml" in out


def test_urdf_that_does_not_parse(configs: Path) -> None:
    (configs / "robots/ra610.urdf").write_text("<robot name='x'><link name=")
    code, out = run_validate(configs)
    assert code == 2 and "ra610.urdf: URDF does not parse" in out, out


def test_urdf_without_the_tool_frame(configs: Path) -> None:
    edit(configs / "robots/ra610.toml", 'tool_frame = "tool"', 'tool_frame = "gripper"')
    code, out = run_validate(configs)
    assert code == 2 and "tool frame 'gripper' not in the model" in out, out


def test_gains_of_wrong_length(configs: Path) -> None:
    edit(configs / "robots/ra610.toml", "kp = [185.0, ", "kp = [")
    code, out = run_validate(configs)
    assert code == 2
    assert "ra610.toml:7: field 'gains.kp': expected 6 entries" in out and "found 5" in out, out


def test_non_positive_gain(configs: Path) -> None:
    edit(configs / "robots/ra610.toml", "kd = [1.0,", "kd = [-1.0,")
    code, out = run_validate(configs)
    assert code == 2
    assert "field 'gains.kd' entry 1:" in out and "expected greater than or equal to" in out, out
    assert "found -1.0" in out


def test_non_positive_radius(configs: Path) -> None:
    edit(configs / "paths/circle_r20.toml", "radius_mm = 20.0", "radius_mm = 0.0")
    code, out = run_validate(configs)
    assert (
        code == 2 and "field 'circle.radius_mm'" in out and "greater than or equal to 0.1" in out
    ), out


def test_zero_normal(configs: Path) -> None:
    edit(configs / "paths/circle_r20.toml", "normal = [1.0, 1.0, 1.0]", "normal = [0, 0, 0]")
    code, out = run_validate(configs)
    assert code == 2 and "field 'circle.normal'" in out and "non-zero vector" in out, out


def test_path_out_of_reach_names_sample_and_pose(configs: Path) -> None:
    edit(configs / "paths/circle_r20.toml", "[14.14214, 1278.14214, 153.0]", "[0, 3000, 200]")
    code, out = run_validate(configs)
    assert code == 2
    assert "path sample 0 is out of reach" in out and "P = (-8.165, 2991.835, 216.330) mm" in out


def test_rank_loss_names_the_components(configs: Path) -> None:
    # With the tool frame on link_2 the tool pose depends on two joints only: the constraints
    # cannot be independent.
    edit(configs / "robots/ra610.toml", 'tool_frame = "tool"', 'tool_frame = "link_2"')
    code, out = run_validate(configs)
    assert code == 2
    assert (
        "constraint Jacobian loses rank at path sample 0 (P = (5.977, 1269.977, 169.330) mm" in out
    )
    assert "components eps_p1, eps_p2, eps_o1 are dependent" in out, out


def test_debug_flag_shows_the_traceback(configs: Path) -> None:
    edit(configs / "robots/ra610.toml", 'tool_frame = "tool"', 'tool_frame = "gripper"')
    result = runner.invoke(app, ["--debug", "validate", str(configs / CASE1)])
    assert result.exit_code != 0 and result.exception is not None
    assert "gripper" in str(result.exception)


def test_unreadable_config_file_is_named(configs: Path) -> None:
    (configs / "robots/ra610.toml").write_bytes(b'urdf = "\xff\xfe"\n')
    code, out = run_validate(configs)
    assert code == 2 and "ra610.toml: cannot read TOML file" in out, out


def test_missing_section_names_the_field_without_a_wrong_line(configs: Path) -> None:
    exp = configs / CASE1
    text = exp.read_text()
    start, end = text.index("[learning]"), text.index("[regulator]")
    exp.write_text(text[:start] + text[end:])
    code, out = run_validate(configs)
    assert code == 2
    assert re.search(r"case1_fixed_rho025\.toml: field 'learning': required key is missing", out)


def test_missing_regulator_file_names_the_experiment_field(configs: Path) -> None:
    exp = configs / "experiments/case4_ilccfi.toml"
    exp.write_text(exp.read_text().replace("ilccfi_paper.toml", "nope.toml"))
    result = runner.invoke(app, ["validate", str(exp)])
    out = " ".join(result.output.split())
    assert result.exit_code == 2
    assert "case4_ilccfi.toml:" in out and "field 'regulator.file'" in out and "nope.toml" in out


def test_bad_rule_table_is_found_by_validate(configs: Path) -> None:
    table = configs / "fuzzy/q6.txt"
    table.write_text(table.read_text().replace("| VL", "| XL", 1))
    result = runner.invoke(app, ["validate", str(configs / "experiments/case4_ilccfi.toml")])
    out = " ".join(result.output.split())
    assert result.exit_code == 2 and "q6.txt:" in out and "'XL'" in out, out


def test_filter_cutoff_above_nyquist_is_refused(configs: Path) -> None:
    edit(configs / CASE1, "cutoff_hz = 50.0", "cutoff_hz = 600.0")
    code, out = run_validate(configs)
    assert code == 2
    assert "field 'measurement.filter.cutoff_hz': expected a cutoff below the Nyquist" in out


def test_output_that_is_a_directory_is_refused_before_running(tmp_path: Path) -> None:
    result = runner.invoke(app, ["learn", str(CONFIGS / CASE1), "-o", str(tmp_path)])
    assert result.exit_code == 2
    assert "expected a file name, found a directory" in " ".join(result.output.split())


def test_missing_design_tag_points_at_the_learning_table(configs: Path) -> None:
    edit(configs / CASE1, 'design = "robust"', "")
    code, out = run_validate(configs)
    assert code == 2
    assert re.search(r"case1_fixed_rho025\.toml:10: field 'learning\.design': required key", out)


def test_a_run_name_that_is_not_a_plain_file_name_is_refused(configs: Path) -> None:
    edit(configs / CASE1, 'name = "case1_fixed_rho025"', 'name = "../escape"')
    code, out = run_validate(configs)
    assert code == 2 and "field 'name'" in out and "'../escape'" in out


def test_a_misspelt_tool_frame_gets_a_did_you_mean(configs: Path) -> None:
    edit(configs / "robots/ra610.toml", 'tool_frame = "tool"', 'tool_frame = "tol"')
    code, out = run_validate(configs)
    assert code == 2 and "tool frame 'tol' not in the model; did you mean 'tool'" in out, out


def test_a_robot_file_given_as_experiment_is_named_as_such(configs: Path) -> None:
    result = runner.invoke(app, ["validate", str(configs / "robots/ra610.toml")])
    assert result.exit_code == 2
    text = " ".join(result.output.split())
    assert "ra610.toml: this is a robot file; expected an experiment file" in text, text
    result = runner.invoke(app, ["validate", str(configs / "paths/circle_r20.toml")])
    assert "this is a path file; expected an experiment file" in " ".join(result.output.split())


@pytest.mark.slow
def test_velocity_true_may_be_written_as_a_toml_boolean(configs: Path) -> None:
    exp = configs / CASE1
    exp.write_text(exp.read_text() + "\n")
    edit(exp, "[measurement]\n", "[measurement]\nvelocity = true\n")
    code, out = run_validate(configs)
    assert code == 0, out


def test_a_tool_pointing_away_from_the_solution_says_so(configs: Path) -> None:
    edit(
        configs / "paths/circle_r20.toml",
        "tool_axis = [0.0, 0.0, -1.0]",
        "tool_axis = [0.0, 0.0, 1.0]",
    )
    code, out = run_validate(configs)
    assert code == 2
    # Newton converges (residual ~1e-16) onto the pose whose tool points the other way.
    assert "tool axis reversed" in out and "residual" not in out, out
