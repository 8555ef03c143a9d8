"""Benchmark: the closed-loop QP differential IK of ``planner.track`` against Pink, same process.

Task: the UR5 tool follows an orientation spline through seven attitudes (20 to 35 degrees apart,
6 s) at 1 kHz from the home posture, holding the tool position. Both sides get the same reference,
pre-sampled in one batched call inside their timed region.

- ours: ``planner.track(robot, spline, q0=q_home, dt=1e-3, solver=...)``: orientation task with
  feed-forward, position hold, posture, damping; joint position, velocity and acceleration limits.
- Pink: ``FrameTask`` (position and orientation cost 1, gain 1) targeting the reference pose of the
  *next* tick (Pink has no feed-forward; a unit-gain task aimed one step ahead is its best tracking),
  ``PostureTask`` (cost 1e-3) toward the home posture, ``ConfigurationLimit`` and ``VelocityLimit``,
  ``solve_ik`` then ``Configuration.integrate_inplace`` each tick, ``solve_ik``'s default solver settings.

A tick is everything the closed loop does per step. CPU time (``time.thread_time``, the machine is
shared) of the whole ``planner.track`` call, and of Pink's whole loop, divided by the ticks; the best of
``--repeats`` runs is printed, with all runs. Median and p99 per tick come from a separate run of each
that times every tick with ``time.thread_time`` (ours through ``track(clock=time.thread_time)``).
Errors and limit usage are computed the same way for both from the logged ``q`` and ``v``. A last
run squeezes the same attitudes into ``--stress-duration`` seconds, too fast for the arm, and shows
whose joint limits hold.

Run: ``python benchmarks/bench_ik.py`` (about a minute); ``--duration 1 --repeats 1`` for a quick look.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import pinocchio as pin

import planner
import robots
from planner.ik import DifferentialIK
from planner.trajectories.orientation import OrientationSpline

DT = 1e-3
SOLVERS = ("osqp", "daqp", "quadprog")

# tool attitudes relative to the home tool attitude (rotation vectors [rad], world frame)
ROTVECS = [
    [0.0, 0.0, 0.0],
    [0.35, 0.0, 0.1],
    [0.0, 0.4, 0.35],
    [-0.3, -0.1, -0.35],
    [0.1, -0.45, 0.0],
    [0.35, 0.2, 0.25],
    [0.0, 0.0, 0.0],
]


def make_reference(robot, duration: float) -> OrientationSpline:
    R0, _ = DifferentialIK(robot).tool_pose(robot.q_home)
    rotations = np.array([pin.exp3(np.array(w)) @ R0 for w in ROTVECS])
    return OrientationSpline(np.linspace(0.0, duration, len(ROTVECS)), rotations)


def run_ours(robot, reference, solver: str, clock=None):
    kwargs = {} if clock is None else {"clock": clock}
    t0 = time.thread_time()
    result = planner.track(robot, reference, q0=robot.q_home, dt=DT, solver=solver, **kwargs)
    cpu = time.thread_time() - t0
    return result, cpu / len(result)


def run_pink(robot, reference, solver: str, per_tick: bool = False):
    import pink
    from pink.limits import ConfigurationLimit, VelocityLimit
    from pink.tasks import FrameTask, PostureTask

    model = robot.model
    t_start = time.thread_time()
    t0, t1 = reference.times[0], reference.times[-1]
    n = int(np.floor((t1 - t0) / DT + 1e-9)) + 1
    ts = np.minimum(t0 + DT * np.arange(n + 1), t1)
    R_ref = reference.sample(ts).rotation  # one batched call, as track() does
    configuration = pink.Configuration(model, model.createData(), np.array(robot.q_home))
    frame_task = FrameTask(robot.tool_frame, position_cost=1.0, orientation_cost=1.0)
    posture_task = PostureTask(cost=1e-3)
    posture_task.set_target(np.array(robot.q_home))
    tasks = [frame_task, posture_task]
    limits = [ConfigurationLimit(model), VelocityLimit(model)]
    p_hold = configuration.get_transform_frame_to_world(robot.tool_frame).translation.copy()
    qs = np.zeros((n, model.nq))
    vs = np.zeros((n, model.nv))
    tick = np.zeros(n)
    clock = time.thread_time
    for k in range(n):
        tic = clock() if per_tick else 0.0
        qs[k] = configuration.q
        frame_task.set_target(pin.SE3(R_ref[k + 1], p_hold))
        v = pink.solve_ik(configuration, tasks, DT, solver=solver, limits=limits)
        configuration.integrate_inplace(v, DT)
        vs[k] = v
        if per_tick:
            tick[k] = clock() - tic
    cpu = time.thread_time() - t_start
    return qs, vs, cpu / n, tick, ts[:n], R_ref[:n], p_hold


def pink_metrics(robot, qs, vs, R_ref, p_hold):
    data = robot.model.createData()
    oe = np.zeros(len(qs))
    pe = np.zeros(len(qs))
    for k, q in enumerate(qs):
        pin.framesForwardKinematics(robot.model, data, q)
        M = data.oMf[robot.tool_frame_id]
        oe[k] = np.linalg.norm(pin.log3(M.rotation.T @ R_ref[k]))
        pe[k] = np.linalg.norm(M.translation - p_hold)
    return limit_metrics(robot, qs, vs, oe, pe)


def limit_metrics(robot, qs, vs, oe, pe):
    prev = np.vstack([np.zeros((1, vs.shape[1])), vs[:-1]])
    acc = np.abs(vs - prev) / DT
    return {
        "orientation_error_rms": float(np.sqrt(np.mean(oe**2))),
        "orientation_error_max": float(oe.max()),
        "position_error_max": float(pe.max()),
        "velocity_usage": float((np.abs(vs) / robot.velocity_limit).max()),
        "acceleration_usage": float((acc / robot.acceleration_limit).max()),
        "position_ok": bool(np.all(qs >= robot.position_lower) and np.all(qs <= robot.position_upper)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=6.0, help="spline duration [s]")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per side and solver")
    parser.add_argument("--stress-duration", type=float, default=2.0,
                        help="duration [s] of the too-fast run that checks the limits")  # fmt: skip
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # qpsolvers' dense-to-sparse notices on Pink's side

    robot = robots.load("ur5")
    reference = make_reference(robot, args.duration)
    # warm up both sides (compiled kernels loaded, solvers imported)
    short = make_reference(robot, 0.05)
    for solver in SOLVERS:
        run_ours(robot, short, solver)
        run_pink(robot, short, solver)

    rows = {}
    for solver in SOLVERS:
        ours_runs = [run_ours(robot, reference, solver) for _ in range(args.repeats)]
        pink_runs = [run_pink(robot, reference, solver) for _ in range(args.repeats)]
        result, _ = ours_runs[0]
        ours_tick = run_ours(robot, reference, solver, clock=time.thread_time)[0].solve_time
        pink_out = run_pink(robot, reference, solver, per_tick=True)
        qs, vs, _, pink_tick, _, R_ref, p_hold = pink_out
        s = result.summary()
        ours_m = limit_metrics(robot, result.q, result.v, result.orientation_error, result.position_error)
        assert abs(ours_m["orientation_error_max"] - s["orientation_error_max"]) < 1e-15
        rows[solver] = {
            "ours_mean": min(r[1] for r in ours_runs),
            "ours_all": [r[1] for r in ours_runs],
            "ours_median": float(np.median(ours_tick)),
            "ours_p99": float(np.percentile(ours_tick, 99)),
            "pink_mean": min(r[2] for r in pink_runs),
            "pink_all": [r[2] for r in pink_runs],
            "pink_median": float(np.median(pink_tick)),
            "pink_p99": float(np.percentile(pink_tick, 99)),
            "ours": ours_m,
            "pink": pink_metrics(robot, qs, vs, R_ref, p_hold),
            "ticks": len(result),
            "fallbacks": s["fallbacks"],
        }

    us = 1e6
    print(f"UR5 orientation spline, {len(ROTVECS)} attitudes, {args.duration:g} s at 1 kHz "
          f"({rows['osqp']['ticks']} ticks)")
    print(f"CPU time per tick (time.thread_time), mean of the whole run: best of {args.repeats}")
    print()
    head = (f"{'solver':<9} {'ours mean':>10} {'median':>8} {'p99':>8} | {'Pink mean':>10} {'median':>8} "
            f"{'p99':>8} | {'Pink/ours':>9}")  # fmt: skip
    print(head)
    print("-" * len(head))
    for solver, r in rows.items():
        print(f"{solver:<9} {r['ours_mean'] * us:>8.1f}us {r['ours_median'] * us:>6.1f}us "
              f"{r['ours_p99'] * us:>6.1f}us | {r['pink_mean'] * us:>8.1f}us {r['pink_median'] * us:>6.1f}us "
              f"{r['pink_p99'] * us:>6.1f}us | {r['pink_mean'] / r['ours_mean']:>8.1f}x")  # fmt: skip
    print()
    for solver, r in rows.items():
        runs_o = ", ".join(f"{x * us:.1f}" for x in r["ours_all"])
        runs_p = ", ".join(f"{x * us:.1f}" for x in r["pink_all"])
        print(f"  all runs [us/tick] {solver}: ours {runs_o}; Pink {runs_p}")
    print()
    fastest_ours = min(rows, key=lambda k: rows[k]["ours_mean"])
    fastest_pink = min(rows, key=lambda k: rows[k]["pink_mean"])
    r_osqp = rows["osqp"]["pink_mean"] / rows["osqp"]["ours_mean"]
    r_fast = rows[fastest_pink]["pink_mean"] / rows[fastest_ours]["ours_mean"]
    print(f"goal OSQP vs Pink+OSQP >= 10x: {r_osqp:6.1f}x  {'met' if r_osqp >= 10 else 'NOT met'}")
    print(f"goal fastest ({fastest_ours}) vs Pink's fastest ({fastest_pink}) >= 3x: "
          f"{r_fast:6.1f}x  {'met' if r_fast >= 3 else 'NOT met'}")  # fmt: skip
    print()
    head = METRIC_HEAD
    print(head)
    print("-" * len(head))
    for solver, r in rows.items():
        for side in ("ours", "pink"):
            print(metric_row(solver, side, r[side]))
    print()
    print("errors in rad and m; |v|/vmax and |a|/amax: peak joint velocity and acceleration over")
    print("their limits (above 1 = limit exceeded; Pink enforces no acceleration limit). Ours: "
          + ", ".join(f"{k} {r['fallbacks']} fallbacks" for k, r in rows.items()))

    # the same attitudes, too fast for the arm: the limits must hold while the tracking falls behind
    fast = make_reference(robot, args.stress_duration)
    print()
    print(f"limit stress: the same attitudes in {args.stress_duration:g} s, more than the joints allow:")
    print("ours holds the velocity and acceleration limits and falls behind; Pink enforces no acceleration")
    print("limit, and with OSQP's loose default tolerance it also exceeds the velocity limit")
    print(METRIC_HEAD)
    print("-" * len(METRIC_HEAD))
    for solver in SOLVERS:
        result, _ = run_ours(robot, fast, solver)
        qs, vs, _, _, _, R_ref, p_hold = run_pink(robot, fast, solver)
        ours_m = limit_metrics(robot, result.q, result.v, result.orientation_error, result.position_error)
        print(metric_row(solver, "ours", ours_m))
        print(metric_row(solver, "pink", pink_metrics(robot, qs, vs, R_ref, p_hold)))


METRIC_HEAD = (f"{'solver':<9} {'side':<5} {'orient RMS':>11} {'orient max':>11} {'pos max':>10} "
               f"{'|v|/vmax':>9} {'|a|/amax':>9} {'q in lim':>8}")  # fmt: skip


def metric_row(solver: str, side: str, m: dict) -> str:
    return (f"{solver:<9} {side:<5} {m['orientation_error_rms']:>11.3g} {m['orientation_error_max']:>11.3g} "
            f"{m['position_error_max']:>10.3g} {m['velocity_usage']:>9.4f} {m['acceleration_usage']:>9.3f} "
            f"{'yes' if m['position_ok'] else 'NO':>8}")  # fmt: skip


if __name__ == "__main__":
    main()
