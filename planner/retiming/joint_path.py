"""The joint path ``q(s)`` of a geometric path: static IK along the grid, exact path derivatives.

At each grid point the tool pose ``(R(s_i), p(s_i))`` is solved by Newton's method on the
``LOCAL_WORLD_ALIGNED`` frame Jacobian ``J = [J_p; J_omega]`` (Pinocchio), started from a second-order
prediction ``q_{i-1} + q_s h + q_ss h^2 / 2`` off the previous point (continuity from point to point).
The error is ``e = [p* - p; Log(R* R^T)]`` (world frame) and the step ``J dq = e``.

For a non-redundant arm (``nv = 6``) the path derivatives follow from differential kinematics, exactly
(no spline fit):

    J(q) q_s  = [v_s; omega_s]
    J(q) q_ss = [v_ss; omega_ss] - Jdot(q, q_s) q_s

where ``Jdot(q, q_s) q_s`` is the frame's classical acceleration at velocity ``q_s`` and zero joint
acceleration (:func:`pinocchio.getFrameClassicalAcceleration`).

A grid point whose pose is out of reach (Newton does not converge), whose solution leaves the joint
range, or where the arm is singular (manipulability ``sqrt(det(J J^T))`` below the threshold) raises an
:class:`~planner.errors.InputError` naming ``s`` (the time on the original reference) and the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
import pinocchio as pin

from planner.errors import InputError, LimitError, SingularityError
from planner.retiming.path import GeometricPath

__all__ = ["JointPath", "solve_joint_path"]

_NEWTON_TOL = 1e-11  # [rad] and [m]
_NEWTON_ITERATIONS = 25


@dataclass(frozen=True, eq=False)
class JointPath:
    """``q(s)`` and its exact derivatives on the grid of a :class:`GeometricPath`.

    Attributes:
        s: grid ``(n,)`` [s of the original reference].
        q: joint positions ``(n, nq)`` [rad].
        q_s: ``dq/ds`` ``(n, nv)`` [rad per s of the reference].
        q_ss: ``d^2q/ds^2`` ``(n, nv)``.
        manipulability: ``sqrt(det(J J^T))`` ``(n,)``.
        iterations: Newton iterations per point ``(n,)``.
    """

    s: np.ndarray
    q: np.ndarray
    q_s: np.ndarray
    q_ss: np.ndarray
    manipulability: np.ndarray
    iterations: np.ndarray


def _where(path: GeometricPath, i: int) -> str:
    return f"s = {path.s[i]:.6g} (t = {path.s[i]:.6g} s on the original reference, grid point {i})"


@nb.njit(cache=True, nogil=True)
def _solve(A, b):  # pragma: no cover - compiled
    """``A x = b`` for a small square ``A`` by Gaussian elimination with partial pivoting; a zero
    pivot gives a zero row of ``x`` (the caller checks the manipulability)."""
    n = A.shape[0]
    M = A.copy()
    x = b.copy()
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(M[i, k]) > abs(M[p, k]):
                p = i
        if p != k:
            for j in range(n):
                M[k, j], M[p, j] = M[p, j], M[k, j]
            x[k], x[p] = x[p], x[k]
        if M[k, k] == 0.0:
            continue
        for i in range(k + 1, n):
            f = M[i, k] / M[k, k]
            for j in range(k, n):
                M[i, j] -= f * M[k, j]
            x[i] -= f * x[k]
    for k in range(n - 1, -1, -1):
        acc = x[k]
        for j in range(k + 1, n):
            acc -= M[k, j] * x[j]
        x[k] = acc / M[k, k] if M[k, k] != 0.0 else 0.0
    return x


def _newton(model, data, fid, q, R_ref, p_ref):
    """Newton's method on the pose; returns q, J, error norms, iterations."""
    LWA = pin.LOCAL_WORLD_ALIGNED
    e = np.zeros(6)
    for it in range(_NEWTON_ITERATIONS + 1):
        J = pin.computeFrameJacobian(model, data, q, fid, LWA)
        M = data.oMf[fid]
        e[:3] = p_ref - M.translation
        e[3:] = pin.log3(R_ref @ M.rotation.T)
        ep, eo = math.sqrt(e[:3] @ e[:3]), math.sqrt(e[3:] @ e[3:])
        if ep <= _NEWTON_TOL and eo <= _NEWTON_TOL:
            return q, J, eo, ep, it
        if it == _NEWTON_ITERATIONS:
            break
        q = pin.integrate(model, q, _solve(J, e))
    return q, J, eo, ep, _NEWTON_ITERATIONS


def solve_joint_path(
    robot: Any, frame_id: int, path: GeometricPath, q_start: np.ndarray, *, min_manipulability: float = 1e-3
) -> JointPath:
    """Solve ``q(s)`` along the grid of ``path`` from ``q_start`` (the solution at ``s_0``).

    Args:
        robot: a :class:`robots.Robot` with ``nv = 6`` (non-redundant).
        frame_id: the tracked frame's id in ``robot.model``.
        path: the geometric path.
        q_start: configuration at the first grid point [rad] (solved on the pose again, to 1e-11).
        min_manipulability: the lowest manipulability accepted along the path.

    Raises:
        InputError: a pose out of reach at some ``s``; :class:`~planner.errors.LimitError` a joint
            leaving its range; :class:`~planner.errors.SingularityError` a singular crossing. Each
            names ``s`` and the time on the original reference.
    """
    model = robot.model
    nv = int(model.nv)
    if nv != 6 or int(model.nq) != 6:
        raise InputError(
            f"retiming needs a non-redundant arm (6 joints, a square Jacobian); robot "
            f"'{getattr(robot, 'name', '?')}' has nv = {nv} (a redundant arm needs a null-space choice, "
            "not implemented)",
            item="robot",
        )
    data = model.createData()
    n = path.s.shape[0]
    q = np.zeros((n, 6))
    q_s = np.zeros((n, 6))
    q_ss = np.zeros((n, 6))
    manip = np.zeros(n)
    iters = np.zeros(n, dtype=int)
    lower = np.asarray(robot.position_lower, dtype=float)
    upper = np.asarray(robot.position_upper, dtype=float)
    names = tuple(robot.joint_names)
    twist_s, twist_ss = path.twist_s, path.twist_ss
    zero = np.zeros(6)
    LWA = pin.LOCAL_WORLD_ALIGNED
    guess = np.array(q_start, dtype=float)
    for i in range(n):
        if i > 0:
            h = path.s[i] - path.s[i - 1]
            guess = q[i - 1] + q_s[i - 1] * h + 0.5 * q_ss[i - 1] * h * h
        qi, J, eo, ep, it = _newton(model, data, frame_id, guess, path.rotation[i], path.position[i])
        if it == _NEWTON_ITERATIONS:
            raise InputError(
                f"the path leaves the reachable set at {_where(path, i)}: the static IK stopped at "
                f"{eo:.3g} rad, {ep:.3g} m from the pose after {it} iterations",
                item=f"s = {path.s[i]:.6g}",
            )
        w = abs(float(np.linalg.det(J)))  # sqrt(det(J J^T)) for a square J
        if w < min_manipulability:
            raise SingularityError(
                f"the path crosses a singularity at {_where(path, i)}: manipulability {w:.3g} < "
                f"{min_manipulability:.3g}",
                item=f"s = {path.s[i]:.6g}",
            )
        out = (qi < lower - 1e-9) | (qi > upper + 1e-9)
        if out.any():
            j = int(np.flatnonzero(out)[0])
            raise LimitError(
                f"the joint path leaves the joint range at {_where(path, i)}: joint '{names[j]}' at "
                f"{qi[j]:.6g} rad, allowed [{lower[j]:.6g}, {upper[j]:.6g}]",
                item=f"joint '{names[j]}'",
                value=float(qi[j]),
                lower=float(lower[j]),
                upper=float(upper[j]),
            )
        if i > 0:
            jump = float(np.abs(qi - guess).max())
            if jump > 0.1 + 10.0 * float(np.abs(q_s[i - 1]).max()) * (path.s[i] - path.s[i - 1]):
                raise InputError(
                    f"the joint path is not continuous at {_where(path, i)}: the IK jumped {jump:.3g} rad "
                    "from the prediction (another IK branch); refine the grid (grid_points)",
                    item=f"s = {path.s[i]:.6g}",
                )
        qs = _solve(J, twist_s[i])
        pin.forwardKinematics(model, data, qi, qs, zero)
        drift = pin.getFrameClassicalAcceleration(model, data, frame_id, LWA).vector
        q[i], q_s[i], manip[i], iters[i] = qi, qs, w, it
        q_ss[i] = _solve(J, twist_ss[i] - drift)
    return JointPath(s=path.s, q=q, q_s=q_s, q_ss=q_ss, manipulability=manip, iterations=iters)
