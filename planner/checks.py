"""Checks at the boundary shared by every trajectory: numeric arrays, knot times, sample times and the
``extrapolate`` option. Each raises :class:`~planner.errors.InputError` naming the offending item
(which time, expected vs. got), so all trajectory classes fail the same way on the same bad input.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planner.errors import InputError

__all__ = ["EXTRAPOLATE", "as_float_array", "check_extrapolate", "check_sample_times", "check_times"]


def as_float_array(value: Any, name: str) -> np.ndarray:
    """``np.array(value, dtype=float)`` (a copy), with an InputError naming ``name`` for input that is not
    numeric or is ragged."""
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected numbers, got {type(value).__name__} ({exc})", item=name) from None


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
        raise InputError(
            f"{name}: expected {count} times for {count} {counted}, got {t.shape[0]}", item=name
        )
    if t.shape[0] < 2:
        raise InputError(f"{name}: need at least 2 waypoints, got {t.shape[0]}", item=name)
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        raise InputError(f"{name}[{bad[0]}] = {float(t[bad[0]])} is not finite", item=f"{name}[{bad[0]}]")
    step = np.flatnonzero(np.diff(t) <= 0.0)
    if step.size:
        k = step[0] + 1
        raise InputError(
            f"{name} must be strictly increasing: {name}[{k}] = {float(t[k])!r} "
            f"<= {name}[{k - 1}] = {float(t[k - 1])!r}",
            item=f"{name}[{k}]",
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
    try:
        ta = np.asarray(t, dtype=float)
    except (TypeError, ValueError) as exc:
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
