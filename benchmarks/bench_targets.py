"""Issue 13's targets, each figure printed against its goal (a benchmark, not a test).

Run: ``python benchmarks/bench_targets.py [repeats] [sections]`` (default 5 repeats, medians over
them; sections e.g. ``3,4``, default all).

1. Cold ``ilccf learn`` of Case 1 as a fresh process, and in-process (set-up and HDF5 included),
   as a ratio to the robot time (7 x 1.792 s): goals >= 20x and >= 40x.
2. Start-up of ``ilccf --help``, ``ilccf --version``, ``ilccf schema`` and ``ilccf validate``
   (fresh processes, wall time): goal <= 0.25 s.
3. The per-sample online work of ``check-timing`` (``total_with_servo``) for fixed rho, ILCCfi and
   ILCCfu, with the robust and with the filtered design (``*_30``): goals median <= 0.04 ms,
   p99 <= 0.1 ms; the parts' medians are printed below each.
4. Scaling of the learner's cost per sample with N_e (30, 60, 120) and with the joints (6, 7):
   the slope per N_e and per joint.

The load average is printed before and after: on a shared machine the medians move less than
the means and the p99s.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ROOT / "configs/experiments"
CASE1 = EXPERIMENTS / "case1_fixed_rho025.toml"
ILCCF = [sys.executable, "-c", "from ilccf_cli._entry import main; main()"]


def wall(cmd: list[str]) -> float:
    """Wall time of a fresh process, s (it must exit 0)."""
    t = time.perf_counter()
    result = subprocess.run(cmd, capture_output=True, text=True)
    elapsed = time.perf_counter() - t
    if result.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed: {result.stderr.strip()[:300]}")
    return elapsed


def line(what: str, value: float, unit: str, goal: str, met: bool) -> None:
    print(f"  {what:<52} {value:9.3f} {unit:<4} goal {goal:<10} {'met' if met else 'NOT met'}")


@contextmanager
def path_cache(state: str) -> Iterator[None]:
    """The path cache (``simulation/_path_cache.py``) ``off`` (ILCCF_NO_CACHE: every run solves
    the IK, as a first run does) or ``warm`` (a folder of its own, filled by one run first)."""
    saved = {key: os.environ.get(key) for key in ("ILCCF_NO_CACHE", "ILCCF_CACHE_DIR")}
    with tempfile.TemporaryDirectory() as folder:
        if state == "off":
            os.environ["ILCCF_NO_CACHE"] = "1"
        else:
            os.environ.pop("ILCCF_NO_CACHE", None)
            os.environ["ILCCF_CACHE_DIR"] = folder
            wall([*ILCCF, "validate", str(CASE1)])
        try:
            yield
        finally:
            for key, value in saved.items():
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value


def cold_learn(repeats: int) -> None:
    from typer.testing import CliRunner

    from ilccf_cli.cli import app

    robot_time = 7 * 1.792
    print("1. learn Case 1 (7 executions, robot time 12.544 s)")
    runner = CliRunner()
    for state in ("off", "warm"):
        with path_cache(state), tempfile.TemporaryDirectory() as folder:
            out = f"{folder}/r.h5"
            cold = float(
                np.median(
                    [
                        wall([*ILCCF, "learn", str(CASE1), "-o", out, "--force"])
                        for _ in range(repeats)
                    ]
                )
            )
            times = []
            for _ in range(repeats):
                t = time.perf_counter()
                result = runner.invoke(app, ["learn", str(CASE1), "-o", out, "--force"])
                times.append(time.perf_counter() - t)
                assert result.exit_code == 0, result.output
        warm = float(np.median(times))
        line(
            f"fresh process, ratio (path cache {state})",
            robot_time / cold,
            "x",
            ">= 20",
            cold <= 0.627,
        )
        line(
            f"in-process, set-up + HDF5, ratio (cache {state})",
            robot_time / warm,
            "x",
            ">= 40",
            warm <= 0.3136,
        )


def start_up(repeats: int) -> None:
    print("2. start-up (fresh process)")
    for args in (["--help"], ["--version"], ["schema"], ["validate", str(CASE1)]):
        for state in ("off", "warm") if args[0] == "validate" else ("off",):
            with path_cache(state):
                t = float(np.median([wall([*ILCCF, *args]) for _ in range(repeats)]))
            name = " ".join(a if "/" not in a else Path(a).name for a in args)
            suffix = f" (path cache {state})" if args[0] == "validate" else ""
            line(f"ilccf {name}{suffix}", t, "s", "<= 0.25", t <= 0.25)


#: Section 3's experiments: fixed rho, ILCCfi and ILCCfu, with the robust design (six
#: iterations) and with the filtered design of the ``*_30`` experiments (``learning/_filtered.py``).
PER_SAMPLE = (
    "case1_fixed_rho025",
    "case4_ilccfi",
    "case3_ilccfu",
    "case1_fixed_rho025_30",
    "case4_ilccfi_30",
    "case3_ilccfu_30",
)


def per_sample(repeats: int) -> None:
    print("3. check-timing total_with_servo per sample (median over runs of each statistic)")
    for name in PER_SAMPLE:
        docs = []
        for _ in range(repeats):
            out = subprocess.run(
                [*ILCCF, "check-timing", str(EXPERIMENTS / f"{name}.toml"), "--json"],
                capture_output=True,
                text=True,
                check=True,
            )
            docs.append(json.loads(out.stdout))
        p50 = float(np.median([d["total_with_servo"]["p50_ms"] for d in docs]))
        p99 = float(np.median([d["total_with_servo"]["p99_ms"] for d in docs]))
        line(f"{name}: median", p50, "ms", "<= 0.04", p50 <= 0.04)
        line(f"{name}: p99", p99, "ms", "<= 0.1", p99 <= 0.1)
        parts = {
            key: 1e3 * float(np.median([d["parts"][key]["p50_ms"] for d in docs]))
            for key in docs[0]["parts"]
        }
        print("    parts, median us: " + ", ".join(f"{k} {v:.1f}" for k, v in parts.items()))


def scaling(steps: int = 3000) -> None:
    from ilccf_cli.learning import TruncatedLearner, sampled_data_loop, surrogate_loop

    print("4. learner cost per sample (median, us) against N_e and joints")
    kp7 = np.array([185.0, 210.0, 160.0, 420.0, 14500.0, 290000.0, 290000.0])
    kd7 = np.array([1.0, 2.0, 1.5, 0.7, 55.0, 250.0, 250.0])
    rng = np.random.default_rng(0)

    def cost(m: int, n_e: int) -> float:
        loop = surrogate_loop(sampled_data_loop(kp7[:m], kd7[:m], 1e-3))
        learner = TruncatedLearner(loop, n_e, m)
        eps = rng.standard_normal((steps, m)) * 1e-4
        Js = rng.standard_normal((steps, m, m)) * 0.3 + np.eye(m)
        thetas = rng.uniform(0.1, 0.9, (steps, m))
        learner.reset()
        times = np.empty(steps)
        for k in range(steps):
            t0 = time.perf_counter()
            learner.step(eps[k], Js[k], thetas[k])
            times[k] = time.perf_counter() - t0
        return float(np.median(times[200:]) * 1e6)

    by_ne = {n_e: cost(6, n_e) for n_e in (30, 60, 120)}
    for n_e, c in by_ne.items():
        print(f"  m = 6, N_e = {n_e:<3}  {c:7.1f} us")
    slope = np.polyfit(list(by_ne), list(by_ne.values()), 1)[0]
    print(f"  slope {slope:.3f} us per N_e (linear fit of the three)")
    by_m = {m: cost(m, 30) for m in (6, 7)}
    for m, c in by_m.items():
        print(f"  N_e = 30, m = {m}  {c:7.1f} us")
    print(f"  slope {by_m[7] - by_m[6]:.2f} us per joint (6 -> 7)")


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    sections = {int(v) for v in sys.argv[2].split(",")} if len(sys.argv) > 2 else {1, 2, 3, 4}
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    if 1 in sections:
        cold_learn(repeats)
    if 2 in sections:
        start_up(repeats)
    if 3 in sections:
        per_sample(repeats)
    if 4 in sections:
        with threadpool_limits(limits=1, user_api="blas"):
            scaling()
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
