"""Mamdani inference of ILCCfi (Section 3.2, equations (40)-(43)).

Rule strength by the product t-norm (40), product implication (41) (the consequent set scaled by
the strength), aggregation (42) by max or by sum, centroid defuzzification (43) over
``[rho_min, rho_max]``.

The centroid is computed exactly. Rules with the same consequent combine first: with max
aggregation ``max_n mu_n T_m(n)(rho) = W_j T_j(rho)`` with ``W_j = max`` of the strengths of the
rules that conclude label j (with sum aggregation ``W_j`` is their sum). On the segment
``[c_k, c_k+1]`` between two neighbouring output peaks only ``T_k`` (falling) and ``T_k+1``
(rising) are non-zero, so with ``rho = c_k + s h``, ``a = W_k``, ``b = W_k+1``:

- max: ``mu_out = max(a (1 - s), b s)``, two linear pieces meeting at ``s* = a / (a + b)``;
- sum: ``mu_out = a (1 - s) + b s``.

Both are integrated in closed form, segment by segment, for the area and the first moment.
`centroid_on_grid` is the readable numerical reference the tests compare against.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ilccf_cli.errors import InputError
from ilccf_cli.fuzzy._membership import (
    N_LABELS,
    active_sets,
    input_memberships,
    output_memberships,
    output_peaks,
)
from ilccf_cli.fuzzy._tables import RuleGrid

Aggregation = Literal["max", "sum"]
"""Aggregation operator (42): ``"max"`` (Mamdani's usual choice, the default) or ``"sum"``."""

AGGREGATIONS: tuple[str, ...] = ("max", "sum")


def _check_aggregation(aggregation: str) -> None:
    if aggregation not in AGGREGATIONS:
        raise InputError(f"unknown aggregation {aggregation!r}; allowed: {', '.join(AGGREGATIONS)}")


def grid_firing(memberships: Sequence[NDArray[np.float64]]) -> NDArray[np.float64]:
    """Rule strengths of a complete grid by the product t-norm (40).

    Parameters
    ----------
    memberships : sequence of ndarray, each shape (N, 5)
        Input memberships of the grid's one or two inputs, in the order of its axes.

    Returns
    -------
    firing : ndarray, shape (N, 5**n)
        Strength of every rule, row-major (the order of `RuleGrid.antecedents`).
    """
    if len(memberships) == 1:
        return np.array(memberships[0], dtype=float)
    mu1, mu2 = memberships
    return (mu1[:, :, None] * mu2[:, None, :]).reshape(mu1.shape[0], -1)


def label_weights(
    firing: NDArray[np.float64], consequents: NDArray[np.int64], aggregation: Aggregation = "max"
) -> NDArray[np.float64]:
    """Combine the rules per consequent label: ``W_j`` = max (or sum) of the strengths.

    Parameters
    ----------
    firing : ndarray, shape (N, R)
        Rule strengths.
    consequents : ndarray of int, shape (R,)
        Output label index of every rule.
    aggregation : {"max", "sum"}
        Aggregation operator.

    Returns
    -------
    weights : ndarray, shape (N, 5)
        Height of every scaled output set in the aggregated set.
    """
    _check_aggregation(aggregation)
    onehot = np.asarray(consequents)[:, None] == np.arange(N_LABELS)
    if aggregation == "sum":
        return firing @ onehot.astype(float)
    return np.where(onehot[None, :, :], firing[:, :, None], 0.0).max(axis=1)


def centroid(
    weights: ArrayLike, rho_min: float, rho_max: float, aggregation: Aggregation = "max"
) -> NDArray[np.float64]:
    """Exact centroid (43) of the aggregated output set over ``[rho_min, rho_max]``.

    Parameters
    ----------
    weights : array_like, shape (N, 5)
        Heights ``W_j >= 0`` of the scaled output sets (see `label_weights`).
    rho_min, rho_max : float
        Output range.
    aggregation : {"max", "sum"}
        How the scaled sets combine: ``max_j W_j T_j`` or ``sum_j W_j T_j``.

    Returns
    -------
    rho : ndarray, shape (N,)
        Centroid; ``rho_max`` where the aggregated set is empty (all weights zero), which a
        complete grid never produces.
    """
    _check_aggregation(aggregation)
    w = np.asarray(weights, dtype=float)
    h = (rho_max - rho_min) / (N_LABELS - 1)
    c = output_peaks(rho_min, rho_max)[:-1]
    a = w[:, :-1]
    b = w[:, 1:]
    if aggregation == "max":
        ab = a + b
        s = np.divide(a, ab, out=np.zeros_like(ab), where=ab > 0)
        s2 = s * s
        s3 = s2 * s
        area = a * (s - 0.5 * s2) + 0.5 * b * (1.0 - s2)
        first = a * (0.5 * s2 - s3 / 3.0) + b * (1.0 - s3) / 3.0
    else:
        area = 0.5 * (a + b)
        first = a / 6.0 + b / 3.0
    total = area.sum(axis=1)
    moment = (c * area + h * first).sum(axis=1)
    rho = np.full(total.shape, float(rho_max))
    np.divide(moment, total, out=rho, where=total > 0)
    return rho


def aggregated_set(
    rho: ArrayLike,
    weights: ArrayLike,
    rho_min: float,
    rho_max: float,
    aggregation: Aggregation = "max",
) -> NDArray[np.float64]:
    """Evaluate the aggregated output set (42) at given ``rho`` (reference and plotting).

    Parameters
    ----------
    rho : array_like, shape (M,)
        Points in ``[rho_min, rho_max]``.
    weights : array_like, shape (N, 5)
        Heights of the scaled output sets.
    rho_min, rho_max : float
        Output range.
    aggregation : {"max", "sum"}
        Aggregation operator.

    Returns
    -------
    mu_out : ndarray, shape (N, M)
    """
    _check_aggregation(aggregation)
    t = output_memberships(rho, rho_min, rho_max)  # (M, 5)
    scaled = np.asarray(weights, dtype=float)[:, None, :] * t[None, :, :]
    return scaled.max(axis=2) if aggregation == "max" else scaled.sum(axis=2)


def centroid_on_grid(
    weights: ArrayLike,
    rho_min: float,
    rho_max: float,
    aggregation: Aggregation = "max",
    n_points: int = 2_000_001,
) -> NDArray[np.float64]:
    """Numerical centroid by the trapezoidal rule on ``n_points`` (the reference for `centroid`).

    Parameters
    ----------
    weights : array_like, shape (N, 5)
        Heights of the scaled output sets.
    rho_min, rho_max : float
        Output range.
    aggregation : {"max", "sum"}
        Aggregation operator.
    n_points : int
        Grid points on ``[rho_min, rho_max]``.

    Returns
    -------
    rho : ndarray, shape (N,)
    """
    grid = np.linspace(rho_min, rho_max, n_points)
    out = np.empty(np.shape(weights)[0])
    for n, w in enumerate(np.asarray(weights, dtype=float)):
        mu = aggregated_set(grid, w[None, :], rho_min, rho_max, aggregation)[0]
        out[n] = _trapezoid(grid * mu, grid) / _trapezoid(mu, grid)
    return out


def _trapezoid(y: NDArray[np.float64], x: NDArray[np.float64]) -> float:
    return float(0.5 * np.sum((y[1:] + y[:-1]) * np.diff(x)))


#: ``0.5 s² − s³/3`` at s = 1, as the general formula computes it (``first`` when b = 0).
_FIRST_S1 = 0.5 * 1.0 - 1.0 / 3.0


def _centroid_one(
    w: list[float], peaks: tuple[float, ...], h: float, use_max: bool, empty: float
) -> float:
    """Scalar `centroid` on plain floats (the online path).

    ``peaks`` are the lower ends ``c_k`` of the four segments (``c_0 = rho_min``, then ``+ h``
    each), ``empty`` the value of an empty set (``rho_min + 4 h``, i.e. ``rho_max``).
    """
    area = 0.0
    moment = 0.0
    a = w[0]
    for k in range(N_LABELS - 1):
        b = w[k + 1]
        if a > 0.0 or b > 0.0:
            if not use_max:
                part = 0.5 * (a + b)
                first = a / 6.0 + b / 3.0
            elif a == 0.0:  # s = 0: the general formulas below reduce to these, bit for bit
                part = 0.5 * b
                first = b / 3.0
            elif b == 0.0:  # s = 1
                part = 0.5 * a
                first = a * _FIRST_S1
            else:
                s = a / (a + b)
                s2 = s * s
                s3 = s2 * s
                part = a * (s - 0.5 * s2) + 0.5 * b * (1.0 - s2)
                first = a * (0.5 * s2 - s3 / 3.0) + b * (1.0 - s3) / 3.0
            area += part
            moment += peaks[k] * part + h * first
        a = b
    return moment / area if area > 0.0 else empty


@dataclass(frozen=True)
class MamdaniSystem:
    """One Mamdani system of ILCCfi: a complete rule grid with its output range and operators.

    Parameters
    ----------
    grid : RuleGrid
        Rules (one or two inputs).
    rho_min, rho_max : float
        Output range, ``0 < rho_min < rho_max < 1``.
    aggregation : {"max", "sum"}
        Aggregation operator (42).
    """

    grid: RuleGrid
    rho_min: float = 0.1
    rho_max: float = 0.9
    aggregation: Aggregation = "max"
    _table: tuple[tuple[int, ...], ...] = field(init=False, repr=False, compare=False)
    _cells: tuple[tuple[tuple[int, ...], ...], ...] = field(init=False, repr=False, compare=False)
    _peaks: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _h: float = field(init=False, repr=False, compare=False)
    _empty: float = field(init=False, repr=False, compare=False)
    _use_max: bool = field(init=False, repr=False, compare=False)
    _one_input: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check_aggregation(self.aggregation)
        if not 0.0 < self.rho_min < self.rho_max < 1.0:
            raise InputError(
                f"output range must satisfy 0 < rho_min < rho_max < 1; "
                f"found [{self.rho_min}, {self.rho_max}]"
            )
        table = tuple(tuple(row) for row in self.grid.table.reshape(N_LABELS, -1).tolist())
        object.__setattr__(self, "_table", table)
        # The consequents of the (up to) four rules that fire in cell (i, j): rows i, i + 1 and
        # columns j, j + 1 of the grid, in the order evaluate_one combines them.
        cells = tuple(
            tuple(
                (lo[j], lo[j + 1], hi[j], hi[j + 1]) if len(lo) > 1 else (lo[0], hi[0])
                for j in range(max(len(lo) - 1, 1))
            )
            for lo, hi in zip(table[:-1], table[1:], strict=True)
        )
        object.__setattr__(self, "_cells", cells)
        # c_k by repeated addition of the spacing, as the centroid has always summed them
        h = (self.rho_max - self.rho_min) / (N_LABELS - 1)
        peaks = [self.rho_min]
        for _ in range(N_LABELS - 2):
            peaks.append(peaks[-1] + h)
        object.__setattr__(self, "_peaks", tuple(peaks))
        object.__setattr__(self, "_h", h)
        object.__setattr__(self, "_empty", self.rho_min + (N_LABELS - 1) * h)
        object.__setattr__(self, "_use_max", self.aggregation == "max")
        object.__setattr__(self, "_one_input", len(self.grid.inputs) == 1)

    @property
    def n_inputs(self) -> int:
        """Number of inputs, 1 or 2."""
        return len(self.grid.inputs)

    def evaluate(
        self, x: NDArray[np.float64], universes: Sequence[float] | NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Batch inference.

        Parameters
        ----------
        x : ndarray, shape (N, n_inputs)
            Input errors (sign ignored), in the units of ``universes``.
        universes : sequence of float, length n_inputs
            Universe upper ends, > 0.

        Returns
        -------
        rho : ndarray, shape (N,)
            Convergence parameter, in ``[rho_min + h/3, rho_max - h/3]``, h the output spacing.
        firing : ndarray, shape (N, 5**n_inputs)
            Rule strengths, in the order of `RuleGrid.rule_names`.
        """
        mu = [input_memberships(x[:, k], universes[k]) for k in range(self.n_inputs)]
        firing = grid_firing(mu)
        weights = label_weights(firing, self.grid.consequents, self.aggregation)
        return centroid(weights, self.rho_min, self.rho_max, self.aggregation), firing

    def evaluate_one(self, x: Sequence[float], universes: Sequence[float]) -> float:
        """Single-sample inference on plain floats; equals `evaluate` on one row.

        Parameters
        ----------
        x : sequence of float, length n_inputs
            Input errors (sign ignored).
        universes : sequence of float, length n_inputs
            Universe upper ends, > 0.

        Returns
        -------
        rho : float
        """
        if self.n_inputs == 1:
            return self.rho_at(x[0], universes[0])
        return self.rho_at(x[0], universes[0], x[1], universes[1])

    def rho_at(self, x1: float, u1: float, x2: float = 0.0, u2: float = 1.0) -> float:
        """`evaluate_one` on floats: inputs ``x1`` (universe ``u1``) and ``x2`` (``u2``).

        The second input is ignored by a one-input system. This is the online path the
        regulators call (no sequences built per sample).
        """
        use_max = self._use_max
        w = [0.0] * N_LABELS
        i, f = active_sets(x1, u1)
        if self._one_input:
            lo, hi = self._cells[i][0]
            w[lo] = 1.0 - f
            if use_max:
                if f > w[hi]:
                    w[hi] = f
            else:
                w[hi] += f
        else:
            j, g = active_sets(x2, u2)
            f1, g1 = 1.0 - f, 1.0 - g
            a, b, c, d = self._cells[i][j]
            if use_max:  # w starts at 0: a strength replaces a label's weight when larger
                s = f1 * g1
                if s > w[a]:
                    w[a] = s
                s = f1 * g
                if s > w[b]:
                    w[b] = s
                s = f * g1
                if s > w[c]:
                    w[c] = s
                s = f * g
                if s > w[d]:
                    w[d] = s
            else:
                w[a] += f1 * g1
                w[b] += f1 * g
                w[c] += f * g1
                w[d] += f * g
        return _centroid_one(w, self._peaks, self._h, use_max, self._empty)
