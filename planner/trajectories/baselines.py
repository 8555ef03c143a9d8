"""Baseline two-orientation trajectories for comparison: slerp and roll-pitch-yaw interpolation.

Both move from ``R0`` at ``t0`` to ``Rf`` at ``t0 + T`` along a scalar time scaling ``s(t)``
(:mod:`planner.trajectories.timescaling`: ``"cubic"`` (default), ``"quintic"``, ``"linear"``), with
``sdot = s'(tau) / T`` and ``sddot = s''(tau) / T^2``, ``tau = (t - t0) / T``, and report **exact**
angular rates (world frame; body frame under ``_body`` names).

**Slerp** [Shoemake 1985] on unit quaternions, with ``cos(alpha) = q0 . qf`` (``alpha`` is half the
rotation angle)::

    q(t) = sin((1 - s) alpha) / sin(alpha) q0 + sin(s alpha) / sin(alpha) qf

``qf`` is taken with the sign that makes ``q0 . qf >= 0`` (the short way, default) or ``<= 0``
(``long_way=True``: the same axis the other way round, ``2 pi - theta``). The axis is fixed, so with
``phi`` the rotation vector of ``q0^-1 qf`` (``|phi| <= pi`` the short way): ``R(t) = R0 Exp(s phi)``,
``omega_body = sdot phi``, ``omega = sdot R0 phi``, ``omega_dot = sddot R0 phi``. With the same ``s(t)``
this is the same path as the angle-axis trajectory ``R0 Exp(s Log(R0^T Rf))`` of the design note.

**Roll-pitch-yaw** interpolation: ``rpy(t) = rpy0 + s(t) (rpyf - rpy0)`` with the convention
*extrinsic* x-y-z (scipy's ``"xyz"``): ``R = Rz(yaw) Ry(pitch) Rx(roll)``. By default each angle
difference is wrapped to ``[-pi, pi)`` (``wrap=False`` keeps the raw difference). The world angular
velocity is ``omega = E(rpy) rpy_dot`` with::

    E = [[cos(y) cos(p), -sin(y), 0],
         [sin(y) cos(p),  cos(y), 0],
         [-sin(p),        0,      1]]

(columns: the world x axis rotated by ``Rz Ry``, the y axis rotated by ``Rz``, the z axis), and
``omega_dot = E rpy_ddot + (dE/dp pdot + dE/dy ydot) rpy_dot``. Converting a rotation to angles is
ill-defined at gimbal lock (``|pitch| = pi/2``): a waypoint whose pitch is within ``gimbal_tolerance``
(default :data:`GIMBAL_TOLERANCE` = 1e-3 rad) of ``+-pi/2`` raises :class:`~planner.errors.SingularityError`
naming it. RPY interpolation generally does not follow the shortest path (see :func:`path_angle`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from planner.checks import (
    as_float_array,
    as_rotation,
    check_angles,
    check_extrapolate,
    check_sample_times,
    check_span,
)
from planner.errors import InputError, LimitError, SingularityError
from planner.trajectories.samples import OrientationSample
from planner.trajectories.span import TimeSpan
from planner.trajectories.timescaling import TimeScaling, get_time_scaling

__all__ = [
    "GIMBAL_TOLERANCE",
    "HALF_TURN_TOLERANCE",
    "RPYTrajectory",
    "SlerpTrajectory",
    "path_angle",
    "rpy_rate_matrix",
]

GIMBAL_TOLERANCE = 1e-3
"""Smallest allowed ``pi/2 - |pitch|`` [rad] of an RPY waypoint."""

_UNSET: Any = object()


HALF_TURN_TOLERANCE = 1e-10
"""``|cos(theta/2)|`` below which a rotation is a half turn and the deterministic axis is used (as in
:func:`planner.trajectories.so3.log`)."""


class _TwoOrientation(TimeSpan):
    """Shared time handling: ``times`` = [t0, t0 + T], scaling ``s(t)``, sampling checks."""

    _scaling: TimeScaling
    _t0: float
    _duration: float
    _rotations: np.ndarray
    _extrapolate: str | None

    @property
    def duration(self) -> float:
        """``T`` [s]."""
        return self._duration

    @property
    def rotations(self) -> np.ndarray:
        """``(2, 3, 3)``: start and end rotation matrices."""
        return self._rotations.copy()

    @property
    def time_scaling(self) -> TimeScaling:
        return self._scaling

    def _s(
        self, t: Any, extrapolate: Any
    ) -> tuple[np.ndarray, np.ndarray | np.floating, np.ndarray | np.floating, np.ndarray | np.floating]:
        ex = self._extrapolate if extrapolate is _UNSET else check_extrapolate(extrapolate)
        ta = check_sample_times(t, self.start_time, self.end_time, hold=ex == "hold")
        tau = (ta - self._t0) / self._duration
        s, ds, dds = self._scaling.evaluate(tau)  # clips tau to [0, 1]
        sd, sdd = ds / self._duration, dds / self._duration**2
        if ex == "hold":
            outside = (tau < 0.0) | (tau > 1.0)
            sd, sdd = np.where(outside, 0.0, sd), np.where(outside, 0.0, sdd)
        return ta, s, sd, sdd


class SlerpTrajectory(_TwoOrientation):
    """Shoemake's slerp from ``start_rotation`` to ``end_rotation`` along a time scaling, exact rates.

    Args:
        start_rotation, end_rotation: ``(3, 3)`` tool-to-world matrices or scipy ``Rotation``.
        duration: ``T`` [s], in the supported ``[1e-9, 1e12]`` s.
        start_time: ``t0`` [s], ``|t| <= 1e15`` s at both ends (:func:`planner.checks.check_span`, the
            rule every trajectory shares).
        time_scaling: ``"cubic"`` (rest to rest), ``"quintic"``, ``"linear"`` or a ``TimeScaling``.
        long_way: go the long way round the same axis (rotation ``2 pi - theta``); default the short way.
        extrapolate: None (default: sampling outside the span raises InputError) or ``"hold"`` (the end
            attitude with zero rates).

    Raises:
        InputError: a non-rotation, a non-positive duration (LimitError), an unknown scaling, or the
            long way between equal orientations (a full turn about an undefined axis).
    """

    def __init__(
        self,
        start_rotation: Any,
        end_rotation: Any,
        duration: float,
        *,
        start_time: float = 0.0,
        time_scaling: str | TimeScaling = "cubic",
        long_way: bool = False,
        extrapolate: str | None = None,
    ) -> None:
        self._extrapolate = check_extrapolate(extrapolate)
        r0 = as_rotation(start_rotation, "start_rotation")
        rf = as_rotation(end_rotation, "end_rotation")
        self._t0, self._duration = check_span(start_time, duration)
        self._times = np.array([self._t0, self._t0 + self._duration])
        self._scaling = get_time_scaling(time_scaling)
        q0 = Rotation.from_matrix(r0).as_quat()
        qf = Rotation.from_matrix(rf).as_quat()
        dot = float(q0 @ qf)
        if (dot < 0.0) != bool(long_way):
            qf, dot = -qf, -dot
        if abs(dot) < HALF_TURN_TOLERANCE and not long_way:
            # a half turn: both ways are equally short; take the one so3.log (and AngleAxisTrajectory)
            # takes, whose axis has its largest component positive
            v = _quat_mul(_quat_conj(q0), qf)[:3]
            if v[int(np.argmax(np.abs(v)))] < 0.0:
                qf, dot = -qf, -dot
        if long_way and dot < -1.0 + 1e-12:
            raise InputError(
                "long_way between equal orientations is a full turn about an undefined axis",
                item="end_rotation",
            )
        self._q0, self._qf = q0, qf
        self._alpha = math.acos(min(1.0, max(-1.0, dot)))
        # rotation vector of q0^-1 qf: angle 2 atan2(|v|, w) in [0, 2 pi), the long way above pi
        qrel = _quat_mul(_quat_conj(q0), qf)  # keep its sign: w < 0 is the long way
        v, w = qrel[:3], qrel[3]
        nv = float(np.linalg.norm(v))
        self._phi = np.zeros(3) if nv == 0.0 else 2.0 * math.atan2(nv, w) * v / nv
        self._axis_world = r0 @ self._phi
        self._rotations = np.stack([r0, rf])
        self.long_way = bool(long_way)

    @property
    def angle(self) -> float:
        """Rotation angle travelled [rad]: ``theta <= pi`` the short way, ``2 pi - theta`` the long way."""
        return float(np.linalg.norm(self._phi))

    @property
    def rotation_vector(self) -> np.ndarray:
        """``phi`` [rad] in the start tool frame: ``R(t) = R0 Exp(s(t) phi)``."""
        return self._phi.copy()

    def __repr__(self) -> str:
        way = "long" if self.long_way else "short"
        return (
            f"SlerpTrajectory({self.angle:.4g} rad the {way} way, {self._scaling.name}, "
            f"{self.start_time:g}..{self.end_time:g} s)"
        )

    def sample(self, t: Any, *, extrapolate: Any = _UNSET) -> OrientationSample:
        """Rotation and exact rates at ``t`` [s] (scalar or ``(m,)``); outside the span InputError,
        unless ``extrapolate="hold"`` (here or in the constructor)."""
        ta, s, sd, sdd = self._s(t, extrapolate)
        s1 = np.atleast_1d(s)[:, None]
        a = self._alpha
        if math.sin(a) > 1e-12:
            q = (np.sin((1.0 - s1) * a) * self._q0 + np.sin(s1 * a) * self._qf) / math.sin(a)
        else:  # equal orientations: the formula's limit (normalized lerp of equal quaternions)
            q = (1.0 - s1) * self._q0 + s1 * self._qf
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        rot = Rotation.from_quat(q).as_matrix()
        sd1 = np.atleast_1d(sd)[:, None]
        sdd1 = np.atleast_1d(sdd)[:, None]
        w_body = sd1 * self._phi
        a_body = sdd1 * self._phi
        w = sd1 * self._axis_world
        a_w = sdd1 * self._axis_world
        return _make_sample(ta, rot, w, a_w, w_body, a_body)


def rpy_rate_matrix(rpy: Any) -> np.ndarray:
    """``E(rpy)`` with ``omega = E rpy_dot`` (world frame), extrinsic xyz; ``(3, 3)`` or ``(m, 3, 3)``."""
    rpy = np.asarray(rpy, dtype=float)
    p, y = rpy[..., 1], rpy[..., 2]
    cp, sp, cy, sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    z = np.zeros_like(p)
    o = np.ones_like(p)
    return np.stack(
        [np.stack([cy * cp, -sy, z], -1), np.stack([sy * cp, cy, z], -1), np.stack([-sp, z, o], -1)], -2
    )


class RPYTrajectory(_TwoOrientation):
    """Roll-pitch-yaw interpolation (extrinsic xyz: ``R = Rz(yaw) Ry(pitch) Rx(roll)``), exact rates.

    Args:
        start_rotation, end_rotation: ``(3, 3)`` tool-to-world matrices or scipy ``Rotation``;
            converted to angles with pitch in ``[-pi/2, pi/2]``.
        duration: ``T`` [s], in the supported ``[1e-9, 1e12]`` s.
        start_time: ``t0`` [s], ``|t| <= 1e15`` s at both ends (:func:`planner.checks.check_span`, the
            rule every trajectory shares).
        time_scaling: ``"cubic"`` (default), ``"quintic"``, ``"linear"`` or a ``TimeScaling``.
        wrap: wrap each angle difference to ``[-pi, pi)`` (default True).
        gimbal_tolerance: smallest allowed ``pi/2 - |pitch|`` at a waypoint [rad].
        extrapolate: None (default: sampling outside the span raises InputError) or ``"hold"`` (the end
            attitude with zero rates).

    Raises:
        SingularityError: a waypoint within ``gimbal_tolerance`` of gimbal lock (names it).
        InputError: a non-rotation, a non-positive duration (LimitError), an unknown scaling.
    """

    def __init__(
        self,
        start_rotation: Any,
        end_rotation: Any,
        duration: float,
        *,
        start_time: float = 0.0,
        time_scaling: str | TimeScaling = "cubic",
        wrap: bool = True,
        gimbal_tolerance: float = GIMBAL_TOLERANCE,
        extrapolate: str | None = None,
    ) -> None:
        self._extrapolate = check_extrapolate(extrapolate)
        rots = [as_rotation(start_rotation, "start_rotation"), as_rotation(end_rotation, "end_rotation")]
        for k, r in enumerate(rots):  # before scipy's conversion, which only warns at gimbal lock
            _check_gimbal(math.asin(min(1.0, max(-1.0, -r[2, 0]))), k, gimbal_tolerance)
        rpy = Rotation.from_matrix(np.stack(rots)).as_euler("xyz")
        self._init(rpy[0], rpy[1], duration, start_time, time_scaling, wrap, gimbal_tolerance)

    @classmethod
    def from_rpy(
        cls,
        start_rpy: Any,
        end_rpy: Any,
        duration: float,
        *,
        start_time: float = 0.0,
        time_scaling: str | TimeScaling = "cubic",
        wrap: bool = False,
        gimbal_tolerance: float = GIMBAL_TOLERANCE,
        extrapolate: str | None = None,
    ) -> RPYTrajectory:
        """From angles ``(roll, pitch, yaw)`` [rad] (extrinsic xyz); the difference is not wrapped."""
        self = cls.__new__(cls)
        self._extrapolate = check_extrapolate(extrapolate)
        ends = []
        for k, (name, v) in enumerate((("start_rpy", start_rpy), ("end_rpy", end_rpy))):
            a = as_float_array(v, name)
            if a.shape != (3,) or not np.all(np.isfinite(a)):
                raise InputError(f"{name}: expected 3 finite angles [rad], got {v!r}", item=f"waypoint {k}")
            check_angles(a[None], name)
            ends.append(a)
        self._init(ends[0], ends[1], duration, start_time, time_scaling, wrap, gimbal_tolerance)
        return self

    def _init(self, rpy0, rpyf, duration, start_time, time_scaling, wrap, tol) -> None:
        if not (isinstance(tol, (int, float)) and 0.0 <= tol < math.pi / 2):
            raise LimitError(
                f"gimbal_tolerance must be in [0, pi/2) rad, got {tol!r}", item="gimbal_tolerance"
            )
        for k, a in enumerate((rpy0, rpyf)):
            _check_gimbal(float(a[1]), k, tol)
        self._t0, self._duration = check_span(start_time, duration)
        self._times = np.array([self._t0, self._t0 + self._duration])
        self._scaling = get_time_scaling(time_scaling)
        d = rpyf - rpy0
        if wrap:
            d = (d + math.pi) % (2.0 * math.pi) - math.pi
        self._rpy0 = np.array(rpy0, dtype=float)
        self._delta = d
        self._rotations = Rotation.from_euler("xyz", np.stack([rpy0, rpy0 + d])).as_matrix()

    @property
    def rpy(self) -> np.ndarray:
        """``(2, 3)``: start and end angles ``(roll, pitch, yaw)`` [rad] as interpolated."""
        return np.stack([self._rpy0, self._rpy0 + self._delta])

    def __repr__(self) -> str:
        return f"RPYTrajectory({self._scaling.name}, {self.start_time:g}..{self.end_time:g} s)"

    def sample(self, t: Any, *, extrapolate: Any = _UNSET) -> OrientationSample:
        """Rotation and exact rates at ``t`` [s] (scalar or ``(m,)``); outside the span InputError,
        unless ``extrapolate="hold"`` (here or in the constructor)."""
        ta, s, sd, sdd = self._s(t, extrapolate)
        s1 = np.atleast_1d(s)[:, None]
        rpy = self._rpy0 + s1 * self._delta
        rpy_d = np.atleast_1d(sd)[:, None] * self._delta
        rpy_dd = np.atleast_1d(sdd)[:, None] * self._delta
        rot = Rotation.from_euler("xyz", rpy).as_matrix()
        e = rpy_rate_matrix(rpy)
        p, y = rpy[:, 1], rpy[:, 2]
        pd, yd = rpy_d[:, 1], rpy_d[:, 2]
        cp, sp, cy, sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
        # (dE/dt) rpy_dot: only the first two columns of E depend on time
        col0_d = np.stack([-sy * cp * yd - cy * sp * pd, cy * cp * yd - sy * sp * pd, -cp * pd], -1)
        col1_d = np.stack([-cy * yd, -sy * yd, np.zeros_like(yd)], -1)
        w = np.einsum("mij,mj->mi", e, rpy_d)
        a_w = np.einsum("mij,mj->mi", e, rpy_dd) + col0_d * rpy_d[:, :1] + col1_d * rpy_d[:, 1:2]
        w_body = np.einsum("mji,mj->mi", rot, w)
        a_body = np.einsum("mji,mj->mi", rot, a_w)
        return _make_sample(ta, rot, w, a_w, w_body, a_body)


def _check_gimbal(pitch: float, index: int, tol: float) -> None:
    margin = math.asin(min(1.0, abs(math.cos(pitch))))  # distance to the nearest odd multiple of pi/2
    if margin < tol:
        which = "start" if index == 0 else "end"
        raise SingularityError(
            f"waypoint {index} ({which}) is at gimbal lock for roll-pitch-yaw: pitch {pitch:.9g} rad is "
            f"{margin:.3g} rad from +-pi/2 (tolerance {tol:g} rad); use slerp or the spline instead",
            item=f"waypoint {index}",
        )


def _quat_conj(q: np.ndarray) -> np.ndarray:
    return np.array([-q[0], -q[1], -q[2], q[3]])


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (x, y, z, w) quaternions."""
    av, aw, bv, bw = a[:3], a[3], b[:3], b[3]
    return np.concatenate([aw * bv + bw * av + np.cross(av, bv), [aw * bw - av @ bv]])


def _make_sample(ta, rot, w, a_w, w_body, a_body) -> OrientationSample:
    if ta.ndim == 0:
        return OrientationSample(float(ta), rot[0], w[0], a_w[0], w_body[0], a_body[0])
    return OrientationSample(ta, rot, w, a_w, w_body, a_body)


def path_angle(trajectory: Any, num: int = 2001) -> float:
    """Total angle travelled [rad]: the integral of ``|omega|`` over the trajectory (trapezoid, ``num``
    samples). For a fixed-axis trajectory (slerp, the two-orientation spline) it equals the rotation
    angle; RPY interpolation generally travels further."""
    if not isinstance(num, (int, np.integer)) or num < 2:
        raise InputError(f"num must be an integer >= 2, got {num!r}", item="num")
    t = np.linspace(trajectory.times[0], trajectory.times[-1], int(num))
    speed = np.linalg.norm(trajectory.sample(t).angular_velocity, axis=1)
    return float(np.trapezoid(speed, t))
