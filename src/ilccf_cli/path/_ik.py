"""Inverse kinematics of the desired path: position, tool axis and the held joints.

3 position + 2 tool-axis equations + one per held joint: m equations for m joints when m - 5
joints are held (the paper: q6 on six joints), so Newton's system is square on every arm.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ilccf_cli.errors import InputError
from ilccf_cli.path._contour import ContourTask, jacobian_rank
from ilccf_cli.robot import Robot

FloatArray = NDArray[np.float64]


class IKFailure(ValueError):
    """Newton did not converge; ``q`` is its last iterate."""

    def __init__(self, message: str, q: FloatArray) -> None:
        super().__init__(message)
        self.q = q


def _residual_and_jacobian(
    robot: Robot,
    task: ContourTask,
    q: FloatArray,
    P: FloatArray,
    s_desired: float | None = None,
    axis: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """IK residual, its Jacobian, the tool axis and the constraint Jacobian at q.

    F (m,) = [P(q) - P; eps_o1; eps_o2; held], G (m, m) = dF/dq, O (3,), J (p, m) = d eps / dq
    (p = m - 1 components without eps_t; ``s_desired``: the arc length of P, for a curve).
    """
    kin = robot.kinematics(q)
    if task.local:
        eps, J = task.error(kin, q, Pd=P, s_desired=s_desired, at_desired=True, axis=axis)
    else:
        eps, J = task.error(kin, q, axis=axis)
    F = np.concatenate([kin.P - P, eps[2:]])
    G = np.vstack([kin.Jv, J[2:]])
    return F, G, kin.R[:, 2], J


def solve_pose(
    robot: Robot,
    task: ContourTask,
    P: FloatArray,
    seed: FloatArray,
    tol: float = 1e-12,
    max_iter: int = 50,
    s_desired: float | None = None,
    axis: FloatArray | None = None,
) -> tuple[FloatArray, float, FloatArray]:
    """Newton's method for q with tool position P (m), tool axis O_d and the held joints.

    Returns the solution (m,), its residual norm (m and rad mixed, as the equations are) and the
    constraint Jacobian (m - 1, m) there (``s_desired``: the arc length of P, for a curve).
    Raises IKFailure if Newton does not converge or lands on the opposite tool axis.
    """
    q = np.array(seed, dtype=float)
    target = task.tool_axis if axis is None else axis
    for _ in range(max_iter):
        F, G, O, J = _residual_and_jacobian(robot, task, q, P, s_desired, axis)
        residual = float(np.linalg.norm(F))
        if residual < tol and O @ target > 0.0:
            return q, residual, J
        try:
            step = np.linalg.solve(G, -F)
        except np.linalg.LinAlgError:
            raise IKFailure("singular IK Jacobian", q) from None
        largest = float(np.max(np.abs(step)))
        if largest > 0.2:  # keep Newton inside the region where the linearisation holds
            step *= 0.2 / largest
        q = q + step
    F, _, O, J = _residual_and_jacobian(robot, task, q, P, s_desired, axis)
    residual = float(np.linalg.norm(F))
    if residual < 1e-10 and O @ target > 0.0:
        return q, residual, J
    if residual < 1e-10:
        raise IKFailure(
            "the only solution found from the seed points the tool against O_d (tool axis "
            "reversed); try another [ik] seed_rad or tool_axis",
            q,
        )
    raise IKFailure(f"Newton did not converge in {max_iter} steps (residual {residual:.2e})", q)


def _pose(task: ContourTask, P: FloatArray) -> str:
    return (
        f"P = ({', '.join(f'{1e3 * x:.3f}' for x in P)}) mm, "
        f"O = ({', '.join(f'{x:g}' for x in task.tool_axis)})"
    )


def path_ik(
    robot: Robot,
    task: ContourTask,
    P: FloatArray,
    seed: FloatArray,
    max_step: float = 0.05,
    s_desired: FloatArray | None = None,
    axes: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Joint path q (N, m) through the points P (N, 3), each sample seeded by the previous one.

    Parameters
    ----------
    robot : Robot
        The arm.
    task : ContourTask
        The contour constraints (tool axis, q6).
    P : ndarray, shape (N, 3)
        Desired tool positions, m.
    seed : ndarray, shape (m,)
        Initial guess for the first sample, rad.
    max_step : float
        Largest joint change allowed between consecutive samples, rad (a larger one means the
        solver jumped to another branch).
    s_desired : ndarray, shape (N,), optional
        Arc lengths of the points, m (a curve's eps_n, eps_b are taken at foot points near them).
    axes : ndarray, shape (N, 3), optional
        Desired tool axis at each point, when it varies along the path.

    Returns
    -------
    q : (N, m) joint positions, rad.
    residual : (N,) residual norm of each solution.
    sigma_min : (N,) smallest singular value of the row-normalised constraint Jacobian (the
        m - 1 components without eps_t) at each solution (see :func:`jacobian_rank`).

    Raises
    ------
    InputError
        An unreachable or singular sample, a constraint Jacobian that loses rank, a solution outside
        the joint limits or a jump, naming the sample and the pose.
    """
    N = len(P)
    q = np.empty((N, robot.m))
    residual = np.empty(N)
    names = task.components(tangential=False)
    J = np.empty((N, len(names), robot.m))
    guess = np.asarray(seed, dtype=float)
    for k in range(N):
        s_k = None if s_desired is None else float(s_desired[k])
        a_k = None if axes is None else axes[k]
        try:
            q[k], residual[k], J[k] = solve_pose(robot, task, P[k], guess, s_desired=s_k, axis=a_k)
        except IKFailure as exc:
            # Say why when the constraints themselves are dependent where Newton got stuck.
            where = f"path sample {k} ({_pose(task, P[k])})"
            J_stuck = _residual_and_jacobian(robot, task, exc.q, P[k], s_k, a_k)[3]

            def label(_: int, where: str = where) -> str:
                return where

            jacobian_rank(J_stuck[None], names, label=label)
            raise InputError(
                f"path sample {k} is out of reach or singular ({exc}): {_pose(task, P[k])}"
            ) from None
        outside = np.flatnonzero((q[k] < robot.lower) | (q[k] > robot.upper))
        if len(outside):
            j = int(outside[0])
            raise InputError(
                f"path sample {k} needs {robot.joint_names[j]} = {q[k, j]:.4f} rad, outside its "
                f"limits [{robot.lower[j]:.4f}, {robot.upper[j]:.4f}]: {_pose(task, P[k])}"
            )
        jump = float(np.max(np.abs(q[k] - q[k - 1]))) if k else 0.0
        if jump > max_step:
            raise InputError(
                f"path sample {k}: inverse kinematics jumps by {jump:.3f} rad (a singularity or "
                f"branch change): {_pose(task, P[k])}"
            )
        # Extrapolate the last two solutions: Newton then needs one or two steps.
        guess = 2.0 * q[k] - q[k - 1] if k else q[k]
    sigma_min = jacobian_rank(J, names, label=lambda k: f"path sample {k} ({_pose(task, P[k])})")
    # Its own contiguous array rather than a column view of the SVD's: the path cache stores it
    # so, and a path from the cache then has the same layout as a computed one.
    return q, residual, np.ascontiguousarray(sigma_min)
