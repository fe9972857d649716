"""Paths made of segments: lines, arcs, circles, blended polylines and splines, by arc length.

A path is a chain of pieces, each parametrised by its own arc length s in [0, length]:

- ``Line``: P(s) = a + s t, t = (b - a) / |b - a|.
- ``Arc``: P(s) = c + R (cos(s/R) u + sin(s/R) w), u the unit vector from c to the start, w = n x u
  (n the axis the arc turns counter-clockwise about), sweep angle = length / R.
- ``Spline``: a cubic B-spline through points (scipy ``make_interp_spline``, chord-length
  parameter, periodic when the last point is the first), re-parametrised by arc length from a
  fine table (50 evaluations per span, trapezoidal), so P(s) lies exactly on the spline and only
  the timing carries the table's error.

A blended polyline becomes lines and arcs: at an inner vertex V with incoming unit direction d1 and
outgoing d2, turning by the angle phi = acos(d1 . d2), the arc of radius r is tangent to both lines
at V - r tan(phi/2) d1 and V + r tan(phi/2) d2; each line loses r tan(phi/2) at each blended end,
and a blend that needs more than the line has is an error (the blend radius is too large).

Pieces must join: each starts within 1e-3 mm of where the previous one ends, and its tangent
there turns by less than 1e-3 rad (a corner at speed would ask for infinite acceleration; blend it).

The local frame (t, n, b) along the path answers the contour error of any curve (see
``_contour.py``): for a planar path b is the plane's normal, constant, and n = b x t, so the frame
runs on unchanged through straight segments, where the Frenet normal is undefined. A path that is
not planar gets a rotation-minimising frame (double reflection, Wang et al., ACM TOG 27(1), 2008),
also continuous through straight parts.

Foot points. The local error is taken at the foot point of the measured tool point P: the point
C(s*) of the path nearest to P, searched within ``window`` metres of arc length around the
sample's desired arc length s(k) (so that a figure-eight's other branch, which passes the same
point half a path later, is never taken): the nearest of the path's points every 10 um, then
Gauss-Newton on the curve (see :meth:`FrameTable.foot`). Taken at the time-scheduled point P_d(k)
instead, n(k) . (P - P_d(k)) would mix the tangential lag into the normal component wherever the
frame turns, and where the curvature steps (a line meeting an arc) the learning would see a kink
of size kappa v (t . (P - P_d)) per sample in eps_n: on the rounded square that made one-sample
command spikes of 1.2 rad. At the foot point, t . (P - C(s*)) = 0 and the gradient of
n(s*) . (P - C(s*)) with respect to P is exactly n(s*) (the terms from ds*/dP multiply
t . (P - C(s*)) = 0), so J = n(s*)^T Jv, b(s*)^T Jv. The tangential component of a curve is the
arc-length lag s* - s(k) (gradient t(s*) on the curve): with the tangent of the scheduled point
instead, a tool lagging behind a corner would have t(k) along n(s*), and H would lose rank there.

The foot point is well defined while the error is small against the radius of curvature. Where
P is nearly as far from two parts of the path (near the centre of a tight arc) the foot jumps
between them and the frame with it: keep the baseline error well below the radius of curvature
(the shipped contours run at 50 mm/s for that).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ilccf_cli.errors import InputError

FloatArray = NDArray[np.float64]

JOIN_TOLERANCE_M = 1e-6
KINK_TOLERANCE_RAD = 1e-3


class Piece(Protocol):
    """One smooth piece of a path, parametrised by arc length."""

    @property
    def length(self) -> float:
        """Arc length of the piece, m."""
        ...

    def point(self, s: FloatArray) -> FloatArray:
        """Points (N, 3), m, at arc lengths s (N,) from the piece's start."""
        ...

    def tangent(self, s: FloatArray) -> FloatArray:
        """Unit tangents (N, 3) at arc lengths s (N,)."""
        ...


@dataclass(frozen=True)
class Line:
    """P(s) = start + s t over [0, length]."""

    start: FloatArray
    t: FloatArray
    length: float

    def point(self, s: FloatArray) -> FloatArray:
        """Points (N, 3) at s (N,)."""
        return self.start + np.asarray(s, dtype=float)[:, None] * self.t

    def tangent(self, s: FloatArray) -> FloatArray:
        """The constant direction t, (N, 3)."""
        return np.broadcast_to(self.t, (len(s), 3)).copy()


@dataclass(frozen=True)
class Arc:
    """P(s) = center + radius (cos(s/R) u + sin(s/R) w) over [0, length]."""

    center: FloatArray
    radius: float
    u: FloatArray
    w: FloatArray
    length: float

    def point(self, s: FloatArray) -> FloatArray:
        """Points (N, 3) at s (N,)."""
        phi = np.asarray(s, dtype=float) / self.radius
        return self.center + self.radius * (
            np.cos(phi)[:, None] * self.u + np.sin(phi)[:, None] * self.w
        )

    def tangent(self, s: FloatArray) -> FloatArray:
        """Unit tangents (N, 3) at s (N,)."""
        phi = np.asarray(s, dtype=float) / self.radius
        return -np.sin(phi)[:, None] * self.u + np.cos(phi)[:, None] * self.w


@dataclass(frozen=True)
class Spline:
    """A cubic B-spline through points, by arc length from a table (s_table, u_table)."""

    spline: object  # scipy.interpolate.BSpline, evaluated at the parameter u
    s_table: FloatArray
    u_table: FloatArray
    length: float

    def _u(self, s: FloatArray) -> FloatArray:
        return np.interp(np.asarray(s, dtype=float), self.s_table, self.u_table)

    def point(self, s: FloatArray) -> FloatArray:
        """Points (N, 3) at s (N,)."""
        return np.asarray(self.spline(self._u(s)))  # type: ignore[operator]

    def tangent(self, s: FloatArray) -> FloatArray:
        """Unit tangents (N, 3) at s (N,)."""
        d = np.asarray(self.spline.derivative()(self._u(s)))  # type: ignore[attr-defined]
        return d / np.linalg.norm(d, axis=1, keepdims=True)


def _unit(v: FloatArray, what: str) -> FloatArray:
    norm = float(np.linalg.norm(v))
    if not norm > 1e-12:
        raise InputError(f"{what} must be a non-zero vector, found {list(np.round(v, 12))}")
    return np.asarray(v, dtype=float) / norm


def line(start: FloatArray, end: FloatArray, where: str = "line") -> Line:
    """A line from start to end (m); InputError if they coincide."""
    a, b = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    length = float(np.linalg.norm(b - a))
    if not length > JOIN_TOLERANCE_M:
        raise InputError(f"{where}: start and end coincide (a line needs a length)")
    return Line(a, (b - a) / length, length)


def arc_from_center(
    start: FloatArray, end: FloatArray, center: FloatArray, normal: FloatArray, where: str = "arc"
) -> Arc:
    """The arc from start to end about center, counter-clockwise about normal (m).

    A start equal to the end gives a full turn. InputError if start and end are not at the same
    distance from the centre, or do not lie in the plane through it orthogonal to the normal.
    """
    a, b, c = (np.asarray(x, dtype=float) for x in (start, end, center))
    n = _unit(np.asarray(normal, dtype=float), f"{where}: normal")
    ra, rb = float(np.linalg.norm(a - c)), float(np.linalg.norm(b - c))
    if not ra > JOIN_TOLERANCE_M:
        raise InputError(f"{where}: the start is the centre")
    if abs(ra - rb) > JOIN_TOLERANCE_M:
        raise InputError(
            f"{where}: start and end are {1e3 * ra:.4f} mm and {1e3 * rb:.4f} mm from the centre; "
            "an arc needs them equal"
        )
    for name, p in (("start", a), ("end", b)):
        if abs(n @ (p - c)) > JOIN_TOLERANCE_M:
            raise InputError(f"{where}: the {name} is not in the plane of the centre and normal")
    u = (a - c) / ra
    w = np.cross(n, u)
    e = (b - c) / ra
    phi = float(np.arctan2(e @ w, e @ u)) % (2.0 * np.pi)
    if phi < 1e-9:
        phi = 2.0 * np.pi
    return Arc(c, ra, u, w, ra * phi)


def arc_through(start: FloatArray, through: FloatArray, end: FloatArray, where: str = "arc") -> Arc:
    """The arc from start through a third point to end (m); InputError if they are collinear."""
    a, p, b = (np.asarray(x, dtype=float) for x in (start, through, end))
    n = np.cross(p - a, b - p)
    if not np.linalg.norm(n) > 1e-12:
        raise InputError(f"{where}: start, through and end are collinear (no circle through them)")
    n = n / np.linalg.norm(n)
    # Centre: equidistant from a, p, b in their plane.
    A = np.array([p - a, b - a, n])
    rhs = np.array([(p @ p - a @ a) / 2.0, (b @ b - a @ a) / 2.0, n @ a])
    c = np.linalg.solve(A, rhs)
    return arc_from_center(a, b, c, n, where)


def blended_polyline(
    points: Sequence[FloatArray], radius: float, where: str = "polyline"
) -> list[Line | Arc]:
    """Lines through the points with each inner corner rounded by an arc of ``radius`` (m).

    Raises InputError for coincident consecutive points, or a blend radius whose tangent points
    fall beyond a line's length (naming the line and what it would need).
    """
    P = [np.asarray(p, dtype=float) for p in points]
    d = []
    lengths = []
    for i in range(len(P) - 1):
        v = P[i + 1] - P[i]
        length = float(np.linalg.norm(v))
        if not length > JOIN_TOLERANCE_M:
            raise InputError(f"{where}: points {i} and {i + 1} coincide")
        d.append(v / length)
        lengths.append(length)
    trims = [0.0] * len(P)  # distance cut from each vertex along both lines
    normals: list[FloatArray | None] = [None] * len(P)
    for i in range(1, len(P) - 1):
        cos_phi = float(np.clip(d[i - 1] @ d[i], -1.0, 1.0))
        phi = float(np.arccos(cos_phi))
        if phi < 1e-9 or radius == 0.0:
            continue
        if phi > np.pi - 1e-6:
            raise InputError(f"{where}: the path turns back on itself at point {i}")
        trims[i] = radius * np.tan(phi / 2.0)
        normals[i] = np.cross(d[i - 1], d[i]) / np.sin(phi)
    for i, length in enumerate(lengths):
        need = trims[i] + trims[i + 1]
        if need > length + JOIN_TOLERANCE_M:
            raise InputError(
                f"{where}: blend radius {1e3 * radius:g} mm is too large for line {i} (points "
                f"{i} to {i + 1}, {1e3 * length:.4g} mm long): its blends need {1e3 * need:.4g} mm"
            )
    pieces: list[Line | Arc] = []
    for i in range(len(P) - 1):
        a = P[i] + trims[i] * d[i]
        b = P[i + 1] - trims[i + 1] * d[i]
        if np.linalg.norm(b - a) > JOIN_TOLERANCE_M:
            pieces.append(Line(a, d[i], float(np.linalg.norm(b - a))))
        n = normals[i + 1]
        if n is not None:
            start = P[i + 1] - trims[i + 1] * d[i]
            end = P[i + 1] + trims[i + 1] * d[i + 1]
            inward = np.cross(n, d[i])  # towards the centre of the blend
            center = start + radius * inward
            pieces.append(
                arc_from_center(start, end, center, n, f"{where}: blend at point {i + 1}")
            )
    return pieces


def spline_through(points: Sequence[FloatArray], where: str = "spline") -> Spline:
    """Cubic B-spline through the points (m), periodic when the last point is the first."""
    from scipy.interpolate import make_interp_spline

    X = np.asarray(points, dtype=float)
    chords = np.linalg.norm(np.diff(X, axis=0), axis=1)
    if np.any(chords < JOIN_TOLERANCE_M):
        i = int(np.argmax(chords < JOIN_TOLERANCE_M))
        raise InputError(f"{where}: points {i} and {i + 1} coincide")
    u = np.concatenate([[0.0], np.cumsum(chords)])
    periodic = bool(np.linalg.norm(X[-1] - X[0]) < JOIN_TOLERANCE_M)
    if periodic:
        X = X.copy()
        X[-1] = X[0]
    spl = make_interp_spline(u, X, k=3, bc_type="periodic" if periodic else "not-a-knot")
    fine = np.linspace(0.0, u[-1], 50 * (len(X) - 1) + 1)
    speed = np.linalg.norm(spl.derivative()(fine), axis=1)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(fine))])
    return Spline(spl, s, fine, float(s[-1]))


@dataclass(frozen=True)
class Curve:
    """A chain of pieces, evaluated by the arc length s along the whole path.

    Attributes
    ----------
    pieces : the pieces in order.
    offsets : (len(pieces) + 1,) arc length at the start of each piece and the total, m.
    """

    pieces: tuple[Piece, ...]
    offsets: FloatArray

    @property
    def length(self) -> float:
        """Total arc length, m."""
        return float(self.offsets[-1])

    def _split(self, s: FloatArray) -> tuple[NDArray[np.intp], FloatArray]:
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        index = np.clip(np.searchsorted(self.offsets, s, side="right") - 1, 0, len(self.pieces) - 1)
        return index, s - self.offsets[index]

    def point(self, s: FloatArray) -> FloatArray:
        """Points (N, 3), m, at arc lengths s (N,) along the path."""
        index, local = self._split(s)
        out = np.empty((len(local), 3))
        for i in np.unique(index):
            mask = index == i
            out[mask] = self.pieces[i].point(local[mask])
        return out

    def point_tangent(self, s: FloatArray) -> tuple[FloatArray, FloatArray]:
        """:meth:`point` and :meth:`tangent` at once (one split of s into pieces)."""
        index, local = self._split(s)
        P = np.empty((len(local), 3))
        t = np.empty((len(local), 3))
        for i in np.unique(index):
            mask = index == i
            piece = self.pieces[i]
            P[mask], t[mask] = piece.point(local[mask]), piece.tangent(local[mask])
        return P, t

    def tangent(self, s: FloatArray) -> FloatArray:
        """Unit tangents (N, 3) at arc lengths s (N,)."""
        index, local = self._split(s)
        out = np.empty((len(local), 3))
        for i in np.unique(index):
            mask = index == i
            out[mask] = self.pieces[i].tangent(local[mask])
        return out

    def dense(self, spacing: float = 1e-5) -> FloatArray:
        """Points (N, 3) every ``spacing`` metres or closer, both ends included."""
        n = max(2, int(np.ceil(self.length / spacing)) + 1)
        return self.point(np.linspace(0.0, self.length, n))

    def plane_normal(self, tol: float = 1e-9) -> FloatArray | None:
        """Unit normal of the plane holding the whole path (None if it is not planar).

        The sign makes the normal's largest component positive (a fixed, reproducible choice).
        """
        X = self.dense(max(self.length / 4000.0, 1e-6))
        _, S, Vt = np.linalg.svd(X - X.mean(axis=0), full_matrices=False)
        if S[1] < 1e-9 * max(S[0], 1e-30):
            return None  # a straight line: no plane of its own
        if S[2] / np.sqrt(len(X)) > tol:
            return None
        b = Vt[2]
        return b if b[np.argmax(np.abs(b))] > 0.0 else -b

    def distance(self, P: FloatArray, spacing: float = 1e-5) -> FloatArray:
        """Distance (N,), m, from points P (N, 3) to the path (the position contour error).

        The nearest of the path's points every ``spacing`` metres (a k-d tree), then the exact
        distance to the two chords beside it: the error is below spacing^2 / (8 R) on an arc of
        radius R (2.5e-12 m for R = 5 mm).
        """
        from scipy.spatial import cKDTree

        X = self.dense(spacing)
        _, nearest = cKDTree(X).query(np.asarray(P, dtype=float))
        best = np.full(len(P), np.inf)
        for lo in (nearest - 1, nearest):
            lo = np.clip(lo, 0, len(X) - 2)
            a, b = X[lo], X[lo + 1]
            ab = b - a
            t = np.clip(np.einsum("ij,ij->i", P - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
            best = np.minimum(best, np.linalg.norm(P - (a + t[:, None] * ab), axis=1))
        return best


@dataclass(frozen=True)
class FrameTable:
    """The path every ``spacing`` metres with its local frame, for foot points and frames.

    Attributes
    ----------
    s : (M,) arc lengths, m, from 0 to the length.
    P, t, n, b : (M, 3) points (m), unit tangents, normals and binormals there.
    curve : the curve itself (foot points are refined on it).
    """

    s: FloatArray
    P: FloatArray
    t: FloatArray
    n: FloatArray
    b: FloatArray
    curve: Curve

    def _on_curve(self, s: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Points and unit tangents (N, 3) at s (N,), along the end tangents beyond the ends."""
        inside = np.clip(s, 0.0, self.curve.length)
        C, t = self.curve.point_tangent(inside)
        return C + (s - inside)[:, None] * t, t

    def at(self, s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """C(s), t, n, b (N, 3) at the arc lengths s (N,) themselves (no search)."""
        s = np.asarray(s, dtype=float)
        C, t = self._on_curve(s)
        return C, t, *self._frame(s, t)

    def _frame(self, s: FloatArray, t: FloatArray) -> tuple[FloatArray, FloatArray]:
        """n, b (N, 3) at s (N,): the table's n interpolated, made orthogonal to t."""
        step = float(self.s[1] - self.s[0])
        M = len(self.s)
        x = np.clip(s / step, 0.0, M - 1.0)
        i0 = np.minimum(np.floor(x).astype(int), M - 2)
        wf = (x - i0)[:, None]
        n = (1 - wf) * self.n[i0] + wf * self.n[i0 + 1]
        n -= np.einsum("ij,ij->i", n, t)[:, None] * t
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return n, np.cross(t, n)

    def foot(
        self, P: FloatArray, s_hint: FloatArray, window: float = 0.01, coarse: float = 1e-5
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """Foot points of P (N, 3) near the arc lengths s_hint (N,): s* (N,), C(s*), t, n, b.

        The nearest of the table's points every ``coarse`` m within ``window`` m of arc length
        of s_hint (default: every table point; a coarser first search is faster but, where P is
        far from a tight arc and two feet are nearly as near, it can pick the other one: that
        made the figure-eight's learning diverge at iteration 2), the nearest fine table point
        beside it, the projection on the fine chord before or after that, then Gauss-Newton on
        the curve itself, s <- s + t(s) . (P - C(s)), two steps: the chord's direction differs
        from the tangent by up to kappa spacing / 2, and the steps make t . (P - C) vanish to
        well below that, so that the gradient of n . (P - C) is n (tests check it against finite
        differences). The frame n is interpolated in the fine table and re-orthonormalised
        against t(s*); b = t x n. Before the start and past the end the path goes on along its
        end tangents (with the end's frame), so that a tool lagging behind the start has a foot
        point, and a lag, of its own.
        """
        P = np.atleast_2d(np.asarray(P, dtype=float))
        M = len(self.s)
        step = float(self.s[1] - self.s[0])
        stride = max(1, int(round(coarse / step)))
        half = max(1, int(np.ceil(window / (stride * step))))
        centre = np.clip(np.rint(np.asarray(s_hint, dtype=float) / step).astype(int), 0, M - 1)
        offsets = stride * np.arange(-half, half + 1)
        nearest = np.empty(len(P), dtype=int)
        fine = np.arange(-stride, stride + 1)
        for lo in range(0, len(P), 256):
            Pc = P[lo : lo + 256, None, :]
            idx = np.clip(centre[lo : lo + 256, None] + offsets[None, :], 0, M - 1)
            rows = np.arange(len(idx))
            coarse_best = idx[rows, np.argmin(np.sum((self.P[idx] - Pc) ** 2, axis=2), axis=1)]
            idx = np.clip(coarse_best[:, None] + fine[None, :], 0, M - 1)
            nearest[lo : lo + 256] = idx[
                rows, np.argmin(np.sum((self.P[idx] - Pc) ** 2, axis=2), axis=1)
            ]
        best_d = np.full(len(P), np.inf)
        s_star = self.s[nearest].copy()
        for a_index in (nearest - 1, nearest):
            a_index = np.clip(a_index, 0, M - 2)
            a, b = self.P[a_index], self.P[a_index + 1]
            ab = b - a
            u = np.einsum("ij,ij->i", P - a, ab) / np.einsum("ij,ij->i", ab, ab)
            lo_u = np.where(a_index == 0, -np.inf, 0.0)
            hi_u = np.where(a_index == M - 2, np.inf, 1.0)
            u = np.minimum(np.maximum(u, lo_u), hi_u)
            d = np.linalg.norm(P - (a + u[:, None] * ab), axis=1)
            better = d < best_d
            best_d[better] = d[better]
            s_star[better] = self.s[a_index[better]] + u[better] * step
        # The chord's foot is within kappa step^2 of the curve's: the Gauss-Newton steps only
        # correct that, each bounded by one table step (far from a tight arc, kappa |P - C|
        # near 1, an unbounded step would overshoot).
        for _ in range(2):
            C, t = self._on_curve(s_star)
            s_star = s_star + np.clip(np.einsum("ij,ij->i", P - C, t), -step, step)
        C, t = self._on_curve(s_star)
        return s_star, C, t, *self._frame(s_star, t)


def frame_table(curve: Curve, spacing: float = 1e-5) -> FrameTable:
    """The :class:`FrameTable` of a curve, a point every ``spacing`` m or closer."""
    count = max(2, int(np.ceil(curve.length / spacing)) + 1)
    s = np.linspace(0.0, curve.length, count)
    P = curve.point(s)
    t = curve.tangent(s)
    n, b = local_frames(t, P, curve.plane_normal())
    return FrameTable(s, P, t, n, b, curve)


def chain(pieces: Sequence[tuple[str, Piece]]) -> Curve:
    """Join (label, piece) pairs into a curve; InputError if one does not join the previous one.

    A piece must start where the previous one ends (within 1e-3 mm), with the same tangent
    (within 1e-3 rad).
    """
    if not pieces:
        raise InputError("a path needs at least one segment")
    zero = np.zeros(1)
    for (prev_label, prev), (label, piece) in zip(pieces[:-1], pieces[1:], strict=True):
        end = prev.point(np.array([prev.length]))[0]
        start = piece.point(zero)[0]
        gap = float(np.linalg.norm(start - end))
        if gap > JOIN_TOLERANCE_M:
            raise InputError(
                f"{label} does not join {prev_label}: it starts at "
                f"({', '.join(f'{1e3 * x:.4f}' for x in start)}) mm, {1e3 * gap:.4g} mm from its "
                f"end ({', '.join(f'{1e3 * x:.4f}' for x in end)}) mm"
            )
        t0 = prev.tangent(np.array([prev.length]))[0]
        t1 = piece.tangent(zero)[0]
        turn = float(np.arccos(np.clip(t0 @ t1, -1.0, 1.0)))
        if turn > KINK_TOLERANCE_RAD:
            raise InputError(
                f"{label} turns by {np.degrees(turn):.3g} deg where it joins {prev_label}: a "
                "corner taken at speed needs infinite acceleration; round it (a polyline with "
                "blend_radius_mm)"
            )
    only = tuple(piece for _, piece in pieces)
    offsets = np.concatenate([[0.0], np.cumsum([p.length for p in only])])
    return Curve(only, offsets)


def local_frames(
    tangent: FloatArray, P: FloatArray, plane_normal: FloatArray | None
) -> tuple[FloatArray, FloatArray]:
    """Normals n (N, 3) and binormals b (N, 3) of the local frame along samples of a path.

    Parameters
    ----------
    tangent : ndarray, shape (N, 3)
        Unit tangents at the samples.
    P : ndarray, shape (N, 3)
        The sample points, m (used by the rotation-minimising frame).
    plane_normal : ndarray, shape (3,) or None
        For a planar path: b = plane_normal everywhere, n = b x t. Otherwise a rotation-minimising
        frame starting from the base x-axis (or y-axis) made orthogonal to the first tangent.
    """
    N = len(tangent)
    if plane_normal is not None:
        b = np.broadcast_to(plane_normal, (N, 3)).copy()
        return np.cross(b, tangent), b
    t = tangent
    n = np.empty((N, 3))
    for e in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        r = e - (e @ t[0]) * t[0]
        if np.linalg.norm(r) > 1e-3:
            n[0] = r / np.linalg.norm(r)
            break
    for i in range(N - 1):
        v1 = P[i + 1] - P[i]
        c1 = v1 @ v1
        if c1 < 1e-30:  # at rest: the frame stays
            n[i + 1] = n[i] - (n[i] @ t[i + 1]) * t[i + 1]
            n[i + 1] /= np.linalg.norm(n[i + 1])
            continue
        rL = n[i] - (2.0 / c1) * (v1 @ n[i]) * v1
        tL = t[i] - (2.0 / c1) * (v1 @ t[i]) * v1
        v2 = t[i + 1] - tL
        c2 = v2 @ v2
        n[i + 1] = rL - (2.0 / c2) * (v2 @ rL) * v2 if c2 > 1e-30 else rL
        n[i + 1] -= (n[i + 1] @ t[i + 1]) * t[i + 1]
        n[i + 1] /= np.linalg.norm(n[i + 1])
    return n, np.cross(t, n)
