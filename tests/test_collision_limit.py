"""The collision limit: compiled distances against coal's on the same primitives, the rows against
finite differences of the distance, and a 1 kHz closed loop of our own that never lets a pair fall
below the safety distance by more than the stated tolerance."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.collision.distance import obstacle_arrays, pair_distances
from planner.collision.geometry import Obstacle
from planner.collision.limit import CollisionLimit, CollisionSettings, solve_with_rows
from planner.errors import InputError

OBSTACLES = [
    Obstacle.box("box", [0.3, 0.2, 0.1], [0.4, 0.1, 0.2], pin.exp3(np.array([0.2, -0.3, 0.5]))),
    Obstacle("ball", "sphere", (0.07,), None, [0.3, 0.3, 0.5]),
    Obstacle("post", "cylinder", (0.05, 0.4), pin.exp3(np.array([0.4, 0.1, 0.0])), [0.3, -0.3, 0.2]),
    Obstacle("bar", "capsule", (0.04, 0.3), pin.exp3(np.array([0.3, 0.2, 0.1])), [-0.3, -0.3, 0.4]),
    Obstacle.plane("wall", [1, 0.2, 0], 0.8),
]


def _coal(o):
    s = o.size
    shape = {
        "box": lambda: coal.Box(*s),
        "sphere": lambda: coal.Sphere(s[0]),
        "cylinder": lambda: coal.Cylinder(s[0], s[1]),
        "capsule": lambda: coal.Capsule(s[0], s[1]),
        "plane": lambda: coal.Halfspace(np.array(s[:3]), s[3]),
    }[o.shape]()
    return shape, coal.Transform3s(np.asarray(o.rotation), np.asarray(o.position))


def _capsule_transform(a, b):
    z = (b - a) / np.linalg.norm(b - a)
    x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    return coal.Transform3s(R, (a + b) / 2)


@settings(max_examples=60, derandomize=True, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(0, len(OBSTACLES) - 1))
def test_capsule_obstacle_distance_matches_coal(seed, which):
    """Separated pairs: our signed distance and witness points against coal's GJK on the same shapes."""
    rng = np.random.default_rng(seed)
    o = OBSTACLES[which]
    a = rng.uniform(-0.6, 0.9, 3)
    b = a + rng.normal(size=3) * 0.2
    r = rng.uniform(0.01, 0.08)
    d, pa, pb, n = pair_distances(a[None], b[None], np.array([r]), np.array([[0, -1]]), obstacle_arrays([o]))
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    req.gjk_tolerance = 1e-10  # GJK on curved shapes stops within its tolerance above the distance
    req.gjk_max_iterations = 1000
    shape, T = _coal(o)
    truth = coal.distance(
        coal.Capsule(r, float(np.linalg.norm(b - a))), _capsule_transform(a, b), shape, T, req, res
    )
    if truth <= 1e-4:
        return  # penetration depths: coal's EPA and our sdf need not agree in sign conventions; see below
    assert d[0] == pytest.approx(truth, abs=1e-6)
    assert np.linalg.norm(pb[0] - pa[0]) == pytest.approx(d[0], abs=1e-6)
    np.testing.assert_allclose(n[0], (pb[0] - pa[0]) / np.linalg.norm(pb[0] - pa[0]), atol=1e-6)


def test_capsule_inside_a_box_has_negative_distance():
    box = Obstacle.box("b", [1, 1, 0.2], [0, 0, 0])
    d, _, _, n = pair_distances(
        np.array([[-0.1, 0, 0.05]]),
        np.array([[0.1, 0, 0.05]]),
        np.array([0.02]),
        np.array([[0, -1]]),
        obstacle_arrays([box]),
    )
    assert d[0] == pytest.approx(-0.05 - 0.02)
    np.testing.assert_allclose(n[0], [0, 0, -1], atol=1e-12)  # out of A: moving the box down separates


@pytest.fixture(scope="module")
def limit(ur5):
    return CollisionLimit(ur5, OBSTACLES, self_collision=True, influence_distance=10.0)


@settings(max_examples=25, derandomize=True, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_rows_are_the_distance_rate(limit, ur5, seed):
    """-G v equals the central finite difference of every separated pair's distance along v."""
    rng = np.random.default_rng(seed)
    model, data = ur5.model, ur5.model.createData()
    q = rng.uniform(-2.5, 2.5, 6)
    v = rng.normal(size=6)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    G, h = limit.constraint(model, data, q, v, 1e-3)
    assert G.shape == (len(limit.pairs), 6)
    d0 = limit.distances(q)[0].copy()
    eps = 1e-6
    dp = limit.distances(pin.integrate(model, q, v * eps))[0].copy()
    dm = limit.distances(pin.integrate(model, q, -v * eps))[0].copy()
    fd = (dp - dm) / (2 * eps)
    ok = d0 > 1e-3  # inside an obstacle the sdf is not smooth (a box's interior is a max of faces)
    np.testing.assert_allclose((-G @ v)[ok], fd[ok], atol=2e-6 * max(1.0, np.abs(fd).max()))
    s = limit.settings
    np.testing.assert_allclose(
        h, s.approach_speed * (d0 - s.safety_distance) / (s.influence_distance - s.safety_distance)
    )


def test_no_rows_when_every_pair_is_far(ur5):
    lim = CollisionLimit(ur5, [Obstacle("far", "sphere", (0.1,), None, [5.0, 5.0, 5.0])])
    data = ur5.model.createData()
    pin.computeJointJacobians(ur5.model, data, ur5.q_home)
    assert lim.constraint(ur5.model, data, ur5.q_home, np.zeros(6), 1e-3) is None


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"safety_distance": -0.1}, r"safety_distance must be a finite number >= 0"),
        ({"influence_distance": 0.001}, r"influence_distance \(0.001 m\) must exceed safety_distance"),
        ({"approach_speed": 0.0}, r"approach_speed must be > 0"),
        ({"approach_speed": float("nan")}, r"approach_speed must be a finite number"),
        ({"safety_distance": 10**400}, r"safety_distance must be a finite number >= 0"),  # beyond a float
        ({"approach_speed": "0.3"}, r"approach_speed must be a finite number >= 0, got '0.3'"),
    ],
)
def test_settings_refuse_bad_values(kw, match):
    with pytest.raises(InputError, match=match):
        CollisionSettings(**kw)


def test_limit_refuses_bad_obstacles(ur5):
    ball = Obstacle("ball", "sphere", (0.1,), None, [1, 0, 0])
    with pytest.raises(InputError, match=r"obstacle names must be unique; repeated: ball"):
        CollisionLimit(ur5, [ball, ball])
    with pytest.raises(InputError, match=r"obstacles\[0\] must be an Obstacle, got dict"):
        CollisionLimit(ur5, [{"name": "x"}])
    # a scene path (or one obstacle) was read character by character: "obstacles[0] ... got str"
    match = r"list of Obstacle \(planner.load_obstacles\(path\) reads a scene file\), got str 'table.yaml'"
    with pytest.raises(InputError, match=match):
        CollisionLimit(ur5, "table.yaml")
    with pytest.raises(InputError, match=r"obstacles must be a list of Obstacle .*, got Obstacle"):
        CollisionLimit(ur5, ball)
    bad = Obstacle("ball", "sphere", (0.1,), None, [1, 0, 0], ignore=("elbow",))
    with pytest.raises(InputError, match=r"obstacle 'ball': ignore names unknown link 'elbow'"):
        CollisionLimit(ur5, [bad])


@pytest.mark.parametrize("seed", range(4))
def test_damper_keeps_the_safety_distance_at_1khz(ur5, seed):
    """A closed loop of our own: ``min |v - v_des|^2`` s.t. the velocity box and the rows, with a desired
    joint velocity that drives the wrist straight down into a table in front of the robot (top at a
    seeded height). The capsule distance never falls below ``d_s - 1e-4 m`` (the stated discrete-time
    tolerance), and the arm stops rather than enters."""
    rng = np.random.default_rng(seed)
    table = Obstacle.box("table", [1.0, 2.0, 0.1], [0.8, 0.0, rng.uniform(0.0, 0.15) - 0.05])
    lim = CollisionLimit(ur5, [table], self_collision=True)
    model, data = ur5.model, ur5.model.createData()
    q = ur5.q_home.copy()
    v_des = np.array([0.0, 1.0, 0.5, 0.0, 0.0, 0.0]) * rng.uniform(0.3, 1.0)  # shoulder lift down
    vmax = np.asarray(ur5.velocity_limit)
    dt, d_s = 1e-3, lim.settings.safety_distance
    lowest = np.inf
    for _ in range(3000):
        pin.computeJointJacobians(model, data, q)
        rows = lim.constraint(model, data, q, v_des, dt)
        if rows is None:
            v = v_des
        else:
            v, _ = solve_with_rows(np.eye(6), -v_des, -vmax, vmax, *rows)
            assert v is not None
        q = pin.integrate(model, q, v * dt)
        lowest = min(lowest, float(lim.body_distances(q).min()))
    assert lowest >= d_s - 1e-4
    assert lowest <= lim.settings.influence_distance  # the table was reached: the test could fail


def test_relaxed_rows_when_infeasible():
    """Rows no velocity in the box can meet: the slack answers instead of a failed solve."""
    v, relaxed = solve_with_rows(
        np.eye(2), np.zeros(2), -np.ones(2), np.ones(2), np.array([[1.0, 0.0]]), np.array([-5.0])
    )
    assert relaxed and v is not None
    assert v[0] == pytest.approx(-1.0, abs=1e-6)  # pushes as hard as the box allows


@pytest.mark.parametrize("compiled", [True, False])
def test_a_whole_run_s_capsule_distances_are_each_row_s(limit, ur5, compiled, monkeypatch):
    """``run_distances`` (one compiled call, or the loop for arms the compiled chain does not cover)
    gives, bit for bit, ``body_distances`` of each row; a read-only run (as a result's arrays are) is
    taken too, and an empty run gives ``(0, P)``."""
    rng = np.random.default_rng(7)
    q = ur5.q_home + rng.normal(0.0, 1.0, (50, ur5.nq))
    q.setflags(write=False)
    if not compiled:
        monkeypatch.setattr(limit.kinematics, "compiled", False)
    out = limit.run_distances(q)
    assert out.shape == (50, len(limit))
    np.testing.assert_array_equal(out, np.array([limit.body_distances(qk) for qk in q]))
    assert limit.run_distances(np.zeros((0, ur5.nq))).shape == (0, len(limit))
