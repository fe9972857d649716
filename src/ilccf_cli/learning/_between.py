"""Learning laws that update between executions: joint-space ILC and norm-optimal ILC (issue 17).

Both need the whole execution j before they compute r_{j+1}; they run in the time between
executions, not sample by sample.

Joint-space ILC with a Q-filter (Bristow, Tharayil & Alleyne 2006). Per joint i, on the joint
tracking error e_i(k) = q_d,i(k) − y_i(k), k = 1..T, and the learnt correction
δr_j = r_j − q_d(0..T−1)::

    δr_{j+1} = Q (δr_j + L e_j)

``L`` is ``γ q^δ P̂_i⁻¹`` with ``P̂_i`` the R1 surrogate ``g z / (z² + a1 z + a2)`` of the joint's
loop (its inverse is the three-tap FIR ``(q + a1 + a2 q⁻¹) / g``, one sample ahead: relative
degree one), or the phase lead ``γ q^δ`` alone. ``Q`` is a zero-phase forward–backward
Butterworth (``|Q| = |B/A|²``, no phase), applied after the execution. With the LTI model
``e = e* − P δr`` the correction obeys ``δr_{j+1} = Q (1 − L P) δr_j + Q L e*``: every frequency
is learnt by the factor ``Q(e^{iω}) (1 − L(e^{iω}) P(e^{iω}))`` (:func:`joint_ilc_factor`), and the
error converges to ``e_∞ = (1 − P (1 − Q(1 − LP))⁻¹ Q L) e*``, not zero where ``Q < 1``.

Norm-optimal ILC (Amann, Owens & Rogers 1996). With ``G`` the lifted map from r(0..T−1) to the
chosen error at k = 1..T, ``W_e`` and ``W_Δ`` the weights::

    r_{j+1} = r_j + (Gᵀ W_e G + W_Δ)⁻¹ Gᵀ W_e e_j

which is the minimiser of ``‖e_j − G Δr‖²_{W_e} + ‖Δr‖²_{W_Δ}``. ``G = blockdiag(D(k)) · P`` with
``P`` the lifted Markov parameters ``C A^s B`` of the design loop and ``D(k)`` the output map of
sample k: the identity for the joint error, ``J(k)`` (the contour Jacobian at the measured
y(k)) for the contour error, which is ``e = −ε``. The solve is not dense: ``G`` is the lifted
form of the time-varying state-space system ``x(k+1) = A x(k) + B Δr(k)``, ``z(k) = D(k) C x(k)``
with ``x(0) = 0``, so the minimiser is the LQ tracking solution of a backward Riccati recursion
and a forward pass (:func:`norm_optimal_update`): O(T (n³ + n² p)) time and O(T n m) memory, linear
in T, exact (no iterative solver), where a dense solve of the (pT × pT) normal equations costs
O(p³ T³) and O(p² T²) (10752² doubles = 0.9 GB for the paper's T = 1792 and p = 6).
:func:`lifted_output_map` and :func:`norm_optimal_dense` are the readable lifted reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ilccf_cli.learning._loops import DiscreteLoop, joint_transfer

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


# --- joint-space ILC ----------------------------------------------------------------------------
def zero_phase(x: FloatArray, b: FloatArray | None, a: FloatArray | None) -> FloatArray:
    """Forward–backward filter each column of x (T, m) by b/a (``scipy.signal.filtfilt``).

    ``b`` None returns x (no Q). The odd extension at both ends (filtfilt's default padding)
    keeps a correction that does not end at zero from ringing at the ends; it is linear, so
    the lifted Q is a (T × T) matrix.
    """
    if b is None or a is None:
        return np.array(x, dtype=float)
    from scipy.signal import filtfilt  # noqa: PLC0415  (0.6 s import, only when learning)

    return np.asarray(filtfilt(b, a, x, axis=0), dtype=float)


@dataclass(frozen=True)
class JointILC:
    """Joint-space ILC ``δr_{j+1} = Q (δr_j + L e_j)`` per joint (module docstring).

    Parameters
    ----------
    surrogate : DiscreteLoop
        The R1 surrogate of the design loop (decoupled, two states per joint); its inverse is L.
    gamma : float
        Learning gain γ.
    lead : int
        Phase lead δ (samples) of L, ≥ 0.
    law : {"inverse", "lead"}
        ``L = γ q^δ P̂⁻¹`` or ``L = γ q^δ``.
    q_b, q_a : ndarray or None
        Butterworth coefficients of the forward pass of Q (None: no Q).
    """

    surrogate: DiscreteLoop
    gamma: float
    lead: int
    law: str
    q_b: FloatArray | None
    q_a: FloatArray | None

    def learning_filter(self, e: FloatArray) -> FloatArray:
        """``L e`` (T, m) for the joint errors e (T, m) at k = 1..T, row k the command r(k).

        e(0) = 0 (each execution starts at rest on the path start). The rows whose taps would
        reach past k = T (the last δ + 1 rows for the inverse, δ for the lead) are not learnt:
        a partial inverse there is a different operator whose lifted form grows from one
        iteration to the next at the end of the execution.
        """
        T, m = e.shape
        d = self.lead
        padded = np.zeros((T + d + 2, m))  # padded[k + 1] = e(k), k = 0..T + d
        padded[2 : T + 2] = e
        ahead = padded[d + 2 : d + 2 + T]  # e(k + 1 + δ)
        now = padded[d + 1 : d + 1 + T]  # e(k + δ)
        if self.law == "lead":
            out = self.gamma * now
            out[max(T - d + 1, 0) :] = 0.0  # e(k + δ) exists for k ≤ T − δ
            return out
        before = padded[d : d + T]  # e(k − 1 + δ)
        a1, a2, g = self.coefficients()
        out = self.gamma * (ahead + a1 * now + a2 * before) / g
        out[max(T - d - 1, 0) :] = 0.0  # e(k + 1 + δ) exists for k ≤ T − 1 − δ
        return out

    def coefficients(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Per joint (m,) each: a1, a2 and g of the surrogate ``g z / (z² + a1 z + a2)``."""
        m = self.surrogate.n_joints
        a1, a2, g = np.empty(m), np.empty(m), np.empty(m)
        for j in range(m):
            num, den = joint_transfer(self.surrogate, j)
            a1[j], a2[j], g[j] = den[1], den[2], num[0] + num[1]
        return a1, a2, g

    def update(self, r: FloatArray, r_desired: FloatArray, e: FloatArray) -> FloatArray:
        """Return r_{j+1} (T, m) from r_j (T, m), q_d(0..T−1) (T, m) and e_j (T, m) at k = 1..T."""
        correction = r - r_desired + self.learning_filter(e)
        return np.asarray(r_desired + zero_phase(correction, self.q_b, self.q_a), dtype=float)

    def response(self, w: FloatArray, joint: int) -> tuple[ComplexArray, FloatArray]:
        """``L(e^{iω})`` (complex) and ``|Q(e^{iω})|`` of one joint on the grid w (rad/sample)."""
        z = np.exp(1j * np.asarray(w, dtype=float))
        L = self.gamma * z**self.lead
        if self.law == "inverse":
            a1, a2, g = self.coefficients()
            L = L * (z + a1[joint] + a2[joint] / z) / g[joint]
        out: ComplexArray = np.asarray(L, dtype=np.complex128)
        if self.q_b is None or self.q_a is None:
            return out, np.ones(len(w), dtype=np.float64)
        zi = 1.0 / z
        B = np.polyval(self.q_b[::-1], zi)
        A = np.polyval(self.q_a[::-1], zi)
        return out, np.asarray(np.abs(B / A) ** 2, dtype=np.float64)


def joint_ilc_factor(L: ComplexArray, Q: FloatArray, P: ComplexArray) -> FloatArray:
    """The closed-form per-iteration factor ``|Q (1 − L P)|`` on a frequency grid."""
    return np.asarray(np.abs(Q * (1.0 - L * P)), dtype=float)


# --- norm-optimal ILC ---------------------------------------------------------------------------
def norm_optimal_update(
    A: FloatArray,
    B: FloatArray,
    D: FloatArray,
    e: FloatArray,
    w_e: FloatArray,
    w_delta: float,
) -> FloatArray:
    """The norm-optimal step ``Δr = (Gᵀ W_e G + W_Δ)⁻¹ Gᵀ W_e e`` by an LQ (Riccati) solve.

    Parameters
    ----------
    A, B : ndarray, shapes (n, n), (n, m)
        The design model ``x(k+1) = A x(k) + B Δr(k)``, x(0) = 0.
    D : ndarray, shape (T, p, n)
        Output map of each sample: ``z(k) = D[k − 1] x(k)``, k = 1..T (``J(k) C`` or ``C``).
    e : ndarray, shape (T, p)
        The error to remove at k = 1..T (``q_d − y`` or ``−ε``).
    w_e : ndarray, shape (p,)
        Diagonal of the error weight (per component, the same at every sample).
    w_delta : float
        ``W_Δ = w_delta I``, ≥ 0 (0: the exact inverse when ``D C B`` is square and nonsingular).

    Returns
    -------
    ndarray, shape (T, m)
        Δr(0..T−1), rad.

    Notes
    -----
    Cost ``Σ_k (e(k) − z(k))ᵀ W (e(k) − z(k)) + Σ_k Δr(k)ᵀ W_Δ Δr(k)``; value function
    ``xᵀ S_k x − 2 s_kᵀ x``: ``S_T = D_Tᵀ W D_T``, ``s_T = D_Tᵀ W e_T`` and backwards
    ``K_k = (W_Δ + Bᵀ S_{k+1} B)⁻¹ Bᵀ S_{k+1} A``, ``S_k = D_kᵀ W D_k + Aᵀ S_{k+1} (A − B K_k)``,
    ``s_k = D_kᵀ W e_k + (A − B K_k)ᵀ s_{k+1}``; forwards
    ``Δr(k) = −K_k x(k) + (W_Δ + Bᵀ S_{k+1} B)⁻¹ Bᵀ s_{k+1}``. S is symmetrised at each step.
    """
    T, p, n = D.shape
    m = B.shape[1]
    W = np.asarray(w_e, dtype=float)
    R = w_delta * np.eye(m)
    K = np.empty((T, m, n))
    F = np.empty((T, m, n))  # M_k⁻¹ Bᵀ, the feedforward map of s_{k+1}
    s_next = np.empty((T, n))
    S = D[T - 1].T @ (W[:, None] * D[T - 1])
    s = D[T - 1].T @ (W * e[T - 1])
    for k in range(T - 1, -1, -1):  # k = T−1..0: the command r(k) and its output sample k + 1
        BS = B.T @ S
        M = R + BS @ B
        sol = np.linalg.solve(M, np.hstack([BS @ A, B.T]))
        K[k], F[k] = sol[:, :n], sol[:, n:]
        s_next[k] = s
        if k == 0:
            break
        Acl = A - B @ K[k]
        Dk = D[k - 1]
        S = Dk.T @ (W[:, None] * Dk) + A.T @ S @ Acl
        S = 0.5 * (S + S.T)
        s = Dk.T @ (W * e[k - 1]) + Acl.T @ s
    x = np.zeros(n)
    dr = np.empty((T, m))
    for k in range(T):
        dr[k] = F[k] @ s_next[k] - K[k] @ x
        x = A @ x + B @ dr[k]
    return dr


def lifted_output_map(A: FloatArray, B: FloatArray, D: FloatArray) -> FloatArray:
    """The lifted ``G`` (T p, T m): block (k, i) = ``D[k] A^{k−i} B``, i ≤ k (the reference)."""
    T, p, n = D.shape
    m = B.shape[1]
    markov = np.empty((T, n, m))  # A^s B
    markov[0] = B
    for s in range(1, T):
        markov[s] = A @ markov[s - 1]
    G = np.zeros((T * p, T * m))
    for k in range(T):
        for i in range(k + 1):
            G[k * p : (k + 1) * p, i * m : (i + 1) * m] = D[k] @ markov[k - i]
    return G


def norm_optimal_dense(G: FloatArray, e: FloatArray, w_e: FloatArray, w_delta: float) -> FloatArray:
    """``(Gᵀ W_e G + W_Δ)⁻¹ Gᵀ W_e e`` by a dense solve, e (T, p) → Δr (T, m) (reference)."""
    T, p = e.shape
    m = G.shape[1] // T
    W = np.tile(np.asarray(w_e, dtype=float), T)
    H = G.T @ (W[:, None] * G) + w_delta * np.eye(T * m)
    return np.asarray(np.linalg.solve(H, G.T @ (W * e.ravel())).reshape(T, m), dtype=float)


def norm_optimal_iteration_matrix(G: FloatArray, w_e: FloatArray, w_delta: float) -> FloatArray:
    """The lifted error iteration matrix ``I − G (Gᵀ W_e G + W_Δ)⁻¹ Gᵀ W_e`` (T p, T p)."""
    Tp = G.shape[0]
    p = len(w_e)
    W = np.tile(np.asarray(w_e, dtype=float), Tp // p)
    H = G.T @ (W[:, None] * G) + w_delta * np.eye(G.shape[1])
    return np.eye(Tp) - G @ np.linalg.solve(H, G.T * W)


def norm_optimal_spectrum(markov: FloatArray, w_e: float, w_delta: float) -> FloatArray:
    """Eigenvalues (T,) of one joint's ``I − G (w_e GᵀG + w_Δ)⁻¹ w_e Gᵀ``, ascending.

    ``G`` is the (T × T) lower-triangular Toeplitz matrix of the joint's Markov parameters
    ``markov`` (T,). With scalar weights the matrix is ``w_Δ (w_e G Gᵀ + w_Δ)⁻¹``, symmetric, so
    its eigenvalues are ``w_Δ / (w_e σ_i² + w_Δ)`` from the singular values σ_i of G: all in
    (0, 1] for w_Δ > 0 (monotone convergence in the 2-norm for the model), 1 where G has
    no gain.
    """
    from scipy.linalg import toeplitz  # noqa: PLC0415

    T = len(markov)
    G = toeplitz(markov, np.zeros(T))
    sigma = np.linalg.svd(G, compute_uv=False)
    return np.sort(w_delta / (w_e * sigma**2 + w_delta))


def loop_with_filter(loop: DiscreteLoop, b: FloatArray, a: FloatArray) -> DiscreteLoop:
    """The loop followed on each output by the filter b(z⁻¹)/a(z⁻¹) (order 1 or 2, a[0] = 1).

    State ``[x; x_f]`` with the filter in direct form II transposed per joint; the output is the
    filtered y, ``y_f(k) = b0 y(k) + x_f,1(k)``, so ``C_f = [b0 C, E1]``.
    """
    A, B, C = loop.A, loop.B, loop.C
    n, m = loop.n_states, loop.n_joints
    order = len(a) - 1
    nf = order * m
    # DF-II transposed: y_f = b0 u + z1; z_i' = b_i u + z_{i+1} − a_i y_f (z_{order+1} = 0)
    Af = np.zeros((nf, nf))
    Bf = np.zeros((nf, m))
    I = np.eye(m)
    for i in range(order):
        rows = slice(i * m, (i + 1) * m)
        Af[rows, 0:m] -= a[i + 1] * I
        if i + 1 < order:
            Af[rows, (i + 1) * m : (i + 2) * m] += I
        Bf[rows] = (b[i + 1] - a[i + 1] * b[0]) * I
    Cf = np.zeros((m, nf))
    Cf[:, :m] = I
    # the filter input is y(k) = C x(k): z(k+1) = Af z(k) + Bf C x(k)
    A_aug = np.block([[A, np.zeros((n, nf))], [Bf @ C, Af]])
    B_aug = np.vstack([B, np.zeros((nf, m))])
    C_aug = np.hstack([b[0] * C, Cf])
    return DiscreteLoop(A=A_aug, B=B_aug, C=C_aug, ts=loop.ts, name=f"filtered({loop.name})")


@dataclass(frozen=True)
class NormOptimal:
    """Norm-optimal ILC on the joint error or the contour error (module docstring).

    Parameters
    ----------
    loop : DiscreteLoop
        The design model from r to the learning measurement (the closed loop, followed by the
        learning measurement's low-pass filter when there is one).
    output : {"joint", "contour"}
        The error the update minimises.
    w_e : ndarray, shape (p,)
        Error weight per component (m joints, or the six contour components).
    w_delta : float
        ``W_Δ = w_delta I``.
    """

    loop: DiscreteLoop
    output: str
    w_e: FloatArray
    w_delta: float

    def update(self, e: FloatArray, J: FloatArray | None = None) -> FloatArray:
        """Δr (T, m) from the error e (T, p) at k = 1..T and, for the contour, J (T, p, m)."""
        C = self.loop.C
        T = len(e)
        if self.output == "joint":
            D = np.broadcast_to(C, (T, *C.shape))
        else:
            if J is None:
                raise ValueError("the contour output needs the Jacobians J (T, p, m)")
            D = J @ C
        return norm_optimal_update(self.loop.A, self.loop.B, D, e, self.w_e, self.w_delta)
