"""Benchmark: ``planner.retime`` (TOPP-RA on the UR5 under joint and tool limits), certified by tracking.

One run prints, each against its figure in issue #11:

1. certified: the demo path and ``--random`` attitude paths around the UR5's home (4 waypoints up to
   0.35 rad from home per axis, 4.5 s), retimed under the joint limits alone and with tool limits
   (1.5 rad/s, 4 rad/s^2), then tracked at 1 kHz: passed, every joint limit held, and the binding
   limit's usage (the largest of the tracked joint usage and the retimed reference's tool usage);
2. optimal: our duration (150-point grid) against TOPP-RA on a 1,000-point grid of the same joint
   path (``q``, ``q_s``, ``q_ss`` from our IK at the 1,000 points) with toppra's own
   ``JointVelocityConstraint``/``JointAccelerationConstraint``, run directly: with rest ends
   (``sd = 0``, toppra's default) and with our end speeds given to it (its fairest setup: a rest end
   of the reference needs no zero ``sdot``);
3. against ``allocate_times`` for the same tool limits (where the UR5's joints do not bind: their
   peak usage is printed), on the same geometric path: ``2 --random`` sets of 5 attitudes per setting,
   ``spline_from_limits`` then ``retime`` of that spline; beside it the optimum on that path with a 7x
   finer grid and 4x finer polygon (what grid and polygon cost), and two lower bounds on any time law:
   bang-coast-bang over the path's arc length, and over the geodesic chain through the waypoints (the
   issue's "strict lower bound", which no law on the spline's curved path can reach);
4. fast: retiming the demo (6 s, 5 waypoints) including the IK pass, median of ``--repeats``; the peer
   is toppra's usual pipeline on the same joint path (``SplineInterpolator`` through our 150 grid
   ``q`` + joint constraints + ``compute_trajectory``, no IK); the floor is the unavoidable calls: the
   reference sampled on the grid, one Jacobian and one drift term per grid point (Pinocchio), and
   toppra's two passes on our precomputed rows;
5. jerk: the demo with ``max_jerk`` in 50-400 rad/s^3, duration against the jerk-free optimum, tracked,
   with the tracked joint jerk (second differences of the joint velocity);
6. the jerk-limited law against a Ruckig profile on ``s`` (``ruckig``, the ``[bench]`` extra): rest to
   rest with constant bounds on ``sdot``, ``sddot``, ``sdddot``, the bounds that minimize its duration
   (grid, then Nelder-Mead), each slowed down uniformly until every limit holds (the same check as ours).

CPU times (``time.thread_time``: the machine is shared, and wall times there swing 3x with the load);
ratios vary.
Run: ``python benchmarks/bench_retime.py`` (about a minute).
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import time

import numpy as np
import pinocchio as pin
from _peers import require

try:
    import toppra
    import toppra.algorithm
    import toppra.constraint
except ImportError:  # a peer: named, with the command that installs it
    require("toppra")
    raise

import planner
import robots
from planner.cli.demo import demo_waypoints_path
from planner.ik import DifferentialIK
from planner.retiming import retime
from planner.retiming.constraints import build_rows
from planner.retiming.path import path_grid, sample_path
from planner.retiming.retime import _end_speeds
from planner.retiming.topp import solve_topp
from planner.trajectories.orientation import OrientationSpline
from planner.trajectories.timing import spline_from_limits

toppra.setup_logging("ERROR")


def random_paths(robot, rng, count, n=4, spread=0.35, duration=4.5):
    R0, _ = DifferentialIK(robot).tool_pose(robot.q_home)
    for _ in range(count):
        w = rng.uniform(-spread, spread, size=(n, 3))
        w[0] = 0.0
        yield OrientationSpline(np.linspace(0, duration, n), np.array([pin.exp3(v) @ R0 for v in w]))


def certify(robot, ref, **limits):
    out = retime(robot, ref, **limits)
    s = planner.track(robot, out).summary()
    tool = [float(u.max()) for n, u in out.usage.usage.items() if not n.startswith("joint")]
    binding = max([s["velocity_limit_usage"], s["acceleration_limit_usage"], *tool])
    held = (
        s["joint_position_limits_ok"] and s["joint_velocity_limits_ok"] and s["joint_acceleration_limits_ok"]
    )
    return out, s["passed"], held, binding, s["orientation_error_max"]


class GridPath(toppra.interpolator.AbstractGeometricPath):
    """A joint path given on a grid (exact values at the grid points, which is all toppra reads)."""

    def __init__(self, jp):
        self.jp = jp

    def __call__(self, s, order=0):
        idx = np.searchsorted(self.jp.s, np.atleast_1d(s))
        return (self.jp.q, self.jp.q_s, self.jp.q_ss)[order][np.minimum(idx, len(self.jp.s) - 1)]

    @property
    def dof(self):
        return 6

    @property
    def path_interval(self):
        return np.array([self.jp.s[0], self.jp.s[-1]])


def toppra_direct(robot, jp, sd_start, sd_end):
    cons = [toppra.constraint.JointVelocityConstraint(np.asarray(robot.velocity_limit)),
            toppra.constraint.JointAccelerationConstraint(np.asarray(robot.acceleration_limit))]  # fmt: skip
    algo = toppra.algorithm.TOPPRA(cons, GridPath(jp), gridpoints=jp.s, solver_wrapper="seidel")
    _, sd, _ = algo.compute_parameterization(sd_start, sd_end)
    if sd is None or np.isnan(sd).any():
        return float("nan")
    return float(np.sum(2 * np.diff(jp.s) / (sd[:-1] + sd[1:])))


def section_certified(robot, demo, rng, count):
    print("1. certified by tracking (1 kHz): passed / joint limits held / binding usage / attitude error max")
    rows = [("demo, joint limits", demo, {})]
    rows += [(f"random {k}, joint limits", r, {}) for k, r in enumerate(random_paths(robot, rng, count))]
    rng2 = np.random.default_rng(7)
    rows += [(f"random {k}, + tool 1.5 rad/s, 4 rad/s^2", r,
              {"max_angular_velocity": 1.5, "max_angular_acceleration": 4.0})
             for k, r in enumerate(random_paths(robot, rng2, count))]  # fmt: skip
    ok = 0
    for name, ref, lim in rows:
        out, passed, held, binding, err = certify(robot, ref, **lim)
        ok += passed and held and binding >= 0.97
        print(f"   {name:42s} {ref.duration:.2f} s -> {out.duration:.3f} s  passed {passed}  held {held}  "
              f"binding {out.usage.binding} {binding:.4f}  err {err:.1e} rad")  # fmt: skip
    print(f"   => {ok}/{len(rows)} certified with binding usage >= 0.97 (goal: all)")


def section_optimal(robot, demo, rng, count):
    print(
        "2. optimal: ours (150 points) vs TOPP-RA run directly on a 1,000-point grid of the same joint path"
    )
    ratios = []
    for name, ref in [
        ("demo", demo),
        *((f"random {k}", r) for k, r in enumerate(random_paths(robot, rng, count))),
    ]:
        ours = retime(robot, ref)
        fine = retime(robot, ref, grid_points=1000)  # the same joint path at 1,000 points (our IK)
        jp = fine.joint_path
        rest = toppra_direct(robot, jp, 0.0, 0.0)
        ends = toppra_direct(robot, jp, fine.law.sdot[0], fine.law.sdot[-1])
        ratios.append(ours.duration / ends)
        print(f"   {name:10s} ours {ours.duration:.4f} s | toppra 1000 pts: our end speeds {ends:.4f} s "
              f"(ours/toppra {ours.duration / ends:.4f}), rest ends sd=0 {rest:.4f} s")  # fmt: skip
    print(f"   => ours / toppra-1000 worst {max(ratios):.4f}, best {min(ratios):.4f} (goal: within 1.02)")


def rest_to_rest_bound(length, w, a):
    """The shortest rest-to-rest motion over an arc ``length`` [rad] with ``|omega| <= w`` and the
    tangential ``|d|omega|/dt| <= |alpha| <= a`` (bang-coast-bang): no time law on a path of that length
    is faster (curvature only adds to ``|alpha|``)."""
    return length / w + w / a if length >= w * w / a else 2.0 * np.sqrt(length / a)


def fine_optimum(robot, planned, w, a):
    """Our law on 1,000 points with the norm bounds as 128-gons (>= 0.9997 of the disc): the optimum on
    this path up to a discretization 7x finer and a polygon 4x finer than the defaults."""
    from planner.retiming import constraints

    sides, constraints.POLYGON_SIDES = constraints.POLYGON_SIDES, 128
    try:
        return retime(robot, planned, max_angular_velocity=w, max_angular_acceleration=a, grid_points=1000)
    finally:
        constraints.POLYGON_SIDES = sides


def section_allocate(robot, count):
    print("3. against allocate_times for the same tool limits, on the same geometric path, joints not "
          "binding; beside it, the best any time law on that path can do (the optimum on a 7x finer grid and "
          "4x finer polygon) and the lower bound of its arc length (bang-coast-bang on it), and that of the "
          "geodesic chain through the waypoints (the issue's 'strict lower bound')")  # fmt: skip
    R0, _ = DifferentialIK(robot).tool_pose(robot.q_home)
    medians = []
    for spread in (0.15, 0.4):
        for w, a in ((0.5, 1.0), (1.0, 1.0), (0.5, 4.0)):
            rng = np.random.default_rng(12)
            ratios, fine, arc, geo, joints, bindings = [], [], [], [], [], set()
            for _ in range(count):
                v = rng.uniform(-spread, spread, size=(5, 3))
                v[0] = 0.0
                rotations = np.array([pin.exp3(x) @ R0 for x in v])
                planned = spline_from_limits(rotations, w, a)
                out = retime(robot, planned, max_angular_velocity=w, max_angular_acceleration=a)
                ratios.append(planned.duration / out.duration)
                fine.append(planned.duration / fine_optimum(robot, planned, w, a).duration)
                s = np.linspace(planned.times[0], planned.times[-1], 20001)
                length = np.trapezoid(np.linalg.norm(planned.sample(s).angular_velocity, axis=1), s)
                arc.append(planned.duration / rest_to_rest_bound(length, w, a))
                chord = sum(np.linalg.norm(pin.log3(p.T @ q)) for p, q in itertools.pairwise(rotations))
                geo.append(planned.duration / rest_to_rest_bound(chord, w, a))
                peaks = [out.usage.peak(n)[0] for n in ("joint_velocity", "joint_acceleration")]
                joints.append(max(peaks))
                bindings.add(out.usage.binding)
            medians.append(statistics.median(ratios))
            med = statistics.median
            print(f"   +-{spread} rad, {w} rad/s, {a} rad/s^2, {count} sets: allocate_times / retime median "
                  f"{medians[-1]:.3f}x (min {min(ratios):.3f}x, max {max(ratios):.3f}x), binding "
                  f"{sorted(bindings)}, "
                  f"joint usage max {max(joints):.2f}; allocate_times / fine optimum {med(fine):.3f}x; "
                  f"/ arc-length bound {med(arc):.3f}x; / geodesic bound {med(geo):.3f}x")  # fmt: skip
    print(f"   => medians {min(medians):.3f}x to {max(medians):.3f}x (goal: median >= 1.3x)")


def section_fast(robot, demo, repeats):
    print("4. fast: retiming the demo (6 s, 5 waypoints, 150 grid points) including the IK pass")
    retime(robot, demo)  # compile/load the kernels
    ours = []
    for _ in range(repeats):
        tic = time.thread_time()
        out = retime(robot, demo)
        ours.append(time.thread_time() - tic)
    jp = out.joint_path
    peer = []
    for _ in range(repeats):
        tic = time.thread_time()
        path = toppra.SplineInterpolator(jp.s, jp.q)
        vlim, alim = np.asarray(robot.velocity_limit), np.asarray(robot.acceleration_limit)
        tc = toppra.constraint
        cons = [tc.JointVelocityConstraint(vlim), tc.JointAccelerationConstraint(alim)]
        traj = toppra.algorithm.TOPPRA(
            cons, path, gridpoints=jp.s, solver_wrapper="seidel"
        ).compute_trajectory()
        peer.append(time.thread_time() - tic)
    # the floor: sampling the reference, one Jacobian + drift per grid point, toppra's passes on our rows
    model, data, fid = robot.model, robot.model.createData(), robot.tool_frame_id
    s = path_grid(demo, 150)
    floor = []
    for _ in range(repeats):
        tic = time.thread_time()
        gp = sample_path(demo, s, np.zeros(3))
        for q, qs in zip(jp.q, jp.q_s, strict=True):
            pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            pin.forwardKinematics(model, data, q, qs, np.zeros(6))
            pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        rows = build_rows(gp, jp, out.limits)
        xs, xe = _end_speeds(jp, (None, None), jerk=False)
        solve_topp(jp.s, rows, x_start=xs, x_end=xe)
        floor.append(time.thread_time() - tic)
    m_ours, m_peer, m_floor = (statistics.median(x) * 1e3 for x in (ours, peer, floor))
    print(f"   ours (IK + TOPP-RA + law + usage) median {m_ours:.1f} ms over {repeats} runs (goal <= 50 ms)")
    print(f"   peer toppra SplineInterpolator + joint constraints + compute_trajectory (no IK): {m_peer:.1f} "
          f"ms "
          f"(duration {traj.duration:.4f} s, rest ends), ours / peer {m_ours / m_peer:.2f}")  # fmt: skip
    print(f"   floor (reference sampling + Jacobian and drift per point + toppra passes on our rows): "
          f"{m_floor:.1f} ms, ours / floor {m_ours / m_floor:.2f}")  # fmt: skip


def section_jerk(robot, demo):
    print("5. jerk: the demo with max_jerk (joint and tool angular jerk), vs the jerk-free optimum")
    free = retime(robot, demo)
    for J in (50.0, 100.0, 150.0, 200.0, 400.0):
        tic = time.thread_time()
        out = retime(robot, demo, max_jerk=J)
        el = time.thread_time() - tic
        res = planner.track(robot, out)
        jerk = np.abs(np.diff(res.v[5:], 2, axis=0)).max() / res.dt**2
        print(f"   max_jerk {J:5.0f} rad/s^3: {out.duration:.3f} s = {out.duration / free.duration:.3f} x "
              f"{free.duration:.3f} s (goal <= 1.2), window {out.jerk_window:.3f} s, slow-down "
              f"{out.slowdown:.3f}, tracked passed {res.summary()['passed']}, tracked joint jerk max "
              f"{jerk:.1f} ({jerk / J:.3f} of the bound), {el * 1e3:.0f} ms")  # fmt: skip
    res = planner.track(robot, free)
    jerk = np.abs(np.diff(res.v[5:], 2, axis=0)).max() / res.dt**2
    print(f"   jerk-free TOPP-RA law, tracked: joint jerk max {jerk:.0f} rad/s^3 (bang-bang switches)")


class RuckigLaw:
    """A rest-to-rest Ruckig profile on ``s`` (1 DoF, constant bounds), as a time law."""

    def __init__(self, s0, s1, v, a, j):
        from ruckig import InputParameter, Result, Ruckig, Trajectory

        inp = InputParameter(1)
        inp.current_position, inp.target_position = [s0], [s1]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
        self.traj = Trajectory(1)
        if Ruckig(1).calculate(inp, self.traj) not in (Result.Working, Result.Finished):
            raise RuntimeError("ruckig failed")
        self.duration = float(self.traj.duration)

    def evaluate(self, t):
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        out = np.array([[x[0] for x in self.traj.at_time(float(tk))] for tk in t])
        h = 1e-6
        up = np.array([self.traj.at_time(min(float(tk) + h, self.duration))[2][0] for tk in t])
        dn = np.array([self.traj.at_time(max(float(tk) - h, 0.0))[2][0] for tk in t])
        return out[:, 0], out[:, 1], out[:, 2], (up - dn) / (2 * h)


def section_ruckig(robot, demo, jerks=(100.0, 200.0)):
    print("6. the jerk-limited law against Ruckig on s (rest to rest, constant bounds on sdot, sddot, "
          "sdddot), its fairest setup: the bounds minimizing its duration (a 5x5x5 grid, then Nelder-Mead), "
          "each candidate slowed down uniformly until every limit holds")  # fmt: skip
    from scipy.optimize import minimize

    from planner.retiming.retime import stretch_factor
    from planner.retiming.usage import limit_usage

    names = tuple(robot.joint_names)
    for J in jerks:
        ours = retime(robot, demo, max_jerk=J)
        path, jp, lim = ours.geometric_path, ours.joint_path, ours.limits
        free = retime(robot, demo)
        scale = np.array([float(free.law.sdot.max()), float(np.abs(free.law.u).max()), J])

        def cost(z, scale=scale, path=path, jp=jp, lim=lim):
            v, a, j = scale * np.exp(z)
            law = RuckigLaw(jp.s[0], jp.s[-1], v, a, j)
            t = np.linspace(0.0, law.duration, 400)
            return stretch_factor(limit_usage(law, path, jp, lim, t, names, 0.0)) * law.duration

        tic = time.thread_time()
        grid = np.log(np.geomspace(0.1, 10.0, 5))
        z0 = min((np.array([x, y, w]) for x in grid for y in grid for w in grid), key=cost)
        res = minimize(cost, z0, method="Nelder-Mead", options={"maxfev": 300, "xatol": 1e-3, "fatol": 1e-4})
        el = time.thread_time() - tic
        v, a, j = scale * np.exp(res.x)
        print(f"   max_jerk {J:.0f}: ours {ours.duration:.3f} s; Ruckig on s best {res.fun:.3f} s "
              f"(bounds sdot {v:.3g}, sddot {a:.3g}, sdddot {j:.3g} before the slow-down; search "
              f"{el:.1f} s CPU), Ruckig / ours {res.fun / ours.duration:.3f}")  # fmt: skip


def main() -> None:
    require("toppra", "ruckig")
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--random", type=int, default=6, help="random paths per section")
    p.add_argument("--repeats", type=int, default=20, help="timing runs")
    args = p.parse_args()
    robot = robots.load("ur5")
    demo = planner.reference_for_robot(planner.load_waypoints(demo_waypoints_path()), robot)
    rng = np.random.default_rng(11)
    section_certified(robot, demo, rng, args.random)
    section_optimal(robot, demo, rng, args.random)
    section_allocate(robot, 2 * args.random)
    section_fast(robot, demo, args.repeats)
    section_jerk(robot, demo)
    section_ruckig(robot, demo)


if __name__ == "__main__":
    main()
