"""Checks at the boundary shared by every trajectory: numeric arrays, rotation matrices, knot times,
sample times and the ``extrapolate`` option. Each raises :class:`~planner.errors.InputError` naming the
offending item (which time, expected vs. got), so all trajectory classes fail the same way on the same
bad input.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from planner import _kernels as _k
from planner.errors import InputError

__all__ = [
    "EXTRAPOLATE",
    "MAX_SEGMENT_DURATION",
    "MAX_TIME",
    "MIN_SEGMENT_DURATION",
    "ROTATION_TOLERANCE",
    "UNIT_QUATERNION_TOLERANCE",
    "as_float_array",
    "as_rotation",
    "as_rotations",
    "check_extrapolate",
    "check_sample_times",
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


def _check_rotation_stack(m: np.ndarray, label) -> np.ndarray:
    """Validate (n, 3, 3) finite matrices as rotations; return them re-orthonormalized (through the
    unit quaternion). ``label(i)`` names matrix ``i`` in messages."""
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
    out = np.empty_like(m)
    _k.project_batch(m, out)
    return out


def _item(label, i: int) -> str:
    name = label(i)
    return f"waypoint {i}" if name.endswith(f"[{i}]") else name


def as_rotations(rotations: Any, name: str = "rotations") -> np.ndarray:
    """``(n, 3, 3)`` rotation matrices from matrices or a scipy ``Rotation``, validated within
    :data:`ROTATION_TOLERANCE` (orthonormal, det > 0, finite) and re-orthonormalized.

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
    return _check_rotation_stack(m, lambda i: f"{name}[{i}]")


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
