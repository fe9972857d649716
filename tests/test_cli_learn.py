"""`ilccf learn` and `ilccf simulate` end to end: the paper's Cases 1 and 2, the findings, HDF5."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.storage import DATASETS, read_run

from .conftest import CONFIGS, STANDARD_META

runner = CliRunner()
EXPERIMENTS = CONFIGS / "experiments"


def learn(name: str, out: Path) -> tuple[int, str]:
    result = runner.invoke(app, ["learn", str(EXPERIMENTS / f"{name}.toml"), "-o", str(out)])
    return result.exit_code, result.output


@pytest.fixture(scope="module")
def runs(standard_runs: dict[str, Path]) -> dict[str, tuple[int, str, Path]]:
    """name -> (exit code of its run, output of the whole call, run file)."""
    code, output = STANDARD_META["code"], str(STANDARD_META["output"])
    status = {name: read_run(file).attrs["status"] for name, file in standard_runs.items()}
    return {
        name: (3 if status[name] == "diverged" else 0, output, file)
        for name, file in standard_runs.items()
    } | {"_call": (code, output, Path())}


def test_learn_runs_every_standard_scenario_in_one_call(runs) -> None:
    names = {path.stem for path in EXPERIMENTS.glob("*.toml")}
    assert names <= set(runs)
    code, output, _ = runs["_call"]
    text = " ".join(output.split())
    # The paper's design diverges (F1, F2) as its config expects: a note, not a failure.
    assert "note: case1_paper_design: diverged" in text and 'expect = "diverges"' in text
    assert read_run(runs["case1_paper_design"][2]).attrs["status"] == "diverged"
    # The call exits 3 exactly when a run that was not expected to diverge did.
    unexpected = [
        name
        for name in names
        if read_run(runs[name][2]).attrs["status"] == "diverged"
        and 'expect = "diverges"' not in (EXPERIMENTS / f"{name}.toml").read_text()
    ]
    assert code == (3 if unexpected else 0), unexpected


def rms(file: Path) -> list[float]:
    return [e.attrs["rms_position_mm"] for e in read_run(file).executions]


def test_case1_best_error_is_at_most_a_tenth_of_its_baseline(runs) -> None:
    code, output, file = runs["case1_fixed_rho025"]
    assert code == 0, output
    errors = rms(file)
    assert len(errors) == 7
    assert min(errors[1:]) <= errors[0] / 10
    assert "contour errors per execution" in output and "best" in output
    assert "M1" in output and "M2" in output  # local divergence, both definitions


def test_case1_stops_at_the_measurement_floor(runs) -> None:
    # With the 17-bit encoder and the 50 Hz filter the measured error cannot fall much below the
    # error the measurement alone puts on a perfect path.
    run = read_run(runs["case1_fixed_rho025"][2])
    floor = run.attrs["measurement_floor_mm"]
    assert 0.001 < floor < 0.05
    assert min(rms(runs["case1_fixed_rho025"][2])) > floor
    assert min(rms(runs["case1_ideal"][2])) < floor / 2


def test_case1_with_ideal_measurement_converges_by_about_rho_per_iteration(runs) -> None:
    # SPEC R1 + R2: the error shrinks by the factor rho = 0.25 each iteration, as (25) predicts.
    code, output, file = runs["case1_ideal"]
    assert code == 0
    errors = np.array(rms(file))
    ratios = errors[1:] / errors[:-1]
    assert np.all(ratios[1:] < 0.35), ratios
    assert np.all(ratios[1:] > 0.2), ratios


def test_case2_is_slow_at_least_three_times_case1_best(runs) -> None:
    code, output, file = runs["case2_fixed_rho080"]
    assert code == 0, output
    case2 = rms(file)
    assert case2[-1] >= 3 * min(rms(runs["case1_fixed_rho025"][2]))
    assert case2[-1] < case2[0]  # still converging, slowly


@pytest.mark.slow
def test_paper_design_trips_the_guard_and_keeps_the_baseline(tmp_path: Path) -> None:
    # SPEC F1 + F2 on the robot: the first learnt command drives a joint out of its limits (with
    # the drives saturating at their effort limits it is joint_3; without limits, joint_2).
    out = tmp_path / "paper.h5"
    code, output = learn("case1_paper_design", out)
    assert code == 0, output  # expect = "diverges": the divergence is what it shows
    text = " ".join(output.split())
    assert re.search(r"case1_paper_design: diverged: execution 1: joint_\d left its limits", text)
    run = read_run(out)
    assert run.attrs["status"] == "diverged" and "left its limits" in run.attrs["message"]
    assert [e.index for e in run.executions] == [0]  # the completed baseline stays readable
    assert run.executions[0].signal("e_position").shape == (1792,)


@pytest.mark.slow
def test_contour_error_guard_stops_the_run_with_exit_code_3(tmp_path: Path) -> None:
    exp = tmp_path / "guarded.toml"
    text = (EXPERIMENTS / "case1_fixed_rho025.toml").read_text().replace('"../', f'"{CONFIGS}/')
    exp.write_text(text + "\n[guard]\nmax_position_error_mm = 5.0\n")
    out = tmp_path / "guarded.h5"
    result = runner.invoke(app, ["learn", str(exp), "-o", str(out)])
    assert result.exit_code == 3
    assert "position contour error 10.47 mm at sample" in " ".join(result.output.split())
    run = read_run(out)
    assert run.attrs["status"] == "diverged"
    assert "exceeds the guard 5 mm" in run.executions[0].attrs["diverged"]


@pytest.mark.slow
def test_interrupted_run_keeps_every_completed_execution(tmp_path: Path, monkeypatch) -> None:
    import ilccf_cli.experiment._record as cli_run

    real_run = cli_run.run

    def interrupt_after_two(scenario, settings, design, regulator, on_execution, *args):
        def store_then_stop(execution):
            on_execution(execution)
            if execution.index == 1:
                raise KeyboardInterrupt

        return real_run(scenario, settings, design, regulator, store_then_stop, *args)

    monkeypatch.setattr(cli_run, "run", interrupt_after_two)
    out = tmp_path / "stopped.h5"
    code, output = learn("case1_fixed_rho025", out)
    assert code != 0
    run = read_run(out)
    assert run.attrs["status"] == "interrupted"
    assert [e.index for e in run.executions] == [0, 1]
    np.testing.assert_array_equal(run.executions[1].signal("r"), run.executions[0].signal("r_next"))


def test_a_bad_experiment_among_good_ones_stops_before_any_run(tmp_path: Path) -> None:
    configs = tmp_path / "configs"
    shutil.copytree(CONFIGS, configs)
    table = configs / "fuzzy/position.txt"
    table.write_text(table.read_text().replace("VL              | M ", "VL              | MX"))
    out = tmp_path / "runs"
    result = runner.invoke(
        app,
        [
            "learn",
            str(configs / "experiments/case1_fixed_rho025.toml"),
            str(configs / "experiments/case4_ilccfi.toml"),
            "-d",
            str(out),
        ],
    )
    text = " ".join(result.output.split())
    assert result.exit_code == 2 and "position.txt:" in text and "'MX'" in text, text
    assert not out.exists() or not list(out.iterdir())  # Case 1 did not run either


def test_run_file_layout(runs) -> None:
    file = runs["case1_fixed_rho025"][2]
    with h5py.File(file, "r") as h5:
        attrs = h5.attrs
        assert attrs["status"] == "complete" and attrs["seed"] == 0 and attrs["version"]
        texts = json.loads(attrs["config_files"])
        assert any(name.endswith("case1_fixed_rho025.toml") for name in texts)
        assert any(name.endswith("ra610.urdf") for name in texts)
        assert sorted(h5["executions"], key=int) == [str(j) for j in range(7)]
        group = h5["executions/3"]
        T = 1792
        shapes = {
            "time": (T + 1,),
            "r": (T, 6),
            "y": (T + 1, 6),
            "q": (T + 1, 6),
            "qdot": (T + 1, 6),
            "tau": (T, 6),
            "tau_demand": (T, 6),
            "eps": (T, 6),
            "theta": (T, 6),
            "e_position": (T,),
            "e_orientation": (T,),
            "r_next": (T, 6),
        }
        for name, shape in shapes.items():
            assert group[name].shape == shape, name
            assert group[name].attrs["unit"] == DATASETS[name][0]
        np.testing.assert_allclose(
            group.attrs["rms_position_mm"], np.sqrt(np.mean(group["e_position"][()] ** 2))
        )
        np.testing.assert_array_equal(group["r"][()], h5["executions/2/r_next"][()])
        np.testing.assert_array_equal(group["theta"][()][:, :5], 0.25)
        np.testing.assert_array_equal(group["theta"][()][:, 5], 1.0)  # Theta_t = 1 (R2)
        # /path: every array a dataset with its unit (README); /limits: the URDF's limits
        units = {"time": "s", "P": "m", "tangent": "1", "q": "rad", "center_m": "m"}
        units |= {"normal": "1", "tool_axis": "1"}
        for name, unit in units.items():
            assert isinstance(h5["path"][name], h5py.Dataset), name
            assert h5["path"][name].attrs["unit"] == unit, name
        np.testing.assert_array_equal(h5["limits/effort"][()], [2000, 2000, 1000, 500, 500, 200])
        np.testing.assert_array_equal(h5["limits/velocity"][()], [3, 3, 3, 5, 5, 8])
        assert h5["limits/effort"].attrs["unit"] == "N m"
        assert group.attrs["admissible"] and group.attrs["saturated_samples"] == 0


def test_same_config_gives_bit_identical_runs(runs, tmp_path: Path) -> None:
    code, output = learn("case1_fixed_rho025", tmp_path / "again.h5")
    assert code == 0, output
    with h5py.File(runs["case1_fixed_rho025"][2]) as a, h5py.File(tmp_path / "again.h5") as b:
        for j in ("0", "6"):
            for name in a["executions"][j]:
                np.testing.assert_array_equal(
                    a["executions"][j][name][()], b["executions"][j][name][()]
                )


@pytest.mark.slow
def test_simulate_runs_the_baseline_without_learning(tmp_path: Path) -> None:
    out = tmp_path / "sim.h5"
    result = runner.invoke(
        app, ["simulate", str(EXPERIMENTS / "case1_fixed_rho025.toml"), "-o", str(out), "-n", "2"]
    )
    assert result.exit_code == 0, result.output
    run = read_run(out)
    assert run.attrs["mode"] == "simulate" and len(run.executions) == 2
    e0, e1 = run.executions
    assert e0.attrs["rms_position_mm"] == e1.attrs["rms_position_mm"]  # same r, same start
    np.testing.assert_array_equal(e0.signal("r"), e1.signal("r"))
    # Executions, not learning iterations: no "iteration" label and no "best" among them (the
    # progress bars are transient; the table's rows are the executions 0 and 1).
    assert "iteration" not in result.output and "2 execution(s)" in result.output
    assert "│ best" not in result.output and "│ baseline" not in result.output
    assert "adm." in result.output  # simulate shows admissibility like learn


def test_bad_config_leaves_no_output(tmp_path: Path) -> None:
    configs = tmp_path / "configs"
    shutil.copytree(CONFIGS, configs)
    exp = configs / "experiments/case1_fixed_rho025.toml"
    exp.write_text(exp.read_text().replace("rho = 0.25", "rho = 1.5"))
    out = tmp_path / "bad.h5"
    result = runner.invoke(app, ["learn", str(exp), "-o", str(out)])
    assert result.exit_code == 2
    assert "field 'regulator.rho'" in " ".join(result.output.split())
    assert not out.exists()


def test_output_option_with_several_experiments_is_refused(tmp_path: Path) -> None:
    result = runner.invoke(
        app,
        [
            "learn",
            str(EXPERIMENTS / "case1_fixed_rho025.toml"),
            str(EXPERIMENTS / "case2_fixed_rho080.toml"),
            "-o",
            str(tmp_path / "x.h5"),
        ],
    )
    assert result.exit_code == 2 and "--output names one file but 2 experiments" in result.output


@pytest.mark.slow
def test_a_run_failing_before_its_first_execution_keeps_the_earlier_file(
    tmp_path: Path, monkeypatch
) -> None:
    import ilccf_cli.experiment._record as cli_run
    from ilccf_cli.errors import DivergenceError

    out = tmp_path / "case1.h5"
    code, output = learn("case1_fixed_rho025", out)
    assert code == 0, output
    before = out.read_bytes()

    def blow_up(*args, **kwargs):  # the plant leaves its limits in the baseline execution
        raise DivergenceError("execution 0: joint_1 left its limits at sample 3")

    monkeypatch.setattr(cli_run, "run", blow_up)
    result = runner.invoke(
        app,
        ["learn", str(EXPERIMENTS / "case1_fixed_rho025.toml"), "-o", str(out), "--force"],
    )
    assert result.exit_code == 3 and "no file written" in result.output
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case1.h5"]  # no .part, no .lock


def test_output_onto_a_fifo_is_refused(tmp_path: Path) -> None:
    import os

    fifo = tmp_path / "pipe.h5"
    os.mkfifo(fifo)
    code, output = learn("case1_fixed_rho025", fifo)
    assert code == 2 and "exists and is not a regular file" in " ".join(output.split())
    assert fifo.is_fifo()


@pytest.mark.slow
def test_an_expected_divergence_that_does_not_happen_is_noted(tmp_path: Path) -> None:
    exp = tmp_path / "expected.toml"
    text = (EXPERIMENTS / "case1_fixed_rho025.toml").read_text().replace('"../', f'"{CONFIGS}/')
    text = text.replace("iterations = 6", "iterations = 1").replace(
        "seed = 0", 'seed = 0\nexpect = "diverges"'
    )
    exp.write_text(text)
    result = runner.invoke(app, ["learn", str(exp), "-o", str(tmp_path / "e.h5")])
    assert result.exit_code == 0, result.output
    assert "was expected to diverge" in " ".join(result.output.split())
