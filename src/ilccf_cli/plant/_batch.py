"""Several executions of one true robot through one plant pass: a batch advanced tick by tick.

The points of a sweep that share the true robot (its model, effort limits, servo rate, substeps
and sample time) are simulated together: the batch's state is (B, m) arrays, and at each servo
tick the servo law, the saturation and RK4's stages and sums are one numpy call each for all B
points, where the plant of one point (:class:`~ilccf_cli.plant.PinocchioPlant`) makes them once
per point; the nominal model's RNEA is one ``rneaInParallel`` call when the points share it. What
differs between the points (the command r, the start state, the gains, the nominal model inside
the computed torque, the measurement stage with its noise) stays per point.

The signals of a point do not depend on the batch it ran in: they are those of
:meth:`PinocchioPlant.run` for that point alone, bit for bit (``tests/test_batch.py``), because

- every elementwise operation of the single loop is applied to the (B, m) arrays in the same
  order as to (m,) arrays: the same IEEE operation on each element;
- the true robot's accelerations are pinocchio's ``aba`` on each point's row (one call per point
  and stage, as alone); ``rneaInParallel`` runs ``rnea`` on each column, the same bits;
- the servo reading is the point's own measurement stage: noise and quantization vectorised
  over the batch when every point has the same stages (elementwise again), else one
  ``Measurement.servo`` call per point and tick, as alone.

Pinocchio's ``abaInParallel`` would save the B - 1 further ``aba`` calls of a stage (a plant
pass about 2.4x faster than B single ones at B = 9, against 1.3x without it), but it computes
ABA in pinocchio's WORLD convention, and the plant's ``aba`` in the LOCAL one (pinocchio's
default): the accelerations differ by about 1e-15 relative, and a quantized reading next to an
encoder step can then flip. Batched and alone would not be bit-identical, or every run would
change; it is not used (see the throughput page of the docs).

A point whose state leaves its limits or is not finite in an execution gets the
:class:`~ilccf_cli.errors.DivergenceError` it gets alone (the whole execution is integrated
first, as alone); the other points of the batch are not touched by it (no operation mixes two
points' rows).

Only the rigid-body loop is batched: a robot with drive friction or a torque delay (which
:meth:`PinocchioPlant.run` runs on its readable reference loop) or with a continuous joint is
not :func:`batchable` and runs alone.

:class:`Lockstep` and :func:`run_together` let several runs (``experiment.run``, each with its
learner, contour error and run file) share one batch: each run calls its member's ``run`` as it
would its own plant, and the call returns when the batch's pass is done.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ilccf_cli.errors import DivergenceError
from ilccf_cli.plant._measurement import Measurement, StagedMeasurement
from ilccf_cli.plant._pinocchio import PinocchioPlant
from ilccf_cli.plant._protocol import PlantResponse, check_execution

FloatArray = NDArray[np.float64]
Result = TypeVar("Result")


@dataclass(frozen=True)
class Request:
    """One point's execution in a batch: what :meth:`PinocchioPlant.run` is called with."""

    plant: PinocchioPlant
    r: FloatArray
    q0: FloatArray
    v0: FloatArray
    measurement: Measurement
    on_sample: Callable[[int], None] | None = None


def batchable(plant: object) -> bool:
    """True when ``plant`` can run in a batch: pinocchio's rigid-body loop, no continuous joint."""
    return (
        isinstance(plant, PinocchioPlant)
        and not plant.drive.friction
        and not plant.drive.delay_ticks
        and not plant.true_robot.continuous
        and not plant.nominal_robot.continuous
    )


def same_plant(a: PinocchioPlant, b: PinocchioPlant) -> bool:
    """True when the two plants integrate the same true robot at the same rates (a batch's rule).

    The true model (pinocchio's ``==``: every inertia, placement, limit, the armature), the
    effort limits, the sample time, the servo ticks and the substeps; gains, nominal model and
    measurement may differ.
    """
    return (
        batchable(a)
        and batchable(b)
        and a.ts == b.ts
        and a.servo_ticks == b.servo_ticks
        and a.substeps == b.substeps
        and a.true_robot.model == b.true_robot.model
        and np.array_equal(
            np.asarray(a.true_robot.limits.effort, dtype=float),
            np.asarray(b.true_robot.limits.effort, dtype=float),
        )
    )


def _vector_servo(measurements: Sequence[Measurement]) -> tuple[bool, bool] | None:
    """(noise, quantization) when every servo reading is those stages alike, else None.

    The vectorised servo reading applies to all points or to none: a point without noise must
    not get ``q + 0.0`` (which turns -0.0 into 0.0).
    """
    kinds = set()
    for m in measurements:
        if m.servo_exact:
            kinds.add((False, False))
        elif isinstance(m, StagedMeasurement) and m.servo_filter is None and not m._difference:
            kinds.add((m._servo_noise, m._servo_quantum is not None))
        else:
            return None
    return kinds.pop() if len(kinds) == 1 else None


def run_batch(requests: Sequence[Request]) -> list[PlantResponse | DivergenceError]:
    """Run one execution of every request in one pass; each point's response or its divergence.

    The plants of the requests must satisfy :func:`same_plant` with the first, and every r the
    same number of samples (ValueError otherwise). The measurement stages must be reset by the
    caller, as for :meth:`PinocchioPlant.run`.
    """
    first = requests[0].plant
    T, m = requests[0].r.shape
    for req in requests[1:]:
        if not same_plant(first, req.plant) or req.r.shape != (T, m):
            raise ValueError("a batch needs one true robot, one rate and one length of r")
    B = len(requests)
    if B == 1:
        req = requests[0]
        try:
            return [req.plant.run(req.r, req.q0, req.v0, req.measurement, req.on_sample)]
        except DivergenceError as exc:
            return [exc]
    H, tau_log, demand = _pass(requests, T, m)
    out: list[PlantResponse | DivergenceError] = []
    for b, req in enumerate(requests):
        Q, V = np.ascontiguousarray(H[:, 0, b]), np.ascontiguousarray(H[:, 1, b])
        try:
            check_execution(req.plant.true_robot, Q, V)
        except DivergenceError as exc:
            out.append(exc)
            continue
        y = req.measurement.positions(Q)
        out.append(PlantResponse(Q, V, y, tau_log[:, b].copy(), demand[:, b].copy()))
    return out


def _pass(requests: Sequence[Request], T: int, m: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The batched loop: the state history (T + 1, 2, B, m), tau and the demand (T, B, m)."""
    B = len(requests)
    plants = [req.plant for req in requests]
    first = plants[0]
    nominal = [p.nominal_robot.model for p in plants]
    shared_nominal = all(n == nominal[0] for n in nominal[1:])
    npool = pin.ModelPool(nominal[0], 1) if shared_nominal else None
    ndata = [n.createData() for n in nominal]
    kp = np.stack([p.kp for p in plants])
    kd = np.stack([p.kd for p in plants])
    effort = np.tile(np.array(first.true_robot.limits.effort, dtype=float), (B, 1))
    minus_effort = -effort
    ticks, substeps = first.servo_ticks, first.substeps
    h = first.ts / (ticks * substeps)
    R = np.stack([req.r for req in requests], axis=1)  # (T, B, m)
    measurements = [req.measurement for req in requests]
    vector = _vector_servo(measurements)
    W = quantum = None
    if vector is not None and vector[0]:
        W = np.stack([mm.w for mm in measurements], axis=1)  # type: ignore[attr-defined]
    if vector is not None and vector[1]:
        quantum = np.stack([mm._servo_quantum for mm in measurements])  # type: ignore[attr-defined]
    # The single loop's blocks with a batch axis: Z[i] = [q_i, v_i, a_i], each (B, m).
    Z = np.zeros((4, 3, B, m))
    X = Z[0, :2]
    q, v = Z[0, 0], Z[0, 1]
    q[:] = np.stack([req.q0 for req in requests])
    v[:] = np.stack([req.v0 for req in requests])
    (q1, v1, a1), (q2, v2, a2), (q3, v3, a3), (q4, v4, a4) = Z
    X2, X3, X4 = Z[1, :2], Z[2, :2], Z[3, :2]
    D1, D2, D3, D4 = Z[:, 1:]
    half, step, sixth, two = (np.full((2, B, m), c) for c in (0.5 * h, h, h / 6.0, 2.0))
    hD, S, twoD = np.empty((2, B, m)), np.empty((2, B, m)), np.empty((2, B, m))
    u, kdv, x, vs = (np.empty((B, m)) for _ in range(4))
    tau_tick = np.empty((B, m))
    tau_d = np.empty((B, m))
    H = np.empty((T + 1, 2, B, m))
    H[0] = X
    tau_log = np.empty((T, B, m))
    demand = np.empty((T, B, m))
    aba, rnea_all, rnea = pin.aba, pin.rneaInParallel, pin.rnea
    add, multiply, subtract = np.add, np.multiply, np.subtract
    minimum, maximum, rint, divide = np.minimum, np.maximum, np.rint, np.divide
    # One (q_i, v_i, tau, a_i) row view per point and RK4 stage, made once: pinocchio's aba is
    # called on each point's row, as the single loop calls it (its LOCAL convention: the
    # parallel abaInParallel computes in the WORLD one, which rounds differently).
    model_t, data_t = first.true_robot.model, first.true_robot.model.createData()
    stages = [
        [(q_i[b], v_i[b], tau_tick[b], a_i[b]) for b in range(B)]
        for q_i, v_i, a_i in ((q1, v1, a1), (q2, v2, a2), (q3, v3, a3), (q4, v4, a4))
    ]
    stage1, stage2, stage3, stage4 = stages

    def accelerations(rows: Sequence[tuple[FloatArray, ...]]) -> None:
        for q_b, v_b, tau_b, a_b in rows:
            a_b[:] = aba(model_t, data_t, q_b, v_b, tau_b)

    on_sample = [req.on_sample for req in requests if req.on_sample is not None]

    def servo_reading(n: int) -> tuple[FloatArray, FloatArray]:
        """The positions and velocities the servos read at tick n, (B, m) each."""
        if vector is None:
            for b, mm in enumerate(measurements):
                x[b], vs[b] = mm.servo(n, q[b], v[b])
            return x, vs
        xs = q
        if W is not None:
            xs = add(q, W[n], out=x)
        if quantum is not None:
            divide(xs, quantum, out=x)  # quantum * rint(x / quantum), as StagedMeasurement
            rint(x, out=x)
            xs = multiply(quantum, x, out=x)
        return xs, v

    for k in range(T):
        rk = R[k]
        for n in range(ticks):
            qm, vm = servo_reading(k * ticks + n)
            subtract(rk, qm, out=u)  # u = Kp (r - q) - Kd qdot, per point
            multiply(kp, u, out=u)
            multiply(kd, vm, out=kdv)
            subtract(u, kdv, out=u)
            if npool is not None:
                rnea_all(1, npool, qm.T, vm.T, u.T, tau_d.T)
            else:
                for b in range(B):
                    tau_d[b] = rnea(nominal[b], ndata[b], qm[b], vm[b], u[b])
            if n == 0:
                demand[k] = tau_d
            else:
                larger = np.abs(tau_d) > np.abs(demand[k])
                demand[k][larger] = tau_d[larger]
            maximum(tau_d, minus_effort, out=tau_tick)  # the drive saturates
            minimum(tau_tick, effort, out=tau_tick)
            if n == 0:
                tau_log[k] = tau_tick
            for _ in range(substeps):
                accelerations(stage1)
                multiply(half, D1, out=hD)
                add(X, hD, out=X2)
                accelerations(stage2)
                multiply(half, D2, out=hD)
                add(X, hD, out=X3)
                accelerations(stage3)
                multiply(step, D3, out=hD)
                add(X, hD, out=X4)
                accelerations(stage4)
                multiply(two, D2, out=twoD)  # X + h/6 (((D1 + 2 D2) + 2 D3) + D4)
                add(D1, twoD, out=S)
                multiply(two, D3, out=twoD)
                add(S, twoD, out=S)
                add(S, D4, out=S)
                multiply(sixth, S, out=S)
                add(X, S, out=X)
        H[k + 1] = X
        if on_sample and (k + 1) % 64 == 0:
            for call in on_sample:
                call(k + 1)
    return H, tau_log, demand


class Lockstep:
    """The plants of several runs, advanced together: each execution is one batched pass.

    Every run calls its member's ``run`` (a :class:`~ilccf_cli.plant.Plant`) as it would call
    its own plant; the call waits until every run still going has asked for its execution, and
    the last to ask runs the batch (:func:`run_batch`) for all of them. A run that ends (complete,
    diverged or failed) leaves the batch (:meth:`leave`): the others go on without it.

    The runs are meant for :func:`run_together`, which lets only one of them execute at a time
    (the condition's lock is the baton, released only while a run waits for its pass): runs that
    share a scenario (its robots' pinocchio data) never interleave inside it.

    Parameters
    ----------
    plants : the runs' plants, each :func:`same_plant` with the first.
    """

    def __init__(self, plants: Sequence[PinocchioPlant]) -> None:
        self.plants = list(plants)
        self.baton = threading.Condition(threading.RLock())
        self.live = set(range(len(plants)))
        self.pending: dict[int, Request] = {}
        self.results: dict[int, PlantResponse | BaseException] = {}

    def member(self, i: int) -> _Member:
        """The plant of run ``i``."""
        return _Member(self, i)

    def submit(self, i: int, request: Request) -> PlantResponse:
        """Run ``request`` in the next batched pass; its response (or its DivergenceError)."""
        with self.baton:
            self.pending[i] = request
            self._pass_if_ready()
            while i not in self.results:
                self.baton.wait()
            result = self.results.pop(i)
        if isinstance(result, BaseException):
            raise result
        return result

    def leave(self, i: int) -> None:
        """Run ``i`` has ended: the batch goes on without it."""
        with self.baton:
            self.live.discard(i)
            self._pass_if_ready()

    def _pass_if_ready(self) -> None:
        if not self.pending or set(self.pending) != self.live:
            return
        order = sorted(self.pending)
        requests = [self.pending[i] for i in order]
        self.pending = {}
        try:
            out: Sequence[PlantResponse | BaseException] = run_batch(requests)
        except Exception as exc:  # noqa: BLE001 - every run of the pass gets the error
            out = [exc] * len(order)
        self.results.update(zip(order, out, strict=True))
        self.baton.notify_all()


class _Member:
    """One run's plant in a :class:`Lockstep` (the :class:`~ilccf_cli.plant.Plant` protocol)."""

    def __init__(self, lockstep: Lockstep, i: int) -> None:
        self.lockstep, self.i = lockstep, i

    def run(
        self,
        r: FloatArray,
        q0: FloatArray,
        v0: FloatArray,
        measurement: Measurement,
        on_sample: Callable[[int], None] | None = None,
    ) -> PlantResponse:
        plant = self.lockstep.plants[self.i]
        return self.lockstep.submit(self.i, Request(plant, r, q0, v0, measurement, on_sample))


def run_together(
    lockstep: Lockstep, works: Sequence[Callable[[], Result]]
) -> list[Result | BaseException]:
    """Run ``works[i]`` (which runs on ``lockstep.member(i)``) in threads, one at a time.

    Each work holds the lockstep's baton while it executes and releases it only while it waits
    for a batched pass, so the works interleave only there. Returns each work's result, or the
    exception it raised (each work's failure is its own).
    """
    out: list[Result | BaseException] = [RuntimeError("not run")] * len(works)

    def body(i: int) -> None:
        with lockstep.baton:
            try:
                out[i] = works[i]()
            except BaseException as exc:  # noqa: BLE001 - handed to the caller
                out[i] = exc
            finally:
                lockstep.leave(i)

    threads = [threading.Thread(target=body, args=(i,), daemon=True) for i in range(len(works))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return out
