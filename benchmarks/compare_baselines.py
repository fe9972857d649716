"""Compare learning designs on run files (issue 17): the README's table and figure.

Usage::

    python benchmarks/compare_baselines.py --figure docs/baselines.png LABEL=RUN.h5 ...

Prints, per run, a Markdown row (and a second table of the RMS tangential error per iteration):
RMS position contour error at iterations 0, 1, 2, 3, 5, 10, 20
and 30, the best (iteration), the first iteration at or below 2× the measurement floor, the RMS
tangential error (measured / true) at the best and at the last iteration, whether every
execution was admissible, and the mean time per between-execution update. Labels whose name
starts with "Case 1" or "Case 5" go to the left or right panel of the figure (RMS contour and
tangential error per iteration, log scale). Not a test: a reading of stored runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import h5py
import numpy as np

SHOWN = (0, 1, 2, 3, 5, 10, 20, 30)


def read(file: Path) -> dict[str, np.ndarray | float | bool | str]:
    """Per-execution metrics of a run file."""
    with h5py.File(file, "r") as h5:
        groups = [h5["executions"][str(j)].attrs for j in sorted(map(int, h5["executions"]))]
        out = {
            "rms": np.array([g["rms_position_mm"] for g in groups]),
            "true": np.array([g["rms_position_mm_true"] for g in groups]),
            "tan": np.array([g.get("rms_tangential_mm", np.nan) for g in groups]),
            "tan_true": np.array([g.get("rms_tangential_mm_true", np.nan) for g in groups]),
            "update": np.array([g.get("update_time_s", np.nan) for g in groups]),
            "admissible": all(bool(g.get("admissible", True)) for g in groups),
            "floor": float(h5.attrs.get("measurement_floor_mm", np.nan)),
            "status": str(h5.attrs.get("status", "")),
        }
    return out


def row(label: str, r: dict) -> str:
    rms = r["rms"]
    cells = [f"{rms[j]:.4g}" if j < len(rms) else "–" for j in SHOWN]
    best = int(np.argmin(rms[1:])) + 1
    reach = np.nonzero(rms[1:] <= 2.0 * r["floor"])[0]
    first = str(int(reach[0]) + 1) if reach.size else "never"
    last = len(rms) - 1
    update = np.nanmedian(r["update"]) if np.any(np.isfinite(r["update"])) else None
    tan = f"{r['tan'][best]:.3g} / {r['tan_true'][best]:.3g}"
    tan_last = f"{r['tan'][last]:.3g} / {r['tan_true'][last]:.3g}"
    status = "" if r["status"] == "complete" else f" ({r['status']} at {last})"
    return (
        f"| {label}{status} | "
        + " | ".join(cells)
        + f" | {rms[best]:.4g} ({best}) | {first} | {tan} | {tan_last} | "
        + ("yes" if r["admissible"] else "**no**")
        + " | "
        + ("online" if update is None else f"{1e3 * update:.0f} ms")
        + " |"
    )


def figure(out: Path, runs: dict[str, dict]) -> None:
    """Two panels per case: RMS contour and tangential error per iteration."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    fig, axes = plt.subplots(2, 2, figsize=(9.0, 6.2), sharex=True, dpi=90)
    for col, case in enumerate(("Case 1", "Case 5")):
        chosen = {k: v for k, v in runs.items() if k.startswith(case)}
        for i, (label, r) in enumerate(chosen.items()):
            name = label[len(case) :].strip(" :")
            style = dict(color=f"C{i}", lw=1.3, marker=".", ms=3)
            axes[0, col].semilogy(r["rms"], label=name, **style)
            axes[1, col].semilogy(r["tan"], **style)
            axes[1, col].semilogy(r["tan_true"], color=f"C{i}", lw=0.8, ls=":")
        floor = next(iter(chosen.values()))["floor"]
        axes[0, col].axhline(2 * floor, color="k", ls="--", lw=0.8, label="2× floor")
        axes[0, col].set_title(f"{case}: RMS position contour error, mm", fontsize=9)
        axes[1, col].set_title(f"{case}: RMS tangential error, mm (dotted: true)", fontsize=9)
        axes[1, col].set_xlabel("iteration (0 = baseline)")
        axes[0, col].set_ylim(5e-3, 10)
        axes[1, col].set_ylim(1e-3, 10)
        for ax in axes[:, col]:
            ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    Image.open(out).convert("RGB").quantize(colors=64).save(out, optimize=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="LABEL=RUN.h5")
    parser.add_argument("--figure", type=Path, default=None)
    args = parser.parse_args()
    runs = {}
    for item in args.runs:
        label, file = item.split("=", 1)
        runs[label] = read(Path(file))
    print(
        "| design | "
        + " | ".join(str(j) for j in SHOWN)
        + " | best (it.) | ≤ 2× floor at | tangential at best, measured / true "
        "| tangential at last | admissible | per update |"
    )
    print("|---" * (len(SHOWN) + 7) + "|")
    for label, r in runs.items():
        print(row(label, r))
    print()
    print(
        "| design, RMS tangential mm, measured (true) | " + " | ".join(str(j) for j in SHOWN) + " |"
    )
    print("|---" * (len(SHOWN) + 1) + "|")
    for label, r in runs.items():
        cells = [
            f"{r['tan'][j]:.3g} ({r['tan_true'][j]:.3g})" if j < len(r["tan"]) else "–"
            for j in SHOWN
        ]
        print(f"| {label} | " + " | ".join(cells) + " |")
    if args.figure is not None:
        figure(args.figure, runs)


if __name__ == "__main__":
    main()
