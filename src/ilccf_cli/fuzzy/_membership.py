"""Uniform triangular membership functions of the fuzzy regulators (Section 4.3, Figures 6-7).

Every input has five triangles labelled VS, S, M, L, VL with peaks at 0, 1/4, 1/2, 3/4 and 1 of
its universe ``[0, u_max]`` and feet one spacing ``u_max / 4`` either side, so that at most two
sets are active at any input and the active memberships sum to one. The output ``rho`` has the
same five labels with peaks ``rho_min + j (rho_max - rho_min) / 4``, j = 0..4, and feet one
spacing either side (the outer sets reach beyond ``[rho_min, rho_max]``; inference only uses the
range itself).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ilccf_cli.errors import InputError

LABELS: tuple[str, ...] = ("VS", "S", "M", "L", "VL")
"""The five linguistic labels, index 0 (very small) to 4 (very large)."""

N_LABELS = len(LABELS)


def input_memberships(x: ArrayLike, u_max: float) -> NDArray[np.float64]:
    """Memberships of the five input sets at ``|x|`` clipped to the universe ``[0, u_max]``.

    Parameters
    ----------
    x : array_like, shape (N,)
        Input values in the unit of the universe; their sign is ignored.
    u_max : float
        Upper end of the universe, > 0 (same unit as ``x``).

    Returns
    -------
    mu : ndarray, shape (N, 5)
        ``mu[n, j]`` is the membership of ``|x[n]|`` in label ``LABELS[j]``. Each row has at most
        two non-zero entries and sums to 1.
    """
    t = np.clip(np.abs(np.asarray(x, dtype=float)) / u_max, 0.0, 1.0) * (N_LABELS - 1)
    return np.maximum(0.0, 1.0 - np.abs(t[..., None] - np.arange(N_LABELS)))


def active_sets(x: float, u_max: float) -> tuple[int, float]:
    """Scalar fast path: the two active input sets at ``|x|`` clipped to ``[0, u_max]``.

    Parameters
    ----------
    x : float
        Input value; its sign is ignored.
    u_max : float
        Upper end of the universe, > 0.

    Returns
    -------
    i : int
        Index of the lower active label, 0..3. Label ``i`` has membership ``1 - f``.
    f : float
        Membership of label ``i + 1``, in [0, 1].

    Raises
    ------
    InputError
        If ``x`` or ``u_max`` is NaN.
    """
    t = abs(x) / u_max * 4.0
    if t < 4.0:
        i = int(t)
        return i, t - i
    if t >= 4.0:
        return 3, 1.0
    raise InputError(f"membership of NaN (x = {x!r}, u_max = {u_max!r})")


def output_peaks(rho_min: float, rho_max: float) -> NDArray[np.float64]:
    """Peaks of the five output sets, shape (5,): ``rho_min + j (rho_max - rho_min) / 4``."""
    return rho_min + (rho_max - rho_min) * np.arange(N_LABELS) / (N_LABELS - 1)


def output_memberships(rho: ArrayLike, rho_min: float, rho_max: float) -> NDArray[np.float64]:
    """Memberships of the five output sets at ``rho`` (not clipped).

    Parameters
    ----------
    rho : array_like, shape (M,)
        Values of the convergence parameter.
    rho_min, rho_max : float
        Output range, ``0 < rho_min < rho_max < 1``.

    Returns
    -------
    mu : ndarray, shape (M, 5)
        ``mu[m, j]`` is the membership of ``rho[m]`` in label ``LABELS[j]``; the outer sets are
        full triangles that extend one spacing beyond the range.
    """
    h = (rho_max - rho_min) / (N_LABELS - 1)
    r = np.asarray(rho, dtype=float)
    return np.maximum(0.0, 1.0 - np.abs((r[..., None] - output_peaks(rho_min, rho_max)) / h))
