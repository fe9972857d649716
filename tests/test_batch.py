"""A sweep's points batched through one plant pass run to the signals of each point alone.

- The batched plant pass (``plant.run_batch``) gives every point the response of
  ``PinocchioPlant.run`` for it alone, bit for bit, with per-point nominal models (Case 5's
  per-link draws), noise and quantization in the servo reading, and with one point that leaves
  its limits: that point gets the DivergenceError it gets alone, the others are not touched.
- Whole points run as a batch on a worker (``cli._sweep.run_batch``: lockstep runs, learning,
  run files, rows) give the rows and run files of the same points run alone, one of them
  diverging.
- Which points batch together: the batch key and the cutting rule.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from ilccf_cli.config import load_experiment, parse_overrides
from ilccf_cli.errors import DivergenceError
from ilccf_cli.plant import PinocchioPlant, build_measurement, run_batch
from ilccf_cli.plant._batch import Request
from ilccf_cli.scenario import build_scenario
from ilccf_cli.sweep import MAX_BATCH, RUN_COLUMNS, PointTask, batch_key, batches, load_sweep, plan
from tests.conftest import CONFIGS

CASE1 = CONFIGS / "experiments/case1_fixed_rho025.toml"
CASE5 = CONFIGS / "experiments/case5_fixed_rho030_noisy.toml"
PAPER = CONFIGS / "experiments/case1_paper_design.toml"
#: A short learning sample (2 ms, the servo at 1 kHz: two ticks a sample), as tests/test_throughput.
SHORT = ("path.sample_time_s=0.002", "robot.servo.rate_hz=1000.0")


def point(experiment: Path, *overrides: str) -> tuple[PinocchioPlant, object, object]:
    loaded = load_experiment(experiment, parse_overrides([*SHORT, *overrides]))
    scenario = build_scenario(loaded)
    plant = PinocchioPlant.from_scenario(scenario, loaded.config.simulation.substeps)
    return plant, scenario, loaded


def fresh_measurement(scenario, loaded, seed: int, q0, T: int):
    config = loaded.config
    m = build_measurement(
        config.measurement, scenario.true_robot.m, scenario.ts, scenario.servo_ticks, seed
    )
    m.reset(q0, np.zeros(scenario.true_robot.m), T)
    return m


@pytest.mark.parametrize(
    ("experiment", "overrides"),
    [
        (CASE1, lambda i: (f"regulator.rho={0.1 * (i + 1):.1f}",)),  # one nominal model
        (  # a nominal model per point (per-link draws), noise in the servo reading
            CASE5,
            lambda i: ("robot.uncertainty.rule=per-link", f"robot.uncertainty.seed={i}"),
        ),
    ],
    ids=["case1-shared-nominal", "case5-per-link-draws"],
)
def test_batched_pass_is_each_point_alone_bit_for_bit_with_a_diverging_point(
    experiment: Path, overrides
) -> None:
    points = [point(experiment, *overrides(i)) for i in range(4)]
    scenario0 = points[0][1]
    T, m = scenario0.path.samples, scenario0.true_robot.m
    q0, v0 = scenario0.path.q[0].copy(), np.zeros(m)
    rng = np.random.default_rng(7)
    rs = [scenario0.path.q[:T] + 1e-4 * rng.standard_normal((T, m)).cumsum(0) / 30 for _ in points]
    rs[2] = rs[2] + np.array([0.0, 3.0, 0.0, 0.0, 0.0, 0.0])  # drives joint 2 past its limit

    def alone(i: int):
        plant, scenario, loaded = points[i]
        try:
            return plant.run(rs[i], q0, v0, fresh_measurement(scenario, loaded, i, q0, T))
        except DivergenceError as exc:
            return exc

    requests = [
        Request(plant, rs[i], q0, v0, fresh_measurement(scenario, loaded, i, q0, T))
        for i, (plant, scenario, loaded) in enumerate(points)
    ]
    batched = run_batch(requests)
    for i, got in enumerate(batched):
        expected = alone(i)
        if i == 2:
            assert isinstance(expected, DivergenceError) and "limit" in str(expected)
            assert isinstance(got, DivergenceError) and str(got) == str(expected)
            continue
        assert not isinstance(got, DivergenceError), got
        for name in ("q", "qdot", "y", "tau", "tau_demand"):
            a, b = getattr(expected, name), getattr(got, name)
            assert a.shape == b.shape and np.array_equal(a, b), (i, name)  # bit for bit
        assert not np.array_equal(expected.q, alone(0).q) or i == 0  # the points differ


def datasets(file: Path) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    with h5py.File(file, "r") as f:
        f.visititems(
            lambda name, obj: (
                out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None
            )
        )
    return out


@pytest.mark.slow
def test_points_run_as_a_batch_give_the_rows_and_run_files_of_each_point_alone(
    tmp_path: Path,
) -> None:
    from ilccf_cli.cli._sweep import run_batch as run_points_batched
    from ilccf_cli.cli._sweep import run_point

    # The paper's design leaves its limits in the first learnt execution (a diverged row); the
    # two robust points go on in the batch without it, the second with one more iteration
    # (a run that outlasts the others in the batch).
    sweep = tmp_path / "designs.toml"
    sweep.write_text(
        f"""
name = "designs"
experiment = "{PAPER}"
kind = "zip"
set = {{ "path.sample_time_s" = 0.002, "robot.servo.rate_hz" = 1000.0 }}

[axes]
"learning.design" = ["paper", "robust", "robust"]
"learning.iterations" = [2, 1, 2]
"""
    )
    tasks = plan(load_sweep(sweep), keep_runs=True)
    assert len({t.batch_key for t in tasks}) == 1 and tasks[0].batch_key
    batched = run_points_batched(tasks)
    alone = [run_point(t) for t in tasks]
    assert [r["status"] for r in alone] == ["diverged", "complete", "complete"]
    assert "left its limits" in alone[0]["message"]
    for x, y in zip(batched, alone, strict=True):
        assert x["batch_points"] == 3 and y["batch_points"] == 1
        fx, fy = tmp_path / f"b{x['point']}.h5", tmp_path / f"a{y['point']}.h5"
        fx.write_bytes(x.pop("run_file"))
        fy.write_bytes(y.pop("run_file"))
        assert {k: v for k, v in x.items() if k not in RUN_COLUMNS} == {
            k: v for k, v in y.items() if k not in RUN_COLUMNS
        }  # exact: == on every float, list and count
        dx, dy = datasets(fx), datasets(fy)
        assert dx.keys() == dy.keys()
        for name in dx:
            assert np.array_equal(dx[name], dy[name]), (x["point"], name)


def test_batch_key_groups_points_that_share_the_true_robot() -> None:
    def key(experiment: Path, *overrides: str) -> str:
        return batch_key(load_experiment(experiment, parse_overrides(list(overrides))))

    base = key(CASE5)
    assert base
    # learning, regulator, measurement, seed, gains and the nominal model's error: per point
    for same in (
        "regulator.rho=0.5",
        "learning.n_e=20",
        "seed=9",
        "measurement.noise.random_rad=1e-6",
        "robot.uncertainty.seed=3",
        "robot.uncertainty.rule=per-link",
        "robot.gains.kp=[100.0, 210.0, 160.0, 420.0, 14500.0, 290000.0]",
    ):
        assert key(CASE5, same) == base, same
    # the true robot, the path (its length and sample time) and the integration: not
    for other in (
        "path.sample_time_s=0.002",
        "simulation.substeps=2",
        "robot.servo.rate_hz=2000.0",
    ):
        assert key(CASE5, other) != base, other
    assert key(CASE5, "simulation.engine=mujoco") == ""


def test_batches_cut_by_key_in_point_order_two_per_worker_at_most_cap() -> None:
    def task(i: int, key: str) -> PointTask:
        return PointTask(i, {}, (), "e.toml", f"n{i}", f"h{i}", batch_key=key)

    tasks = [task(i, "a") for i in range(9)] + [task(9, ""), task(10, "b"), task(11, "a")]
    got = batches(tasks, workers=1)
    assert [[t.index for t in b] for b in got] == [
        [0, 1, 2, 3, 4],
        [5, 6, 7, 8, 11],
        [9],  # no key: alone
        [10],
    ]
    # two workers: four batches of a's ten points; 40 points with a cap of 16: three batches
    assert [len(b) for b in batches(tasks, workers=2) if b[0].batch_key == "a"] == [3, 3, 2, 2]
    many = [task(i, "a") for i in range(40)]
    assert [len(b) for b in batches(many, workers=1, cap=16)] == [14, 13, 13]
    assert MAX_BATCH == 9 and [len(b) for b in batches(many, workers=1)] == [8] * 5  # ceil(40/9)
    # fewer points than two per worker: every point alone
    assert [len(b) for b in batches(many[:3], workers=2)] == [1, 1, 1]
    assert sorted(t.index for b in batches(tasks, workers=3) for t in b) == list(range(12))


def fake_point(task: PointTask) -> dict:
    """Stand-in for run_point: a row from the parameters."""
    from ilccf_cli.sweep import base_row

    return {**base_row(task), "status": "complete", "message": "", "y": 2 * task.params["x"]}


def fake_batch(tasks: list[PointTask]) -> list[dict]:
    """Stand-in for run_batch: the rows alone would give, or a failure of the whole batch."""
    if any(t.params["x"] == 3 for t in tasks):
        raise RuntimeError("boom")
    return [fake_point(t) | {"batch_points": len(tasks)} for t in tasks]


def test_engine_records_a_batch_point_by_point_and_a_failed_batch_as_failed_rows() -> None:
    from distributed import Client

    from ilccf_cli.sweep import run_sweep

    def task(i: int, x: int) -> PointTask:
        return PointTask(i, {"x": x}, (f"x={x}",), "e.toml", f"n{x}", f"h{i}", batch_key="k")

    tasks = [task(i, x) for i, x in enumerate([1, 2, 4, 5, 3, 6])]
    tables: list[list[dict]] = []
    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None) as c:
        outcome = run_sweep(
            c,
            tasks,
            fake_point,
            [],
            lambda rows: tables.append(list(rows)),
            run_batch=fake_batch,
            workers=1,
        )
    rows = outcome.rows
    assert outcome.ran == 6
    # batches [0, 1, 2] and [3, 4, 5]: the first ran together, the second failed as a whole
    assert [rows[i]["y"] for i in range(3)] == [2, 4, 8]
    assert [rows[i]["batch_points"] for i in range(3)] == [3, 3, 3]
    assert all(rows[i]["status"] == "failed" for i in range(3, 6))
    assert rows[3]["message"] == "RuntimeError: boom"
    assert [len(t) for t in tables] == [1, 2, 3, 4, 5, 6]  # the table after every point


@pytest.mark.slow
def test_a_point_without_its_run_file_kept_has_the_row_of_the_point_with_it(
    tmp_path: Path,
) -> None:
    from ilccf_cli.cli._sweep import run_point

    sweep = tmp_path / "designs.toml"
    sweep.write_text(
        f"""
name = "designs"
experiment = "{PAPER}"
kind = "zip"
set = {{ "path.sample_time_s" = 0.002, "robot.servo.rate_hz" = 1000.0 }}

[axes]
"learning.design" = ["paper", "robust"]
"learning.iterations" = [2, 1]
"""
    )
    kept = plan(load_sweep(sweep), keep_runs=True)
    without = plan(load_sweep(sweep), keep_runs=False)
    statuses = []
    for a, b in zip(kept, without, strict=True):
        x, y = run_point(a), run_point(b)
        assert "run_file" in x and "run_file" not in y
        x.pop("run_file")
        assert {k: v for k, v in x.items() if k not in RUN_COLUMNS} == {
            k: v for k, v in y.items() if k not in RUN_COLUMNS
        }
        statuses.append(y["status"])
    assert statuses == ["diverged", "complete"]
