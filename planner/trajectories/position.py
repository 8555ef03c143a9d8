"""Tool position trajectory: a cubic spline in R^3 through waypoints, C^2 at every knot.

The position counterpart of the orientation spline (the design note's cubic per segment with waypoint
velocities from a tridiagonal system, which in R^3 is exactly the classic C^2 cubic spline). It is built
with :class:`scipy.interpolate.CubicSpline` (the field's library), whose ``bc_type`` gives the end
conditions:

| end condition | ``start_velocity`` / ``end_velocity`` | ``bc_type`` end |
| --- | --- | --- |
| rest (default) | ``None`` | ``(1, [0, 0, 0])``: zero velocity |
| given velocity | ``(3,)`` [m/s] | ``(1, v)`` |
| natural | ``"natural"`` | ``(2, [0, 0, 0])``: zero acceleration |

Times outside ``[times[0], times[-1]]`` raise :class:`~planner.errors.InputError`; the spline never
extrapolates.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from planner.checks import as_float_array, check_extrapolate, check_sample_times, check_times
from planner.errors import InputError
from planner.trajectories.samples import PositionSample
from planner.trajectories.span import TimeSpan

_UNSET: Any = object()

__all__ = ["PositionSpline"]


def _end_condition(value: Any, name: str) -> tuple[int, np.ndarray]:
    if value is None:
        return (1, np.zeros(3))
    if isinstance(value, str):
        if value != "natural":
            raise InputError(
                f"{name}: expected None (rest), a (3,) velocity or 'natural', got {value!r}", item=name
            )
        return (2, np.zeros(3))
    v = as_float_array(value, name)
    if v.shape != (3,):
        raise InputError(f"{name}: expected a (3,) velocity [m/s], got shape {v.shape}", item=name)
    if not np.all(np.isfinite(v)):
        raise InputError(f"{name}: velocity must be finite, got {v}", item=name)
    return (1, v)


class PositionSpline(TimeSpan):
    """C^2 cubic spline through tool positions.

    Args:
        times: ``(n,)`` strictly increasing knot times [s], n >= 2.
        positions: ``(n, 3)`` tool positions in the world frame [m].
        start_velocity, end_velocity: ``None`` (rest, the default), a ``(3,)`` velocity [m/s], or
            ``"natural"`` (zero acceleration at that end).
        extrapolate: ``None`` (default: sampling outside ``[times[0], times[-1]]`` raises) or
            ``"hold"`` (the end position, zero velocity and acceleration).

    Raises:
        InputError: bad shapes, counts that disagree, NaN/inf, times not strictly increasing, a bad end
            condition.
    """

    def __init__(
        self,
        times: Any,
        positions: Any,
        *,
        start_velocity: Any = None,
        end_velocity: Any = None,
        extrapolate: str | None = None,
    ) -> None:
        self._extrapolate = check_extrapolate(extrapolate)
        p = as_float_array(positions, "positions")
        if p.ndim != 2 or p.shape[1] != 3:
            raise InputError(f"positions: expected shape (n, 3) [m], got {p.shape}", item="positions")
        t = check_times(times, count=p.shape[0])
        bad = np.flatnonzero(~np.all(np.isfinite(p), axis=1))
        if bad.size:
            raise InputError(f"positions[{bad[0]}] is {p[bad[0]]}: must be finite", item=f"waypoint {bad[0]}")
        bc = (_end_condition(start_velocity, "start_velocity"), _end_condition(end_velocity, "end_velocity"))
        self._spline = CubicSpline(t, p, axis=0, bc_type=bc, extrapolate=False)
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)
        t.flags.writeable = False
        p.flags.writeable = False
        self._times = t
        self._positions = p

    @classmethod
    def constant(
        cls, position: Any, start_time: float, end_time: float, *, extrapolate: str | None = None
    ) -> PositionSpline:
        """Hold ``position`` [m] from ``start_time`` to ``end_time`` [s] (zero velocity and acceleration)."""
        p = as_float_array(position, "position")
        if p.shape != (3,):
            raise InputError(f"position: expected shape (3,) [m], got {p.shape}", item="position")
        return cls([start_time, end_time], [p, p], extrapolate=extrapolate)

    @property
    def positions(self) -> np.ndarray:
        """Knot positions ``(n, 3)`` [m] (read-only)."""
        return self._positions

    def __len__(self) -> int:
        return int(self._times.shape[0])

    def __repr__(self) -> str:
        return f"PositionSpline({len(self)} waypoints, {self.start_time:g}..{self.end_time:g} s)"

    def sample(self, t: Any, *, extrapolate: Any = _UNSET) -> PositionSample:
        """Position [m], velocity [m/s] and acceleration [m/s^2] at ``t`` [s] (scalar or ``(m,)``).

        Args:
            t: time(s) [s].
            extrapolate: override the constructor's option for this call.

        Raises:
            InputError: a time outside ``[times[0], times[-1]]`` (without ``"hold"``) or not finite.
        """
        ex = self._extrapolate if extrapolate is _UNSET else check_extrapolate(extrapolate)
        ta = check_sample_times(t, self.start_time, self.end_time, hold=ex == "hold")
        tc = np.clip(ta, self.start_time, self.end_time)
        v, a = self._d1(tc), self._d2(tc)
        if ex == "hold":
            outside = ((ta < self.start_time) | (ta > self.end_time))[..., None]
            v = np.where(outside, 0.0, v)
            a = np.where(outside, 0.0, a)
        return PositionSample(
            time=float(ta) if ta.ndim == 0 else ta,
            position=self._spline(tc),
            velocity=v,
            acceleration=a,
        )
