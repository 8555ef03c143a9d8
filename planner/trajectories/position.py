"""Tool position trajectory: a cubic spline in R^3 through waypoints, C^2 at every knot.

The position counterpart of the orientation spline (the design note's cubic per segment with waypoint
velocities from a tridiagonal system, which in R^3 is exactly the classic C^2 cubic spline, the one
:class:`scipy.interpolate.CubicSpline` builds with the same end conditions). The knot velocities ``v_k``
solve, at every interior knot (the note's eq. 4c),
``v_{k-1}/h_{k-1} + 2 (1/h_{k-1} + 1/h_k) v_k + v_{k+1}/h_k = 3 dp_{k-1}/h_{k-1}^2 + 3 dp_k/h_k^2``
(``scipy.linalg.solve_banded``), with the end rows:

| end condition | ``start_velocity`` / ``end_velocity`` | row |
| --- | --- | --- |
| rest (default) | ``None`` | ``v = 0`` |
| given velocity | ``(3,)`` [m/s] | ``v`` given |
| natural | ``"natural"`` | zero acceleration: ``2 v_0 + v_1 = 3 dp_0 / h_0`` (and mirrored at the end) |

Each segment is evaluated by a compiled kernel in its local time ``u = (t - t_j) / h_j`` with the cubic
Hermite basis, ``p = p_j (1 - H01) + p_{j+1} H01 + h_j (v_j H10 + v_{j+1} H11)``, so the knots hold to
rounding for segment durations of any size. Times outside ``[times[0], times[-1]]`` raise
:class:`~planner.errors.InputError` unless ``extrapolate="hold"``; the spline never extrapolates.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.linalg import solve_banded

from planner import _kernels as _k
from planner import _numba_cache
from planner.checks import as_float_array, check_extrapolate, check_sample_times, check_times
from planner.errors import InputError
from planner.trajectories import _sampling as _s
from planner.trajectories.samples import PositionSample, position_one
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
        _numba_cache.announce("position spline", _k.POSITION_KERNELS, _k.POSITION_COMPILE_SECONDS)
        self._extrapolate = check_extrapolate(extrapolate)
        p = as_float_array(positions, "positions")
        if p.ndim != 2 or p.shape[1] != 3:
            raise InputError(f"positions: expected shape (n, 3) [m], got {p.shape}", item="positions")
        t = check_times(times, count=p.shape[0])
        bad = np.flatnonzero(~np.all(np.isfinite(p), axis=1))
        if bad.size:
            raise InputError(f"positions[{bad[0]}] is {p[bad[0]]}: must be finite", item=f"waypoint {bad[0]}")
        bc = (_end_condition(start_velocity, "start_velocity"), _end_condition(end_velocity, "end_velocity"))
        v = _knot_velocities(t, p, bc)
        table = np.zeros((t.shape[0], _k.POSITION_WIDTH))
        table[:, 0] = t
        table[:-1, 1] = np.diff(t)
        table[:, 2:5] = p
        table[:, 5:8] = v
        self._table = table
        self._span = (float(t[0]), float(t[-1]))
        self._hold = self._extrapolate == "hold"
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

    @property
    def knot_velocities(self) -> np.ndarray:
        """Velocity at each knot ``(n, 3)`` [m/s] (the solution of the tridiagonal system; read-only)."""
        v = self._table[:, 5:8]
        v.flags.writeable = False
        return v

    def sample(
        self, t: Any, *, extrapolate: Any = _UNSET, out: Any = None, workers: Any = None
    ) -> PositionSample:
        """Position [m], velocity [m/s] and acceleration [m/s^2] at ``t`` [s] (scalar or ``(m,)``).

        Args:
            t: time(s) [s].
            extrapolate: override the constructor's option for this call.
            out: for a batch of ``m`` times, a caller-owned ``(3, m, 3)`` C-contiguous float64 buffer
                (position, velocity, acceleration), reused across calls (the sample's fields are views
                of it).
            workers: threads for a batch (None: one per available CPU, at least 50,000 samples each).

        Raises:
            InputError: a time outside ``[times[0], times[-1]]`` (without ``"hold"``) or not finite, or bad
                ``out`` buffers or ``workers``.
        """
        if type(t) is float and extrapolate is _UNSET and out is None:  # the 1 kHz path
            hold = self._hold
            t0, tN = self._span
            if not (t0 <= t <= tN) and not (hold and math.isfinite(t)):
                check_sample_times(t, t0, tN, hold=hold)  # raises with the message
            return position_one(_one, t, self._table, hold)  # a recycled sample, if one is free
        table = self._table
        ex = self._extrapolate if extrapolate is _UNSET else check_extrapolate(extrapolate)
        hold = ex == "hold"
        ta = check_sample_times(t, self.start_time, self.end_time, hold=hold)
        tq = np.ascontiguousarray(ta, dtype=np.float64).reshape(-1)
        m = tq.shape[0]
        if ta.ndim == 0:
            if out is not None:
                raise InputError("out= buffers are for a batch of times, got a scalar t", item="out")
            return _sample_one(float(ta), table, hold)
        if out is None:
            P = np.empty((3, m, 3))
        else:
            (P,) = _s.check_out((out,), m, ("rates",), ((3, m, 3),))
        _s.run_chunked(_k.eval_position, tq, (table, hold), (P,), _s.check_workers(workers, m))
        return PositionSample(time=ta, position=P[0], velocity=P[1], acceleration=P[2])


def _sample_one(t: float, table: np.ndarray, hold: bool) -> PositionSample:
    return position_one(_one, t, table, hold)


def _install_one(entry: Any) -> None:
    global _one
    _one = entry


# The kernel as called by sample(t) for one time (planner._kernels.eval_position_one): compiled, or
# loaded from the cache, at the first scalar sample in this process, then its entry point.
# Module-level, not per instance, so that splines stay picklable.
_first_one = _k.lazy_entry(_k.eval_position_one, _k.EVAL_ONE_SIGNATURE, "scalar position sample",
                           _k.EVAL_POSITION_ONE_COMPILE_SECONDS, _install_one)  # fmt: skip
_one: Any = _first_one


def _knot_velocities(t: np.ndarray, p: np.ndarray, ends) -> np.ndarray:
    """Knot velocities ``(n, 3)`` [m/s] of the C^2 cubic spline (the module docstring's system)."""
    n = t.shape[0]
    ih = 1.0 / np.diff(t)
    dp = np.diff(p, axis=0)
    ab = np.zeros((3, n))  # solve_banded layout: ab[1 + i - j, j] = A[i, j]
    rhs = np.zeros((n, 3))
    ab[1, 1:-1] = 2.0 * (ih[:-1] + ih[1:])
    ab[0, 2:] = ih[1:]
    ab[2, :-2] = ih[:-1]
    rhs[1:-1] = 3.0 * (dp[:-1] * (ih[:-1] ** 2)[:, None] + dp[1:] * (ih[1:] ** 2)[:, None])
    (kind0, v0), (kind1, v1) = ends
    if kind0 == 2:  # natural: 2 v_0 + v_1 = 3 dp_0 / h_0 (rows scaled by 1/h_0)
        ab[1, 0] = 2.0 * ih[0]
        ab[0, 1] = ih[0]
        rhs[0] = 3.0 * dp[0] * ih[0] ** 2
    else:
        ab[1, 0] = 1.0
        rhs[0] = v0
    if kind1 == 2:
        ab[1, -1] = 2.0 * ih[-1]
        ab[2, -2] = ih[-1]
        rhs[-1] = 3.0 * dp[-1] * ih[-1] ** 2
    else:
        ab[1, -1] = 1.0
        rhs[-1] = v1
    v = solve_banded((1, 1), ab, rhs, check_finite=False)
    # a given end velocity is its own row (v = v_end): write it back exactly, since the pivoted solve
    # may have mixed that row with its neighbour's and returned it to within rounding only
    if kind0 != 2:
        v[0] = v0
    if kind1 != 2:
        v[-1] = v1
    return v
