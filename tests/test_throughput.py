"""What a sweep worker does faster changes no bit of a point.

- A point prepared through a :class:`SharedPreparation` that has prepared other points before it
  (so its robot, path, IK and floors are those of an earlier point) runs to exactly the signals
  of the same point prepared alone, as ``ilccf learn --set …`` does.
- The row of a point, summarized from the execution records, equals the row summarized from the
  run file read back.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ilccf_cli.config import load_experiment, parse_overrides
from ilccf_cli.experiment import (
    Execution,
    SharedPreparation,
    execution_attrs,
    execution_datasets,
    prepare,
    run,
)
from ilccf_cli.report import load_run, summarize
from ilccf_cli.sweep import metrics_row
from tests.conftest import CONFIGS, short_experiment

CASE5 = CONFIGS / "experiments/case5_fixed_rho030_noisy.toml"
#: Case 5 made short: a 2 ms learning sample (the servo stays at 1 kHz), two learning iterations.
SHORT5 = ("path.sample_time_s=0.002", "robot.servo.rate_hz=1000.0", "learning.iterations=1")


def executions_of(experiment: Path, overrides: tuple[str, ...], shared: SharedPreparation | None):
    loaded = load_experiment(experiment, parse_overrides(list(overrides)))
    prepared = prepare(loaded, shared)
    settings = prepared.settings(loaded.config.learning.iterations + 1, learn=True)
    done: list[Execution] = []
    run(
        prepared.scenario,
        settings,
        prepared.design,
        prepared.regulator,
        done.append,
        prepared.measurement(),
    )
    return prepared, done


def assert_same_runs(a: list[Execution], b: list[Execution]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        dx, dy = execution_datasets(x), execution_datasets(y)
        assert dx.keys() == dy.keys()
        for name in dx:
            u, v = np.asarray(dx[name]), np.asarray(dy[name])
            assert u.dtype == v.dtype and u.shape == v.shape, name
            assert np.array_equal(u, v), (x.index, name)  # bit for bit (no NaN in a run)
        ax, ay = execution_attrs(x), execution_attrs(y)
        ax.pop("update_time_s", None), ay.pop("update_time_s", None)
        assert ax.keys() == ay.keys()
        for key in ax:
            assert np.array_equal(np.asarray(ax[key]), np.asarray(ay[key])), (x.index, key)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("experiment", "before", "point", "shared_parts"),
    [
        # regulator.* only: robot, path and floors all come from the first point
        ("short", ("regulator.rho=0.6",), ("regulator.rho=0.3",), {"scenario"}),
        # learning.* only: the design is built anew, the scenario is shared
        ("short", ("learning.n_e=20",), ("learning.n_e=30",), {"scenario"}),
        # a model error drawn per point: the IK and the floors are shared, the robots are not
        (
            "case5",
            (*SHORT5, "robot.uncertainty.rule=per-link", "robot.uncertainty.seed=1"),
            (*SHORT5, "robot.uncertainty.rule=per-link", "robot.uncertainty.seed=2"),
            {"path", "measurement_floor_mm"},
        ),
    ],
)
def test_a_point_after_others_runs_to_the_bits_of_the_point_alone(
    experiment: str,
    before: tuple[str, ...],
    point: tuple[str, ...],
    shared_parts: set[str],
    tmp_path: Path,
) -> None:
    file = short_experiment(tmp_path, iterations=1) if experiment == "short" else CASE5
    shared = SharedPreparation()
    first, _ = executions_of(file, before, shared)
    warm, got = executions_of(file, point, shared)
    alone, expected = executions_of(file, point, None)
    if "scenario" in shared_parts:
        assert warm.scenario is first.scenario
    else:
        assert warm.scenario is not first.scenario
    if "path" in shared_parts or "scenario" in shared_parts:
        assert warm.scenario.path is first.scenario.path
    assert shared.hits >= 1
    assert warm.design is not first.design  # a learner's state never crosses points
    assert warm.floor_mm == alone.floor_mm
    assert_same_runs(got, expected)


def test_shared_arrays_are_read_only(tmp_path: Path) -> None:
    """A run that wrote into a shared array would change the next point: it raises instead."""
    shared = SharedPreparation()
    loaded = load_experiment(short_experiment(tmp_path, iterations=1))
    prepared = prepare(loaded, shared)
    with pytest.raises(ValueError, match="read-only"):
        prepared.scenario.path.q[0, 0] = 0.0


def test_a_failed_part_is_not_kept_and_fails_again(tmp_path: Path) -> None:
    shared = SharedPreparation()
    calls = []

    def failing() -> None:
        calls.append(1)
        raise RuntimeError("no")

    for _ in range(2):
        with pytest.raises(RuntimeError):
            shared.get("part", "key", failing)
    assert calls == [1, 1]
    assert shared.get("part", "key", lambda: 3) == 3
    assert shared.get("part", "key", lambda: 4) == 3


@pytest.mark.slow
@pytest.mark.parametrize("design", ["robust", "paper"])
def test_a_row_from_the_records_is_the_row_from_the_file(design: str, tmp_path: Path) -> None:
    """Complete (robust) and diverged (the paper's design leaves its limits on Case 1)."""
    from ilccf_cli.cli._sweep import _recorded
    from ilccf_cli.experiment import record_run

    if design == "robust":
        experiment = short_experiment(tmp_path, iterations=2)
    else:
        experiment = CONFIGS / "experiments/case1_paper_design.toml"
    loaded = load_experiment(experiment, parse_overrides(["learning.iterations=1"]))
    prepared = prepare(loaded)
    out = tmp_path / "run.h5"
    outcome = record_run(prepared, out, learn=True, executions=2)
    assert outcome.status == ("complete" if design == "robust" else "diverged")
    from_records = metrics_row(summarize(_recorded(prepared, out, outcome)), prepared.floor_mm)
    from_file = metrics_row(summarize(load_run(out)), prepared.floor_mm)
    assert from_records == from_file  # exact: == on every float, list and count


def test_reported_errors_of_a_whole_execution_are_those_of_each_sample(tmp_path: Path) -> None:
    """``reported`` gathers the tool poses in one call: the numbers of a pose per sample."""
    from ilccf_cli.experiment import reported
    from ilccf_cli.path import orientation_contour_error, position_contour_error

    prepared = prepare(load_experiment(short_experiment(tmp_path, iterations=1)))
    scenario = prepared.scenario
    q = scenario.path.q[1:] + np.random.default_rng(0).normal(0.0, 1e-4, scenario.path.q[1:].shape)
    P = np.empty((len(q), 3))
    O = np.empty((len(q), 3))
    for k, qk in enumerate(q):
        P[k], R = scenario.true_robot.tool_pose(qk)
        O[k] = R[:, 2]
    task = scenario.path.task
    e_position, e_orientation = reported(scenario, q)
    assert np.array_equal(e_position, 1e3 * position_contour_error(task, P))
    assert np.array_equal(e_orientation, orientation_contour_error(task.tool_axis, O))
