"""Predict the RMS contour error of the next learning iterations from the baseline (issue 21).

The prediction runs the design's own learning law on a model of everything else, and never the
nonlinear plant: from the baseline execution (its command r_0, its true joint path q_0 and its
measurement y_0), each learning iteration j computes

1. **the learning, exactly as the design computes it**: ε and J at the predicted measurement
   y_j, Θ from the regulator on that error (its universes as the baseline set them), and the
   design's own update ``Design.update`` (the call ``learn`` makes). What the per-joint factor
   of :mod:`ilccf_cli.analysis._prediction` cannot express is therefore in the prediction: the
   filtered design's F* with ε(T) held beyond the end, its dead zone at the floor, its start
   dead zone and Θ smoothing; a fuzzy regulator's Θ(k);
2. **the true loop, linear per joint**: ``q_{j+1} = q_0 + H (r_{j+1} − r_0)``, H = zP the
   sampled-data servo loop of each joint with the gains scaled by the mean diag(M⁻¹M̂) along the
   path (:func:`ilccf_cli.analysis.joint_models`), from the baseline's true path q_0, which
   holds the nonlinear, iteration-invariant part of the motion. The servo's quantized position
   feedback enters as a command error, ``− H (s(q_{j+1}) − s(q_0))`` with s(q) = quantize(q) − q,
   evaluated once on the path without it;
3. **the measurement**: y_{j+1} from q_{j+1} through the experiment's own learning measurement
   (quantization, the noise drawn on after the baseline's, the filter), so that the measurement
   floor and the quantization pattern the learning chases near it are in the prediction.

Left out: the coupling of the joints by a per-link model error (the mean diagonal is used), the
servo's noise and filter, a velocity by difference, torque saturation (a run that saturates its
drives leaves the prediction), several servo ticks per learning sample (the quantization is
applied at the learning rate) and the motion carried over between executions that start where
the last one ended (F3).

Why the earlier prediction (the linear chain H·G·X applied to the joint-space error by FFT) stalled
at about 0.14 mm on the filtered design: X = F* reads ε up to 49 samples ahead, and beyond the
last sample it read zeros where the learner holds ε(T). The last samples were then learnt only
through the few taps of F* inside the execution, and their error did not fall (0.86 mm RMS over
the last 50 samples at iteration 5, against 0.009 mm elsewhere). With the end held, that chain
falls below the floor the runs stop at, since it has neither the measurement nor the dead zone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ilccf_cli.config import ExperimentConfig, MeasurementConfig
from ilccf_cli.designs import Design, LearningStep
from ilccf_cli.experiment import Execution, held_theta
from ilccf_cli.experiment import measured_errors as _measured_errors
from ilccf_cli.fuzzy import Regulator
from ilccf_cli.learning import JointLearning
from ilccf_cli.plant import Measurement, encoder_step
from ilccf_cli.scenario import Scenario

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PredictedIterations:
    """The per-iteration prediction of :func:`predict_learning`.

    Attributes
    ----------
    measured_mm : list of float
        RMS position contour error of learning iterations 1, 2, … as the learning measures it
        (from the predicted y), mm: what ``learn`` reports as ``rms_position_mm``. It stops
        after the first iteration beyond the guard or with a command that is not finite.
    true_mm : list of float
        The same from the predicted true joint path q, mm (``rms_position_mm_true``).
    """

    measured_mm: list[float]
    true_mm: list[float]


def servo_quantum(config: MeasurementConfig) -> float | None:
    """The encoder step (rad) of the servo's position feedback, or None when it is exact."""
    if "quantization" not in config.servo:
        return None
    q = config.quantization
    return encoder_step(q.bits_per_revolution, q.gear_ratio)


def through_loops(joints: list[JointLearning], u: FloatArray) -> FloatArray:
    """Response (T, m) at k = 1..T of each joint's true loop H = zP to a command change u (T, m).

    From rest (u before k = 0 is zero); the first of each joint's true loops (the mean
    diag(M⁻¹M̂) along the path when the model error is a range).
    """
    from scipy.signal import lfilter  # noqa: PLC0415  (scipy.signal: seconds of import)

    out = np.empty_like(u)
    for i, joint in enumerate(joints):
        H = joint.plants[0]
        out[:, i] = lfilter(H.b, H.a, u[:, i])
    return out


def _theta(design: Design, regulator: Regulator, eps: FloatArray, n_held: int) -> FloatArray | None:
    """Θ (T, p) of one execution as the run loop forms it (None for a design without Θ)."""
    if not design.per_sample:
        return None
    theta = held_theta(regulator, eps, regulator.evaluate(eps[:, :5]).theta, n_held)
    if design.tangential:  # Θ_t = 1 (R2)
        theta = np.hstack([theta, np.ones((len(eps), 1))])
    return theta


def predict_learning(
    scenario: Scenario,
    config: ExperimentConfig,
    design: Design,
    regulator: Regulator,
    baseline: Execution,
    measurement: Measurement,
    joints: list[JointLearning],
    iterations: int,
) -> PredictedIterations:
    """RMS position contour error of learning iterations 1 … ``iterations``, predicted.

    Parameters
    ----------
    scenario : Scenario
        Robots, gains and the desired path.
    config : ExperimentConfig
        The experiment (its measurement stages and guard).
    design : Design
        The learning design; its learner is reset by each update.
    regulator : Regulator
        The Θ regulator (with the baseline's universes when it takes them from there).
    baseline : Execution
        The baseline execution as ``run`` returns it (r, q, y).
    measurement : Measurement
        The measurement stage the baseline was measured with: the prediction draws its noise on.
    joints : list of JointLearning
        The per-joint models (:func:`ilccf_cli.analysis.joint_models`), for their true loops.
    iterations : int
        Learning iterations to predict.

    Returns
    -------
    PredictedIterations
        See the module docstring for the model.
    """
    path = scenario.path
    T, m = path.samples, scenario.true_robot.m
    if baseline.universes is not None:
        regulator = regulator.with_universes(baseline.universes)
    n_held = len(path.task.held)
    q0, r0 = baseline.response.q, baseline.r
    quantum = servo_quantum(config.measurement)
    s0 = None if quantum is None else quantum * np.rint(q0 / quantum) - q0
    guard = config.guard.max_position_error_mm
    r, y = r0, baseline.response.y
    measured: list[float] = []
    true: list[float] = []
    for _ in range(iterations):
        eps, J, _, _ = _measured_errors(scenario, y, design.tangential)
        theta = _theta(design, regulator, eps, n_held)
        r = design.update(LearningStep(path.q, r, y, eps, J, theta))
        if not np.all(np.isfinite(r)):
            break
        q = q0.copy()
        q[1:] += through_loops(joints, r - r0)
        if quantum is not None and s0 is not None:
            s = quantum * np.rint(q / quantum) - q
            q[1:] -= through_loops(joints, s[:-1] - s0[:-1])
        measurement.reset(path.q[0].copy(), np.zeros(m), T)
        y = measurement.positions(q)
        e_measured = _measured_errors(scenario, y, design.tangential)[2]
        e_true = _measured_errors(scenario, q, design.tangential)[2]
        measured.append(float(np.sqrt(np.mean(e_measured**2))))
        true.append(float(np.sqrt(np.mean(e_true**2))))
        if not measured[-1] <= guard:  # the simulation's guard would stop the run here
            break
    return PredictedIterations(measured, true)
