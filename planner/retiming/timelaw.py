"""Time laws ``s(t)``: the TOPP-RA law (piecewise constant ``sddot``) and its jerk-limited smoothing.

**TOPP law.** On each grid interval ``[s_i, s_{i+1}]`` the path acceleration is the constant
``u_i = (x_{i+1} - x_i) / (2 (s_{i+1} - s_i))`` (``x = sdot^2``), so with ``tau = t - t_i``

    s = s_i + sdot_i tau + u_i tau^2 / 2,   sdot = sdot_i + u_i tau,   sddot = u_i,
    t_{i+1} - t_i = 2 (s_{i+1} - s_i) / (sdot_i + sdot_{i+1}),

exactly: the retimed reference's rates are the exact derivatives of its attitude.

**Smoothed law.** ``sddot`` of the TOPP law jumps at the grid points (bang-bang), so its jerk is
unbounded. The moving average over a window ``w`` (the law held at ``s_0`` before its start and at
``s_end`` after its end),

    s_w(t) = (S(t + w/2) - S(t - w/2)) / w,    S(t) = int_{t_0}^t s,

has ``sdot_w = (s(t + w/2) - s(t - w/2)) / w``, ``sddot_w = (sdot(.+) - sdot(.-)) / w`` and a bounded
``sdddot_w = (sddot(.+) - sddot(.-)) / w``; slowed down ``lam >= 1`` times (``s(t / lam)``) its velocity
terms scale by ``1/lam``, accelerations ``1/lam^2``, jerks ``1/lam^3``. It lasts ``lam (T + w)``.
The law smoothed starts and ends with ``sdot = 0`` (a free end's jump of ``sdot`` from the held ``s_0``
would enter the window as a jump of ``sddot_w``, a jerk spike, where the path speed no longer vanishes).
"""

from __future__ import annotations

import numpy as np

from planner.errors import PlannerError

__all__ = ["SmoothedLaw", "TOPPLaw"]


class TOPPLaw:
    """The piecewise-quadratic ``s(t)`` through ``x_i = sdot_i^2`` on the grid ``s_i``, from ``t = 0``.

    Raises:
        PlannerError: two consecutive zero speeds (the law stalls; names ``s``).
    """

    def __init__(self, s: np.ndarray, x: np.ndarray) -> None:
        s = np.asarray(s, dtype=float)
        x = np.maximum(np.asarray(x, dtype=float), 0.0)
        sd = np.sqrt(x)
        ds = np.diff(s)
        both = sd[:-1] + sd[1:]
        if np.any(both <= 0.0):
            i = int(np.flatnonzero(both <= 0.0)[0])
            raise PlannerError(
                f"the time law stalls between s = {s[i]:.6g} and {s[i + 1]:.6g} (zero path speed at both "
                "ends of the interval): no motion is feasible there within the limits"
            )
        self.s, self.sdot = s, sd
        self.u = (x[1:] - x[:-1]) / (2.0 * ds)
        self.t = np.concatenate([[0.0], np.cumsum(2.0 * ds / both)])
        # integral of s over each interval, for the moving average
        dt = np.diff(self.t)
        seg = s[:-1] * dt + sd[:-1] * dt**2 / 2.0 + self.u * dt**3 / 6.0
        self._S = np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def duration(self) -> float:
        """[s]."""
        return float(self.t[-1])

    def _index(self, t: np.ndarray):
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.u.shape[0] - 1)
        return k, t - self.t[k]

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``s, sdot, sddot, sdddot`` at times ``t`` in ``[0, duration]`` (held outside: rest)."""
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, 0.0, self.t[-1])
        k, tau = self._index(tc)
        u = self.u[k]
        s = self.s[k] + self.sdot[k] * tau + 0.5 * u * tau * tau
        sd = self.sdot[k] + u * tau
        inside = (t >= 0.0) & (t <= self.t[-1])
        return s, np.where(inside, sd, 0.0), np.where(inside, u, 0.0), np.zeros_like(s)

    def integral(self, t: np.ndarray) -> np.ndarray:
        """``S(t) = int_0^t s`` [s^2], with ``s`` held at its end values outside ``[0, duration]``."""
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, 0.0, self.t[-1])
        k, tau = self._index(tc)
        S = self._S[k] + self.s[k] * tau + self.sdot[k] * tau**2 / 2.0 + self.u[k] * tau**3 / 6.0
        return S + np.minimum(t, 0.0) * self.s[0] + np.maximum(t - self.t[-1], 0.0) * self.s[-1]

    def time_at(self, s: np.ndarray) -> np.ndarray:
        """The time [s] at which the law reaches ``s`` (the inverse of ``s(t)`` on its grid)."""
        s = np.clip(np.asarray(s, dtype=float), self.s[0], self.s[-1])
        k = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, self.u.shape[0] - 1)
        d = s - self.s[k]
        disc = np.sqrt(np.maximum(self.sdot[k] ** 2 + 2.0 * self.u[k] * d, 0.0))
        with np.errstate(invalid="ignore", divide="ignore"):
            tau = np.where(d > 0, 2.0 * d / (self.sdot[k] + disc), 0.0)
        return self.t[k] + tau


class SmoothedLaw:
    """The moving average of a :class:`TOPPLaw` over ``window`` [s], slowed down ``slowdown`` times."""

    def __init__(self, base: TOPPLaw, window: float, slowdown: float) -> None:
        self.base, self.w, self.lam = base, float(window), float(slowdown)

    @property
    def duration(self) -> float:
        """``slowdown (T + window)`` [s]."""
        return self.lam * (self.base.duration + self.w)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``s, sdot, sddot, sdddot`` at times ``t`` in ``[0, duration]``."""
        b, w, lam = self.base, self.w, self.lam
        tb = np.asarray(t, dtype=float) / lam - 0.5 * w  # base time of the window's centre
        hi, lo = tb + 0.5 * w, tb - 0.5 * w
        s = (b.integral(hi) - b.integral(lo)) / w
        s_hi, sd_hi, sdd_hi, _ = b.evaluate(hi)
        s_lo, sd_lo, sdd_lo, _ = b.evaluate(lo)
        return s, (s_hi - s_lo) / (w * lam), (sd_hi - sd_lo) / (w * lam**2), (sdd_hi - sdd_lo) / (w * lam**3)

    def time_at(self, s: np.ndarray) -> np.ndarray:
        """The time [s] at which the law reaches ``s`` (bisection on the monotone ``s(t)``)."""
        s = np.asarray(s, dtype=float)
        lo = np.zeros_like(s)
        hi = np.full_like(s, self.duration)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            below = self.evaluate(mid)[0] < s
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        return 0.5 * (lo + hi)
