"""Equivalent contour error (SPEC section 2, eq. 78, with the tangential component of R2).

One component per constraint, in this order (names are used by configs, HDF5 and reports). For the
paper's circle on a six-joint arm:

======  =====================  =====  ==============================================
name    value                  unit   constraint
======  =====================  =====  ==============================================
eps_p1  |P - c|^2 - R^2        m^2    P on the sphere through the circle
eps_p2  n . (P - c)            m      P in the plane of the circle
eps_o1  u1 . O                 1      tool axis O along O_d (first orthogonal axis)
eps_o2  u2 . O                 1      tool axis O along O_d (second orthogonal axis)
eps_q6  q6 - q6_d              rad    no rotation about the tool axis
eps_t   t . (P - P_d)          m      tangential tracking error (R2), optional
======  =====================  =====  ==============================================

u1, u2 are unit vectors orthogonal to O_d: for O_d = (0, 0, -1) they are the base x and y axes, so
eps_o1 = O_x and eps_o2 = O_y as in the paper. J = d eps / d q is analytic from the frame Jacobian:
dP/dq = Jv and dO/dq = -[O]x Jw.

Held joints. The paper's eps_q6 holds the last joint, because rotation about the tool axis is
free. On an arm of m joints every joint in ``held`` gets such a component, ``eps_q<i>`` = q_i -
q_i,d (i counted from 1): 2 position + 2 orientation + (m - 5) held + the tangential one make
p = m, and H = J C B is square for every m (the paper's design, without eps_t, has p = m - 1).

Any other path (segments). The sphere and the plane are the circle's global constraints. For a
curve that is not a circle the error is defined locally, at the foot point C(s*) of the measured
point P (the path's point nearest to P, near the sample's desired arc length) and the frame
(t, n, b) there (see ``_segments.py``):

======  =====================  =====  ==============================================
eps_n   n . (P - C(s*))        m      normal offset
eps_b   b . (P - C(s*))        m      binormal offset
eps_t   s* - s(k)              m      arc-length lag (R2), gradient t(s*) on the curve
======  =====================  =====  ==============================================

Both vanish exactly on the curve near the desired point, and their gradient is (n, b) at the foot
point. On a circle (n inward, b the plane normal) the two forms agree to first order: with
P = C + delta, delta = eps_n n + eps_b b, eps_p1 = |C - c + delta|^2 - R^2 = -2 R eps_n +
|delta|^2 = -2 R eps_n + O(|delta|^2), and eps_p2 = b . (P - c) = eps_b exactly
(``tests/test_segments.py`` checks both).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ilccf_cli.errors import InputError
from ilccf_cli.path._circle import Circle
from ilccf_cli.path._orientation import check_keys
from ilccf_cli.path._segments import Curve, FrameTable, frame_table
from ilccf_cli.robot import Kinematics, Robot

FloatArray = NDArray[np.float64]

COMPONENTS: tuple[str, ...] = ("eps_p1", "eps_p2", "eps_o1", "eps_o2", "eps_q6", "eps_t")
COMPONENT_UNITS: tuple[str, ...] = ("m^2", "m", "1", "1", "rad", "m")
#: Units of the components by name (held joints: ``eps_q<i>``, rad; m for a prismatic joint).
UNITS: dict[str, str] = {
    "eps_p1": "m^2",
    "eps_p2": "m",
    "eps_n": "m",
    "eps_b": "m",
    "eps_o1": "1",
    "eps_o2": "1",
    "eps_t": "m",
}


def component_unit(name: str) -> str:
    """Unit of a component by its name (``eps_q<i>``: rad)."""
    return UNITS.get(name, "rad")


def orthogonal_axes(axis: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Unit vectors u1, u2 orthogonal to the unit ``axis``.

    u1 is the base x-axis projected orthogonally to ``axis`` (the y-axis if ``axis`` is along x),
    u2 = u1 x axis. For axis = (0, 0, -1): u1 = (1, 0, 0), u2 = (0, 1, 0).
    """
    for e in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        projected = e - (e @ axis) * axis
        if np.linalg.norm(projected) > 1e-6:
            u1 = projected / np.linalg.norm(projected)
            return u1, np.cross(u1, axis)
    raise InputError(f"tool axis must be a non-zero vector, found {list(axis)}")  # unreachable


def orthogonal_axes_batch(axes: FloatArray) -> tuple[FloatArray, FloatArray]:
    """:func:`orthogonal_axes` of every row of the unit ``axes`` (N, 3): u1, u2 (N, 3)."""
    x = np.array([1.0, 0.0, 0.0])
    u1 = x - (axes @ x)[:, None] * axes
    y_rows = np.linalg.norm(u1, axis=1) <= 1e-6  # an axis along x: project y instead
    if np.any(y_rows):
        y = np.array([0.0, 1.0, 0.0])
        u1[y_rows] = y - (axes[y_rows] @ y)[:, None] * axes[y_rows]
    u1 /= np.linalg.norm(u1, axis=1, keepdims=True)
    return u1, np.cross(u1, axes)


@dataclass(frozen=True)
class ContourTask:
    """The constraints that define the desired contour: path, tool axis and held joints.

    Attributes
    ----------
    circle : the paper's circle (sphere and plane components), or None for a curve.
    tool_axis : (3,) unit desired tool axis O_d.
    u1, u2 : (3,) unit vectors orthogonal to O_d (see module docstring).
    held : indices in q of the held joints (the paper: the last joint).
    held_values : (len(held),) their desired angles, rad.
    curve : the path when it is not the paper's circle (local eps_n, eps_b components).
    table : the curve's points and frames every 10 um (foot points).
    axis_keys : (fractions (n,), unit axes (n, 3)) of a tool axis interpolated along the path
        (``_orientation.py``), or None for the fixed ``tool_axis`` (then the first key's axis).
    """

    circle: Circle | None
    tool_axis: FloatArray
    u1: FloatArray
    u2: FloatArray
    held: tuple[int, ...]
    held_values: FloatArray
    curve: Curve | None = None
    table: FrameTable | None = None
    axis_keys: tuple[FloatArray, FloatArray] | None = None

    @property
    def q6(self) -> float:
        """Desired angle of the first held joint, rad (the paper's q6_d)."""
        return float(self.held_values[0])

    @property
    def q6_index(self) -> int:
        """Index in q of the first held joint (the paper's q6)."""
        return self.held[0]

    @property
    def local(self) -> bool:
        """True when the position components are the local eps_n, eps_b (not a circle)."""
        return self.circle is None

    def components(self, tangential: bool) -> tuple[str, ...]:
        """Names of the components evaluated with or without eps_t."""
        position = ("eps_n", "eps_b") if self.local else ("eps_p1", "eps_p2")
        held = tuple(f"eps_q{i + 1}" for i in self.held)
        return (*position, "eps_o1", "eps_o2", *held, *(("eps_t",) if tangential else ()))

    def distance(self, P: FloatArray) -> FloatArray:
        """Distance (N,) from tool positions P (N, 3) to the path, m."""
        if self.circle is not None:
            return self.circle.distance(P)
        assert self.curve is not None  # a task has a circle or a curve (built by contour_task)
        return self.curve.distance(P)

    def error(
        self,
        kin: Kinematics,
        q: FloatArray,
        Pd: FloatArray | None = None,
        tangent: FloatArray | None = None,
        s_desired: float | None = None,
        at_desired: bool = False,
        axis: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Contour error eps (p,) and its Jacobian J (p, m) at one configuration.

        Parameters
        ----------
        kin : Kinematics
            Tool pose and Jacobians at q.
        q : ndarray, shape (m,)
            Joint positions, rad.
        Pd : ndarray, shape (3,), optional
            Desired tool position at this sample, m (needed for a curve).
        tangent : ndarray, shape (3,), optional
            Unit path tangent at this sample. With both ``Pd`` and ``tangent`` the tangential
            component eps_t is appended.
        s_desired : float, optional
            Desired arc length at this sample, m, near which the foot point is sought (needed
            for a curve).
        at_desired : bool
            See :func:`contour_errors_from_poses`.
        axis : ndarray, shape (3,), optional
            The desired tool axis at this sample when it varies along the path (axis_keys).
        """
        if self.circle is not None and len(self.held) == 1 and axis is None:
            return self.error_circle(kin, q, Pd, tangent)  # the paper's case, as it always was
        eps, J = contour_errors_from_poses(
            self,
            q[None],
            kin.P[None],
            kin.R[None],
            kin.J[None],
            None if Pd is None else Pd[None],
            None if tangent is None else tangent[None],
            None if s_desired is None else np.array([s_desired]),
            at_desired,
            None if axis is None else axis[None],
        )
        return eps[0], J[0]

    def error_circle(
        self,
        kin: Kinematics,
        q: FloatArray,
        Pd: FloatArray | None = None,
        tangent: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """:meth:`error` for the paper's circle and one held joint, written out per sample.

        Kept as it was before held joints and curves, so that the inverse kinematics of the
        paper's circle stays bit-identical; the batch :func:`contour_errors_from_poses` is tested
        against it.
        """
        c = self.circle
        assert c is not None and len(self.held) == 1
        P = kin.P
        O = kin.R[:, 2]
        d = P - c.center
        # Rows of G act on the stacked Jacobian [Jv; Jw]: d eps = G [dP; omega], using
        # d(u . O) = u . (omega x O) = (O x u) . omega. The small rows are built from plain
        # floats (the same numbers as numpy scalars, without their per-element cost); every
        # product is the BLAS call it always was (ndarray.dot reaches the same routine as @).
        ox, oy, oz = O.tolist()
        S = np.array([[0.0, -oz, oy], [oz, 0.0, -ox], [-oy, ox, 0.0]])  # S v = O x v
        w1, w2 = S.dot(self.u1).tolist(), S.dot(self.u2).tolist()
        dx, dy, dz = d.tolist()
        # G (p, 6) row by row, flat: the eps_p1, eps_p2, eps_o1, eps_o2, eps_q6 (set below) rows
        G = [2.0 * dx, 2.0 * dy, 2.0 * dz, 0.0, 0.0, 0.0, *c.normal.tolist(), 0.0, 0.0, 0.0]
        G += [0.0, 0.0, 0.0, *w1, 0.0, 0.0, 0.0, *w2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        i6 = self.q6_index
        values = [d.dot(d) - c.radius**2, c.normal.dot(d), self.u1.dot(O), self.u2.dot(O)]
        values.append(q[i6] - self.q6)
        if Pd is not None and tangent is not None:
            G += [*tangent.tolist(), 0.0, 0.0, 0.0]
            values.append(tangent.dot(P - Pd))
        J = np.array(G).reshape(len(values), 6).dot(kin.J)
        J[4] = 0.0
        J[4, i6] = 1.0
        eps = np.array(values)
        return eps, J


def contour_task(
    path: Circle | Curve,
    tool_axis: FloatArray,
    q6: float | FloatArray,
    m: int,
    held: tuple[int, ...] | None = None,
    axis_keys: tuple[FloatArray, FloatArray] | None = None,
) -> ContourTask:
    """Build the task for a circle or a curve, a desired tool axis and the held joints.

    The tool axis is normalised here. ``held`` (default: the last joint, index m - 1) are held at
    the angles ``q6`` (rad, one per held joint, or one number for one held joint).
    """
    axis = np.asarray(tool_axis, dtype=float)
    norm = float(np.linalg.norm(axis))
    if not norm > 1e-12:
        raise InputError(f"tool axis must be a non-zero vector, found {list(axis)}")
    axis = axis / norm
    u1, u2 = orthogonal_axes(axis)
    held = (m - 1,) if held is None else tuple(int(i) for i in held)
    values = np.atleast_1d(np.asarray(q6, dtype=float)).copy()
    if values.shape != (len(held),):
        raise InputError(
            f"expected one desired angle per held joint ({len(held)}), found {values.size}"
        )
    if axis_keys is not None:
        axis_keys = check_keys(*axis_keys)
        axis = axis_keys[1][0]
        u1, u2 = orthogonal_axes(axis)
    if isinstance(path, Circle):
        return ContourTask(path, axis, u1, u2, held, values, None, None, axis_keys)
    return ContourTask(None, axis, u1, u2, held, values, path, frame_table(path), axis_keys)


def contour_errors(
    robot: Robot,
    task: ContourTask,
    q: FloatArray,
    Pd: FloatArray | None = None,
    tangent: FloatArray | None = None,
    s_desired: FloatArray | None = None,
    axes: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Batch of :meth:`ContourTask.error`: q (N, m) -> eps (N, p), J (N, p, m)."""
    P, R, J6 = robot.kinematics_batch(q)
    return contour_errors_from_poses(task, q, P, R, J6, Pd, tangent, s_desired, axes=axes)


def contour_errors_from_poses(
    task: ContourTask,
    q: FloatArray,
    P: FloatArray,
    R: FloatArray,
    J6: FloatArray,
    Pd: FloatArray | None = None,
    tangent: FloatArray | None = None,
    s_desired: FloatArray | None = None,
    at_desired: bool = False,
    axes: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Vectorised :meth:`ContourTask.error` over N samples whose kinematics are known.

    Parameters
    ----------
    task : ContourTask
        The constraints.
    q : ndarray, shape (N, m)
        Joint positions, rad.
    P, R, J6 : ndarray, shapes (N, 3), (N, 3, 3), (N, 6, m)
        Tool positions (m), orientations and base-frame Jacobians (:meth:`Robot.kinematics_batch`).
    Pd, tangent : ndarray, shape (N, 3), optional
        Desired points (m) and unit tangents; with both, eps_t is appended.
    s_desired : ndarray, shape (N,), optional
        Desired arc length of each sample, m: the foot points are sought near it. Required for
        a curve (eps_n, eps_b), unused for the circle.
    at_desired : bool
        For a curve: take the frame at s_desired itself instead of at the foot point of P (the
        same when P is the desired point, as in the inverse kinematics; no search).
    axes : ndarray, shape (N, 3), optional
        Desired tool axis of each sample when it varies along the path (``axis_keys``);
        eps_o1, eps_o2 are then taken against the axes orthogonal to each.

    Returns
    -------
    eps : ndarray, shape (N, p)
    J : ndarray, shape (N, p, m)
    """
    N, m = q.shape
    tangential = Pd is not None and tangent is not None
    n_held = len(task.held)
    p = 4 + n_held + (1 if tangential else 0)
    O = R[:, :, 2]
    Jv, Jw = J6[:, :3, :], J6[:, 3:, :]
    eps = np.empty((N, p))
    J = np.zeros((N, p, m))
    c = task.circle
    if c is not None:
        d = P - c.center
        eps[:, 0] = np.einsum("ti,ti->t", d, d) - c.radius**2
        J[:, 0] = 2.0 * np.einsum("ti,tij->tj", d, Jv)
        eps[:, 1] = d @ c.normal
        J[:, 1] = np.einsum("i,tij->tj", c.normal, Jv)
    else:
        if s_desired is None or task.table is None:
            raise ValueError("the local contour error of a curve needs the desired arc length")
        if at_desired:  # P is on the path at s_desired (the inverse kinematics): no search
            s_star = np.asarray(s_desired, dtype=float)
            C, t_star, n, b = task.table.at(s_star)
        else:
            s_star, C, t_star, n, b = task.table.foot(P, s_desired)
        offset = P - C
        for row, axis in ((0, n), (1, b)):
            eps[:, row] = np.einsum("ti,ti->t", axis, offset)
            J[:, row] = np.einsum("ti,tij->tj", axis, Jv)
    if axes is None:
        for row, u in ((2, task.u1), (3, task.u2)):
            eps[:, row] = O @ u
            J[:, row] = np.einsum("ti,tij->tj", np.cross(O, u), Jw)  # d(u.O) = (O x u).omega
    else:
        for row, us in zip((2, 3), orthogonal_axes_batch(np.asarray(axes)), strict=True):
            eps[:, row] = np.einsum("ti,ti->t", O, us)
            J[:, row] = np.einsum("ti,tij->tj", np.cross(O, us), Jw)
    for h, (index, value) in enumerate(zip(task.held, task.held_values, strict=True)):
        eps[:, 4 + h] = q[:, index] - value
        J[:, 4 + h, index] = 1.0
    if tangential and c is None:  # a curve: the arc-length lag of the foot point
        eps[:, p - 1] = s_star - s_desired
        J[:, p - 1] = np.einsum("ti,tij->tj", t_star, Jv)
    elif Pd is not None and tangent is not None:
        eps[:, p - 1] = np.einsum("ti,ti->t", tangent, P - Pd)
        J[:, p - 1] = np.einsum("ti,tij->tj", tangent, Jv)
    return eps, J


def position_contour_error(path: Circle | ContourTask, P: FloatArray) -> FloatArray:
    """Distance (N,) from tool positions P (N, 3) to the circle (or the task's path), m."""
    return path.distance(P)


def orientation_contour_error(tool_axis: FloatArray, O: FloatArray) -> FloatArray:
    """Angle (N,) between tool axes O (N, 3) and the desired axis O_d (3,) or (N, 3), rad."""
    O = np.asarray(O, dtype=float)
    cross = np.linalg.norm(np.cross(O, tool_axis), axis=-1)
    if np.ndim(tool_axis) == 2:  # one desired axis per sample (axis_keys)
        return np.arctan2(cross, np.einsum("ti,ti->t", O, tool_axis))
    return np.arctan2(cross, O @ tool_axis)


def reported_errors(
    robot: Robot, task: ContourTask, q: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Position contour error (N,) in mm and orientation contour error (N,) in rad at q (N, m)."""
    P = np.empty((len(q), 3))
    O = np.empty((len(q), 3))
    for k, qk in enumerate(q):
        P[k], R = robot.tool_pose(qk)
        O[k] = R[:, 2]
    return 1e3 * position_contour_error(task, P), orientation_contour_error(task.tool_axis, O)


def jacobian_rank(
    J: FloatArray,
    names: tuple[str, ...],
    tol: float = 1e-6,
    label: Callable[[int], str] | None = None,
) -> FloatArray:
    """Smallest singular value (N,) of the row-normalised constraint Jacobians J (N, p, m).

    Each row is scaled to unit norm first so that components in different units compare. A value
    below ``tol`` (or a row of zeros) means the constraints are dependent at that sample: an
    InputError names the sample (through ``label(k)``, default ``"sample k"``) and the components.
    """
    label = label or (lambda k: f"sample {k}")
    norms = np.linalg.norm(J, axis=2)
    for k, row in enumerate(norms):
        zero = [names[i] for i in np.flatnonzero(row < 1e-12)]
        if zero:
            raise InputError(
                f"constraint Jacobian loses rank at {label(k)}: {', '.join(zero)} "
                "has zero gradient (a second-order constraint?)"
            )
    Jn = J / norms[:, :, None]
    U, S, _ = np.linalg.svd(Jn)
    smin = S[:, -1]
    bad = np.flatnonzero(smin < tol)
    if len(bad):
        k = int(bad[0])
        involved = [names[i] for i in np.flatnonzero(np.abs(U[k, :, -1]) > 0.1)]
        raise InputError(
            f"constraint Jacobian loses rank at {label(k)} (smallest singular value "
            f"{smin[k]:.2e} after row scaling): components {', '.join(involved)} are dependent"
        )
    return smin
