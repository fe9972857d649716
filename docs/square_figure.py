"""Draw docs/square_r5_case1.png from a run of experiments/square_r5_case1_fixed_rho025.toml.

    ilccf learn configs/experiments/square_r5_case1_fixed_rho025.toml -o runs/square.h5
    python docs/square_figure.py runs/square.h5 docs/square_r5_case1.png

Left: the square from above, desired path and the baseline tool path (deviation magnified 2x),
coloured by the position contour error. Middle: the error along the arc length for every
execution (log scale), the four corner arcs shaded. Right: RMS per execution, on the corner arcs
and on the lines.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib
import numpy as np

from ilccf_cli.report import load_run
from ilccf_cli.report._read import robot_from_run, tool_positions

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

CENTRE = np.array([14.14214, 1278.14214]) * 1e-3


def main(run_file: str, out: str) -> None:
    """Write the figure of the run file ``run_file`` to the PNG ``out``."""
    run = load_run(Path(run_file))
    robot = robot_from_run(run)
    Pd = run.P_desired[1:]
    s = 1e3 * np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(Pd, axis=0), axis=1))])
    d = np.abs(Pd[:, :2] - CENTRE)
    arc = (d[:, 0] > 0.020) & (d[:, 1] > 0.020)
    e = [x.e_position_mm for x in run.executions]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), gridspec_kw={"width_ratios": [1, 1.6, 1]})
    ax = axes[0]
    P0 = tool_positions(robot, run.executions[0].y[1:])
    from ilccf_cli.report._figures import nearest_on_polyline

    near = nearest_on_polyline(P0, Pd)
    shown = 1e3 * (near + 2.0 * (P0 - near))
    ax.plot(1e3 * Pd[:, 0], 1e3 * Pd[:, 1], "k--", lw=1, label="desired")
    points = ax.scatter(shown[:, 0], shown[:, 1], c=e[0], s=3, cmap="viridis")
    fig.colorbar(points, ax=ax, label="baseline position contour error (mm)")
    ax.plot(1e3 * Pd[0, 0], 1e3 * Pd[0, 1], "ko", ms=5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title("baseline, deviation ×2 (from above)")
    ax = axes[1]
    for j, ej in enumerate(e):
        label = "baseline" if j == 0 else f"iteration {j}"
        ax.semilogy(s, ej, lw=0.8, label=label)
    edges = np.flatnonzero(np.diff(arc.astype(int)))
    for a, b in zip(edges[::2], edges[1::2], strict=False):
        ax.axvspan(s[a], s[b], color="0.85", zorder=0)
    ax.set_xlabel("arc length along the path (mm); grey: corner arcs (5 mm)")
    ax.set_ylabel("position contour error (mm)")
    ax.set_ylim(1e-4, 30)
    ax.legend(fontsize="small", ncol=2)
    ax.set_title("error along the path, Case 1 design (ρ = 0.25)")
    ax = axes[2]
    k = np.arange(len(e))
    ax.semilogy(k, [np.sqrt(np.mean(x**2)) for x in e], "ko-", label="whole path")
    ax.semilogy(k, [np.sqrt(np.mean(x[arc] ** 2)) for x in e], "s-", label="corner arcs")
    ax.semilogy(k, [np.sqrt(np.mean(x[~arc] ** 2)) for x in e], "^-", label="lines")
    ax.set_xlabel("execution (0 = baseline)")
    ax.set_ylabel("RMS position contour error (mm)")
    ax.legend(fontsize="small")
    ax.set_title("RMS per execution")
    fig.suptitle("Rounded square (50 mm sides, 5 mm blends) on the RA610 at 50 mm/s")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main(*sys.argv[1:3])
