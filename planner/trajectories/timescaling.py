"""Scalar time scalings ``s(tau)`` from 0 to 1 over a normalized time ``tau = (t - t0) / T`` in [0, 1].

A path parametrized by ``s`` (the angle-axis difference ``x = s dx``, slerp, RPY interpolation) takes
its rates from the scaling by the chain rule: ``ds/dt = s'(tau) / T``, ``d2s/dt2 = s''(tau) / T^2``.

| name | ``s(tau)`` | peak ``s'`` | peak ``abs(s'')`` | end rates | end accelerations |
| --- | --- | --- | --- | --- | --- |
| ``cubic`` | ``3 tau^2 - 2 tau^3`` | 1.5 (at 1/2) | 6 (at 0 and 1) | 0 | +-6 |
| ``quintic`` | ``10 tau^3 - 15 tau^4 + 6 tau^5`` | 1.875 (1/2) | 5.7735 (``1/2 -+ sqrt(3)/6``) | 0 | 0 |
| ``linear`` | ``tau`` | 1 | 0 (steps at the ends) | 1 | 0 |

The peaks give the shortest duration meeting a speed limit ``w`` and an acceleration limit ``a`` for a
rotation of angle ``theta`` in closed form: ``T = max(peak_s' theta / w, sqrt(peak_s'' theta / a))``
(:meth:`TimeScaling.min_duration`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.errors import InputError, LimitError

__all__ = ["CUBIC", "LINEAR", "QUINTIC", "TimeScaling", "get_time_scaling"]


@dataclass(frozen=True)
class TimeScaling:
    """A polynomial time scaling ``s(tau)`` with ``s(0) = 0``, ``s(1) = 1``.

    Attributes:
        name: ``"cubic"``, ``"quintic"`` or ``"linear"``.
        coefficients: polynomial coefficients of ``s`` in increasing powers of ``tau``.
        peak_velocity: ``max |s'(tau)|`` over [0, 1] (dimensionless).
        peak_acceleration: ``max |s''(tau)|`` over [0, 1] (dimensionless).
    """

    name: str
    coefficients: tuple[float, ...]
    peak_velocity: float
    peak_acceleration: float

    def evaluate(
        self, tau: np.ndarray | float
    ) -> tuple[np.ndarray | np.floating, np.ndarray | np.floating, np.ndarray | np.floating]:
        """Return ``(s, s', s'')`` at normalized times ``tau`` (clipped to [0, 1]).

        Arrays for an array ``tau``; numpy scalars for a scalar (or 0-d) ``tau``.

        Derivatives are with respect to ``tau``; divide by ``T`` and ``T^2`` for time derivatives.
        """
        tau = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
        c = np.asarray(self.coefficients)
        p = np.polynomial.polynomial
        return p.polyval(tau, c), p.polyval(tau, p.polyder(c)), p.polyval(tau, p.polyder(c, 2))

    def min_duration(self, angle: float, max_velocity: float, max_acceleration: float | None = None) -> float:
        """Shortest duration [s] that moves through ``angle`` [rad] within the limits.

        Args:
            angle: the total path length in ``s`` units times the rotation angle [rad], >= 0.
            max_velocity: speed limit [rad/s], > 0.
            max_acceleration: acceleration limit [rad/s^2], > 0, or None for no limit.

        Raises:
            LimitError: a non-positive or non-finite limit, or a negative angle.
        """
        _check_positive("max_velocity", max_velocity)
        if max_acceleration is not None:
            _check_positive("max_acceleration", max_acceleration)
        if not math.isfinite(angle) or angle < 0.0:
            raise LimitError(f"angle must be finite and >= 0 rad, got {angle}", item="angle", value=angle)
        t_v = self.peak_velocity * angle / max_velocity
        if max_acceleration is None or self.peak_acceleration == 0.0:
            return t_v
        return max(t_v, math.sqrt(self.peak_acceleration * angle / max_acceleration))


def _check_positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value)) or value <= 0:
        raise LimitError(f"{name} must be finite and > 0, got {value!r}", item=name, value=value)


CUBIC = TimeScaling("cubic", (0.0, 0.0, 3.0, -2.0), 1.5, 6.0)
QUINTIC = TimeScaling("quintic", (0.0, 0.0, 0.0, 10.0, -15.0, 6.0), 1.875, 10.0 / math.sqrt(3.0))
LINEAR = TimeScaling("linear", (0.0, 1.0), 1.0, 0.0)

_BY_NAME = {s.name: s for s in (CUBIC, QUINTIC, LINEAR)}


def get_time_scaling(scaling: str | TimeScaling) -> TimeScaling:
    """Look a time scaling up by name (``"cubic"``, ``"quintic"``, ``"linear"``), or pass one through.

    Raises:
        InputError: an unknown name (lists the known ones).
    """
    if isinstance(scaling, TimeScaling):
        return scaling
    try:
        return _BY_NAME[str(scaling).lower()]
    except KeyError:
        raise InputError(
            f"unknown time scaling {scaling!r}; known: {', '.join(sorted(_BY_NAME))}",
            item="time_scaling",
        ) from None
