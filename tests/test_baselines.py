"""Issue 17: joint-space ILC and norm-optimal ILC on the standard scenarios, beside ILCCf.

The 30-iteration runs (Case 1 and Case 5 under each new design) are in the session's
``standard_runs`` (all of them together add about 40 s to the suite on one core).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.config import load_experiment
from ilccf_cli.experiment import prepare, run

from .conftest import CONFIGS

runner = CliRunner()
BASELINES = tuple(
    f"{case}_{design}_30"
    for case in ("case1", "case5")
    for design in ("joint_ilc", "norm_optimal_contour", "norm_optimal_joint")
)


def _ideal_case1(tmp_path: Path, learning: str, executions: int) -> list[dict[str, float]]:
    """Metrics of ``executions`` executions of ideal-measurement Case 1 under ``learning``."""
    text = (CONFIGS / "experiments/case1_fixed_rho025.toml").read_text()
    ideal = text.split("\n[measurement]")[0].replace('"../', f'"{CONFIGS}/')
    ideal = re.sub(r"\[learning\][^\[]*", f"[learning]\n{learning}\n\n", ideal)
    file = tmp_path / "ideal.toml"
    file.write_text(ideal)
    prepared = prepare(load_experiment(file))
    done = run(
        prepared.scenario,
        prepared.settings(executions, True),
        prepared.design,
        prepared.regulator,
        lambda e: None,
        prepared.measurement(),
    )
    out = []
    for e in done:
        assert e.admissibility is not None
        out.append({**e.metrics, "admissible": float(e.admissibility.admissible)})
    return out


@pytest.mark.slow
def test_norm_optimal_without_w_delta_on_the_exact_model_reaches_the_integrators_floor(
    tmp_path: Path,
) -> None:
    # Ideal Case 1: the computed torque has the exact model, so the closed loop is the
    # sampled-data loop up to the torque held over a tick while M(q) moves. Each exact inverse
    # leaves ~1e-3 of the error: 5.02 → 4.4e-3 → 3.7e-6 → 5.3e-9 mm (the fixed-step floor).
    m = _ideal_case1(
        tmp_path, 'design = "norm-optimal"\noutput = "joint"\nw_delta = 0.0\niterations = 3', 4
    )
    rms = [x["rms_position_mm"] for x in m]
    assert rms[0] > 4.0
    assert rms[1] < 1e-2 and rms[2] < 1e-5 and rms[3] < 1e-7
    assert m[3]["rms_tangential_mm"] < 1e-7  # the joint error holds the timing too
    assert all(x["admissible"] for x in m)


@pytest.mark.slow
def test_norm_optimal_contour_output_converges_like_gauss_newton(tmp_path: Path) -> None:
    # The contour error is nonlinear (ε1 is quadratic in P), J is taken at the measured path:
    # each exact step is a Gauss-Newton step, 5.02 → 0.80 → 0.030 → 6.5e-5 mm; ε_t held.
    m = _ideal_case1(
        tmp_path, 'design = "norm-optimal"\noutput = "contour"\nw_delta = 0.0\niterations = 3', 4
    )
    rms = [x["rms_position_mm"] for x in m]
    assert rms[1] < 1.0 and rms[2] < 0.05 and rms[3] < 1e-4
    assert rms[3] / rms[2] < 0.1 * rms[2] / rms[1]  # faster than linear
    assert m[3]["rms_tangential_mm"] > 2.5  # the timing is left alone (as Θ_t = 1)


@pytest.mark.slow
def test_norm_optimal_with_the_shipped_weights_stays_admissible(tmp_path: Path) -> None:
    m = _ideal_case1(tmp_path, 'design = "norm-optimal"\niterations = 3', 4)
    assert all(x["admissible"] for x in m)
    assert m[3]["rms_position_mm"] < 0.1
    assert all(x["update_time_s"] > 0 for x in m[:3])


class Run:
    """The metrics of one stored run, read once."""

    def __init__(self, file: Path) -> None:
        with h5py.File(file, "r") as h5:
            self.attrs = dict(h5.attrs)
            groups = [h5["executions"][str(j)] for j in sorted(map(int, h5["executions"]))]
            self.g = [dict(g.attrs) for g in groups]
            self.tau = np.array([g["tau"][()] for g in groups])
        self.rms = np.array([a["rms_position_mm"] for a in self.g])
        self.tangential = np.array([a["rms_tangential_mm"] for a in self.g])
        self.tangential_true = np.array([a["rms_tangential_mm_true"] for a in self.g])
        self.floor = float(self.attrs["measurement_floor_mm"])


@pytest.fixture(scope="module")
def runs(standard_runs: dict[str, Path]) -> dict[str, Run]:
    return {name: Run(standard_runs[name]) for name in BASELINES}


@pytest.mark.parametrize("name", BASELINES)
def test_baseline_runs_are_complete_admissible_and_time_every_update(runs, name) -> None:
    run_ = runs[name]
    assert run_.attrs["status"] == "complete"
    assert len(run_.rms) == 31
    assert all(bool(a["admissible"]) for a in run_.g)
    assert all(0.0 < a["update_time_s"] < 5.0 for a in run_.g)  # every execution learnt after


@pytest.mark.parametrize(
    "name",
    [n for n in BASELINES if n != "case5_joint_ilc_30"]
    + [
        pytest.param(
            "case5_joint_ilc_30",
            marks=pytest.mark.xfail(
                strict=True,
                reason="joint_4's factor exceeds 1 at its 3.3 Hz resonance under the 5 % model "
                "error (ilccf analyze): best 0.052 mm = 5.8x the floor (README)",
            ),
        )
    ],
)
def test_baseline_best_measured_rms_is_at_most_twice_the_floor(runs, name) -> None:
    assert runs[name].rms[1:].min() <= 2.0 * runs[name].floor


@pytest.mark.parametrize("case", ["case1", "case5"])
def test_joint_space_designs_remove_the_tangential_error_contouring_designs_keep_it(
    runs, case
) -> None:
    # measured: joint-space learning removes the timing error as seen through the 50 Hz filter;
    # the contouring designs leave it at the baseline's 3 mm (Θ_t = 1, ε_t held)
    for design in ("joint_ilc", "norm_optimal_joint"):
        assert runs[f"{case}_{design}_30"].tangential[30] < 0.05
    assert runs[f"{case}_norm_optimal_contour_30"].tangential[30] > 2.5


def test_joint_space_learning_through_the_filter_leaves_its_lag_as_true_timing_error(runs):
    # y is F q: making the filtered y track q_d makes q lead by F's delay (~4.5 ms at 100 mm/s)
    run_ = runs["case1_joint_ilc_30"]
    assert run_.tangential[30] < 0.05 < 0.2 < run_.tangential_true[30]


def test_no_torque_above_the_effort_limits_in_the_baseline_runs(runs) -> None:
    from ilccf_cli.robot import load_model

    effort = np.asarray(load_model(CONFIGS / "robots" / "ra610.urdf").effortLimit, dtype=float)
    for name, run_ in runs.items():
        assert np.all(np.abs(run_.tau) <= effort), name


def test_report_shows_tangential_error_and_update_time_for_every_design(standard_runs) -> None:
    files = [
        standard_runs[n]
        for n in ("case1_fixed_rho025_30", "case1_joint_ilc_30", "case1_norm_optimal_joint_30")
    ]
    result = runner.invoke(app, ["report", "--json", *map(str, files)])
    assert result.exit_code == 0, result.output
    runs_ = json.loads(result.output)["runs"]
    for r in runs_:
        last = r["executions"][-1]
        assert last["rms_tangential_mm"] is not None and last["rms_tangential_mm_true"] is not None
    assert runs_[0]["executions"][-1]["update_time_s"] is None  # online: learnt in the execution
    assert runs_[1]["executions"][-1]["update_time_s"] > 0
    text = runner.invoke(app, ["report", *map(str, files)], env={"COLUMNS": "160"})
    assert text.exit_code == 0
    assert "Tangential error" in text.output and "RMS tangential error per execution" in text.output


@pytest.mark.slow
def test_analyze_joint_ilc_gives_the_factor_one_minus_gamma_and_converges() -> None:
    result = runner.invoke(
        app,
        ["analyze", "--json", str(CONFIGS / "experiments/case1_joint_ilc_30.toml")],
    )
    assert result.exit_code == 0, result.output
    doc = json.loads(result.output[result.output.index("{") :])
    assert doc["design"] == "joint-ilc"
    assert doc["verdict"].startswith("converges monotonically")
    assert doc["rho"]["rho_mean"] == pytest.approx(0.25)  # 1 − γ
    for joint in doc["joints"]:
        assert joint["rho_mean"]["factor_error_band"] == pytest.approx(0.25, abs=1e-3)


@pytest.mark.slow
@pytest.mark.parametrize("output", ["joint", "contour"])
def test_analyze_norm_optimal_gives_the_spectrum_of_the_iteration_matrix(
    output: str, tmp_path: Path
) -> None:
    experiment = CONFIGS / f"experiments/case5_norm_optimal_{output}_30.toml"
    plot = tmp_path / "spectrum.png"
    result = runner.invoke(app, ["analyze", str(experiment), "--window", "60", "--plot", str(plot)])
    assert result.exit_code == 0, result.output
    assert "lifted iteration matrix" in result.output and "verdict: converges" in result.output
    assert plot.stat().st_size > 0
    result = runner.invoke(app, ["analyze", "--json", str(experiment), "--window", "60"])
    doc = json.loads(result.output[result.output.index("{") :])
    assert doc["output"] == output
    for block in doc["blocks"]:
        assert 0.0 < block["eigenvalue_min"] <= block["eigenvalue_max"] <= 1.0 + 1e-9
        assert block["spectral_radius_true"] <= 1.0 + 1e-6
