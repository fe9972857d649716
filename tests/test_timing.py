"""`ilccf check-timing`: the per-sample online work on a real execution, timed against 1 ms."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from ilccf_cli.analysis import PARTS, TimingInputs, time_online_work, timing_document
from ilccf_cli.cli import app
from ilccf_cli.config import load_experiment
from ilccf_cli.experiment import Execution, prepare, run

from .conftest import CONFIGS

runner = CliRunner()
CASE1 = CONFIGS / "experiments" / "case1_fixed_rho025.toml"
STAT_KEYS = {"mean_ms", "p50_ms", "p99_ms", "max_ms"}


@pytest.fixture(scope="module")
def timed(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path, str]:
    plot = tmp_path_factory.mktemp("timing") / "fig21.png"
    result = runner.invoke(
        app, ["check-timing", str(CASE1), "--json", "--plot", str(plot), "--repeats", "1"]
    )
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout), plot, result.output


@pytest.mark.slow
def test_json_has_the_specified_keys(timed) -> None:
    document, _, _ = timed
    assert set(document) == {
        "sample_time_ms",
        "parts",
        "total",
        "total_with_servo",
        "overruns",
        "overruns_per_part",
        "fits_budget",
        "p99_within_budget",
        "machine",
        "reliable",
        "reliability_notes",
    }
    assert set(document["parts"]) == set(PARTS) == {"eps_J", "regulator", "learning", "servo"}
    for stats in [*document["parts"].values(), document["total"], document["total_with_servo"]]:
        assert set(stats) == STAT_KEYS


@pytest.mark.slow
def test_values_are_positive_and_ordered(timed) -> None:
    document, _, _ = timed
    assert document["sample_time_ms"] == 1.0
    for stats in [*document["parts"].values(), document["total"], document["total_with_servo"]]:
        assert all(v > 0.0 for v in stats.values()), stats
        assert stats["p50_ms"] <= stats["p99_ms"] <= stats["max_ms"]


@pytest.mark.slow
def test_verdict_counts_the_deadline_overruns(timed) -> None:
    document, _, _ = timed
    assert isinstance(document["fits_budget"], bool)
    over = document["overruns"]
    assert document["fits_budget"] == (over["count"] == 0)
    assert over["samples"] == 1792 and sum(over["per_pass"]) == over["count"]
    assert over["max_ms"] == document["total_with_servo"]["max_ms"]
    # the maximum is over the budget exactly when some sample is
    assert (over["count"] > 0) == (over["max_ms"] > document["sample_time_ms"])
    p99 = document["total_with_servo"]["p99_ms"]
    assert document["p99_within_budget"] == (p99 <= document["sample_time_ms"])
    assert document["machine"]["cores"] >= 1 and document["machine"]["load_1min"] >= 0.0
    assert document["reliable"] == (not document["reliability_notes"])


@pytest.mark.slow
def test_plot_writes_a_png(timed) -> None:
    _, plot, output = timed
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert plot.stat().st_size > 20_000
    assert f"wrote {plot}" in " ".join(output.split())


@pytest.mark.slow
def test_table_and_verdict_line() -> None:
    result = runner.invoke(app, ["check-timing", str(CASE1), "--repeats", "1"])
    assert result.exit_code == 0, result.output
    text = " ".join(result.output.split())
    for part in ("eps_J", "regulator", "learning", "servo", "total_with_servo"):
        assert part in text
    assert "fit the 1 ms budget: " in text or "fits the 1 ms budget: no sample of 1792" in text
    assert "samples (" in text or "no sample of" in text
    assert "on " in text and " cores" in text  # the load the figures were taken under
    assert "over Ts" in text  # the overrun column


@pytest.mark.slow
def test_harness_does_the_real_work_it_learns_the_runs_command() -> None:
    # The timed online loop (kinematics, contour error, regulator, learner one sample at a time)
    # must compute the same next command as the simulation's batch path on the same execution.
    prepared = prepare(load_experiment(CASE1))
    scenario, design, regulator = prepared.scenario, prepared.design, prepared.regulator
    done: list[Execution] = []
    run(scenario, prepared.settings(1, True), design, regulator, done.append)
    e = done[0]
    path = scenario.path
    inputs = TimingInputs(
        scenario.true_robot,
        scenario.nominal_robot,
        path.task,
        design.learner,
        regulator,
        e.response.y,
        e.response.qdot,
        e.r,
        scenario.kp,
        scenario.kd,
        path.P,
        path.tangent,
    )
    result = time_online_work(inputs, passes=1, warmup=0)
    assert e.r_next is not None
    np.testing.assert_allclose(result.r_next, e.r_next, rtol=0.0, atol=1e-12)
    T = path.samples
    assert {k: v.shape for k, v in result.samples.items()} == {
        k: (T,) for k in (*PARTS, "total", "total_with_servo")
    }
    document = timing_document(result, scenario.ts)
    assert document["fits_budget"] == (document["overruns"]["count"] == 0)
    # Parts and totals come from the same clock readings: the parts add up to the totals, sample
    # by sample (issue 13: a total below its parts read like a bug).
    samples = result.samples
    parts = samples["eps_J"] + samples["regulator"] + samples["learning"]
    np.testing.assert_allclose(samples["total"], parts, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(
        samples["total_with_servo"], parts + samples["servo"], rtol=1e-12, atol=1e-15
    )


def test_a_plot_name_that_is_not_png_is_refused(tmp_path: Path) -> None:
    result = runner.invoke(app, ["check-timing", str(CASE1), "--plot", str(tmp_path / "x.pdf")])
    assert result.exit_code == 2 and "expected a .png file name" in result.output


def _samples(durations_s: list[float], passes: int):
    from ilccf_cli.analysis import TimingSamples

    d = np.asarray(durations_s)
    return TimingSamples({name: d for name in (*PARTS, "total", "total_with_servo")}, passes, d)


def test_overruns_are_the_samples_over_the_budget_counted_per_pass() -> None:
    # 2 passes of 5 samples; 1 ms budget: 1.5 and 2 ms in pass 1, 1.8 ms in pass 2 overrun,
    # exactly 1 ms does not.
    d = [0.2e-3, 1.5e-3, 1.0e-3, 2.0e-3, 0.3e-3, 0.4e-3, 0.1e-3, 1.8e-3, 0.5e-3, 0.6e-3]
    document = timing_document(_samples(d, 2), 1e-3, {"load_1min": 0.5, "cores": 2})
    over = document["overruns"]
    assert (over["count"], over["samples"], over["per_pass"]) == (3, 10, [2, 1])
    assert over["share"] == 0.3 and over["max_ms"] == pytest.approx(2.0)
    assert document["fits_budget"] is False
    assert document["overruns_per_part"]["servo"] == 3
    assert document["reliable"] is True


def test_one_overrun_fails_the_budget_though_the_p99_is_within_it() -> None:
    d = [0.5e-3] * 199 + [5e-3]  # p99 well within 1 ms, one sample 5 ms
    document = timing_document(_samples(d, 1), 1e-3, {"load_1min": 0.1, "cores": 2})
    assert document["p99_within_budget"] is True
    assert document["fits_budget"] is False and document["overruns"]["count"] == 1


def test_a_loaded_machine_or_disagreeing_passes_make_the_figure_unreliable() -> None:
    d = [0.5e-3] * 10
    loaded = timing_document(_samples(d, 2), 1e-3, {"load_1min": 5.0, "cores": 2})
    assert loaded["reliable"] is False
    assert (
        "the machine was loaded (1-minute load 5.00 on 2 cores)" in loaded["reliability_notes"][0]
    )
    uneven = [0.2e-3] * 5 + [0.9e-3] * 5
    spread = timing_document(_samples(uneven, 2), 1e-3, {"load_1min": 0.1, "cores": 2})
    assert spread["reliable"] is False and "the passes disagree" in spread["reliability_notes"][0]
