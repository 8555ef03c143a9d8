"""Time allocation: choose waypoint times from an angular speed and acceleration limit.

**Two orientations** (closed form): a rotation of angle ``theta = |Log(R0^T Rf)|`` along a time scaling
with peaks ``s'_max``, ``s''_max`` (:mod:`planner.trajectories.timescaling`) needs

    T = max(s'_max theta / w_max, sqrt(s''_max theta / a_max))

(:meth:`TimeScaling.min_duration`); :func:`two_orientation_times` returns it with the exact peaks.

**A spline through many waypoints** (:func:`allocate_times`): there is no closed form, since the waypoint
rates couple the segments. The procedure:

1. each segment ``j`` gets the rest-to-rest cubic duration of its own angle ``theta_j`` (and, with
   positions, of its distance under the linear limits), at least ``dwell`` for a zero-motion segment;
2. build the spline, sample every segment at ``samples_per_segment`` points (both ends included, the
   end one ulp before the next waypoint: both one-sided values at every waypoint, where
   ``method="linear"``'s rates jump), and measure each segment's
   peak ``|omega|``, ``|omega_dot|`` (and ``|v|``, ``|a|``); its ratio is
   ``r_j = max(peak_w / w_max, sqrt(peak_a / a_max), ...)`` (the factor by which stretching that segment's
   time would meet the limits);
3. a few balancing passes stretch or shrink each segment by ``(r_j / max r)^(1/2)`` (damped, since the
   segments interact), keeping the shortest total result;
4. scale all durations by ``max r``: with rest or natural ends the spline is the same path in scaled
   time, so velocities scale by ``1/c`` and accelerations by ``1/c^2`` and the binding ratio becomes 1;
   with given nonzero end rates the path changes with the scale, so the scale is found by bracketing
   and bisection until ``1 - rtol <= max r <= 1`` (or the fastest scale found within the limits),
   never beyond the longest supported segment; if no scale of the balanced durations fits (some
   peaks then do not fall as time stretches), the unbalanced durations of step 1 and then equal
   durations are scaled instead, and ConvergenceError is raised only if none fits;
5. the reported peaks are measured again at 4 times the resolution, each segment's interior maximum
   refined by a parabola through its neighbours; if they exceed a limit the durations are scaled once
   more, so the reported peaks are within the limits (to the refined sampling's accuracy).

The result is a frozen :class:`TimeAllocation`: the times and the achieved peaks and peak/limit ratios
(the binding ratio is close to 1: within the limits and not needlessly slow).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from planner.checks import (
    MAX_SEGMENT_DURATION,
    MIN_SEGMENT_DURATION,
    as_float_array,
    as_rotation,
    as_rotations,
    check_duration,
    check_time,
    check_times,
)
from planner.errors import ConvergenceError, InputError, LimitError
from planner.trajectories.timescaling import CUBIC, TimeScaling, get_time_scaling

__all__ = [
    "DEFAULT_DWELL",
    "TimeAllocation",
    "allocate_times",
    "pose_from_limits",
    "spline_from_limits",
    "two_orientation_times",
]

DEFAULT_DWELL = 0.5
"""Duration [s] given to a zero-motion segment (consecutive identical waypoints)."""

ZERO_ANGLE = 1e-12
"""A segment turning less than this [rad] (and moving less than this [m]) counts as zero motion."""


@dataclass(frozen=True, eq=False)
class TimeAllocation:
    """Allocated waypoint times and the peaks they achieve.

    Attributes:
        times: ``(n,)`` waypoint times [s].
        peak_angular_velocity: measured ``max |omega|`` [rad/s].
        peak_angular_acceleration: measured ``max |omega_dot|`` [rad/s^2].
        max_angular_velocity, max_angular_acceleration: the limits [rad/s], [rad/s^2].
        peak_linear_velocity, peak_linear_acceleration: measured ``max |v|`` [m/s], ``max |a|`` [m/s^2],
            or None without positions.
        max_linear_velocity, max_linear_acceleration: the linear limits, or None.
        iterations: spline builds used (0 for the closed form).
    """

    times: np.ndarray
    peak_angular_velocity: float
    peak_angular_acceleration: float
    max_angular_velocity: float
    max_angular_acceleration: float
    peak_linear_velocity: float | None = None
    peak_linear_acceleration: float | None = None
    max_linear_velocity: float | None = None
    max_linear_acceleration: float | None = None
    iterations: int = 0

    @property
    def duration(self) -> float:
        """Total duration [s]."""
        return float(self.times[-1] - self.times[0])

    @property
    def ratios(self) -> dict[str, float]:
        """Peak over limit for each limited quantity (<= 1 within the limits)."""
        out = {
            "angular_velocity": self.peak_angular_velocity / self.max_angular_velocity,
            "angular_acceleration": self.peak_angular_acceleration / self.max_angular_acceleration,
        }
        if self.max_linear_velocity is not None and self.peak_linear_velocity is not None:
            out["linear_velocity"] = self.peak_linear_velocity / self.max_linear_velocity
        if self.max_linear_acceleration is not None and self.peak_linear_acceleration is not None:
            out["linear_acceleration"] = self.peak_linear_acceleration / self.max_linear_acceleration
        return out

    @property
    def binding(self) -> str:
        """The name of the quantity with the largest ratio."""
        r = self.ratios
        return max(r, key=r.__getitem__)

    @property
    def binding_ratio(self) -> float:
        """The largest peak/limit ratio (close to 1)."""
        return max(self.ratios.values())

    def within_limits(self, rtol: float = 1e-9) -> bool:
        """True when every measured peak is at most ``(1 + rtol)`` times its limit."""
        return all(r <= 1.0 + rtol for r in self.ratios.values())


def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise LimitError(f"{name} must be a number > 0, got {value!r}", item=name, value=value, lower=0.0)
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise LimitError(f"{name} must be finite and > 0, got {value!r}", item=name, value=value, lower=0.0)
    return v


def _rotations(rotations: Any) -> np.ndarray:
    r = as_rotations(rotations)
    if r.shape[0] < 2:
        raise InputError(f"rotations: need at least 2 waypoints, got {r.shape[0]}", item="rotations")
    return r


def _segment_angles(r: np.ndarray) -> np.ndarray:
    rel = np.einsum("nji,njk->nik", r[:-1], r[1:])
    return Rotation.from_matrix(rel).magnitude()


def _end_speed(name: str, value: Any) -> float:
    if value is None or isinstance(value, str):
        return 0.0
    return float(np.linalg.norm(as_float_array(value, name)))


def two_orientation_times(
    start_rotation: Any,
    end_rotation: Any,
    max_angular_velocity: float,
    max_angular_acceleration: float,
    *,
    time_scaling: str | TimeScaling = "cubic",
    start_time: float = 0.0,
    dwell: float = DEFAULT_DWELL,
) -> TimeAllocation:
    """Closed-form shortest duration between two orientations along a time scaling.

    Args:
        start_rotation, end_rotation: ``(3, 3)`` tool-to-world matrices or scipy ``Rotation``.
        max_angular_velocity: [rad/s], > 0.
        max_angular_acceleration: [rad/s^2], > 0.
        time_scaling: ``"cubic"``, ``"quintic"``, ``"linear"`` (the linear scaling has acceleration steps
            at the ends; only the speed limit applies to it).
        start_time: first time [s].
        dwell: duration [s] when the two orientations are equal (zero angle).

    Returns:
        ``times = [t0, t0 + T]`` with the exact peaks ``s'_max theta / T`` and ``s''_max theta / T^2``.

    Raises:
        LimitError: a non-positive limit or dwell, or limits that give a duration outside the supported
            ``[1e-9, 1e12]`` s (the range rule of :mod:`planner.checks`).
        InputError: a start time beyond ``+-1e15`` s.
    """
    w = _positive("max_angular_velocity", max_angular_velocity)
    a = _positive("max_angular_acceleration", max_angular_acceleration)
    dwell = check_duration(dwell, "dwell")
    t0 = check_time(start_time, "start_time")
    scaling = get_time_scaling(time_scaling)
    r = _rotations(
        np.stack([as_rotation(start_rotation, "start_rotation"), as_rotation(end_rotation, "end_rotation")])
    )
    theta = float(_segment_angles(r)[0])
    if theta > ZERO_ANGLE:
        duration = scaling.min_duration(theta, w, a)
        _check_allocated(np.array([duration]), np.array([theta]), w, a, scaling)
    else:
        duration = dwell
    check_times([t0, t0 + duration], "times")
    return TimeAllocation(
        times=np.array([t0, t0 + duration]),
        peak_angular_velocity=scaling.peak_velocity * theta / duration,
        peak_angular_acceleration=scaling.peak_acceleration * theta / duration**2,
        max_angular_velocity=w,
        max_angular_acceleration=a,
    )


def _check_allocated(
    durations: np.ndarray, angles: np.ndarray, w: float, a: float, scaling: TimeScaling = CUBIC,
    segments: np.ndarray | None = None,
) -> None:
    """The range rule for durations computed from limits: each within the supported segment range.

    Raises:
        LimitError: naming the binding limit (the one whose term sets the duration), the angle and the
            duration it gives.
    """
    bad = np.flatnonzero(~((durations >= MIN_SEGMENT_DURATION) & (durations <= MAX_SEGMENT_DURATION)))
    if not bad.size:
        return
    j = int(bad[0])
    th, T = float(angles[j]), float(durations[j])
    by_speed = scaling.peak_velocity * th / w  # the speed term of min_duration (Python floats: inf, no error)
    speed_binds = by_speed >= T * (1.0 - 1e-12) or scaling.peak_acceleration == 0.0
    name, value = ("max_angular_velocity", w) if speed_binds else ("max_angular_acceleration", a)
    seg = None if segments is None else int(segments[j])
    where = "" if seg is None else f" (segment {seg}, waypoints {seg} to {seg + 1})"
    raise LimitError(
        f"{name} = {value:.6g} gives a duration of {T:.6g} s for a rotation of {th:.6g} rad{where}, outside "
        f"the supported [{MIN_SEGMENT_DURATION:g}, {MAX_SEGMENT_DURATION:g}] s",
        item=name,
        value=value,
    )


class _Measure:
    """Builds the spline(s) for given durations and measures per-segment peak ratios."""

    def __init__(self, rotations, positions, limits, options, start_time, samples_per_segment):
        self.rotations = rotations
        self.positions = positions
        self.limits = limits  # (w, a, v or None, la or None)
        self.options = options
        self.start_time = start_time
        self.k = samples_per_segment
        self.builds = 0

    def times(self, durations: np.ndarray) -> np.ndarray:
        return self.start_time + np.concatenate([[0.0], np.cumsum(durations)])

    def build(self, durations: np.ndarray):
        from planner.trajectories.orientation import OrientationSpline
        from planner.trajectories.position import PositionSpline

        times = self.times(durations)
        o = self.options
        spline = OrientationSpline(
            times,
            self.rotations,
            method=o["method"],
            start_velocity=o["start_velocity"],
            end_velocity=o["end_velocity"],
        )
        pos = None
        if self.positions is not None:
            pos = PositionSpline(
                times,
                self.positions,
                start_velocity=o["start_linear_velocity"],
                end_velocity=o["end_linear_velocity"],
            )
        self.builds += 1
        return times, spline, pos

    def peaks(
        self, durations: np.ndarray, k: int | None = None, refine: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per-segment peaks ``(n-1, 4)`` (|w|, |wdot|, |v|, |a|; NaN where unlimited) and ratios.

        Each segment is sampled at ``k`` evenly spaced times, ends included: its first sample is the
        right limit at its start waypoint, its last one the left limit at its end waypoint (the time one
        ulp before it, in that segment), so both one-sided values at every waypoint are seen where the
        rates jump (``method="linear"``, whose angular velocity and acceleration jump there). With
        ``refine`` an interior maximum is refined by the parabola through it and its two neighbours.
        """
        k = k or self.k
        times, spline, pos = self.build(durations)
        tau = np.linspace(0.0, 1.0, k)
        t = times[:-1, None] + durations[:, None] * tau[None, :]
        t[:, -1] = np.nextafter(times[1:], -np.inf)  # the left limit at each segment's end waypoint
        t = np.clip(t.reshape(-1), times[0], times[-1])
        s = spline.sample(t)
        m = durations.shape[0]
        peaks = np.full((m, 4), np.nan)
        peaks[:, 0] = _segment_max(s.angular_velocity, m, k, refine)
        peaks[:, 1] = _segment_max(s.angular_acceleration, m, k, refine)
        w, a, v, la = self.limits
        ratio = np.maximum(peaks[:, 0] / w, np.sqrt(peaks[:, 1] / a))
        if pos is not None:
            p = pos.sample(t)
            peaks[:, 2] = _segment_max(p.velocity, m, k, refine)
            peaks[:, 3] = _segment_max(p.acceleration, m, k, refine)
            ratio = np.maximum(ratio, np.maximum(peaks[:, 2] / v, np.sqrt(peaks[:, 3] / la)))
        return peaks, ratio


def _segment_max(vectors: np.ndarray, m: int, k: int, refine: bool) -> np.ndarray:
    """Largest norm per segment of ``(m k, 3)`` samples; optionally refined by a parabola."""
    f = np.linalg.norm(vectors, axis=1).reshape(m, k)
    i = np.argmax(f, axis=1)
    top = f[np.arange(m), i]
    if not refine:
        return top
    inner = (i > 0) & (i < k - 1)
    j = np.arange(m)[inner]
    ii = i[inner]
    f0, f1, f2 = f[j, ii - 1], f[j, ii], f[j, ii + 1]
    curv = f0 - 2.0 * f1 + f2  # <= 0 at a discrete maximum
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = np.where(curv < 0.0, f1 - (f2 - f0) ** 2 / (8.0 * curv), f1)
    top[inner] = np.maximum(f1, vertex)
    return top


def allocate_times(
    rotations: Any,
    max_angular_velocity: float,
    max_angular_acceleration: float,
    *,
    positions: Any = None,
    max_linear_velocity: float | None = None,
    max_linear_acceleration: float | None = None,
    method: str = "exact",
    start_velocity: Any = None,
    end_velocity: Any = None,
    start_linear_velocity: Any = None,
    end_linear_velocity: Any = None,
    dwell: float = DEFAULT_DWELL,
    start_time: float = 0.0,
    samples_per_segment: int = 64,
    balance_passes: int = 4,
    rtol: float = 0.01,
    max_iterations: int = 40,
) -> TimeAllocation:
    """Waypoint times for an ``OrientationSpline`` (and ``PositionSpline``) that keep within limits.

    Args:
        rotations: ``(n, 3, 3)`` tool-to-world rotations (or a scipy ``Rotation`` of length n), n >= 2.
        max_angular_velocity: [rad/s], > 0.
        max_angular_acceleration: [rad/s^2], > 0.
        positions: ``(n, 3)`` tool positions [m], or None.
        max_linear_velocity, max_linear_acceleration: [m/s], [m/s^2], > 0; required with positions.
        method, start_velocity, end_velocity: as for ``OrientationSpline``.
        start_linear_velocity, end_linear_velocity: as for ``PositionSpline``.
        dwell: duration [s] of a zero-motion segment (consecutive identical waypoints), > 0.
        start_time: the first waypoint's time [s].
        samples_per_segment: samples per segment when measuring peaks (>= 8).
        balance_passes: per-segment balancing passes (0: only per-segment initial durations and a
            global scale).
        rtol: the binding ratio ends in ``[1 - rtol, 1]`` (with given nonzero end rates: if reachable
            within ``max_iterations``, else the fastest scale found within the limits).
        max_iterations: global scaling iterations (more than one only with nonzero end rates).

    Raises:
        LimitError: a non-positive limit or dwell, or a given end rate above the speed limit.
        InputError: bad rotations or positions, linear limits missing with positions.
        ConvergenceError: no global scale within the limits was found.
    """
    w = _positive("max_angular_velocity", max_angular_velocity)
    a = _positive("max_angular_acceleration", max_angular_acceleration)
    dwell = check_duration(dwell, "dwell")
    t_start = check_time(start_time, "start_time")
    r = _rotations(rotations)
    n = r.shape[0]
    if (
        isinstance(samples_per_segment, bool)
        or not isinstance(samples_per_segment, int)
        or samples_per_segment < 8
    ):
        raise InputError(
            f"samples_per_segment must be an integer >= 8, got {samples_per_segment!r}",
            item="samples_per_segment",
        )
    v = la = None
    p = None
    if positions is not None:
        p = as_float_array(positions, "positions")
        if p.shape != (n, 3):
            raise InputError(
                f"positions: expected shape ({n}, 3) for {n} rotations, got {p.shape}", item="positions"
            )
        bad = np.flatnonzero(~np.all(np.isfinite(p), axis=1))
        if bad.size:
            raise InputError(f"waypoint {bad[0]}: position has NaN or inf", item=f"waypoint {bad[0]}")
        if max_linear_velocity is None or max_linear_acceleration is None:
            raise InputError(
                "positions need max_linear_velocity and max_linear_acceleration", item="max_linear_velocity"
            )
        v = _positive("max_linear_velocity", max_linear_velocity)
        la = _positive("max_linear_acceleration", max_linear_acceleration)
    elif max_linear_velocity is not None or max_linear_acceleration is not None:
        raise InputError("linear limits given without positions", item="max_linear_velocity")
    for name, value, limit in (
        ("start_velocity", start_velocity, w),
        ("end_velocity", end_velocity, w),
        ("start_linear_velocity", start_linear_velocity, v),
        ("end_linear_velocity", end_linear_velocity, v),
    ):
        speed = _end_speed(name, value)
        if limit is not None and speed > limit:
            raise LimitError(
                f"{name}: |{name}| = {speed:.6g} exceeds the speed limit {limit:.6g}",
                item=name,
                value=speed,
                upper=limit,
            )
    homogeneous = all(
        _end_speed("", x) == 0.0
        for x in (start_velocity, end_velocity, start_linear_velocity, end_linear_velocity)
    )
    options = {
        "method": method,
        "start_velocity": start_velocity,
        "end_velocity": end_velocity,
        "start_linear_velocity": start_linear_velocity,
        "end_linear_velocity": end_linear_velocity,
    }
    meas = _Measure(r, p, (w, a, v, la), options, t_start, samples_per_segment)

    # 1. per-segment rest-to-rest cubic durations
    angles = _segment_angles(r)
    durations = np.array([CUBIC.min_duration(float(th), w, a) for th in angles])
    moving = angles > ZERO_ANGLE
    _check_allocated(durations[moving], angles[moving], w, a, segments=np.flatnonzero(moving))
    if p is not None:
        assert v is not None  # set together with p above
        dist = np.linalg.norm(np.diff(p, axis=0), axis=1)
        durations = np.maximum(durations, [CUBIC.min_duration(float(d), v, la) for d in dist])
        moving |= dist > ZERO_ANGLE
    durations = np.where(moving, durations, np.maximum(durations, dwell))
    initial = durations.copy()

    # 2-3. measure, balance segments, keep the shortest after a global scale
    peaks, ratio = meas.peaks(durations)
    if ratio.max() == 0.0:  # nothing moves: every segment is a dwell
        return TimeAllocation(
            times=meas.times(durations),
            peak_angular_velocity=0.0,
            peak_angular_acceleration=0.0,
            max_angular_velocity=w,
            max_angular_acceleration=a,
            peak_linear_velocity=None if p is None else 0.0,
            peak_linear_acceleration=None if p is None else 0.0,
            max_linear_velocity=v,
            max_linear_acceleration=la,
            iterations=meas.builds,
        )
    best = durations * ratio.max()
    for _ in range(int(balance_passes)):
        durations = durations * np.sqrt(np.clip(ratio / ratio.max(), 1.0 / 16.0, 1.0))
        durations = np.where(moving, durations, np.maximum(durations, dwell / ratio.max()))
        _, ratio = meas.peaks(durations)
        candidate = durations * ratio.max()
        if candidate.sum() < best.sum():
            best = candidate
    durations = best

    # 4. global scale until the binding ratio is in [1 - rtol, 1]
    if homogeneous:
        # rest or natural ends: the same path in scaled time, one scaling lands on ratio 1
        for _ in range(int(max_iterations)):
            _, ratio = meas.peaks(durations)
            top = float(ratio.max())
            if 1.0 - rtol <= top <= 1.0:
                break
            durations = durations * top
            durations = np.where(moving, durations, np.maximum(durations, dwell))
    else:
        # with given end rates some peaks do not fall as time stretches (the path changes with the
        # scale): if no global scale of the balanced durations fits, try the unbalanced start, then
        # equal durations
        starts = (durations, initial, np.full_like(initial, initial.max()))
        for k, start in enumerate(starts):
            try:
                durations = _bracket_scale(lambda d: meas.peaks(d)[1], start, rtol, int(max_iterations))
                break
            except ConvergenceError:
                if k == len(starts) - 1:
                    raise

    # 5. report peaks at a finer resolution; rescale if the finer look exceeds a limit
    fine = 4 * samples_per_segment
    peaks, ratio = meas.peaks(durations, k=fine, refine=True)
    if ratio.max() > 1.0:
        if homogeneous:
            durations = durations * float(ratio.max()) * (1.0 + 1e-12)
        else:
            durations = _bracket_scale(
                lambda d: meas.peaks(d, k=fine, refine=True)[1], durations, rtol, int(max_iterations)
            )
        peaks, ratio = meas.peaks(durations, k=fine, refine=True)
    top = peaks.max(axis=0)  # NaN columns (no positions) stay NaN
    return TimeAllocation(
        times=meas.times(durations),
        peak_angular_velocity=float(top[0]),
        peak_angular_acceleration=float(top[1]),
        max_angular_velocity=w,
        max_angular_acceleration=a,
        peak_linear_velocity=None if p is None else float(top[2]),
        peak_linear_acceleration=None if p is None else float(top[3]),
        max_linear_velocity=v,
        max_linear_acceleration=la,
        iterations=meas.builds,
    )


def _bracket_scale(
    measure: Callable[[np.ndarray], np.ndarray], durations: np.ndarray, rtol: float, max_iterations: int
) -> np.ndarray:
    """Scale all durations by one factor ``c`` so the binding ratio lands in ``[1 - rtol, 1]``.

    With given nonzero end rates the path changes with the time scale, so the ratio is not simply
    proportional to ``1/c``: bracket the crossing (a ``c`` within the limits and one beyond) and bisect
    it geometrically. If the band is not reached, the fastest ``c`` found within the limits is kept (its
    binding ratio is reported); only when none is found does it raise. ``c`` never stretches a segment
    beyond the supported ``MAX_SEGMENT_DURATION`` (the range rule): if the limits are still exceeded
    there, it raises.
    """
    c_max = MAX_SEGMENT_DURATION / float(durations.max())
    c, feasible, infeasible = min(1.0, c_max), None, None
    top = float("nan")
    worst = 0
    grow = shrink = 0.0  # step factors while the crossing is not bracketed yet (escalating)
    tried = 0
    for _ in range(max_iterations):
        ratios = measure(durations * c)
        top = float(ratios.max())
        worst = int(np.argmax(ratios))
        tried += 1
        if 1.0 - rtol <= top <= 1.0:
            return durations * c
        if top > 1.0:
            infeasible = c
        else:
            feasible = c
        if feasible is not None and infeasible is not None:
            c = math.sqrt(feasible * infeasible)
        elif feasible is None:  # too fast: stretch, by more each time the ratio stays above 1
            if c >= c_max:
                break
            grow = min(max(top, 1.0 + rtol, grow * grow), 10.0)
            c = min(c * grow, c_max)
        else:  # too slow: compress, by more each time the ratio stays below the band
            shrink = max(min(top, 1.0 - rtol, shrink * shrink if shrink else 1.0), 0.1)
            c *= shrink
    if feasible is None:
        where = f" up to the longest supported segment ({MAX_SEGMENT_DURATION:g} s)" if c >= c_max else ""
        raise ConvergenceError(
            f"time allocation: no time scale within the limits found in {tried} scalings{where} "
            f"(binding peak/limit ratio {top:.4g} in segment {worst}, waypoints {worst} to {worst + 1}, at "
            "the last scale tried)",
            iterations=tried,
            residual=abs(top - 1.0),
        )
    return durations * feasible


def spline_from_limits(
    rotations: Any,
    max_angular_velocity: float,
    max_angular_acceleration: float,
    *,
    method: str = "exact",
    start_velocity: Any = None,
    end_velocity: Any = None,
    **allocation_options: Any,
):
    """An ``OrientationSpline`` through ``rotations`` with times from :func:`allocate_times`."""
    from planner.trajectories.orientation import OrientationSpline

    alloc = allocate_times(
        rotations,
        max_angular_velocity,
        max_angular_acceleration,
        method=method,
        start_velocity=start_velocity,
        end_velocity=end_velocity,
        **allocation_options,
    )
    return OrientationSpline(
        alloc.times, rotations, method=method, start_velocity=start_velocity, end_velocity=end_velocity
    )


def pose_from_limits(
    rotations: Any,
    positions: Any,
    max_angular_velocity: float,
    max_angular_acceleration: float,
    max_linear_velocity: float,
    max_linear_acceleration: float,
    *,
    method: str = "exact",
    start_velocity: Any = None,
    end_velocity: Any = None,
    start_linear_velocity: Any = None,
    end_linear_velocity: Any = None,
    **allocation_options: Any,
):
    """A ``PoseTrajectory`` through pose waypoints with times from :func:`allocate_times`."""
    from planner.trajectories.pose import PoseTrajectory

    ends = {
        "start_velocity": start_velocity,
        "end_velocity": end_velocity,
        "start_linear_velocity": start_linear_velocity,
        "end_linear_velocity": end_linear_velocity,
    }
    alloc = allocate_times(
        rotations,
        max_angular_velocity,
        max_angular_acceleration,
        positions=positions,
        max_linear_velocity=max_linear_velocity,
        max_linear_acceleration=max_linear_acceleration,
        method=method,
        **ends,
        **allocation_options,
    )
    return PoseTrajectory.from_waypoints(alloc.times, rotations, positions, method=method, **ends)
