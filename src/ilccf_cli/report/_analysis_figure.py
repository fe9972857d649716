"""The classic ILC convergence plot of ``ilccf analyze``: the factor against frequency per joint.

matplotlib is imported inside the drawing function only (see :mod:`ilccf_cli.report._figures`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ilccf_cli.report._figures import _figure, _save

FloatArray = NDArray[np.float64]


def analysis_figure(
    out: Path,
    title: str,
    f_hz: FloatArray,
    factors: Mapping[str, Mapping[str, FloatArray]],
    bands_hz: Sequence[tuple[float, float]],
    spectrum_hz: FloatArray,
    amplitudes_rad: Mapping[str, FloatArray],
    error_band_hz: float,
) -> Path:
    """Draw the factor of every joint against frequency and the path error's spectrum beneath.

    Parameters
    ----------
    out : Path
        PNG file to write.
    title : str
        Figure title.
    f_hz : ndarray, shape (F,)
        Frequency grid, Hz, 0 … Nyquist.
    factors : mapping
        Per joint name, ``{"rho_min": (F,), "rho_mean": (F,), "rho_max": (F,)}``: the factor.
        The mean-ρ curve is drawn, the range between the others shaded.
    bands_hz : sequence of (start, end)
        Bands where a factor exceeds 1 (shaded red in both panels).
    spectrum_hz : ndarray, shape (S,)
        Frequencies of the spectra, Hz.
    amplitudes_rad : mapping
        Per joint name, the amplitude spectrum (S,) of the baseline's joint-space contour error.
    error_band_hz : float
        Upper end of the band holding 99 % of the error's energy (a vertical line).

    Returns
    -------
    Path
        ``out``.
    """
    fig = _figure(9.0, 7.0)
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(1.6, 1.0))
    keep = f_hz > 0
    low = float(max(f_hz[keep][0], 0.1))
    colours = [f"C{i}" for i in range(len(factors))]
    for colour, (name, curves) in zip(colours, factors.items(), strict=True):
        top.plot(f_hz[keep], curves["rho_mean"][keep], lw=1.2, color=colour, label=name)
        if not np.array_equal(curves["rho_min"], curves["rho_max"]):
            lo = np.minimum(curves["rho_min"], curves["rho_max"])[keep]
            hi = np.maximum(curves["rho_min"], curves["rho_max"])[keep]
            top.fill_between(f_hz[keep], lo, hi, color=colour, alpha=0.12, lw=0)
    top.axhline(1.0, color="black", lw=1.0, ls="--", label="factor 1")
    for i, (a, b) in enumerate(_merged(bands_hz)):
        for ax in (top, bottom):
            ax.axvspan(
                max(a, low),
                b,
                color="tab:red",
                alpha=0.10,
                lw=0,
                label="factor > 1" if (i == 0 and ax is top) else None,
            )
    top.set_xscale("log")
    top.set_yscale("log")
    top.set_xlim(low, float(f_hz[-1]))
    top.set_ylabel("error factor per iteration |Q(1 − (1−ρ) F P/P̂)|")
    top.grid(True, which="both", alpha=0.3)
    top.legend(fontsize="small", ncols=4, loc="best")

    s_keep = spectrum_hz > 0
    for colour, (name, amplitude) in zip(colours, amplitudes_rad.items(), strict=True):
        positive = s_keep & (amplitude > 0)
        if np.any(positive):
            bottom.plot(
                spectrum_hz[positive], amplitude[positive], lw=0.8, color=colour, label=name
            )
    bottom.axvline(
        error_band_hz,
        color="black",
        lw=0.9,
        ls=":",
        label=f"99 % of the energy below {error_band_hz:.1f} Hz",
    )
    bottom.set_yscale("log")
    bottom.set_xlabel("frequency (Hz)")
    bottom.set_ylabel("baseline error amplitude (rad)")
    bottom.grid(True, which="both", alpha=0.3)
    bottom.legend(fontsize="small", loc="lower left")
    fig.suptitle(title)
    return _save(fig, out)


def _merged(bands: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """Union of intervals, sorted."""
    out: list[tuple[float, float]] = []
    for a, b in sorted(bands):
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def spectrum_figure(
    out: Path,
    title: str,
    eigenvalues: Mapping[str, FloatArray],
    f_hz: FloatArray | None,
    factors: Mapping[str, FloatArray],
) -> Path:
    """Draw the sorted eigenvalues of a norm-optimal iteration matrix per block (issue 17).

    Parameters
    ----------
    out : Path
        PNG file to write.
    title : str
        Figure title.
    eigenvalues : mapping
        Per block (joint, or "contour"), the eigenvalues of the model's iteration matrix.
    f_hz : ndarray or None
        Frequency grid of ``factors`` (joint output), Hz.
    factors : mapping
        Per joint, the factor against frequency through the true loop (may be empty).

    Returns
    -------
    Path
        ``out``.
    """
    panels = 2 if f_hz is not None and factors else 1
    fig = _figure(9.0, 3.6 * panels)
    axes = np.atleast_1d(fig.subplots(panels, 1))
    for i, (name, eig) in enumerate(eigenvalues.items()):
        axes[0].plot(np.arange(len(eig)) / max(len(eig) - 1, 1), eig, color=f"C{i}", label=name)
    axes[0].set_yscale("log")
    axes[0].set_xlabel("eigenvalue rank / count")
    axes[0].set_ylabel("eigenvalue (model)")
    axes[0].legend(fontsize=7, ncol=3)
    axes[0].grid(True, which="both", alpha=0.3)
    if panels == 2 and f_hz is not None:
        keep = f_hz > 0
        for i, (name, curve) in enumerate(factors.items()):
            axes[1].plot(f_hz[keep], curve[keep], color=f"C{i}", label=name, lw=1.0)
        axes[1].axhline(1.0, color="black", ls="--", lw=1.0)
        axes[1].set_xscale("log")
        axes[1].set_yscale("log")
        axes[1].set_xlabel("frequency, Hz")
        axes[1].set_ylabel("factor, true loop")
        axes[1].grid(True, which="both", alpha=0.3)
    fig.suptitle(title, fontsize=9)
    return _save(fig, out)
