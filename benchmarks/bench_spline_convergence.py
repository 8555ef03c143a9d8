"""Convergence of the exact spline's solver on the hard class, against scipy's RotationSpline.

Run: ``python benchmarks/bench_spline_convergence.py`` (``--sets 10000`` by default, about a minute;
``--quick`` for 500 sets). Prints one table.

The hard class (issue #8): ``n`` waypoints (uniform in 3..8) from a random start, each step a rotation
of angle uniform in [2, 3.14] rad about a uniformly random axis, segment durations
``10^U(-1, 1) * 3000^U(0, 1)`` s (consecutive durations differ by up to 3000x), seeded.

Rows, on the same waypoints and times:

- ours, ``"natural"`` ends (zero angular acceleration at both ends), the default ``tol=1e-12``;
- Newton alone on the same system (the solver before the globalisation: a monotone backtracking line
  search, 50 steps from the linear start), natural ends;
- ours and scipy with scipy's end conditions: scipy's ``RotationSpline`` fixes the end rates to the
  chord rates ``dx_0 / h_0`` and ``dx_{n-2} / h_{n-2}`` (body frame) and has no other option; ours gets
  the same rates as ``start_velocity``/``end_velocity`` (world frame);
- scipy as installed (``MAX_ITER = 10`` fixed-point iterations, ``TOL = 1e-9`` on the rate change; it
  returns without a warning when that is not met), and scipy given every chance (``MAX_ITER = 1000``).

Columns: the share of sets that converged (ours: no ConvergenceError; scipy: stopped by its own test
before ``MAX_ITER``; a set meeting it at exactly the last iteration counts as not converged), the sets
where a spline was returned without converging (scipy returns one silently; it raises only when its
iteration reaches inf/NaN), the iteration counts of the converged sets (ours: linear solves after the
linear start; scipy: its banded solves), and an independent check of every returned spline: the
largest jump of the angular acceleration across the interior waypoints (``t_k`` against
``nextafter(t_k, -inf)``) relative to the largest angular acceleration at the waypoints (median and
max over the finite ones; ours: the converged sets; scipy: every spline it returned, converged or
not). "agree" is the largest attitude difference [rad] between ours and scipy's at the segment
midpoints where both converged: both solve the same equations (scipy to its looser stopping test),
but in this class the equations can have several roots, so a large value means a different C2
solution was found, not an error (on seed 7, ten sets needing our continuation end on another root
than scipy's, with peak rates within 2 %).
"""

from __future__ import annotations

import argparse

import numpy as np
import scipy
import scipy.spatial.transform._rotation_spline as scipy_spline
from scipy.spatial.transform import Rotation, RotationSpline

from planner.errors import ConvergenceError
from planner.trajectories import exact_rates
from planner.trajectories.orientation import OrientationSpline


def hard_set(rng: np.random.Generator):
    """One set of the hard class: (times (n,), Rotation of length n)."""
    n = int(rng.integers(3, 9))
    axes = rng.normal(size=(n - 1, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    steps = axes * rng.uniform(2.0, 3.14, size=(n - 1, 1))
    r = [Rotation.random(random_state=rng)]
    for s in steps:
        r.append(r[-1] * Rotation.from_rotvec(s))
    h = 10.0 ** rng.uniform(-1.0, 1.0) * 3000.0 ** rng.uniform(0.0, 1.0, size=n - 1)
    return np.concatenate([[0.0], np.cumsum(h)]), Rotation.concatenate(r)


class _CountingSolve:
    """Counts scipy's banded solves (one per fixed-point iteration of RotationSpline)."""

    def __init__(self):
        self.calls = 0
        self._solve = scipy_spline.solve_banded

    def __call__(self, *args, **kwargs):
        self.calls += 1
        return self._solve(*args, **kwargs)


def _jump(acc_right: np.ndarray, acc_left: np.ndarray) -> float:
    """Largest interior acceleration jump over the largest acceleration at the waypoints."""
    jump = np.linalg.norm(acc_right - acc_left, axis=1).max()
    scale = max(np.linalg.norm(acc_right, axis=1).max(), np.linalg.norm(acc_left, axis=1).max(), 1e-300)
    return float(jump / scale)


def run_ours(t, rot, **ends):
    try:
        s = OrientationSpline(t, rot, **ends)
    except ConvergenceError:
        return None
    inner = t[1:-1]
    jump = _jump(
        s.sample(inner).angular_acceleration, s.sample(np.nextafter(inner, -np.inf)).angular_acceleration
    )
    return s, s.iterations, jump


def run_newton_alone(t, rot):
    """The former solver: damped Newton with a monotone line search from the linear start, at most 50
    steps (natural ends)."""
    probe = OrientationSpline(t, rot, method="linear")  # dx and the Jacobians, computed the same way
    dx = np.ascontiguousarray(probe.segment_rotvecs)
    jr = np.empty((dx.shape[0], 3, 3))
    jinv = np.empty((dx.shape[0], 3, 3))
    exact_rates._k.jr_batch(dx, jr)
    exact_rates._k.jr_inv_batch(dx, jinv)
    system = exact_rates._System(dx, np.ascontiguousarray(np.diff(t)), jr, jinv, None, None)
    W = np.zeros((system.n, 3))
    step = np.empty_like(W)
    system.evaluate(W)
    system.newton_step(step)
    W += step
    budget = exact_rates._Budget(50, system.n)
    ok = exact_rates._newton(system, W, 1.0, 1e-12, budget, 50, memory=1)[1]
    return (None, budget.used, 0.0) if ok else None


def run_scipy(t, rot, max_iter: int, counter: _CountingSolve):
    """(spline or None if it raised, iterations, stopped by its own test, jump or None)."""
    counter.calls = 0
    old = RotationSpline.MAX_ITER
    RotationSpline.MAX_ITER = max_iter
    try:
        with np.errstate(all="ignore"):
            s = RotationSpline(t, rot)
    except ValueError:  # its fixed-point iteration diverged to inf/NaN, caught by solve_banded
        return None, counter.calls, False, None
    finally:
        RotationSpline.MAX_ITER = old
    inner = t[1:-1]
    with np.errstate(all="ignore"):
        jump = _jump(s(inner, 2), s(np.nextafter(inner, -np.inf), 2))
    return s, counter.calls, counter.calls < max_iter, jump


def row(name, ok, its, jumps, silent=None):
    """One table line; ``silent``: sets where a spline was returned without converging."""
    its = np.asarray(its if its else [np.nan])
    built = bool(jumps)
    jumps = np.asarray(jumps if jumps else [np.nan])
    bad = int(np.sum(~np.isfinite(jumps)))
    jumps = jumps[np.isfinite(jumps)] if bad < jumps.size else np.array([np.nan])
    jump = f"{np.median(jumps):.1e} / {np.max(jumps):.1e}{f' ({bad} non-finite)' if bad else ''}"
    quiet = "0 (raises)" if silent is None else str(silent)
    print(
        f"| {name} | {100.0 * np.mean(ok):.2f} % ({int(np.sum(ok))}/{len(ok)}) | {quiet} | "
        f"{np.median(its):.0f} / {np.percentile(its, 99):.0f} / {np.max(its):.0f} | "
        f"{jump if built else 'n/a (rates only)'} |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sets", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--quick", action="store_true", help="500 sets")
    args = ap.parse_args()
    n_sets = 500 if args.quick else args.sets
    counter = _CountingSolve()
    scipy_spline.solve_banded = counter
    rng = np.random.default_rng(args.seed)
    res = {k: ([], [], []) for k in ("nat", "newton", "ours", "sp10", "sp1000")}
    silent = {"sp10": 0, "sp1000": 0}
    agree = 0.0
    for _ in range(n_sets):
        t, rot = hard_set(rng)
        _record(res["nat"], run_ours(t, rot, start_velocity="natural", end_velocity="natural"))
        newton = run_newton_alone(t, rot)
        res["newton"][0].append(newton is not None)
        if newton is not None:
            res["newton"][1].append(newton[1])
        # scipy's end conditions: the chord rates, body frame -> world frame
        dx = (rot[:-1].inv() * rot[1:]).as_rotvec()
        h = np.diff(t)
        m = rot.as_matrix()
        r = run_ours(t, rot, start_velocity=m[0] @ (dx[0] / h[0]), end_velocity=m[-1] @ (dx[-1] / h[-1]))
        _record(res["ours"], r)
        for key, max_iter in (("sp10", 10), ("sp1000", 1000)):
            sp, its, ok, jump = run_scipy(t, rot, max_iter, counter)
            res[key][0].append(ok)
            if jump is not None:
                res[key][2].append(jump)  # every spline scipy returns is checked, converged or not
            if ok:
                res[key][1].append(its)
            elif sp is not None:
                silent[key] += 1
        if r is not None and ok and sp is not None:
            mid = 0.5 * (t[1:] + t[:-1])
            d = (Rotation.from_matrix(r[0].sample(mid).rotation).inv() * sp(mid)).magnitude().max()
            agree = max(agree, float(d))
    print(
        f"hard class: {n_sets} sets (seed {args.seed}), n in 3..8, steps 2..3.14 rad, durations up to 3000x "
        f"apart; scipy {scipy.__version__}"
    )
    print(
        "| solver (ends) | converged | returned unconverged | iterations median / p99 / max "
        "| rel. accel. jump median / max |"
    )
    print("| --- | --- | --- | --- | --- |")
    row("ours, natural ends", *res["nat"])
    row("Newton alone (the former solver), natural ends", *res["newton"])
    row("ours, scipy's chord-rate ends", *res["ours"])
    row("scipy RotationSpline as installed (MAX_ITER=10)", *res["sp10"], silent=silent["sp10"])
    row("scipy RotationSpline, MAX_ITER=1000", *res["sp1000"], silent=silent["sp1000"])
    print(f"agree (ours vs scipy MAX_ITER=1000, both converged): max attitude difference {agree:.1e} rad")


def _record(bucket, r) -> None:
    ok, its, jumps = bucket
    ok.append(r is not None)
    if r is not None:
        its.append(r[1])
        jumps.append(r[2])


if __name__ == "__main__":
    main()
