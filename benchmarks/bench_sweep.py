"""Throughput of `ilccf sweep`: points per minute on a LocalCluster of 1 and of 2 workers.

Runs the same sweep (Case 1, regulator.rho over N values, `learning.iterations` = K) on a fresh
LocalCluster per worker count. The clock runs from the first task submitted to the last row
recorded (the table rewritten after each point, as `ilccf sweep` does); the cluster's start-up
(a few seconds: worker processes importing numpy, pinocchio, ilccf) is timed apart, once per
cluster, because it does not grow with the sweep.

    python benchmarks/bench_sweep.py [--points 8] [--iterations 2] [--workers 1 2]
"""

from __future__ import annotations

import argparse
import logging
import os
import tempfile
import time
from pathlib import Path

from ilccf_cli.cli._sweep import run_point
from ilccf_cli.sweep import load_sweep, plan, run_sweep, write_table

ROOT = Path(__file__).resolve().parents[1]
CASE1 = ROOT / "configs/experiments/case1_fixed_rho025.toml"


def sweep_file(folder: Path, points: int, iterations: int) -> Path:
    rho = ", ".join(f"{0.1 + 0.8 * i / max(points - 1, 1):.6f}" for i in range(points))
    text = f"""
name = "bench"
experiment = "{CASE1}"
kind = "grid"
set = {{ "learning.iterations" = {iterations} }}
axes = {{ "regulator.rho" = [{rho}] }}
"""
    file = folder / "bench.toml"
    file.write_text(text)
    return file


def one(workers: int, points: int, iterations: int) -> tuple[float, float, float, float, float]:
    """On a fresh LocalCluster of ``workers`` workers: start-up s, points per minute, mean wall
    and CPU time of a point on its worker, and the share of the workers' time spent in points."""
    from distributed import Client, LocalCluster

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        tasks = plan(load_sweep(sweep_file(folder, points, iterations)))
        t0 = time.perf_counter()
        with (
            LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            ) as cluster,
            Client(cluster) as client,
        ):
            client.run(lambda: __import__("ilccf_cli.cli._sweep"))  # import on every worker
            startup = time.perf_counter() - t0
            t1 = time.perf_counter()
            outcome = run_sweep(
                client, tasks, run_point, [], lambda rows: write_table(folder, rows, ["point"])
            )
            elapsed = time.perf_counter() - t1
        rows = list(outcome.rows.values())
        failed = [r for r in rows if r["status"] == "failed"]
        if failed:
            raise SystemExit(f"{len(failed)} point(s) failed: {failed[0]['message']}")
        wall = sum(r["wall_time_s"] for r in rows)
        cpu = sum(r["cpu_time_s"] for r in rows)
        busy = wall / (elapsed * workers)
        return startup, 60.0 * points / elapsed, wall / points, cpu / points, busy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=8)
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    print(
        f"{args.points} points of Case 1 with {args.iterations} learning iteration(s) each; "
        f"{os.cpu_count()} CPU(s), load average {os.getloadavg()[0]:.2f}"
    )
    base = None
    for workers in args.workers:
        startup, rate, wall, cpu, busy = one(workers, args.points, args.iterations)
        base = base or rate
        print(
            f"{workers} worker(s): {rate:6.1f} points/minute ({rate / base:.2f}x); a point "
            f"{wall:.2f} s wall, {cpu:.2f} s CPU on its worker; workers busy {100 * busy:.0f} %; "
            f"cluster start-up {startup:.1f} s"
        )
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
