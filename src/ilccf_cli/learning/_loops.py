"""Discrete closed-loop models of the PD-controlled joints (SPEC section 1, eqs. (4)-(5)).

Conventions. ``m`` joints, state ``n = 2 m`` ordered ``x = [q; q̇]`` (the surrogate keeps the
output in the first ``m`` states too), signals shaped ``(samples, components)``, sample time
``ts`` in seconds, gains ``Kp`` (1/s²) and ``Kd`` (1/s) diagonal, given as 1-D arrays of length m.

Three models of the same loop ``q̈ = Kp (r − q) − Kd q̇`` are offered:

- :func:`zoh_loop`, the paper's design model: the continuous loop with ``r`` held (ZOH);
- :func:`sampled_data_loop`, the exact model of a digital servo that holds the acceleration
  between its ticks (sampling zero at exactly −1 for one tick per sample);
- :func:`surrogate_loop`, R1: the sampling zero moved to the origin with the DC gain kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ilccf_cli.errors import InputError


@dataclass(frozen=True, eq=False)
class DiscreteLoop:
    """Linear discrete closed loop ``x(k+1) = A x(k) + B r(k)``, ``y(k) = C x(k)``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        State transition over one learning sample.
    B : ndarray, shape (n, m)
        Input matrix of the command ``r`` (rad), held over the sample.
    C : ndarray, shape (m, n)
        Output matrix; ``y`` are the joint positions (rad).
    ts : float
        Learning sample time (s), > 0.
    name : str
        Which model this is (``"zoh"``, ``"sampled-data"``, ``"surrogate(zoh)"``, ...).

    Notes
    -----
    The arrays are copied and made read-only, so a loop is immutable. Two loops compare equal
    only if they are the same object.
    """

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    ts: float
    name: str

    def __post_init__(self) -> None:
        A = _readonly(self.A, "A")
        B = _readonly(self.B, "B")
        C = _readonly(self.C, "C")
        if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
            raise InputError(
                f"loop {self.name!r}: A must be a square (n, n) matrix, found {A.shape}"
            )
        n = A.shape[0]
        if B.ndim != 2 or B.shape[0] != n or B.shape[1] == 0:
            raise InputError(f"loop {self.name!r}: B must be ({n}, m), found {B.shape}")
        m = B.shape[1]
        if C.shape != (m, n):
            raise InputError(f"loop {self.name!r}: C must be ({m}, {n}), found {C.shape}")
        ts = float(self.ts)
        if not np.isfinite(ts) or ts <= 0.0:
            raise InputError(
                f"loop {self.name!r}: ts must be a positive time in s, found {self.ts}"
            )
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "ts", ts)

    @property
    def n_states(self) -> int:
        """Number of states ``n``."""
        return int(self.A.shape[0])

    @property
    def n_joints(self) -> int:
        """Number of inputs and outputs ``m`` (joints)."""
        return int(self.B.shape[1])

    def markov(self, s: int) -> NDArray[np.float64]:
        """Return the Markov parameter ``C A^s B``.

        Parameters
        ----------
        s : int
            Lag in samples, ``s >= 0``.

        Returns
        -------
        ndarray, shape (m, m)
            Response of ``y(k + s + 1)`` to a unit command ``r(k)`` (rad/rad).
        """
        if isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0:
            raise InputError(f"markov: lag s must be an integer >= 0, found {s!r}")
        return self.C @ np.linalg.matrix_power(self.A, int(s)) @ self.B


def _readonly(a: ArrayLike, what: str) -> NDArray[np.float64]:
    """Return a read-only float copy of ``a``; raise InputError if it is not finite."""
    out = np.array(a, dtype=float, copy=True)
    if not np.all(np.isfinite(out)):
        raise InputError(f"{what} must be finite, found NaN or inf")
    out.setflags(write=False)
    return out


def _gains(kp: ArrayLike, kd: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validate diagonal gains given as 1-D arrays of equal length ``m``."""
    kp_a = np.asarray(kp, dtype=float)
    kd_a = np.asarray(kd, dtype=float)
    if kp_a.ndim != 1 or kp_a.size == 0:
        raise InputError(f"Kp must be a 1-D array of m gains (1/s²), found shape {kp_a.shape}")
    if kd_a.shape != kp_a.shape:
        raise InputError(f"Kd must have the shape of Kp {kp_a.shape}, found {kd_a.shape}")
    if not np.all(np.isfinite(kp_a)) or np.any(kp_a <= 0.0):
        raise InputError(f"Kp must be finite and > 0 (1/s²), found {kp_a.tolist()}")
    if not np.all(np.isfinite(kd_a)) or np.any(kd_a < 0.0):
        raise InputError(f"Kd must be finite and >= 0 (1/s), found {kd_a.tolist()}")
    return kp_a, kd_a


def _sample_time(ts: float) -> float:
    """Validate a positive, finite sample time (s)."""
    ts_f = float(ts)
    if not np.isfinite(ts_f) or ts_f <= 0.0:
        raise InputError(f"sample time ts must be a positive number of seconds, found {ts!r}")
    return ts_f


def continuous_loop(
    kp: ArrayLike, kd: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return the continuous closed loop (4) ``ẋ = Ac x + Bc r`` with ``x = [q; q̇]``.

    Parameters
    ----------
    kp, kd : array_like, shape (m,)
        Diagonal PD gains (1/s², 1/s).

    Returns
    -------
    Ac : ndarray, shape (2m, 2m)
        ``[[0, I], [−Kp, −Kd]]``.
    Bc : ndarray, shape (2m, m)
        ``[[0], [Kp]]``.
    """
    kp_a, kd_a = _gains(kp, kd)
    m = kp_a.size
    Ac = np.zeros((2 * m, 2 * m))
    Ac[:m, m:] = np.eye(m)
    Ac[m:, :m] = -np.diag(kp_a)
    Ac[m:, m:] = -np.diag(kd_a)
    Bc = np.zeros((2 * m, m))
    Bc[m:, :] = np.diag(kp_a)
    return Ac, Bc


def zoh_loop(kp: ArrayLike, kd: ArrayLike, ts: float) -> DiscreteLoop:
    """Return the paper's design model (5): the continuous loop (4) discretised with ZOH on ``r``.

    Parameters
    ----------
    kp, kd : array_like, shape (m,)
        Diagonal PD gains (1/s², 1/s).
    ts : float
        Sample time (s).

    Returns
    -------
    DiscreteLoop
        ``A = e^{Ac ts}``, ``B = ∫_0^ts e^{Ac s} ds Bc``, ``C = [I, 0]``, named ``"zoh"``;
        computed as the exponential of the augmented matrix ``[[Ac, Bc], [0, 0]] ts``.
    """
    ts_f = _sample_time(ts)
    Ac, Bc = continuous_loop(kp, kd)
    n, m = Bc.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = Ac * ts_f
    aug[:n, n:] = Bc * ts_f
    E = scipy.linalg.expm(aug)
    C = np.hstack([np.eye(m), np.zeros((m, m))])
    return DiscreteLoop(A=E[:n, :n], B=E[:n, n:], C=C, ts=ts_f, name="zoh")


def sampled_data_loop(
    kp: ArrayLike, kd: ArrayLike, ts: float, servo_ticks: int = 1
) -> DiscreteLoop:
    """Return the exact model of a digital servo running ``servo_ticks`` ticks per learning sample.

    Every tick ``h = ts / servo_ticks`` the servo samples ``q, q̇``, computes
    ``u = Kp (r − q) − Kd q̇`` and holds the acceleration ``q̈ = u`` until the next tick (a
    perfectly linearised rigid body under held torque); ``r`` is held over the learning sample.

    Parameters
    ----------
    kp, kd : array_like, shape (m,)
        Diagonal PD gains (1/s², 1/s).
    ts : float
        Learning sample time (s).
    servo_ticks : int, optional
        Servo ticks per learning sample, >= 1 (default 1: servo on the learning clock).

    Returns
    -------
    DiscreteLoop
        Named ``"sampled-data"`` (``"sampled-data/<ticks>"`` for more than one tick), state
        ``[q; q̇]``. One tick is ``q⁺ = q + h q̇ + h²/2 u``, ``q̇⁺ = q̇ + h u``; the ticks are
        composed exactly, ``A = A_h^N``, ``B = Σ_{j<N} A_h^j B_h``.
    """
    ts_f = _sample_time(ts)
    if isinstance(servo_ticks, bool) or not isinstance(servo_ticks, int | np.integer):
        raise InputError(f"servo_ticks must be an integer >= 1, found {servo_ticks!r}")
    if servo_ticks < 1:
        raise InputError(f"servo_ticks must be an integer >= 1, found {servo_ticks}")
    kp_a, kd_a = _gains(kp, kd)
    m = kp_a.size
    n = 2 * m
    h = ts_f / int(servo_ticks)
    Kp, Kd, eye = np.diag(kp_a), np.diag(kd_a), np.eye(m)
    # x⁺ = x + [h q̇ + h²/2 u; h u] with u = Kp r − Kp q − Kd q̇
    Ah = np.block([[eye - h * h / 2 * Kp, h * eye - h * h / 2 * Kd], [-h * Kp, eye - h * Kd]])
    Bh = np.vstack([h * h / 2 * Kp, h * Kp])
    # [[Ah, Bh], [0, I]]^N = [[Ah^N, Σ_{j<N} Ah^j Bh], [0, I]]
    aug = np.eye(n + m)
    aug[:n, :n] = Ah
    aug[:n, n:] = Bh
    E = np.linalg.matrix_power(aug, int(servo_ticks))
    C = np.hstack([eye, np.zeros((m, m))])
    name = "sampled-data" if servo_ticks == 1 else f"sampled-data/{int(servo_ticks)}"
    return DiscreteLoop(A=E[:n, :n], B=E[:n, n:], C=C, ts=ts_f, name=name)


def _joint_indices(loop: DiscreteLoop, joint: int) -> NDArray[np.intp]:
    """Return the state indices ``(joint, m + joint)`` of one joint, after checking decoupling.

    Raises InputError when the loop is not ``n = 2 m`` or when joint ``joint``'s two states are
    driven by other states or other joints' outputs read them (relative tolerance 1e-12).
    """
    m, n = loop.n_joints, loop.n_states
    if isinstance(joint, bool) or not isinstance(joint, int | np.integer):
        raise InputError(f"joint must be an integer index, found {joint!r}")
    if not 0 <= joint < m:
        raise InputError(f"joint must be in 0..{m - 1} for loop {loop.name!r}, found {joint}")
    if n != 2 * m:
        raise InputError(
            f"loop {loop.name!r}: expected 2 states per joint (n = {2 * m}), found n = {n}"
        )
    idx = np.array([joint, m + joint])
    others = np.setdiff1d(np.arange(n), idx)
    scale = max(float(np.abs(loop.A).max()), 1.0)
    coupled_a = np.abs(loop.A[np.ix_(idx, others)]).max(initial=0.0)
    coupled_c = np.abs(loop.C[joint, others]).max(initial=0.0)
    if coupled_a > 1e-12 * scale or coupled_c > 1e-12 * float(np.abs(loop.C).max()):
        raise InputError(
            f"loop {loop.name!r}: joint {joint} is not decoupled (states {idx.tolist()} couple to "
            f"other states by {max(coupled_a, coupled_c):.3g}); expected diagonal gains"
        )
    return idx


def joint_transfer(
    loop: DiscreteLoop, joint: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return the transfer function ``y_joint / r_joint`` of one joint.

    Parameters
    ----------
    loop : DiscreteLoop
        A loop with two states per joint, joint ``j`` at states ``(j, m + j)``.
    joint : int
        Joint index, 0-based.

    Returns
    -------
    num : ndarray, shape (2,)
        ``(b1, b2)`` of ``b1 z + b2`` (rad/rad).
    den : ndarray, shape (3,)
        ``(1, a1, a2)`` of ``z² + a1 z + a2``.

    Notes
    -----
    The decoupling is checked from the matrices (InputError otherwise); then, with the 2-state
    block ``(a, b, c)`` of the joint, ``c (zI − a)⁻¹ b = (c b z + c adj(−a) b) / det(zI − a)``.
    """
    idx = _joint_indices(loop, joint)
    a = loop.A[np.ix_(idx, idx)]
    b = loop.B[idx, joint]
    c = loop.C[joint, idx]
    adj_minus_a = np.array([[-a[1, 1], a[0, 1]], [a[1, 0], -a[0, 0]]])
    num = np.array([c @ b, c @ adj_minus_a @ b])
    den = np.array([1.0, -np.trace(a), np.linalg.det(a)])
    return num, den


def discrete_zeros(loop: DiscreteLoop) -> NDArray[np.float64]:
    """Return the finite zero of each joint's transfer ``(b1 z + b2)/(z² + a1 z + a2)``.

    Parameters
    ----------
    loop : DiscreteLoop
        A decoupled loop with two states per joint.

    Returns
    -------
    ndarray, shape (m,)
        ``−b2 / b1`` per joint: about −0.99967 on joint 1 for the ZOH loop at 1 ms, −1 for the
        one-tick sampled-data loop, 0 for a surrogate.
    """
    zeros = np.empty(loop.n_joints)
    for j in range(loop.n_joints):
        num, _ = joint_transfer(loop, j)
        if abs(num[0]) <= 1e-14 * max(abs(num[1]), 1e-300):
            raise InputError(
                f"loop {loop.name!r}: joint {j} has relative degree 2 (C B = {num[0]:.3g}), "
                "no finite zero"
            )
        zeros[j] = -num[1] / num[0]
    return zeros


def surrogate_loop(loop: DiscreteLoop) -> DiscreteLoop:
    """Return the R1 surrogate: each joint's sampling zero moved to the origin, DC gain kept.

    Per joint ``(b1 z + b2)/(z² + a1 z + a2)`` becomes ``(b1 + b2) z/(z² + a1 z + a2)``,
    realised in observable canonical form ``a = [[−a1, 1], [−a2, 0]]``, ``b = [b1 + b2; 0]``,
    ``c = [1, 0]`` and assembled block-diagonally with the state ordered like the base,
    ``x = [x1 (all joints); x2 (all joints)]``, so ``C = [I, 0]`` and ``y = x1``.

    Parameters
    ----------
    loop : DiscreteLoop
        A decoupled loop with two states per joint.

    Returns
    -------
    DiscreteLoop
        Same poles and DC gain, ``C B = diag(b1 + b2)``, inverse FIR; named
        ``"surrogate(<base name>)"``.
    """
    m = loop.n_joints
    a1 = np.empty(m)
    a2 = np.empty(m)
    g = np.empty(m)
    for j in range(m):
        num, den = joint_transfer(loop, j)
        a1[j], a2[j] = den[1], den[2]
        g[j] = num[0] + num[1]
    A = np.zeros((2 * m, 2 * m))
    A[:m, :m] = -np.diag(a1)
    A[:m, m:] = np.eye(m)
    A[m:, :m] = -np.diag(a2)
    B = np.zeros((2 * m, m))
    B[:m, :] = np.diag(g)
    C = np.hstack([np.eye(m), np.zeros((m, m))])
    return DiscreteLoop(A=A, B=B, C=C, ts=loop.ts, name=f"surrogate({loop.name})")


def natural_frequency_damping(
    kp: ArrayLike, kd: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Return the natural frequency and damping ratio of each joint's continuous loop (4).

    Parameters
    ----------
    kp, kd : array_like, shape (m,)
        Diagonal PD gains (1/s², 1/s).

    Returns
    -------
    wn : ndarray, shape (m,)
        ``sqrt(Kp)`` (rad/s).
    zeta : ndarray, shape (m,)
        ``Kd / (2 sqrt(Kp))`` (1); about 0.037 on joint 1 with the paper's gains.
    """
    kp_a, kd_a = _gains(kp, kd)
    wn = np.sqrt(kp_a)
    return wn, kd_a / (2.0 * wn)
