"""OrientationSpline, PositionSpline and PoseTrajectory against scipy, in the same process: speed,
first-call costs, the cold and warm ``python -m planner demo``, and accuracy.

Run: ``python benchmarks/bench_orientation.py`` (about two minutes with the demo runs; ``--quick`` for
smaller sizes, ``--no-cold`` to skip every empty-cache run, ``--no-demo`` to skip the demo runs).

Speed (best of ``--repeat`` runs each, on the process's CPU clock, which on a shared machine leaves
out the time other processes hold the CPU; the threaded rows on the wall clock, best of 4x as many
runs, against scipy's CPU time: a ratio that can only understate ours, and as the critical path, the
largest CPU time of the threads, which is the wall time when each thread has a free core; each row
also prints the floor, the bare cost of the calls no implementation can avoid, and our ratio to it):

1. 1e6 samples with rotation, angular velocity and acceleration. scipy's ``RotationSpline`` needs
   three calls (``spline(t)``, ``spline(t, 1)``, ``spline(t, 2)``); ours one ``sample(t)``, fresh
   arrays on one thread, then into reused ``out=`` buffers on one thread and on all available CPUs.
   Floor: writing the 120 MB of results into existing memory (``ndarray.fill``, one thread).
2. One scalar ``sample(t)`` (the per-tick cost of a 1 kHz loop), the best of 40 bursts of ~2 ms (so
   that preemption on a shared machine is left out, for both), each result dropped before the next
   call as a loop drops its previous tick's sample (ours then recycles it, see
   ``planner.trajectories.samples``); and with every result of a burst kept (nothing to recycle).
   Floor: the bare compiled call on a preallocated block (its entry point, as ``sample`` calls it:
   the unboxing of its arguments plus the arithmetic).
3. A pose: ``PoseTrajectory.sample(t)`` against scipy's ``RotationSpline`` (three calls) plus
   ``CubicSpline`` (three calls; floor: our one kernel call on the pose table); one position,
   ``PositionSpline.sample(t)``, and 1e6 positions against ``CubicSpline`` (three calls).
4. Building through 1e5 waypoints, on one thread and as by default (from
   ``PARALLEL_BUILD_MIN`` waypoints the two halves of each pass on two threads, where two CPUs are
   available; the same bits). Floor: the relative rotations ``Log(R_j^T R_{j+1})`` alone.

Fairness: scipy's ``RotationSpline`` has no end-condition option; it fixes the body rate at each end to
the end segment's mean rate ``dx / h``. Our spline is given exactly those end rates, so both solve the
same C2 problem (their rates are compared and must agree), and scipy evaluates sorted times as ours.

Accuracy on the same waypoints: the largest error of the reported body rates against the derivative of
the spline's own ``R(t)``, from central differences on SO(3) extrapolated (Richardson, steps 1, 2 and
4 ms, error O(h^6)) so that the column measures the spline's error, not the stencil's O(h^2) (rows
that agree to two digits are at the differences' own resolution: none of them is then distinguishable
from exact);
the largest jumps of the angular velocity and acceleration across the waypoints (``t_k -+ eps``,
Richardson-extrapolated to 0), for ours (exact, linear) and scipy.

Cold start: the stages of ``python -m planner demo`` (imports, plan, track, report, scene) in fresh
processes, with an empty numba cache (``NUMBA_CACHE_DIR`` a new temporary folder) and then warm, and
the whole command's wall time both ways (from ``bench_cold_start.py``, which also runs the in-process
compile as the peer and repeats the runs).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
import warnings

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from planner import _kernels as _k
from planner.trajectories import _sampling
from planner.trajectories.orientation import OrientationSpline
from planner.trajectories.pose import PoseTrajectory
from planner.trajectories.position import PositionSpline


def best_time(fn, repeat: int, clock=time.process_time) -> float:
    """Best of ``repeat`` runs of ``fn`` [s]. By default on the process's CPU clock: on a shared machine
    it leaves out the time other processes hold the CPU (valid for single-threaded work only)."""
    best = np.inf
    for _ in range(repeat):
        t0 = clock()
        fn()
        best = min(best, clock() - t0)
    return best


def best_wall(fn, repeat: int) -> float:
    """Best wall time of ``repeat`` runs [s], for work spread over threads (the CPU clock sums them)."""
    return best_time(fn, repeat, time.perf_counter)


def critical_path(kernel, tq, head, outs, workers: int) -> float:
    """Run ``kernel`` over ``workers`` even chunks in threads (what the chunks of
    ``planner.trajectories._sampling.run_chunked`` amount to when every thread has a core of its own),
    and return the largest thread CPU time [s]: the wall time of the split on free cores (on a shared
    machine the wall clock also counts other processes' turns)."""
    m = tq.shape[0]
    bounds = [m * k // workers for k in range(workers + 1)]
    spent = [0.0] * workers

    def part(k):
        t0 = time.thread_time()
        kernel(tq[bounds[k] : bounds[k + 1]], *head, bounds[k], *outs)
        spent[k] = time.thread_time() - t0

    threads = [threading.Thread(target=part, args=(k,)) for k in range(workers)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    return max(spent)


def per_call(fn, budget: float = 2e-3, repeat: int = 40, keep: bool = False) -> float:
    """Seconds per call of a short ``fn``: the best of ``repeat`` bursts of about ``budget`` seconds
    each (short bursts fit between the scheduler's preemptions on a shared machine). Each result is
    dropped before the next call, as a control loop drops its previous tick's sample (``keep``: every
    result of a burst is kept in a list until the burst ends)."""
    t0 = time.perf_counter()
    fn()
    k = max(1, int(budget / max(time.perf_counter() - t0, 1e-7)))

    def burst():
        for _ in range(k):
            fn()

    return best_wall((lambda: [fn() for _ in range(k)]) if keep else burst, repeat) / k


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


def scipy_end_rates(times, rots) -> dict:
    """scipy's RotationSpline end conditions as our (world-frame) end velocities: body rate dx/h of the
    end segments at both ends (``dx`` is fixed by its own rotation, so start and end frames agree)."""
    dx = (rots[:-1].inv() * rots[1:]).as_rotvec()
    R = rots.as_matrix()
    return {
        "start_velocity": R[0] @ (dx[0] / (times[1] - times[0])),
        "end_velocity": R[-1] @ (dx[-1] / (times[-1] - times[-2])),
    }


def log_batch(R):
    return Rotation.from_matrix(R).as_rotvec()


# ------------------------------------------------------------------------------------------ accuracy


def richardson_rates(f, t, h):
    """Body rate and acceleration of f's R(t) by central differences at steps h, 2h and 4h, extrapolated
    twice (Richardson; the central difference's expansion is even in the step, so each level removes
    one power of h^2: error O(h^6)). What is left is the resolution of a difference of the float64 R(t)
    (its rounding over h) and the h^6 term on the shortest, fastest segments."""

    def central(e):
        Rp, wp = f(t + e)[:2]
        Rm, wm = f(t - e)[:2]
        w = log_batch(np.einsum("nji,njk->nik", Rm, Rp)) / (2 * e)  # Log(Rm^T Rp), body frame
        return np.stack([w, (wp - wm) / (2 * e)])

    d1, d2, d4 = central(h), central(2 * h), central(4 * h)
    r1, r2 = (4 * d1 - d2) / 3, (4 * d2 - d4) / 3
    w, a = (16 * r1 - r2) / 15
    return w, a


def accuracy(times, rots, h_fd=1e-3, eps_jump=1e-9):
    """Rows of (name, rate error, acceleration error, jump rate, jump acceleration)."""
    rows = []
    tq = np.linspace(times[0], times[-1], 2001)[1:-1]
    mid = tq[np.abs(tq[:, None] - times[None, :]).min(axis=1) > 5 * h_fd]  # stencils within a segment
    knots = times[1:-1]
    ends = scipy_end_rates(times, rots)

    def ours(method):
        sp = OrientationSpline(times, rots, method=method, **ends)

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
        w_ref, a_ref = richardson_rates(f, mid, h_fd)
        _, w, a = f(mid)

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
            (
                name,
                f"{np.abs(w_ref - w).max():.1e}",
                f"{np.abs(a_ref - a).max():.1e}",
                f"{jw:.1e}",
                f"{ja:.1e}",
            )
        )
    return rows


# ---------------------------------------------------------------------------------- fresh processes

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


def fresh(code_or_args, cache: str | None, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = cache
    argv = [sys.executable, *code_or_args] if isinstance(code_or_args, list) else [sys.executable, "-c"]
    if not isinstance(code_or_args, list):
        argv.append(code_or_args)
    return subprocess.run([*argv, *args], env=env, capture_output=True, text=True, check=True)


def first_call(cache: str | None) -> tuple[float, ...]:
    return tuple(float(x) for x in fresh(FIRST_CALL, cache).stdout.split())


# ------------------------------------------------------------------------------------------- speed


def fmt(s):
    return f"{s * 1e3:10.3f} ms" if s >= 1e-3 else f"{s * 1e6:10.2f} us"


def speed_rows(args) -> list[tuple[str, float, float, float]]:
    """(case, scipy, ours, floor) rows."""
    m_eval = 100_000 if args.quick else 1_000_000
    n_build = 10_000 if args.quick else 100_000
    rep = args.repeat
    times, rots = waypoints(1000, seed=1)
    ends = scipy_end_rates(times, rots)
    ours = OrientationSpline(times, rots, **ends)
    ref = RotationSpline(times, rots)
    tq = np.sort(np.random.default_rng(2).uniform(times[0], times[-1], m_eval))
    dev = max(np.abs(ours.sample(tq[::97]).angular_velocity_body - ref(tq[::97], 1)).max(), 0.0)
    print(f"same problem check: max |omega_body ours - scipy| = {dev:.1e} rad/s over {tq[::97].size} times")
    rows = []

    t_ref = best_time(lambda: (ref(tq), ref(tq, 1), ref(tq, 2)), rep)
    R, V = ours.empty_buffers(m_eval)
    t_fill = best_time(lambda: (R.fill(0.0), V.fill(0.0)), rep)
    name = f"evaluate {m_eval:.0e} samples (R, w, wdot)"
    rows.append(
        (name + ", fresh arrays, 1 thread", t_ref, best_time(lambda: ours.sample(tq, workers=1), rep), t_fill)
    )
    rows.append(
        (
            name + ", out= buffers, 1 thread",
            t_ref,
            best_time(lambda: ours.sample(tq, out=(R, V), workers=1), rep),
            t_fill,
        )
    )
    w = _sampling.default_workers(m_eval)
    t_out = best_wall(lambda: ours.sample(tq, out=(R, V)), 4 * rep)
    rows.append((name + f", out= buffers, {w} threads, wall", t_ref, t_out, t_fill))
    outs = (R.reshape(3 * m_eval, 3), V.reshape(2 * m_eval, 3), 0, m_eval, 2)  # as sample() passes them
    t_crit = min(critical_path(_k.eval_spline, tq, (ours._table, False), outs, w) for _ in range(rep))
    rows.append((name + f", out= buffers, {w} threads, crit. path", t_ref, t_crit, t_fill))

    ts = float(tq[len(tq) // 3])
    blk = np.empty((7, 3))  # one time: one block (as sample(t) passes it)
    kernel = _k.entry_point(_k.eval_one, _k.EVAL_ONE_SIGNATURE)  # the call without type dispatch
    floor1 = per_call(lambda: kernel(ts, ours._table, False, blk))
    scipy_one = per_call(lambda: (ref(ts), ref(ts, 1), ref(ts, 2)))
    rows.append(("one scalar sample(t) (R, w, wdot)", scipy_one, per_call(lambda: ours.sample(ts)), floor1))
    rows.append(
        (
            "one scalar sample(t), every sample kept (none recycled)",
            per_call(lambda: (ref(ts), ref(ts, 1), ref(ts, 2)), keep=True),
            per_call(lambda: ours.sample(ts), keep=True),
            floor1,
        )
    )

    pos = np.random.default_rng(7).normal(size=(times.size, 3))
    cs = CubicSpline(times, pos, bc_type=((1, np.zeros(3)), (1, np.zeros(3))))
    ps = PositionSpline(times, pos)
    pose = PoseTrajectory(ours, ps)
    blk7 = np.empty((10, 3))
    pose_table = pose._fast[0]  # shared knots: orientation and position in one table, one call
    floor_pose = per_call(lambda: kernel(ts, pose_table, False, blk7))
    rows.append(
        (
            "one scalar pose sample(t) (R, w, wdot, p, v, a)",
            per_call(lambda: (ref(ts), ref(ts, 1), ref(ts, 2), cs(ts), cs(ts, 1), cs(ts, 2))),
            per_call(lambda: pose.sample(ts)),
            floor_pose,
        )
    )
    pkernel = _k.entry_point(_k.eval_position_one, _k.EVAL_ONE_SIGNATURE)
    blk3 = np.empty((3, 3))
    rows.append(
        (
            "one scalar position sample(t) (p, v, a)",
            per_call(lambda: (cs(ts), cs(ts, 1), cs(ts, 2))),
            per_call(lambda: ps.sample(ts)),
            per_call(lambda: pkernel(ts, ps._table, False, blk3)),
        )
    )
    P = np.empty((3, m_eval, 3))
    t_cs = best_time(lambda: (cs(tq), cs(tq, 1), cs(tq, 2)), rep)
    t_pfill = best_time(lambda: P.fill(0.0), rep)
    name = f"evaluate {m_eval:.0e} positions (p, v, a), out= buffers"
    rows.append((name + ", 1 thread", t_cs, best_time(lambda: ps.sample(tq, out=P, workers=1), rep), t_pfill))
    t_pcrit = min(critical_path(_k.eval_position, tq, (ps._table, False), (P,), w) for _ in range(rep))
    rows.append((name + f", {w} threads, crit. path", t_cs, t_pcrit, t_pfill))

    tb, rb = waypoints(n_build, seed=3)
    rb_m = rb.as_matrix()
    ends_b = scipy_end_rates(tb, rb)
    dx = np.empty((n_build - 1, 3))
    t_log = best_time(lambda: _k.relative_logs(rb_m, dx), rep)
    t_ref = best_time(lambda: RotationSpline(tb, rb), max(1, rep - 1))
    it = OrientationSpline(tb, rb_m, **ends_b).iterations
    name = f"build through {n_build:.0e} waypoints"
    wb = 2 if _sampling.build_in_halves(n_build) else 1  # the default build's threads
    t_ours = best_time(lambda: OrientationSpline(tb, rb_m, workers=1, **ends_b), rep)
    rows.append((f"{name} (exact, {it} Newton it.), 1 thread", t_ref, t_ours, t_log))
    if wb > 1:
        t_two = best_wall(lambda: OrientationSpline(tb, rb_m, **ends_b), 4 * rep)
        rows.append((f"{name} (exact), {wb} threads (the default), wall", t_ref, t_two, t_log))
    t_lin = best_time(lambda: OrientationSpline(tb, rb_m, method="linear", workers=1, **ends_b), rep)
    rows.append((f"{name} (linear), 1 thread", t_ref, t_lin, t_log))
    return rows


def print_speed(rows) -> None:
    head = ("scipy", "ours", "speed-up", "floor", "ours/floor")
    print(
        f"| {'case':72s} | {head[0]:>13s} | {head[1]:>13s} | {head[2]:>8s} | {head[3]:>13s} "
        f"| {head[4]:>10s} |"
    )
    print(f"| {'-' * 72} | {'-' * 13} | {'-' * 13} | {'-' * 8} | {'-' * 13} | {'-' * 10} |")
    for name, a, b, f in rows:
        print(
            f"| {name:72s} | {fmt(a):>13s} | {fmt(b):>13s} | {a / b:7.1f}x | {fmt(f):>13s} | {b / f:9.2f}x |"
        )


def print_cold_start(args) -> None:
    print()
    warm = first_call(None)
    print(
        f"first call, fresh process, cached kernels: import {warm[0] * 1e3:.0f} ms, "
        f"first build {warm[1] * 1e3:.0f} ms, first sample {warm[2] * 1e3:.0f} ms"
    )
    if not args.no_cold:
        with tempfile.TemporaryDirectory() as cache:
            cold = first_call(cache)
        print(
            f"first call, fresh process, empty numba cache (compile): import {cold[0] * 1e3:.0f} ms, "
            f"first build {cold[1] * 1e3:.0f} ms, first sample {cold[2] * 1e3:.0f} ms"
        )
    if args.no_demo:
        return
    import bench_cold_start  # the demo's cold start has its own benchmark (same folder); its rows here

    print()
    print("python -m planner demo, stages in fresh processes:")
    bench_cold_start.print_stages(args.no_cold, peer=False)
    bench_cold_start.print_whole(1, args.no_cold, peer=False)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (1e5 samples, 1e4 waypoints)")
    ap.add_argument("--repeat", type=int, default=5, help="runs per timing, best kept")
    ap.add_argument("--no-cold", action="store_true", help="skip the empty-cache (compile) runs")
    ap.add_argument("--no-demo", action="store_true", help="skip the demo runs")
    ap.add_argument("--cold-start-only", action="store_true",
                    help="only the first-call costs and the cold/warm demo runs")  # fmt: skip
    args = ap.parse_args(argv)

    print(
        f"numpy {np.__version__}, python {sys.version.split()[0]}, {os.cpu_count()} CPUs "
        f"({_sampling.available_cpus()} available), load average {os.getloadavg()[0]:.1f}"
    )
    warm_up = OrientationSpline([0.0, 1.0, 2.0], np.stack([np.eye(3)] * 3))
    warm_up.sample(np.linspace(0, 2, 5))
    PositionSpline([0.0, 1.0], np.zeros((2, 3))).sample(0.5)
    if args.cold_start_only:
        print_cold_start(args)
        return 0
    print()
    print_speed(speed_rows(args))
    print_cold_start(args)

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
        print(f"accuracy, {title}, scipy's end rates for all:")
        print("body rates vs the derivative of the spline's own R(t) (central differences on SO(3), steps")
        print("1, 2, 4 ms, Richardson to O(h^6)); jumps across the waypoints (world, t_k -+ 1e-9, to 0)")
        head = ("spline", "err w", "err wdot", "jump w", "jump wdot")
        print(f"| {head[0]:12s} | {head[1]:>9s} | {head[2]:>9s} | {head[3]:>9s} | {head[4]:>9s} |")
        print(f"| {'-' * 12} | {'-' * 9} | {'-' * 9} | {'-' * 9} | {'-' * 9} |")
        for name, a, b, c, d in accuracy(t_a, r_a):
            print(f"| {name:12s} | {a:>9s} | {b:>9s} | {c:>9s} | {d:>9s} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
