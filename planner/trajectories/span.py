"""The time span every trajectory shares: knot times, start, end, duration and the ``extrapolate`` mode.

A trajectory class stores its knot times ``(n,)`` [s] in ``_times`` and its mode in ``_extrapolate``
(None: sampling outside ``[start_time, end_time]`` raises; ``"hold"``: the ends are held with zero
rates), and inherits the read-only accessors from :class:`TimeSpan`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["TimeSpan"]


class TimeSpan:
    """Read-only time accessors over ``self._times`` ``(n,)`` [s] and ``self._extrapolate``."""

    _times: np.ndarray
    _extrapolate: str | None

    @property
    def times(self) -> np.ndarray:
        """Knot times ``(n,)`` [s], strictly increasing (a read-only view)."""
        view = self._times.view()
        view.flags.writeable = False
        return view

    @property
    def start_time(self) -> float:
        """``times[0]`` [s]."""
        return float(self._times[0])

    @property
    def end_time(self) -> float:
        """``times[-1]`` [s]."""
        return float(self._times[-1])

    @property
    def duration(self) -> float:
        """``times[-1] - times[0]`` [s]."""
        return float(self._times[-1] - self._times[0])

    @property
    def extrapolate(self) -> str | None:
        """None (times outside the span raise) or ``"hold"`` (the end values, zero rates)."""
        return self._extrapolate
