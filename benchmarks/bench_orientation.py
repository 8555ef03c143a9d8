"""OrientationSpline against scipy's RotationSpline, in the same process: speed and accuracy.

Run: ``python benchmarks/bench_orientation.py`` (a few seconds; ``--quick`` for smaller sizes).

Speed (best of ``--repeat`` runs each):
1. evaluating 1e6 samples with rotation, angular velocity and acceleration (ours: one ``sample(t)``
   that also gives the body-frame rates; scipy: ``spline(t)``, ``spline(t, 1)``, ``spline(t, 2)``);
2. one scalar ``sample(t)`` call with all three (the per-tick cost of a 1 kHz loop);
3. building through 1e5 waypoints;
4. the first-call cost in a fresh process: numba loading the cached kernels (warm) and compiling them
   from nothing (cold, an empty ``NUMBA_CACHE_DIR``).

Accuracy on the same waypoints: the largest error of the reported body rates against central finite
differences of ``R(t)`` on SO(3), and the largest jumps of the angular velocity and acceleration across
the waypoints (``t_k -+ eps``), for ours (exact, linear) and scipy; also a case with consecutive
durations differing by 20x.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
import time
import warnings

import numpy as np
from scipy.spatial.transform import Rotation, RotationSpline

from planner.trajectories.orientation import OrientationSpline


def best_time(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def waypoints(n: int, seed: int, uneven: bool = False, step: float = 0.8):
    """Random walk: rotation-vector steps with normal components (std ``step`` rad), durations
    uniform in [0.5, 1.5] s, or alternating 0.1 s / 2 s (consecutive durations differing by 20x)."""
    rng = np.random.default_rng(seed)
    dt = rng.uniform(0.5, 1.5, n - 1)
    if uneven:
        dt = np.where(np.arange(n - 1) % 2 == 0, 0.1, 2.0)
    times = np.concatenate([[0.0], np.cumsum(dt)])
    steps = Rotation.from_rotvec(rng.normal(scale=step, size=(n - 1, 3)))
    r = [Rotation.identity()]
    for s in steps:
        r.append(r[-1] * s)
    return times, Rotation.concatenate(r)


def log_batch(R):
    return Rotation.from_matrix(R).as_rotvec()


def accuracy(times, rots, eps_fd=1e-5, eps_jump=1e-9):
    """Rows of (name, fd error rate, fd error acceleration, jump rate, jump acceleration)."""
    rows = []
    tq = np.linspace(times[0], times[-1], 2001)[1:-1]
    mid = tq[np.abs(tq[:, None] - times[None, :]).min(axis=1) > 2 * eps_fd]
    knots = times[1:-1]

    def ours(method):
        sp = OrientationSpline(times, rots, method=method)

        def f(t):
            s = sp.sample(t)
            return s.rotation, s.angular_velocity_body, s.angular_acceleration_body

        return f

    def scipy_():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sp = RotationSpline(times, rots)

        def f(t):
            return sp(t).as_matrix(), sp(t, 1), sp(t, 2)

        return f

    for name, make in (
        ("ours exact", lambda: ours("exact")),
        ("ours linear", lambda: ours("linear")),
        ("scipy", scipy_),
    ):
        try:
            f = make()
        except Exception as e:  # report any failure of a peer in the table
            rows.append((name, f"failed: {type(e).__name__}", "", "", ""))
            continue
        Rp, wp, _ = f(mid + eps_fd)
        Rm, wm, _ = f(mid - eps_fd)
        _, w, a = f(mid)
        w_fd = log_batch(np.einsum("nji,njk->nik", Rm, Rp)) / (2 * eps_fd)  # body: Log(Rm^T Rp)
        a_fd = (wp - wm) / (2 * eps_fd)

        def world_jump(eps, f=f):
            Rl, wl, al = f(knots - eps)
            Rr, wr, ar = f(knots + eps)
            # in the world frame (the body frames differ by O(eps) across the knot)
            return (
                np.einsum("nij,nj->ni", Rr, wr) - np.einsum("nij,nj->ni", Rl, wl),
                np.einsum("nij,nj->ni", Rr, ar) - np.einsum("nij,nj->ni", Rl, al),
            )

        # Richardson: 2 J(eps) - J(2 eps) removes the O(eps) slope term of a continuous quantity
        (w1, a1), (w2, a2) = world_jump(eps_jump), world_jump(2 * eps_jump)
        jw = np.abs(2 * w1 - w2).max()
        ja = np.abs(2 * a1 - a2).max()
        rows.append(
            (name, f"{np.abs(w_fd - w).max():.1e}", f"{np.abs(a_fd - a).max():.1e}", f"{jw:.1e}", f"{ja:.1e}")
        )
    return rows


FIRST_CALL = textwrap.dedent(
    """
    import time
    t0 = time.perf_counter()
    import numpy as np
    from planner.trajectories.orientation import OrientationSpline
    t1 = time.perf_counter()
    sp = OrientationSpline([0.0, 1.0, 2.0], np.stack([np.eye(3)] * 3))
    t2 = time.perf_counter()
    sp.sample(0.5)
    t3 = time.perf_counter()
    print(t1 - t0, t2 - t1, t3 - t2)
    """
)


def first_call(cold: bool) -> tuple[float, float, float]:
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as d:
        if cold:
            env["NUMBA_CACHE_DIR"] = d
        out = subprocess.run(
            [sys.executable, "-c", FIRST_CALL], env=env, capture_output=True, text=True, check=True
        ).stdout
    a, b, c = (float(x) for x in out.split())
    return a, b, c


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (1e5 samples, 1e4 waypoints)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per timing, best kept")
    ap.add_argument("--no-cold", action="store_true", help="skip the cold-compile first-call measurement")
    args = ap.parse_args(argv)
    m_eval = 100_000 if args.quick else 1_000_000
    n_build = 10_000 if args.quick else 100_000

    times, rots = waypoints(1000, seed=1)
    ours = OrientationSpline(times, rots)
    ref = RotationSpline(times, rots)
    tq = np.sort(np.random.default_rng(2).uniform(times[0], times[-1], m_eval))
    ours.sample(tq[:10])  # load the kernels before timing

    rows = []
    t_ours = best_time(lambda: ours.sample(tq), args.repeat)
    t_ref = best_time(lambda: (ref(tq), ref(tq, 1), ref(tq, 2)), args.repeat)
    rows.append((f"evaluate {m_eval:.0e} samples (R, w, wdot)", t_ref, t_ours))

    ts = float(tq[len(tq) // 3])
    k = 2000
    t_ours = best_time(lambda: [ours.sample(ts) for _ in range(k)], args.repeat) / k
    t_ref = best_time(lambda: [(ref(ts), ref(ts, 1), ref(ts, 2)) for _ in range(200)], args.repeat) / 200
    rows.append(("one scalar sample(t) (R, w, wdot)", t_ref, t_ours))

    tb, rb = waypoints(n_build, seed=3)
    rb_m = rb.as_matrix()
    t_ref = best_time(lambda: RotationSpline(tb, rb), max(1, args.repeat - 1))
    t_ours = best_time(lambda: OrientationSpline(tb, rb_m), args.repeat)
    it = OrientationSpline(tb, rb_m).iterations
    rows.append((f"build through {n_build:.0e} waypoints (exact, {it} Newton it.)", t_ref, t_ours))
    t_lin = best_time(lambda: OrientationSpline(tb, rb_m, method="linear"), args.repeat)
    rows.append((f"build through {n_build:.0e} waypoints (linear)", t_ref, t_lin))

    def fmt(s):
        return f"{s * 1e3:10.3f} ms" if s >= 1e-3 else f"{s * 1e6:10.2f} us"

    print(f"numpy {np.__version__}, python {sys.version.split()[0]}, {os.cpu_count()} CPUs")
    print()
    print(f"| {'case':52s} | {'scipy':>13s} | {'ours':>13s} | {'speed-up':>8s} |")
    print(f"| {'-' * 52} | {'-' * 13} | {'-' * 13} | {'-' * 8} |")
    for name, a, b in rows:
        print(f"| {name:52s} | {fmt(a):>13s} | {fmt(b):>13s} | {a / b:7.1f}x |")
    print()
    warm = first_call(cold=False)
    print(
        f"first call, fresh process, cached kernels: import {warm[0] * 1e3:.0f} ms, "
        f"first build {warm[1] * 1e3:.0f} ms, first sample {warm[2] * 1e3:.0f} ms"
    )
    if not args.no_cold:
        cold = first_call(cold=True)
        print(
            f"first call, fresh process, empty numba cache (compile): import {cold[0] * 1e3:.0f} ms, "
            f"first build {cold[1] * 1e3:.0f} ms, first sample {cold[2] * 1e3:.0f} ms"
        )

    cases = (
        ("50 random waypoints, steps ~1.3 rad, durations 0.5-1.5 s", waypoints(50, seed=4)),
        (
            "50 waypoints, steps ~1.3 rad, durations alternating 0.1 s / 2 s",
            waypoints(50, seed=5, uneven=True),
        ),
        (
            "50 waypoints, steps ~2.2 rad, durations alternating 0.1 s / 2 s",
            waypoints(50, seed=6, uneven=True, step=1.3),
        ),
    )
    for title, (t_a, r_a) in cases:
        print()
        print(f"accuracy, {title}:")
        print("body rates vs central differences of R(t) (eps 1e-5); jumps across the waypoints")
        print("(world frame, t_k -+ 1e-9, Richardson-extrapolated to 0)")
        head = ("spline", "fd err w", "fd err wdot", "jump w", "jump wdot")
        print(f"| {head[0]:12s} | {head[1]:>9s} | {head[2]:>11s} | {head[3]:>9s} | {head[4]:>9s} |")
        print(f"| {'-' * 12} | {'-' * 9} | {'-' * 11} | {'-' * 9} | {'-' * 9} |")
        for name, a, b, c, d in accuracy(t_a, r_a):
            print(f"| {name:12s} | {a:>9s} | {b:>11s} | {c:>9s} | {d:>9s} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
