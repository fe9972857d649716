"""Throughput of studies: each ratio of the throughput targets, measured side by side in one run.

1. ``configs/sweeps/case1_rho.toml`` on one worker (the whole ``ilccf sweep -w 1`` command)
   against a bare Python RK4 loop over pinocchio for the same ticks (9 points x 7 executions x
   1792 ticks; per tick 4 ``aba`` + 1 ``rnea``, PD on computed torque), alternated. Goal <= 2.0x.
   Beside it the same sweep with ``ILCCF_NO_BATCH=1`` (every point alone, as before batching).
2. ``configs/sweeps/case5_per_link_mc.toml``: points per minute of one worker, this checkout
   against the code of ``--old`` (default 851a5cc, checked out into a temporary worktree),
   alternated, on the first ``--draws`` draws of the sweep (the same points: the benchmark checks
   that their seeds are the first ones of the 64 draws). Goal >= 1.5x.
3. A cold ``ilccf learn configs/experiments/case1_fixed_rho025.toml`` (a new process, path cache
   warm) in multiples of real time (robot time 12.544 s), and against the old code. Goal >= 12x.

The machine this project is measured on is shared: wall-clock figures swing with the load, so
every figure is a median over alternated runs, each ratio is taken between runs made next to
each other, the CPU seconds (user + sys of the command and its children) are printed beside the
wall seconds, and the load average is printed before and after each section.

    python benchmarks/bench_throughput.py [--repeats 3] [--draws 4] [--old 851a5cc]
        [--old-tree PATH] [--only 1 2 3]
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
CASE1 = CONFIGS / "experiments/case1_fixed_rho025.toml"
CASE1_RHO = CONFIGS / "sweeps/case1_rho.toml"
CASE5_MC = CONFIGS / "sweeps/case5_per_link_mc.toml"
ROBOT_TIME_S = 7 * 1.792
#: Ticks of case1_rho: 9 points, 7 executions each, 1792 samples of one servo tick each.
SWEEP_TICKS = 9 * 7 * 1792


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def timed(cmd: list[str], env: dict[str, str], cwd: Path = ROOT) -> tuple[float, float, str]:
    """Wall and CPU seconds (user + sys of the command and its children) and its output."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    done = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stdout}{done.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, done.stdout + done.stderr


def environment(src: Path, cache: Path) -> dict[str, str]:
    """The environment of a command on the code in ``src``, with the path cache in ``cache``."""
    env = dict(os.environ, PYTHONPATH=str(src), ILCCF_CACHE_DIR=str(cache), COLUMNS="200")
    env.pop("ILCCF_NO_CACHE", None)
    return env


def ilccf(*args: str) -> list[str]:
    return [sys.executable, "-c", "from ilccf_cli._entry import main; main()", *args]


def bare_loop(ticks: int) -> tuple[float, float]:
    """Wall and CPU seconds of a bare RK4 loop over pinocchio for ``ticks`` servo ticks.

    Per tick: u = Kp (r - q) - Kd v, tau = RNEA(q, v, u) on the nominal model, then one RK4 step
    of the true model (4 ABA) at 1 kHz, the state as numpy arrays: the least Python a simulation
    of the same robot needs, without measurement, learning, contour error or storage.
    """
    import numpy as np
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(CONFIGS / "robots/ra610.urdf"))
    nominal = model.copy()
    data_t, data_n = model.createData(), nominal.createData()
    kp = np.array([185.0, 210.0, 160.0, 420.0, 14500.0, 290000.0])
    kd = np.array([1.0, 2.0, 1.5, 0.7, 55.0, 250.0])
    h = 1e-3
    q0 = np.array([0.0, 0.3, 0.2, 0.0, 0.5, 0.0])
    r = q0 + 0.01 * np.sin(np.linspace(0.0, 2 * np.pi, 1792))[:, None]
    aba, rnea = pin.aba, pin.rnea
    t, c = time.perf_counter(), time.process_time()
    done = 0
    while done < ticks:
        q, v = q0.copy(), np.zeros(6)
        for k in range(min(1792, ticks - done)):
            u = kp * (r[k] - q) - kd * v
            tau = rnea(nominal, data_n, q, v, u)
            a1 = aba(model, data_t, q, v, tau)
            q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
            a2 = aba(model, data_t, q2, v2, tau)
            q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
            a3 = aba(model, data_t, q3, v3, tau)
            q4, v4 = q + h * v3, v + h * a3
            a4 = aba(model, data_t, q4, v4, tau)
            q = q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        done += min(1792, ticks - done)
    return time.perf_counter() - t, time.process_time() - c


#: A checkout of the old code to use instead of a temporary worktree (``--old-tree``).
OLD_TREE: Path | None = None


@contextmanager
def old_checkout(commit: str) -> Iterator[Path]:
    """A temporary git worktree of ``commit`` (its ``src``), removed afterwards."""
    if OLD_TREE is not None:
        yield OLD_TREE
        return
    folder = Path(tempfile.mkdtemp(prefix="ilccf-old-"))
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(folder), commit],
        check=True,
        capture_output=True,
    )
    try:
        yield folder
    finally:
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(folder)],
            check=False,
            capture_output=True,
        )


def median_ratio(a: list[float], b: list[float]) -> float:
    """Median of the ratios a_i / b_i of runs made next to each other."""
    return statistics.median(x / y for x, y in zip(a, b, strict=True))


def section_sweep(repeats: int, cache: Path) -> None:
    print(f"1. {CASE1_RHO.relative_to(ROOT)} on 1 worker against a bare RK4 loop ({load()})")
    env = environment(ROOT / "src", cache)
    alone_env = dict(env, ILCCF_NO_BATCH="1")
    sweep_wall, sweep_cpu, loop_wall, loop_cpu = [], [], [], []
    alone_wall, alone_cpu = [], []
    with tempfile.TemporaryDirectory() as tmp:
        timed(ilccf("validate", str(CASE1)), env)  # fills the path cache
        for i in range(repeats):
            out = Path(tmp) / f"s{i}"
            wall, cpu, _ = timed(ilccf("sweep", str(CASE1_RHO), "-w", "1", "-d", str(out)), env)
            sweep_wall.append(wall)
            sweep_cpu.append(cpu)
            wall, cpu = bare_loop(SWEEP_TICKS)
            loop_wall.append(wall)
            loop_cpu.append(cpu)
            out = Path(tmp) / f"a{i}"
            command = ilccf("sweep", str(CASE1_RHO), "-w", "1", "-d", str(out))
            wall, cpu, _ = timed(command, alone_env)
            alone_wall.append(wall)
            alone_cpu.append(cpu)
    print(
        f"  sweep (whole command)   wall {statistics.median(sweep_wall):7.2f} s   "
        f"CPU {statistics.median(sweep_cpu):7.2f} s"
    )
    print(
        f"  sweep, every point alone (ILCCF_NO_BATCH=1) wall {statistics.median(alone_wall):7.2f} s"
        f"   CPU {statistics.median(alone_cpu):7.2f} s"
    )
    print(
        f"  bare loop ({SWEEP_TICKS} ticks) wall {statistics.median(loop_wall):7.2f} s   "
        f"CPU {statistics.median(loop_cpu):7.2f} s"
    )
    print(
        f"  ratio sweep / bare loop: wall {median_ratio(sweep_wall, loop_wall):.2f}x, "
        f"CPU {median_ratio(sweep_cpu, loop_cpu):.2f}x   (goal <= 2.0x; {load()})"
    )
    print(
        f"  ratio alone / batched: wall {median_ratio(alone_wall, sweep_wall):.2f}x, "
        f"CPU {median_ratio(alone_cpu, sweep_cpu):.2f}x"
    )


def subset_sweep(folder: Path, draws: int) -> Path:
    """``case5_per_link_mc`` with its first ``draws`` draws (checked to be the same points)."""
    sys.path.insert(0, str(ROOT / "src"))
    from ilccf_cli.sweep import load_sweep

    text = CASE5_MC.read_text().replace("draws = 64", f"draws = {draws}")
    text = text.replace('"../experiments/', f'"{CONFIGS}/experiments/')
    file = folder / "case5_subset.toml"
    file.write_text(text)
    full = [p.overrides for p in load_sweep(CASE5_MC).points[:draws]]
    part = [p.overrides for p in load_sweep(file).points]
    if full != part:
        raise SystemExit("the subset's points are not the first draws of case5_per_link_mc")
    return file


_RATE = re.compile(r"ran (\d+) in ([0-9.]+) s")


def section_mc(repeats: int, draws: int, old: str, cache: Path) -> None:
    print(
        f"2. {CASE5_MC.relative_to(ROOT)}, first {draws} draws on 1 worker: this checkout "
        f"against {old} ({load()})"
    )
    with tempfile.TemporaryDirectory() as tmp, old_checkout(old) as old_root:
        file = subset_sweep(Path(tmp), draws)
        envs = {
            "new": environment(ROOT / "src", cache),
            "old": environment(old_root / "src", cache),
        }
        walls: dict[str, list[float]] = {"new": [], "old": []}
        cpus: dict[str, list[float]] = {"new": [], "old": []}
        rates: dict[str, list[float]] = {"new": [], "old": []}
        for i in range(repeats + 1):  # the first round warms the path cache of each code
            for side in ("old", "new"):
                out = Path(tmp) / f"{side}{i}"
                wall, cpu, text = timed(
                    ilccf("sweep", str(file), "-w", "1", "-d", str(out)), envs[side]
                )
                match = _RATE.search(" ".join(text.split()))
                if i == 0:
                    continue
                walls[side].append(wall)
                cpus[side].append(cpu)
                if match:
                    rates[side].append(60.0 * int(match[1]) / float(match[2]))
    for side in ("old", "new"):
        print(
            f"  {side}: {60.0 * draws / statistics.median(walls[side]):6.2f} points/minute "
            f"(whole command, wall {statistics.median(walls[side]):.1f} s, CPU "
            f"{statistics.median(cpus[side]):.1f} s); "
            f"{statistics.median(rates[side]) if rates[side] else float('nan'):.2f} "
            "points/minute as the sweep reports it"
        )
    print(
        "  ratio new / old points per minute: wall "
        f"{median_ratio(walls['old'], walls['new']):.2f}x, "
        f"CPU {median_ratio(cpus['old'], cpus['new']):.2f}x   (goal >= 1.5x; {load()})"
    )


def section_cold(repeats: int, old: str, cache: Path) -> None:
    print(f"3. cold ilccf learn {CASE1.relative_to(ROOT)} (path cache warm; {load()})")
    with tempfile.TemporaryDirectory() as tmp, old_checkout(old) as old_root:
        envs = {
            "new": environment(ROOT / "src", cache),
            "old": environment(old_root / "src", cache),
        }
        walls: dict[str, list[float]] = {"new": [], "old": []}
        cpus: dict[str, list[float]] = {"new": [], "old": []}
        for i in range(repeats + 1):
            for side in ("old", "new"):
                out = str(Path(tmp) / f"{side}.h5")
                wall, cpu, _ = timed(ilccf("learn", str(CASE1), "-o", out, "--force"), envs[side])
                if i:
                    walls[side].append(wall)
                    cpus[side].append(cpu)
    for side in ("old", "new"):
        wall, cpu = statistics.median(walls[side]), statistics.median(cpus[side])
        print(
            f"  {side}: wall {wall:.2f} s = {ROBOT_TIME_S / wall:.1f}x real time; CPU "
            f"{cpu:.2f} s = {ROBOT_TIME_S / cpu:.1f}x"
        )
    print(
        f"  ratio old / new: wall {median_ratio(walls['old'], walls['new']):.2f}x, CPU "
        f"{median_ratio(cpus['old'], cpus['new']):.2f}x   (goal: new >= 12x real time; {load()})"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--draws", type=int, default=4)
    parser.add_argument("--old", default="851a5cc")
    parser.add_argument("--only", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument(
        "--old-tree", type=Path, help="an existing checkout of the old code (instead of --old)"
    )
    args = parser.parse_args()
    global OLD_TREE
    OLD_TREE = args.old_tree
    commit = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    print(f"commit {commit}; {os.cpu_count()} CPU(s); {load()}")
    with tempfile.TemporaryDirectory() as cache_dir:
        cache = Path(cache_dir)
        if 1 in args.only:
            section_sweep(args.repeats, cache)
        if 2 in args.only:
            section_mc(args.repeats, args.draws, args.old, cache)
        if 3 in args.only:
            section_cold(args.repeats, args.old, cache)
    print(f"done; {load()}")


if __name__ == "__main__":
    main()
