"""Checks at the boundary shared by every trajectory: numeric arrays, rotation matrices, knot times,
sample times and the ``extrapolate`` option. Each raises :class:`~planner.errors.InputError` naming the
offending item (which time, expected vs. got), so all trajectory classes fail the same way on the same
bad input.

**The range rule.** Every finite input inside the supported ranges gives finite results; a finite input
outside them is refused, never silently clipped or turned into NaN/inf. The ranges, in one place:

| quantity | accepted | checked by |
| --- | --- | --- |
| knot or start time ``abs(t)`` | ``<= MAX_TIME = 1e15 s`` | ``check_times``, ``check_time`` |
| segment or trajectory duration | 1e-9 to 1e12 s (``MIN_/MAX_SEGMENT_DURATION``) | ``check_duration`` |
| given angular rate ``abs(w)`` | ``<= MAX_ANGULAR_RATE = 1e12 rad/s`` | ``check_angular_rate`` |
| rotation vector or angle ``abs(phi)`` | ``<= MAX_ANGLE = 1e15 rad`` | ``check_angles`` |

A duration computed by the library (a time allocation from limits) meets the same duration rule, so
limits so small that the duration would leave the range are refused as well.
"""

from __future__ import annotations

import math
import numbers
import warnings
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from planner import _kernels as _k
from planner.errors import InputError

__all__ = [
    "EXTRAPOLATE",
    "MAX_ANGLE",
    "MAX_ANGULAR_RATE",
    "MAX_SEGMENT_DURATION",
    "MAX_TIME",
    "MIN_SEGMENT_DURATION",
    "ROTATION_TOLERANCE",
    "UNIT_QUATERNION_TOLERANCE",
    "as_float_array",
    "as_rotation",
    "as_rotations",
    "check_angles",
    "check_angular_rate",
    "check_duration",
    "check_extrapolate",
    "check_magnitudes",
    "check_real",
    "check_sample_times",
    "check_span",
    "check_time",
    "check_times",
    "distinct_digits",
]

ROTATION_TOLERANCE = 1e-6
"""Largest accepted ``max |R^T R - I|`` of an input rotation matrix (then re-orthonormalized)."""

UNIT_QUATERNION_TOLERANCE = 1e-3
"""Largest accepted ``abs(|q| - 1)`` of an input quaternion, in the API and in waypoint files alike (the
quaternion is then normalized). Data rounded to 4 decimals (mocap exports) is off by at most 1e-4; a
typo in a component (0.7 for 0.07) is off by far more than 1e-3."""

MIN_SEGMENT_DURATION = 1e-9
"""Shortest accepted segment [s]: below it the cubic's ``1/dt^3`` coefficients leave double precision."""

MAX_SEGMENT_DURATION = 1e12
"""Longest accepted segment [s] (``dt^3`` overflows double precision near 1e102 s; far earlier, sampling
at control rates loses the time's resolution)."""

MAX_TIME = 1e15
"""Largest accepted ``|t|`` of a knot [s]: beyond it a double resolves the time to worse than 0.1 s."""

MAX_ANGLE = 1e15
"""Largest accepted ``|phi|`` of a rotation vector or angle [rad]: beyond it a double resolves the angle to
worse than 0.1 rad (the rotation it stands for is not defined), and far before ``|phi|^2`` overflows
(1.3e154 rad, where Exp and J_r would give NaN)."""

MAX_ANGULAR_RATE = 1e12
"""Largest accepted given angular rate ``|w|`` [rad/s] (e.g. a spline's end rates): 300x the fastest rate
the time rules allow between waypoints (pi rad in 1e-9 s); with it every product inside the spline
(``|w|^2`` in the acceleration, ``|w| dt`` in the rotation vector) stays far below overflow, where rates
of 1e155 rad/s gave NaN samples."""


_REFUSED_KINDS = {
    "c": "complex numbers (the imaginary part would be dropped)",
    "U": "text",
    "S": "bytes",
    "M": "datetime64 values (convert to seconds first)",
    "m": "timedelta64 values (convert to seconds first)",
    "V": "structured or void data",
}


def _refusal(value: Any) -> str | None:
    """Why ``value`` is not plain real numbers (None when it is): masked arrays, complex, text, dates."""
    if isinstance(value, (str, bytes)):
        return "text"
    if isinstance(value, np.ma.MaskedArray):
        return (
            "a masked array (masked entries would be read as their fill data; pass .filled(...) or "
            "drop them explicitly)"
        )
    kind = getattr(getattr(value, "dtype", None), "kind", None)
    if kind in _REFUSED_KINDS:
        return _REFUSED_KINDS[kind]
    if isinstance(value, (complex, np.complexfloating, np.datetime64, np.timedelta64)):
        return _REFUSED_KINDS[np.asarray(value).dtype.kind]
    if isinstance(value, (list, tuple)):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                value = np.asarray(value)
        except (TypeError, ValueError, OverflowError):
            return None  # ragged: the conversion that follows says so
        kind = value.dtype.kind
        if kind in _REFUSED_KINDS:
            return _REFUSED_KINDS[kind]
    if kind == "O":
        for item in np.asarray(value).flat:
            why = _refusal(item)
            if why is not None:
                return why
    return None


def as_float_array(value: Any, name: str) -> np.ndarray:
    """``np.array(value, dtype=float)`` (a copy), with an InputError naming ``name`` for input that is not
    real numbers: ragged, non-numeric, complex (not truncated), text (not parsed), datetime64/timedelta64
    (no implicit unit) or a masked array (not unmasked)."""
    why = _refusal(value)
    if why is not None:
        raise InputError(f"{name}: expected real numbers, got {why}", item=name)
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputError(f"{name}: expected numbers, got {type(value).__name__} ({exc})", item=name) from None


def distinct_digits(value: float, *bounds: float) -> tuple[str, ...]:
    """``value`` and ``bounds`` as text with the fewest significant digits (at least 6) that tell each
    bound apart from the value, so a message shows the excess: ``6.2831853072`` vs ``6.28318530718``."""
    v = float(value)
    for digits in range(6, 18):
        texts = tuple(f"{x:.{digits}g}" for x in (v, *map(float, bounds)))
        if all(t != texts[0] or float(b) == v for t, b in zip(texts[1:], bounds, strict=True)):
            return texts
    return tuple(repr(float(x)) for x in (v, *bounds))


def check_times(
    times: Any, name: str = "times", *, count: int | None = None, counted: str = "waypoints"
) -> np.ndarray:
    """Validate knot times: ``(n,)``, n >= 2, finite, strictly increasing [s]; returns a float copy.

    Args:
        times: the knot times [s].
        name: the name used in error messages.
        count: the expected number of times (e.g. the number of waypoints), or None.
        counted: what ``count`` counts, for the message ("expected 5 times for 5 rotations, got 4").

    Raises:
        InputError: naming the first offending time.
    """
    t = as_float_array(times, name)
    if t.ndim != 1:
        raise InputError(f"{name} must have shape (n,), got {t.shape}", item=name)
    if count is not None and t.shape[0] != count:
        raise InputError(f"{name}: expected {count} times for {count} {counted}, got {t.shape[0]}", item=name)
    if t.shape[0] < 2:
        raise InputError(f"{name}: need at least 2 waypoints, got {t.shape[0]}", item=name)
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise InputError(f"{name}[{bad[0]}] = {float(t[bad[0]])} is not finite", item=f"{name}[{bad[0]}]")
    big = np.flatnonzero(np.abs(t) > MAX_TIME)
    if big.size:
        k = big[0]
        raise InputError(
            f"{name}[{k}] = {float(t[k])!r} s is beyond the supported +-{MAX_TIME:g} s", item=f"{name}[{k}]"
        )
    step = np.flatnonzero(np.diff(t) <= 0.0)
    if step.size:
        k = step[0] + 1
        raise InputError(
            f"{name} must be strictly increasing: {name}[{k}] = {float(t[k])!r} "
            f"<= {name}[{k - 1}] = {float(t[k - 1])!r}",
            item=f"{name}[{k}]",
        )
    dt = np.diff(t)
    short = np.flatnonzero((dt < MIN_SEGMENT_DURATION) | (dt > MAX_SEGMENT_DURATION))
    if short.size:
        k = short[0]
        raise InputError(
            f"segment {k} ({name}[{k}] to {name}[{k + 1}]) lasts {float(dt[k]):.6g} s, outside the supported "
            f"[{MIN_SEGMENT_DURATION:g}, {MAX_SEGMENT_DURATION:g}] s (the cubic's coefficients scale with "
            "1/dt^3)",
            item=f"{name}[{k + 1}]",
        )
    return t


def _is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))


def check_duration(value: Any, name: str = "duration") -> float:
    """A duration [s]: a number, finite, in ``[MIN_SEGMENT_DURATION, MAX_SEGMENT_DURATION]``.

    Raises:
        LimitError: not a number, not finite, ``<= 0`` or outside the supported range (naming ``name``).
    """
    from planner.errors import LimitError

    if not _is_number(value):
        raise LimitError(f"{name} must be a number > 0 s, got {value!r}", item=name, value=value)
    v = float(value)
    if not (v > 0.0 and v != np.inf):  # also NaN
        raise LimitError(f"{name} must be finite and > 0 s, got {value!r}", item=name, value=v, lower=0.0)
    if not (MIN_SEGMENT_DURATION <= v <= MAX_SEGMENT_DURATION):
        raise LimitError(
            f"{name} = {v:.6g} s is outside the supported [{MIN_SEGMENT_DURATION:g}, "
            f"{MAX_SEGMENT_DURATION:g}] s (the range rule of planner.checks)",
            item=name,
            value=v,
            lower=MIN_SEGMENT_DURATION,
            upper=MAX_SEGMENT_DURATION,
        )
    return v


def check_time(value: Any, name: str = "start_time") -> float:
    """A time [s]: a number, finite, ``|t| <= MAX_TIME``.

    Raises:
        InputError: naming ``name``.
    """
    if not _is_number(value) or not np.isfinite(value):
        raise InputError(f"{name} must be a finite time [s], got {value!r}", item=name)
    t = float(value)
    if abs(t) > MAX_TIME:
        raise InputError(f"{name} = {t!r} s is beyond the supported +-{MAX_TIME:g} s", item=name)
    return t


def check_span(start_time: Any, duration: Any) -> tuple[float, float]:
    """The span of a two-orientation trajectory: ``start_time`` [s] (finite, ``|t| <= MAX_TIME``, also at
    its end) and ``duration`` [s] (:func:`check_duration`); the same rule as :func:`check_times`.

    Returns:
        ``(start_time, duration)`` as floats.

    Raises:
        InputError (LimitError for the duration): naming ``start_time`` or ``duration``.
    """
    t0 = check_time(start_time, "start_time")
    T = check_duration(duration)
    if abs(t0 + T) > MAX_TIME:
        raise InputError(
            f"start_time + duration = {t0 + T!r} s is beyond the supported +-{MAX_TIME:g} s", item="duration"
        )
    if not (t0 + T) - t0 > 0.0:
        raise InputError(
            f"duration {T:g} s is below the time resolution at start_time = {t0:.6g} s", item="duration"
        )
    return t0, T


def check_magnitudes(v: np.ndarray, name: str, limit: float, unit: str) -> None:
    """Finite vectors ``(n, 3)`` whose norms must not exceed ``limit`` [unit]; norms are taken without
    overflow (scaled by the largest component).

    Raises:
        InputError: naming the first offending vector (``name[i]``, or ``name`` for one), its norm and
            the limit.
    """
    if not v.size:
        return
    big = np.max(np.abs(v), axis=-1)
    rows = np.flatnonzero(big > limit / np.sqrt(3.0))
    if not rows.size:
        return
    norms = big[rows] * np.linalg.norm(v[rows] / big[rows, None], axis=-1)
    over = np.flatnonzero(norms > limit)
    if over.size:
        i = int(rows[over[0]])
        which = name if v.shape[0] == 1 else f"{name}[{i}]"
        raise InputError(
            f"{which}: |{name}| = {float(norms[over[0]]):.6g} {unit} is beyond the supported "
            f"{limit:g} {unit}",
            item=which,
        )


def check_angular_rate(value: Any, name: str) -> np.ndarray:
    """A ``(3,)`` angular velocity [rad/s]: numbers, finite, ``|w| <= MAX_ANGULAR_RATE``; returns a copy.

    Raises:
        InputError: naming ``name`` (shape, NaN/inf, or the magnitude against the limit).
    """
    v = as_float_array(value, name)
    if v.shape != (3,):
        raise InputError(f"{name} must have shape (3,), got {v.shape}", item=name)
    if not np.isfinite(v).all():
        raise InputError(f"{name} contains NaN or inf: {v}", item=name)
    check_magnitudes(v[None], name, MAX_ANGULAR_RATE, "rad/s")
    return v


def check_angles(phi: np.ndarray, name: str) -> None:
    """Rotation vectors ``(n, 3)`` (finite, already checked) within ``|phi| <= MAX_ANGLE`` [rad]."""
    check_magnitudes(phi, name, MAX_ANGLE, "rad")


EXTRAPOLATE = (None, "hold")
"""Allowed ``extrapolate`` values: None (times outside the span raise) or ``"hold"`` (hold the ends)."""


def check_extrapolate(value: Any) -> str | None:
    """Validate an ``extrapolate`` option (None or ``"hold"``)."""
    if value not in EXTRAPOLATE:
        raise InputError(f"extrapolate must be None (raise) or 'hold', got {value!r}", item="extrapolate")
    return value


def check_sample_times(t: Any, start: float, end: float, *, hold: bool = False) -> np.ndarray:
    """Validate sample times: finite and (unless ``hold``) inside ``[start, end]`` [s].

    Returns a float array of the same shape (scalar or ``(m,)``).

    Raises:
        InputError: a time outside the span (never silently extrapolated) or not finite, naming it.
    """
    why = _refusal(t)
    if why is not None:
        raise InputError(f"sample time: expected a time [s] or a 1-D array of times, got {why}", item="t")
    try:
        ta = np.asarray(t, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputError(
            f"sample time: expected a time [s] or a 1-D array of times: {exc}", item="t"
        ) from None
    if ta.ndim > 1:
        raise InputError(f"sample time: expected a scalar or shape (m,), got {ta.shape}", item="t")
    flat = ta.reshape(-1)
    outside = np.zeros(flat.shape, dtype=bool) if hold else (flat < start) | (flat > end)
    bad = np.flatnonzero(~np.isfinite(flat) | outside)
    if bad.size:
        v = float(flat[bad[0]])
        what = "not finite" if not np.isfinite(v) else "outside the trajectory"
        raise InputError(
            f"sample time {v!r} is {what} [{start!r}, {end!r}] s ({bad.size} of {flat.size} bad; "
            "extrapolate='hold' holds the ends)",
            item="t",
        )
    return ta


def _check_rotation_stack(m: np.ndarray, label, project: bool = True) -> np.ndarray:
    """Validate (n, 3, 3) finite matrices as rotations; return them re-orthonormalized (through the
    unit quaternion), or with ``project=False`` as given (C-contiguous float64: the caller projects).
    ``label(i)`` names matrix ``i`` in messages."""
    m = np.ascontiguousarray(m, dtype=float)
    n = m.shape[0]
    bad = ~np.isfinite(m).all(axis=(1, 2))
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{label(i)} contains NaN or inf", item=_item(label, i))
    err = np.empty(n)
    det = np.empty(n)
    _k.rotation_check(m, err, det)
    worst = int(np.argmax(err)) if n else 0
    if n and err[worst] > ROTATION_TOLERANCE:
        raise InputError(
            f"{label(worst)} is not a rotation matrix: max |R^T R - I| = {err[worst]:.3g} exceeds the "
            f"tolerance {ROTATION_TOLERANCE:g}",
            item=_item(label, worst),
        )
    neg = det < 0.0
    if neg.any():
        i = int(np.argmax(neg))
        raise InputError(
            f"{label(i)} has det = {det[i]:.6g}: a reflection, not a rotation", item=_item(label, i)
        )
    if not project:
        return m
    out = np.empty_like(m)
    _k.project_batch(m, out)
    return out


def _item(label, i: int) -> str:
    name = label(i)
    return f"waypoint {i}" if name.endswith(f"[{i}]") else name


def as_rotations(rotations: Any, name: str = "rotations", *, project: bool = True) -> np.ndarray:
    """``(n, 3, 3)`` rotation matrices from matrices or a scipy ``Rotation``, validated within
    :data:`ROTATION_TOLERANCE` (orthonormal, det > 0, finite) and re-orthonormalized (with
    ``project=False``: validated only, C-contiguous float64, possibly the caller's own array; for a
    caller that projects them where it stores them, e.g. :func:`planner._kernels.segments`).

    Raises:
        InputError: a wrong shape, NaN/inf, a non-orthonormal matrix or a reflection, naming the waypoint
            (``rotations[3] is not a rotation matrix: max |R^T R - I| = 0.02 exceeds ...``).
    """
    if isinstance(rotations, Rotation):
        m = rotations.as_matrix().reshape(-1, 3, 3)
    else:
        why = _refusal(rotations)
        if why is not None:
            raise InputError(f"{name}: expected real rotation matrices, got {why}", item=name)
        try:
            m = np.asarray(rotations, dtype=float)
        except (TypeError, ValueError, OverflowError) as e:
            raise InputError(
                f"{name} must be an (n, 3, 3) array of rotation matrices: {e}", item=name
            ) from None
        if m.ndim != 3 or m.shape[1:] != (3, 3):
            raise InputError(f"{name} must have shape (n, 3, 3), got {m.shape}", item=name)
    return _check_rotation_stack(m, lambda i: f"{name}[{i}]", project)


def as_rotation(value: Any, name: str) -> np.ndarray:
    """One ``(3, 3)`` rotation matrix from a matrix or a single scipy ``Rotation``; the checks of
    :func:`as_rotations`."""
    if isinstance(value, Rotation):
        if not value.single:
            raise InputError(f"{name} must be a single rotation, got a stack of {len(value)}", item=name)
        m = value.as_matrix()[None]
    else:
        m = as_float_array(value, name)
        if m.shape != (3, 3):
            raise InputError(f"{name} must be a (3, 3) rotation matrix, got shape {m.shape}", item=name)
        m = m[None]
    return _check_rotation_stack(m, lambda i: name)[0]


def check_real(value: Any, name: str, what: str) -> float:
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
