"""``planner.retime``: time-optimal retiming of a reference under joint and task-space limits.

The steps (math in the modules named):

1. the geometric path in the path parameter ``s`` = the reference's own time, with its exact
   derivatives (:mod:`planner.retiming.path`);
2. the joint path ``q(s)`` by static IK along the grid and its exact derivatives ``q_s``, ``q_ss``
   from differential kinematics (:mod:`planner.retiming.joint_path`);
3. the time-optimal law by TOPP-RA with the robot's joint velocity and acceleration limits and the
   given tool limits as second-order rows (:mod:`planner.retiming.constraints`,
   :mod:`planner.retiming.topp`);
4. with ``max_jerk``, the TOPP-RA law smoothed by a moving average and slowed down uniformly, the
   window chosen to minimize the duration with every limit and the jerk bound held
   (:mod:`planner.retiming.timelaw`);
5. a :class:`~planner.retiming.reference.RetimedReference` with exact rates on the new law, and the
   usage of every limit along it (:mod:`planner.retiming.usage`).
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace
from typing import Any

import numpy as np

from planner.errors import InputError
from planner.retiming.constraints import Limits, build_rows
from planner.retiming.joint_path import JointPath, solve_joint_path
from planner.retiming.path import GeometricPath, path_grid, sample_path
from planner.retiming.reference import RetimedReference
from planner.retiming.timelaw import SmoothedLaw, TOPPLaw
from planner.retiming.topp import solve_topp
from planner.retiming.usage import LimitUsage, limit_usage

__all__ = ["DEFAULT_GRID_POINTS", "limit_usage_of", "retime", "stretch_factor", "uniform_scale"]

#: default number of grid points along the path
DEFAULT_GRID_POINTS = 150
#: samples of the law for the usage figures (and the jerk-window search)
USAGE_SAMPLES = 2000
_JERK_WINDOWS = 25  # windows tried by the jerk-limited search (log-spaced), then 10 around the best
_SEARCH_SAMPLES = 1000  # samples of each candidate law in that search
_REST = 1e-9  # relative path speed below which an end is at rest whatever sdot is
_REPAIRS = 4  # re-solves of the TOPP-RA law with tighter speed bounds where it exceeds a limit
_MARGIN = 2e-4  # the repaired law's target usage is 1 - _MARGIN (sampled)


def _as_number(name: str, value: Any, expected: str) -> float:
    """``value`` as a float if it is a real number (not a bool or a string: no silent conversion)."""
    if isinstance(value, (bool, np.bool_, str, bytes)) or not isinstance(
        value, (int, float, np.integer, np.floating)
    ):
        raise InputError(f"{name} must be {expected}, got {value!r} ({type(value).__name__})", item=name)
    return float(value)


def _check_limit(name: str, value: Any) -> float | None:
    if value is None:
        return None
    v = _as_number(name, value, "a positive number or None")
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{name} must be finite and positive, got {value!r}", item=name)
    return v


def _check_speed(name: str, value: Any) -> float | None:
    if value is None:
        return None
    v = _as_number(name, value, "a number >= 0 or None")
    if not (math.isfinite(v) and v >= 0):
        raise InputError(f"{name} must be finite and >= 0 (path speed, 1 = the original pace), got "
                         f"{value!r}", item=name)  # fmt: skip
    return v


def _start_configuration(robot: Any, reference: Any, s0: float, q0: Any, frame: str | None, follow: bool):
    """The start configuration, the held position or None, and the frame id (as :func:`planner.track`
    finds them)."""
    from planner.ik import DifferentialIK
    from planner.validation.tracking import sample_reference

    ik = DifferentialIK(robot, frame=frame, position="auto" if follow else "hold")
    first = sample_reference(reference, np.array([s0]))
    sample = SimpleNamespace(**{k: None if v is None else v[0] for k, v in vars(first).items()})
    if q0 is None:
        static = ik.solve_static(robot.q_home, sample)
        if not static.converged:
            raise InputError(
                f"the start pose is out of reach at s = {s0:.6g} (t = {s0:.6g} s on the original "
                f"reference): the static IK from the home posture stopped at {static.orientation_error:.3g} "
                f"rad, {static.position_error:.3g} m",
                item=f"s = {s0:.6g}",
            )
        q = static.q
    else:
        q = robot.check_configuration(q0, name="q0")
    held = None if (follow and first.position is not None) else ik.tool_pose(q)[1]
    return np.array(q, dtype=float), held, ik.frame_id


def _end_speeds(joints: JointPath, given: tuple[float | None, float | None], jerk: bool):
    """``x`` at the ends: given, free (None) at a rest end where the path speed vanishes, else 0."""
    scale = max(1.0, float(np.abs(joints.q_s).max()))
    out: list[float | None] = []
    for k, speed in zip((0, -1), given, strict=True):
        if speed is not None:
            out.append(speed * speed)
        elif float(np.abs(joints.q_s[k]).max()) <= _REST * scale and not jerk:
            out.append(None)
        else:
            out.append(0.0)
    return out[0], out[1]


def _peaks(usage: LimitUsage) -> tuple[float, float, float]:
    """Peak usage of the velocity-type, acceleration-type and jerk limits."""
    groups: list[float] = [0.0, 0.0, 0.0]
    for name, u in usage.usage.items():
        g = 2 if name.endswith("jerk") else 1 if name.endswith("acceleration") else 0
        groups[g] = max(groups[g], float(u.max()))
    return groups[0], groups[1], groups[2]


def _jerk_limited(base: TOPPLaw, reference, path: GeometricPath, joints: JointPath, limits: Limits, names):
    """The moving average of ``base`` with the window and slow-down that minimize the duration."""
    T = base.duration

    def cost(w: float) -> tuple[float, float, float]:
        law = SmoothedLaw(base, w, 1.0)
        t = np.linspace(0.0, law.duration, _SEARCH_SAMPLES)
        lam = stretch_factor(limit_usage(law, path, joints, limits, t, names, 0.0, reference=reference))
        return lam * (T + w), w, lam

    windows = np.geomspace(1e-3 * T, 0.5 * T, _JERK_WINDOWS)
    best = min(cost(float(w)) for w in windows)
    ratio = windows[1] / windows[0]
    best = min([best, *(cost(float(w)) for w in np.geomspace(best[1] / ratio, best[1] * ratio, 10))])
    return SmoothedLaw(base, best[1], best[2])


def _check_robot(robot: Any) -> None:
    """Refuse what is not a robot definition (a :class:`robots.Robot`: model, limits, home posture)."""
    needed = ("model", "velocity_limit", "acceleration_limit", "q_home", "joint_names")
    missing = [n for n in needed if not hasattr(robot, n)]
    if missing:
        raise InputError(
            f"robot must be a robots.Robot (e.g. robots.load('ur5')), got {type(robot).__name__} without "
            f"{', '.join(repr(n) for n in missing)}",
            item="robot",
        )


def _check_reference(reference: Any) -> None:
    """Refuse a waypoint set (it has no time law yet: the usual slip of passing the file's content) and a
    reference without exact rates (no path derivatives)."""
    if hasattr(reference, "rotations") and hasattr(reference, "frame") and not hasattr(reference, "sample"):
        raise InputError(
            f"the reference is a {type(reference).__name__} (waypoints, no trajectory): build one first, "
            "e.g. planner.reference_for_robot(waypoints, robot)",
            item="reference",
        )
    from planner.validation.tracking import reference_horizon

    t0, _ = reference_horizon(reference)  # refuses what has no sample(t)
    first = reference.sample(t0)
    for name in ("angular_velocity", "angular_acceleration"):
        if getattr(first, name, None) is None:
            raise InputError(
                f"the reference {type(reference).__name__} gives no {name!r}: retiming needs the exact "
                "first and second derivatives of its geometric path (omega_s = omega_ref, omega_ss = "
                "alpha_ref)",
                item="reference",
            )


def _topp_within_limits(reference, path: GeometricPath, joints: JointPath, limits: Limits, names, x_ends):
    """The TOPP-RA law, re-solved with tighter speed bounds where it exceeds a limit between grid points.

    The rows hold at the grid points only; inside an interval ``x`` is linear in ``s`` while the path's
    rates are not, so where they change fast over one interval (near a rest end whose acceleration
    vanishes too, up to 3.7 % over on a quintic rotation) the law overshoots. For each interval where
    the law's usage ``u`` (sampled, :func:`limit_usage`) exceeds 1, the bound on ``x`` at both its
    points becomes ``x f`` with ``f = 1/u`` for an acceleration limit (``b x + a u`` scales with ``x``
    when both ends do) and ``1/u^2`` for a velocity limit; up to :data:`_REPAIRS` times. A given end
    speed is kept (the bound at that end is not tightened).
    """
    s = path.s
    limits = dataclasses.replace(limits, jerk=None)  # the TOPP-RA law's jerk is the smoothing's job
    rows = build_rows(path, joints, limits)
    x_start, x_end = x_ends
    law = TOPPLaw(s, solve_topp(s, rows, x_start=x_start, x_end=x_end)[0])
    for _ in range(_REPAIRS):
        t = np.linspace(0.0, law.duration, USAGE_SAMPLES)
        usage = limit_usage(law, path, joints, limits, t, names, reference=reference)
        f = np.ones(usage.t.shape[0])
        for name, u in usage.usage.items():
            power = 2.0 if name.endswith("velocity") else 1.0
            f = np.minimum(f, (1.0 - _MARGIN) / np.maximum(u, 1e-12) ** power)
        if f.min() >= 1.0 - 2.0 * _MARGIN:
            break
        k = np.clip(np.searchsorted(s, usage.s, side="right") - 1, 0, s.shape[0] - 2)
        x_max = rows.x_max.copy()
        x = law.sdot**2
        for i, fi in zip(k[f < 1.0], f[f < 1.0], strict=True):
            x_max[i] = min(x_max[i], x[i] * fi)
            x_max[i + 1] = min(x_max[i + 1], x[i + 1] * fi)
        for end, given in ((0, x_start), (-1, x_end)):
            if given is not None:  # a given end speed stays the caller's (its usage is reported)
                x_max[end] = rows.x_max[end]
        rows = dataclasses.replace(rows, x_max=x_max)
        law = TOPPLaw(s, solve_topp(s, rows, x_start=x_start, x_end=x_end)[0])
    return law


def _limits(robot: Any, scale: Any, w: Any, a: Any, v: Any, la: Any, jerk: Any) -> Limits:
    _check_robot(robot)
    k = _check_limit("joint_limit_scale", scale)
    if k is None or k > 1.0:
        raise InputError(f"joint_limit_scale must be in (0, 1], got {scale!r}", item="joint_limit_scale")
    return Limits(
        joint_velocity=np.asarray(robot.velocity_limit, dtype=float) * k,
        joint_acceleration=np.asarray(robot.acceleration_limit, dtype=float) * k**2,
        angular_velocity=_check_limit("max_angular_velocity", w),
        angular_acceleration=_check_limit("max_angular_acceleration", a),
        linear_velocity=_check_limit("max_linear_velocity", v),
        linear_acceleration=_check_limit("max_linear_acceleration", la),
        jerk=_check_limit("max_jerk", jerk),
    )


def _joint_path(robot, reference, grid_points, q0, frame, follow_position, min_manipulability):
    """The grid, the geometric path and the joint path of ``reference``."""
    _check_limit("min_manipulability", min_manipulability)
    _check_reference(reference)
    s = path_grid(reference, grid_points)
    q_start, held, frame_id = _start_configuration(robot, reference, float(s[0]), q0, frame,
                                                   bool(follow_position))  # fmt: skip
    path = sample_path(reference, s, held)
    joints = solve_joint_path(robot, frame_id, path, q_start, min_manipulability=min_manipulability)
    return s, path, joints


class _AsTimed:
    """The identity law ``s = s_0 + t`` (the reference as it is timed)."""

    def __init__(self, s0: float, duration: float) -> None:
        self.s0, self.duration = s0, duration

    def evaluate(self, t: np.ndarray):
        t = np.asarray(t, dtype=float)
        return self.s0 + t, np.ones_like(t), np.zeros_like(t), np.zeros_like(t)


def limit_usage_of(
    robot: Any,
    reference: Any,
    *,
    max_angular_velocity: float | None = None,
    max_angular_acceleration: float | None = None,
    max_linear_velocity: float | None = None,
    max_linear_acceleration: float | None = None,
    max_jerk: float | None = None,
    grid_points: int = DEFAULT_GRID_POINTS,
    q0: Any = None,
    frame: str | None = None,
    follow_position: bool = True,
    min_manipulability: float = 1e-3,
) -> LimitUsage:
    """The usage of the robot's joint limits and the given tool limits by ``reference`` as it is
    timed (its joint path on the same grid as :func:`retime`'s; same arguments and errors).

    A reference slowed down uniformly ``f`` times uses velocity limits ``1/f``, accelerations
    ``1/f^2`` and jerks ``1/f^3`` as much, so ``f = max(1, u_vel, sqrt(u_acc), cbrt(u_jerk))`` of the
    peaks makes it feasible.
    """
    limits = _limits(robot, 1.0, max_angular_velocity, max_angular_acceleration, max_linear_velocity,
                     max_linear_acceleration, max_jerk)  # fmt: skip
    s, path, joints = _joint_path(robot, reference, grid_points, q0, frame, follow_position,
                                  min_manipulability)  # fmt: skip
    law = _AsTimed(float(s[0]), float(s[-1] - s[0]))
    t = np.linspace(0.0, law.duration, USAGE_SAMPLES)
    names = tuple(robot.joint_names)
    return limit_usage(law, path, joints, limits, t, names, float(s[0]), reference=reference)


def uniform_scale(usage: LimitUsage) -> float:
    """The uniform time scale ``f`` (``> 0``; below 1: faster) at which the most used limit of
    ``usage`` is used exactly once: ``max(u_vel, sqrt(u_acc), cbrt(u_jerk))`` of the peaks."""
    pv, pa, pj = _peaks(usage)
    return max(pv, math.sqrt(pa), pj ** (1.0 / 3.0))


def stretch_factor(usage: LimitUsage) -> float:
    """The uniform slow-down ``f >= 1`` that brings every limit of ``usage`` within 1."""
    return max(1.0, uniform_scale(usage))


def retime(
    robot: Any,
    reference: Any,
    *,
    max_angular_velocity: float | None = None,
    max_angular_acceleration: float | None = None,
    max_linear_velocity: float | None = None,
    max_linear_acceleration: float | None = None,
    max_jerk: float | None = None,
    joint_limit_scale: float = 1.0,
    grid_points: int = DEFAULT_GRID_POINTS,
    start_speed: float | None = None,
    end_speed: float | None = None,
    q0: Any = None,
    frame: str | None = None,
    follow_position: bool = True,
    min_manipulability: float = 1e-3,
) -> RetimedReference:
    """Retime ``reference`` as fast as the robot's joint limits and the given tool limits allow.

    Args:
        robot: a :class:`robots.Robot` with 6 joints (joint velocity and acceleration limits always
            imposed).
        reference: a trackable reference with exact rates (``sample(t)`` with ``rotation``,
            ``angular_velocity``, ``angular_acceleration``; optionally the position and its rates).
        max_angular_velocity: tool angular speed bound ``|omega|`` [rad/s], world frame, or None.
        max_angular_acceleration: ``|alpha|`` [rad/s^2] (imposed within 0.995, see
            :mod:`planner.retiming.constraints`), or None.
        max_linear_velocity, max_linear_acceleration: tool origin ``|v|`` [m/s], ``|a|`` [m/s^2].
        max_jerk: bound [rad/s^3] on every joint's jerk and the tool's angular jerk; None: the TOPP-RA
            law (bang-bang path acceleration, unbounded jerk at its switches).
        joint_limit_scale: fraction in (0, 1] of the robot's joint velocity limits used (acceleration
            limits: its square), a margin for the tracker.
        grid_points: points of the path grid (about; each waypoint is one).
        start_speed, end_speed: path speed ``sdot`` at the ends (1 = the original reference's pace
            there), or None: rest (where the reference is at rest there, the tool is at rest whatever
            ``sdot`` is, and the end speed is left to the optimum).
        q0: start configuration [rad]; None: solved from ``robot.q_home`` as :func:`planner.track` does.
        frame: the tool frame (default ``robot.tool_frame``).
        follow_position: follow the reference's positions where it has them (False: hold the start).
        min_manipulability: lowest manipulability ``sqrt(det(J J^T))`` accepted along the path.

    Returns:
        a :class:`~planner.retiming.reference.RetimedReference`.

    Raises:
        InputError: a limit not finite and positive (names it); a path leaving the reachable set,
            the joint range (:class:`~planner.errors.LimitError`) or crossing a singularity
            (:class:`~planner.errors.SingularityError`), naming ``s`` (the time on the original
            reference) and the joint; a reference without exact rates.
        PlannerError: no time law satisfies the limits (names ``s``).
    """
    limits = _limits(robot, joint_limit_scale, max_angular_velocity, max_angular_acceleration,
                     max_linear_velocity, max_linear_acceleration, max_jerk)  # fmt: skip
    speeds = (_check_speed("start_speed", start_speed), _check_speed("end_speed", end_speed))
    s, path, joints = _joint_path(robot, reference, grid_points, q0, frame, follow_position,
                                  min_manipulability)  # fmt: skip
    names = tuple(robot.joint_names)
    x_ends = _end_speeds(joints, speeds, jerk=limits.jerk is not None)
    topp = _topp_within_limits(reference, path, joints, limits, names, x_ends)
    law = topp if limits.jerk is None else _jerk_limited(topp, reference, path, joints, limits, names)
    t = np.linspace(0.0, law.duration, USAGE_SAMPLES)
    usage = limit_usage(law, path, joints, limits, t, names, float(s[0]), reference=reference)
    return RetimedReference(
        reference,
        law,
        start_time=float(s[0]),
        original_duration=float(s[-1] - s[0]),
        joint_path=joints,
        geometric_path=path,
        limits=limits,
        usage=usage,
        has_position=path.follows_position,
        jerk_window=getattr(law, "w", 0.0),
        slowdown=getattr(law, "lam", 1.0),
    )
