"""Benchmark: the closed-loop differential IK of ``planner.track`` against its floor and Pink, one process.

Task: the UR5 tool follows an orientation spline through seven attitudes (20 to 35 degrees apart,
6 s) at 1 kHz from the home posture, holding the tool position. Both sides get the same reference,
pre-sampled in one batched call inside their timed region.

- floor: the Pinocchio calls one tick cannot do without, from Python, on the run's own ``q`` and
  ``v_prev``: ``forwardKinematics(q, v_prev, 0)``, ``computeJointJacobians``, ``updateFramePlacement``,
  ``getFrameJacobian`` and ``getFrameClassicalAcceleration`` (the tool's ``Jdot v``). Ours is these
  calls plus one compiled call (assembly, exact box-QP solve with its KKT check, integration).
- ours: ``planner.track(robot, spline, q0=q_home, dt=1e-3, solver=...)``: orientation task with
  feed-forward, position hold, posture, damping; joint position, velocity and acceleration limits.
  ``box`` is the default compiled solver; ``osqp``/``daqp``/``quadprog`` are the same QP through
  those backends.
- Pink (pink 4.4, its fairest setup): ``FrameTask`` (position and orientation cost 1, gain 1, aimed at
  the reference pose of the *next* tick: Pink has no feed-forward, and a unit-gain task aimed one step
  ahead is its best tracking; ``lm_damping=1e-3`` like ours), ``PostureTask`` cost 1e-3 toward the home
  posture (Pink's cost ``c`` enters the QP's Hessian as ``c^2``: 1e-3 is our posture weight 1e-6
  relative to the task weight 1), Tikhonov ``damping=1e-8`` like ours, Pink's own
  ``ConfigurationLimit``, ``VelocityLimit`` and ``AccelerationLimit`` (the robot's acceleration
  limits, ``set_last_integration`` each tick), OSQP with our tolerances (``eps_abs=1e-9``,
  ``eps_rel=1e-6``). Each tick is ``solve_ik``'s body (``check_limits``, ``build_ik``,
  ``qpsolvers.solve_problem``, ``v = dq / dt``) so the solver's setup time can be read off, then
  ``Configuration.integrate_inplace``.

A tick is everything the closed loop does per step. CPU time (``time.thread_time``; the machine is
shared) of the whole ``planner.track`` call and of Pink's whole loop, divided by the ticks, best of
``--repeats`` runs; median and p99 per tick from a run timing each tick. Pink re-creates OSQP's
workspace at every tick (through qpsolvers): the OSQP line also shows Pink without that setup
(the CPU time of OSQP's ``setup`` calls, read by wrapping the class qpsolvers instantiates,
subtracted). DAQP against DAQP is the fair headline:
both sides call the same active-set solver on the same QP. A last run squeezes the same attitudes
into ``--stress-duration`` seconds, too fast for the arm, and shows whose limits hold. ``--memory``
runs ``--memory-ticks`` ticks and prints the peak resident memory per tick; ``--compile`` times the
cold compilation of the IK kernels in a fresh process with an empty numba cache.

Run: ``python benchmarks/bench_ik.py`` (about two minutes; needs the ``[bench]`` extra for Pink);
``--duration 1 --repeats 1`` for a quick look.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np
import pinocchio as pin
from _peers import require

import planner
import robots
from planner.ik import DifferentialIK
from planner.trajectories.orientation import OrientationSpline

DT = 1e-3
SOLVERS = ("box", "daqp", "osqp", "quadprog")
PINK_SOLVERS = ("daqp", "osqp", "quadprog")
OSQP_TOL = {"eps_abs": 1e-9, "eps_rel": 1e-6}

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


def run_floor(robot, result) -> float:
    """CPU time per tick of the tick's unavoidable Pinocchio calls on the run's q and v_prev."""
    model, fid = robot.model, robot.tool_frame_id
    data = model.createData()
    qs = np.ascontiguousarray(result.q)
    prev = np.ascontiguousarray(np.vstack([np.zeros((1, model.nv)), result.v[:-1]]))
    zero = np.zeros(model.nv)
    LWA = pin.LOCAL_WORLD_ALIGNED
    fk, jj, fp, fj, fa = (pin.forwardKinematics, pin.computeJointJacobians, pin.updateFramePlacement,
                          pin.getFrameJacobian, pin.getFrameClassicalAcceleration)  # fmt: skip
    t0 = time.thread_time()
    for k in range(len(qs)):
        fk(model, data, qs[k], prev[k], zero)
        jj(model, data)
        fp(model, data, fid)
        fj(model, data, fid, LWA)
        _ = fa(model, data, fid, LWA).vector
    return (time.thread_time() - t0) / len(qs)


def run_pink(robot, reference, solver: str, per_tick: bool = False):
    import pink
    import qpsolvers
    from pink.limits import AccelerationLimit, ConfigurationLimit, VelocityLimit
    from pink.tasks import FrameTask, PostureTask

    model = robot.model
    t_start = time.thread_time()
    t0, t1 = reference.times[0], reference.times[-1]
    n = int(np.floor((t1 - t0) / DT + 1e-9)) + 1
    ts = np.minimum(t0 + DT * np.arange(n + 1), t1)
    R_ref = reference.sample(ts).rotation  # one batched call, as track() does
    configuration = pink.Configuration(model, model.createData(), np.array(robot.q_home))
    frame_task = FrameTask(robot.tool_frame, position_cost=1.0, orientation_cost=1.0, lm_damping=1e-3)
    posture_task = PostureTask(cost=1e-3)
    posture_task.set_target(np.array(robot.q_home))
    tasks = [frame_task, posture_task]
    accel = AccelerationLimit(model, np.array(robot.acceleration_limit))
    limits = [ConfigurationLimit(model), VelocityLimit(model), accel]
    options = OSQP_TOL if solver == "osqp" else {}
    p_hold = configuration.get_transform_frame_to_world(robot.tool_frame).translation.copy()
    qs = np.zeros((n, model.nq))
    vs = np.zeros((n, model.nv))
    tick = np.zeros(n)
    setup = 0.0
    v = np.zeros(model.nv)
    clock = time.thread_time
    timer = _SetupTimer() if solver == "osqp" else None
    for k in range(n):
        tic = clock() if per_tick else 0.0
        qs[k] = configuration.q
        frame_task.set_target(pin.SE3(R_ref[k + 1], p_hold))
        accel.set_last_integration(v, DT)
        configuration.check_limits(safety_break=False)
        problem = pink.build_ik(configuration, tasks, DT, damping=1e-8, limits=limits)
        sol = qpsolvers.solve_problem(problem, solver=solver, **options)
        if not sol.found or sol.x is None:
            raise RuntimeError(f"Pink's QP ({solver}) found no solution at tick {k}")
        v = sol.x / DT
        configuration.integrate_inplace(v, DT)
        vs[k] = v
        if per_tick:
            tick[k] = clock() - tic
    cpu = time.thread_time() - t_start
    if timer is not None:
        setup = timer.close()
    return {"qs": qs, "vs": vs, "tick_mean": cpu / n, "tick": tick, "R_ref": R_ref[:n], "p_hold": p_hold,
            "setup": setup / n}  # fmt: skip


class _SetupTimer:
    """Adds up the CPU time of OSQP's ``setup`` inside qpsolvers (which Pink calls once per tick) by
    wrapping the class qpsolvers instantiates; behaviour unchanged."""

    def __init__(self) -> None:
        from qpsolvers.solvers import osqp_

        self.module, self.original, self.total = osqp_, osqp_.OSQP, 0.0
        timer = self

        class Timed(osqp_.OSQP):  # type: ignore[misc, name-defined]
            def setup(self, *args, **kwargs):
                tic = time.thread_time()
                try:
                    return super().setup(*args, **kwargs)
                finally:
                    timer.total += time.thread_time() - tic

        osqp_.OSQP = Timed

    def close(self) -> float:
        self.module.OSQP = self.original
        return self.total


def pink_metrics(robot, out):
    data = robot.model.createData()
    qs, R_ref, p_hold = out["qs"], out["R_ref"], out["p_hold"]
    oe = np.zeros(len(qs))
    pe = np.zeros(len(qs))
    for k, q in enumerate(qs):
        pin.framesForwardKinematics(robot.model, data, q)
        M = data.oMf[robot.tool_frame_id]
        oe[k] = np.linalg.norm(pin.log3(M.rotation.T @ R_ref[k]))
        pe[k] = np.linalg.norm(M.translation - p_hold)
    return limit_metrics(robot, qs, out["vs"], oe, pe)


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


METRIC_HEAD = (f"{'solver':<9} {'side':<5} {'orient RMS':>11} {'orient max':>11} {'pos max':>10} "
               f"{'|v|/vmax':>9} {'|a|/amax':>9} {'q in lim':>8}")  # fmt: skip


def metric_row(solver: str, side: str, m: dict) -> str:
    return (f"{solver:<9} {side:<5} {m['orientation_error_rms']:>11.3g} {m['orientation_error_max']:>11.3g} "
            f"{m['position_error_max']:>10.3g} {m['velocity_usage']:>9.4f} {m['acceleration_usage']:>9.3f} "
            f"{'yes' if m['position_ok'] else 'NO':>8}")  # fmt: skip


def ours_metrics(robot, result):
    return limit_metrics(robot, result.q, result.v, result.orientation_error, result.position_error)


_COMPILE = """
import time, numpy as np, pinocchio as pin, robots
from types import SimpleNamespace as NS
t0 = time.perf_counter()
from planner.ik import DifferentialIK
ur5 = robots.load("ur5")
ik = DifferentialIK(ur5)
R0, _ = ik.tool_pose(ur5.q_home)
still = NS(rotation=R0, angular_velocity=np.zeros(3))
t1 = time.process_time()
ik.step(ur5.q_home, np.zeros(6), still, 1e-3)
t2 = time.process_time()
DifferentialIK(ur5, solver="osqp").step(ur5.q_home, np.zeros(6), still, 1e-3)
t3 = time.process_time()
print(f"{t2 - t1:.2f} {t3 - t2:.2f}")
"""


def compile_times() -> tuple[float, float]:
    """Cold compile [s of CPU] of the default tick (tick + tick_ok) and of the OSQP polish, in a fresh
    process with an empty numba cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = subprocess.run([sys.executable, "-c", _COMPILE], env=env, capture_output=True, text=True,
                             check=True).stdout.split()  # fmt: skip
    return float(out[0]), float(out[1])


def memory_per_tick(robot, ticks: int) -> tuple[float, int]:
    """Peak resident memory added by one ``track`` run of ``ticks`` ticks [bytes per tick]."""
    reference = make_reference(robot, (ticks - 1) * DT)
    planner.track(robot, reference, q0=robot.q_home, duration=0.01)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    result = planner.track(robot, reference, q0=robot.q_home)
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return (after - before) / len(result), len(result)


def main() -> None:
    require("pink", "qpsolvers")
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=6.0, help="spline duration [s]")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per side and solver")
    parser.add_argument("--stress-duration", type=float, default=2.0,
                        help="duration [s] of the too-fast run that checks the limits")  # fmt: skip
    parser.add_argument("--memory", action="store_true", help="measure the peak memory of a long run")
    parser.add_argument("--memory-ticks", type=float, default=1e6, help="ticks of the memory run")
    parser.add_argument("--compile", action="store_true", help="time the cold compile of the IK kernels")
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # qpsolvers' dense-to-sparse notices on Pink's side

    robot = robots.load("ur5")
    reference = make_reference(robot, args.duration)
    short = make_reference(robot, 0.05)  # warm up both sides (compiled kernels loaded, solvers imported)
    for solver in SOLVERS:
        run_ours(robot, short, solver)
    for solver in PINK_SOLVERS:
        run_pink(robot, short, solver)

    rows: dict[str, dict] = {}
    floors = []
    for solver in SOLVERS:
        runs = [run_ours(robot, reference, solver) for _ in range(args.repeats)]
        result = runs[0][0]
        floors += [run_floor(robot, result) for _ in range(args.repeats)]
        ticks = run_ours(robot, reference, solver, clock=time.thread_time)[0].solve_time
        rows[solver] = {"mean": min(r[1] for r in runs), "all": [r[1] for r in runs],
                        "median": float(np.median(ticks)), "p99": float(np.percentile(ticks, 99)),
                        "metrics": ours_metrics(robot, result), "ticks": len(result),
                        "fallbacks": result.summary()["fallbacks"]}  # fmt: skip
    pink: dict[str, dict] = {}
    for solver in PINK_SOLVERS:
        runs = [run_pink(robot, reference, solver) for _ in range(args.repeats)]
        per = run_pink(robot, reference, solver, per_tick=True)
        best = min(runs, key=lambda r: r["tick_mean"])
        pink[solver] = {"mean": best["tick_mean"], "all": [r["tick_mean"] for r in runs],
                        "median": float(np.median(per["tick"])), "p99": float(np.percentile(per["tick"], 99)),
                        "setup": best["setup"], "metrics": pink_metrics(robot, runs[0])}  # fmt: skip
    floor = min(floors)

    us = 1e6
    print(f"UR5 orientation spline, {len(ROTVECS)} attitudes, {args.duration:g} s at 1 kHz "
          f"({rows['box']['ticks']} ticks); CPU time per tick (time.thread_time), best of {args.repeats}")
    print(f"floor (Pinocchio's calls of one tick, from Python): {floor * us:.2f} us")
    print()
    head = (f"{'solver':<9} {'ours mean':>10} {'median':>8} {'p99':>8} {'ours/floor':>10} | "
            f"{'Pink mean':>10} "
            f"{'median':>8} {'p99':>8} | {'Pink/ours':>9}")  # fmt: skip
    print(head)
    print("-" * len(head))
    for solver, r in rows.items():
        line = (f"{solver:<9} {r['mean'] * us:>8.2f}us {r['median'] * us:>6.2f}us {r['p99'] * us:>6.2f}us "
                f"{r['mean'] / floor:>9.2f}x |")  # fmt: skip
        if solver in pink:
            p = pink[solver]
            line += (f" {p['mean'] * us:>8.1f}us {p['median'] * us:>6.1f}us {p['p99'] * us:>6.1f}us | "
                     f"{p['mean'] / r['mean']:>8.1f}x")  # fmt: skip
        print(line)
    print()
    for solver, r in rows.items():
        theirs = "; Pink " + ", ".join(f"{x * us:.1f}" for x in pink[solver]["all"]) if solver in pink else ""
        print(f"  all runs [us/tick] {solver}: ours " + ", ".join(f"{x * us:.2f}" for x in r["all"]) + theirs)
    print()
    fastest = min(pink, key=lambda k: pink[k]["mean"])
    osqp_no_setup = pink["osqp"]["mean"] - pink["osqp"]["setup"]
    r_daqp = pink["daqp"]["mean"] / rows["daqp"]["mean"]
    print(f"headline, DAQP vs DAQP (same solver, same QP): Pink/ours {r_daqp:.1f}x")
    r_osqp = pink["osqp"]["mean"] / rows["osqp"]["mean"]
    print(f"OSQP vs OSQP: {r_osqp:.1f}x; without Pink's per-tick OSQP setup "
          f"({pink['osqp']['setup'] * us:.1f} us/tick): {osqp_no_setup / rows['osqp']['mean']:.1f}x")
    r_fast = pink[fastest]["mean"] / rows["box"]["mean"]
    r_floor = rows["box"]["mean"] / floor
    print(f"goal default (box) <= 3x the floor: {r_floor:.2f}x  {'met' if r_floor <= 3 else 'NOT met'}")
    print(f"goal default (box) vs Pink's fastest ({fastest}) >= 15x: {r_fast:.1f}x  "
          f"{'met' if r_fast >= 15 else 'NOT met'}")
    print()
    print(METRIC_HEAD)
    print("-" * len(METRIC_HEAD))
    for solver in SOLVERS:
        print(metric_row(solver, "ours", rows[solver]["metrics"]))
        if solver in pink:
            print(metric_row(solver, "pink", pink[solver]["metrics"]))
    print()
    print("errors in rad and m; |v|/vmax and |a|/amax: peak joint velocity and acceleration over their")
    print("limits (above 1 = exceeded). Ours: "
          + ", ".join(f"{k} {r['fallbacks']} fallbacks" for k, r in rows.items()))

    fast = make_reference(robot, args.stress_duration)
    print()
    print(f"limit stress: the same attitudes in {args.stress_duration:g} s, more than the joints allow")
    print(METRIC_HEAD)
    print("-" * len(METRIC_HEAD))
    for solver in PINK_SOLVERS:
        result, _ = run_ours(robot, fast, solver)
        print(metric_row(solver, "ours", ours_metrics(robot, result)))
        try:
            print(metric_row(solver, "pink", pink_metrics(robot, run_pink(robot, fast, solver))))
        except RuntimeError as exc:
            print(f"{solver:<9} pink  {exc}")
    if args.memory:
        per, n = memory_per_tick(robot, int(args.memory_ticks))
        print()
        print(f"memory: a {n}-tick track() run raised the peak resident memory by {per:.0f} bytes per tick")
    if args.compile:
        box, osqp = compile_times()
        print(f"cold compile (CPU time, empty numba cache): default tick (tick, tick_ok) {box:.1f} s; "
              f"OSQP's polish_box {osqp:.1f} s")


if __name__ == "__main__":
    main()
