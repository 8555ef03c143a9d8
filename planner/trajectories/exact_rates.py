"""The globalised solver of the exact spline's waypoint rates (``OrientationSpline(method="exact")``).

The unknowns are the body angular velocities ``W = (w_0 .. w_{n-1})`` ``(n, 3)`` [rad/s] at the
waypoints; the equations ``F(W) = 0`` are the continuity of the true angular acceleration at every
interior waypoint plus the two end rows (module docstring of :mod:`planner.trajectories.orientation`).
``F`` is the sum of a linear part and a term ``q`` quadratic in the rates; its Jacobian is
block-tridiagonal (3x3 blocks), so every step below costs O(n): one compiled pass
(``_kernels.exact_system``: the residual, the Jacobian blocks and their block-Thomas elimination row by
row from both ends toward the middle row, then the back substitution outward; pivoted ``solve_banded``
if a pivot breaks down) and, for the trust region, two block matrix-vector products. From
``PARALLEL_BUILD_MIN`` waypoints the two halves of each pass run on two threads
(:func:`planner.trajectories._sampling.build_in_halves`): the same operations, so the same bits.
Where Newton's quadratic rate predicts that a trial point converges, it is evaluated without the
factorization (the same iterates, one factorization less).

Strategies, in order, each started only if the previous one failed, within one iteration budget
(``max_iterations`` counts every linear solve):

1. **Newton** with a non-monotone backtracking line search (at most ``NEWTON_STEPS``), started from
   the solution of the linear part (``q = 0``).
2. **Continuation in the quadratic term** (homotopy): the path ``F_s(W) = linear(W) - s q(W) = 0`` from
   ``s = 0`` (the linear start, solved exactly) to ``s = 1``, followed by pseudo-arclength
   continuation (Keller): a tangent predictor and a Newton corrector on the path and the plane
   orthogonal to the tangent (a bordered system solved by two block solves), so the path is followed
   through folds where ``s`` turns back; the arclength step is halved when the corrector fails and
   grown when the path is straight. Where the path crosses ``s = 1`` Newton finishes on the true ``F``.
3. **Powell's dogleg trust region** on the scaled least-squares merit ``|r F|^2 / 2`` (row weights
   ``r_k`` [s^2] and column scales ``c_k`` [s] from the adjacent durations make the scaled system
   dimensionless), from the best point met so far (at most ``TRUST_REGION_STEPS``).
4. **Newton from seeded second starts** until the budget is spent: rates of random directions (a
   local, seeded generator: the result is deterministic) of 0.1, 1 and 10 times ``max |dx| / h`` of
   the segment after each waypoint: for roots the continuation path from the linear start does not
   reach (on the benchmark's one such set, a generic root finder also needed a random start).

The continuation may spend ``CONTINUATION_SHARE`` of the budget, so the later strategies keep theirs.
The result is accepted when the relative residual (the largest residual of a continuity row over the
largest magnitude of the terms of a row) is at most ``tol``; otherwise :class:`ConvergenceError` reports
the smallest residual reached, the waypoint whose row it is largest at, and the strategies tried.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_banded

from planner import _kernels as _k
from planner.errors import ConvergenceError
from planner.trajectories._sampling import build_in_halves, run_both

__all__ = ["ExactRates", "solve_exact_rates"]

NEWTON_STEPS = 40
"""Newton steps of the first strategy before the continuation takes over."""

CONTINUATION_SHARE = 0.4
"""Share of ``max_iterations`` the continuation may spend."""

NONMONOTONE_MEMORY = 5
"""Residuals the non-monotone line search compares a step against."""

TRUST_REGION_STEPS = 100
"""Steps of each trust-region run."""

CORRECTOR_TOLERANCE = 1e-6
"""Relative residual an intermediate continuation point is solved to."""

PREDICTION_MARGIN = 1e3
"""Factor by which Newton's predicted next residual must undercut ``tol`` for the last trial to be
evaluated without factorizing (a speed choice only: the iterates are the same either way)."""


@dataclass(frozen=True, eq=False)
class ExactRates:
    """The solved waypoint body rates ``(n, 3)`` [rad/s], the linear solves used after the start
    (``iterations``), the final relative residual and the strategy that converged (``"newton"``,
    ``"continuation"``, ``"trust region"`` or ``"restart"``)."""

    rates: np.ndarray
    iterations: int
    residual: float
    strategy: str


class _System:
    """The exact continuity system at fixed waypoints: residual, Jacobian blocks and O(n) solves.

    Every :meth:`evaluate` with ``jac`` also solves for the Newton step at that point in the same
    compiled pass (block-Thomas fused with the assembly, the blocks never stored unless
    :attr:`keep_blocks`, which the trust region's products with ``G`` need); :meth:`newton_step`
    hands it out.
    """

    keep_blocks = False

    def __init__(self, dx, h, Jr, Jinv, wb_start, wb_end, cf=None, workers=None):
        n = dx.shape[0] + 1
        self.n = n
        #: the two halves of each pass on two threads (see :func:`planner._kernels.exact_system`)
        self.threaded = build_in_halves(n, workers)
        if cf is None:
            cf = np.empty((n - 1, 3))
            _k.segment_coefficients(dx, cf)
        self.args = (dx, h, Jr, Jinv, cf)
        self._ih = 1.0 / h  # the kernel's reciprocal durations, the same values it used to divide out
        self.nat_s = wb_start is None
        self.nat_e = wb_end is None
        self.ends = np.zeros((2, 3))
        if not self.nat_s:
            self.ends[0] = wb_start
        if not self.nat_e:
            self.ends[1] = wb_end
        self.F = np.empty((n, 3))
        self.Q = np.empty((n, 3))  # the quadratic term per row (evaluate(..., quad=True))
        self.X = np.empty((n, 3))  # G^-1 F at the last evaluation with jac
        self.Z = np.empty((n, 3))  # G^-1 Q at the last evaluation with jac and quad
        self.L = np.empty((n, 3, 3))  # written only with keep_blocks (or for the banded fallback)
        self.D = np.empty((n, 3, 3))
        self.U = np.empty((n, 3, 3))
        self._Cp = np.empty((n, 3, 3))
        self._dp = np.empty((n, 3))
        self._edge = np.zeros((3, 12))
        self._step_ok = False
        self._scales: tuple[np.ndarray, np.ndarray] | None = None

    def _scale_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The scales of the trust region and the continuation, c_k [s] (rates -> angles) and r_k
        [s^2] (rows -> angles), from the adjacent durations (computed on first use: Newton alone
        needs neither)."""
        if self._scales is None:
            n, h = self.n, self.args[1]
            ih = 1.0 / h
            inv = np.zeros(n)
            inv[:-1] += ih
            inv[1:] += ih
            inv2 = np.zeros(n)
            inv2[:-1] += ih * ih
            inv2[1:] += ih * ih
            c = 1.0 / inv
            r = 1.0 / inv2
            if not self.nat_s:
                r[0] = c[0]
            if not self.nat_e:
                r[-1] = c[-1]
            self._scales = (c, r)
        return self._scales

    @property
    def c(self) -> np.ndarray:
        """Column scales c_k [s] (see :meth:`_scale_arrays`)."""
        return self._scale_arrays()[0]

    @property
    def r(self) -> np.ndarray:
        """Row scales r_k [s^2] (see :meth:`_scale_arrays`)."""
        return self._scale_arrays()[1]

    def _run(self, W: np.ndarray, s: float, mode: int, X: np.ndarray) -> tuple[float, float, float]:
        dx, _, Jr, Jinv, cf = self.args
        Cp, dp, edge = self._Cp, self._dp, self._edge
        head = (W, dx, self._ih, Jr, Jinv, cf, self.nat_s, self.nat_e, self.ends, s, mode,
                self.F, self.Q, X, self.L, self.D, self.U, Cp, dp)  # fmt: skip
        if not self.threaded:
            return _k.exact_system(*head, edge)
        # exact_system's steps, each half on its own thread: the same operations, so the same bits
        n = self.n
        m = n // 2
        zero = edge[2]
        zero[:] = 0.0
        top, bottom = run_both(
            lambda: _k.exact_sweep(*head, 0, m, True, zero, zero, False, edge[0]),
            lambda: _k.exact_sweep(*head, m + 1, n, False, zero, zero, False, edge[1]),
        )
        middle = _k.exact_sweep(*head, m, m + 1, True, edge[0], edge[1], True, zero)
        worst = min(top[2], bottom[2], middle[2])
        if worst > 0.0 and not all(run_both(lambda: _k.exact_back(X, Cp, dp, 0, m, True),
                                            lambda: _k.exact_back(X, Cp, dp, m + 1, n, False))):  # fmt: skip
            worst = 0.0
        return max(top[0], bottom[0], middle[0]), max(top[1], bottom[1], middle[1]), worst

    def evaluate(self, W: np.ndarray, s: float = 1.0, jac: bool = True, quad: bool = False) -> float:
        """Fill F at W for the homotopy parameter s and, with ``jac``, the Newton step G^-1 F (G =
        -dF/dW; with ``quad`` also Q, the quadratic term, and G^-1 Q); return the relative residual
        (inf when not finite). Where block-Thomas meets a tiny pivot, the step comes from the pivoted
        banded solve of the blocks."""
        mode = (_k.SYSTEM_JACOBIAN if jac else 0) | (_k.SYSTEM_QUADRATIC if quad else 0)
        if self.keep_blocks:
            mode |= _k.SYSTEM_BLOCKS
        res, scale, pivot = self._run(W, s, mode, self.X)
        if jac:
            ok = pivot > 0.0  # the kernel checks that X is finite
            if ok and quad:  # G^-1 Q: the same factors again, with Q as the right-hand side
                ok = self._run(W, s, _k.SYSTEM_JACOBIAN | _k.SYSTEM_SOLVE_Q, self.Z)[2] > 0.0
            if not ok:  # the blocks, then scipy's pivoted banded solve
                if not self.keep_blocks:
                    self._run(W, s, _k.SYSTEM_BLOCKS | (_k.SYSTEM_QUADRATIC if quad else 0), self.X)
                self.X[:] = _solve_block_banded(self.L, self.D, self.U, self.F)
                if quad:
                    self.Z[:] = _solve_block_banded(self.L, self.D, self.U, self.Q)
                ok = bool(np.isfinite(self.X).all()) and (not quad or bool(np.isfinite(self.Z).all()))
            self._step_ok = ok
        if not (math.isfinite(res) and math.isfinite(scale)):
            return math.inf
        return res / scale if scale > 0.0 else 0.0

    def newton_step(self, out: np.ndarray) -> bool:
        """out = G^-1 F at the last evaluation with ``jac`` (so that W + out zeroes the linearised F);
        False if not finite."""
        out[:] = self.X
        return self._step_ok

    def take_step(self, buffer: np.ndarray) -> tuple[np.ndarray, bool]:
        """:meth:`newton_step` without the copy: returns the step's own array (and whether it is
        finite), taking ``buffer`` (same shape) as the array the next evaluation solves into."""
        step, self.X = self.X, buffer
        return step, self._step_ok

    def G(self, x: np.ndarray) -> np.ndarray:
        """G x for x (n, 3)."""
        y = np.einsum("kpq,kq->kp", self.D, x)
        y[1:] += np.einsum("kpq,kq->kp", self.L[1:], x[:-1])
        y[:-1] += np.einsum("kpq,kq->kp", self.U[:-1], x[1:])
        return y

    def GT(self, y: np.ndarray) -> np.ndarray:
        """G^T y for y (n, 3)."""
        x = np.einsum("kqp,kq->kp", self.D, y)
        x[:-1] += np.einsum("kqp,kq->kp", self.L[1:], y[1:])
        x[1:] += np.einsum("kqp,kq->kp", self.U[:-1], y[:-1])
        return x

    def worst_row(self) -> int:
        """The waypoint whose row has the largest scaled residual |r_k F_k| at the last evaluation."""
        return int(np.argmax(np.abs(self.F).max(axis=1) * self.r))


def _solve_block_banded(L, D, U, F) -> np.ndarray:
    """The block-tridiagonal system as a banded (5, 5) system for scipy's pivoted solve_banded
    (storage ``ab[5 + i - j, j] = A[i, j]``); the fallback when block-Thomas meets a tiny pivot."""
    n = F.shape[0]
    N = 3 * n
    ab = np.zeros((11, N))
    for p in range(3):
        for q in range(3):
            # A[3k+p, 3k+q] = D[k,p,q];  A[3k+p, 3(k+1)+q] = U[k,p,q];  A[3k+p, 3(k-1)+q] = L[k,p,q]
            ab[5 + p - q, 3 * np.arange(n) + q] = D[:, p, q]
            ab[5 + p - q - 3, 3 * np.arange(1, n) + q] = U[:-1, p, q]
            ab[5 + p - q + 3, 3 * np.arange(n - 1) + q] = L[1:, p, q]
    with np.errstate(all="ignore"):
        try:
            return solve_banded((5, 5), ab, F.reshape(-1), check_finite=False).reshape(n, 3)
        except (np.linalg.LinAlgError, ValueError):
            return np.full((n, 3), np.nan)


class _Budget:
    """Counts linear solves against ``max_iterations`` and remembers the best point met."""

    def __init__(self, max_iterations: int, n: int):
        self.left = max_iterations
        self.used = 0
        self.best_rel = math.inf
        self.n = n
        self._best_W: np.ndarray | None = None  # allocated at the first point kept (a fresh (n, 3) array)

    ceiling: int | None = None  # a strategy's own share: spend() refuses beyond it (see share())

    def spend(self) -> bool:
        if self.left <= 0 or (self.ceiling is not None and self.used >= self.ceiling):
            return False
        self.left -= 1
        self.used += 1
        return True

    def share(self, k: int | None) -> None:
        """Let the next strategy spend at most ``k`` more solves (None: no own limit)."""
        self.ceiling = None if k is None else self.used + k

    @property
    def open(self) -> bool:
        """Solves left for the current strategy."""
        return self.left > 0 and (self.ceiling is None or self.used < self.ceiling)

    def note(self, system: _System, W: np.ndarray, rel: float) -> None:
        """Keep W (a copy) if its relative residual ``rel`` is the best met."""
        if rel < self.best_rel:
            self.best_rel = rel
            if self._best_W is None:
                self._best_W = np.empty((self.n, 3))
            self._best_W[:] = W

    def reached(self, rel: float) -> None:
        """Record ``rel`` as met without keeping its point (the caller returns it as the solution)."""
        self.best_rel = min(self.best_rel, rel)

    @property
    def best_W(self) -> np.ndarray:
        """The best point kept (zeros if none was)."""
        if self._best_W is None:
            self._best_W = np.zeros((self.n, 3))
        return self._best_W


def _newton(system, W, s, tol, budget, max_steps, memory=None, spare=None) -> tuple[float, bool]:
    """Damped Newton on F_s from W (in place); returns (relative residual, converged). ``spare``: an
    (n, 3) buffer it may use for its steps (else it allocates one).

    The line search is non-monotone (Grippo, Lampariello, Lucidi 1986): a step is accepted when it
    decreases the relative residual below the largest of the last ``NONMONOTONE_MEMORY`` ones, so the
    full Newton steps that pass through a brief rise of the residual on the way to a root are kept
    (a monotone search stalls there, e.g. at 2e-5 on a set that the full steps solve in 14 steps).
    ``memory=1`` is the monotone search.
    """
    memory = NONMONOTONE_MEMORY if memory is None else memory
    rel = system.evaluate(W, s)
    history = [rel]
    step = np.empty_like(W) if spare is None else spare
    cur, trial = W, np.empty_like(W)  # the current point and the trial (swapped on acceptance)
    # the best point at s = 1 is kept for the other strategies lazily: a copy only of a point about
    # to be lost (its buffer becomes the next trial) for a worse one, and of the last if unconverged
    converged = False
    try:
        for _ in range(max_steps):
            if rel <= tol:
                converged = True
                return rel, True
            if not (math.isfinite(rel) and budget.spend()):
                return rel, False
            step, ok = system.take_step(step)
            if not ok:
                return rel, False
            ref = max(history[-memory:])
            # where Newton's quadratic rate (the next residual ~ rel^3 / previous^2) predicts
            # convergence with a margin, the trial is evaluated without the factorization for the
            # step after it (done below if the prediction fails): the same iterates, one
            # factorization less
            last = len(history) > 1 and rel**3 * PREDICTION_MARGIN <= tol * history[-2] ** 2
            lam = 1.0
            while True:
                if lam == 1.0:
                    np.add(cur, step, out=trial)  # the full step: cur + 1.0 step, the same bits
                else:
                    np.multiply(step, lam, out=trial)
                    trial += cur  # cur + lam step
                rel_new = system.evaluate(trial, s, jac=not last)
                if rel_new < (1.0 - 1e-4 * lam) * ref or rel_new <= tol or lam < 1e-6:
                    break
                lam *= 0.5
                last = False
            if not rel_new < ref:
                system.evaluate(cur, s)
                return rel, False
            if s == 1.0 and rel_new >= rel:  # a non-monotone step: cur may be the best point met
                budget.note(system, cur, rel)
            cur, trial = trial, cur
            if last and rel_new > tol:  # the prediction failed: the step from here needs the factors
                system.evaluate(cur, s)
            rel = rel_new
            history.append(rel)
        converged = rel <= tol
        return rel, converged
    finally:
        if s == 1.0:
            if converged:
                budget.reached(rel)
            else:
                budget.note(system, cur, rel)
        if cur is not W:  # the result in the caller's array
            W[:] = cur


def _tangent(system, W, s, c, orient, budget) -> tuple[np.ndarray, float] | None:
    """Unit tangent (tW, ts) of the path F_s(W) = 0 at (W, s), in the norm |W / c|^2 + s^2, oriented
    along ``orient`` (or towards increasing s)."""
    system.evaluate(W, s, quad=True)
    if not (budget.spend() and system._step_ok):  # z = G^-1 q; the tangent is (-ts z, ts)
        return None
    z = system.Z.copy()
    ts = 1.0 / math.sqrt(1.0 + float(np.sum((z / c) ** 2)))
    tW = -ts * z
    if orient is None:
        sign = 1.0
    else:
        sign = 1.0 if float(np.sum(tW * orient[0] / (c * c))) + ts * orient[1] >= 0.0 else -1.0
    return sign * tW, sign * ts


def _corrector(system, W, s, tangent, c, budget, max_steps) -> tuple[float, bool]:
    """Newton on (F_s(W) = 0, (W, s) - predicted orthogonal to the tangent), W in place; returns (s, ok)."""
    tW, ts = tangent
    W_pred, s_pred = W.copy(), s
    a = np.empty_like(W)
    z = np.empty_like(W)
    for _ in range(max_steps):
        rel = system.evaluate(W, s, quad=True)  # F, Q, a = G^-1 F and z = G^-1 Q in one pass
        if rel <= CORRECTOR_TOLERANCE:
            return s, True
        if not (math.isfinite(rel) and budget.spend() and system.newton_step(a)):
            return s, False
        if not budget.spend():  # the second right-hand side counts as a linear solve of its own
            return s, False
        z[:] = system.Z
        # F_s(W + dW) ~ F - G dW - q ds = 0  ->  dW = a - ds z;  the plane: <tW, W + dW - W_pred>_c + ts (...)
        plane = float(np.sum(tW * (W - W_pred) / (c * c))) + ts * (s - s_pred)
        den = ts - float(np.sum(tW * z / (c * c)))
        if den == 0.0 or not math.isfinite(den):
            return s, False
        ds = -(plane + float(np.sum(tW * a / (c * c)))) / den
        W += a - ds * z
        s += ds
    return s, system.evaluate(W, s) <= CORRECTOR_TOLERANCE


def _continuation(system, W, tol, budget) -> bool:
    """Follow the path F_s(W) = 0 by pseudo-arclength continuation (through folds, where s turns back)
    from s = 0 (W must solve the linear part) until it crosses s = 1; W in place."""
    c = system.c[:, None]
    s = 0.0
    length, h_arc = 0.0, 0.25
    tangent = _tangent(system, W, s, c, None, budget)
    trial = np.empty_like(W)
    while tangent is not None and budget.open and length < 1e3 and h_arc > 1e-6:
        tW, ts = tangent
        trial[:] = W + h_arc * tW
        s_try, ok = _corrector(system, trial, s + h_arc * ts, tangent, c, budget, 8)
        if not ok:
            h_arc *= 0.5
            continue
        if (s_try - 1.0) * (s - 1.0) <= 0.0:  # crossed s = 1: interpolate, then Newton on the exact F
            f = (1.0 - s) / (s_try - s) if s_try != s else 1.0
            W_end = W + f * (trial - W)
            if _newton(system, W_end, 1.0, tol, budget, 20)[1]:
                W[:] = W_end
                return True
        length += h_arc
        W[:], s = trial, s_try
        new = _tangent(system, W, s, c, tangent, budget)
        if new is None:
            return False
        turn = float(np.sum(new[0] * tangent[0] / (c * c))) + new[1] * tangent[1]
        tangent = new
        h_arc = min(2.0 * h_arc, 2.0) if turn > 0.99 else (h_arc if turn > 0.9 else 0.5 * h_arc)
    return False


def _dogleg(system, W, tol, budget, max_steps) -> bool:
    """Powell's dogleg trust region on |r F|^2 / 2 in the scaled rates u = W / c (W in place)."""
    c = system.c[:, None]
    r = system.r[:, None]
    system.keep_blocks = True  # products with G and G^T below
    try:
        return _dogleg_steps(system, W, tol, budget, max_steps, c, r)
    finally:
        system.keep_blocks = False


def _dogleg_steps(system, W, tol, budget, max_steps, c, r) -> bool:
    rel = system.evaluate(W)
    budget.note(system, W, rel)
    f = r * system.F
    phi = 0.5 * float(np.sum(f * f))
    step = np.empty_like(W)
    radius = None
    for _ in range(max_steps):
        if rel <= tol:
            return True
        if not (math.isfinite(rel) and budget.spend()):
            return False
        g = -c * system.GT(r * f)  # gradient of phi in u
        Jg = -r * system.G(c * g)
        gg = float(np.sum(g * g))
        if gg == 0.0:
            return False
        newton_ok = system.newton_step(step)
        su_n = step / c if newton_ok else None
        su_c = -(gg / float(np.sum(Jg * Jg))) * g
        if radius is None:
            radius = float(np.linalg.norm(su_n)) if su_n is not None else float(np.linalg.norm(su_c))
        F0, L0, D0, U0 = system.F.copy(), system.L.copy(), system.D.copy(), system.U.copy()
        while True:
            p = _dogleg_point(su_n, su_c, g, radius)
            Jp = -r * system.G(c * p)  # the model at the blocks of W (restored below if rejected)
            pred = phi - 0.5 * float(np.sum((f + Jp) ** 2))
            W_new = W + c * p
            rel_new = system.evaluate(W_new)
            f_new = r * system.F
            phi_new = 0.5 * float(np.sum(f_new * f_new)) if math.isfinite(rel_new) else math.inf
            rho = (phi - phi_new) / pred if pred > 0.0 else -1.0
            if rho > 1e-4:
                W[:] = W_new
                rel, f, phi = rel_new, f_new, phi_new
                budget.note(system, W, rel)
                pn = float(np.linalg.norm(p))
                radius = max(radius, 3.0 * pn) if rho > 0.75 else (radius if rho > 0.25 else 0.5 * pn)
                break
            system.F[:], system.L[:], system.D[:], system.U[:] = F0, L0, D0, U0
            radius = 0.25 * float(np.linalg.norm(p))
            if radius < 1e-14 * (1.0 + float(np.linalg.norm(W / c))):
                return False
    return rel <= tol


def _dogleg_point(su_n, su_c, g, radius) -> np.ndarray:
    if su_n is not None and float(np.linalg.norm(su_n)) <= radius:
        return su_n
    nc = float(np.linalg.norm(su_c))
    if su_n is None or nc >= radius:
        return -(radius / math.sqrt(float(np.sum(g * g)))) * g
    d = su_n - su_c  # su_c + t d with |.| = radius, t in [0, 1]
    a = float(np.sum(d * d))
    b = 2.0 * float(np.sum(su_c * d))
    cc = nc * nc - radius * radius
    t = (-b + math.sqrt(b * b - 4.0 * a * cc)) / (2.0 * a)
    return su_c + t * d


def _linear_start(system: _System, W: np.ndarray, buffer: np.ndarray) -> np.ndarray:
    """W = the solution of the linear part: one Newton step from W = 0, where q and dq/dW vanish (so
    the system at s = 0 is the same, and skips computing them); W = 0 if that step is not finite.
    ``buffer`` (n, 3) goes to the system as its next step array; returns the array freed in its place."""
    W[:] = 0.0
    system.evaluate(W, 0.0)
    step, ok = system.take_step(buffer)
    if ok:
        W += step
    return step


def solve_exact_rates(
    dx, h, Jr, Jinv, wb_start, wb_end, tol: float, max_iterations: int, cf=None, workers=None
) -> ExactRates:
    """Solve the exact continuity system for the waypoint body rates (see the module docstring).

    Args:
        dx: segment rotation vectors ``(n-1, 3)`` [rad]; h: durations ``(n-1,)`` [s]; Jr, Jinv: ``J_r(dx)``
            and its inverse ``(n-1, 3, 3)``; wb_start, wb_end: given body end rates ``(3,)`` [rad/s] or
            None (natural end); tol: relative residual accepted; max_iterations: linear solves allowed
            after the start; cf: ``(b, da, db)`` at ``|dx|`` ``(n-1, 3)``, computed when None
            (:func:`planner._kernels.segments` gives it with ``Jr`` and ``Jinv``); workers: threads
            for each pass (:func:`planner.trajectories._sampling.build_in_halves`; the same bits).

    Raises:
        ConvergenceError: no strategy reached ``tol``; the message gives the smallest relative residual
            reached, where it is largest (which waypoint, which segments) and the strategies tried.
    """
    system = _System(dx, h, Jr, Jinv, wb_start, wb_end, cf, workers)
    n = system.n
    W = np.empty((n, 3))
    spare = _linear_start(system, W, np.empty((n, 3)))
    budget = _Budget(max_iterations, n)
    tried = ["Newton"]
    if _newton(system, W, 1.0, tol, budget, NEWTON_STEPS, spare=spare)[1]:
        return ExactRates(W, budget.used, budget.best_rel, "newton")
    if budget.left > 0:
        tried.append("continuation in the quadratic term")
        _linear_start(system, W, np.empty((n, 3)))  # again rather than kept: Newton alone usually ends it
        budget.share(int(CONTINUATION_SHARE * max_iterations))
        if _continuation(system, W, tol, budget) and system.evaluate(W, 1.0, False) <= tol:
            return ExactRates(W, budget.used, system.evaluate(W, 1.0, False), "continuation")
    if budget.left > 0:
        tried.append("trust region from the best point")
        budget.share(TRUST_REGION_STEPS)
        W[:] = budget.best_W
        if _dogleg(system, W, tol, budget, TRUST_REGION_STEPS):
            return ExactRates(W, budget.used, system.evaluate(W, 1.0, False), "trust region")
    budget.share(None)
    scale = np.abs(dx).max() / np.r_[h, h[-1]]  # |dx| / h of the segment after each waypoint
    seed = 0
    while budget.left > 0:
        if seed == 0:
            tried.append("Newton from seeded starts")
        # a deterministic second start: rates of random directions, 0.1x, 1x or 10x |dx| / h
        rng = np.random.default_rng(seed)
        W[:] = rng.normal(size=(n, 3)) * scale[:, None] * 10.0 ** (seed % 3 - 1)
        seed += 1
        if _newton(system, W, 1.0, tol, budget, NEWTON_STEPS)[1]:
            return ExactRates(W, budget.used, system.evaluate(W, 1.0, False), "restart")
    raise _failure(system, budget, tol, max_iterations, tried)


def _failure(system, budget, tol, max_iterations, tried) -> ConvergenceError:
    system.evaluate(budget.best_W, 1.0, False)
    k = system.worst_row()
    n = system.n
    around = [f"the end of segment {k - 1} (waypoints {k - 1} to {k})"] if k > 0 else []
    around += [f"the start of segment {k} (waypoints {k} to {k + 1})"] if k < n - 1 else []
    limit = f", the limit max_iterations={max_iterations}" if budget.left <= 0 else ""
    return ConvergenceError(
        f"exact OrientationSpline: no C2 solution found ({', '.join(tried)}; {budget.used} linear "
        f"solves{limit}): the smallest relative residual reached is {budget.best_rel:.3g} > tol {tol:g}, "
        f"largest in the acceleration-continuity row of waypoint {k} ({' and '.join(around)}); "
        "method='linear' (C1) solves without iterations",
        iterations=budget.used,
        residual=budget.best_rel,
    )
