"""Convergence analysis of a learning design per joint: frequency factor, lifted matrix, noise.

The model. With a square ``H = J C B`` (the robust design) the learning law is exactly
``Δr = P̂⁻¹ Γ⁻¹ (Θ − I) ε`` with ``P̂`` the design loop, diagonal in the joints: each joint learns
through its own scalar filter, the inverse of its design loop (SPEC §3). With the five-component
``H⁺`` of the paper's design the law is the same per joint when ``J`` is square and close to it
otherwise; this module takes the per-joint view in every case (as SPEC F1 does: "on the joint-1
loop alone"). One learning iteration of joint ``i`` maps its error ``e_j`` (the part that the
learning acts on) to

    e_{j+1} = Q · (1 − (1 − ρ) · F · H · X · G) · e_j                                    (*)

- ``H(z) = z P(z) = Σ_s h_s z^{−s}``, ``h_s = C A^s B``: the true loop with its one-sample delay
  taken out (lifted: the Toeplitz matrix ``P`` of ``learning.lifted_markov``, ``y(1..N)`` from
  ``r(0..N−1)``);
- ``G(z) = Σ_s g_s z^{−s}``: the learning filter of the design, ``g`` the convolution inverse of
  the design loop's Markov sequence (eqs. (36)-(37) for Θ = ρ I) truncated at ``N_e`` (F1), so
  ``H G = 1`` when the plant is the design model and nothing is truncated;
- ``F``: the measurement filter on the learning signal (F4); ``X``: an optional extra learning
  filter, ``Q``: an optional robustness filter (a design that has them passes them in; ``Q``
  and ``X`` may be non-causal).

All operators are linear time-invariant per joint, so they commute and (*) is both the symbol
(the factor against frequency) and, restricted to a window of ``N`` samples, the lifted
error-propagation matrix (lower triangular Toeplitz for causal operators). Frequencies ``w`` are in
rad per sample, 0 … π (π is Nyquist). Everything here is pure: arrays and frozen objects in,
arrays out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ilccf_cli.errors import InputError
from ilccf_cli.learning._loops import DiscreteLoop, joint_transfer

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


class Operator(Protocol):
    """A linear time-invariant SISO operator on a signal sampled at the learning rate."""

    def response(self, w: FloatArray) -> ComplexArray:
        """Frequency response at ``w`` (rad/sample), shape of ``w``."""
        ...

    def lifted(self, n: int) -> FloatArray:
        """Matrix (n, n) that maps a window of ``n`` samples (zero before it) to its output."""
        ...


def _check_coefficients(c: ArrayLike, what: str) -> FloatArray:
    a = np.array(c, dtype=float, copy=True).ravel()
    if a.size == 0 or not np.all(np.isfinite(a)):
        raise InputError(f"{what} must be a non-empty finite 1-D array, found {c!r}")
    a.setflags(write=False)
    return a


def _check_window(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise InputError(f"window n must be an integer >= 1 (samples), found {n!r}")
    return int(n)


@dataclass(frozen=True, eq=False)
class Rational:
    """``z^d · b(z⁻¹) / a(z⁻¹)``: a rational filter in ``z⁻¹``, advanced by ``d`` samples.

    Parameters
    ----------
    b : array_like, shape (nb,)
        Numerator coefficients of ``b0 + b1 z⁻¹ + …``.
    a : array_like, shape (na,), optional
        Denominator coefficients, ``a[0] != 0`` (default ``[1]``: an FIR filter).
    advance : int, optional
        ``d >= 0``: the output leads the input by ``d`` samples (a lag ``d`` of an online law
        that uses ``ε`` up to ``k + d``). Default 0 (causal).
    """

    b: FloatArray
    a: FloatArray = field(default_factory=lambda: np.ones(1))
    advance: int = 0

    def __post_init__(self) -> None:
        b = _check_coefficients(self.b, "b")
        a = _check_coefficients(self.a, "a")
        if a[0] == 0.0:
            raise InputError(f"a[0] must be nonzero, found a = {a.tolist()}")
        if isinstance(self.advance, bool) or not isinstance(self.advance, int | np.integer):
            raise InputError(f"advance must be an integer >= 0, found {self.advance!r}")
        if self.advance < 0:
            raise InputError(f"advance must be an integer >= 0, found {self.advance}")
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "advance", int(self.advance))

    def response(self, w: FloatArray) -> ComplexArray:
        """``e^{iwd} b(e^{−iw}) / a(e^{−iw})`` at ``w`` (rad/sample)."""
        w = np.asarray(w, dtype=float)
        zi = np.exp(-1j * w)  # z⁻¹
        num = np.polyval(self.b[::-1], zi)
        den = np.polyval(self.a[::-1], zi)
        return np.asarray(np.exp(1j * w * self.advance) * num / den)

    def impulse(self, n: int) -> FloatArray:
        """First ``n`` coefficients ``c_0 … c_{n−1}`` of ``b(z⁻¹) / a(z⁻¹)`` (advance ignored)."""
        n = _check_window(n)
        b, a = self.b / self.a[0], self.a / self.a[0]
        c = np.zeros(n)
        for k in range(n):
            acc = b[k] if k < b.size else 0.0
            top = min(k, a.size - 1)
            if top:
                acc -= float(a[1 : top + 1] @ c[k - top : k][::-1])
            c[k] = acc
        return c

    def lifted(self, n: int) -> FloatArray:
        """Toeplitz (n, n): entry ``(k, i) = c_{k − i + d}`` (lower triangular when ``d = 0``)."""
        n = _check_window(n)
        d = self.advance
        c = self.impulse(n + d)
        out = np.zeros((n, n))
        for s in range(-d, n):
            coefficient = c[s + d]
            if coefficient != 0.0:
                idx = np.arange(max(0, -s), min(n, n - s))
                out[idx + s, idx] = coefficient
        return out


@dataclass(frozen=True, eq=False)
class ZeroPhase:
    """Forward-backward application of a causal filter: response ``|F(e^{iw})|²``, no phase.

    Lifted over a window, ``Fᵀ F`` (the filter run forward, then backward over the window).
    """

    filter: Rational

    def response(self, w: FloatArray) -> ComplexArray:
        """``|F(e^{iw})|²`` (real, as complex)."""
        return np.asarray(np.abs(self.filter.response(w)) ** 2 + 0j)

    def lifted(self, n: int) -> FloatArray:
        """``Fᵀ F`` over ``n`` samples."""
        Fn = self.filter.lifted(n)
        return Fn.T @ Fn


def markov_sequence(loop: DiscreteLoop, joint: int, n: int) -> FloatArray:
    """Markov parameters ``h_s = C A^s B`` (s = 0 … n−1) of one joint of a decoupled loop."""
    num, den = joint_transfer(loop, joint)
    return Rational(num, den).impulse(n)


def inverse_series(h: ArrayLike, n: int) -> FloatArray:
    """Convolution inverse ``g`` of a sequence ``h`` with ``h_0 != 0``: ``(h * g)_s = δ_s``.

    This is the recursion (37) of the learning gains for one joint with Θ = ρ I:
    ``g_0 = 1 / h_0``, ``g_s = −(1/h_0) Σ_{t<s} h_{s−t} g_t``, so that ``l(k, k + 1 − s) =
    (ρ − 1) g_s``. Returns ``g`` of shape (n,).
    """
    n = _check_window(n)
    h_a = np.zeros(n)
    given = np.asarray(h, dtype=float).ravel()[:n]
    h_a[: given.size] = given
    if h_a[0] == 0.0:
        raise InputError("inverse_series: h_0 must be nonzero (relative degree one)")
    g = np.zeros(n)
    g[0] = 1.0 / h_a[0]
    for s in range(1, n):
        g[s] = -float(h_a[1 : s + 1] @ g[s - 1 :: -1]) / h_a[0]
    return g


def loop_filter(loop: DiscreteLoop, joint: int) -> Rational:
    """``H(z) = z P(z)`` of one joint: ``(b1 + b2 z⁻¹) / (1 + a1 z⁻¹ + a2 z⁻²)``."""
    num, den = joint_transfer(loop, joint)
    return Rational(num, den)


def learning_filter(design_loop: DiscreteLoop, joint: int, n_e: int | None) -> Rational:
    """The learning filter ``G`` of one joint: the inverse of the design loop, truncated at N_e.

    Parameters
    ----------
    design_loop : DiscreteLoop
        The loop the gains are designed on (decoupled, two states per joint).
    joint : int
        Joint index.
    n_e : int or None
        Gains kept per row; None: untruncated (the exact inverse, IIR unless the design's zero
        is at the origin).

    Returns
    -------
    Rational
        ``1 / H_design`` or its first ``N_e`` impulse-response coefficients as an FIR filter.
    """
    num, den = joint_transfer(design_loop, joint)
    exact = Rational(den, num)
    if n_e is None:
        return exact
    return Rational(exact.impulse(_check_window(n_e)))


@dataclass(frozen=True, eq=False)
class JointLearning:
    """The learning loop of one joint, everything that (*) of the module docstring needs.

    Parameters
    ----------
    name : str
        Joint name (for reports).
    plants : sequence of Rational
        ``H = z P`` of the true loop; several when the model error is a range (the worst is
        taken at each frequency).
    learning : Operator
        ``G``, the design's learning filter (see :func:`learning_filter`).
    measurement : Operator or None
        ``F``, the filter on the learning measurement (None: ideal).
    extra : Operator or None
        ``X``, an extra learning filter of the design (None: none).
    robustness : Operator or None
        ``Q``, the robustness filter on the command (None: ``Q = 1``).
    """

    name: str
    plants: tuple[Rational, ...]
    learning: Operator
    measurement: Operator | None = None
    extra: Operator | None = None
    robustness: Operator | None = None

    def __post_init__(self) -> None:
        if len(self.plants) == 0:
            raise InputError(f"joint {self.name!r}: at least one true loop is needed")
        object.__setattr__(self, "plants", tuple(self.plants))

    def _chain(self, w: FloatArray) -> ComplexArray:
        out = self.learning.response(w)
        for op in (self.measurement, self.extra):
            if op is not None:
                out = out * op.response(w)
        return np.asarray(out)

    def transfer(self, rho: float, w: FloatArray) -> ComplexArray:
        """Complex factor of (*) at ``w``, one row per true loop: shape (len(plants), len(w))."""
        w = np.asarray(w, dtype=float)
        chain = self._chain(w)
        q = self.robustness.response(w) if self.robustness is not None else 1.0
        rows = [q * (1.0 - (1.0 - rho) * plant.response(w) * chain) for plant in self.plants]
        return np.asarray(np.vstack(rows))

    def factor(self, rho: float, w: FloatArray) -> FloatArray:
        """``|Q (1 − (1 − ρ) F H X G)|`` at ``w``, the worst over the true loops, shape of ``w``."""
        return np.asarray(np.abs(self.transfer(rho, w)).max(axis=0))

    def lifted(self, rho: float, n: int) -> list[FloatArray]:
        """Lifted error propagation over ``n`` samples, one (n, n) matrix per true loop.

        ``Q_n (I − (1 − ρ) H_n F_n X_n G_n)``: for causal operators exactly the propagation of a
        joint's error over a window that starts at rest (the Toeplitz factors commute).
        """
        chain = self.learning.lifted(n)
        for op in (self.measurement, self.extra):
            if op is not None:
                chain = op.lifted(n) @ chain
        eye = np.eye(n)
        q = self.robustness.lifted(n) if self.robustness is not None else None
        out = []
        for plant in self.plants:
            E = eye - (1.0 - rho) * (plant.lifted(n) @ chain)
            out.append(q @ E if q is not None else E)
        return out


def bands_above(
    f_hz: FloatArray, factor: FloatArray, level: float = 1.0
) -> list[tuple[float, float]]:
    """Frequency intervals (Hz) where ``factor > level`` (plus 1e-9), as ``[(start, end), …]``.

    ``f_hz`` ascending. An interval's ends are the first and last grid points above the level.
    """
    f = np.asarray(f_hz, dtype=float)
    above = np.asarray(factor, dtype=float) > level + 1e-9
    bands: list[tuple[float, float]] = []
    k = 0
    while k < above.size:
        if above[k]:
            start = k
            while k + 1 < above.size and above[k + 1]:
                k += 1
            bands.append((float(f[start]), float(f[k])))
        k += 1
    return bands


@dataclass(frozen=True)
class LiftedFigures:
    """Spectral radius and induced 2-norm of a lifted error-propagation matrix."""

    spectral_radius: float
    norm_2: float


def lifted_figures(E: ArrayLike) -> LiftedFigures:
    """Spectral radius (asymptotic convergence) and induced 2-norm (monotonic) of ``E`` (n, n).

    For a lower triangular ``E`` (causal operators) the eigenvalues are its diagonal, read
    directly: ``numpy.linalg.eigvals`` of such a non-normal matrix would return rounding noise of
    the size of ``‖E‖ · eps^{1/n}``.
    """
    E_a = np.asarray(E, dtype=float)
    if E_a.ndim != 2 or E_a.shape[0] != E_a.shape[1]:
        raise InputError(f"E must be a square matrix, found shape {E_a.shape}")
    if np.all(np.triu(E_a, 1) == 0.0):
        radius = float(np.max(np.abs(np.diag(E_a))))
    else:
        radius = float(np.max(np.abs(np.linalg.eigvals(E_a))))
    return LiftedFigures(radius, float(np.linalg.norm(E_a, 2)))


def fft_frequencies(n: int) -> FloatArray:
    """The ``rfft`` bins of ``n`` samples in rad/sample, 0 … π."""
    return np.asarray(2.0 * np.pi * np.fft.rfftfreq(_check_window(n)))


def apply_response(x: ArrayLike, response: ComplexArray, pad: int) -> FloatArray:
    """Filter ``x`` (T,) by a frequency response given at the ``rfft`` bins of ``pad`` samples.

    The signal is zero-padded to ``pad >= T`` samples (zero before and after the execution), so
    the result is the linear convolution up to the part of the impulse response longer than
    ``pad − T`` samples.
    """
    x_a = np.asarray(x, dtype=float)
    if pad < x_a.size:
        raise InputError(f"pad must be at least the signal length {x_a.size}, found {pad}")
    X = np.fft.rfft(x_a, pad)
    return np.asarray(np.fft.irfft(X * response, pad)[: x_a.size])


def spectrum(x: ArrayLike, ts: float) -> tuple[FloatArray, FloatArray]:
    """One-sided amplitude spectrum of ``x`` (T,) with a Hann window: (frequencies Hz, amplitude).

    The amplitude is scaled so that a sinusoid of amplitude A reads A at its bin.
    """
    x_a = np.asarray(x, dtype=float)
    window = np.hanning(x_a.size)
    X = np.fft.rfft((x_a - x_a.mean()) * window)
    amplitude = 2.0 * np.abs(X) / window.sum()
    return np.asarray(np.fft.rfftfreq(x_a.size, ts)), np.asarray(amplitude)


def energy_band_hz(f_hz: FloatArray, amplitude: Sequence[FloatArray], share: float) -> float:
    """Smallest frequency (Hz) below which ``share`` of the summed energy of the spectra lies."""
    power = np.sum([np.asarray(a) ** 2 for a in amplitude], axis=0)
    total = float(power.sum())
    if total <= 0.0:
        return 0.0
    k = int(np.searchsorted(np.cumsum(power) / total, share))
    return float(np.asarray(f_hz)[min(k, len(f_hz) - 1)])
