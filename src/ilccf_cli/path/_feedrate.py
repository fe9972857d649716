"""Jerk-limited rest-to-rest feedrate along the arc length (ruckig).

ruckig computes the time-optimal third-order profile for the limits; with discrete duration it is
stretched to the next whole number of samples, so the path ends exactly on sample T at rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from ruckig import DurationDiscretization, InputParameter, Result, Ruckig, Trajectory

from ilccf_cli.errors import InputError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Feedrate:
    """Arc-length profile sampled at k = 0..T.

    Attributes
    ----------
    s, v, a : (T + 1,) arc length (m), speed (m/s), tangential acceleration (m/s^2) at t = k ts.
    ts : sample time, s.
    """

    s: FloatArray
    v: FloatArray
    a: FloatArray
    ts: float

    @property
    def samples(self) -> int:
        """Number of commands T (the profile has T + 1 points)."""
        return len(self.s) - 1

    @property
    def period(self) -> float:
        """Duration T ts, s."""
        return self.samples * self.ts

    def jerk(self) -> FloatArray:
        """Jerk (T,), m/s^3, as the change of acceleration over each sample.

        Jerk is piecewise constant in the profile, so this is the exact value on every sample that
        lies inside one phase and a mean of two phases on the few that straddle a switch.
        """
        return np.diff(self.a) / self.ts


def scurve(
    length: float,
    v_max: float,
    a_max: float,
    j_max: float,
    ts: float,
    max_samples: int | None = None,
) -> Feedrate:
    """Rest-to-rest jerk-limited profile over ``length`` metres, sampled every ``ts`` seconds.

    Parameters
    ----------
    length : float
        Distance to cover, m (the circumference for a full circle).
    v_max, a_max, j_max : float
        Limits on speed (m/s), acceleration (m/s^2) and jerk (m/s^3); all positive.
    ts : float
        Sample time, s.
    max_samples : int, optional
        Largest T allowed; checked from the profile's duration before any sample is computed.
    """
    for name, value in (("length", length), ("v_max", v_max), ("a_max", a_max), ("j_max", j_max)):
        if not value > 0.0:
            raise InputError(f"feedrate: {name} must be positive, found {value!r}")
    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [length], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v_max], [a_max], [j_max]
    inp.duration_discretization = DurationDiscretization.Discrete
    trajectory = Trajectory(1)
    try:
        result = Ruckig(1, ts).calculate(inp, trajectory)
    except ValueError as exc:  # ruckig's Python enum lacks some error codes ("-101 is not …")
        raise InputError(
            f"feedrate: ruckig found no profile for a path of {length * 1e3:g} mm with these "
            f"limits (ruckig error {str(exc).split()[0]})"
        ) from None
    if result not in (Result.Working, Result.Finished):
        raise InputError(f"feedrate: ruckig found no profile for these limits ({result})")
    duration = trajectory.duration
    if not np.isfinite(duration) or duration <= 0.0:
        raise InputError(
            f"feedrate: ruckig found no profile for these limits (duration {duration})"
        )
    if max_samples is not None and duration / ts > max_samples:
        raise InputError(
            f"feedrate: expected a path of at most {max_samples} samples, found "
            f"{duration:.6g} s / {ts:g} s = {duration / ts:.4g} samples (raise the feedrate "
            "limits or the sample time)"
        )
    T = int(round(duration / ts))
    s = np.empty(T + 1)
    v = np.empty(T + 1)
    a = np.empty(T + 1)
    for k in range(T + 1):
        (s[k],), (v[k],), (a[k],) = trajectory.at_time(min(k * ts, trajectory.duration))
    # The end is exact by construction; remove the last rounding of the profile's polynomials.
    s[-1], v[-1], a[-1] = length, 0.0, 0.0
    return Feedrate(s=s, v=v, a=a, ts=ts)
