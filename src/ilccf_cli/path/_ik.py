"""Inverse kinematics of the desired path: position, tool axis and q6 (six equations)."""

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
    robot: Robot, task: ContourTask, q: FloatArray, P: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """IK residual, its Jacobian, the tool axis and the constraint Jacobian at q.

    F (6,) = [P(q) - P; eps_o1; eps_o2; eps_q6], G (6, m) = dF/dq, O (3,), J (5, m) = d eps / dq.
    """
    kin = robot.kinematics(q)
    eps, J = task.error(kin, q)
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
) -> tuple[FloatArray, float, FloatArray]:
    """Newton's method for q with tool position P (m), tool axis O_d and q6 = q6_d.

    Returns the solution (m,), its residual norm (m and rad mixed, as the equations are) and the
    5-component constraint Jacobian (5, m) there.
    Raises IKFailure if Newton does not converge or lands on the opposite tool axis.
    """
    q = np.array(seed, dtype=float)
    for _ in range(max_iter):
        F, G, O, J = _residual_and_jacobian(robot, task, q, P)
        residual = float(np.linalg.norm(F))
        if residual < tol and O @ task.tool_axis > 0.0:
            return q, residual, J
        try:
            step = np.linalg.solve(G, -F)
        except np.linalg.LinAlgError:
            raise IKFailure("singular IK Jacobian", q) from None
        largest = float(np.max(np.abs(step)))
        if largest > 0.2:  # keep Newton inside the region where the linearisation holds
            step *= 0.2 / largest
        q = q + step
    F, _, O, J = _residual_and_jacobian(robot, task, q, P)
    residual = float(np.linalg.norm(F))
    if residual < 1e-10 and O @ task.tool_axis > 0.0:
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
    robot: Robot, task: ContourTask, P: FloatArray, seed: FloatArray, max_step: float = 0.05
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

    Returns
    -------
    q : (N, m) joint positions, rad.
    residual : (N,) residual norm of each solution.
    sigma_min : (N,) smallest singular value of the row-normalised 5-component constraint
        Jacobian at each solution (see :func:`jacobian_rank`).

    Raises
    ------
    InputError
        An unreachable or singular sample, a constraint Jacobian that loses rank, a solution outside
        the joint limits or a jump, naming the sample and the pose.
    """
    N = len(P)
    q = np.empty((N, robot.m))
    residual = np.empty(N)
    J = np.empty((N, 5, robot.m))
    names = task.components(tangential=False)
    guess = np.asarray(seed, dtype=float)
    for k in range(N):
        try:
            q[k], residual[k], J[k] = solve_pose(robot, task, P[k], guess)
        except IKFailure as exc:
            # Say why when the constraints themselves are dependent where Newton got stuck.
            where = f"path sample {k} ({_pose(task, P[k])})"
            _, J_stuck = task.error(robot.kinematics(exc.q), exc.q)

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
    return q, residual, sigma_min
