"""Per-sample cost of the online learners (m = 6 joints, p = 6 components, paper gains).

Run: ``/work/venv/bin/python benchmarks/bench_learning.py [steps]``. Prints the mean, the median
and the 99th percentile of the wall time per ``step`` call in µs, measured with
``time.perf_counter``, and the load average before and after: on a busy machine the mean and the
p99 are dominated by descheduling (ms spikes), the median much less.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np
from threadpoolctl import threadpool_limits

from ilccf_cli.learning import StateSpaceLearner, TruncatedLearner, surrogate_loop, zoh_loop

KP = np.array([185.0, 210.0, 160.0, 420.0, 14500.0, 290000.0])
KD = np.array([1.0, 2.0, 1.5, 0.7, 55.0, 250.0])
TS = 1e-3


def bench(learner: TruncatedLearner | StateSpaceLearner, steps: int, seed: int = 0) -> np.ndarray:
    """Return the wall time (µs) of each of ``steps`` calls of ``learner.step``."""
    rng = np.random.default_rng(seed)
    p, m = learner.n_components, learner.loop.n_joints
    eps = rng.standard_normal((steps, p)) * 1e-4
    Js = rng.standard_normal((steps, p, m)) * 0.3 + np.eye(p, m)
    thetas = rng.uniform(0.1, 0.9, (steps, p))
    times = np.empty(steps)
    learner.reset()
    for k in range(200):  # warm-up
        learner.step(eps[k], Js[k], thetas[k])
    learner.reset()
    for k in range(steps):
        t0 = time.perf_counter()
        learner.step(eps[k], Js[k], thetas[k])
        times[k] = time.perf_counter() - t0
    return times * 1e6


def main() -> None:
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 5000
    zoh = zoh_loop(KP, KD, TS)
    print(f"online learners, m = 6, p = 6, {steps} steps each (µs per step)")
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    print(f"{'design':<16} {'learner':<26} {'mean':>8} {'median':>8} {'p99':>8}")
    for loop in (surrogate_loop(zoh), zoh):
        cases: list[tuple[str, TruncatedLearner | StateSpaceLearner]] = [
            (f"TruncatedLearner N_e={n_e}", TruncatedLearner(loop, n_e, 6)) for n_e in (30, 60, 120)
        ]
        cases.append(("StateSpaceLearner", StateSpaceLearner(loop, 6)))
        for name, learner in cases:
            t = bench(learner, steps)
            print(
                f"{loop.name:<16} {name:<26} {t.mean():8.1f} {np.median(t):8.1f} "
                f"{np.percentile(t, 99):8.1f}"
            )
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    # One BLAS thread, as the tool runs (see cli/_app.py).
    with threadpool_limits(limits=1, user_api="blas"):
        main()
