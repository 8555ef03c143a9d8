"""Closed-loop tracking of an attitude (or pose) reference by the QP differential IK, and its validation.

:func:`track` runs the controller of :mod:`planner.ik` in a loop on a kinematic arm model: at each
control tick ``t_k = t_0 + k dt`` (computed relative to ``t_0``) it reads the (optionally noisy)
configuration, runs the tick's Pinocchio kinematics, solves one QP for the joint velocity and
integrates ``q_{k+1} = q_k (+) v_k dt`` in one compiled call (``q + v dt`` for joints with
``nq = nv``, else ``pinocchio.integrate``; the command is held constant over the tick, so the
integration of the kinematic arm is exact: a finer plant step would change nothing). The control
rate is ``1/dt``. Options make it a validation rather than a demo: a command latency of whole ticks,
seeded measurement noise on ``q``, gains and weights, tasks and limits.

The run is recorded in a :class:`~planner.validation.result.TrackingResult` whose
:meth:`~planner.validation.result.TrackingResult.summary` checks it against
:class:`~planner.validation.result.Tolerances` (errors measured on the true, noise-free configuration).

A reference is any object whose ``sample(t)`` returns an object with ``rotation`` ``(3, 3)`` and
``angular_velocity`` ``(3,)`` (world frame), optionally ``angular_acceleration``, ``position``,
``linear_velocity`` and ``linear_acceleration``; its horizon comes from ``times`` (first and last),
``start_time``/``end_time``, or ``duration`` (starting at 0), or the ``duration=`` argument.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from planner.checks import as_float_array, check_real
from planner.errors import InputError, QPSolveError
from planner.ik import _kernels as K
from planner.ik.limits import AccelerationLimit, ConfigurationLimit, VelocityLimit
from planner.ik.options import check_solver_options
from planner.ik.solver import DifferentialIK, IKGains
from planner.validation.result import TrackingResult

__all__ = [
    "MAX_TICKS",
    "reference_for_robot",
    "reference_horizon",
    "sample_reference",
    "tick_times",
    "track",
]

#: default cap on the ticks of one :func:`track` run: 10 million, 2.8 hours at 1 kHz
MAX_TICKS = 10_000_000

# --------------------------------------------------------------------------------------------------
# the reference
# --------------------------------------------------------------------------------------------------


def reference_for_robot(waypoints: Any, robot: Any) -> Any:
    """The trajectory of a :class:`~planner.io.waypoints.WaypointSet` placed for ``robot``.

    A ``frame: home_tool`` set is composed with the tool pose at ``robot.q_home``
    (``T_world_i = T_home T_i``); a ``frame: world`` set is used as it is.

    Returns:
        an ``OrientationSpline`` (no positions) or a ``PoseTrajectory``.
    """
    if waypoints.frame == "home_tool":
        rotation, position = DifferentialIK(robot).tool_pose(robot.q_home)
        return waypoints.to_trajectory(
            base_rotation=rotation, base_position=position if waypoints.has_position else None
        )
    return waypoints.to_trajectory()


def reference_horizon(reference: Any, duration: float | None = None) -> tuple[float, float]:
    """Start and end time [s] of a reference (see the module docstring for what is read)."""
    if not callable(getattr(reference, "sample", None)):
        raise InputError(
            f"the reference must have a sample(t) method; got {type(reference).__name__}", item="reference"
        )
    t0: float | None = None
    t1: float | None = None
    times = getattr(reference, "times", None)
    if times is not None:
        ts = as_float_array(times, "reference times").ravel()
        if ts.size >= 1:
            t0, t1 = float(ts[0]), float(ts[-1])
    if t0 is None and getattr(reference, "start_time", None) is not None:
        t0 = check_real(reference.start_time, "reference start_time", "a finite time [s]")
        if getattr(reference, "end_time", None) is not None:
            t1 = check_real(reference.end_time, "reference end_time", "a finite time [s]")
    if t1 is None and getattr(reference, "duration", None) is not None:
        t0 = 0.0 if t0 is None else t0
        t1 = t0 + check_real(reference.duration, "reference duration", "a finite duration [s]")
    if duration is not None:
        t0 = 0.0 if t0 is None else t0
        d = check_real(duration, "duration", "a finite duration >= 0 [s]")
        if d < 0:
            raise InputError(f"duration must be finite and >= 0, got {duration!r}", item="duration")
        t1 = t0 + d if t1 is None else min(t1, t0 + d)
    if t0 is None or t1 is None:
        raise InputError(
            f"cannot tell the time horizon of {type(reference).__name__}: it has no 'times', "
            "'start_time'/'end_time' or 'duration'; pass duration=",
            item="reference",
        )
    if not (np.isfinite(t0) and np.isfinite(t1)) or t1 < t0:
        raise InputError(f"reference horizon [{t0}, {t1}] is not a finite interval", item="reference")
    return t0, t1


@dataclass(frozen=True, eq=False)
class _RefArrays:
    rotation: np.ndarray  # (N, 3, 3)
    angular_velocity: np.ndarray  # (N, 3)
    angular_acceleration: np.ndarray | None
    position: np.ndarray | None
    linear_velocity: np.ndarray | None
    linear_acceleration: np.ndarray | None


_REF_FIELDS = (
    ("rotation", (3, 3), True),
    ("angular_velocity", (3,), True),
    ("angular_acceleration", (3,), False),
    ("position", (3,), False),
    ("linear_velocity", (3,), False),
    ("linear_acceleration", (3,), False),
)


def sample_reference(reference: Any, times: np.ndarray) -> _RefArrays:
    """Sample a reference at all ``times`` (one batched call where it supports it, else one by one).

    Raises:
        InputError: a needed field is missing, of the wrong shape, or not finite.
    """
    times = as_float_array(times, "times")
    if times.ndim != 1 or not np.all(np.isfinite(times)):
        raise InputError(f"times must be a finite 1-D array [s], got shape {times.shape}", item="times")
    m = times.shape[0]
    out: dict[str, np.ndarray | None] = {}
    batch = _batch_sample(reference, times)
    if batch is not None:
        for name, _shape, _need in _REF_FIELDS:
            val = getattr(batch, name, None)
            out[name] = None if val is None else np.ascontiguousarray(_real(val, name, times))
    else:
        samples = [reference.sample(float(t)) for t in times]
        for name, shape, need in _REF_FIELDS:
            vals: list[Any] = [getattr(s, name, None) for s in samples]
            if any(v is None for v in vals):
                if need:
                    have = [n for n, _, _ in _REF_FIELDS if getattr(samples[0], n, None) is not None]
                    raise InputError(
                        f"the reference's samples need '{name}' (shape {shape}, world frame) for "
                        f"tracking; {type(samples[0]).__name__} has: {', '.join(have) or 'none of them'}",
                        item="reference",
                    )
                out[name] = None
                continue
            for k, v in enumerate(vals):
                if np.shape(v) != shape:
                    raise InputError(
                        f"reference field '{name}' must have shape {shape} per sample, got "
                        f"{np.shape(v)} at t = {times[k]:.6g} s (sample {k})",
                        item="reference",
                    )
            out[name] = np.ascontiguousarray(_real(vals, name, times))
    for name, val in out.items():
        if val is not None and not np.all(np.isfinite(val)):
            k = int(np.flatnonzero(~np.isfinite(val.reshape(m, -1)).all(axis=1))[0])
            raise InputError(
                f"reference field '{name}' is not finite at t = {times[k]:.6g} s", item="reference"
            )
    R = out["rotation"]
    assert R is not None  # a needed field: a missing one raised above
    dev = np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max(axis=(1, 2))
    if dev.max() > 1e-6 or np.any(np.linalg.det(R) < 0):
        k = int(np.argmax(dev))
        raise InputError(
            f"reference rotation at t = {times[k]:.6g} s is not a rotation matrix "
            f"(|R^T R - I| = {dev[k]:.3g})",
            item="reference",
        )
    return _RefArrays(**out)  # type: ignore[arg-type]


def _batch_sample(reference: Any, times: np.ndarray) -> Any:
    """``reference.sample(times)`` when it gives every field batched with the right shapes, else None
    (the caller then samples one time at a time)."""
    m = times.shape[0]
    try:
        batch = reference.sample(times)
        for name, shape, need in _REF_FIELDS:
            val = getattr(batch, name, None)
            if val is None:
                if need:
                    return None
                continue
            if np.shape(val) != (m, *shape):
                return None
    except (TypeError, ValueError, IndexError, AttributeError):
        return None
    return batch


def _real(value: Any, name: str, times: np.ndarray) -> np.ndarray:
    """A reference field as float, refusing complex, text, dates and masked values (never truncated)."""
    try:
        return as_float_array(value, f"reference field '{name}'")
    except InputError as exc:
        raise InputError(str(exc), item="reference") from None


# --------------------------------------------------------------------------------------------------
# the closed loop
# --------------------------------------------------------------------------------------------------


def track(
    robot: Any,
    reference: Any,
    q0: Any = None,
    dt: float = 0.001,
    solver: str = "box",
    *,
    tasks: Any = None,
    limits: Any = None,
    position: str = "auto",
    latency: int = 0,
    noise_std: float = 0.0,
    seed: int | None = 0,
    duration: float | None = None,
    frame: str | None = None,
    gains: IKGains | None = None,
    solver_options: dict[str, Any] | None = None,
    on_failure: str = "fallback",
    progress: Callable[[int, int], None] | None = None,
    clock: Callable[[], float] = time.perf_counter,
    max_ticks: int = MAX_TICKS,
    obstacles: Any = None,
    self_collision: bool = False,
    collision: Any = None,
    loop_done: Callable[[TrackingResult], Any] | None = None,
    **gain_overrides: float,
) -> TrackingResult:
    """Track ``reference`` with the QP differential IK in closed loop and record the run.

    Args:
        robot: a :class:`robots.Robot`.
        reference: an object with ``sample(t)`` (see the module docstring).
        q0: start configuration [rad] ``(nq,)``. None: solve it from ``robot.q_home`` with the same
            IK run statically (:meth:`DifferentialIK.solve_static`) so the run starts on the
            reference; its residual is the result's ``initial_*_error``, and a start that does not
            converge is recorded in ``notes`` (the run still happens, and fails).
        dt: control period [s] (control rate ``1/dt``). ``gain * dt`` must not exceed 1 for the
            orientation and position gains, so the default gains (50 1/s) support control rates of
            50 Hz and above (dt <= 0.02 s); a slower rate needs lower gains. On the tests' spline
            (attitudes 17-29 degrees apart, one second each) the default :class:`Tolerances` hold
            at every supported rate, the attitude error max growing from 3e-8 rad at 1 kHz (the rate
            tested and benchmarked) to 1.2e-5 rad at 50 Hz.
        solver: ``"box"`` (the compiled exact box-QP solver, default) or a ``qpsolvers`` backend name.
        tasks: task objects for :class:`~planner.ik.DifferentialIK` (None: from ``gains`` and
            ``position``).
        limits: extra limits, added to the default box limits (configuration, velocity, acceleration
            with the robot's numbers); a box limit given here replaces the default of its kind;
            general limits (the ``constraint`` protocol) add rows to every tick.
        position: "auto" (follow the reference position if it has one, else hold the start),
            "hold", "follow" or "free" (orientation only).
        latency: command latency in whole ticks (0: applied at once; 1: one tick late).
        noise_std: standard deviation [rad] of Gaussian noise added to the ``q`` the controller reads.
        seed: seed of the noise generator.
        duration: cap on the run's length [s] (needed when the reference has no horizon).
        frame: tracked frame (default ``robot.tool_frame``).
        gains: :class:`~planner.ik.IKGains`; keyword overrides such as ``orientation_gain=80`` too.
        solver_options: passed to the QP backend. OSQP and DAQP check the names (an unknown one is
            an InputError listing the accepted settings); other ``qpsolvers`` backends get them
            unchecked (see :class:`~planner.ik.DifferentialIK`); quadprog takes none.
        on_failure: "fallback" (decelerate, recorded) or "raise" (:class:`~planner.errors.QPSolveError`).
        progress: called as ``progress(ticks_done, ticks_total)`` every 1000 ticks and at the end.
        clock: the clock of ``solve_time`` [s] (``time.perf_counter``, wall time, by default;
            ``time.thread_time`` gives the CPU time of each tick).
        max_ticks: cap on the run's ticks ``(t_end - t_0) / dt + 1`` (default :data:`MAX_TICKS`, 10
            million: 2.8 hours at 1 kHz): a longer run is refused before anything is allocated.
        obstacles: :class:`~planner.collision.Obstacle` objects (world frame), or None.
        self_collision: also keep the robot's links apart (SRDF pairs, :mod:`planner.collision.pairs`).
            Off by default here (the library call keeps the collision-free tick and results); the
            ``validate`` and ``demo`` commands turn it on. With obstacles or self-collision, the
            collision limit (:class:`~planner.collision.CollisionLimit`) joins ``limits`` and adds its
            rows to every tick with a pair within the influence distance, and the result carries the
            clearances on the meshes (:func:`~planner.collision.clearance.clearances`).
        collision: :class:`~planner.collision.CollisionSettings` (safety and influence distance,
            approach speed) or a dict of its fields.
        loop_done: called with the run's result as soon as the loop ends, before the clearances on
            the meshes are computed (the result then has ``clearance=None``), e.g. to start drawing
            its time-series plots in another process (the demo does).

    Ticks: the loop runs in time relative to the start, ``tau_k = k dt``, and samples the reference at
    ``t_0 + tau_k``; when the horizon is not a whole number of ticks, a last, shorter tick ends exactly
    at ``t_end`` (the command before it is applied for the remainder only), so the run covers the whole
    reference. A start time so large that ``t_0 + tau_k`` cannot be represented to 1e-3 of a tick
    (float64 spacing there) is refused.

    Raises:
        InputError: bad ``q0`` (names the joint and bounds), unknown frame, solver or solver option,
            non-positive ``dt`` or gains, ``gain * dt > 1``, more ticks than ``max_ticks``, a
            reference without the needed fields, a start time too large for ``dt``.
    """
    dt, latency, noise_std, seed = _check_track_args(dt, latency, noise_std, seed, gains, gain_overrides)
    solver_options = check_solver_options(solver_options)
    overrides: dict[str, Any] = gain_overrides  # numbers (checked above); DifferentialIK checks the names
    collision_limit = _collision_limit(robot, obstacles, self_collision, collision)
    if collision_limit is not None:
        limits = [*(limits or ()), collision_limit]
    ik = DifferentialIK(robot, tasks=tasks, limits=_with_default_limits(limits), solver=solver, frame=frame,
                        position=position, gains=gains, solver_options=solver_options,
                        on_failure=on_failure, **overrides)  # fmt: skip
    for name in ("orientation_gain", "position_gain"):
        gain = getattr(ik.gains, name)
        kdt = gain * dt
        if kdt > 1.0:
            raise InputError(
                f"{name} * dt = {kdt:.3g} > 1: the discrete feedback would overshoot; lower the gain or dt "
                f"(dt = {dt:.6g} s, {name} = {gain:.6g} 1/s: dt must be <= {1.0 / gain:.6g} s, a control "
                f"rate >= {gain:.6g} Hz)",
                item=name,
            )
    if isinstance(max_ticks, bool) or not isinstance(max_ticks, (int, np.integer)) or max_ticks < 1:
        raise InputError(f"max_ticks must be a whole number >= 1, got {max_ticks!r}", item="max_ticks")
    if progress is not None and not callable(progress):
        raise InputError(
            f"progress must be None or a callable progress(ticks_done, ticks_total), got "
            f"{type(progress).__name__} {progress!r:.40}",
            item="progress",
        )
    t0, t1 = reference_horizon(reference, duration)
    whole = math.floor((t1 - t0) / dt + 1e-9)
    ticks = whole + 1 + (1 if (t1 - t0) - whole * dt > 1e-9 * dt else 0)  # with a last, shorter tick
    if ticks > max_ticks:
        raise InputError(
            f"dt = {dt:.6g} s over the {t1 - t0:.6g} s horizon makes {ticks:.4g} ticks, more than "
            f"max_ticks = {max_ticks} (some {ticks * 0.5e-6:.3g} GB of arrays); raise dt, shorten the run "
            "with duration=, or pass a larger max_ticks=",
            item="dt",
        )
    tau = tick_times(t0, t1, dt)
    run = _Run(ik, reference, t0, tau, dt, latency)
    notes: list[str] = []
    first = run.first_sample()
    if q0 is None:
        static = ik.solve_static(robot.q_home, first)
        q = static.q.copy()
        if not static.converged:
            notes.append(
                f"initial pose unreachable: the static IK from the home posture stopped after "
                f"{static.iterations} iterations at {static.orientation_error:.3g} rad, "
                f"{static.position_error:.3g} m"
            )
    else:
        q = robot.check_configuration(q0, name="q0").copy()
    ik.reset()
    run.fill(q)
    run.loop(noise_std, seed, clock, progress)
    options = {
        "latency": latency,
        "noise_std": noise_std,
        "seed": seed,
        "gains": asdict(ik.gains),
        "solver_options": {k: v for k, v in ik.solver_options.items() if _jsonable(v)},
        "q0": None if q0 is None else [float(x) for x in np.asarray(q0, dtype=float)],
    }
    result = run.result(robot, notes, options)
    if loop_done is not None:
        loop_done(result)
    if collision_limit is None:
        return result
    from planner.collision.clearance import clearances

    clearance = clearances(robot, collision_limit, result.t, result.q, relaxed_ticks=ik.rows_relaxed)
    return dataclasses.replace(result, clearance=clearance)


def _fused_collision(ik: Any) -> Any:
    """The IK's one collision limit when the loop can take its one-call collision tick (a
    :class:`~planner.collision.limit.CollisionLimit` itself, with pairs and a compiled chain, and no
    other general limit), else None."""
    if len(ik._general) != 1:
        return None
    from planner.collision.limit import CollisionLimit

    lim = ik._general[0]
    if type(lim) is not CollisionLimit or not len(lim.pairs) or not lim.kinematics.compiled:
        return None
    return lim


def _collision_limit(robot: Any, obstacles: Any, self_collision: bool, collision: Any) -> Any:
    """The collision limit of a run, or None when there is nothing to avoid."""
    if not obstacles and not self_collision:
        if collision is not None:
            raise InputError("collision= settings need obstacles= or self_collision=True", item="collision")
        return None
    from planner.collision.limit import CollisionLimit, CollisionSettings

    if isinstance(collision, dict):
        known = ("safety_distance", "influence_distance", "approach_speed")
        unknown = sorted(k for k in collision if k not in known)
        if unknown:
            raise InputError(f"unknown collision setting {unknown[0]!r}; known: {', '.join(known)}",
                             item="collision")  # fmt: skip
    settings = CollisionSettings(**collision) if isinstance(collision, dict) else collision
    if settings is not None and not isinstance(settings, CollisionSettings):
        raise InputError(f"collision must be a CollisionSettings or a dict, got {type(collision).__name__}",
                         item="collision")  # fmt: skip
    return CollisionLimit(robot, obstacles or (), self_collision=bool(self_collision), settings=settings)


def tick_times(t0: float, t1: float, dt: float) -> np.ndarray:
    """Tick times relative to the start [s]: ``k dt`` up to ``t1 - t0``, plus a last, shorter tick at
    ``t1 - t0`` when the horizon is not a whole number of ticks (beyond 1e-9 of a tick).

    Raises:
        InputError: ``t0 + tau`` cannot be represented to 1e-3 of a tick (``t0`` too large for ``dt``).
    """
    span = t1 - t0
    n = math.floor(span / dt + 1e-9) + 1
    tau = dt * np.arange(n)
    if span - tau[-1] > 1e-9 * dt:
        tau = np.append(tau, span)
    tau[-1] = min(tau[-1], span)
    err = float(np.max(np.abs((t0 + tau) - t0 - tau))) if tau.size else 0.0
    ulp = float(np.spacing(max(abs(t0), abs(t1))))
    if max(err, ulp) > 1e-3 * dt:
        raise InputError(
            f"the reference starts at t = {t0:.6g} s, where float64 times are {ulp:.3g} s apart: ticks of "
            f"dt = {dt:.6g} s cannot be told apart there (more than 1e-3 of a tick off); shift the "
            "reference's time origin closer to 0",
            item="reference",
        )
    return tau


def _with_default_limits(limits: Any) -> Any:
    """The default box limits, with those of ``limits`` replacing their kind, and its general ones added."""
    if limits is None:
        return None
    extra = list(limits)
    kinds = {type(lim) for lim in extra}
    boxes = (ConfigurationLimit(), VelocityLimit(), AccelerationLimit())
    defaults = [lim for lim in boxes if type(lim) not in kinds]
    return (*defaults, *extra)


_CHUNK = 1 << 13  # ticks sampled (and noise drawn) per batch: bounds the temporaries of a long run


class _Run:
    """One run's flat buffer (:func:`planner.ik._kernels.layout`) and the loop over its ticks."""

    def __init__(self, ik: DifferentialIK, reference: Any, t0: float, tau: np.ndarray, dt: float,
                 latency: int) -> None:  # fmt: skip
        self.ik, self.reference, self.t0, self.dt, self.latency = ik, reference, t0, dt, latency
        n = tau.shape[0]
        self.n = n
        self.lay = K.layout(n, ik.nq, ik.nv)
        self.buf = np.zeros(int(self.lay[K.O_END]))
        ik._init_buffer(self.buf, self.lay, ik._lims, ik.q_posture, dt=dt)
        self.view(K.O_TAU, (n,))[:] = tau
        self.ref_w = np.zeros((n, 3))
        self._chunk0: _RefArrays | None = None
        self.views = ik._backend_views(self.buf, self.lay)
        self.vprev = self.view(K.O_VPREV, (ik.nv,))

    def view(self, slot: int, shape: tuple[int, ...]) -> np.ndarray:
        return self.ik._view(slot, shape, self.buf, self.lay)

    def times(self, a: int, b: int) -> np.ndarray:
        return self.t0 + self.view(K.O_TAU, (self.n,))[a:b]

    def first_sample(self) -> _Sample:
        self._chunk0 = sample_reference(self.reference, self.times(0, min(self.n, _CHUNK)))
        self.follow = self._chunk0.position is not None and self.ik.position_mode in ("auto", "follow")
        if self.ik.position_mode == "follow" and self._chunk0.position is None:
            raise InputError("position='follow' needs a reference with 'position'; this one has none",
                             item="reference")
        return _Sample(self._chunk0, 0)

    def fill(self, q: np.ndarray) -> None:
        """Write the start configuration and the sampled reference (in chunks) into the buffer."""
        ik, n, dt = self.ik, self.n, self.dt
        self.view(K.O_Q, (ik.nq,))[:] = q
        self.hold = ik.tool_pose(q)[1]
        R, W, P, V = (self.view(s, sh) for s, sh in ((K.O_RREF, (n, 3, 3)), (K.O_WFF, (n, 3)),
                                                       (K.O_PREF, (n, 3)), (K.O_VFF, (n, 3))))  # fmt: skip
        for a in range(0, n, _CHUNK):
            b = min(n, a + _CHUNK)
            ref = self._chunk0 if a == 0 else sample_reference(self.reference, self.times(a, b))
            assert ref is not None  # sampled by first_sample()
            if (ref.position is None) != (self._chunk0 is None or self._chunk0.position is None):
                raise InputError("the reference's samples give 'position' at some times only",
                                 item="reference")  # fmt: skip
            R[a:b] = ref.rotation
            self.ref_w[a:b] = ref.angular_velocity
            W[a:b] = ref.angular_velocity
            if ref.angular_acceleration is not None:
                W[a:b] += 0.5 * dt * ref.angular_acceleration
            if self.follow:
                P[a:b] = ref.position
                if ref.linear_velocity is not None:
                    V[a:b] = ref.linear_velocity
                    if ref.linear_acceleration is not None:
                        V[a:b] += 0.5 * dt * ref.linear_acceleration
            else:
                P[a:b] = self.hold
        self._chunk0 = None

    def loop(self, noise_std: float, seed: Any, clock: Callable[[], float],
             progress: Callable[[int, int], None] | None) -> None:  # fmt: skip
        """The closed loop: the Pinocchio calls of the tick, then one compiled call."""
        ik, n = self.ik, self.n
        model, data, fid = ik.model, ik.data, ik.frame_id
        buf, lay = self.buf, self.lay
        par = self.view(K.O_PAR, (K.NPAR,))
        box = ik.solver == "box"
        par[K.P_MODE] = K.MODE_BOX if box else K.MODE_ASSEMBLE
        par[K.P_INTEG] = 1.0 if ik.euclidean else 0.0
        par[K.P_LAT] = self.latency
        par[K.P_WP] = ik.position_weight(held=not self.follow)
        qv = self.view(K.O_Q, (ik.nq,))
        vprev = self.view(K.O_VPREV, (ik.nv,))
        tau = self.view(K.O_TAU, (n,))
        cmd = self.view(K.O_CMD, (n, ik.nv))
        fallback = self.view(K.O_FALLBACK, (n,))
        self.solve_time = solve_time = np.zeros(n)
        rng = np.random.default_rng(seed) if noise_std > 0 else None
        qm = np.zeros(ik.nq) if rng is not None else qv
        zero_v = np.zeros(ik.nv)
        LWA = pin.LOCAL_WORLD_ALIGNED
        forwardKinematics, computeJointJacobians = pin.forwardKinematics, pin.computeJointJacobians
        updateFramePlacement, getFrameJacobian = pin.updateFramePlacement, pin.getFrameJacobian
        getFrameClassicalAcceleration, integrate = pin.getFrameClassicalAcceleration, pin.integrate
        tick = K.tick
        general = bool(ik._general)
        if box and not general and rng is None and ik.euclidean:
            self._loop_plain(clock, progress)
            self.noisy = False
            return
        fused = _fused_collision(ik) if box and general and rng is None and ik.euclidean else None
        if fused is not None:
            self._loop_plain(clock, progress, fused)
            self.noisy = False
            return
        for start in range(0, n, _CHUNK):
            stop = min(n, start + _CHUNK)
            noise = rng.normal(0.0, noise_std, size=(stop - start, ik.nq)) if rng is not None else None
            for k in range(start, stop):
                tic = clock()
                if noise is not None:
                    np.add(qv, noise[k - start], out=qm)
                if general:
                    J, T, drift = ik.kinematics(qm, vprev)
                    status = self._general_tick(k, J, T, drift, qm, par)
                else:
                    forwardKinematics(model, data, qm, vprev, zero_v)
                    computeJointJacobians(model, data)
                    T = updateFramePlacement(model, data, fid).homogeneous
                    J = getFrameJacobian(model, data, fid, LWA)
                    drift = getFrameClassicalAcceleration(model, data, fid, LWA).vector
                    if box:
                        status = tick(buf, lay, k, J, T, drift, qm)
                    else:
                        tick(buf, lay, k, J, T, drift, qm)
                        status = self._backend_tick(k, J, T, drift, qm, par, None)
                if status:
                    self._failed(k)
                if not ik.euclidean and k >= self.latency:
                    h = tau[k + 1] - tau[k] if k + 1 < n else self.dt
                    qv[:] = integrate(model, qv, cmd[k - self.latency] * h)
                solve_time[k] = clock() - tic
                if progress is not None and (k + 1) % 1000 == 0 and k + 1 < n:
                    progress(k + 1, n)
        if progress is not None:
            progress(n, n)
        self.noisy = rng is not None
        del fallback

    def _loop_plain(self, clock: Callable[[], float], progress: Callable[[int, int], None] | None,
                    limit: Any = None) -> None:  # fmt: skip
        """The loop of the common case (box solver, no noise, ``nq = nv``): per tick the five Pinocchio
        calls, then

        - without general limits, the one compiled call (assembly, box solve, acceptance);
        - with one collision ``limit`` (see :func:`_fused_collision`): the assembly and box solve (one
          compiled call), the collision rows and their check against that solution (one more), and its
          acceptance (a third). A tick whose rows the box solution violates, or whose box solve fails,
          is solved as :meth:`_general_tick` solves it (the rows again, then DAQP): the same commands
          as the general loop (tested)."""
        ik, n = self.ik, self.n
        model, data, fid = ik.model, ik.data, ik.frame_id
        buf, lay = self.buf, self.lay
        par = self.view(K.O_PAR, (K.NPAR,))
        qv, vprev = self.view(K.O_Q, (ik.nq,)), self.vprev
        x = self.view(K.O_X, (ik.nv,))
        solve_time = self.solve_time
        zero_v = np.zeros(ik.nv)
        LWA = pin.LOCAL_WORLD_ALIGNED
        forwardKinematics, computeJointJacobians = pin.forwardKinematics, pin.computeJointJacobians
        updateFramePlacement, getFrameJacobian = pin.updateFramePlacement, pin.getFrameJacobian
        getFrameClassicalAcceleration, tick = pin.getFrameClassicalAcceleration, K.tick
        meets = None if limit is None else limit.tick_meets
        TRY, KEEP, ACCEPT, MODE = K.MODE_ASSEMBLE_TRY, K.MODE_KEEP, K.MODE_ACCEPT, K.P_MODE
        step = 1000 if progress is not None else n
        for start in range(0, n, step):
            for k in range(start, min(n, start + step)):
                tic = clock()
                forwardKinematics(model, data, qv, vprev, zero_v)
                computeJointJacobians(model, data)
                T = updateFramePlacement(model, data, fid).homogeneous
                J = getFrameJacobian(model, data, fid, LWA)
                drift = getFrameClassicalAcceleration(model, data, fid, LWA).vector
                if meets is None:
                    status = tick(buf, lay, k, J, T, drift, qv)
                else:
                    par[MODE] = TRY
                    m = meets(data, qv, x) if tick(buf, lay, k, J, T, drift, qv) == 0 else -1
                    if m >= 0:  # the box solution is the solution (no row, or rows it meets)
                        par[MODE] = KEEP if m == 0 else ACCEPT
                        status = tick(buf, lay, k, J, T, drift, qv)
                    else:  # its box solution violates the rows (or failed): not tried again
                        status = self._general_tick(k, J, T, drift, qv, par, try_box=False)
                if status:
                    self._failed(k)
                solve_time[k] = clock() - tic
            if progress is not None:
                progress(min(n, start + step), n)

    def _general_tick(self, k: int, J, T, drift, qm, par, try_box: bool = True) -> int:
        ik = self.ik
        rows = ik.general_rows(qm, self.vprev, self.dt)
        if rows is None and ik.solver == "box":
            par[K.P_MODE] = K.MODE_BOX
            return int(K.tick(self.buf, self.lay, k, J, T, drift, qm))
        par[K.P_MODE] = K.MODE_ASSEMBLE
        K.tick(self.buf, self.lay, k, J, T, drift, qm)
        return self._backend_tick(k, J, T, drift, qm, par, rows, try_box)

    def _backend_tick(self, k: int, J, T, drift, qm, par, rows, try_box: bool = True) -> int:
        ik = self.ik
        ok = ik._solve_backend(self.buf, self.lay, J, T, drift, qm, rows, k=k, views=self.views,
                               try_box=try_box)  # fmt: skip
        self._rows = rows
        par[K.P_MODE] = K.MODE_BOX if ik.solver == "box" else K.MODE_ASSEMBLE
        return 0 if ok else 1

    def _failed(self, k: int) -> None:
        ik = self.ik
        if ik.solver == "box" and not getattr(self, "_rows", None):
            ik.last_status = "box QP: no KKT point within the iteration cap"
        if ik.on_failure == "raise":
            rows = getattr(self, "_rows", None)
            raise QPSolveError(
                f"QP solver '{ik.solver}' failed at t = {self.t0 + self.view(K.O_TAU, (self.n,))[k]:.6g} s: "
                f"{ik.last_status}",
                problem=ik._problem(rows, buf=self.buf, lay=self.lay),
                solver=ik.solver,
                status=ik.last_status,
            )

    def result(self, robot: Any, notes: list[str], options: dict[str, Any]) -> TrackingResult:
        ik, n, nv = self.ik, self.n, self.ik.nv
        q = self.view(K.O_LOGQ, (n, ik.nq))
        rotation = self.view(K.O_LOGR, (n, 3, 3))
        position = self.view(K.O_LOGP, (n, 3))
        omega = self.view(K.O_OMEGA, (n, 3))
        oe, pe, manip = (self.view(s, (n,)) for s in (K.O_OE, K.O_PE, K.O_MANIP))
        p_ref = self.view(K.O_PREF, (n, 3))
        cmd = self.view(K.O_CMD, (n, nv))
        if self.latency:
            applied = np.zeros((n, nv))
            applied[self.latency :] = cmd[: n - self.latency]
        else:
            applied = cmd
        track_pos = ik.position_mode != "free"
        if self.noisy:  # the kernel logged the pose of the measured q: recompute the true one
            R_ref = self.view(K.O_RREF, (n, 3, 3))
            _true_pose(ik, q, applied, R_ref, p_ref, rotation, position, oe, pe, omega, manip, track_pos)
        mode = "free" if not track_pos else ("follow" if self.follow else "hold")
        return TrackingResult(
            t=self.times(0, n),
            q=q,
            v=applied,
            rotation=rotation,
            position=position,
            reference_rotation=self.view(K.O_RREF, (n, 3, 3)),
            reference_position=p_ref,
            reference_angular_velocity=self.ref_w,
            angular_velocity=omega,
            orientation_error=oe,
            position_error=pe,
            angular_velocity_error=np.linalg.norm(omega - self.ref_w, axis=1),
            manipulability=manip,
            solve_time=self.solve_time,
            fallback=self.view(K.O_FALLBACK, (n,)) > 0.5,
            position_lower=np.asarray(robot.position_lower, dtype=float),
            position_upper=np.asarray(robot.position_upper, dtype=float),
            velocity_limit=np.asarray(robot.velocity_limit, dtype=float),
            acceleration_limit=np.asarray(robot.acceleration_limit, dtype=float),
            robot_name=str(getattr(robot, "name", "")),
            tool_frame=ik.frame,
            solver=ik.solver,
            position_mode=mode,
            dt=self.dt,
            joint_names=tuple(robot.joint_names),
            initial_orientation_error=float(oe[0]),
            initial_position_error=float(pe[0]) if track_pos else 0.0,
            notes=tuple(notes),
            options=options,
            binding=self.view(K.O_BIND, (n,)),
        )


def _true_pose(ik, q, applied, R_ref, p_ref, rotation, position, oe, pe, omega, manip, track_pos) -> None:
    """Recompute the logged pose, errors, rate and manipulability at the true configurations."""
    model, data, fid = ik.model, ik.data, ik.frame_id
    for k in range(q.shape[0]):
        J = pin.computeFrameJacobian(model, data, q[k], fid, pin.LOCAL_WORLD_ALIGNED)
        M = data.oMf[fid]
        rotation[k] = M.rotation
        position[k] = M.translation
        oe[k] = np.linalg.norm(pin.log3(M.rotation.T @ R_ref[k]))
        pe[k] = np.linalg.norm(p_ref[k] - M.translation)
        omega[k] = J[3:] @ applied[k]
        rows = J if track_pos else J[3:]
        manip[k] = math.sqrt(max(np.linalg.det(rows @ rows.T), 0.0))


def _check_track_args(
    dt: Any, latency: Any, noise_std: Any, seed: Any, gains: Any, overrides: dict[str, Any]
) -> tuple[float, int, float, int | None]:
    """The argument checks of :func:`track`, all before any work (types, then ranges)."""
    from planner.ik import IKGains

    dt = check_real(dt, "dt", "finite and positive [s]")
    if dt <= 0:
        raise InputError(f"dt must be finite and positive [s], got {dt!r}", item="dt")
    if isinstance(latency, (bool, np.bool_)) or not isinstance(latency, (int, np.integer)) or latency < 0:
        raise InputError(f"latency must be a whole number of ticks >= 0, got {latency!r}", item="latency")
    noise_std = check_real(noise_std, "noise_std", "finite and >= 0 [rad]")
    if noise_std < 0:
        raise InputError(f"noise_std must be finite and >= 0 [rad], got {noise_std!r}", item="noise_std")
    if seed is not None and (
        isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0
    ):
        raise InputError(
            f"seed must be None or a whole number >= 0 (it is saved with the run), got {seed!r} "
            f"({type(seed).__name__})",
            item="seed",
        )
    if gains is not None and not isinstance(gains, IKGains):
        raise InputError(
            f"gains must be an IKGains or None, got {gains!r} ({type(gains).__name__})", item="gains"
        )
    for key, value in overrides.items():
        check_real(value, key, "a finite number")
    return dt, int(latency), noise_std, None if seed is None else int(seed)


def _jsonable(value: Any) -> bool:
    try:
        json.dumps(value)
    except (TypeError, ValueError):
        return False
    return True


class _Sample:
    """One tick of the sampled reference, as the attributes :class:`DifferentialIK` reads."""

    def __init__(self, ref: _RefArrays, k: int) -> None:
        self.rotation = ref.rotation[k]
        self.angular_velocity = ref.angular_velocity[k]
        self.angular_acceleration = None if ref.angular_acceleration is None else ref.angular_acceleration[k]
        self.position = None if ref.position is None else ref.position[k]
        self.linear_velocity = None if ref.linear_velocity is None else ref.linear_velocity[k]
        self.linear_acceleration = None if ref.linear_acceleration is None else ref.linear_acceleration[k]
