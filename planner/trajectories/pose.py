"""Tool pose trajectory: an orientation trajectory paired with an optional position trajectory.

``PoseTrajectory(orientation, position)`` samples both at the same times into a
:class:`~.samples.PoseSample`: rotation (tool to world), position [m], and, in the world frame at
the tool origin, angular and linear velocity and acceleration; ``spatial_velocity`` is ``[v; omega]``
(Pinocchio's ``LOCAL_WORLD_ALIGNED`` ordering, linear first) and ``spatial_acceleration`` its time
derivative (Pinocchio's classical acceleration in that frame).

The orientation is any trajectory with ``times`` and ``sample(t)`` returning an
:class:`~.samples.OrientationSample` (``OrientationSpline``, the baselines); the position any with
``times`` and ``sample(t)`` returning a :class:`~.samples.PositionSample` (``PositionSpline``).
Both must span the same time interval (checked to :data:`SPAN_TOLERANCE`).

**Orientation only**: ``position=None`` is allowed and explicit: ``has_position`` is False, samples have
``position``, ``linear_velocity`` and ``linear_acceleration`` set to None, and the caller (the tracker)
holds its own start position; :meth:`PoseTrajectory.hold_position` turns it into a full pose trajectory
at a fixed position.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planner.checks import check_extrapolate
from planner.errors import InputError
from planner.trajectories import orientation as _orientation_module
from planner.trajectories import position as _position_module
from planner.trajectories.position import PositionSpline
from planner.trajectories.samples import PoseSample, pose_attitude_one, pose_one, pose_sample_fast

__all__ = ["SPAN_TOLERANCE", "PoseTrajectory"]

_UNSET: Any = object()

SPAN_TOLERANCE = 1e-9
"""Allowed difference [s] between the start (and end) times of the orientation and position parts."""


class PoseTrajectory:
    """An orientation trajectory and an optional position trajectory over the same time span.

    Args:
        orientation: has ``times`` ``(n,)`` [s] and ``sample(t) -> OrientationSample``.
        position: has ``times`` and ``sample(t) -> PositionSample`` (e.g. :class:`PositionSpline`), or
            None for an orientation-only trajectory.

    Raises:
        InputError: the two parts span different time intervals, or lack ``times``/``sample``.
    """

    def __init__(self, orientation: Any, position: Any = None) -> None:
        for name, part in (("orientation", orientation), ("position", position)):
            if part is not None and not (hasattr(part, "times") and callable(getattr(part, "sample", None))):
                raise InputError(
                    f"{name}: expected a trajectory with .times and .sample(t), got {type(part).__name__}",
                    item=name,
                )
        if orientation is None:
            raise InputError(
                "orientation: a pose trajectory needs an orientation trajectory", item="orientation"
            )
        t_o = np.asarray(orientation.times, dtype=float)
        if position is not None:
            t_p = np.asarray(position.times, dtype=float)
            for which, a, b in (
                ("start", float(t_o[0]), float(t_p[0])),
                ("end", float(t_o[-1]), float(t_p[-1])),
            ):
                if abs(a - b) > SPAN_TOLERANCE:
                    raise InputError(
                        f"orientation and position {which} times differ: {a!r} s vs {b!r} s "
                        f"(tolerance {SPAN_TOLERANCE:g} s)",
                        item="position",
                    )
        self._orientation = orientation
        self._position = position
        self._fast = _fast_parts(orientation, position)

    @classmethod
    def from_waypoints(
        cls,
        times: Any,
        rotations: Any,
        positions: Any = None,
        *,
        method: str = "exact",
        start_velocity: Any = None,
        end_velocity: Any = None,
        start_linear_velocity: Any = None,
        end_linear_velocity: Any = None,
        **orientation_options: Any,
    ) -> PoseTrajectory:
        """Splines through pose waypoints: ``OrientationSpline`` and, given positions, ``PositionSpline``.

        Args:
            times: ``(n,)`` strictly increasing [s].
            rotations: ``(n, 3, 3)`` tool-to-world (or what ``OrientationSpline`` accepts).
            positions: ``(n, 3)`` [m] or None (orientation only).
            method: the ``OrientationSpline`` method (``"exact"`` or ``"linear"``).
            start_velocity, end_velocity: angular end conditions (world frame [rad/s], ``"natural"``, or
                None for rest), passed to ``OrientationSpline``.
            start_linear_velocity, end_linear_velocity: the position's ([m/s], ``"natural"`` or None).
            orientation_options: further keywords for ``OrientationSpline``.
        """
        from planner.trajectories.orientation import OrientationSpline

        orientation = OrientationSpline(
            times,
            rotations,
            method=method,
            start_velocity=start_velocity,
            end_velocity=end_velocity,
            **orientation_options,
        )
        if positions is None:
            if start_linear_velocity is not None or end_linear_velocity is not None:
                raise InputError("linear end velocities given without positions", item="positions")
            return cls(orientation)
        position = PositionSpline(
            times, positions, start_velocity=start_linear_velocity, end_velocity=end_linear_velocity
        )
        return cls(orientation, position)

    # ----------------------------------------------------------------------------------- properties

    @property
    def orientation(self) -> Any:
        """The orientation trajectory."""
        return self._orientation

    @property
    def position(self) -> Any:
        """The position trajectory, or None (orientation only)."""
        return self._position

    @property
    def has_position(self) -> bool:
        """False for an orientation-only trajectory (the tracker holds its start position)."""
        return self._position is not None

    @property
    def times(self) -> np.ndarray:
        """The orientation's knot times ``(n,)`` [s], merged with the position's if they differ."""
        t = np.asarray(self._orientation.times, dtype=float)
        if self._position is None:
            return t
        tp = np.asarray(self._position.times, dtype=float)
        if tp.shape == t.shape and np.array_equal(tp, t):
            return t
        return np.union1d(t, tp[1:-1])

    @property
    def start_time(self) -> float:
        return float(np.asarray(self._orientation.times)[0])

    @property
    def end_time(self) -> float:
        return float(np.asarray(self._orientation.times)[-1])

    @property
    def duration(self) -> float:
        """End minus start time [s]."""
        return self.end_time - self.start_time

    def __repr__(self) -> str:
        pos = "with position" if self.has_position else "orientation only"
        return f"PoseTrajectory({pos}, {self.start_time:g}..{self.end_time:g} s)"

    # ------------------------------------------------------------------------------------ sampling

    def sample(self, t: Any, *, extrapolate: Any = _UNSET) -> PoseSample:
        """Pose and its world-frame derivatives at ``t`` [s] (scalar or ``(m,)``).

        Args:
            t: time(s) [s].
            extrapolate: if given (None or ``"hold"``), passed to both parts' ``sample``; else each part
                uses its own option (by default, times outside the span raise).

        Raises:
            InputError: a time outside the trajectory (never silently extrapolated).
        """
        fast = self._fast
        if type(t) is float and extrapolate is _UNSET and fast is not None:  # the 1 kHz path
            o_table, o_hold, (t0, tN), p_table, _, p_span = fast
            if p_span is None and ((t0 <= t <= tN) or (o_hold and math.isfinite(t))):
                # one pose table, one call: rotation, 4 angular and 3 linear rates (see
                # planner._kernels.eval_one), into a recycled sample if one is free
                if p_table is None:
                    return pose_attitude_one(_orientation_module._one, t, o_table, o_hold)
                return pose_one(_orientation_module._one, t, o_table, o_hold)
            two = self._fast_sample(t)
            if two is not None:
                return two
        kw = {} if extrapolate is _UNSET else {"extrapolate": check_extrapolate(extrapolate)}
        o = self._orientation.sample(t, **kw)
        if self._position is None:
            p = v = a = None
        else:
            hold = kw.get("extrapolate", getattr(self._position, "extrapolate", None)) == "hold"
            ps = self._position.sample(t if hold else self._clip_to_position(t), **kw)
            p, v, a = ps.position, ps.velocity, ps.acceleration
        return PoseSample.from_orientation(o, p, v, a)

    def _fast_sample(self, t: float) -> PoseSample | None:
        """The scalar path for an :class:`OrientationSpline` with a :class:`PositionSpline` on other
        knots (two kernel calls) or none (one); the shared-knots case (one pose table, one call) is
        inlined in :meth:`sample`. None (take the general path, which raises) for a time outside the
        orientation's span that it does not hold."""
        if self._fast is None:
            return None
        o_table, o_hold, (t0, tN), p_table, p_hold, p_span = self._fast
        if not (t0 <= t <= tN) and not (o_hold and math.isfinite(t)):
            return None
        if p_span is None:  # no position
            return pose_attitude_one(_orientation_module._one, t, o_table, o_hold)
        blk = np.empty((7, 3))  # the attitude block of the scalar kernel
        _orientation_module._one(t, o_table, o_hold, blk)
        P = np.empty((3, 3))  # position, velocity, acceleration
        tp = t if p_hold else min(max(t, p_span[0]), p_span[1])  # spans agree to SPAN_TOLERANCE
        _position_module._one(tp, p_table, p_hold, P)
        blk.setflags(False)  # type: ignore[call-arg]  # write=False
        P.setflags(False)  # type: ignore[call-arg]  # write=False
        return pose_sample_fast(t, blk, P[0], P[1], P[2])

    def _clip_to_position(self, t: Any) -> Any:
        # the orientation accepted t; its span matches the position's to SPAN_TOLERANCE
        tp = self._position.times
        return np.clip(np.asarray(t, dtype=float), tp[0], tp[-1])

    def se3(self, t: float):
        """The tool pose at a scalar time ``t`` [s] as ``pinocchio.SE3`` (tool to world).

        Raises:
            InputError: an array time, or an orientation-only trajectory (no position; see
                :meth:`hold_position`).
        """
        if np.ndim(t) != 0:
            raise InputError(f"se3(t): expected a scalar time, got shape {np.shape(t)}", item="t")
        if self._position is None:
            raise InputError(
                "se3(t): orientation-only trajectory has no position; use hold_position(p) first",
                item="position",
            )
        import pinocchio as pin

        s = self.sample(float(t))
        return pin.SE3(np.array(s.rotation), np.array(s.position))

    def hold_position(self, position: Any) -> PoseTrajectory:
        """This trajectory's orientation with the tool held at ``position`` [m] (zero linear rates);
        replaces any position trajectory."""
        hold = PositionSpline.constant(position, self.start_time, self.end_time, extrapolate="hold")
        return PoseTrajectory(self._orientation, hold)


def _fast_parts(orientation: Any, position: Any) -> tuple | None:
    """What the scalar path needs when the parts are this package's splines: (orientation table, its
    hold, its span, position table or None, its hold, its span or None when the position rides in a
    pose table of the orientation's knots); None for other parts."""
    from planner.trajectories.orientation import OrientationSpline

    if type(orientation) is not OrientationSpline or not (
        position is None or type(position) is PositionSpline
    ):
        return None
    o_hold = orientation.extrapolate == "hold"
    if position is None:  # the attitude alone: the one-call path with a (7, 3) block
        return (orientation._table, o_hold, orientation._span, None, False, None)
    p_hold = position.extrapolate == "hold"
    ot, pt = orientation._table, position._table
    if p_hold == o_hold and ot.shape[0] == pt.shape[0] and np.array_equal(ot[:, 0], pt[:, 0]):
        pose_table = np.ascontiguousarray(np.concatenate([ot, pt[:, 2:8]], axis=1))
        return (pose_table, o_hold, orientation._span, pose_table, p_hold, None)
    return (ot, o_hold, orientation._span, pt, p_hold, position._span)
