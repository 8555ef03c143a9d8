"""Closed-loop tracking of an attitude (or pose) reference by the QP differential IK, and its validation.

:func:`track` runs the controller of :mod:`planner.ik` in a loop on a kinematic arm model: at each
control tick ``t_k = t_0 + k dt`` it reads the (optionally noisy) configuration, solves one QP for the
joint velocity, and integrates ``q_{k+1} = q_k (+) v_k dt`` with ``pinocchio.integrate`` (the command
is held constant over the tick, so the integration of the kinematic arm is exact: a finer plant step
would change nothing). The control rate is ``1/dt``. Options make it a validation rather than a demo:
a command latency of whole ticks, seeded measurement noise on ``q``, gains and weights.

The run is recorded in a :class:`~planner.validation.result.TrackingResult` whose
:meth:`~planner.validation.result.TrackingResult.summary` checks it against
:class:`~planner.validation.result.Tolerances` (errors measured on the true, noise-free configuration).

A reference is any object whose ``sample(t)`` returns an object with ``rotation`` ``(3, 3)`` and
``angular_velocity`` ``(3,)`` (world frame), optionally ``angular_acceleration``, ``position``,
``linear_velocity`` and ``linear_acceleration``; its horizon comes from ``times`` (first and last),
``start_time``/``end_time``, or ``duration`` (starting at 0), or the ``duration=`` argument.
"""

from __future__ import annotations

import json
import math
import numbers
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pinocchio as pin
import qpsolvers

from planner.checks import as_float_array
from planner.errors import InputError, QPSolveError
from planner.ik.solver import DifferentialIK, IKGains, _accept, _assemble
from planner.validation.result import TrackingResult

__all__ = [
    "MAX_TICKS",
    "check_solver_options",
    "reference_for_robot",
    "reference_horizon",
    "sample_reference",
    "track",
]

#: default cap on the ticks of one :func:`track` run: 10 million, 2.8 hours at 1 kHz (a six-joint run
#: peaks at about 2.6 kB of arrays per tick, so 26 GB at the cap)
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
        t0 = _number(reference.start_time, "reference start_time", "a finite time [s]")
        if getattr(reference, "end_time", None) is not None:
            t1 = _number(reference.end_time, "reference end_time", "a finite time [s]")
    if t1 is None and getattr(reference, "duration", None) is not None:
        t0 = 0.0 if t0 is None else t0
        t1 = t0 + _number(reference.duration, "reference duration", "a finite duration [s]")
    if duration is not None:
        t0 = 0.0 if t0 is None else t0
        d = _number(duration, "duration", "a finite duration >= 0 [s]")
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
    solver: str = "osqp",
    *,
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
        solver: ``qpsolvers`` backend name.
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
            million: 2.8 hours at 1 kHz; a six-joint run peaks at about 2.6 kB of arrays per tick): a
            longer run is refused before anything is allocated.

    Raises:
        InputError: bad ``q0`` (names the joint and bounds), unknown frame, solver or solver option,
            non-positive ``dt`` or gains, ``gain * dt > 1``, more ticks than ``max_ticks``, a
            reference without the needed fields.
    """
    dt, latency, noise_std, seed = _check_track_args(dt, latency, noise_std, seed, gains, gain_overrides)
    solver_options = check_solver_options(solver_options)
    overrides: dict[str, Any] = gain_overrides  # numbers (checked above); DifferentialIK checks the names
    ik = DifferentialIK(robot, solver=solver, frame=frame, position=position, gains=gains,
                        solver_options=solver_options, on_failure=on_failure, **overrides)  # fmt: skip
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
    t0, t1 = reference_horizon(reference, duration)
    ticks = (t1 - t0) / dt + 1.0
    if ticks > max_ticks:
        raise InputError(
            f"dt = {dt:.6g} s over the {t1 - t0:.6g} s horizon makes {ticks:.4g} ticks, more than "
            f"max_ticks = {max_ticks} (some {ticks * 2.6e-6:.3g} GB of arrays); raise dt, shorten the run "
            "with duration=, or pass a larger max_ticks=",
            item="dt",
        )
    n = math.floor((t1 - t0) / dt + 1e-9) + 1
    ts = np.minimum(t0 + dt * np.arange(n), t1)
    ref = sample_reference(reference, ts)
    if position == "follow" and ref.position is None:
        raise InputError(
            "position='follow' needs a reference with 'position'; this one has none", item="reference"
        )
    follow = ref.position is not None and position in ("auto", "follow")
    track_pos = position != "free"

    notes: list[str] = []
    first = _Sample(ref, 0)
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
    p_start = ik.tool_pose(q)[1]
    hold = p_start.copy()

    # per-tick reference arrays, with the mid-step feed-forward folded in
    R_ref = ref.rotation
    w_ff = ref.angular_velocity if ref.angular_acceleration is None else (
        ref.angular_velocity + 0.5 * dt * ref.angular_acceleration)  # fmt: skip
    if follow:
        p_ref = ref.position
        lv = np.zeros((n, 3)) if ref.linear_velocity is None else ref.linear_velocity
        v_ff = lv if ref.linear_acceleration is None else lv + 0.5 * dt * ref.linear_acceleration
    else:
        p_ref = np.broadcast_to(hold, (n, 3)).copy()
        v_ff = np.zeros((n, 3))
    p_ref = np.ascontiguousarray(p_ref)
    v_ff = np.ascontiguousarray(v_ff)
    if not track_pos:
        mode = "free"
    else:
        mode = "follow" if follow else "hold"

    nv, nq = ik.nv, ik.nq
    model, data, fid = ik.model, ik.data, ik.frame_id
    par = ik._params(ik.gains, dt=dt, track_pos=track_pos)
    lims = ik._lims
    q_post = ik.q_posture
    H, c, lb, ub = ik._H, ik._c, ik._lb, ik._ub
    backend_solve = ik._backend.solve
    backend_reset = ik._backend.reset
    log_R = np.zeros((n, 3, 3))
    log_p = np.zeros((n, 3))
    log_J = np.zeros((n, 6, nv))
    log_err = np.zeros((n, 2))
    log_q = np.zeros((n, nq))
    cmd = np.zeros((n, nv))  # commands computed at each tick
    solve_time = np.zeros(n)
    fallback = np.zeros(n, dtype=bool)
    noise = np.random.default_rng(seed).normal(0.0, noise_std, size=(n, nq)) if noise_std > 0 else None
    zero_v = np.zeros(nv)
    v_prev = zero_v
    raise_on_fail = on_failure == "raise"
    LWA = pin.LOCAL_WORLD_ALIGNED
    computeFrameJacobian = pin.computeFrameJacobian
    forwardKinematics = pin.forwardKinematics
    getFrameClassicalAcceleration = pin.getFrameClassicalAcceleration
    integrate = pin.integrate
    chunk = 1000
    for start in range(0, n, chunk):
        for k in range(start, min(n, start + chunk)):
            tic = clock()
            qm = q if noise is None else q + noise[k]
            J = computeFrameJacobian(model, data, qm, fid, LWA)
            M = data.oMf[fid]
            forwardKinematics(model, data, qm, v_prev, zero_v)
            drift = getFrameClassicalAcceleration(model, data, fid, LWA).vector
            _assemble(J, M.rotation, M.translation, R_ref, w_ff, p_ref, v_ff, k, drift, qm, v_prev, q_post,
                      lims, par, H, c, lb, ub, log_q, log_R, log_p, log_J, log_err, k)  # fmt: skip
            if noise is not None:
                log_q[k] = q  # the true configuration (the kernel logged the measured one)
            x, status = backend_solve(H, c, lb, ub)
            if x is None or not _accept(x, lb, ub, cmd, k):
                if x is None:
                    _accept(zero_v, lb, ub, cmd, k)
                fallback[k] = True
                backend_reset()  # the next tick starts from a fresh solver state
                if raise_on_fail:
                    raise QPSolveError(
                        f"QP solver '{ik.solver}' failed at t = {ts[k]:.6g} s: {status}",
                        problem=qpsolvers.Problem(P=H.copy(), q=c.copy(), lb=lb.copy(), ub=ub.copy()),
                        solver=ik.solver,
                        status=status,
                    )
            v_prev = cmd[k]
            if k >= latency:
                q = integrate(model, q, cmd[k - latency] * dt)
            solve_time[k] = clock() - tic
        if progress is not None:
            progress(min(n, start + chunk), n)

    applied = np.zeros((n, nv))
    applied[latency:] = cmd[: n - latency] if latency else cmd
    if noise is not None:  # the logs above hold the measured pose: recompute the true one
        for k in range(n):
            log_J[k] = computeFrameJacobian(model, data, log_q[k], fid, LWA)
            M = data.oMf[fid]
            log_R[k] = M.rotation
            log_p[k] = M.translation
        err_R = np.einsum("nji,njk->nik", log_R, R_ref)
        log_err[:, 0] = [np.linalg.norm(pin.log3(E)) for E in err_R]
        log_err[:, 1] = np.linalg.norm(p_ref - log_p, axis=1)
    if not track_pos:
        log_err[:, 1] = np.linalg.norm(p_ref - log_p, axis=1)
    omega = np.einsum("nij,nj->ni", log_J[:, 3:, :], applied)
    rows = log_J if track_pos else log_J[:, 3:, :]
    JJt = np.einsum("nia,nja->nij", rows, rows)
    manip = np.sqrt(np.maximum(np.linalg.det(JJt), 0.0))
    options = {
        "latency": latency,
        "noise_std": noise_std,
        "seed": seed,
        "gains": asdict(ik.gains),
        "solver_options": {k: v for k, v in ik.solver_options.items() if _jsonable(v)},
        "q0": None if q0 is None else [float(x) for x in np.asarray(q0, dtype=float)],
    }
    return TrackingResult(
        t=ts,
        q=log_q,
        v=applied,
        rotation=log_R,
        position=log_p,
        reference_rotation=R_ref,
        reference_position=p_ref,
        reference_angular_velocity=ref.angular_velocity,
        angular_velocity=omega,
        orientation_error=log_err[:, 0].copy(),
        position_error=log_err[:, 1].copy(),
        angular_velocity_error=np.linalg.norm(omega - ref.angular_velocity, axis=1),
        manipulability=manip,
        solve_time=solve_time,
        fallback=fallback,
        position_lower=np.asarray(robot.position_lower, dtype=float),
        position_upper=np.asarray(robot.position_upper, dtype=float),
        velocity_limit=np.asarray(robot.velocity_limit, dtype=float),
        acceleration_limit=np.asarray(robot.acceleration_limit, dtype=float),
        robot_name=str(getattr(robot, "name", "")),
        tool_frame=ik.frame,
        solver=ik.solver,
        position_mode=mode,
        dt=dt,
        joint_names=tuple(robot.joint_names),
        initial_orientation_error=float(log_err[0, 0]),
        initial_position_error=float(log_err[0, 1]) if track_pos else 0.0,
        notes=tuple(notes),
        options=options,
    )


def _number(value: Any, name: str, what: str) -> float:
    """``value`` as a float when it is a finite real number (not bool, text or complex; a 0-d array of
    one counts), else an InputError naming ``name``."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        value = value.item()
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise InputError(f"{name} must be {what}, got {value!r} ({type(value).__name__})", item=name)
    try:
        x = float(value)
    except OverflowError:
        raise InputError(f"{name} must be {what}, got {value!r}: too large for a float", item=name) from None
    if not math.isfinite(x):
        raise InputError(f"{name} must be {what}, got {value!r}", item=name)
    return x


def _check_track_args(
    dt: Any, latency: Any, noise_std: Any, seed: Any, gains: Any, overrides: dict[str, Any]
) -> tuple[float, int, float, int | None]:
    """The argument checks of :func:`track`, all before any work (types, then ranges)."""
    from planner.ik import IKGains

    dt = _number(dt, "dt", "finite and positive [s]")
    if dt <= 0:
        raise InputError(f"dt must be finite and positive [s], got {dt!r}", item="dt")
    if isinstance(latency, (bool, np.bool_)) or not isinstance(latency, (int, np.integer)) or latency < 0:
        raise InputError(f"latency must be a whole number of ticks >= 0, got {latency!r}", item="latency")
    noise_std = _number(noise_std, "noise_std", "finite and >= 0 [rad]")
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
        _number(value, key, "a finite number")
    return dt, int(latency), noise_std, None if seed is None else int(seed)


# value rules of the QP settings that any backend may take (OSQP, DAQP, qpsolvers' keywords), by name:
# (kind, lower bound, lower bound included); other names get the generic rule (a bool, text or a finite
# number) and the backend's own name check
_SETTING_RULES: dict[str, tuple[str, float, bool]] = {
    **{k: ("real", 0.0, False) for k in ("rho", "sigma", "pivot_tol", "rho_soft", "delta")},
    **{k: ("real", 0.0, True) for k in ("eps_abs", "eps_rel", "eps_prim_inf", "eps_dual_inf", "time_limit",
                                         "primal_tol", "dual_tol", "zero_tol", "progress_tol", "eps",
                                         "abstol", "reltol", "feastol", "tol")},
    **{k: ("int", 1.0, True) for k in ("max_iter", "maxiter", "iter_limit", "cycle_tol",
                                       "polish_refine_iter")},
    **{k: ("int", 0.0, True) for k in ("scaling", "check_termination", "adaptive_rho_interval")},
    "alpha": ("real", 0.0, False),
}  # fmt: skip


def check_solver_options(options: Any) -> dict[str, Any]:
    """``solver_options`` checked by value for every backend: a dict of text keys whose values are bools,
    text or finite numbers, with the known settings in range (``rho``, ``sigma`` > 0, ``max_iter`` a
    whole number >= 1, tolerances >= 0, ``alpha`` in (0, 2)). Names are the backend's to check."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise InputError(
            f"solver_options must be a dict of solver settings, got {type(options).__name__}",
            item="solver_options",
        )
    for key, value in options.items():
        item = f"solver_options[{key!r}]"
        if not isinstance(key, str):
            raise InputError(f"solver_options keys must be setting names (text), got {key!r}", item=item)
        if key not in _SETTING_RULES and isinstance(value, (bool, np.bool_, str)):
            continue
        x = _number(
            value, item, "a finite number" if key in _SETTING_RULES else "a bool, text or a finite number"
        )
        kind, low, closed = _SETTING_RULES.get(key, ("real", -math.inf, True))
        ok = (x >= low if closed else x > low) and (kind != "int" or x == int(x))
        if key == "alpha":
            ok = ok and x < 2.0
        if not ok:
            want = "a whole number" if kind == "int" else "a number"
            bound = f"{'>=' if closed else '>'} {low:g}" + (" and < 2" if key == "alpha" else "")
            raise InputError(f"{item} must be {want} {bound}, got {value!r}", item=item)
    return options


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
