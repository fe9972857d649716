"""The fuzzy and robustness scenarios (Cases 3-6) as run in CI, and their determinism."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from ilccf_cli.cli import app
from ilccf_cli.storage import read_run

from .conftest import CONFIGS

runner = CliRunner()


def executions(file: Path) -> list[h5py.Group]:
    h5 = h5py.File(file, "r")
    return [h5["executions"][str(j)] for j in sorted(map(int, h5["executions"]))]


def test_case4_rho_rises_over_the_iterations(standard_runs: dict[str, Path]) -> None:
    groups = executions(standard_runs["case4_ilccfi"])
    rho_p = [g["theta"][()][:, 0].mean() for g in groups]
    assert rho_p[-1] > rho_p[0]  # Figure 8: rho starts small and rises as the error falls
    rms = [g.attrs["rms_position_mm"] for g in groups]
    assert rms[-1] < rms[0] / 5


def test_fuzzy_runs_store_the_firing_strength_of_every_rule(standard_runs) -> None:
    for name, rules in (("case4_ilccfi", 55), ("case3_ilccfu", 11)):
        run = read_run(standard_runs[name])
        names = json.loads(run.attrs["rule_names"])
        assert len(names) == rules
        firing = run.executions[1].signal("firing")
        assert firing.shape == (1792, rules)
        assert np.all((firing >= 0.0) & (firing <= 1.0))
    # Independent Mamdani: the strengths of each two-input system sum to one (partitions of unity)
    firing = read_run(standard_runs["case4_ilccfi"]).executions[0].signal("firing")
    np.testing.assert_allclose(firing[:, :25].sum(axis=1), 1.0)


def test_sugeno_fallback_samples_are_counted_and_stored(standard_runs) -> None:
    run = read_run(standard_runs["case3_unlimited"])  # all seven executions: no drive saturates
    assert len(run.executions) == 7
    for e in run.executions:
        fallback = e.signal("fallback")
        assert e.attrs["fallback_count"] == int(fallback.sum())
        theta = e.signal("theta")
        np.testing.assert_array_equal(theta[fallback, 0], 0.9)  # rho_max where no rule fired


def test_noisy_cases_stay_bounded_and_above_the_measurement_floor(standard_runs) -> None:
    # Case 6 as the learning law behaves without actuator limits: with them it saturates its
    # drives in the first iteration (test_the_fuzzy_cases_saturate_their_drives...).
    for name in ("case5_fixed_rho030_noisy", "case6_unlimited"):
        run = read_run(standard_runs[name])
        assert run.attrs["status"] == "complete"
        groups = executions(standard_runs[name])
        assert len(groups) == 8  # a baseline and seven learning iterations
        for g in groups:
            for dataset in ("y", "q", "r", "eps", "theta", "r_next"):
                assert np.all(np.isfinite(g[dataset][()])), (name, dataset)
        rms = np.array([g.attrs["rms_position_mm"] for g in groups])
        assert np.all(rms[1:] < rms[0])  # errors bounded: every iteration beats the baseline
        floor = run.attrs["measurement_floor_mm"]
        assert 0.001 < floor < 0.05
        assert rms.min() >= floor  # the measurement cannot show less than its own floor
        for which in ("m1", "m2"):  # local divergence (SPEC §8): flags and count agree
            flags = groups[-1][f"local_divergence_{which}"][()]
            assert groups[-1].attrs[f"local_divergence_{which}_count"] == int(flags.sum())


def test_same_config_and_seed_give_bit_identical_noisy_runs(standard_runs, tmp_path: Path) -> None:
    out = tmp_path / "again.h5"
    exp = CONFIGS / "experiments/case5_fixed_rho030_noisy.toml"
    result = runner.invoke(app, ["learn", str(exp), "-o", str(out)])
    assert result.exit_code == 0, result.output
    first, again = executions(standard_runs["case5_fixed_rho030_noisy"]), executions(out)
    for a, b in zip(first, again, strict=True):
        for name in a:
            np.testing.assert_array_equal(a[name][()], b[name][()])


@pytest.mark.slow
def test_another_seed_gives_other_noise(tmp_path: Path) -> None:
    configs = tmp_path / "configs"
    shutil.copytree(CONFIGS, configs)
    exp = configs / "experiments/case5_fixed_rho030_noisy.toml"
    text = exp.read_text().replace("iterations = 7", "iterations = 0")
    exp.write_text(text)
    other = configs / "experiments/other_seed.toml"
    other.write_text(text.replace("seed = 5", "seed = 6").replace('"case5_', '"other_'))
    for file, out in ((exp, "a.h5"), (other, "b.h5")):
        result = runner.invoke(app, ["simulate", str(file), "-o", str(tmp_path / out)])
        assert result.exit_code == 0, result.output
    y_a = read_run(tmp_path / "a.h5").executions[0].signal("y")
    y_b = read_run(tmp_path / "b.h5").executions[0].signal("y")
    assert not np.array_equal(y_a, y_b)
    assert np.abs(y_a - y_b).max() < 1e-3  # the same run otherwise


def test_case6_shows_finding_f4_local_divergence_grows_after_its_best(standard_runs) -> None:
    # README F4: the fuzzy rho(k) changes from sample to sample and feeds content above 45 Hz,
    # which learning through the 50 Hz filter amplifies. Regression check of that finding.
    # On the robot without limits: with them, the drives saturate before F4 shows.
    groups = executions(standard_runs["case6_unlimited"])
    rms = [g.attrs["rms_position_mm"] for g in groups]
    best = int(np.argmin(rms))
    assert 0 < best < len(rms) - 1  # a best iteration, then growth
    local = [g.attrs["local_divergence_m1_count"] for g in groups]  # on the true error
    assert local[-1] > 2 * local[best]  # 68 at the best (4), 313 at 7
    # the measured definition sees it too: 54 samples (3 % of T) at iteration 7
    assert groups[-1].attrs["local_divergence_m2_count"] > 0.02 * len(groups[-1]["e_position"])


def test_the_fuzzy_cases_saturate_their_drives_and_are_reported_inadmissible(standard_runs):
    # Issue 9: the Theta steps of Cases 3 and 6 become command doublets (SPEC F7) whose torques
    # exceed the URDF's effort limits. The drives saturate; the run says so per execution.
    for name in ("case3_ilccfu", "case6_ilccfi_noisy"):
        run = read_run(standard_runs[name])
        base, first = run.executions[0].attrs, run.executions[1].attrs
        assert base["admissible"] and base["saturated_samples"] == 0, name
        assert not first["admissible"], name
        assert first["saturated_samples"] > 0 and first["max_effort_ratio"] > 1.0, name
        assert first["command_outside_samples"] > 0, name
        tau = run.executions[1].signal("tau")
        demand = run.executions[1].signal("tau_demand")
        effort = h5py.File(standard_runs[name], "r")["limits/effort"][()]
        assert np.all(np.abs(tau) <= effort)  # what the drive delivered stays within its limit
        saturated = np.abs(demand) > effort
        assert saturated.any(axis=1).sum() == first["saturated_samples"]
        np.testing.assert_array_equal(
            tau[saturated],
            np.sign(demand[saturated]) * np.broadcast_to(effort, demand.shape)[saturated],
        )


def test_without_limits_the_fuzzy_cases_run_as_before_until_the_first_saturation(standard_runs):
    # With every limit at inf the plant applies the demanded torque unchanged: the first
    # executions, before any drive saturates with the URDF limits, are bit-identical.
    for limited, unlimited in (
        ("case3_ilccfu", "case3_unlimited"),
        ("case6_ilccfi_noisy", "case6_unlimited"),
    ):
        a, b = executions(standard_runs[limited]), executions(standard_runs[unlimited])
        for name in ("y", "q", "tau", "eps", "r_next"):
            np.testing.assert_array_equal(a[0][name][()], b[0][name][()])
        np.testing.assert_array_equal(b[1]["tau"][()], b[1]["tau_demand"][()])
        assert not np.array_equal(a[1]["q"][()], b[1]["q"][()])  # saturation changed iteration 1
