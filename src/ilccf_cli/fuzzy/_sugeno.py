"""Zero-order Sugeno inference of ILCCfu (Section 3.3, equations (52)-(53)).

Rule strength ``w_n`` = product (52) of the memberships of the inputs the rule names (an input
marked don't care contributes 1); output ``rho = sum_n w_n c_n / sum_n w_n`` (53), ``c_n`` the
peak of the rule's output label (0.1, 0.3, 0.5, 0.7, 0.9 for the paper's range). Where no rule
fires (``sum_n w_n = 0``) the output is ``rho_max``, the conservative end, and the sample is
flagged.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ilccf_cli.errors import InputError
from ilccf_cli.fuzzy._membership import N_LABELS, active_sets, input_memberships, output_peaks
from ilccf_cli.fuzzy._tables import DONT_CARE, INPUT_NAMES, UnifiedRules

N_INPUTS = len(INPUT_NAMES)


def sugeno_firing(
    memberships: NDArray[np.float64], antecedents: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Rule strengths by the product t-norm (52), don't-care inputs contributing 1.

    Parameters
    ----------
    memberships : ndarray, shape (N, 5, 5)
        ``memberships[n, i, j]``: membership of input i of sample n in label j.
    antecedents : ndarray of int, shape (R, 5)
        Label index per rule and input, ``DONT_CARE`` (-1) where the rule names no label.

    Returns
    -------
    firing : ndarray, shape (N, R)
    """
    n = memberships.shape[0]
    extended = np.concatenate([memberships, np.ones((n, N_INPUTS, 1))], axis=2)
    index = np.where(antecedents == DONT_CARE, N_LABELS, antecedents)  # (R, 5)
    gathered = extended[:, np.arange(N_INPUTS)[None, :], index]  # (N, R, 5)
    return gathered.prod(axis=2)


def weighted_average(
    firing: NDArray[np.float64], constants: NDArray[np.float64], fallback_value: float
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Weighted-average defuzzification (53) with a fallback where no rule fires.

    Parameters
    ----------
    firing : ndarray, shape (N, R)
        Rule strengths.
    constants : ndarray, shape (R,)
        Rule consequents ``c_n``.
    fallback_value : float
        Output where ``sum_n w_n = 0``.

    Returns
    -------
    rho : ndarray, shape (N,)
    fallback : ndarray of bool, shape (N,)
        True where no rule fired.
    """
    total = firing.sum(axis=1)
    fallback = total == 0.0
    rho = np.full(total.shape, float(fallback_value))
    np.divide(firing @ constants, total, out=rho, where=~fallback)
    return rho, fallback


def _in_cell(term: int, cell: tuple[int, ...]) -> bool:
    """Whether term ``N_LABELS * input + label`` names one of the two active labels of its input."""
    k, label = divmod(term, N_LABELS)
    return 0 <= label - cell[k] <= 1


@dataclass(frozen=True)
class SugenoSystem:
    """The unified zero-order Sugeno system of ILCCfu.

    Parameters
    ----------
    rules : UnifiedRules
        Rule base over the five inputs.
    rho_min, rho_max : float
        Output range; the constants are the output set peaks, ``rho_max`` is the fallback.
    """

    rules: UnifiedRules
    rho_min: float = 0.1
    rho_max: float = 0.9
    _terms: tuple[tuple[int, ...], ...] = field(init=False, repr=False, compare=False)
    _constants: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _candidates: dict[tuple[int, ...], tuple[tuple[tuple[int, ...], float], ...]] = field(
        init=False, repr=False, compare=False, default_factory=dict
    )

    def __post_init__(self) -> None:
        if not 0.0 < self.rho_min < self.rho_max < 1.0:
            raise InputError(
                f"output range must satisfy 0 < rho_min < rho_max < 1; "
                f"found [{self.rho_min}, {self.rho_max}]"
            )
        terms = tuple(
            tuple(N_LABELS * i + int(label) for i, label in enumerate(row) if label != DONT_CARE)
            for row in self.rules.antecedents
        )
        object.__setattr__(self, "_terms", terms)
        object.__setattr__(self, "_constants", tuple(self.constants.tolist()))

    @property
    def constants(self) -> NDArray[np.float64]:
        """Consequent constants ``c_n``, shape (R,)."""
        return output_peaks(self.rho_min, self.rho_max)[self.rules.consequents]

    def evaluate(
        self, x: NDArray[np.float64], universes: Sequence[float] | NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """Batch inference.

        Parameters
        ----------
        x : ndarray, shape (N, 5)
            Input errors (sign ignored), columns in ``INPUT_NAMES`` order.
        universes : sequence of float, length 5
            Universe upper ends, > 0.

        Returns
        -------
        rho : ndarray, shape (N,)
        firing : ndarray, shape (N, R)
        fallback : ndarray of bool, shape (N,)
            True where no rule fired (``rho = rho_max`` there).
        """
        mu = np.stack([input_memberships(x[:, i], universes[i]) for i in range(N_INPUTS)], axis=1)
        firing = sugeno_firing(mu, self.rules.antecedents)
        rho, fallback = weighted_average(firing, self.constants, self.rho_max)
        return rho, firing, fallback

    def evaluate_one(self, x: Sequence[float], universes: Sequence[float]) -> tuple[float, bool]:
        """Single-sample inference on plain floats; equals `evaluate` on one row.

        Parameters
        ----------
        x : sequence of float, length 5
            Input errors (sign ignored).
        universes : sequence of float, length 5
            Universe upper ends, > 0.

        Returns
        -------
        rho : float
        fallback : bool
            True when no rule fired (then ``rho = rho_max``).
        """
        mu = [0.0] * (N_LABELS * N_INPUTS)
        cell = []
        for k in range(N_INPUTS):
            i, f = active_sets(x[k], universes[k])
            mu[N_LABELS * k + i] = 1.0 - f
            mu[N_LABELS * k + i + 1] = f
            cell.append(i)
        num = 0.0
        den = 0.0
        for terms, c in self._rules_in(tuple(cell)):
            w = 1.0
            for t in terms:
                w *= mu[t]
            num += w * c
            den += w
        if den == 0.0:
            return self.rho_max, True
        return num / den, False

    def _rules_in(self, cell: tuple[int, ...]) -> tuple[tuple[tuple[int, ...], float], ...]:
        """The rules (terms, constant), in table order, that can fire in a cell of the inputs.

        In cell ``(i_1 … i_5)`` (the lower active label of each input) only labels ``i_k`` and
        ``i_k + 1`` have a non-zero membership; any other rule has strength exactly 0 and adds
        exactly 0 to both sums of (53), so leaving it out changes no bit. Cached per cell.
        """
        rules = self._candidates.get(cell)
        if rules is None:
            rules = tuple(
                (terms, c)
                for terms, c in zip(self._terms, self._constants, strict=True)
                if all(_in_cell(t, cell) for t in terms)
            )
            self._candidates[cell] = rules
        return rules
