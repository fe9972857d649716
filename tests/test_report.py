"""`ilccf report`: the results table, the JSON document and the figures from run files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.errors import InputError
from ilccf_cli.report import load_run, summarize
from ilccf_cli.report._figures import (
    _dodge,
    common_factors,
    fixed_rho,
    magnified,
    nice_factor,
    run_colours,
)
from ilccf_cli.storage import RunWriter

from .conftest import CONFIGS

runner = CliRunner()
EXPERIMENTS = CONFIGS / "experiments"
STANDARD = sorted(EXPERIMENTS.glob("*.toml"))
METRIC_KEYS = {
    "index",
    "rms_position_mm",
    "max_position_mm",
    "rms_orientation_rad",
    "max_orientation_rad",
}
T = 10

# Synthetic run: position errors alternate between two values, orientation errors are constant,
# so every metric is known by hand. Iteration 1 has the smallest RMS position error (0.35355 mm),
# iteration 2 the smallest RMS orientation error (1e-4 rad).
POSITION = {0: (3.0, 4.0), 1: (0.3, 0.4), 2: (0.6, 0.8)}  # mm, alternating
ORIENTATION = {0: 2e-3, 1: 4e-4, 2: 1e-4}  # rad
# Local divergence M1: execution 2's true error is 2 x measured (1.2, 1.6 mm alternating) but for
# samples 0 and 2 at 1.3 mm, above twice their best (2 x 0.6 mm, iteration 1): 2 samples. M2 needs
# three earlier executions: none in a run of three.
M1 = {0: 0, 1: 0, 2: 2}
FALLBACK = {0: 1, 1: 2, 2: 0}  # Sugeno fallback samples


def write_synthetic(
    file: Path, regulator: str = "fuzzy-independent", true: bool = True, legacy: bool = False
) -> Path:
    """A 3-execution run with T = 10 samples and hand-computable metrics.

    ``true``: with the true errors (a simulation); ``legacy``: with the local-divergence flags
    that runs written before issue 21 stored (``local_divergence``, no longer read).
    """
    time = np.arange(T + 1) * 1e-3
    angle = np.linspace(0.0, 0.5, T + 1)
    P = np.column_stack([0.02 * np.cos(angle), 0.02 * np.sin(angle), np.zeros(T + 1)])
    attrs = {
        "name": "synthetic",
        "mode": "learn",
        "design": "robust",
        "regulator": regulator,
        "components": json.dumps(["eps_p1", "eps_p2", "eps_o1", "eps_o2", "eps_q6", "eps_t"]),
        "rule_names": json.dumps([]),
        "config_files": json.dumps({}),
    }
    path_group = {
        "time": time,
        "P": P,
        "tangent": np.zeros((T + 1, 3)),
        "q": np.zeros((T + 1, 6)),
        "center_m": np.zeros(3),
        "radius_m": 0.02,
        "normal": np.array([0.0, 0.0, 1.0]),
        "tool_axis": np.array([0.0, 0.0, -1.0]),
    }
    m = 6
    limits = {
        "lower": np.full(m, -3.0),
        "upper": np.full(m, 3.0),
        "velocity": np.full(m, 3.0),
        "effort": np.full(m, 1.5),
    }
    writer = RunWriter(file, attrs, path_group, limits)
    for j, (a, b) in POSITION.items():
        e_pos = np.tile([a, b], T // 2)
        fallback = np.zeros(T, dtype=bool)
        fallback[: FALLBACK[j]] = True
        theta = np.column_stack([np.full(T, 0.2 + 0.1 * j)] * 5 + [np.ones(T)])
        datasets = {
            "time": time,
            "y": np.zeros((T + 1, 6)),
            "e_position": e_pos,
            "e_orientation": np.full(T, ORIENTATION[j]),
            "theta": theta,
            "fallback": fallback,
            "r": np.zeros((T, m)),
            "r_next": np.full((T, m), 0.01 * (j + 1)),
            "tau_demand": np.zeros((T, m)),
            "qdot": np.zeros((T + 1, m)),
        }
        if j == 1:  # two samples of joint 1 saturate (2.0 > 1.5 N m)
            datasets["tau_demand"][:2, 0] = [2.0, -2.0]
        if j == 2:  # a command outside [-3, 3] and a speed above 3 rad/s
            datasets["r"][3, 2] = 5.0
            datasets["qdot"][4, 1] = 10.0
        if true:
            datasets["e_position_true"] = 2.0 * e_pos
            datasets["e_orientation_true"] = np.full(T, 3.0 * ORIENTATION[j])
            if j == 2:
                datasets["e_position_true"][[0, 2]] = 1.3
        # The stored metrics must agree with the signals: the report recomputes and compares them
        # (a run whose stored metrics differ is refused, tests/test_run_files.py).
        e_ori = datasets["e_orientation"]
        metrics = {
            "rms_position_mm": float(np.sqrt(np.mean(e_pos**2))),
            "max_position_mm": float(np.max(e_pos)),
            "rms_orientation_rad": float(np.sqrt(np.mean(e_ori**2))),
            "max_orientation_rad": float(np.max(e_ori)),
        }
        writer.add(j, datasets, {"index": j, "kind": "learning" if j else "baseline", **metrics})
    writer.finish("complete")
    if legacy:  # as RunWriter wrote them before issue 21
        with h5py.File(file, "a") as h5:
            for j in POSITION:
                h5[f"executions/{j}"].create_dataset("local_divergence", data=np.arange(T) < 3)
                h5[f"executions/{j}"].attrs["local_divergence_count"] = 3
    return file


@pytest.fixture()
def synthetic(tmp_path: Path) -> Path:
    return write_synthetic(tmp_path / "synthetic.h5")


def report(*args: str | Path) -> tuple[int, str, str]:
    result = runner.invoke(app, ["report", *map(str, args)])
    return result.exit_code, result.stdout, result.output


# --- the summary of a run with known values ------------------------------------------------------


@pytest.mark.slow
def test_summary_of_synthetic_run_matches_hand_computed_metrics(synthetic: Path) -> None:
    s = summarize(load_run(synthetic))
    assert [e.index for e in s.executions] == [0, 1, 2]
    base = s.executions[0]
    assert base.rms_position_mm == pytest.approx(math.sqrt((9.0 + 16.0) / 2.0))
    assert base.max_position_mm == 4.0
    assert base.rms_orientation_rad == pytest.approx(2e-3)
    assert s.executions[2].rms_position_mm == pytest.approx(math.sqrt((0.36 + 0.64) / 2.0))


@pytest.mark.slow
def test_best_is_the_smallest_rms_learning_iteration_not_the_last(synthetic: Path) -> None:
    s = summarize(load_run(synthetic))
    assert s.best is not None and s.best.index == 1
    assert s.best.rms_position_mm == pytest.approx(math.sqrt(0.125))
    assert s.best.max_position_mm == pytest.approx(0.4)
    assert s.best.rms_orientation_rad == pytest.approx(4e-4)  # at the position best
    assert s.best_orientation is not None and s.best_orientation.index == 2
    assert s.position_reduction == pytest.approx(10.0)
    assert s.orientation_reduction == pytest.approx(20.0)


def test_local_divergence_m1_m2_and_fallbacks_are_counted_from_the_signals(synthetic: Path) -> None:
    s = summarize(load_run(synthetic))
    assert [e.local_divergence_m1 for e in s.executions] == [M1[j] for j in range(3)]
    assert [e.local_divergence_m2 for e in s.executions] == [0, 0, 0]
    last = s.divergence_last("m1")
    assert last is not None and last.index == 2 and last.divergence_share("m1") == 0.2
    top = s.divergence_max("m1")
    assert top is not None and top.index == 2
    assert s.divergence_first("m1") == 2  # 20 % of T > 2 %
    assert s.divergence_first("m2") is None
    assert s.fallback_total == 3  # every execution that evaluated the regulator


@pytest.mark.slow
def test_local_divergence_m1_is_absent_without_the_true_error(tmp_path: Path) -> None:
    s = summarize(load_run(write_synthetic(tmp_path / "robot.h5", true=False)))
    assert all(e.local_divergence_m1 is None for e in s.executions)
    assert s.divergence_last("m1") is None and s.divergence_first("m1") is None
    assert [e.local_divergence_m2 for e in s.executions] == [0, 0, 0]


@pytest.mark.slow
def test_a_run_with_the_old_count_is_read_and_its_flags_ignored(tmp_path: Path) -> None:
    s = summarize(load_run(write_synthetic(tmp_path / "old.h5", legacy=True)))
    assert [e.local_divergence_m1 for e in s.executions] == [M1[j] for j in range(3)]


def write_envelope_run(file: Path, e_measured: np.ndarray, floor_mm: float) -> Path:
    """A run of executions with the measured errors ``e_measured`` (J, T), true = measured."""
    J, n = e_measured.shape
    time = np.arange(n + 1) * 1e-3
    attrs = {
        "name": "envelope",
        "mode": "learn",
        "components": json.dumps(["eps_p1", "eps_p2", "eps_o1", "eps_o2", "eps_q6", "eps_t"]),
        "measurement_floor_mm": floor_mm,
        "local_divergence_floor_mm": floor_mm,
    }
    path_group = {
        "time": time,
        "P": np.zeros((n + 1, 3)),
        "q": np.zeros((n + 1, 6)),
        "center_m": np.zeros(3),
        "radius_m": 0.02,
        "normal": np.array([0.0, 0.0, 1.0]),
    }
    writer = RunWriter(file, attrs, path_group)
    for j in range(J):
        e = e_measured[j]
        datasets = {"time": time, "e_position": e, "e_orientation": np.zeros(n)}
        datasets["e_position_true"] = e
        metrics = {
            "rms_position_mm": float(np.sqrt(np.mean(e**2))),
            "max_position_mm": float(np.max(e)),
            "rms_orientation_rad": 0.0,
            "max_orientation_rad": 0.0,
        }
        writer.add(j, datasets, {"index": j, **metrics})
    writer.finish("complete")
    return file


def test_m2_flags_a_stretch_whose_envelope_doubled_and_grew_three_times(tmp_path: Path) -> None:
    # 120 samples at 0.01 mm (floor 0.004 mm), the baseline at 1 mm; in executions 2..5 the
    # samples 50..69 grow to 0.012, 0.02, 0.04, 0.08 mm. A full 51-sample window holding n of
    # them has the envelope sqrt((n x level² + (51 − n) x 0.01²) / 51); it must exceed twice its
    # best (0.01 mm, execution 1) and grow in each of the last 3 executions (it does wherever
    # n >= 1). Execution 3 (0.02 mm): would need n > 51, none. Execution 4 (0.04 mm): n >= 11,
    # the centres k = 35..84, 50 samples. Execution 5 (0.08 mm): n >= 3, k = 27..92, 66 samples.
    e = np.full((6, 120), 0.01)
    e[0] = 1.0
    for j, level in zip(range(2, 6), (0.012, 0.02, 0.04, 0.08), strict=True):
        e[j, 50:70] = level
    s = summarize(load_run(write_envelope_run(tmp_path / "e.h5", e, 0.004)))
    assert [x.local_divergence_m2 for x in s.executions] == [0, 0, 0, 0, 50, 66]
    # M1 (3 x floor = 0.012 mm): 0.02 is not above 2 x 0.01; 0.04 and 0.08 are, on the 20
    assert [x.local_divergence_m1 for x in s.executions] == [0, 0, 0, 0, 20, 20]
    assert s.divergence_first("m2") == 4 and s.divergence_first("m1") == 4


def test_a_run_whose_stored_flags_differ_from_its_signals_is_refused(tmp_path: Path) -> None:
    file = write_synthetic(tmp_path / "bad.h5")
    with h5py.File(file, "a") as h5:
        h5["executions/2"].create_dataset("local_divergence_m1", data=np.zeros(T, dtype=bool))
    with pytest.raises(InputError, match=r"execution 2: dataset 'local_divergence_m1'.*2 samples"):
        load_run(file)


def test_a_simulate_run_has_no_best_iteration(synthetic: Path) -> None:
    with h5py.File(synthetic, "a") as h5:
        h5.attrs["mode"] = "simulate"
    s = summarize(load_run(synthetic))
    assert s.best is None and s.position_reduction is None


# --- the command ---------------------------------------------------------------------------------


@pytest.mark.slow
def test_report_json_has_exactly_the_specified_keys(synthetic: Path) -> None:
    code, stdout, output = report(synthetic, "--json")
    assert code == 0, output
    document = json.loads(stdout)
    assert set(document) == {"runs"}
    (run,) = document["runs"]
    assert set(run) == {
        "name",
        "file",
        "status",
        "best_chosen_by",
        "admissible",
        "inadmissible_executions",
        "executions",
        "best",
        "local_divergence",
    }
    assert run["name"] == "synthetic" and run["file"] == str(synthetic)
    keys = METRIC_KEYS | {f"{k}_true" for k in METRIC_KEYS - {"index"}} | CHECK_KEYS
    keys |= {"rms_tangential_mm", "rms_tangential_mm_true", "update_time_s"}  # issue 17
    keys |= {"max_position_mm_last20_true"}  # issue 21: the last samples
    keys |= {f"local_divergence_{x}{s}" for x in ("m1", "m2") for s in ("", "_share")}
    assert run["local_divergence"]["m1"] == {
        "last": 2,
        "last_share": 0.2,
        "max": 2,
        "max_execution": 2,
        "first_above_limit": 2,
        "limit_share": 0.02,
    }
    assert [set(e) for e in run["executions"]] == [keys] * 3
    assert set(run["best"]) == keys
    assert run["best_chosen_by"] == "measured"


@pytest.mark.slow
def test_report_json_true_errors_and_admissibility_come_from_the_signals(synthetic: Path) -> None:
    code, stdout, output = report(synthetic, "--json")
    assert code == 0, output
    run = json.loads(stdout)["runs"][0]
    base, first, second = run["executions"]
    assert base["max_position_mm_true"] == 2.0 * base["max_position_mm"]
    e_true = 2.0 * np.array(POSITION[1] * (T // 2))  # alternating, as written (T = 10 samples)
    assert first["max_position_mm_last20_true"] == float(e_true[-20:].max())
    assert first["rms_orientation_rad_true"] == pytest.approx(3.0 * first["rms_orientation_rad"])
    assert base["admissible"] and base["saturated_samples"] == 0
    assert first["saturated_samples"] == 2
    assert first["saturated_samples_per_joint"] == [2, 0, 0, 0, 0, 0]
    assert first["max_tau_demand_nm"][0] == 2.0 and first["max_effort_ratio"] == 2.0 / 1.5
    assert second["command_outside_samples"] == 1 and second["velocity_samples"] == 1
    assert second["command_outside_samples_per_joint"] == [0, 0, 1, 0, 0, 0]
    assert first["max_update_rad"] == pytest.approx(0.02) and second["r0_drift_rad"] == 0.0
    assert run["admissible"] is False and run["inadmissible_executions"] == [1, 2]


@pytest.mark.slow
def test_report_json_metrics_come_from_the_signals(synthetic: Path) -> None:
    code, stdout, output = report(synthetic, "--json")
    assert code == 0, output
    run = json.loads(stdout)["runs"][0]
    assert [e["index"] for e in run["executions"]] == [0, 1, 2]
    assert run["executions"][0]["max_position_mm"] == 4.0  # not the stored 99
    assert run["best"]["index"] == 1
    assert run["best"]["rms_position_mm"] == pytest.approx(math.sqrt(0.125))
    assert run["best"]["max_orientation_rad"] == pytest.approx(4e-4)


CHECK_KEYS = {
    "admissible",
    "saturated_samples",
    "saturated_samples_per_joint",
    "max_tau_demand_nm",
    "max_effort_ratio",
    "velocity_samples",
    "velocity_samples_per_joint",
    "command_outside_samples",
    "command_outside_samples_per_joint",
    "max_update_rad",
    "r0_drift_rad",
}


@pytest.mark.slow
def test_report_table_shows_baseline_best_reduction_and_counts(synthetic: Path) -> None:
    code, stdout, output = report(synthetic)
    assert code == 0, output
    text = " ".join(stdout.split())
    assert "synthetic" in text and "complete" in text
    assert "3.5355" in text and "0.35355" in text  # RMS position, baseline and best
    assert "2.0000e-03" in text and "1.0000e-04" in text  # RMS orientation, baseline and best
    assert "│ 10 │" in text and "│ 20 │" in text  # reduction factors
    assert "│ 2 (20.0 %) │ 2 (2) │ 2 │ 0 (0.0 %) │ 0 (0) │ – │" in text  # M1, M2
    assert "0.35355*" in text  # best marked in the per-execution table
    assert "0.7071" in text  # the true RMS position error of the best iteration (2 x measured)
    assert "no: 1-2" in text  # the executions that left the joint limits


@pytest.mark.slow
def test_report_shows_a_dash_for_an_absent_m1(tmp_path: Path) -> None:
    code, stdout, output = report(write_synthetic(tmp_path / "robot.h5", true=False))
    assert code == 0, output
    assert "│ – │" in " ".join(stdout.split())


@pytest.mark.slow
def test_plots_of_a_synthetic_run_without_robot_skip_figure_5(
    synthetic: Path, tmp_path: Path
) -> None:
    out = tmp_path / "figs"
    code, stdout, output = report(synthetic, "--plots", out)
    assert code == 0, output
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "fig08_rho_synthetic.png",
        "fig09_rms_position.png",
        "fig10_rms_orientation.png",
        "fig11_profiles_synthetic.png",
        "fig19_best_position.png",
        "fig20_best_orientation.png",
    ]
    assert "Figure 5 skipped" in " ".join(output.split())
    assert all((out / name).stat().st_size > 10_000 for name in names)


# --- error paths ---------------------------------------------------------------------------------


def assert_one_line_error(file: Path, *, expected: str) -> None:
    code, stdout, output = report(file)
    assert code == 2, output
    lines = [line for line in output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), output
    assert str(file) in lines[0] and expected in lines[0], output


def test_a_text_file_is_refused_with_exit_code_2(tmp_path: Path) -> None:
    file = tmp_path / "notes.h5"
    file.write_text("not a run\n")
    assert_one_line_error(file, expected="not an HDF5 file")


def test_an_hdf5_file_that_is_not_a_run_is_refused(tmp_path: Path) -> None:
    file = tmp_path / "other.h5"
    with h5py.File(file, "w") as h5:
        h5.create_dataset("x", data=np.arange(3))
    assert_one_line_error(file, expected="not an ilccf run")


def test_a_missing_file_is_refused(tmp_path: Path) -> None:
    assert_one_line_error(tmp_path / "nowhere.h5", expected="not found")


@pytest.mark.slow
def test_a_run_missing_a_signal_is_refused(synthetic: Path) -> None:
    with h5py.File(synthetic, "a") as h5:
        del h5["executions/1/e_position"]
    assert_one_line_error(synthetic, expected="has no dataset 'e_position'")
    with pytest.raises(InputError, match="execution 1 has no dataset"):
        load_run(synthetic)


def test_a_truncated_run_file_is_refused(standard_runs: dict[str, Path], tmp_path: Path) -> None:
    source = standard_runs["case1_fixed_rho025"]
    data = source.read_bytes()
    file = tmp_path / "truncated.h5"
    file.write_bytes(data[: len(data) // 2])
    assert_one_line_error(file, expected="truncated")


@pytest.mark.slow
def test_one_bad_file_among_good_ones_fails_before_any_output(
    synthetic: Path, tmp_path: Path
) -> None:
    bad = tmp_path / "bad.h5"
    bad.write_text("x")
    out = tmp_path / "figs"
    code, stdout, output = report(synthetic, bad, "--plots", out)
    assert code == 2 and stdout == "" and not out.exists()


# --- figure helpers ------------------------------------------------------------------------------


def test_nice_factor_is_one_two_or_five_times_a_power_of_ten() -> None:
    assert [nice_factor(x) for x in (0.3, 1.0, 1.9, 4.99, 730.0, 2e4)] == [
        1.0,
        1.0,
        1.0,
        2.0,
        500.0,
        2e4,
    ]


def test_magnified_scales_the_distance_to_the_circle() -> None:
    center, normal, radius = np.zeros(3), np.array([0.0, 0.0, 1.0]), 1.0
    P = np.array([[1.1, 0.0, 0.05], [0.0, -0.9, 0.0]])
    M = magnified(P, center, radius, normal, 10.0)
    np.testing.assert_allclose(M, [[2.0, 0.0, 0.5], [0.0, -0.0, 0.0]], atol=1e-12)


# --- every standard scenario, learnt and reported (CI) -------------------------------------------


@pytest.mark.slow
def test_report_of_every_standard_scenario(standard_runs: dict[str, Path]) -> None:
    # standard_runs (conftest) learnt every experiment of configs/experiments in one call
    standard = {path.stem for path in STANDARD}
    assert standard <= set(standard_runs)
    files = [file for name, file in standard_runs.items() if name in standard]
    code, stdout, output = report(*files, "--json")
    assert code == 0, output
    document = json.loads(stdout)
    assert [run["file"] for run in document["runs"]] == [str(f) for f in files]
    for run in document["runs"]:
        assert run["executions"][0]["index"] == 0
        if run["status"] != "complete":
            continue  # the paper design (F1/F2) and the runs whose saturating drives diverge
        best = run["best"]
        assert best is not None and best["index"] >= 1, run["name"]
        assert best["rms_position_mm"] < run["executions"][0]["rms_position_mm"], run["name"]
    code, stdout, output = report(*files)
    assert code == 0, output
    for name in standard:
        assert name[:10] in stdout.replace("\n", "")


@pytest.mark.slow
def test_plots_of_real_runs_write_every_figure(
    standard_runs: dict[str, Path], tmp_path: Path
) -> None:
    chosen = [n for n in ("case1_fixed_rho025", "case4_ilccfi") if n in standard_runs]
    out = tmp_path / "figures"
    code, stdout, output = report(*(standard_runs[n] for n in chosen), "--plots", out)
    assert code == 0, output
    expected = {"fig09_rms_position.png", "fig10_rms_orientation.png"}
    expected |= {"fig19_best_position.png", "fig20_best_orientation.png"}
    for name in chosen:
        expected |= {f"fig05_path3d_{name}.png", f"fig11_profiles_{name}.png"}
    expected |= {"fig08_rho_case4_ilccfi.png"}  # fuzzy only: a fixed rho is a reference line
    written = {p.name for p in out.iterdir()}
    assert written == expected
    for name in written:
        assert (out / name).stat().st_size > 20_000, name
    assert f"wrote {len(expected)} figure(s)" in " ".join(stdout.split())


@pytest.mark.slow
def test_an_unwritable_plots_folder_is_refused_before_any_output(synthetic: Path) -> None:
    code, stdout, output = report(synthetic, "--plots", "/proc/ilccf-no-such-folder")
    assert code == 2
    assert "ilccf-no-such-folder/fig09_rms_position.png: cannot write in /proc" in output
    assert "Position" not in stdout


def test_every_run_keeps_its_colour_and_runs_are_dodged_apart() -> None:
    # The colour of a run depends on its place in the report, not on which runs a figure draws.
    assert run_colours(3) == ["C0", "C1", "C2"] and run_colours(12)[10] == "C0"
    offsets = [_dodge(i, 4) for i in range(4)]
    assert offsets == sorted(offsets) and len(set(offsets)) == 4
    assert max(offsets) - min(offsets) <= 0.5 and _dodge(0, 1) == 0.0


@pytest.mark.slow
def test_common_magnification_is_shared_by_role_across_runs(synthetic: Path) -> None:
    run = load_run(synthetic)  # radius 0.02 m
    on_circle = np.array([[0.02, 0.0, 0.0]])
    baseline_1, best_1 = on_circle * [[1.5, 1, 1]], on_circle * [[1.001, 1, 1]]  # 10 mm, 20 um
    baseline_2, best_2 = on_circle * [[1.1, 1, 1]], on_circle * [[1.0001, 1, 1]]  # 2 mm, 2 um
    positions = {
        0: [("baseline", baseline_1), ("best", best_1)],
        1: [("baseline", baseline_2), ("best", best_2)],
    }
    factors = common_factors([run, run], positions)
    # The largest deviation of each role sets its factor: R/6 / 10 mm -> 0.33 -> 1; R/6 / 20 um
    # -> 166.7 -> 100; every run gets the same factors.
    assert factors == {0: [1.0, 100.0], 1: [1.0, 100.0]}


@pytest.mark.slow
def test_fixed_rho_is_read_from_theta_of_a_fixed_run(synthetic: Path) -> None:
    run = load_run(synthetic)
    assert fixed_rho(run) is None  # the synthetic run is fuzzy
    with h5py.File(synthetic, "a") as h5:
        h5.attrs["regulator"] = "fixed"
    assert fixed_rho(load_run(synthetic)) == pytest.approx(0.2)  # theta of its baseline


@pytest.mark.slow
def test_a_bad_magnification_is_refused(synthetic: Path, tmp_path: Path) -> None:
    code, _, output = report(synthetic, "--plots", tmp_path / "f", "--magnify", "-3")
    assert code == 2 and "--magnify: expected auto, common or a positive number" in output
    assert not (tmp_path / "f").exists()
