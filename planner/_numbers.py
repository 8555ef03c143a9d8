"""The one test of "a finite real number" shared by the settings dataclasses (:class:`IKGains`,
:class:`CollisionSettings`, :class:`Tolerances`), in a light module: the command line reads their
defaults without numpy's or the solver's imports."""

from __future__ import annotations

import math
import numbers


def finite_real(x: object) -> bool:
    """Whether ``x`` is a finite real number: not a bool, not text, not complex; an int beyond float
    range counts as not finite (``math.isfinite`` would raise OverflowError on it)."""
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        return False
    try:
        return math.isfinite(x)
    except OverflowError:
        return False
