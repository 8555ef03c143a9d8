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

from planner.errors import InputError
from planner.io.files import atomic_write

__all__ = ["Tolerances", "TrackingResult"]

_BINDING = 1e-6  # a limit usage within this of 1.0 counts as the limit binding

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
            if isinstance(x, bool) or not isinstance(x, numbers.Real) or not math.isfinite(x) or x < 0:
                raise InputError(f"tolerance {f.name} must be a finite number >= 0, got {x!r}", item=f.name)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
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

    def __post_init__(self) -> None:
        for name in _ARRAYS:
            object.__setattr__(self, name, _readonly(np.asarray(getattr(self, name))))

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
        ``passed`` and ``reasons`` (empty when passed).

        A violated joint limit's reason names the worst joint, the time and by how much. When an error
        exceeds its tolerance while a joint ran at its velocity or acceleration limit (usage within 1e-6
        of 1), a reason says which limit bound, for which joint and from when: the reference asks for
        more than the limits allow, the controller did not fail.
        """
        tol = tolerances or Tolerances()
        if not isinstance(tol, Tolerances):
            raise InputError(f"tolerances must be a Tolerances, got {type(tol).__name__}", item="tolerances")
        n = len(self)
        mask = self.t >= self.t[0] + tol.settle_time - 1e-12 if n else np.zeros(0, bool)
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
        margin = np.minimum(self.q - lo, hi - self.q) / np.where(np.isfinite(span), span, np.inf)
        s["position_limit_margin_min"] = float(margin.min()) if n else 0.0
        s["min_manipulability"] = float(self.manipulability.min()) if n else 0.0
        s["solve_time_median"] = float(np.median(self.solve_time)) if n else 0.0
        s["solve_time_p99"] = float(np.percentile(self.solve_time, 99)) if n else 0.0
        s["fallbacks"] = int(np.count_nonzero(self.fallback))
        reasons: list[str] = []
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
            reasons.append(
                f"joint position limit violated: joint '{self._joint(i)}' at t = {self.t[k]:.4g} s is "
                f"{excess[k, i]:.3g} rad {side} limit ({self.q[k, i]:.6g} vs {bound:.6g} rad)"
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
        if missed and n:
            # errors beyond tolerance while a joint sat at its limit: the reference asks for more than
            # the arm can give (name the limit, the joint and when it first bound)
            for what, usage, limit, unit in (
                ("velocity", vel_usage, self.velocity_limit, "rad/s"),
                ("acceleration", acc_usage, self.acceleration_limit, "rad/s^2"),
            ):
                at = usage >= 1.0 - _BINDING
                if at.any():
                    kb = int(np.flatnonzero(at.any(axis=1))[0])
                    ib = int(np.argmax(usage[kb]))
                    reasons.append(
                        f"joint {what} limit binding: joint '{self._joint(ib)}' reached its limit "
                        f"{limit[ib]:.6g} {unit} at t = {self.t[kb]:.4g} s ({int(at.any(axis=1).sum())} "
                        "ticks at a limit): the reference asks for more than the joint limits allow"
                    )
        if s["fallbacks"] > tol.max_fallbacks:
            reasons.append(f"{s['fallbacks']} QP failures (fallback) > allowed {tol.max_fallbacks}")
        reasons.extend(self.notes)
        s["passed"] = not reasons
        s["reasons"] = reasons
        s["tolerances"] = asdict(tol)
        return s

    def _joint(self, i: int) -> str:
        return self.joint_names[i] if i < len(self.joint_names) else str(i)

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
        }

    def save(self, directory: str | os.PathLike[str]) -> Path:
        """Write the time series and metadata to ``directory/timeseries.npz`` (atomically); returns it."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        arrays = {name: np.asarray(getattr(self, name)) for name in _ARRAYS}
        arrays["meta_json"] = np.array(json.dumps(self._meta()))
        path = d / "timeseries.npz"

        def write(fh):
            np.savez_compressed(fh, **arrays)

        atomic_write(path, write, binary=True)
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
        try:
            z = np.load(path, allow_pickle=False)
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise InputError(f"{path} is not a saved tracking result: unreadable .npz archive ({exc})",
                             item=str(path)) from None  # fmt: skip
        with z:
            missing = [n for n in (*_ARRAYS, "meta_json") if n not in z.files]
            if missing:
                raise InputError(f"{path} is not a saved tracking result: missing {', '.join(missing)}",
                                 item=str(path))
            try:
                arrays: dict[str, Any] = {n: np.array(z[n]) for n in _ARRAYS}
                meta = json.loads(str(z["meta_json"]))
                meta["joint_names"] = tuple(meta["joint_names"])
                meta["notes"] = tuple(meta["notes"])
                return cls(**arrays, **meta)
            except (OSError, ValueError, EOFError, KeyError, TypeError, zipfile.BadZipFile) as exc:
                raise InputError(f"{path} is not a saved tracking result (unreadable or damaged: "
                                 f"{type(exc).__name__}: {exc})", item=str(path)) from None  # fmt: skip
