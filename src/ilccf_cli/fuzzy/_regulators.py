"""Convergence-parameter regulators: fixed, ILCCfi (three Mamdani) and ILCCfu (one Sugeno).

Every regulator maps the equivalent contour error of a sample, ``eps`` shape (5,) ordered
``(eps_p1, eps_p2, eps_o1, eps_o2, eps_q6)`` in (m^2, m, 1, 1, rad), to the diagonal of the
convergence matrix ``Theta(k)`` (35), shape (5,). Signals follow the project convention: samples
first, ``eps`` shape (N, 5) and ``theta`` shape (N, 5).

- `FixedRegulator`: ``Theta = rho I`` (cases 1, 2, 5).
- `IndependentFuzzyRegulator` (ILCCfi, Section 3.2): three Mamdani systems,
  ``Theta = diag(rho_p, rho_p, rho_o, rho_o, rho_q6)``.
- `UnifiedFuzzyRegulator` (ILCCfu, Section 3.3): one Sugeno system, ``Theta = rho I``; where no
  rule fires ``rho = rho_max`` and the sample is flagged in `RegulatorOutput.fallback`.

``evaluate`` is the batch path; ``evaluate_one`` is the single-sample path for the online loop
(plain floats, a few microseconds) and agrees with ``evaluate`` to rounding.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ilccf_cli.errors import InputError
from ilccf_cli.fuzzy._mamdani import Aggregation, MamdaniSystem
from ilccf_cli.fuzzy._sugeno import SugenoSystem
from ilccf_cli.fuzzy._tables import INPUT_NAMES, SYSTEMS, RuleGrid, UnifiedRules

N_COMPONENTS = len(INPUT_NAMES)


@dataclass(frozen=True, eq=False)
class RegulatorOutput:
    """Result of a batch evaluation.

    Parameters
    ----------
    theta : ndarray, shape (N, 5)
        Diagonal of ``Theta`` per sample.
    firing : ndarray, shape (N, R), or None
        Strength of every rule (order of ``Regulator.rule_names``); None for a fixed regulator.
    fallback : ndarray of bool, shape (N,)
        True where no rule fired and ``rho_max`` was used (Sugeno only; all False otherwise).
    """

    theta: NDArray[np.float64]
    firing: NDArray[np.float64] | None
    fallback: NDArray[np.bool_]


class Regulator(Protocol):
    """What the learning loop needs from a regulator."""

    @property
    def kind(self) -> str:
        """``"fixed"``, ``"fuzzy-independent"`` or ``"fuzzy-unified"``."""
        ...

    @property
    def rule_names(self) -> tuple[str, ...]:
        """Names of the rules, e.g. ``"position[VS,S]"``, ``"unified[3]"`` (empty if fixed)."""
        ...

    @property
    def universes(self) -> NDArray[np.float64] | None:
        """Universe upper ends, shape (5,), or None while unset (or for a fixed regulator)."""
        ...

    def evaluate(self, eps: ArrayLike) -> RegulatorOutput:
        """Batch: ``eps`` shape (N, 5) signed errors (only ``|eps|`` is used)."""
        ...

    def evaluate_one(
        self, eps: Sequence[float] | NDArray[np.float64]
    ) -> tuple[tuple[float, ...], bool]:
        """One sample: ``eps`` of length 5; returns the five diagonal entries and the fallback."""
        ...

    def with_universes(self, universes: ArrayLike) -> Regulator:
        """Return a copy with new universes, shape (5,) (a fixed regulator returns itself)."""
        ...


def check_universes(universes: ArrayLike) -> NDArray[np.float64]:
    """Validate universe upper ends and return them as a read-only array of shape (5,).

    Parameters
    ----------
    universes : array_like, shape (5,)
        ``(eps_p1, eps_p2, eps_o1, eps_o2, eps_q6)`` maxima in (m^2, m, 1, 1, rad).

    Returns
    -------
    ndarray, shape (5,)

    Raises
    ------
    InputError
        If the shape is wrong or a value is not finite and positive.
    """
    u = np.array(universes, dtype=float)
    if u.shape != (N_COMPONENTS,):
        raise InputError(
            f"universes: expected 5 values ({', '.join(INPUT_NAMES)}); found shape {u.shape}"
        )
    bad = ~(np.isfinite(u) & (u > 0))
    if bad.any():
        k = int(np.argmax(bad))
        raise InputError(
            f"universes: {INPUT_NAMES[k]} must be a finite number > 0; found {float(u[k])!r}"
        )
    u.setflags(write=False)
    return u


def _abs_errors(eps: ArrayLike) -> NDArray[np.float64]:
    x = np.abs(np.asarray(eps, dtype=float))
    if x.ndim != 2 or x.shape[1] != N_COMPONENTS:
        raise InputError(f"eps: expected shape (N, 5); found {x.shape}")
    nan = np.isnan(x)
    if nan.any():
        n, k = (int(v) for v in np.argwhere(nan)[0])
        raise InputError(f"eps[{n}, {k}] ({INPUT_NAMES[k]}) is NaN")
    return x


def _one(eps: Sequence[float] | NDArray[np.float64]) -> list[float]:
    values = eps.tolist() if isinstance(eps, np.ndarray) else [float(v) for v in eps]
    if len(values) != N_COMPONENTS:
        raise InputError(f"eps: expected 5 values; found {len(values)}")
    return values


def _unset(kind: str) -> InputError:
    return InputError(
        f"{kind} regulator: universes are not set (config says 'baseline'); "
        f"set them from the baseline execution with with_universes() first"
    )


def _need(universes: NDArray[np.float64] | None, kind: str) -> NDArray[np.float64]:
    if universes is None:
        raise _unset(kind)
    return universes


def _check_range(rho_min: float, rho_max: float) -> None:
    if not 0.0 < rho_min < rho_max < 1.0:
        raise InputError(
            f"output range must satisfy 0 < rho_min < rho_max < 1; found [{rho_min}, {rho_max}]"
        )


@dataclass(frozen=True, eq=False)
class FixedRegulator:
    """A constant convergence parameter, ``Theta = rho I``.

    Parameters
    ----------
    rho : float
        Convergence parameter, ``0 < rho < 1``.
    """

    rho: float
    kind: str = field(default="fixed", init=False)

    def __post_init__(self) -> None:
        if not 0.0 < self.rho < 1.0:
            raise InputError(f"fixed regulator: rho must be in (0, 1); found {float(self.rho)!r}")

    @property
    def rule_names(self) -> tuple[str, ...]:
        """No rules: an empty tuple."""
        return ()

    @property
    def universes(self) -> None:
        """A fixed regulator has no universes."""
        return None

    def evaluate(self, eps: ArrayLike) -> RegulatorOutput:
        """Return ``theta = rho`` for every sample of ``eps`` (shape (N, 5))."""
        x = _abs_errors(eps)
        n = x.shape[0]
        return RegulatorOutput(
            theta=np.full((n, N_COMPONENTS), float(self.rho)),
            firing=None,
            fallback=np.zeros(n, dtype=bool),
        )

    def evaluate_one(
        self, eps: Sequence[float] | NDArray[np.float64]
    ) -> tuple[tuple[float, ...], bool]:
        """Return ``((rho,) * 5, False)``."""
        r = float(self.rho)
        return (r, r, r, r, r), False

    def with_universes(self, universes: ArrayLike) -> FixedRegulator:
        """Return ``self``: a fixed regulator does not use universes."""
        return self


@dataclass(frozen=True, eq=False)
class IndependentFuzzyRegulator:
    """ILCCfi: three Mamdani systems, ``Theta = diag(rho_p, rho_p, rho_o, rho_o, rho_q6)``.

    Parameters
    ----------
    position, orientation, q6 : RuleGrid
        Tables 1, 2 and 3 (inputs ``eps_p1 x eps_p2``, ``eps_o1 x eps_o2``, ``eps_q6``).
    universes : ndarray, shape (5,), or None
        Universe upper ends in (m^2, m, 1, 1, rad); None until set from a baseline execution.
    rho_min, rho_max : float
        Output range.
    aggregation : {"max", "sum"}
        Aggregation operator (42).
    """

    position: RuleGrid
    orientation: RuleGrid
    q6: RuleGrid
    universes: NDArray[np.float64] | None = None
    rho_min: float = 0.1
    rho_max: float = 0.9
    aggregation: Aggregation = "max"
    kind: str = field(default="fuzzy-independent", init=False)
    _systems: tuple[MamdaniSystem, MamdaniSystem, MamdaniSystem] = field(
        init=False, repr=False, compare=False
    )
    _u: tuple[float, ...] | None = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check_range(self.rho_min, self.rho_max)
        grids = (self.position, self.orientation, self.q6)
        for name, grid in zip(("position", "orientation", "q6"), grids, strict=True):
            if grid.name != name or grid.inputs != SYSTEMS[name]:
                raise InputError(
                    f"ILCCfi: the {name} system needs a grid over {' x '.join(SYSTEMS[name])}; "
                    f"found '{grid.name}' over {' x '.join(grid.inputs)}"
                )
        systems = tuple(
            MamdaniSystem(grid, self.rho_min, self.rho_max, self.aggregation) for grid in grids
        )
        object.__setattr__(self, "_systems", systems)
        u = None if self.universes is None else check_universes(self.universes)
        object.__setattr__(self, "universes", u)
        object.__setattr__(self, "_u", None if u is None else tuple(u.tolist()))

    @property
    def rule_names(self) -> tuple[str, ...]:
        """Position (25), orientation (25) and q6 (5) rule names, in this order."""
        return self.position.rule_names + self.orientation.rule_names + self.q6.rule_names

    def evaluate(self, eps: ArrayLike) -> RegulatorOutput:
        """Batch inference.

        Parameters
        ----------
        eps : array_like, shape (N, 5)
            Equivalent contour errors (signed; ``|eps|`` is used, clipped to the universes).

        Returns
        -------
        RegulatorOutput
            ``theta`` (N, 5); ``firing`` (N, 55); ``fallback`` all False.
        """
        u = _need(self.universes, self.kind)
        x = _abs_errors(eps)
        pos, ori, q6 = self._systems
        rho_p, f_p = pos.evaluate(x[:, 0:2], u[0:2])
        rho_o, f_o = ori.evaluate(x[:, 2:4], u[2:4])
        rho_q, f_q = q6.evaluate(x[:, 4:5], u[4:5])
        return RegulatorOutput(
            theta=np.column_stack((rho_p, rho_p, rho_o, rho_o, rho_q)),
            firing=np.hstack((f_p, f_o, f_q)),
            fallback=np.zeros(x.shape[0], dtype=bool),
        )

    def evaluate_one(
        self, eps: Sequence[float] | NDArray[np.float64]
    ) -> tuple[tuple[float, ...], bool]:
        """Single-sample inference; equals a row of `evaluate`.

        Parameters
        ----------
        eps : sequence of float or ndarray, length 5
            Equivalent contour error of one sample (a list or an ndarray).

        Returns
        -------
        theta : tuple of 5 float
            ``(rho_p, rho_p, rho_o, rho_o, rho_q6)``.
        fallback : bool
            Always False (complete grids always fire).
        """
        u = self._u
        if u is None:
            raise _unset(self.kind)
        x1, x2, x3, x4, x5 = _one(eps)
        pos, ori, q6 = self._systems
        try:
            rho_p = pos.rho_at(x1, u[0], x2, u[1])
            rho_o = ori.rho_at(x3, u[2], x4, u[3])
            rho_q = q6.rho_at(x5, u[4])
        except InputError:
            _abs_errors([[x1, x2, x3, x4, x5]])  # names the NaN component
            raise
        return (rho_p, rho_p, rho_o, rho_o, rho_q), False

    def with_universes(self, universes: ArrayLike) -> IndependentFuzzyRegulator:
        """Return a copy with universes ``universes`` (shape (5,), (m^2, m, 1, 1, rad))."""
        return dataclasses.replace(self, universes=check_universes(universes))


@dataclass(frozen=True, eq=False)
class UnifiedFuzzyRegulator:
    """ILCCfu: one zero-order Sugeno system over the five inputs, ``Theta = rho I``.

    Parameters
    ----------
    rules : UnifiedRules
        Table 4.
    universes : ndarray, shape (5,), or None
        Universe upper ends in (m^2, m, 1, 1, rad); None until set from a baseline execution.
    rho_min, rho_max : float
        Output range: the rule constants are the output set peaks; ``rho_max`` is the fallback.
    """

    rules: UnifiedRules
    universes: NDArray[np.float64] | None = None
    rho_min: float = 0.1
    rho_max: float = 0.9
    kind: str = field(default="fuzzy-unified", init=False)
    _system: SugenoSystem = field(init=False, repr=False, compare=False)
    _u: tuple[float, ...] | None = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check_range(self.rho_min, self.rho_max)
        object.__setattr__(self, "_system", SugenoSystem(self.rules, self.rho_min, self.rho_max))
        u = None if self.universes is None else check_universes(self.universes)
        object.__setattr__(self, "universes", u)
        object.__setattr__(self, "_u", None if u is None else tuple(u.tolist()))

    @property
    def rule_names(self) -> tuple[str, ...]:
        """``unified[n]`` per rule, n the rule number of the table."""
        return self.rules.rule_names

    def evaluate(self, eps: ArrayLike) -> RegulatorOutput:
        """Batch inference.

        Parameters
        ----------
        eps : array_like, shape (N, 5)
            Equivalent contour errors (signed; ``|eps|`` is used, clipped to the universes).

        Returns
        -------
        RegulatorOutput
            ``theta`` (N, 5) with equal columns; ``firing`` (N, R); ``fallback`` (N,).
        """
        u = _need(self.universes, self.kind)
        x = _abs_errors(eps)
        rho, firing, fallback = self._system.evaluate(x, u)
        return RegulatorOutput(
            theta=np.repeat(rho[:, None], N_COMPONENTS, axis=1), firing=firing, fallback=fallback
        )

    def evaluate_one(
        self, eps: Sequence[float] | NDArray[np.float64]
    ) -> tuple[tuple[float, ...], bool]:
        """Single-sample inference; equals a row of `evaluate`.

        Parameters
        ----------
        eps : sequence of float or ndarray, length 5
            Equivalent contour error of one sample (a list or an ndarray).

        Returns
        -------
        theta : tuple of 5 float
            ``(rho,) * 5``.
        fallback : bool
            True when no rule fired (then ``rho = rho_max``).
        """
        u = self._u
        if u is None:
            raise _unset(self.kind)
        x = _one(eps)
        try:
            rho, fallback = self._system.evaluate_one(x, u)
        except InputError:
            _abs_errors([x])  # names the NaN component
            raise
        return (rho, rho, rho, rho, rho), fallback

    def with_universes(self, universes: ArrayLike) -> UnifiedFuzzyRegulator:
        """Return a copy with universes ``universes`` (shape (5,), (m^2, m, 1, 1, rad))."""
        return dataclasses.replace(self, universes=check_universes(universes))
