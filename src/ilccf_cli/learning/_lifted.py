"""Lifted (whole-execution) learning matrices, the readable reference for small T (SPEC section 3).

Index convention. One execution has ``T`` samples: commands ``r(0) … r(T−1)``, lifted
``r = [r(0); …; r(T−1)]`` of length ``T m``; errors ``ε(1) … ε(T)``, lifted of length ``T p``
(``p`` error components, 5 or 6). ``J(k)`` (p, m) is the constraint Jacobian at sample ``k``,
``k = 1 … T``, passed as ``Js`` of shape (T, p, m) with ``Js[k−1] = J(k)``; ``Θ(k)`` is diagonal,
passed as ``thetas`` of shape (T, p) with ``thetas[k−1] = diag Θ(k)``.

Gain block ``l(k, i)`` maps ``ε(i)`` to ``r(k)``: lifted block row ``k``, block column ``i − 1``.
These functions build dense ``T m × T p`` matrices with plain loops and are meant for tests and
analysis; the online learners in ``_online`` compute the same products in O(n²) per sample.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ilccf_cli.errors import InputError
from ilccf_cli.learning._loops import DiscreteLoop


def _check_horizon(T: int) -> int:
    """Validate an execution length ``T >= 1`` (samples)."""
    if isinstance(T, bool) or not isinstance(T, int | np.integer) or T < 1:
        raise InputError(f"execution length T must be an integer >= 1 (samples), found {T!r}")
    return int(T)


def _check_schedule(
    loop: DiscreteLoop, Js: ArrayLike, thetas: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validate ``Js`` (T, p, m) and ``thetas`` (T, p) against ``loop``."""
    J_a = np.asarray(Js, dtype=float)
    th_a = np.asarray(thetas, dtype=float)
    m = loop.n_joints
    if J_a.ndim != 3 or J_a.shape[0] < 1 or J_a.shape[1] < 1 or J_a.shape[2] != m:
        raise InputError(f"Js must have shape (T, p, {m}) with T, p >= 1, found {J_a.shape}")
    T, p = J_a.shape[0], J_a.shape[1]
    if th_a.shape != (T, p):
        raise InputError(f"thetas must have shape (T, p) = ({T}, {p}), found {th_a.shape}")
    if not (np.all(np.isfinite(J_a)) and np.all(np.isfinite(th_a))):
        raise InputError("Js and thetas must be finite, found NaN or inf")
    return J_a, th_a


def lifted_markov(loop: DiscreteLoop, T: int) -> NDArray[np.float64]:
    """Return the lifted Toeplitz matrix ``P`` of the Markov parameters over ``T`` samples.

    Parameters
    ----------
    loop : DiscreteLoop
        The loop, ``m`` joints.
    T : int
        Samples per execution.

    Returns
    -------
    ndarray, shape (T m, T m)
        Block ``(k, i) = C A^{k−i} B`` for ``i <= k`` and zero above: block row ``k`` is
        ``y(k + 1)``, block column ``i`` is ``r(i)``, so ``y = P r`` from ``x(0) = 0``.
    """
    T = _check_horizon(T)
    m = loop.n_joints
    markov = np.empty((T, m, m))
    Ak_B = loop.B.copy()
    for s in range(T):
        markov[s] = loop.C @ Ak_B
        Ak_B = loop.A @ Ak_B
    P = np.zeros((T * m, T * m))
    for k in range(T):
        for i in range(k + 1):
            P[k * m : (k + 1) * m, i * m : (i + 1) * m] = markov[k - i]
    return P


def right_inverse(H: ArrayLike, rcond: float = 1e-8) -> NDArray[np.float64]:
    """Return the right inverse ``H⁺ = Hᵀ (H Hᵀ)⁻¹`` of a full-row-rank matrix.

    Parameters
    ----------
    H : array_like, shape (p, m)
        With ``p <= m``.
    rcond : float, optional
        Smallest accepted ratio of the smallest to the largest singular value of ``H``.

    Returns
    -------
    ndarray, shape (m, p)
        ``H⁺`` with ``H H⁺ = I``.

    Raises
    ------
    InputError
        If ``H`` is not 2-D, has more rows than columns, or loses row rank (the message reports
        the smallest and largest singular values).

    Notes
    -----
    Computed by a solve, not by forming ``H Hᵀ``: with ``Hᵀ = Q R`` (reduced QR),
    ``Hᵀ (H Hᵀ)⁻¹ = Q R⁻ᵀ``, one triangular solve. Solving with ``H Hᵀ`` squares the condition
    number: with the paper's gains ``C B`` spans 9e-5 … 0.13, ``cond(H Hᵀ)`` reaches 1e7 and
    ``H H⁺ = I`` would hold only to about 1e-9.
    """
    H_a = np.asarray(H, dtype=float)
    if H_a.ndim != 2 or H_a.size == 0:
        raise InputError(f"H must be a non-empty 2-D (p, m) matrix, found shape {H_a.shape}")
    p, m = H_a.shape
    if p > m:
        raise InputError(
            f"H must have no more rows than columns for a right inverse, found {p}×{m}"
        )
    if not np.all(np.isfinite(H_a)):
        raise InputError("H must be finite, found NaN or inf")
    sv = np.linalg.svd(H_a, compute_uv=False)
    if sv[0] == 0.0 or sv[-1] < rcond * sv[0]:
        raise InputError(
            f"H ({p}×{m}) loses row rank: smallest singular value {sv[-1]:.3g}, largest "
            f"{sv[0]:.3g} (ratio {sv[-1] / sv[0] if sv[0] else 0.0:.3g}, need >= {rcond:g})"
        )
    Q, R = np.linalg.qr(H_a.T)  # Hᵀ = Q R, Q (m, p), R (p, p)
    return Q @ scipy.linalg.solve_triangular(R, np.eye(p), trans="T")


def lifted_gains(
    loop: DiscreteLoop, Js: ArrayLike, thetas: ArrayLike, n_e: int | None = None
) -> NDArray[np.float64]:
    """Return the lifted learning gain ``L`` of SPEC eqs. (36)-(37), or its truncation ``L_Ne``.

    Parameters
    ----------
    loop : DiscreteLoop
        Design model, ``m`` joints.
    Js : array_like, shape (T, p, m)
        Constraint Jacobians, ``Js[k−1] = J(k)`` (error units per rad).
    thetas : array_like, shape (T, p)
        Convergence parameters, ``thetas[k−1] = diag Θ(k)`` (1).
    n_e : int or None, optional
        Window ``N_e`` (samples). None keeps all blocks; otherwise only blocks with
        ``k + 1 − i < n_e`` (row ``k`` keeps ``i = k + 2 − n_e … k + 1``) are kept, at their exact
        untruncated values, and the others are set to zero.

    Returns
    -------
    ndarray, shape (T m, T p)
        ``L``: block row ``k`` (``r(k)``), block column ``i − 1`` (``ε(i)``) holds

        - ``l(k, k+1) = H⁺(k+1) (Θ(k+1) − I)`` with ``H(k+1) = J(k+1) C B``,
        - ``l(k, i) = −H⁺(k+1) J(k+1) Σ_{α=i−1}^{k−1} C A^{k−α} B l(α, i)`` for ``i <= k``,

        and zeros above the block diagonal.

    Notes
    -----
    The plain triple loop of the formula, O(T³) block products: for small T only.
    """
    J_a, th_a = _check_schedule(loop, Js, thetas)
    T, p, m = J_a.shape
    if n_e is not None and (
        isinstance(n_e, bool) or not isinstance(n_e, int | np.integer) or n_e < 1
    ):
        raise InputError(f"n_e must be None or an integer >= 1 (samples), found {n_e!r}")
    markov = [loop.markov(s) for s in range(T)]
    CB = markov[0]
    # blocks[k][i] = l(k, i), i = 1 … k + 1
    blocks: list[dict[int, NDArray[np.float64]]] = []
    for k in range(T):
        J_next = J_a[k]  # J(k + 1)
        Hp = right_inverse(J_next @ CB)
        row = {k + 1: Hp @ (np.diag(th_a[k]) - np.eye(p))}
        for i in range(1, k + 1):
            acc = np.zeros((m, p))
            for alpha in range(i - 1, k):
                acc += markov[k - alpha] @ blocks[alpha][i]
            row[i] = -Hp @ J_next @ acc
        blocks.append(row)
    L = np.zeros((T * m, T * p))
    for k in range(T):
        for i, block in blocks[k].items():
            if n_e is None or k + 1 - i < n_e:
                L[k * m : (k + 1) * m, (i - 1) * p : i * p] = block
    return L


def error_transition(
    loop: DiscreteLoop, Js: ArrayLike, thetas: ArrayLike, L: ArrayLike
) -> NDArray[np.float64]:
    """Return the lifted error transition ``Q = I + Γ P L`` of eq. (31).

    Parameters
    ----------
    loop : DiscreteLoop
        The plant model used in ``P``.
    Js : array_like, shape (T, p, m)
        Constraint Jacobians, ``Γ = blockdiag(J(1) … J(T))``.
    thetas : array_like, shape (T, p)
        Convergence parameters (validated for shape only; ``Q`` does not use them).
    L : array_like, shape (T m, T p)
        Lifted learning gain.

    Returns
    -------
    ndarray, shape (T p, T p)
        ``ε_{j+1} = Q ε_j`` to first order; ``Q = blockdiag(Θ(1) … Θ(T))`` for the untruncated
        ``L`` on the same model.
    """
    J_a, _ = _check_schedule(loop, Js, thetas)
    T, p, m = J_a.shape
    L_a = np.asarray(L, dtype=float)
    if L_a.shape != (T * m, T * p):
        raise InputError(f"L must have shape (T m, T p) = ({T * m}, {T * p}), found {L_a.shape}")
    Gamma = scipy.linalg.block_diag(*J_a)
    P = lifted_markov(loop, T)
    return np.eye(T * p) + Gamma @ P @ L_a
