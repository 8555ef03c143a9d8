"""The verdict's clearances on a recorded run, on the original meshes (coal; placements by Pinocchio).

Two passes over the recorded configurations ``q (N, nq)``:

1. the capsule distance of every pair at every tick (compiled, :mod:`planner.collision.distance`). A
   capsule contains its link's mesh, so this is a **lower bound** of the mesh distance;
2. per pair, coal's distance (cold: :func:`_mesh_distance`) on the original collision meshes (and the
   obstacles as coal shapes: ``Box``, ``Sphere``, ``Capsule``, ``Cylinder``, ``Halfspace``, a mesh
   file as a BVH): first at the ``first_checks`` ticks of smallest capsule bound, then on a regular
   stride of about ``samples`` ticks, then at every tick within one stride of the best; a tick whose
   capsule bound is above the smallest mesh distance found is skipped (it cannot be closer: branch and
   bound). When no unchecked tick has a bound below the result, it is the pair's exact minimum over
   the run's ticks (``certified``); otherwise the minimum lies between ``pair_lower`` (the smallest
   unchecked bound) and ``pair_min``, found on the stride and refined around its best.

Before the mesh calls of a step (the first checks, the stride, the refinement), the distance of the
meshes' **convex hulls** at each of its ticks (coal's GJK, about 5 us against 0.1-0.7 ms for a mesh
pair) is a second lower bound: a hull contains its mesh, so the mesh distance is at least the hull
distance. The mesh calls then go in the order of the hull distances, smallest first, so the step's
minimum is met early; once a hull distance is above the pair's smallest mesh distance found (by more
than both computations' tolerances, :data:`_HULL_MARGIN`), the mesh distance there and at every later
tick of the order cannot be smaller: those ticks count as checked without a mesh call. A bound (capsule
or hull) proves something only when it is positive: coal's signed distance of intersecting meshes (a
triangle's depth) is not ordered by containment, so a tick whose containers intersect always gets its
mesh call. Once a pair has a positive best distance, a mesh call between two meshes asks only for a
distance below it (coal's traversal then prunes every pair of bounding volumes at least that far
apart: 2.3x faster near the closest approach); a call that finds none proves the tick cannot lower the
minimum. Each mesh call is cold (:func:`_mesh_distance`): pinocchio's ``computeDistance`` warm-starts
GJK from the call before, which moves a distance by up to 3e-10 m with the order of the calls. So the
minima, their times, the certified lower bounds and the witness points are exactly those of the same
passes with neither bound (every mesh call made, in full; tested against them on seeded runs, bit for
bit), whatever the order of the calls; ``mesh_checks`` counts the mesh calls actually made and
``approximation_error`` is measured on those that returned a distance. A tie between two ticks'
distances goes to the earlier tick.

The approximation error of the fast representation is measured on the way: ``mesh - capsule`` at every
checked (tick, pair), never negative up to coal's tolerance.

Distances are signed [m]; coal reports 0, not a depth, for intersecting meshes, so a penetration of a
mesh pair shows as ``<= 0``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.errors import InputError

__all__ = ["Clearances", "clearances"]

_MESH_TOLERANCE = 1e-6  # [m] coal's distance is exact to about this on these meshes
# [m] how far above the best mesh distance a hull distance must be to skip the mesh call: coal's GJK
# stops within its tolerance (1e-6, relative) of the hull distance, the mesh distance within
# _MESH_TOLERANCE of its own; 1e-5 m plus 1e-5 relative covers both with a factor of ten
_HULL_MARGIN = 1e-5
_GJK_TOLERANCE = 1e-9  # relative; coal's default 1e-6 left a cold triangle-box distance 9e-7 m long


@dataclass(frozen=True, eq=False)
class Clearances:
    """Clearances of a recorded run (see the module docstring).

    Attributes:
        pair_names: ``(body_A, body_B)`` per pair, ``P`` pairs.
        t: tick times [s], ``(N,)``.
        lower_bound: per tick, the smallest capsule distance over the pairs [m], ``(N,)``.
        pair_min: per pair, the smallest mesh distance found over the run [m], ``(P,)``.
        pair_time: its time [s], ``(P,)``.
        pair_lower: per pair, a certified lower bound of the minimum [m] (``== pair_min`` when certified).
        certified: per pair, whether ``pair_min`` is the exact minimum over the ticks, ``(P,)`` bool.
        safety_distance: ``d_s`` [m] of the verdict.
        approximation_error: largest ``mesh - capsule`` distance over the checked ticks [m].
        mesh_checks: number of mesh distance calls made (the hull bound skips the others).
        relaxed_ticks: ticks whose collision rows were relaxed by the QP's slack (0 if unknown).
        closest_points: the mesh witness points ``(2, 3)`` [m] of the closest pair at its closest
            approach (on body A, on body B), or None.
    """

    pair_names: tuple[tuple[str, str], ...]
    t: np.ndarray
    lower_bound: np.ndarray
    pair_min: np.ndarray
    pair_time: np.ndarray
    pair_lower: np.ndarray
    certified: np.ndarray
    safety_distance: float
    approximation_error: float
    mesh_checks: int
    relaxed_ticks: int = 0
    closest_points: Any = None

    @property
    def min_clearance(self) -> float:
        """The smallest mesh clearance over all pairs and the whole run [m] (inf without pairs)."""
        return float(self.pair_min.min()) if self.pair_min.size else float("inf")

    @property
    def closest(self) -> tuple[str, str, float] | None:
        """The pair and time [s] of the closest approach, or None without pairs."""
        if not self.pair_min.size:
            return None
        k = int(np.argmin(self.pair_min))
        return (*self.pair_names[k], float(self.pair_time[k]))

    @property
    def collision_free(self) -> bool:
        """No pair's mesh distance fell to zero or below, certified (lower bounds above zero)."""
        return bool(np.all(self.pair_lower > 0.0))

    def summary(self) -> dict[str, Any]:
        """The verdict's figures: ``min_clearance`` [m], ``collision_free``, ``closest_pair``,
        ``closest_time`` [s], ``pair_clearances`` (name -> min [m]), the approximation error and counts."""
        closest = self.closest
        return {
            "min_clearance": self.min_clearance,
            "collision_free": self.collision_free,
            "closest_pair": None if closest is None else f"{closest[0]}-{closest[1]}",
            "closest_time": None if closest is None else closest[2],
            "pair_clearances": {
                f"{a}-{b}": float(m) for (a, b), m in zip(self.pair_names, self.pair_min, strict=True)
            },
            "clearance_exact_pairs": int(np.count_nonzero(self.certified)),
            "safety_distance": self.safety_distance,
            "clearance_approximation_error": self.approximation_error,
            "clearance_mesh_checks": self.mesh_checks,
            "collision_rows_relaxed": self.relaxed_ticks,
        }

    def reasons(self) -> list[str]:
        """Failing reasons: each penetration and each safety-distance violation, naming pair and time."""
        out = []
        t0 = float(self.t[0]) if self.t.size else 0.0
        for k in np.argsort(self.pair_min):
            (a, b), m, tk = self.pair_names[k], float(self.pair_min[k]), float(self.pair_time[k])
            start = " (the start configuration)" if abs(tk - t0) < 1e-12 else ""
            if m <= 0.0:
                out.append(
                    f"collision: {a}-{b} in contact or penetrating (mesh distance {m:.3g} m) at "
                    f"t = {tk:.4g} s{start}"
                )
            elif m < self.safety_distance:
                out.append(
                    f"safety distance violated: {a}-{b} clearance {m:.3g} m < {self.safety_distance:.3g} "
                    f"m at t = {tk:.4g} s{start}"
                )
            elif not self.certified[k] and self.pair_lower[k] < self.safety_distance:
                out.append(
                    f"clearance of {a}-{b} not certified: between {self.pair_lower[k]:.3g} and {m:.3g} "
                    f"m: the mesh was checked on a stride of ticks"
                )
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-serializable form (``from_dict`` reads it back)."""
        return {
            "pair_names": [list(p) for p in self.pair_names],
            "t": self.t.tolist(),
            "lower_bound": self.lower_bound.tolist(),
            "pair_min": self.pair_min.tolist(),
            "pair_time": self.pair_time.tolist(),
            "pair_lower": self.pair_lower.tolist(),
            "certified": [bool(c) for c in self.certified],
            "safety_distance": self.safety_distance,
            "approximation_error": self.approximation_error,
            "mesh_checks": self.mesh_checks,
            "relaxed_ticks": self.relaxed_ticks,
            "closest_points": None
            if self.closest_points is None
            else np.asarray(self.closest_points).tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Clearances:
        """Inverse of :meth:`to_dict`."""
        arr = {
            k: np.asarray(data[k], dtype=float)
            for k in ("t", "lower_bound", "pair_min", "pair_time", "pair_lower")
        }
        return cls(
            pair_names=tuple((str(p[0]), str(p[1])) for p in data["pair_names"]),
            certified=np.asarray(data["certified"], dtype=bool),
            safety_distance=float(data["safety_distance"]),
            approximation_error=float(data["approximation_error"]),
            mesh_checks=int(data["mesh_checks"]),
            relaxed_ticks=int(data.get("relaxed_ticks", 0)),
            closest_points=None if data.get("closest_points") is None else np.asarray(data["closest_points"]),
            **arr,
        )


def coal_geometry(obstacle: Any) -> Any:
    """The coal shape of an :class:`~planner.collision.geometry.Obstacle` (in its own frame)."""
    import coal

    s = obstacle.size
    if obstacle.shape == "box":
        return coal.Box(*s)
    if obstacle.shape == "sphere":
        return coal.Sphere(s[0])
    if obstacle.shape == "capsule":
        return coal.Capsule(s[0], s[1])
    if obstacle.shape == "cylinder":
        return coal.Cylinder(s[0], s[1])
    if obstacle.shape == "plane":
        return coal.Halfspace(np.array(s[:3]), s[3])
    try:
        return coal.MeshLoader().load(obstacle.mesh, np.asarray(obstacle.scale, dtype=float))
    except Exception as exc:  # coal raises a plain RuntimeError for a missing or unreadable file
        raise InputError(
            f"obstacle '{obstacle.name}': cannot read mesh {obstacle.mesh!r}: {exc}",
            item=f"obstacle '{obstacle.name}'",
        ) from None


def mesh_scene(robot: Any, limit: Any) -> tuple[Any, list[int]]:
    """A copy of the robot's collision model with the obstacles added and one collision pair per pair of
    ``limit`` (a :class:`~planner.collision.limit.CollisionLimit`); returns it and the pair indices."""
    import pinocchio as pin

    gm = robot.collision_model.copy()
    gm.removeAllCollisionPairs()
    ids = []
    for o in limit.obstacles:
        placement = pin.SE3(np.asarray(o.rotation), np.asarray(o.position))
        ids.append(
            gm.addGeometryObject(pin.GeometryObject(f"obstacle:{o.name}", 0, 0, placement, coal_geometry(o)))
        )
    index = []
    for i, j in limit.body_pairs:
        b = int(j) if j >= 0 else ids[-1 - int(j)]
        gm.addCollisionPair(pin.CollisionPair(int(i), b))
        index.append(gm.findCollisionPair(pin.CollisionPair(int(i), b)))
    return gm, index


def hull_scene(gm: Any) -> Any:
    """A copy of the geometry model ``gm`` with every mesh (BVH) replaced by its convex hull (coal's
    qhull), the other shapes and the collision pairs kept: its distances are lower bounds of ``gm``'s."""
    import coal

    hulls = gm.copy()
    for obj in hulls.geometryObjects:
        if isinstance(obj.geometry, coal.BVHModelBase):
            mesh = obj.geometry.clone()
            mesh.buildConvexHull(True, "Qt")
            obj.geometry = mesh.convex
    return hulls


def _above(bound: float, best: float, margin: float) -> bool:
    """Whether a lower bound (a capsule or hull distance [m]) proves the mesh distance above ``best``:
    only a positive one does. Containers that intersect prove nothing: coal's signed distance of
    intersecting meshes (a triangle's depth) is not ordered by containment (measured: a capsule
    depth 0.34 mm shallower than the mesh's)."""
    return bound > 0.0 and bound > best + margin


def _mesh_distance(gm: Any, gd: Any, pair: int, below: float = np.inf) -> float | None:
    """:func:`_mesh_call`'s distance [m], or None."""
    result = _mesh_call(gm, gd, pair, below)
    return None if result is None else float(result.min_distance)


def _mesh_call(gm: Any, gd: Any, pair: int, below: float = np.inf) -> Any:
    """coal's signed distance of collision pair ``pair`` of ``gm`` at the placements of ``gd`` [m], cold:
    a fresh ``coal.DistanceRequest`` (GJK to 1e-9 relative: from coal's default guess its default 1e-6
    left a triangle-box distance 9e-7 m long) and result, so that no call depends on the ones before
    (``pinocchio.computeDistance`` warm-starts GJK from the call before: up to 3e-10 m with the order of
    the calls, measured). The cold calls agree with pinocchio's to about 1e-9 m (measured; tested to 1e-8).

    With a positive ``below``, between two meshes, only a distance below it is asked for: the call
    starts with it as the best distance found, so coal's traversal prunes every pair of bounding volumes
    at least that far apart (2.3x faster on the UR5's links near their closest approach, measured), and
    the call returns None when no triangle pair is closer (else coal's ``DistanceResult``). A distance
    below it is the same bits as the full call's: the closest triangle pair's bounding volumes are
    nearer than it, so the pair is visited either way, its distance does not depend on the other pairs
    (triangle against triangle, no GJK), and a pair the full call pruned is farther than the full call's
    result. Not for a mesh against a shape (its GJK calls start from the one before, so the traversal's
    order moves their last bits), nor for ``below <= 0`` (coal's signed depths of intersecting meshes
    are not ordered by their bounding volumes)."""
    import coal

    cp = gm.collisionPairs[pair]
    a, b = gm.geometryObjects[cp.first], gm.geometryObjects[cp.second]
    ma, mb = gd.oMg[cp.first], gd.oMg[cp.second]
    result = coal.DistanceResult()
    bound = below > 0.0 and np.isfinite(below) and isinstance(a.geometry, coal.BVHModelBase) \
        and isinstance(b.geometry, coal.BVHModelBase)
    if bound:
        result.min_distance = float(np.nextafter(below, np.inf))  # a tie with ``below`` is found too
    request = coal.DistanceRequest()
    request.gjk_tolerance = _GJK_TOLERANCE
    coal.distance(a.geometry, coal.Transform3s(ma.rotation, ma.translation), b.geometry,
                  coal.Transform3s(mb.rotation, mb.translation), request, result)  # fmt: skip
    return None if bound and result.min_distance > below else result


def clearances(
    robot: Any,
    limit: Any,
    t: Any,
    q: Any,
    *,
    first_checks: int = 20,
    samples: int = 200,
    relaxed_ticks: int = 0,
    hulls: bool = True,
) -> Clearances:
    """Clearances of the run ``q (N, nq)`` at times ``t (N,)`` for the body pairs of ``limit``.

    Args:
        robot: the :class:`robots.Robot` that ran.
        limit: the :class:`~planner.collision.limit.CollisionLimit` (its pairs, obstacles, ``d_s``).
        t, q: the recorded times [s] and true configurations [rad].
        first_checks: mesh checks per pair at the ticks of smallest capsule bound (see the module docstring).
        samples: about this many more per pair on a regular stride of ticks (skipping ticks whose bound is
            above the smallest mesh distance found), then every tick within one stride of the best.
        relaxed_ticks: recorded by the loop, stored for the summary.
        hulls: skip the mesh calls that the convex hulls' distances prove cannot change the result, and
            ask a call between two meshes only for a distance below the pair's best (the same figures,
            see the module docstring; ``False`` makes every mesh call of the passes, in full).
    """
    import pinocchio as pin

    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    N, P = len(t), len(limit)
    caps = limit.run_distances(q)
    lower = caps.min(axis=1) if P else np.full(N, np.inf)
    gm, index = mesh_scene(robot, limit)
    data = robot.model.createData()
    hm = hull_scene(gm) if hulls else None
    hd = pin.GeometryData(hm) if hulls else None
    gd = pin.GeometryData(gm)  # the placements only (the distances: _mesh_distance)
    pair_min, pair_time = np.full(P, np.inf), np.zeros(P)
    pair_lower, certified = np.full(P, np.inf), np.zeros(P, dtype=bool)
    err, checks = 0.0, 0
    stride = max(1, N // max(samples, 1))
    for p in range(P):
        done = np.zeros(N, dtype=bool)

        def check(ticks: Any, p: int = p, done: np.ndarray = done) -> None:
            """The mesh distance at the ``ticks`` that can still be below the pair's minimum, with the
            hulls in the order of their hull distance: the smallest first, so that the minimum is
            met early and the hull bound skips the rest (their order does not change any figure)."""
            nonlocal err, checks
            order = []
            for k in dict.fromkeys(int(k) for k in ticks):
                if done[k] or _above(caps[k, p], pair_min[p], _MESH_TOLERANCE):
                    continue
                done[k] = True
                hull = -np.inf
                if hulls:
                    pin.updateGeometryPlacements(robot.model, data, hm, hd, q[k])
                    hull = float(pin.computeDistance(hm, hd, index[p]).min_distance)
                order.append((hull, k))
            if hulls:
                order.sort()
            for hull, k in order:
                if _above(caps[k, p], pair_min[p], _MESH_TOLERANCE):
                    continue  # the capsule bound, against the minimum met since
                if _above(hull, pair_min[p], _HULL_MARGIN * (1.0 + abs(hull))):
                    break  # the mesh distance is above pair_min here and at every later tick of the order
                pin.updateGeometryPlacements(robot.model, data, gm, gd, q[k])
                checks += 1
                if hulls:  # only below the best: none of the calls a bound at pair_min prunes
                    dist = _mesh_distance(gm, gd, index[p], below=pair_min[p])
                    if dist is None:
                        continue  # at or above pair_min: the result cannot change here
                else:
                    dist = _mesh_distance(gm, gd, index[p])
                err = max(err, dist - caps[k, p])
                if dist < pair_min[p] or (dist == pair_min[p] and t[k] < pair_time[p]):  # ties: the first
                    pair_min[p], pair_time[p] = dist, t[k]

        check(np.argsort(caps[:, p], kind="stable")[:first_checks])
        check(range(0, N, stride))
        best = int(np.argmin(np.abs(t - pair_time[p])))
        check(range(max(0, best - stride), min(N, best + stride + 1)))
        rest = caps[~done, p]
        below = rest[rest <= pair_min[p] + _MESH_TOLERANCE]
        certified[p] = below.size == 0  # no unchecked tick can be closer: the exact minimum
        pair_lower[p] = pair_min[p] if certified[p] else float(below.min())
    closest = None
    if P:
        p = int(np.argmin(pair_min))
        pin.updateGeometryPlacements(robot.model, data, gm, gd, q[int(np.argmin(np.abs(t - pair_time[p])))])
        res = _mesh_call(gm, gd, index[p])  # pair_min's call, in full (the same bits): its witness points
        closest = np.array([res.getNearestPoint1(), res.getNearestPoint2()], dtype=float)
    return Clearances(
        tuple(limit.pair_names),
        t,
        lower,
        pair_min,
        pair_time,
        pair_lower,
        certified,
        float(limit.settings.safety_distance),
        float(err),
        checks,
        int(relaxed_ticks),
        closest,
    )
