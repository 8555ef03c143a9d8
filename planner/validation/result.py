"""The recorded run of a tracking loop and its verdict: :class:`TrackingResult` and :class:`Tolerances`.

All errors are measured on the true (noise-free) configuration:

- orientation error: geodesic angle ``|Log(R^T R_ref)|`` [rad];
- position error: ``|p_ref - p|`` [m] (the held start position when the reference has none);
- angular velocity error: ``|J_omega v - omega_ref|`` [rad/s];
- manipulability: Yoshikawa's ``sqrt(det(J J^T))`` of the task Jacobian (all six rows when the
  position is tracked, the three angular rows when it is free).

:meth:`TrackingResult.summary` checks a run against :class:`Tolerances`; ``save``/``load`` keep it in
``timeseries.npz``. The loop that records it is :func:`planner.validation.tracking.track`.
"""

from __future__ import annotations

import json
import math
import numbers
import os
import zipfile
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from planner._numbers import finite_real
from planner.errors import InputError
from planner.io.files import atomic_write

__all__ = ["Tolerances", "TrackingResult"]

_UNBOUNDED_OK = {"position_lower": -np.inf, "position_upper": np.inf}  # the value that means "no limit"
_BINDING = 1e-6  # a limit usage within this of 1.0 counts as the limit binding
_BINDING_MAX_JOINTS = 26  # joints recorded in the binding code (2 bits each in a float64)

_ARRAYS = (
    "t",
    "q",
    "v",
    "rotation",
    "position",
    "reference_rotation",
    "reference_position",
    "reference_angular_velocity",
    "angular_velocity",
    "orientation_error",
    "position_error",
    "angular_velocity_error",
    "manipulability",
    "solve_time",
    "fallback",
    "position_lower",
    "position_upper",
    "velocity_limit",
    "acceleration_limit",
)


@dataclass(frozen=True)
class Tolerances:
    """What a tracking run must achieve to pass (defaults stated here; every field can be set).

    Attributes:
        orientation_error_rms: RMS of the geodesic attitude error [rad] (default 1e-3, 0.057 deg).
        orientation_error_max: maximum attitude error [rad] (default 5e-3, 0.29 deg).
        position_error_max: maximum position error [m] (default 1e-3); not checked when the
            position is free.
        min_manipulability: lowest allowed Yoshikawa manipulability of the task Jacobian (default
            1e-3 for the six-row Jacobian in m and rad; the UR5's home posture has about 0.10).
            Below it the run passed close to a singularity.
        max_fallbacks: allowed number of ticks whose QP failed (default 0).
        settle_time: errors before ``t_0 + settle_time`` [s] are left out of the error checks
            (default 0: the run starts on the reference).
        limit_tolerance: relative slack on the joint limit checks (default 1e-9, rounding only).
    """

    orientation_error_rms: float = 1e-3
    orientation_error_max: float = 5e-3
    position_error_max: float = 1e-3
    min_manipulability: float = 1e-3
    max_fallbacks: int = 0
    settle_time: float = 0.0
    limit_tolerance: float = 1e-9

    def __post_init__(self) -> None:
        for f in fields(self):
            x = getattr(self, f.name)
            if not finite_real(x) or x < 0:
                raise InputError(f"tolerance {f.name} must be a finite number >= 0, got {x!r}", item=f.name)



def _readonly(a: np.ndarray) -> np.ndarray:
    """A read-only view (the caller's array keeps its own flags: it may still write to it)."""
    a = np.ascontiguousarray(a).view()
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class TrackingResult:
    """The recorded run of :func:`track` (arrays read-only; ``N`` ticks).

    Attributes:
        t: tick times [s], ``(N,)``.
        q: true joint positions [rad] at each tick, ``(N, nq)``.
        v: joint velocities applied over ``[t_k, t_k + dt]`` [rad/s], ``(N, nv)`` (the command of
            ``latency`` ticks earlier; zero before the first one arrives).
        rotation: achieved tool attitude (tool to world), ``(N, 3, 3)``.
        position: achieved tool position [m], world, ``(N, 3)``.
        reference_rotation: reference attitude, ``(N, 3, 3)``.
        reference_position: followed reference position, or the held one, [m], ``(N, 3)``.
        reference_angular_velocity: reference angular velocity [rad/s], world, ``(N, 3)``.
        angular_velocity: achieved tool angular velocity ``J_omega(q_k) v_k`` [rad/s], world, ``(N, 3)``:
            the rate at the start of each tick. ``v_k`` is held over the tick and aims at the reference
            rate of the tick's middle, so this leads the reference by about ``|alpha_ref| dt / 2``.
        orientation_error: geodesic angle between achieved and reference attitude [rad], ``(N,)``.
        position_error: ``|p_ref - p|`` [m], ``(N,)``.
        angular_velocity_error: ``|omega - omega_ref|`` [rad/s], ``(N,)``.
        manipulability: Yoshikawa manipulability of the task Jacobian, ``(N,)``.
        solve_time: time of each tick's control work [s], ``(N,)``: reading ``q``, kinematics, QP
            build and solve, and the integration step (wall time unless ``track(clock=...)``).
        fallback: ticks whose QP failed and got the decelerating fallback, bool ``(N,)``.
        position_lower, position_upper, velocity_limit, acceleration_limit: the robot's joint limits.
        robot_name, tool_frame, solver, position_mode: what ran.
        dt: control period [s].
        joint_names: joint names in velocity order.
        initial_orientation_error, initial_position_error: error at the start [rad], [m] (also the
            residual of the initial static solve when ``q0`` was not given).
        notes: what happened besides the numbers (e.g. the initial solve did not converge).
        options: the run's settings (gains, latency, noise, seed), JSON-serializable.
        binding: what bound each tick's command, from the solver's active set, ``(N,)`` (None when
            not recorded, e.g. a result saved by an older version): 2 bits per joint ``a`` at
            ``(code >> 2a) & 3``, 0 free, 1 acceleration, 2 velocity, 3 position limit (see
            :meth:`binding_ticks`).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    rotation: np.ndarray
    position: np.ndarray
    reference_rotation: np.ndarray
    reference_position: np.ndarray
    reference_angular_velocity: np.ndarray
    angular_velocity: np.ndarray
    orientation_error: np.ndarray
    position_error: np.ndarray
    angular_velocity_error: np.ndarray
    manipulability: np.ndarray
    solve_time: np.ndarray
    fallback: np.ndarray
    position_lower: np.ndarray
    position_upper: np.ndarray
    velocity_limit: np.ndarray
    acceleration_limit: np.ndarray
    robot_name: str
    tool_frame: str
    solver: str
    position_mode: str
    dt: float
    joint_names: tuple[str, ...]
    initial_orientation_error: float
    initial_position_error: float
    notes: tuple[str, ...] = ()
    options: dict[str, Any] = field(default_factory=dict)
    binding: np.ndarray | None = None
    clearance: Any = None  # planner.collision.clearance.Clearances, when the run avoided collisions

    def __post_init__(self) -> None:
        for name in _ARRAYS:
            object.__setattr__(self, name, _readonly(np.asarray(getattr(self, name))))
        if self.binding is not None:
            object.__setattr__(self, "binding", _readonly(np.asarray(self.binding, dtype=float)))

    def binding_ticks(self) -> dict[tuple[str, str], np.ndarray]:
        """``{(joint name, limit): tick indices}`` of the ticks where that joint's command sat at the
        bound set by that limit (``"acceleration"``, ``"velocity"``, ``"position"``), from the
        solver's active set; empty when not recorded."""
        if self.binding is None or not len(self):
            return {}
        code = self.binding.astype(np.int64)
        out: dict[tuple[str, str], np.ndarray] = {}
        for a in range(min(self.v.shape[1], _BINDING_MAX_JOINTS)):
            src = (code >> (2 * a)) & 3
            for s, what in ((1, "acceleration"), (2, "velocity"), (3, "position")):
                ticks = np.flatnonzero(src == s)
                if ticks.size:
                    out[(self._joint(a), what)] = ticks
        return out

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def duration(self) -> float:
        """Time covered [s]."""
        return float(self.t[-1] - self.t[0]) if len(self) else 0.0

    @property
    def position_tracked(self) -> bool:
        """Whether the position was controlled (held or followed) rather than free."""
        return self.position_mode != "free"

    def joint_acceleration(self) -> np.ndarray:
        """Joint accelerations between ticks ``(v_k - v_{k-1}) / dt`` [rad/s^2], ``(N, nv)``
        (the first row against the rest state before the run)."""
        prev = np.vstack([np.zeros((1, self.v.shape[1])), self.v[:-1]])
        return (self.v - prev) / self.dt

    def summary(self, tolerances: Tolerances | None = None) -> dict[str, Any]:
        """Figures of the run and the verdict against ``tolerances`` (default :class:`Tolerances`).

        Keys: ``orientation_error_rms``, ``orientation_error_max`` [rad], ``position_error_max`` [m],
        ``angular_velocity_error_max`` [rad/s], ``joint_position_limits_ok``,
        ``joint_velocity_limits_ok``, ``joint_acceleration_limits_ok`` (bool), the worst limit ratios
        (``*_limit_usage``: 1.0 means at the limit), ``min_manipulability``, ``solve_time_median``,
        ``solve_time_p99`` [s], ``fallbacks`` (count), ``initial_*_error``, ``ticks``, ``duration``,
        how the run ends (``final_joint_speed_max`` [rad/s], ``final_velocity_usage``,
        ``final_stop_time`` [s] to brake at the acceleration limits, ``stops_within_position_limits``),
        ``passed`` and ``reasons`` (empty when passed). A run with collision avoidance adds
        ``min_clearance`` [m], ``collision_free``, ``closest_pair``, ``closest_time`` [s],
        ``pair_clearances`` and a reason for each penetration or safety-distance violation
        (:meth:`planner.collision.clearance.Clearances.summary`).

        A violated joint limit's reason names the worst joint, the time and by how much. When an error
        exceeds its tolerance while a joint ran at its velocity or acceleration limit (usage within 1e-6
        of 1), a reason says which limit bound, for which joint and from when: the reference asks for
        more than the limits allow, the controller did not fail.
        """
        tol = tolerances or Tolerances()
        if not isinstance(tol, Tolerances):
            raise InputError(f"tolerances must be a Tolerances, got {type(tol).__name__}", item="tolerances")
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # NaN runs fail with a reason
            return self._summary(tol)

    def _summary(self, tol: Tolerances) -> dict[str, Any]:
        n = len(self)
        reasons: list[str] = []
        mask = self.t >= self.t[0] + tol.settle_time - 1e-12 if n else np.zeros(0, bool)
        if n and tol.settle_time > 0 and not tol.settle_time < self.duration:
            reasons.append(
                f"settle_time {tol.settle_time:g} s is at or past the end of the run ({self.duration:g} s): "
                "no error would be checked; the figures are over the whole run"
            )
            mask = np.ones(n, bool)
        reasons.extend(self._non_finite())
        oe = self.orientation_error[mask]
        pe = self.position_error[mask]
        s: dict[str, Any] = {}
        s["robot"] = self.robot_name
        s["tool_frame"] = self.tool_frame
        s["solver"] = self.solver
        s["position_mode"] = self.position_mode
        s["ticks"] = n
        s["dt"] = self.dt
        s["duration"] = self.duration
        s["orientation_error_rms"] = float(np.sqrt(np.mean(oe**2))) if oe.size else 0.0
        s["orientation_error_max"] = float(oe.max()) if oe.size else 0.0
        s["position_error_max"] = float(pe.max()) if pe.size else 0.0
        s["angular_velocity_error_max"] = float(self.angular_velocity_error.max()) if n else 0.0
        s["initial_orientation_error"] = float(self.initial_orientation_error)
        s["initial_position_error"] = float(self.initial_position_error)
        lt = tol.limit_tolerance
        lo, hi = self.position_lower, self.position_upper
        q_ok = bool(np.all(self.q >= lo - lt * np.maximum(1.0, np.abs(lo))) and
                    np.all(self.q <= hi + lt * np.maximum(1.0, np.abs(hi))))  # fmt: skip
        vel_usage = np.abs(self.v) / self.velocity_limit
        acc_usage = np.abs(self.joint_acceleration()) / self.acceleration_limit
        s["joint_position_limits_ok"] = q_ok
        s["joint_velocity_limits_ok"] = bool(np.all(vel_usage <= 1.0 + lt)) if n else True
        s["joint_acceleration_limits_ok"] = bool(np.all(acc_usage <= 1.0 + max(lt, 1e-9))) if n else True
        s["velocity_limit_usage"] = float(vel_usage.max()) if n else 0.0
        s["acceleration_limit_usage"] = float(acc_usage.max()) if n else 0.0
        span = hi - lo
        bounded = np.isfinite(span)  # joints without finite limits (continuous) have no margin
        room = np.minimum(self.q - lo, hi - self.q)
        margin = np.where(bounded, room / np.where(bounded, span, 1.0), np.inf)
        s["position_limit_margin_min"] = float(margin.min()) if n else 0.0
        s["min_manipulability"] = float(self.manipulability.min()) if n else 0.0
        s["solve_time_median"] = float(np.median(self.solve_time)) if n else 0.0
        s["solve_time_p99"] = float(np.percentile(self.solve_time, 99)) if n else 0.0
        s["fallbacks"] = int(np.count_nonzero(self.fallback))
        s.update(self._final_motion(reasons))
        if n == 0:
            reasons.append("empty run")
        if oe.size and s["orientation_error_rms"] > tol.orientation_error_rms:
            reasons.append(
                f"orientation error RMS {s['orientation_error_rms']:.3g} rad > tolerance "
                f"{tol.orientation_error_rms:.3g} rad"
            )
        if oe.size and s["orientation_error_max"] > tol.orientation_error_max:
            k = int(np.argmax(oe))
            reasons.append(
                f"orientation error max {s['orientation_error_max']:.3g} rad > tolerance "
                f"{tol.orientation_error_max:.3g} rad at t = {self.t[mask][k]:.4g} s"
            )
        if self.position_tracked and pe.size and s["position_error_max"] > tol.position_error_max:
            k = int(np.argmax(pe))
            reasons.append(
                f"position error max {s['position_error_max']:.3g} m > tolerance "
                f"{tol.position_error_max:.3g} m at t = {self.t[mask][k]:.4g} s"
            )
        if n and s["min_manipulability"] < tol.min_manipulability:
            k = int(np.argmin(self.manipulability))
            reasons.append(
                f"singular pass: manipulability {s['min_manipulability']:.3g} < "
                f"{tol.min_manipulability:.3g} at t = {self.t[k]:.4g} s"
            )
        if not q_ok:
            scale = lt * np.maximum(1.0, np.maximum(np.abs(lo), np.abs(hi)))
            excess = np.maximum(lo - self.q, self.q - hi)
            k, i = (int(x) for x in np.unravel_index(int(np.argmax(excess - scale)), excess.shape))
            side, bound = ("below its lower", lo[i]) if self.q[k, i] < lo[i] else ("above its upper", hi[i])
            from planner.checks import distinct_digits  # here: the PNG worker loads this module, not scipy

            shown = distinct_digits(self.q[k, i], bound)
            reasons.append(
                f"joint position limit violated: joint '{self._joint(i)}' at t = {self.t[k]:.4g} s is "
                f"{excess[k, i]:.3g} rad {side} limit ({shown[0]} vs {shown[1]} rad)"
            )
        acc = self.joint_acceleration() if n else np.zeros((0, 0))
        for key, what, usage, values, limit, unit in (
            ("joint_velocity_limits_ok", "velocity", vel_usage, self.v, self.velocity_limit, "rad/s"),
            ("joint_acceleration_limits_ok", "acceleration", acc_usage, acc, self.acceleration_limit,
             "rad/s^2"),
        ):  # fmt: skip
            if not s[key]:
                k, i = (int(x) for x in np.unravel_index(int(np.argmax(usage)), usage.shape))
                reasons.append(
                    f"joint {what} limit violated: joint '{self._joint(i)}' at t = {self.t[k]:.4g} s: "
                    f"|{values[k, i]:.6g}| {unit} > limit {limit[i]:.6g} {unit} ({usage[k, i]:.4g} of it)"
                )
        missed = any(r.startswith(("orientation error", "position error")) for r in reasons)
        off_start = self._off_start(tol)
        if missed and off_start:
            reasons.append(off_start)
        if missed and n:
            reasons.extend(self._binding_reasons(vel_usage, acc_usage, off_start=bool(off_start)))
        if s["fallbacks"] > tol.max_fallbacks:
            reasons.append(f"{s['fallbacks']} QP failures (fallback) > allowed {tol.max_fallbacks}")
        reasons.extend(self.notes)
        # --- collision verdict (planner.collision): clearances on the meshes, pair and time ---
        if self.clearance is not None:
            s.update(self.clearance.summary())
            reasons.extend(self.clearance.reasons())
        # --- end of the collision verdict ---
        s["passed"] = not reasons
        s["reasons"] = reasons
        s["tolerances"] = asdict(tol)
        return s

    def _final_motion(self, reasons: list[str]) -> dict[str, Any]:
        """How the run ends: the last command's speed, and whether the arm can still stop.

        After the last tick the joints move at ``v_N`` from ``q_end = q_N (+) v_N dt``. Braking at the
        acceleration limit ``a`` takes ``|v_N| / a`` [s] and ``v_N^2 / (2 a)`` [rad]; the run fails when
        that stopping distance leaves a joint's position limits (a reference that ends at speed is
        otherwise fine: its end rates may be given on purpose).
        """
        if not len(self):
            return {"final_joint_speed_max": 0.0, "final_velocity_usage": 0.0, "final_stop_time": 0.0,
                    "stops_within_position_limits": True}  # fmt: skip
        v = self.v[-1]
        if self.q.shape[1] != v.shape[0]:  # joints whose configuration is not one angle (continuous)
            return {"final_joint_speed_max": float(np.max(np.abs(v))),
                    "final_velocity_usage": float(np.max(np.abs(v) / self.velocity_limit)),
                    "final_stop_time": float(np.max(np.abs(v) / self.acceleration_limit)),
                    "stops_within_position_limits": True}  # fmt: skip
        q_end = self.q[-1] + v * self.dt
        brake = v * v / (2.0 * self.acceleration_limit)
        stop = q_end + np.sign(v) * brake
        room = np.where(v >= 0, self.position_upper - q_end, q_end - self.position_lower)
        short = brake - np.maximum(room, 0.0)
        ok = bool(np.all((stop >= self.position_lower) & (stop <= self.position_upper)))
        if not ok:
            i = int(np.argmax(short))
            reasons.append(
                f"the arm cannot stop within its position limits after the run: joint '{self._joint(i)}' "
                f"ends at {v[i]:.6g} rad/s and needs {brake[i]:.6g} rad to stop at "
                f"{self.acceleration_limit[i]:.6g} rad/s^2, but has {max(room[i], 0.0):.6g} rad"
            )
        return {
            "final_joint_speed_max": float(np.max(np.abs(v))),
            "final_velocity_usage": float(np.max(np.abs(v) / self.velocity_limit)),
            "final_stop_time": float(np.max(np.abs(v) / self.acceleration_limit)),
            "stops_within_position_limits": ok,
        }

    def _off_start(self, tol: Tolerances) -> str:
        """A reason when the run started off the reference (a given ``q0`` away from the first
        waypoint): then the errors come from the start, not from the reference or the controller."""
        what = []
        if self.initial_orientation_error > tol.orientation_error_max:
            what.append(
                f"{self.initial_orientation_error:.3g} rad (tolerance {tol.orientation_error_max:.3g})"
            )
        if self.position_tracked and self.initial_position_error > tol.position_error_max:
            what.append(f"{self.initial_position_error:.3g} m (tolerance {tol.position_error_max:.3g})")
        if not what:
            return ""
        given = self.options.get("q0") is not None
        cause = ("the given q0 does not put the tool on the first waypoint" if given else
                 "the start solved from the home posture did not reach the first waypoint")  # fmt: skip
        return f"the run started off the reference by {' and '.join(what)}: {cause}"

    def _non_finite(self) -> list[str]:
        """One reason per recorded array holding NaN or inf (a NaN compares false with every tolerance,
        so it would otherwise pass); the position limits may be infinite (an unbounded joint)."""
        reasons = []
        for name in _ARRAYS:
            a = getattr(self, name)
            if a.dtype.kind != "f" or a.size == 0:
                continue
            # a joint without a position limit (a continuous joint) has -inf / +inf bounds: only NaN there
            ok = np.isfinite(a) | (a == _UNBOUNDED_OK.get(name, np.nan))
            bad = ~ok.reshape(a.shape[0], -1).all(axis=1) if a.ndim else ~ok
            if np.any(bad):
                count = int(np.count_nonzero(bad))
                k = int(np.argmax(bad))
                at = ""
                if a.shape[:1] == self.t.shape and k < len(self) and np.isfinite(self.t[k]):
                    at = f", first at t = {self.t[k]:.6g} s"
                reasons.append(
                    f"{name} is not finite ({count} of {a.shape[0]} rows{at}): the run is not checked"
                )
        return reasons

    def _joint(self, i: int) -> str:
        return self.joint_names[i] if i < len(self.joint_names) else str(i)

    def _binding_reasons(self, vel_usage: np.ndarray, acc_usage: np.ndarray, *,
                         off_start: bool = False) -> list[str]:  # fmt: skip
        """Why the errors were missed while a limit held the command: from the solver's active set
        (:meth:`binding_ticks`: the limit bound longest per kind, position limits included), or, for a
        result without it, from the joints whose usage reached 1 (within 1e-6)."""
        n = len(self)
        out: list[str] = []
        why = ("the arm was catching up from the off-reference start" if off_start else
               "the reference asks for more than the joint limits allow")  # fmt: skip
        bound = self.binding_ticks()
        if self.binding is not None:
            for what in ("position", "velocity", "acceleration"):
                cands = [(ticks.size, joint, ticks) for (joint, w), ticks in bound.items() if w == what]
                if not cands:
                    continue
                count, joint, ticks = max(cands, key=lambda c: c[0])
                i = self.joint_names.index(joint) if joint in self.joint_names else int(joint)
                text = {"position": f"[{self.position_lower[i]:.6g}, {self.position_upper[i]:.6g}] rad",
                         "velocity": f"{self.velocity_limit[i]:.6g} rad/s",
                         "acceleration": f"{self.acceleration_limit[i]:.6g} rad/s^2"}[what]  # fmt: skip
                out.append(
                    f"joint {what} limit binding: joint '{joint}' held at its {what} limit {text} at t = "
                    f"{self.t[ticks[0]]:.4g} s and on {count} of {n} ticks ({count / n:.0%}, from the "
                    "solver's active set): " + why
                )
            return out
        for what, usage, limit, unit in (
            ("velocity", vel_usage, self.velocity_limit, "rad/s"),
            ("acceleration", acc_usage, self.acceleration_limit, "rad/s^2"),
        ):
            at = usage >= 1.0 - _BINDING
            if at.any():
                kb = int(np.flatnonzero(at.any(axis=1))[0])
                ib = int(np.argmax(usage[kb]))
                out.append(
                    f"joint {what} limit binding: joint '{self._joint(ib)}' reached its limit "
                    f"{limit[ib]:.6g} {unit} at t = {self.t[kb]:.4g} s ({int(at.any(axis=1).sum())} "
                    "ticks at a limit): " + why
                )
        return out

    @property
    def passed(self) -> bool:
        """Whether the run is within the default :class:`Tolerances`."""
        return bool(self.summary()["passed"])

    def export(
        self,
        out_dir: str | os.PathLike[str],
        formats: Any = None,
        *,
        tolerances: Tolerances | None = None,
        force: bool = False,
        **options: Any,
    ) -> dict[str, Path]:
        """Write ``joint_trajectory.csv``, ``trajectory.mcap``, ``program.script`` into ``out_dir``.

        A thin call of :func:`planner.io.exports.export` (``formats``: ``"csv"``, ``"rosbag"``,
        ``"urscript"``, default all that apply; a run that did not pass is refused unless ``force``;
        ``urscript_period``, ``start_time_ns``: see there); returns ``{format: path}``.
        """
        from planner.io import exports

        return exports.export(self, out_dir, formats, tolerances=tolerances, force=force, **options)

    # ----------------------------------------------------------------------------------------------
    def _meta(self) -> dict[str, Any]:
        return {
            "robot_name": self.robot_name,
            "tool_frame": self.tool_frame,
            "solver": self.solver,
            "position_mode": self.position_mode,
            "dt": self.dt,
            "joint_names": list(self.joint_names),
            "initial_orientation_error": self.initial_orientation_error,
            "initial_position_error": self.initial_position_error,
            "notes": list(self.notes),
            "options": self.options,
            "clearance": None if self.clearance is None else self.clearance.to_dict(),
        }

    def save(self, directory: str | os.PathLike[str]) -> Path:
        """Write the time series and metadata to ``directory/timeseries.npz`` (atomically); returns it."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        arrays = {name: np.asarray(getattr(self, name)) for name in _ARRAYS}
        if self.binding is not None:
            arrays["binding"] = np.asarray(self.binding)
        arrays["meta_json"] = np.array(json.dumps(self._meta()))
        path = d / "timeseries.npz"

        atomic_write(path, lambda fh: _write_npz(fh, arrays), binary=True)
        return path

    @classmethod
    def load(cls, directory: str | os.PathLike[str]) -> TrackingResult:
        """Read a result written by :meth:`save` (``directory/timeseries.npz``, or that file's path)."""
        p = Path(directory)
        path = p if p.suffix == ".npz" else p / "timeseries.npz"
        if not path.is_file():
            raise InputError(f"no saved tracking result at {path}", item=str(path))
        if not zipfile.is_zipfile(path):  # np.load would try it as a pickle and say so, misleadingly
            raise InputError(f"{path} is not a saved tracking result: not an .npz (zip) archive, as "
                             "TrackingResult.save writes", item=str(path))  # fmt: skip
        _check_archive(path)
        try:
            z = np.load(path, allow_pickle=False)
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise InputError(f"{path} is not a saved tracking result: unreadable .npz archive ({exc})",
                             item=str(path)) from None  # fmt: skip
        with z:
            try:
                arrays: dict[str, Any] = {n: np.array(z[n]) for n in _ARRAYS}
                if "binding" in z.files:
                    arrays["binding"] = np.array(z["binding"])
                meta_text = str(z["meta_json"])
            except (OSError, ValueError, EOFError, KeyError, TypeError, zipfile.BadZipFile) as exc:
                raise InputError(f"{path} is not a saved tracking result (unreadable or damaged: "
                                 f"{type(exc).__name__}: {exc})", item=str(path)) from None  # fmt: skip
        return cls(**arrays, **_check_meta(path, meta_text, arrays))


# ------------------------------------------------------------------------------------- archive checks

MAX_LOAD_TICKS = 100_000_000
"""Most ticks :meth:`TrackingResult.load` accepts (ten times ``track``'s default cap)."""

MAX_LOAD_JOINTS = 1000
"""Most joints :meth:`TrackingResult.load` accepts."""

# expected shape of each array: "N" ticks, "q"/"v" joint counts, digits literal
_SHAPES: dict[str, tuple[Any, ...]] = {
    "t": ("N",), "q": ("N", "q"), "v": ("N", "v"), "rotation": ("N", 3, 3), "position": ("N", 3),
    "reference_rotation": ("N", 3, 3), "reference_position": ("N", 3),
    "reference_angular_velocity": ("N", 3), "angular_velocity": ("N", 3), "orientation_error": ("N",),
    "position_error": ("N",), "angular_velocity_error": ("N",), "manipulability": ("N",),
    "solve_time": ("N",), "fallback": ("N",), "position_lower": ("q",), "position_upper": ("q",),
    "velocity_limit": ("v",), "acceleration_limit": ("v",),
}  # fmt: skip


def _write_npz(fh: Any, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez_compressed(fh, **arrays)`` at zlib level 1 instead of numpy's default 6: the same
    archive for ``np.load`` (deflated ``<name>.npy`` members), 1% larger on a run's float time series,
    in half the time (68 against 147 ms for the demo's 3 MB, measured)."""
    with zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for name, value in arrays.items():
            with zf.open(f"{name}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)


def _bad(path: Path, why: str) -> InputError:
    return InputError(f"{path} is not a saved tracking result: {why}", item=str(path))


def _headers(path: Path) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Shape and dtype of each member, from the .npy headers alone; a header whose data size does not
    match the member's stored size is refused before any array is allocated."""
    out: dict[str, tuple[tuple[int, ...], np.dtype]] = {}
    try:
        with zipfile.ZipFile(path) as zf:
            for info in zf.infolist():
                name = info.filename.removesuffix(".npy")
                if name not in _SHAPES and name not in ("meta_json", "binding"):
                    continue
                with zf.open(info) as fh:
                    version = np.lib.format.read_magic(fh)
                    if version == (1, 0):
                        shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
                    elif version == (2, 0):
                        shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
                    else:
                        raise _bad(path, f"{name}: unsupported .npy version {version}")
                    header_len = fh.tell()
                if dtype.hasobject:
                    raise _bad(path, f"{name}: object arrays are not read (they would need pickle)")
                nbytes = math.prod(shape) * dtype.itemsize
                if nbytes != info.file_size - header_len:
                    stored = info.file_size - header_len
                    claim = f"shape {shape} of {dtype} ({nbytes} bytes)"
                    raise _bad(
                        path, f"{name}: its header claims {claim} but the archive stores {stored} bytes"
                    )
                out[name] = (tuple(shape), dtype)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, RuntimeError) as exc:
        if isinstance(exc, InputError):
            raise
        raise _bad(path, f"unreadable .npz archive ({type(exc).__name__}: {exc})") from None
    return out


def _check_archive(path: Path) -> None:
    """Members, dtypes and shapes of a ``timeseries.npz`` before anything large is read."""
    heads = _headers(path)
    missing = [n for n in (*_ARRAYS, "meta_json") if n not in heads]
    if missing:
        raise _bad(path, f"missing {', '.join(missing)}")
    shape, dtype = heads["meta_json"]
    if shape != () or dtype.kind != "U":
        raise _bad(path, f"meta_json must be one text, got shape {shape} of {dtype}")
    sizes = {"N": heads["t"][0][:1], "q": heads["q"][0][1:2], "v": heads["v"][0][1:2]}
    dims = {k: (v[0] if v else -1) for k, v in sizes.items()}
    caps = {"N": MAX_LOAD_TICKS, "q": MAX_LOAD_JOINTS, "v": MAX_LOAD_JOINTS}
    for key, cap in caps.items():
        if not 0 <= dims[key] <= cap:
            raise _bad(path, f"{key} dimension {dims[key]} outside [0, {cap}]")
    for name, spec in _SHAPES.items():
        want = tuple(dims[d] if isinstance(d, str) else d for d in spec)
        shape, dtype = heads[name]
        kind = "b" if name == "fallback" else "f"
        if shape != want or dtype.kind != kind:
            expected = "bool" if kind == "b" else "float"
            raise _bad(path, f"{name} must be {expected} of shape {want}, got {dtype} of shape {shape}")
    if "binding" in heads:  # optional: the solver's active set per tick (results since the composable IK)
        shape, dtype = heads["binding"]
        if shape != (dims["N"],) or dtype.kind != "f":
            raise _bad(path, f"binding must be float of shape ({dims['N']},), got {dtype} of shape {shape}")


_META_TYPES: dict[str, Any] = {
    "robot_name": str, "tool_frame": str, "solver": str, "position_mode": str, "dt": numbers.Real,
    "joint_names": list, "initial_orientation_error": numbers.Real,
    "initial_position_error": numbers.Real, "notes": list, "options": dict,
}  # fmt: skip


def _check_meta(path: Path, text: str, arrays: dict[str, Any]) -> dict[str, Any]:
    """The metadata of an archive, parsed under the file rules (nesting capped) and type-checked."""
    from planner.io.safeload import FileFormatError, load_json

    try:
        meta = load_json(text, f"{path} (meta_json)", allow_nan=True)
    except FileFormatError as exc:
        raise _bad(path, str(exc)) from None
    clearance = meta.pop("clearance", None) if isinstance(meta, dict) else None  # optional (collisions)
    if not isinstance(meta, dict) or set(meta) != set(_META_TYPES):
        got = sorted(meta) if isinstance(meta, dict) else type(meta).__name__
        raise _bad(path, f"meta_json must hold exactly {', '.join(_META_TYPES)}; got {got}")
    for key, kind in _META_TYPES.items():
        value = meta[key]
        if isinstance(value, bool) or not isinstance(value, kind):
            raise _bad(path, f"meta_json {key} has the wrong type ({type(value).__name__})")
    for key in ("joint_names", "notes"):
        if not all(isinstance(x, str) for x in meta[key]):
            raise _bad(path, f"meta_json {key} must be a list of text")
        meta[key] = tuple(meta[key])
    if len(meta["joint_names"]) != arrays["v"].shape[1]:
        raise _bad(path, f"{len(meta['joint_names'])} joint names for {arrays['v'].shape[1]} joints")
    if not (math.isfinite(meta["dt"]) and meta["dt"] > 0):
        raise _bad(path, f"meta_json dt must be finite and > 0, got {meta['dt']!r}")
    if clearance is not None:
        from planner.collision.clearance import Clearances

        if not isinstance(clearance, dict):
            raise _bad(path, f"meta_json clearance must be a mapping, got {type(clearance).__name__}")
        try:
            meta["clearance"] = Clearances.from_dict(clearance)
        except (KeyError, TypeError, ValueError) as exc:
            raise _bad(path, f"meta_json clearance is damaged ({type(exc).__name__}: {exc})") from None
    return meta
