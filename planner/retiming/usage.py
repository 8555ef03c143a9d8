"""How much of each limit a time law uses, along the path.

For a law ``s(t)`` with ``sdot``, ``sddot``, ``sdddot``, at every sample time (world frame):

    joint velocity      q_s sdot                        (per joint, / v_max)
    joint acceleration  q_ss sdot^2 + q_s sddot         (per joint, / a_max)
    joint jerk          q_sss sdot^3 + 3 q_ss sdot sddot + q_s sdddot   (per joint, / j_max)
    tool angular        |omega_s| sdot, |omega_ss sdot^2 + omega_s sddot|, and the angular jerk
    tool linear         |v_s| sdot, |v_ss sdot^2 + v_s sddot|

The joint path's quantities between grid points are interpolated linearly (``q_sss`` and
``omega_sss`` are the slopes of ``q_ss`` and ``omega_ss`` on the grid), so the joint figures are the
law's usage up to the grid's resolution; tracking the retimed reference certifies them. Given the
``reference``, the tool's rates ``omega_s``, ``omega_ss`` (and ``v_s``, ``v_ss``) are its own, exact
at every sample (interpolated they were 2 % low near a quintic rest end, where they change by 100 %
over one grid interval).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.retiming.constraints import Limits
from planner.retiming.joint_path import JointPath
from planner.retiming.path import GeometricPath

__all__ = ["LIMIT_NAMES", "LimitUsage", "limit_usage"]

#: the limits reported, in order
LIMIT_NAMES = (
    "joint_velocity",
    "joint_acceleration",
    "joint_jerk",
    "angular_velocity",
    "angular_acceleration",
    "angular_jerk",
    "linear_velocity",
    "linear_acceleration",
)


@dataclass(frozen=True, eq=False)
class LimitUsage:
    """Usage (value / limit, 1 = at the limit) of each imposed limit at ``m`` sample times.

    Attributes:
        t: sample times ``(m,)`` [s] of the retimed reference.
        s: path parameter ``(m,)`` (time on the original reference) [s].
        usage: limit name -> usage ``(m,)`` (the largest joint's for joint limits).
        joint: limit name -> index ``(m,)`` of that joint (joint limits only).
        joint_names: the robot's joint names.
    """

    t: np.ndarray
    s: np.ndarray
    usage: dict[str, np.ndarray]
    joint: dict[str, np.ndarray] = field(default_factory=dict)
    joint_names: tuple[str, ...] = ()

    def peak(self, name: str) -> tuple[float, float, float, str | None]:
        """``(usage, t, s, joint name or None)`` where limit ``name`` is used most."""
        u = self.usage[name]
        k = int(np.argmax(u))
        j = self.joint.get(name)
        return float(u[k]), float(self.t[k]), float(self.s[k]), None if j is None else self.joint_names[j[k]]

    @property
    def binding(self) -> str:
        """The limit with the highest peak usage."""
        return max(self.usage, key=lambda n: float(self.usage[n].max()))

    @property
    def binding_limits(self) -> tuple[str, ...]:
        """Every limit whose peak usage reaches 0.97 (the ones the law runs into), most used first."""
        hit = [n for n in self.usage if float(self.usage[n].max()) >= 0.97]
        return tuple(sorted(hit, key=lambda n: -float(self.usage[n].max())))

    def binding_along(self) -> np.ndarray:
        """The name of the most used limit at each sample ``(m,)``."""
        names = list(self.usage)
        stack = np.stack([self.usage[n] for n in names])
        return np.array(names)[np.argmax(stack, axis=0)]

    def describe(self) -> list[str]:
        """One line per limit: its peak usage, where (time before/after) and which joint."""
        lines = []
        for name in self.usage:
            u, t, s, joint = self.peak(name)
            where = f" (joint '{joint}')" if joint else ""
            lines.append(f"{name}: peak usage {u:.3f} at t = {t:.3f} s (s = {s:.3f} s on the original)"
                         f"{where}")  # fmt: skip
        return lines


def _lerp(grid: np.ndarray, values: np.ndarray, s: np.ndarray):
    k = np.clip(np.searchsorted(grid, s, side="right") - 1, 0, grid.shape[0] - 2)
    h = grid[k + 1] - grid[k]
    f = ((s - grid[k]) / h)[:, None]
    slope = (values[k + 1] - values[k]) / h[:, None]
    return values[k] + f * (values[k + 1] - values[k]), slope


def _exact_rates(reference: Any, path: GeometricPath, s: np.ndarray):
    """``{"angular": (omega_s, omega_ss), "linear": (v_s, v_ss)}`` of ``reference`` at ``s`` (zero
    linear rates for a held position), or None without a reference."""
    if reference is None:
        return None
    from planner.validation.tracking import sample_reference

    ref = sample_reference(reference, np.clip(s, path.s[0], path.s[-1]))
    zero = np.zeros((s.shape[0], 3))
    linear = (ref.linear_velocity, ref.linear_acceleration) if path.follows_position else (zero, zero)
    return {"angular": (ref.angular_velocity, ref.angular_acceleration), "linear": linear}


def limit_usage(
    law,
    path: GeometricPath,
    joints: JointPath,
    limits: Limits,
    t: np.ndarray,
    joint_names: tuple[str, ...],
    start_time: float = 0.0,
    reference: Any = None,
) -> LimitUsage:
    """The usage of every limit set in ``limits`` by ``law`` at its times ``t`` (from 0); the result's
    times are ``start_time + t``. With ``reference`` (the one ``path`` was sampled from), the tool's
    path rates are sampled from it exactly instead of interpolated on the grid."""
    s, sd, sdd, sddd = law.evaluate(t)
    exact = _exact_rates(reference, path, s)
    sd, sdd, sddd = sd[:, None], sdd[:, None], sddd[:, None]
    usage: dict[str, np.ndarray] = {}
    joint: dict[str, np.ndarray] = {}
    q_s, _ = _lerp(joints.s, joints.q_s, s)
    q_ss, q_sss = _lerp(joints.s, joints.q_ss, s)

    def per_joint(name, value, bound):
        if bound is not None:
            r = np.abs(value) / np.asarray(bound)
            usage[name] = r.max(axis=1)
            joint[name] = r.argmax(axis=1)

    per_joint("joint_velocity", q_s * sd, limits.joint_velocity)
    per_joint("joint_acceleration", q_ss * sd**2 + q_s * sdd, limits.joint_acceleration)
    per_joint("joint_jerk", q_sss * sd**3 + 3 * q_ss * sd * sdd + q_s * sddd, limits.jerk)
    for prefix, first, second, speed, accel, jerk in (
        ("angular", path.omega_s, path.omega_ss, limits.angular_velocity, limits.angular_acceleration,
         limits.jerk),
        ("linear", path.v_s, path.v_ss, limits.linear_velocity, limits.linear_acceleration, None),
    ):  # fmt: skip
        w_s, _ = _lerp(path.s, first, s)
        w_ss, w_sss = _lerp(path.s, second, s)
        if exact is not None:
            w_s, w_ss = exact[prefix]
        if speed is not None:
            usage[f"{prefix}_velocity"] = np.linalg.norm(w_s * sd, axis=1) / speed
        if accel is not None:
            usage[f"{prefix}_acceleration"] = np.linalg.norm(w_ss * sd**2 + w_s * sdd, axis=1) / accel
        if jerk is not None:
            value = w_sss * sd**3 + 3 * w_ss * sd * sdd + w_s * sddd
            usage[f"{prefix}_jerk"] = np.linalg.norm(value, axis=1) / jerk
    ordered = {n: usage[n] for n in LIMIT_NAMES if n in usage}
    t_out = start_time + np.asarray(t, dtype=float)
    return LimitUsage(t=t_out, s=s, usage=ordered, joint=joint, joint_names=joint_names)
