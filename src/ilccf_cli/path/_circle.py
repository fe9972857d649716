"""Circle geometry in the robot base frame (SPEC section 2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ilccf_cli.errors import InputError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Circle:
    """P(theta) = c + R cos(theta) n1 + R sin(theta) n2, in metres.

    Attributes
    ----------
    center : (3,) c, m.
    radius : R, m.
    normal : (3,) unit plane normal n.
    n1, n2 : (3,) orthonormal basis of the plane with n1 x n2 = n; theta = 0 lies along n1.
    """

    center: FloatArray
    radius: float
    normal: FloatArray
    n1: FloatArray
    n2: FloatArray

    @property
    def circumference(self) -> float:
        """2 pi R, m."""
        return 2.0 * np.pi * self.radius

    def point(self, theta: FloatArray) -> FloatArray:
        """Points (N, 3) at angles theta (N,)."""
        theta = np.asarray(theta, dtype=float)
        return (
            self.center
            + self.radius * np.cos(theta)[..., None] * self.n1
            + self.radius * np.sin(theta)[..., None] * self.n2
        )

    def tangent(self, theta: FloatArray) -> FloatArray:
        """Unit tangents (N, 3) in the direction of increasing theta."""
        theta = np.asarray(theta, dtype=float)
        return -np.sin(theta)[..., None] * self.n1 + np.cos(theta)[..., None] * self.n2

    def distance(self, P: FloatArray) -> FloatArray:
        """Distance (N,) from points P (N, 3) to the circle, m (the position contour error)."""
        d = np.asarray(P, dtype=float) - self.center
        axial = d @ self.normal
        radial = np.linalg.norm(d - axial[..., None] * self.normal, axis=-1)
        return np.sqrt(axial**2 + (radial - self.radius) ** 2)


def circle_from(center: FloatArray, radius: float, normal: FloatArray) -> Circle:
    """Build a circle; n1 is the base z-axis projected on the plane (the base x-axis if normal ∥ z).

    Raises InputError for a non-positive radius or a zero normal.
    """
    if not radius > 0.0:
        raise InputError(f"circle radius must be positive, found {radius!r}")
    n = np.asarray(normal, dtype=float)
    norm = float(np.linalg.norm(n))
    if not norm > 1e-12:
        raise InputError(f"circle normal must be a non-zero vector, found {list(n)}")
    n = n / norm
    n1 = None
    for axis in (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])):
        projected = axis - (axis @ n) * n
        if np.linalg.norm(projected) > 1e-6:
            n1 = projected / np.linalg.norm(projected)
            break
    assert n1 is not None  # the two axes cannot both be parallel to n
    n2 = np.cross(n, n1)
    return Circle(np.asarray(center, dtype=float), float(radius), n, n1, n2)
