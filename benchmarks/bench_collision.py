"""Collision-aware tracking on the UR5: tick cost with and without the collision limit, the fast
representation against Pinocchio's mesh distances, and Pink's SelfCollisionBarrier, in one run.

Scenario: the demo reference (``planner/data/ur5_demo.yaml``, 6 s, tool position held) at 1 kHz, with
self-collision (14 SRDF body pairs) and the demo's table (``planner/data/ur5_table.yaml``).

- ours: ``planner.track(..., self_collision=True, obstacles=[table])``; the per-tick CPU time
  (``track(clock=time.thread_time)``) against the same call without collision avoidance;
- the floor of a collision tick: ``pin.computeJointJacobians`` (the Jacobians every method needs) and,
  for the mesh representation, ``pin.computeDistances`` over the same pairs on the original meshes;
- Pink 4.4 (``pink.barriers.SelfCollisionBarrier``, its own docstring asks for smooth convex shapes):
  its fairest setup is given the **same capsules** as ours as coal ``Capsule`` geometries (plus the
  table as a coal ``Box``), the same pairs, DAQP, ``FrameTask`` + ``PostureTask`` with configuration and
  velocity limits aimed one tick ahead (as in ``bench_ik.py``); its barrier on all pairs and on the 4
  closest, the faster counted;
- the approximation error: mesh minus capsule distance per pair every 10th tick of our run, and the
  verdict's per-pair minima against ``computeDistances`` on every 10th tick.

Run: ``python benchmarks/bench_collision.py`` (about a minute). Figures vary by some 30 % on a shared
machine: report them with the load.
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin
from _peers import require

import planner
import robots
from planner.cli.demo import DEMO_TABLE, demo_waypoints_path
from planner.collision.clearance import mesh_scene
from planner.collision.limit import CollisionLimit
from planner.io.obstacles import load_obstacles

DT = 1e-3


def capsule_geometry_model(robot, limit):
    """Pink's collision model: our capsules as coal shapes on their joints, the table, our pairs."""
    import coal

    gm = pin.GeometryModel()
    for c in limit.capsules:
        a, b = np.array(c.a), np.array(c.b)
        length = float(np.linalg.norm(b - a))
        if length < 1e-9:
            shape, R = coal.Sphere(c.radius), np.eye(3)
        else:
            z = (b - a) / length
            x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
            x /= np.linalg.norm(x)
            shape, R = coal.Capsule(c.radius, length), np.column_stack([x, np.cross(z, x), z])
        gm.addGeometryObject(
            pin.GeometryObject(f"cap{len(gm.geometryObjects)}", c.joint, 0, pin.SE3(R, (a + b) / 2), shape)
        )
    obstacle_ids = []
    for o in limit.obstacles:
        from planner.collision.clearance import coal_geometry

        obstacle_ids.append(
            gm.addGeometryObject(
                pin.GeometryObject(
                    o.name, 0, 0, pin.SE3(np.asarray(o.rotation), np.asarray(o.position)), coal_geometry(o)
                )
            )
        )
    for i, j in limit.pairs:
        gm.addCollisionPair(pin.CollisionPair(int(i), int(j) if j >= 0 else obstacle_ids[-1 - int(j)]))
    return gm


def run_pink(robot, reference, gm, n_pairs):
    import pink
    from pink.barriers import SelfCollisionBarrier
    from pink.limits import ConfigurationLimit, VelocityLimit
    from pink.tasks import FrameTask, PostureTask

    model = robot.model
    t0, t1 = reference.times[0], reference.times[-1]
    n = int(np.floor((t1 - t0) / DT + 1e-9)) + 1
    ts = np.minimum(t0 + DT * np.arange(n + 1), t1)
    R_ref = reference.sample(ts).rotation
    q0 = planner.track(robot, reference, duration=0.0).q[0]  # the same start as ours
    cfg = pink.Configuration(model, model.createData(), q0, collision_model=gm)
    frame = FrameTask(robot.tool_frame, position_cost=1.0, orientation_cost=1.0)
    posture = PostureTask(cost=1e-3)
    posture.set_target(np.array(robot.q_home))
    limits = [ConfigurationLimit(model), VelocityLimit(model)]
    barrier = SelfCollisionBarrier(n_collision_pairs=n_pairs, gain=1.0, d_min=0.005)
    p_hold = cfg.get_transform_frame_to_world(robot.tool_frame).translation.copy()
    ticks = np.zeros(n)
    clock = time.thread_time
    qs = np.zeros((n, model.nq))
    for k in range(n):
        tic = clock()
        qs[k] = cfg.q
        frame.set_target(pin.SE3(R_ref[k + 1], p_hold))
        v = pink.solve_ik(
            cfg, [frame, posture], DT, solver="daqp", limits=limits, barriers=[barrier], safety_break=False
        )
        cfg.integrate_inplace(v, DT)
        ticks[k] = clock() - tic
    return ticks, qs


def main() -> None:
    require("pink")
    ur5 = robots.load("ur5")
    table = load_obstacles(demo_waypoints_path().with_name(DEMO_TABLE))
    reference = planner.reference_for_robot(planner.load_waypoints(demo_waypoints_path()), ur5)
    for solver in ("box", "osqp", "daqp"):  # compile (OSQP's polish on its first solve), warm up
        planner.track(ur5, reference, duration=0.2, solver=solver, self_collision=True, obstacles=table)
    us = 1e6

    rows = {}
    for solver in ("osqp", "daqp"):
        free = planner.track(ur5, reference, solver=solver, clock=time.thread_time)
        t = time.thread_time()
        guarded = planner.track(
            ur5, reference, solver=solver, clock=time.thread_time, self_collision=True, obstacles=table
        )
        whole = time.thread_time() - t
        rows[solver] = (free.solve_time, guarded.solve_time, whole - guarded.solve_time.sum())
    limit = CollisionLimit(ur5, table, self_collision=True)
    active = sum(limit.constraint(ur5.model, _jac(ur5, q), q, None, DT) is not None for q in guarded.q[::50])
    print(
        f"UR5, demo reference 6 s at 1 kHz, {len(limit)} body pairs ({len(limit.self_pairs)} self + "
        f"{len(limit) - len(limit.self_pairs)} table), {len(limit.pairs)} capsule pairs, "
        f"{len(limit.capsules)} capsules; rows active on {active} of {len(guarded.q[::50])} sampled ticks"
    )
    print("CPU time per tick (time.thread_time), mean / median / p99:")
    for solver, (f, g, post) in rows.items():
        print(
            f"  {solver:5s} collision-free {f.mean() * us:6.1f} / {np.median(f) * us:6.1f} / "
            f"{np.percentile(f, 99) * us:6.1f} us | with the collision limit {g.mean() * us:6.1f} / "
            f"{np.median(g) * us:6.1f} / {np.percentile(g, 99) * us:6.1f} us | "
            f"ratio {g.mean() / f.mean():.2f}x "
            f"(goal <= 5x) | verdict pass after the loop {post:.2f} s"
        )

    # floors and the mesh representation
    model, data = ur5.model, ur5.model.createData()
    gm, index = mesh_scene(ur5, limit)
    gd = pin.GeometryData(gm)
    qs = guarded.q[::10]
    t = time.thread_time()
    for q in qs:
        pin.computeJointJacobians(model, data, q)
    jac = (time.thread_time() - t) / len(qs)
    t = time.thread_time()
    for q in qs:
        limit.distances(q)
    ours_d = (time.thread_time() - t) / len(qs)
    mesh = np.empty((len(qs), len(index)))
    t = time.thread_time()
    for k, q in enumerate(qs):
        pin.updateGeometryPlacements(model, data, gm, gd, q)
        pin.computeDistances(gm, gd)
        mesh[k] = [gd.distanceResults[i].min_distance for i in index]
    mesh_t = (time.thread_time() - t) / len(qs)
    caps = np.array([limit.body_distances(q) for q in qs])
    err = mesh - caps
    print(
        f"distances per tick: ours (capsules, all {len(limit.pairs)} capsule pairs) {ours_d * us:.1f} us | "
        f"pin.computeDistances on the meshes ({len(index)} pairs) {mesh_t * us:.0f} us | "
        f"{mesh_t / ours_d:.0f}x | floor pin.computeJointJacobians {jac * us:.1f} us"
    )
    print(
        f"approximation error (mesh - capsule) over {len(qs)} ticks x {len(index)} pairs: "
        f"min {err.min() * 1e3:.2f} mm, "
        f"median {np.median(err) * 1e3:.1f} mm, max {err.max() * 1e3:.1f} mm; verdict's stated max "
        f"{guarded.clearance.approximation_error * 1e3:.1f} mm"
    )
    c = guarded.clearance
    brute = mesh.min(axis=0)
    gap = brute - c.pair_min
    print(
        f"verdict vs computeDistances every 10th tick: per-pair minima differ by {gap.min() * 1e3:.3f} to "
        f"{gap.max() * 1e3:.3f} mm (>= 0: the verdict covers every tick); {int(c.certified.sum())} of "
        f"{len(c.certified)} pairs exact, min clearance {c.min_clearance * 1e3:.1f} mm "
        f"({c.closest[0]}-{c.closest[1]})"
    )

    # Pink
    gmp = capsule_geometry_model(ur5, limit)
    best = None
    for n_pairs in (len(limit.pairs), 4):
        ticks, _ = run_pink(ur5, reference, gmp, n_pairs)
        print(
            f"Pink SelfCollisionBarrier ({n_pairs} pairs, DAQP, the same capsules): "
            f"{ticks.mean() * us:.1f} / "
            f"{np.median(ticks) * us:.1f} / {np.percentile(ticks, 99) * us:.1f} us per tick"
        )
        best = ticks.mean() if best is None else min(best, ticks.mean())
    ours_best = min(g.mean() for _, g, _ in rows.values())
    print(f"Pink's fastest / ours fastest with the collision limit: {best / ours_best:.1f}x (goal >= 10x)")


def _jac(robot, q):
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q)
    return data


if __name__ == "__main__":
    main()
