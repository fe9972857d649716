"""The desired tool axis along a path: fixed, or interpolated between key axes (slerp).

Key axes a_i at fractions lambda_i of the path's arc length (lambda_0 = 0 < ... < lambda_n = 1).
Between two keys the axis turns on the great circle from a_i to a_(i+1),

    O_d(lambda) = (sin((1 - w) Omega) a_i + sin(w Omega) a_(i+1)) / sin(Omega),
    w = smoothstep((lambda - lambda_i) / (lambda_(i+1) - lambda_i)) = 3 x^2 - 2 x^3,

Omega the angle between the two keys. The smoothstep makes the axis start and stop turning at
each key with zero rate, so the joint path has no velocity step there (a plain slerp would turn
at a constant rate and step at each key, as a corner does). Only the axis is interpolated: the
rotation about it is the held joints' (the paper's q6).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ilccf_cli.errors import InputError

FloatArray = NDArray[np.float64]


def check_keys(at: FloatArray, axes: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Validated keys: fractions (n,) from 0 to 1, strictly increasing, and unit axes (n, 3).

    Raises InputError for fewer than two keys, fractions that do not run from 0 to 1 strictly
    increasing, a zero axis, or consecutive axes opposite to each other (no unique slerp).
    """
    at = np.asarray(at, dtype=float)
    axes = np.asarray(axes, dtype=float)
    if len(at) < 2:
        raise InputError(f"orientation keys: expected at least two keys, found {len(at)}")
    if at[0] != 0.0 or at[-1] != 1.0 or np.any(np.diff(at) <= 0.0):
        raise InputError(
            "orientation keys: expected 'at' to run from 0 to 1, strictly increasing, found "
            f"{[float(x) for x in at]}"
        )
    norms = np.linalg.norm(axes, axis=1)
    if np.any(norms < 1e-12):
        i = int(np.argmax(norms < 1e-12))
        raise InputError(f"orientation keys[{i}]: tool_axis must be a non-zero vector")
    axes = axes / norms[:, None]
    dots = np.einsum("ij,ij->i", axes[:-1], axes[1:])
    if np.any(dots < -1.0 + 1e-9):
        i = int(np.argmax(dots < -1.0 + 1e-9))
        raise InputError(
            f"orientation keys[{i}] and keys[{i + 1}]: opposite tool axes have no unique slerp; "
            "add a key between them"
        )
    return at, axes


def slerp_axes(fraction: FloatArray, at: FloatArray, axes: FloatArray) -> FloatArray:
    """Desired tool axes (N, 3) at fractions (N,) of the arc length, from checked keys.

    Fractions outside [0, 1] take the end keys' axes.
    """
    x = np.clip(np.asarray(fraction, dtype=float), 0.0, 1.0)
    i = np.clip(np.searchsorted(at, x, side="right") - 1, 0, len(at) - 2)
    u = (x - at[i]) / (at[i + 1] - at[i])
    w = u * u * (3.0 - 2.0 * u)
    a, b = axes[i], axes[i + 1]
    omega = np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0))
    small = omega < 1e-9
    sin_omega = np.where(small, 1.0, np.sin(omega))
    ca = np.where(small, 1.0 - w, np.sin((1.0 - w) * omega) / sin_omega)
    cb = np.where(small, w, np.sin(w * omega) / sin_omega)
    out = ca[:, None] * a + cb[:, None] * b
    return out / np.linalg.norm(out, axis=1, keepdims=True)
