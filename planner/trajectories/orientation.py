"""Orientation trajectories with exact angular velocity and acceleration: the design note's planner.

Two classes, both with ``sample(t) -> OrientationSample`` (``planner.trajectories.samples``):

- :class:`AngleAxisTrajectory`: between two orientations (the note, part 1),
  ``R(t) = R0 Exp(s(t) dx)``, ``dx = Log(R0^T Rf)`` (the shortest way), with a cubic (the note's),
  quintic or linear time scaling ``s`` from :mod:`planner.trajectories.timescaling`. The axis is fixed, so the
  rates are exact in closed form: ``omega_body = sdot dx``, ``omegadot_body = sddot dx``.
- :class:`OrientationSpline`: through many orientations (the note, part 2). Segment ``j`` is
  ``R(t) = R_j Exp(x_j(t))`` with ``x_j`` the note's Hermite cubic (its eqs. 3a-3d) from ``x_j(t_j) = 0``
  to ``x_j(t_{j+1}) = dx_j = Log(R_j^T R_{j+1})``. The waypoint rates come from

  * ``method="exact"`` (default): the body angular velocities ``w_k`` at the waypoints solve the
    continuity of the **true** angular acceleration at every interior waypoint (the companion note
    "Orientation splines on SO(3): the exact rates"):
    ``6 dx_k/h_k^2 + 6 dx_{k-1}/h_{k-1}^2 - 2 J_r(dx_{k-1}) w_{k-1}/h_{k-1} - 4 (1/h_{k-1} + 1/h_k) w_k
    - 2 J_r^-1(dx_k) w_{k+1}/h_k - q(dx_{k-1}, J_r^-1(dx_{k-1}) w_k) = 0``,
    with ``q(x, xdot) = (d/dt J_r(x)) xdot``, quadratic in the rates. The system's Jacobian is
    block-tridiagonal, solved in O(n) by a compiled block-Thomas algorithm (falling back to
    ``scipy.linalg.solve_banded`` if a pivot breaks down). The solver
    (:mod:`planner.trajectories.exact_rates`) is globalised: Newton's method with a line search from
    the solution of the linear part, then (if that stalls) pseudo-arclength continuation in the
    quadratic term from ``q = 0`` to the full ``q`` (through folds), then a dogleg trust region from
    the best point met, then Newton from seeded second starts; every step is O(n).
    The result is C2 on SO(3): angular velocity and acceleration continuous at every waypoint. End
    rows: a given end rate fixes ``w_0`` (``w_{n-1}``); ``"natural"`` asks for zero true angular
    acceleration there (``xddot_0(t_0) = 0``; ``J_r(dx) xddot + q = 0`` at ``t_{n-1}``).
  * ``method="linear"``: the note's solution as written: the tridiagonal system (its eq. 4c) per
    component with ``xdot`` shared between the charts of consecutive segments, solved with
    ``scipy.linalg.solve_banded``. Because the charts differ, the true angular velocity jumps at the
    waypoints (by ``(J_r(dx_{k-1}) - I) xdot_k``, measurable); the rates reported are still the exact
    derivatives of this ``R(t)``, not ``xdot``.

Exact rates of one segment (``x``, ``xdot``, ``xddot`` from the cubic): ``omega_body = J_r(x) xdot``,
``omegadot_body = J_r(x) xddot + (d/dt J_r(x)) xdot``; world-frame ``omega = R omega_body``,
``omegadot = R omegadot_body``.

Errata to the design note used here: the condition equates second derivatives (not first); (3b) reads
``dt_j`` for ``dt_i``; the angle range is ``[0, pi]``; and (3a) must read ``(xdot_{j+1} + xdot_j) /
dt_j^2`` (a plus sign, so that the cubic ends with rate ``xdot_{j+1}``; our copy prints a minus).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.linalg import solve_banded
from scipy.spatial.transform import Rotation

from planner import _kernels as _k
from planner import _numba_cache
from planner.checks import (
    ROTATION_TOLERANCE,
    UNIT_QUATERNION_TOLERANCE,
    as_float_array,
    as_rotation,
    as_rotations,
    check_angular_rate,
    check_extrapolate,
    check_span,
    check_times,
)
from planner.errors import InputError
from planner.trajectories import _sampling as _s
from planner.trajectories._sampling import build_in_halves, run_both
from planner.trajectories.exact_rates import solve_exact_rates
from planner.trajectories.samples import OrientationSample, orientation_one
from planner.trajectories.span import TimeSpan
from planner.trajectories.timescaling import TimeScaling, get_time_scaling

__all__ = ["ROTATION_TOLERANCE", "UNIT_QUATERNION_TOLERANCE", "AngleAxisTrajectory", "OrientationSpline"]


_METHODS = ("exact", "linear")
_NATURAL = "natural"
_UNSET: Any = object()


# ----------------------------------------------------------------------------------------------------
# Input validation (shared by both classes)


def _as_end_velocity(value, name: str) -> np.ndarray | None:
    """None (natural) or a (3,) finite world angular velocity within the range rule; None means zero."""
    if value is None:
        return np.zeros(3)
    if isinstance(value, str):
        if value == _NATURAL:
            return None
        raise InputError(
            f"{name} must be a (3,) angular velocity [rad/s], None (rest) or 'natural', got {value!r}",
            item=name,
        )
    try:
        v = as_float_array(value, name)
    except InputError:
        raise InputError(
            f"{name} must be a (3,) angular velocity [rad/s], None (rest) or 'natural', got {value!r}",
            item=name,
        ) from None
    return check_angular_rate(v, name)


def _query_times(t, t0: float, tN: float, hold: bool) -> tuple[np.ndarray, bool]:
    t0 = float(t0)
    tN = float(tN)
    if type(t) is float or type(t) is int or isinstance(t, np.floating):  # fast path: one time
        try:
            tv = float(t)
        except OverflowError:
            bits = int(t).bit_length()
            raise InputError(f"time t: an integer of {bits} bits overflows a float", item="t") from None
        if tv != tv or tv in (math.inf, -math.inf):
            raise InputError(f"time t = {tv} is not finite", item="t")
        if not hold and not (t0 <= tv <= tN):
            raise InputError(
                f"time t = {tv!r} s is outside the trajectory's range [{t0!r}, {tN!r}] s "
                "(pass extrapolate='hold' to hold the end attitudes)",
                item="t",
            )
        return np.array((tv,)), True
    if t is None or isinstance(t, (str, bytes, bool, np.bool_)):
        raise InputError(f"t must be a time [s] or a 1-D array of times, got {t!r}", item="t")
    scalar = np.ndim(t) == 0
    tq = as_float_array(t, "t")  # a copy: the sample's times are its own, not the caller's
    if scalar:
        tv = float(tq)
        if not math.isfinite(tv):
            raise InputError(f"time t = {tv} is not finite", item="t")
        if not hold and not (t0 <= tv <= tN):
            raise InputError(
                f"time t = {tv!r} s is outside the trajectory's range [{t0!r}, {tN!r}] s "
                "(pass extrapolate='hold' to hold the end attitudes)",
                item="t",
            )
        return tq.reshape(1), True
    if tq.ndim != 1:
        raise InputError(f"t must be a scalar or have shape (m,), got {tq.shape}", item="t")
    tq = np.ascontiguousarray(tq)
    if tq.size:
        lo = tq.min()
        hi = tq.max()
        if not (math.isfinite(lo) and math.isfinite(hi)):
            i = int(np.argmin(np.isfinite(tq)))
            raise InputError(f"t[{i}] = {float(tq[i])} is not finite", item=f"t[{i}]")
        if not hold and (lo < t0 or hi > tN):
            i = int(np.argmax((tq < t0) | (tq > tN)))
            raise InputError(
                f"time t[{i}] = {float(tq[i])!r} s is outside the trajectory's range [{t0!r}, {tN!r}] s "
                "(pass extrapolate='hold' to hold the end attitudes)",
                item=f"t[{i}]",
            )
    return tq, False


def _make_sample(t, scalar, R, w, wd, wb, wdb) -> OrientationSample:
    # the sample's arrays are read-only: its body rates and quaternion derive from them on demand
    for a in (R, w, wd, wb, wdb):
        a.flags.writeable = False
    if scalar:
        return OrientationSample(
            time=float(t),
            rotation=R[0],
            angular_velocity=w[0],
            angular_acceleration=wd[0],
            angular_velocity_body=wb[0],
            angular_acceleration_body=wdb[0],
        )
    t.flags.writeable = False
    return OrientationSample(
        time=t,
        rotation=R,
        angular_velocity=w,
        angular_acceleration=wd,
        angular_velocity_body=wb if wb.shape[0] else None,
        angular_acceleration_body=wdb if wdb.shape[0] else None,
    )


def _install_one(entry: Any) -> None:
    global _one
    _one = entry


# The kernel as called by sample(t) for one time (planner._kernels.eval_one): compiled, or loaded from
# the cache, at the first scalar sample in this process (it compiles apart from the spline group, so a
# plan and a batch never pay for it), then its entry point. Module-level, not per instance, so that
# splines stay picklable.
_first_one = _k.lazy_entry(_k.eval_one, _k.EVAL_ONE_SIGNATURE, "scalar sample", _k.EVAL_ONE_COMPILE_SECONDS,
                           _install_one)  # fmt: skip
_one: Any = _first_one


def _readonly(a: np.ndarray) -> np.ndarray:
    a = a.view()
    a.flags.writeable = False
    return a


# ----------------------------------------------------------------------------------------------------


class OrientationSpline(TimeSpan):
    """A C2 (``method="exact"``) attitude spline through rotation waypoints, with exact rates.

    Args:
        times: waypoint times ``(n,)`` [s], strictly increasing, ``n >= 2``.
        rotations: waypoint attitudes (tool to world), ``(n, 3, 3)`` rotation matrices or a stacked
            ``scipy.spatial.transform.Rotation``. Matrices within :data:`ROTATION_TOLERANCE` of
            orthonormal are accepted and re-orthonormalized; reflections are refused. Quaternions: use
            :meth:`from_quaternions`. Consecutive equal waypoints are fine (the attitude then moves only
            as the neighbouring rates require).
        method: ``"exact"`` (default; angular velocity and acceleration continuous at the waypoints) or
            ``"linear"`` (the design note's tridiagonal solution as written; the angular velocity jumps
            at the waypoints). See the module docstring.
        start_velocity, end_velocity: world-frame angular velocity [rad/s] ``(3,)`` at the first / last
            waypoint; ``None`` (default) for rest; ``"natural"`` for a free rate with zero angular
            acceleration there (``"linear"``: zero ``xddot`` in the end segment's chart).
        extrapolate: what :meth:`sample` does outside ``[times[0], times[-1]]``: ``None`` (default)
            raises InputError; ``"hold"`` returns the end attitude with zero rates.
        tol: solver tolerance (``"exact"``): the largest residual of the acceleration-continuity
            conditions relative to the largest magnitude of their terms.
        max_iterations: limit on the solver's linear solves (``"exact"``, all strategies together);
            ConvergenceError beyond.
        workers: threads for the build: ``None`` (default) runs the two halves of each pass over the
            waypoints on two threads from :data:`~planner.trajectories._sampling.PARALLEL_BUILD_MIN`
            waypoints, where two CPUs are available; ``1`` keeps the build on the calling thread; ``2``
            or more splits from 4 waypoints (a build uses at most two threads). The halves are the same
            operations, so the spline is the same bits whatever ``workers`` is.

    Attributes:
        times, rotations (read-only arrays), method, duration, start_time, end_time, extrapolate,
        iterations (the solver's linear solves after the start from the solution of the linear part,
        each O(n); 0 for ``"linear"``), solver (which strategy converged: ``"newton"``,
        ``"continuation"``, ``"trust region"`` or ``"restart"``; None for ``"linear"``), residual
        (final relative residual: the largest continuity residual over the largest magnitude of its
        terms),
        waypoint_angular_velocities (world, ``(n, 3)``) and
        waypoint_angular_velocities_body, segment_rotvecs ``dx_j`` ``(n-1, 3)``. ``len(traj)`` is the
        number of waypoints; ``traj(t)`` is ``traj.sample(t)``.

    Raises:
        InputError: bad shapes, counts, NaN/inf, non-rotations, non-increasing times, unknown method.
        ConvergenceError: ``"exact"`` found no solution within ``max_iterations``; the message gives the
            smallest relative residual reached and the waypoint (and segments) where it is largest.
    """

    def __init__(
        self,
        times,
        rotations,
        *,
        method: str = "exact",
        start_velocity=None,
        end_velocity=None,
        extrapolate: str | None = None,
        tol: float = 1e-12,
        max_iterations: int = 500,
        workers: int | None = None,
    ) -> None:
        _numba_cache.announce("spline", _k.SPLINE_KERNELS, _k.SPLINE_COMPILE_SECONDS)
        if method not in _METHODS:
            raise InputError(f"unknown method {method!r}; known: {', '.join(_METHODS)}", item="method")
        self._extrapolate = check_extrapolate(extrapolate)
        if isinstance(rotations, Rotation) and rotations.single:
            raise InputError(
                "rotations must hold at least 2 waypoints, got a single Rotation", item="rotations"
            )
        M = as_rotations(rotations, project=False)  # projected below, into the evaluation table
        n = M.shape[0]
        if n < 2:
            raise InputError(f"an OrientationSpline needs at least 2 waypoints, got {n}", item="rotations")
        t = np.ascontiguousarray(check_times(times, count=n, counted="rotations"))
        w_start = _as_end_velocity(start_velocity, "start_velocity")
        w_end = _as_end_velocity(end_velocity, "end_velocity")
        if not (isinstance(tol, (int, float)) and tol > 0 and math.isfinite(tol)):
            raise InputError(f"tol must be a finite float > 0, got {tol!r}", item="tol")
        if not (isinstance(max_iterations, (int, np.integer)) and max_iterations >= 1):
            raise InputError(
                f"max_iterations must be an int >= 1, got {max_iterations!r}", item="max_iterations"
            )

        self._times = t
        self._R: np.ndarray | None = None  # the projected rotations, copied out of the table on demand
        self._method = method
        h = np.ascontiguousarray(np.diff(t))
        # the evaluation table (see planner._kernels.spline_table); its rotation columns first: the
        # projected waypoints, written where they are kept (no (n, 3, 3) copy: fewer fresh pages)
        self._table = table = np.empty((n, _k.TABLE_WIDTH))
        dx = np.empty((n - 1, 3))
        Jr = np.empty((n - 1, 3, 3))
        Jinv = np.empty((n - 1, 3, 3))
        cf = np.empty((n - 1, 3))
        # R_j, dx_j = Log(R_j^T R_{j+1}), J_r(dx_j), its inverse; a long spline's halves on two threads
        halves = build_in_halves(n, workers)
        if halves:
            m = n // 2
            run_both(lambda: _k.segments(M, table, dx, Jr, Jinv, cf, 0, m, True),
                     lambda: _k.segments(M, table, dx, Jr, Jinv, cf, m, n, True))  # fmt: skip
            _k.segments(M, table, dx, Jr, Jinv, cf, m, m + 1, False)  # the segment between the halves
        else:
            _k.segments(M, table, dx, Jr, Jinv, cf, 0, n, True)
        self._dx = dx
        # body-frame end rates
        wb_start = None if w_start is None else table[0, 2:11].reshape(3, 3).T @ w_start
        wb_end = None if w_end is None else table[-1, 2:11].reshape(3, 3).T @ w_end
        if method == "linear":
            W = self._solve_linear(dx, h, Jinv, wb_start, wb_end)  # the chart rates xdot
            self.iterations = 0
            self.residual = 0.0
            self.solver: str | None = None
        else:
            sol = solve_exact_rates(dx, h, Jr, Jinv, wb_start, wb_end, tol, int(max_iterations), cf,
                                    2 if halves else 1)  # fmt: skip
            W, self.iterations, self.residual = sol.rates, sol.iterations, sol.residual
            self.solver = sol.strategy
        # the rest of the table and the true body and world rates at each waypoint (right limit: the
        # segment starting there; the last one: left limit), in one pass; the body rates overwrite the
        # solved rates W in place (the same values but the last row; W is not needed after)
        W = np.ascontiguousarray(W)
        self._wb = W
        self._w = np.empty((n, 3))
        exact = method == "exact"
        _k.spline_table(t, dx, h, W, Jr, Jinv, exact, table, W, self._w)
        self._span = (float(t[0]), float(t[-1]))
        self._hold = self._extrapolate == "hold"

    # -- solvers ---------------------------------------------------------------------------------

    @staticmethod
    def _solve_linear(dx, h, Jinv, wb_start, wb_end) -> np.ndarray:
        """The note's eq. 4c per component, tridiagonal, with the end rows; returns xdot (n, 3)."""
        n = dx.shape[0] + 1
        ab = np.zeros((3, n))  # solve_banded layout: ab[1 + i - j, j] = A[i, j]
        rhs = np.zeros((n, 3))
        ih = 1.0 / h
        ab[1, 1:-1] = 2.0 * (ih[:-1] + ih[1:])
        ab[0, 2:] = ih[1:]  # A[k, k+1]
        ab[2, :-2] = ih[:-1]  # A[k, k-1]
        rhs[1:-1] = 3.0 * (dx[:-1] * (ih[:-1] ** 2)[:, None] + dx[1:] * (ih[1:] ** 2)[:, None])
        if wb_start is None:  # zero xddot at t0: 2 xdot_0 + xdot_1 = 3 dx_0 / h_0
            ab[1, 0] = 2.0 * ih[0]
            ab[0, 1] = ih[0]
            rhs[0] = 3.0 * dx[0] * ih[0] ** 2
        else:
            ab[1, 0] = 1.0
            rhs[0] = wb_start
        if wb_end is None:  # zero xddot at tN: xdot_{n-2} + 2 xdot_{n-1} = 3 dx / h
            ab[1, -1] = 2.0 * ih[-1]
            ab[2, -2] = ih[-1]
            rhs[-1] = 3.0 * dx[-1] * ih[-1] ** 2
        else:
            ab[1, -1] = 1.0
            rhs[-1] = Jinv[-1] @ wb_end  # body rate J_r(dx) xdot_{n-1} equals the given end rate
        return solve_banded((1, 1), ab, rhs, check_finite=False)

    # -- construction helpers --------------------------------------------------------------------

    @classmethod
    def from_quaternions(
        cls, times, quaternions, *, scalar_first: bool = False, **kwargs
    ) -> OrientationSpline:
        """Build from unit quaternions ``(n, 4)``, ``(x, y, z, w)`` order unless ``scalar_first=True``.

        Quaternions within :data:`UNIT_QUATERNION_TOLERANCE` of unit norm are normalized; ``q`` and
        ``-q`` are the same waypoint (the spline takes the shortest way either way). Other keywords go
        to the constructor.
        """
        q = _as_quaternions(quaternions)
        return cls(times, Rotation.from_quat(q, scalar_first=scalar_first), **kwargs)

    # -- evaluation ------------------------------------------------------------------------------

    def sample(self, t, *, extrapolate=_UNSET, out=None, workers=None) -> OrientationSample:
        """Attitude and exact rates at time(s) ``t`` [s] (float -> unbatched, ``(m,)`` -> batched).

        Args:
            t: a time or a 1-D array of times [s] within ``[times[0], times[-1]]``.
            extrapolate: override the constructor's ``extrapolate`` for this call.
            out: for a batch of ``m`` times, caller-owned buffers ``(rotation, rates)``: ``rotation``
                ``(m, 3, 3)`` and ``rates`` ``(2, m, 3)`` (``rates[0]`` the angular velocity,
                ``rates[1]`` the angular acceleration), C-contiguous float64 (see :meth:`empty_buffers`).
                Reused across calls, they cost no allocation and no first-touch page faults; the
                sample's fields are read-only views of them, overwritten by the next call given them.
            workers: threads for a batch (None: one per available CPU, at least 50,000 samples each).

        Raises:
            InputError: a non-finite time, a time outside the range without ``extrapolate="hold"``, or
                bad ``out`` buffers or ``workers``.
        """
        if type(t) is float and extrapolate is _UNSET and out is None:  # the 1 kHz path
            t0, tN = self._span
            hold = self._hold
            if not (t0 <= t <= tN) and not (hold and math.isfinite(t)):
                _query_times(t, t0, tN, hold)  # raises with the message
            return orientation_one(_one, t, self._table, hold)  # a recycled sample, if one is free
        table = self._table
        ex = self._extrapolate if extrapolate is _UNSET else check_extrapolate(extrapolate)
        hold = ex == "hold"
        tq, scalar = _query_times(t, table[0, 0], table[-1, 0], hold)
        m = tq.shape[0]
        if scalar:
            if out is not None:
                raise InputError("out= buffers are for a batch of times, got a scalar t", item="out")
            return self._sample_one(float(tq[0]), hold)
        if out is None:
            R, V = np.empty((m, 3, 3)), np.empty((2, m, 3))
        else:
            R, V = _s.check_out(out, m, ("rotation", "rates"), ((m, 3, 3), (2, m, 3)))
        # a batch derives its body rates lazily (R^T omega) on first access: less memory to fill
        if m:
            outs = (R.reshape(3 * m, 3), V.reshape(2 * m, 3), 0, m, 2)  # the same memory, 2-D
            _s.run_chunked(_k.eval_spline, tq, (table, hold), outs, _s.check_workers(workers, m))
        if out is not None:
            R, V = _readonly(R), _readonly(V)
        none = np.empty((0, 3))
        return _make_sample(tq, scalar, R, V[0], V[1], none, none)

    def _sample_one(self, t: float, hold: bool) -> OrientationSample:
        """One checked time: the compiled scalar kernel into one (7, 3) block."""
        return orientation_one(_one, t, self._table, hold)

    @staticmethod
    def empty_buffers(m: int) -> tuple[np.ndarray, np.ndarray]:
        """Fresh ``out=`` buffers for ``m`` samples: ``(rotation (m, 3, 3), rates (2, m, 3))``."""
        return np.empty((m, 3, 3)), np.empty((2, m, 3))

    __call__ = sample

    # -- properties ------------------------------------------------------------------------------

    @property
    def rotations(self) -> np.ndarray:
        """Waypoint rotation matrices ``(n, 3, 3)`` as used (re-orthonormalized; read-only)."""
        if self._R is None:  # a copy of the table's rotation columns, made once
            self._R = np.ascontiguousarray(self._table[:, 2:11]).reshape(-1, 3, 3)
        return _readonly(self._R)

    @property
    def method(self) -> str:
        """``"exact"`` or ``"linear"``."""
        return self._method

    @property
    def waypoint_angular_velocities(self) -> np.ndarray:
        """World-frame angular velocity at each waypoint ``(n, 3)`` [rad/s]. For ``"linear"``, where it
        jumps, the value just after the waypoint (just before it for the last one)."""
        return _readonly(self._w)

    @property
    def waypoint_angular_velocities_body(self) -> np.ndarray:
        """The same in the body frame of each waypoint ``(n, 3)`` [rad/s]."""
        return _readonly(self._wb)

    @property
    def segment_rotvecs(self) -> np.ndarray:
        """``dx_j = Log(R_j^T R_{j+1})`` ``(n-1, 3)`` [rad]: each segment's rotation in its start frame."""
        return _readonly(self._dx)

    def __len__(self) -> int:
        """Number of waypoints."""
        return int(self._times.shape[0])

    def __repr__(self) -> str:
        it = f", iterations={self.iterations}" if self._method == "exact" else ""
        return (
            f"OrientationSpline(n={len(self)}, t=[{self._times[0]:g}, {self._times[-1]:g}] s, "
            f"method={self._method!r}{it})"
        )


def _as_quaternions(quaternions) -> np.ndarray:
    q = as_float_array(quaternions, "quaternions")
    if q.ndim != 2 or q.shape[1] != 4:
        raise InputError(f"quaternions must have shape (n, 4), got {q.shape}", item="quaternions")
    bad = ~np.isfinite(q).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"quaternions[{i}] contains NaN or inf", item=f"waypoint {i}")
    norm = np.linalg.norm(q, axis=1)
    off = np.abs(norm - 1.0)
    if q.shape[0] and off.max() > UNIT_QUATERNION_TOLERANCE:
        i = int(np.argmax(off))
        what = "is zero" if norm[i] == 0.0 else f"has norm {norm[i]:.6g}, not 1"
        raise InputError(
            f"quaternions[{i}] {what} (tolerance {UNIT_QUATERNION_TOLERANCE:g}): not a unit quaternion",
            item=f"waypoint {i}",
        )
    return q / norm[:, None]


class AngleAxisTrajectory(TimeSpan):
    """Between two orientations along a fixed axis (the design note, part 1), with exact rates.

    ``R(t) = R0 Exp(s(tau) dx)``, ``tau = (t - start_time) / duration``, ``dx = Log(R0^T Rf)`` (the
    shortest way; at exactly 180 degrees the deterministic axis of :func:`~planner.trajectories.so3.log`).
    The axis ``dx / |dx|`` is constant, so ``omega_body = sdot dx`` and ``omegadot_body = sddot dx``
    exactly, and
    in the world frame ``omega = R0 dx sdot``, ``omegadot = R0 dx sddot``. For end rates other than zero,
    use ``OrientationSpline([t0, tf], [R0, Rf], start_velocity=..., end_velocity=...)`` (whose ``n = 2``
    rest-to-rest case equals this class with the cubic scaling).

    Args:
        start_rotation, end_rotation: the two attitudes (tool to world), ``(3, 3)`` matrices or single
            scipy Rotations.
        duration: ``T`` [s], in the supported ``[1e-9, 1e12]`` s (:func:`planner.checks.check_span`).
        start_time: time of ``start_rotation`` [s], ``|t| <= 1e15`` s (at the end too).
        time_scaling: ``"cubic"`` (default, the note's ``3 tau^2 - 2 tau^3``), ``"quintic"`` (zero end
            accelerations too), ``"linear"``, or a :class:`planner.trajectories.timescaling.TimeScaling`.
        extrapolate: None (default: times outside ``[start_time, start_time + T]`` raise InputError) or
            ``"hold"`` (the end attitude, zero rates).

    Attributes:
        times ``(2,)``, duration, rotations ``(2, 3, 3)``, rotvec (``dx`` [rad]), angle (``|dx|``
        [rad]), axis (unit ``(3,)`` in the start frame; zeros when start equals end), time_scaling.
    """

    def __init__(
        self,
        start_rotation,
        end_rotation,
        duration: float,
        *,
        start_time: float = 0.0,
        time_scaling: str | TimeScaling = "cubic",
        extrapolate: str | None = None,
    ) -> None:
        R0 = as_rotation(start_rotation, "start_rotation")
        Rf = as_rotation(end_rotation, "end_rotation")
        t0, T = check_span(start_time, duration)
        self._scaling = get_time_scaling(time_scaling)
        self._extrapolate = check_extrapolate(extrapolate)
        self._R = np.stack([R0, Rf])
        self._T = T
        self._times = np.array([t0, t0 + T])
        dx = np.empty((1, 3))
        # Log(R0^T Rf) through the spline's kernel (one compiled kernel less; the table and the
        # Jacobians are unused; R0 and Rf are projected already: projecting again moves them by
        # rounding at most)
        _k.segments(self._R, np.empty((2, _k.TABLE_WIDTH)), dx, np.empty((1, 3, 3)), np.empty((1, 3, 3)),
                    np.empty((1, 3)), 0, 2, True)  # fmt: skip
        self._dx = dx[0]
        self._dx_world = R0 @ self._dx

    def sample(self, t, *, extrapolate=_UNSET) -> OrientationSample:
        """Attitude and exact rates at time(s) ``t`` [s] (float -> unbatched, ``(m,)`` -> batched)."""
        ex = self._extrapolate if extrapolate is _UNSET else check_extrapolate(extrapolate)
        hold = ex == "hold"
        tq, scalar = _query_times(t, self._times[0], self._times[1], hold)
        tau = (tq - self._times[0]) / self._T
        s, ds, dds = self._scaling.evaluate(tau)
        sdot = ds / self._T
        sddot = dds / (self._T * self._T)
        if hold:
            outside = (tau < 0.0) | (tau > 1.0)
            sdot = np.where(outside, 0.0, sdot)
            sddot = np.where(outside, 0.0, sddot)
        x = np.ascontiguousarray(np.multiply.outer(s, self._dx))
        E = np.empty((tq.shape[0], 3, 3))
        _k.exp_batch(x, E)
        R = self._R[0] @ E
        wb = np.multiply.outer(sdot, self._dx)
        wdb = np.multiply.outer(sddot, self._dx)
        w = np.multiply.outer(sdot, self._dx_world)
        wd = np.multiply.outer(sddot, self._dx_world)
        return _make_sample(tq if not scalar else tq[0], scalar, R, w, wd, wb, wdb)

    __call__ = sample

    @property
    def duration(self) -> float:
        """``T`` [s]."""
        return self._T

    @property
    def rotations(self) -> np.ndarray:
        """Start and end rotation matrices ``(2, 3, 3)`` (read-only)."""
        return _readonly(self._R)

    @property
    def rotvec(self) -> np.ndarray:
        """``dx = Log(R0^T Rf)`` [rad] in the start frame (read-only)."""
        return _readonly(self._dx)

    @property
    def angle(self) -> float:
        """``|dx|`` [rad], in ``[0, pi]``."""
        return float(np.linalg.norm(self._dx))

    @property
    def axis(self) -> np.ndarray:
        """Unit rotation axis in the start frame ``(3,)``; zeros when start equals end."""
        a = self.angle
        return self._dx / a if a > 0 else np.zeros(3)

    @property
    def time_scaling(self) -> TimeScaling:
        return self._scaling

    def __len__(self) -> int:
        """Number of waypoints (2)."""
        return 2

    def __repr__(self) -> str:
        return (
            f"AngleAxisTrajectory(angle={self.angle:.6g} rad, duration={self._T:g} s, "
            f"time_scaling={self._scaling.name!r})"
        )
