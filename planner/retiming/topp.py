"""Time-optimal path parameterization on the grid with TOPP-RA (the ``toppra`` package).

``toppra`` solves, in ``x = sdot^2`` and ``u = sddot`` (``x_{i+1} = x_i + 2 (s_{i+1} - s_i) u_i``), the
largest ``x`` at every grid point subject to the canonical rows of
:func:`planner.retiming.constraints.build_rows`: a backward pass computes the controllable sets
``K_i``, a greedy forward pass takes the largest controllable ``x`` at each step (Pham and Pham, "A New
Approach to Time-Optimal Path Parameterization based on Reachability Analysis", IEEE T-RO 2018).

**Ends.** Where the path speed vanishes at an end (a rest end of the reference: ``q_s = 0``), the tool
is at rest whatever ``sdot`` is, so that end's set is left free, ``[0, x_max]``: the law starts (ends)
at the largest controllable ``sdot``, which the acceleration limits bound. Elsewhere a rest end is
``sdot = 0``; a given end speed fixes ``x`` there.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint
from toppra.constraint.linear_constraint import LinearConstraint, canlinear_colloc_to_interpolate
from toppra.interpolator import AbstractGeometricPath

from planner.errors import PlannerError
from planner.retiming.constraints import LimitRows

__all__ = ["solve_topp"]

toppra.setup_logging("ERROR")


class _GridPath(AbstractGeometricPath):
    """The path as toppra sees it: only its interval (the rows are precomputed on the grid)."""

    def __init__(self, s: np.ndarray, dof: int) -> None:
        self._s = s
        self._dof = dof

    def __call__(self, path_positions: Any, order: int = 0) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError("the retiming path is evaluated on its grid only")

    @property
    def dof(self) -> int:
        return self._dof

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([self._s[0], self._s[-1]])


class _AccelerationRows(LinearConstraint):
    """``-hi <= a u + b x <= hi`` on the grid, interpolation discretization."""

    def __init__(self, rows: LimitRows) -> None:
        super().__init__()
        self._rows = rows
        self.identical = True
        self.discretization_type = toppra.constraint.DiscretizationType.Interpolation

    def compute_constraint_params(self, path: Any, gridpoints: Any, *args: Any, **kwargs: Any):
        a, b, hi = self._rows.a, self._rows.b, self._rows.hi
        m = hi.shape[0]
        F = np.vstack([np.eye(m), -np.eye(m)])
        g = np.concatenate([hi, hi])
        return canlinear_colloc_to_interpolate(a, b, np.zeros_like(a), F, g, None, None, gridpoints,
                                               identical=True)  # fmt: skip


class _SpeedRows(LinearConstraint):
    """``0 <= x <= x_max`` on the grid."""

    def __init__(self, x_max: np.ndarray) -> None:
        super().__init__()
        self._x_max = x_max

    def compute_constraint_params(self, path: Any, gridpoints: Any, *args: Any, **kwargs: Any):
        xbound = np.stack([np.zeros_like(self._x_max), self._x_max], axis=1)
        return None, None, None, None, None, None, xbound


class _TOPPRA(toppra.algorithm.TOPPRA):
    """toppra's TOPP-RA with a given end set ``[x_lo, x_hi]`` (toppra's own takes one end value)."""

    end_set: tuple[float, float] = (0.0, 0.0)

    def compute_controllable_sets(self, sdmin: float, sdmax: float) -> np.ndarray:
        lo, hi = self.end_set
        return super().compute_controllable_sets(np.sqrt(lo), np.sqrt(hi))


def _end_cap(rows: LimitRows, end: int) -> float:
    """The largest ``x`` at a free end (``end`` = 0 or -1): its velocity bound and its neighbour's, and
    ``|b| x <= hi`` for the rows without ``u`` at the end (``a = 0``: a rest end, where ``u`` moves
    nothing) with the larger ``|b|`` of the end and its neighbour.

    The grid imposes the rows at the grid points only; where the path's acceleration vanishes at a rest
    end as well (``b = 0`` there: a quintic end), nothing bounds ``x`` at the end point itself, and the
    law would leave it at the cap and exceed the acceleration limits inside the first interval (by 45 %
    on a quintic rotation). Capping the end with its neighbour's rows and speed bound keeps the law
    within the limits over the first interval, where ``x`` is nearly constant (a tight end set also
    keeps toppra's LPs well conditioned)."""
    near = 1 if end == 0 else -2
    cap = float(min(rows.x_max[end], rows.x_max[near]))
    a = np.abs(rows.a[end])
    b = np.maximum(np.abs(rows.b[end]), np.abs(rows.b[near]))
    only_x = (a <= 1e-12 * max(1.0, float(a.max(initial=0.0)))) & (b > 0)
    if only_x.any():
        cap = min(cap, float(np.min(rows.hi[only_x] / b[only_x])))
    return cap


def solve_topp(
    s: np.ndarray, rows: LimitRows, *, x_start: float | None, x_end: float | None
) -> tuple[np.ndarray, np.ndarray]:
    """The time-optimal ``x_i = sdot_i^2`` on the grid ``s`` and the controllable sets ``K``.

    Args:
        s: grid ``(n,)``.
        rows: the limits' canonical rows.
        x_start, x_end: ``sdot^2`` at the ends, or None for a free end (``[0, x_max]``).

    Returns:
        ``x`` ``(n,)`` and ``K`` ``(n, 2)``.

    Raises:
        PlannerError: no feasible parameterization (names the first grid point without one).
    """
    x_max = rows.x_max.copy()
    if x_start is None:
        x_max[0] = _end_cap(rows, 0)
    constraints: list[LinearConstraint] = [_SpeedRows(x_max)]
    if rows.hi.shape[0]:
        constraints.append(_AccelerationRows(rows))
    algo = _TOPPRA(constraints, _GridPath(s, 1), gridpoints=s, solver_wrapper="seidel")
    algo.end_set = (0.0, _end_cap(rows, -1)) if x_end is None else (x_end, x_end)
    K = algo.compute_controllable_sets(0.0, 0.0)
    bad = np.flatnonzero(np.isnan(K).any(axis=1) | (K[:, 1] < K[:, 0] - 1e-12))
    if bad.size:
        i = int(bad[-1])
        raise PlannerError(
            f"no feasible time law: the path cannot be followed within the limits from s = {s[i]:.6g} "
            f"(t = {s[i]:.6g} s on the original reference) to the end"
        )
    x0 = float(K[0, 1]) if x_start is None else float(x_start)
    if x0 > K[0, 1] + 1e-9 * max(1.0, K[0, 1]):
        raise PlannerError(
            f"start speed sdot = {np.sqrt(x0):.6g} is too fast to stay within the limits; at most "
            f"{np.sqrt(K[0, 1]):.6g} at s = {s[0]:.6g} (t = {s[0]:.6g} s on the original reference)"
        )
    algo.compute_controllable_sets = lambda sdmin, sdmax: K  # type: ignore[method-assign]
    _, sd, _ = algo.compute_parameterization(np.sqrt(min(x0, K[0, 1])), 0.0)
    if sd is None or np.isnan(sd).any():
        raise PlannerError("TOPP-RA's forward pass failed (numerical trouble on a badly conditioned path)")
    return sd**2, K
