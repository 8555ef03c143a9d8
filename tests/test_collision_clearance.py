"""The verdict's mesh clearances with the convex-hull bound: exactly the figures of the same passes
without it (every mesh call made), with fewer mesh calls, on seeded random runs; and against brute force
(every tick, every pair, on coal's meshes)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from planner.collision.clearance import _mesh_distance, clearances, hull_scene, mesh_scene
from planner.collision.geometry import Obstacle
from planner.collision.limit import CollisionLimit

# a table top at z = 0 and a post beside the arm: the random runs pass close to both, some through them
TABLE = Obstacle.box("table", [1.6, 1.6, 0.05], [0.0, 0.0, -0.025])
POST = Obstacle.box("post", [0.1, 0.1, 1.0], [0.45, 0.2, 0.5])

# the figures a report shows (summary, reasons, the scene's witness points) and the arrays behind them
SAME = ("pair_min", "pair_time", "pair_lower", "certified", "lower_bound", "closest_points")


def random_run(ur5, seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A smooth random joint path of ``n`` ticks of 1 ms: three sinusoids per joint about home, amplitudes
    up to 0.8 rad, so that links swing close to each other and to the obstacles."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    amp = rng.uniform(0.0, 0.8, (3, 6))
    freq = rng.uniform(0.2, 2.0, (3, 6))
    phase = rng.uniform(0.0, 2 * np.pi, (3, 6))
    q = ur5.q_home + np.sum(amp * np.sin(2 * np.pi * freq * t[:, None, None] + phase), axis=1)
    return t, q


@pytest.fixture(scope="module")
def limit(ur5):
    return CollisionLimit(ur5, [TABLE, POST], self_collision=True)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_hull_bound_gives_the_same_figures_with_fewer_mesh_calls(ur5, limit, seed):
    t, q = random_run(ur5, seed, 1500)
    full = clearances(ur5, limit, t, q, samples=60, hulls=False)
    fast = clearances(ur5, limit, t, q, samples=60)
    for name in SAME:
        np.testing.assert_array_equal(getattr(fast, name), getattr(full, name), err_msg=name)
    assert fast.reasons() == full.reasons()
    assert fast.collision_free == full.collision_free
    assert fast.mesh_checks < full.mesh_checks
    assert 0.0 <= fast.approximation_error <= full.approximation_error


def test_the_runs_reach_contact_and_stay_clear(ur5, limit):
    """The seeded runs are neither all clear nor all in contact: pairs penetrate and pairs stay clear,
    so both kinds of minimum (a depth and a clearance) are compared above."""
    mins = np.concatenate([clearances(ur5, limit, *random_run(ur5, seed, 1500), samples=60).pair_min
                           for seed in range(4)])  # fmt: skip
    assert (mins <= 0.0).any() and (mins > 0.0).any()


def test_against_brute_force_on_every_tick(ur5, limit):
    """Every tick, every pair on the meshes: no pair's minimum is below the certified lower bound, the
    certified minima are the brute-force minima, and each pair's minimum is attained at its time."""
    t, q = random_run(ur5, 5, 240)
    c = clearances(ur5, limit, t, q, samples=40)
    gm, index = mesh_scene(ur5, limit)
    data = ur5.model.createData()
    mesh = np.empty((len(t), len(index)))
    warm = np.empty_like(mesh)
    gd = pin.GeometryData(gm)
    for k in range(len(t)):
        pin.updateGeometryPlacements(ur5.model, data, gm, gd, q[k])
        for j, i in enumerate(index):  # each call cold and in full, as clearances' reference calls
            mesh[k, j] = _mesh_distance(gm, gd, i)
            warm[k, j] = pin.computeDistance(gm, gd, i).min_distance  # pinocchio's, warm-started
    # the cold calls are coal's distances as pinocchio reports them, to GJK's tolerance
    np.testing.assert_allclose(mesh, warm, rtol=0, atol=1e-8)
    brute = mesh.min(axis=0)
    assert np.all(brute >= c.pair_lower - 1e-9)
    np.testing.assert_array_equal(c.pair_min[c.certified], brute[c.certified])
    rows = np.searchsorted(t, c.pair_time)
    np.testing.assert_array_equal(mesh[rows, np.arange(len(index))], c.pair_min)
    assert c.certified.any()


def test_hulls_are_lower_bounds_of_the_meshes(ur5, limit):
    """coal's hull distance never exceeds the mesh distance by more than the margin the bound allows."""
    from planner.collision.clearance import _HULL_MARGIN

    t, q = random_run(ur5, 7, 400)
    gm, index = mesh_scene(ur5, limit)
    hm = hull_scene(gm)
    gd, hd, data = pin.GeometryData(gm), pin.GeometryData(hm), ur5.model.createData()
    worst = -np.inf
    for k in range(0, len(t), 20):
        pin.updateGeometryPlacements(ur5.model, data, gm, gd, q[k])
        pin.updateGeometryPlacements(ur5.model, data, hm, hd, q[k])
        for i in index:
            hull = pin.computeDistance(hm, hd, i).min_distance
            worst = max(worst, hull - pin.computeDistance(gm, gd, i).min_distance)
    assert worst <= _HULL_MARGIN / 10


def test_a_call_below_the_best_is_the_full_call_or_none(ur5, limit):
    """_mesh_distance(below=d): between two meshes, the full call's bits when the distance is at most d
    (a tie included), None when it is above; a mesh against a box, and a bound at or below zero, always
    get the full call."""
    import coal

    t, q = random_run(ur5, 3, 300)
    gm, index = mesh_scene(ur5, limit)
    data, gd = ur5.model.createData(), pin.GeometryData(gm)
    both = lambda i: all(isinstance(gm.geometryObjects[o].geometry, coal.BVHModelBase)  # noqa: E731
                         for o in (gm.collisionPairs[i].first, gm.collisionPairs[i].second))  # fmt: skip
    meshes, shapes = 0, 0
    for k in range(0, len(t), 50):
        pin.updateGeometryPlacements(ur5.model, data, gm, gd, q[k])
        for i in index:
            full = _mesh_distance(gm, gd, i)
            if full <= 0.0:
                continue
            for below in (full * 1.001, full, np.nextafter(full, np.inf)):
                assert _mesh_distance(gm, gd, i, below=below) == full
            low = _mesh_distance(gm, gd, i, below=full * 0.999)
            assert _mesh_distance(gm, gd, i, below=0.0) == full
            if both(i):
                assert low is None
                meshes += 1
            else:
                assert low == full
                shapes += 1
    assert meshes > 0 and shapes > 0


@pytest.mark.parametrize("seed", [0, 1])
def test_a_mesh_obstacle_gets_the_same_figures(ur5, seed):
    """An obstacle read from a mesh file is a BVH like the links: its pairs with the links take the
    bounded calls too, with the full pass's figures bit for bit."""
    path = next(o.meshPath for o in ur5.collision_model.geometryObjects if o.meshPath.endswith(".stl"))
    rock = Obstacle("rock", "mesh", (), position=[0.35, 0.25, 0.35], mesh=path, scale=(1.5, 1.5, 1.5))
    limit = CollisionLimit(ur5, [TABLE, rock], self_collision=False)
    t, q = random_run(ur5, seed, 1500)
    full = clearances(ur5, limit, t, q, samples=60, hulls=False)
    fast = clearances(ur5, limit, t, q, samples=60)
    assert any("rock" in b for _, b in limit.pair_names)
    for name in SAME:
        np.testing.assert_array_equal(getattr(fast, name), getattr(full, name), err_msg=name)
    assert fast.mesh_checks < full.mesh_checks
    rocks = [k for k, (_, b) in enumerate(limit.pair_names) if "rock" in b]
    assert np.isfinite(fast.pair_min[rocks]).all() and (fast.pair_min[rocks] < 0.5).any()
