"""The retimed reference: the original geometric path on a new time law, with exact rates.

``R(t) = R_ref(s(t))`` and ``p(t) = p_ref(s(t))``, so by the chain rule (world frame)

    omega(t) = omega_ref(s) sdot,     alpha(t) = alpha_ref(s) sdot^2 + omega_ref(s) sddot,
    v(t)     = v_ref(s) sdot,         a(t)     = a_ref(s) sdot^2 + v_ref(s) sddot,

exact as long as the law's ``sdot``, ``sddot`` are the exact derivatives of its ``s(t)`` (they are:
:mod:`planner.retiming.timelaw`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planner.checks import check_sample_times
from planner.retiming.constraints import Limits
from planner.retiming.joint_path import JointPath
from planner.retiming.path import GeometricPath
from planner.retiming.usage import LimitUsage
from planner.trajectories.samples import PoseSample
from planner.validation.tracking import sample_reference

__all__ = ["RetimedReference"]


class RetimedReference:
    """A reference's geometric path on a time-optimal (or jerk-limited) time law.

    Trackable like any reference (``sample(t)``, ``start_time``, ``end_time``, ``duration``). The
    retimed reference starts when the original did (``start_time``) and lasts ``duration``.

    Attributes:
        reference: the original reference.
        law: the time law (``evaluate(t - start_time) -> s, sdot, sddot, sdddot``).
        original_duration: the original reference's duration [s].
        joint_path: the joint path ``q(s)`` on the grid (:class:`~planner.retiming.joint_path.JointPath`).
        geometric_path: the tool path on the grid (:class:`~planner.retiming.path.GeometricPath`).
        limits: the limits imposed (:class:`~planner.retiming.constraints.Limits`).
        usage: :class:`~planner.retiming.usage.LimitUsage` along the retimed reference.
        jerk_window: the smoothing window [s] of a jerk-limited law (0 for the TOPP-RA law), and
            ``slowdown`` its uniform slow-down factor (1 for the TOPP-RA law).
        has_position: whether the samples carry positions (False: orientation-only, the tracker holds
            its start position, which is the one the retiming held).
    """

    def __init__(
        self,
        reference: Any,
        law: Any,
        *,
        start_time: float,
        original_duration: float,
        joint_path: JointPath,
        geometric_path: GeometricPath,
        limits: Limits,
        usage: LimitUsage,
        has_position: bool,
        jerk_window: float = 0.0,
        slowdown: float = 1.0,
    ) -> None:
        self.reference = reference
        self.law = law
        self._t0 = float(start_time)
        self.original_duration = float(original_duration)
        self.joint_path = joint_path
        self.geometric_path = geometric_path
        self.limits = limits
        self.usage = usage
        self.has_position = bool(has_position)
        self.jerk_window = float(jerk_window)
        self.slowdown = float(slowdown)

    @property
    def start_time(self) -> float:
        """[s], the original reference's start."""
        return self._t0

    @property
    def duration(self) -> float:
        """[s]."""
        return float(self.law.duration)

    @property
    def end_time(self) -> float:
        """``start_time + duration`` [s]."""
        return self._t0 + self.duration

    @property
    def times(self) -> np.ndarray:
        """The times [s] at which it passes the original reference's knots (its ``times``), or
        ``[start_time, end_time]`` for a reference without knots."""
        knots = getattr(self.reference, "times", None)
        if knots is None:
            return np.array([self.start_time, self.end_time])
        out = self.time_at(np.asarray(knots, dtype=float))
        out[0], out[-1] = self.start_time, self.end_time
        return out

    @property
    def speedup(self) -> float:
        """``original_duration / duration``."""
        return self.original_duration / self.duration

    def path_parameter(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``s`` (time on the original reference) [s], ``sdot`` [1], ``sddot`` [1/s] at times ``t``."""
        tt = check_sample_times(t, self.start_time, self.end_time)
        s, sd, sdd, _ = self.law.evaluate(np.atleast_1d(tt) - self._t0)
        lo, hi = self.joint_path.s[0], self.joint_path.s[-1]
        s = np.clip(s, lo, hi)
        if np.ndim(tt) == 0:
            return s[0], sd[0], sdd[0]
        return s, sd, sdd

    def time_at(self, s: Any) -> np.ndarray:
        """The time [s] at which the retimed reference passes the original reference's time ``s``."""
        return self._t0 + self.law.time_at(np.asarray(s, dtype=float))

    def sample(self, t: Any) -> PoseSample:
        """The retimed pose and its exact world-frame rates at ``t`` [s] (scalar or ``(m,)``).

        Raises:
            InputError: a time outside ``[start_time, end_time]`` or not finite.
        """
        tt = check_sample_times(t, self.start_time, self.end_time)
        scalar = np.ndim(tt) == 0
        times = np.atleast_1d(np.asarray(tt, dtype=float))
        s, sd, sdd, _ = self.law.evaluate(times - self._t0)
        s = np.clip(s, self.joint_path.s[0], self.joint_path.s[-1])
        ref = sample_reference(self.reference, s)
        sd1, sdd1 = sd[:, None], sdd[:, None]
        alpha = ref.angular_acceleration if ref.angular_acceleration is not None else 0.0
        omega = ref.angular_velocity * sd1
        domega = alpha * sd1**2 + ref.angular_velocity * sdd1
        pos = lin = acc = None
        if self.has_position and ref.position is not None:
            lv = ref.linear_velocity if ref.linear_velocity is not None else np.zeros_like(ref.position)
            la = ref.linear_acceleration if ref.linear_acceleration is not None else np.zeros_like(lv)
            pos, lin, acc = ref.position, lv * sd1, la * sd1**2 + lv * sdd1
        if scalar:
            pick = lambda a: None if a is None else a[0]  # noqa: E731
            return PoseSample(float(times[0]), ref.rotation[0], omega[0], domega[0], position=pick(pos),
                              linear_velocity=pick(lin), linear_acceleration=pick(acc))  # fmt: skip
        return PoseSample(times, ref.rotation, omega, domega, position=pos, linear_velocity=lin,
                          linear_acceleration=acc)  # fmt: skip

    __call__ = sample

    def __repr__(self) -> str:
        kind = f"jerk-limited, window {self.jerk_window:.3g} s" if self.jerk_window > 0 else "TOPP-RA"
        return (
            f"RetimedReference({self.original_duration:.4g} s -> {self.duration:.4g} s, {kind}, "
            f"binding {self.usage.binding})"
        )
