"""M2 on a frozen command: what the local-divergence definitions flag with the learning off.

Executes iteration J's command of a run file N times, learning off, as
``tests/test_scenarios_30.py::_replays`` does (each replay starts at rest on the path start, the
measurement noise is drawn afresh and its clock runs on, as in a run), and prints per run:

- M2 (and M1) of the replays as a sequence of executions: the replays with any flag, those above
  2 % of T, the largest count among the first 20 (what the test checks);
- where the flagged samples lie (k ranges), and the envelope there against the floor;
- how far the true error of the replays differs from one replay to the next (the command and the
  plant are the same: only the noise in the servo's feedback can move it);
- with ``--servo-exact``: the same replays with the servo fed the true state (the noise then
  reaches the learning measurement only): the minimal case that separates the two noise paths;
- with ``--random-clock``: every replay's noise clock drawn at random (the sinusoids of w(t)
  repeat exactly every 25 executions of 1.792 s): exchangeable replays;
- with ``--null``: M2 on pure noise shaped as the learning measurement shapes it (white noise
  through the run's low-pass filter, the length of a 2-D error vector), at several RMS levels
  against 2× the floor: the false-alarm rate of the rule itself, per sample and per execution.

Run::

    ilccf learn configs/experiments/case6_ilccfi_noisy_30.toml -d runs
    python benchmarks/frozen_replay_m2.py runs/case6_ilccfi_noisy_30.h5 --replays 100

The experiment config is found by the run's name under ``configs/experiments``. Prints the commit
and the load (``uptime``); not a test. The figures in docs/results.md ("M2 on a frozen command")
come from this script.
"""

from __future__ import annotations

import argparse
import os
import subprocess
from pathlib import Path

import h5py
import numpy as np

from ilccf_cli.config import load_experiment
from ilccf_cli.experiment import measured_errors, prepare, reported
from ilccf_cli.learning import SHARE_LIMIT, local_divergence_history, moving_rms
from ilccf_cli.plant import LowPass, build_measurement, make_plant

ROOT = Path(__file__).resolve().parents[1]


def commit() -> str:
    """The checkout's commit, with ``+dirty`` when the work tree has changes."""
    git = ["git", "-C", str(ROOT)]
    head = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    dirty = subprocess.run(
        [*git, "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True
    )
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def replays(
    run_file: Path, iteration: int, n: int, servo_exact: bool, random_clock: bool = False
) -> tuple[np.ndarray, np.ndarray, float]:
    """Measured and true position contour errors (n, T) of n frozen replays, and the floor."""
    with h5py.File(run_file, "r") as h5:
        name = str(h5.attrs["name"])
        r = h5["executions"][str(iteration)]["r"][()]
        floor = float(h5.attrs["local_divergence_floor_mm"])
    loaded = load_experiment(ROOT / "configs" / "experiments" / f"{name}.toml")
    prepared = prepare(loaded)
    scenario, config = prepared.scenario, loaded.config
    stages = config.measurement
    if servo_exact:
        stages = stages.model_copy(update={"servo": [], "velocity": "true"})
    m, T = scenario.true_robot.m, scenario.path.samples
    measurement = build_measurement(stages, m, scenario.ts, scenario.servo_ticks, config.seed)
    plant = make_plant(scenario, config.simulation.substeps, config.simulation.engine)
    measured, true = [], []
    clocks = np.random.default_rng(123).uniform(0.0, 1000.0, n)
    for i in range(n):
        q0, v0 = scenario.path.q[0].copy(), np.zeros(m)
        if random_clock:
            measurement.next_clock = float(clocks[i])  # type: ignore[attr-defined]
        measurement.reset(q0, v0, T)
        response = plant.run(r, q0, v0, measurement, None)
        measured.append(measured_errors(scenario, response.y, False)[2])
        true.append(reported(scenario, response.q[1:])[0])
    return np.array(measured), np.array(true), floor


def ranges(k: np.ndarray) -> list[tuple[int, int]]:
    """Runs of consecutive sample numbers in the sorted k, as (first, last)."""
    if k.size == 0:
        return []
    parts = np.split(k, np.flatnonzero(np.diff(k) > 1) + 1)
    return [(int(p[0]), int(p[-1])) for p in parts]


def describe(label: str, measured: np.ndarray, true: np.ndarray, floor: float) -> None:
    """Print the M1/M2 figures of one set of replays."""
    n, T = measured.shape
    flags = local_divergence_history(list(measured), list(true), floor)
    m2 = np.array([f.m2_count for f in flags])
    m1 = np.array([f.m1_count or 0 for f in flags])
    over = m2 > SHARE_LIMIT * T
    print(f"## {label}: {n} replays, T = {T}, floor {floor:.4g} mm")
    print(f"- M2: replays with a flag {int(np.sum(m2 > 0))}, above 2 % of T {int(over.sum())}")
    print(f"  ({over.mean():.1%} of the replays); most in the first 20: {m2[:20].max()}")
    print(f"- M1: most in one replay {m1.max()}")
    spread = np.ptp(true, axis=0)
    print(
        f"- true error across replays: max − min up to {spread.max():.4g} mm "
        f"({spread.max() / floor:.2f}× floor) at k = {int(spread.argmax()) + 1}, "
        f"median over k {np.median(spread):.3g} mm; identical in every replay: "
        f"{all(np.array_equal(true[0], t) for t in true)}"
    )
    envelope = np.array([moving_rms(e) for e in measured])
    true_envelope = np.array([moving_rms(e) for e in true])
    for j in np.flatnonzero(m2):
        k = np.flatnonzero(flags[j].m2)
        where = ", ".join(f"{a + 1}–{b + 1}" for a, b in ranges(k))
        peak = int(k[np.argmax(envelope[j, k])])
        chain = ", ".join(f"{x / floor:.2f}" for x in envelope[j - 3 : j + 1, peak])
        print(
            f"  replay {j}: {m2[j]} samples at k = {where}; at k = {peak + 1} the envelope of"
            f" replays {j - 3}..{j} is {chain}× floor, its min over replays 0..{j - 1}"
            f" {envelope[:j, peak].min() / floor:.2f}×; the true envelope there"
            f" {true_envelope[j, peak] / floor:.2f}× (min over earlier"
            f" {true_envelope[:j, peak].min() / floor:.2f}×)"
        )


def null_rates(cutoff_hz: float, order: int, rate_hz: float, T: int, seed: int = 1) -> None:
    """Print M2's false alarms on exchangeable pure noise at RMS levels against 2× the floor.

    Each of 40 sequences holds 20 executions; each execution's error is the length of a 2-D
    vector of white noise through the low-pass filter, scaled to the level (floor 1).
    """
    rng = np.random.default_rng(seed)
    executions, sequences, settle = 20, 40, 200
    low_pass = LowPass(cutoff_hz, order, rate_hz, 2 * executions * sequences)
    x = low_pass.filter(rng.standard_normal((T + settle, 2 * executions * sequences)))[settle:]
    e = np.hypot(x[:, 0::2], x[:, 1::2])
    e /= np.sqrt(np.mean(e**2))
    d = e[:, 0] - e[:, 0].mean()
    rho = np.array([np.mean(d[:-lag] * d[lag:]) / np.mean(d * d) for lag in range(1, 51)])
    n_eff = 51 / (1 + 2 * np.sum(rho * (1 - np.arange(1, 51) / 51)))
    print(f"## M2 on pure noise ({cutoff_hz:g} Hz order {order} at {rate_hz:g} Hz, T = {T})")
    print(
        f"- autocorrelation at lags 5, 10, 20: {rho[4]:.2f}, {rho[9]:.2f}, {rho[19]:.2f}; "
        f"about {n_eff:.1f} independent samples in the 51-sample window"
    )
    print("| noise RMS / (2 floor) | flagged, per sample | executions > 2 % of T | any of 17 |")
    print("|---|---|---|---|")
    for level in (0.5, 0.6, 0.75, 0.9, 1.0, 1.5):
        per_sample, counts = [], []
        for s in range(sequences):
            signals = e[:, s * executions : (s + 1) * executions].T * 2.0 * level
            flags = local_divergence_history(list(signals), None, 1.0)[3:]  # 0-2: never
            per_sample.append(np.mean([f.m2.mean() for f in flags]))
            counts.append([f.m2_count for f in flags])
        c = np.array(counts)
        print(
            f"| {level:.2f} | {np.mean(per_sample):.4f} | {np.mean(c > SHARE_LIMIT * T):.3f} | "
            f"{np.mean(np.any(c > SHARE_LIMIT * T, axis=1)):.2f} |"
        )


def main() -> None:
    """Parse the arguments and print the figures of every run file."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run files (.h5)")
    parser.add_argument("--iteration", type=int, default=30, help="the command replayed")
    parser.add_argument("--replays", type=int, default=20, help="0: none (with --null)")
    parser.add_argument(
        "--servo-exact", action="store_true", help="also replay with the servo fed the true state"
    )
    parser.add_argument("--random-clock", action="store_true", help="also: random noise clocks")
    parser.add_argument("--null", action="store_true", help="M2 on pure noise (module doc)")
    args = parser.parse_args()
    print(f"commit {commit()}; load {os.getloadavg()[0]:.2f}")
    if args.null:
        with h5py.File(args.runs[0], "r") as h5:  # the first run's filter, rate and T
            T = len(h5["executions"]["0"]["e_position"])
            name = str(h5.attrs["name"])
        loaded = load_experiment(ROOT / "configs" / "experiments" / f"{name}.toml")
        f = loaded.config.measurement.filter
        null_rates(f.cutoff_hz, f.order, 1.0 / prepare(loaded).scenario.ts, T)
    for run_file in args.runs if args.replays > 0 else []:
        print(f"\n# {run_file} (iteration {args.iteration}'s command)")
        describe("as configured", *replays(run_file, args.iteration, args.replays, False))
        if args.servo_exact:
            describe("servo exact", *replays(run_file, args.iteration, args.replays, True))
        if args.random_clock:
            describe(
                "random noise clock",
                *replays(run_file, args.iteration, args.replays, False, random_clock=True),
            )


if __name__ == "__main__":
    main()
