"""The limits of a retiming as TOPP-RA's canonical linear constraints on ``(u, x) = (sddot, sdot^2)``.

At every grid point each limit is linear in ``(u, x)`` (math note, section 2):

    joint velocity        q_s^2 x <= v_max^2                    (componentwise: a bound on x)
    joint acceleration    -a_max <= q_s u + q_ss x <= a_max     (componentwise)
    tool angular speed    |omega_s|^2 x <= w_max^2              (a bound on x)
    tool angular accel.   |omega_s u + omega_ss x| <= alpha_max (a norm bound)

and the same for the tool's linear speed and acceleration with ``v_s``, ``v_ss``. The norm bound on the
acceleration is conic in ``(u, x)``; as the acceleration ``A z`` (``A = [omega_s, omega_ss]``, ``z = (u,
x)``) lies in a plane, ``|A z| = |Rm z|`` with ``A = Q Rm`` (reduced QR), and the disc ``|Rm z| <=
alpha_max`` is replaced by its inscribed regular polygon of :data:`POLYGON_SIDES` sides:
``|d_k . Rm z| <= alpha_max cos(pi / sides)`` for ``sides / 2`` directions ``d_k``. The polygon lies
inside the disc (the limit is never exceeded) and reaches at least ``cos(pi / sides) = 0.995`` of it in
every direction.

:class:`GridConstraint` hands precomputed rows to ``toppra`` (its ``LinearConstraint`` protocol), with
the interpolation discretization for the acceleration rows (the rows of point ``i + 1`` are also
imposed with ``u_i``, so the bound holds at both ends of each interval).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.retiming.joint_path import JointPath
from planner.retiming.path import MAX_PATH_SPEED, GeometricPath

__all__ = ["POLYGON_SIDES", "LimitRows", "Limits", "build_rows"]

#: sides of the polygon replacing a norm bound on an acceleration (inside the disc, >= 0.995 of it)
POLYGON_SIDES = 32


@dataclass(frozen=True)
class Limits:
    """The limits of one retiming (None: not imposed). Units SI, world frame.

    Attributes:
        joint_velocity, joint_acceleration: ``(nv,)`` [rad/s], [rad/s^2].
        angular_velocity, angular_acceleration: tool norms [rad/s], [rad/s^2].
        linear_velocity, linear_acceleration: tool origin norms [m/s], [m/s^2].
        jerk: joint and tool angular jerk [rad/s^3] (the jerk-limited law only).
    """

    joint_velocity: np.ndarray | None = None
    joint_acceleration: np.ndarray | None = None
    angular_velocity: float | None = None
    angular_acceleration: float | None = None
    linear_velocity: float | None = None
    linear_acceleration: float | None = None
    jerk: float | None = None

    def scaled(self, factor: float) -> Limits:
        """The same limits with the velocity bounds times ``factor`` and the acceleration bounds times
        ``factor^2`` (the limits a law slowed down ``1/factor`` times uses to the same fraction)."""

        def mul(v, k):
            return None if v is None else v * k

        return Limits(
            mul(self.joint_velocity, factor),
            mul(self.joint_acceleration, factor**2),
            mul(self.angular_velocity, factor),
            mul(self.angular_acceleration, factor**2),
            mul(self.linear_velocity, factor),
            mul(self.linear_acceleration, factor**2),
            mul(self.jerk, factor**3),
        )


@dataclass(frozen=True, eq=False)
class LimitRows:
    """Canonical rows on the grid: ``lo <= a u + b x <= hi`` per row, ``x <= x_max`` per point.

    Attributes:
        a, b: ``(n, m)`` coefficients of ``u`` and ``x``.
        hi: ``(m,)`` upper bounds (``lo = -hi``).
        x_max: ``(n,)`` upper bound of ``x = sdot^2`` from the velocity limits (and the cap).
    """

    a: np.ndarray
    b: np.ndarray
    hi: np.ndarray
    x_max: np.ndarray


def _polygon_rows(first: np.ndarray, second: np.ndarray, bound: float):
    """Rows ``(a, b)`` ``(n, sides/2)`` and bound of ``|first u + second x| <= bound`` (inscribed polygon)."""
    A = np.stack([first, second], axis=2)  # (n, 3, 2)
    Rm = np.linalg.qr(A, mode="r")  # (n, 2, 2): |A z| = |Rm z|
    k = POLYGON_SIDES // 2
    theta = np.pi * np.arange(k) / k
    D = np.stack([np.cos(theta), np.sin(theta)], axis=1)  # (k, 2)
    rows = np.einsum("kj,njc->nkc", D, Rm)  # (n, k, 2)
    return rows[:, :, 0], rows[:, :, 1], np.full(k, bound * np.cos(np.pi / POLYGON_SIDES))


def _x_bound(rate_s: np.ndarray, limit) -> np.ndarray:
    """``min_j (limit_j / |rate_s_j|)^2`` per point (``rate_s`` ``(n, k)``; inf where the rate is 0)."""
    with np.errstate(divide="ignore", over="ignore"):  # a huge limit: no bound (inf), then capped
        return np.min((np.asarray(limit) / np.abs(rate_s)) ** 2, axis=1)


def build_rows(path: GeometricPath, joints: JointPath, limits: Limits) -> LimitRows:
    """The canonical rows of every limit set in ``limits`` on the grid of ``path``."""
    n = path.s.shape[0]
    a_parts: list[np.ndarray] = []
    b_parts: list[np.ndarray] = []
    hi_parts: list[np.ndarray] = []
    x_max = np.full(n, MAX_PATH_SPEED**2)
    if limits.joint_velocity is not None:
        x_max = np.minimum(x_max, _x_bound(joints.q_s, limits.joint_velocity))
    if limits.joint_acceleration is not None:
        a_parts.append(joints.q_s)
        b_parts.append(joints.q_ss)
        hi_parts.append(np.asarray(limits.joint_acceleration, dtype=float))
    for speed, accel, rate, rate_s in (
        (limits.angular_velocity, limits.angular_acceleration, path.omega_s, path.omega_ss),
        (limits.linear_velocity, limits.linear_acceleration, path.v_s, path.v_ss),
    ):
        if speed is not None:
            norm = np.linalg.norm(rate, axis=1, keepdims=True)
            x_max = np.minimum(x_max, _x_bound(norm, [speed]))
        if accel is not None:
            a, b, hi = _polygon_rows(rate, rate_s, accel)
            a_parts.append(a)
            b_parts.append(b)
            hi_parts.append(hi)
    if not a_parts:
        a_parts, b_parts, hi_parts = [np.zeros((n, 0))], [np.zeros((n, 0))], [np.zeros(0)]
    return LimitRows(
        a=np.ascontiguousarray(np.concatenate(a_parts, axis=1)),
        b=np.ascontiguousarray(np.concatenate(b_parts, axis=1)),
        hi=np.concatenate(hi_parts),
        x_max=x_max,
    )
