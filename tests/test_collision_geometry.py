"""Collision geometry: obstacles refuse bad input naming the obstacle, capsules contain their meshes,
the compiled capsule kinematics match Pinocchio, and the self-collision pairs follow the stated rule."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import robots
from planner.collision.distance import CapsuleKinematics, capsule_world, segment_distance
from planner.collision.geometry import Obstacle, fit_capsule, link_capsules
from planner.collision.pairs import self_collision_pairs
from planner.errors import InputError


@pytest.fixture(scope="module")
def ur5_caps(ur5):
    return link_capsules(ur5)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"shape": "box", "size": (1, -1, 1)}, r"obstacle 'o': sizes must be > 0"),
        ({"shape": "box", "size": (1, np.nan, 1)}, r"obstacle 'o': sizes must be finite"),
        ({"shape": "sphere", "size": (0.0,)}, r"obstacle 'o': sizes must be > 0"),
        ({"shape": "cone", "size": (1,)}, r"obstacle 'o': unknown shape 'cone'; known: box"),
        ({"shape": "box", "size": (1, 1)}, r"a box takes 3 size values, got 2"),
        ({"shape": "box", "size": (1, 1, 1), "rotation": np.diag([1, 1, 2])}, r"not a rigid transform"),
        ({"shape": "box", "size": (1, 1, 1), "rotation": np.diag([1, 1, -1])}, r"not a rigid transform"),
        ({"shape": "box", "size": (1, 1, 1), "position": [0, np.inf, 0]}, r"position must be 3 finite"),
        ({"shape": "plane", "size": (0, 0, 0, 1)}, r"normal must be non-zero"),
        ({"shape": "plane", "size": (0, 0, 1, 0), "position": [1, 0, 0]}, r"a plane takes no pose"),
        ({"shape": "mesh"}, r"needs the mesh file path"),
    ],
)
def test_obstacle_refuses_bad_input_naming_it(kwargs, match):
    with pytest.raises(InputError, match=match):
        Obstacle("o", **kwargs)


def test_plane_is_normalized():
    o = Obstacle.plane("floor", [0, 0, 2], 1.0)
    assert o.size == pytest.approx((0, 0, 1, 0.5))


@settings(max_examples=30, derandomize=True, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_fit_capsule_contains_every_point(seed):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(200, 3)) * rng.uniform(0.01, 0.5, size=3) + rng.normal(size=3)
    a, b, r = fit_capsule(pts)
    d = np.array([segment_distance(p, p, a, b)[0] for p in pts])
    assert np.all(d <= r)


def test_link_capsules_contain_the_meshes(ur5, ur5_caps):
    """Every mesh vertex is inside a capsule of its own body: the capsule distance is a lower bound."""
    for gi, g in enumerate(ur5.collision_model.geometryObjects):
        if not hasattr(g.geometry, "vertices"):
            continue
        v = np.asarray(g.geometry.vertices()) @ np.asarray(g.placement.rotation).T + g.placement.translation
        caps = [c for c in ur5_caps if c.geometry == gi]
        inside = np.zeros(len(v), bool)
        for c in caps:
            inside |= np.array(
                [segment_distance(p, p, np.array(c.a), np.array(c.b))[0] <= c.radius for p in v]
            )
        assert inside.all(), g.name


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_compiled_capsule_kinematics_match_pinocchio(name, rng):
    robot = robots.load(name)
    caps = link_capsules(robot)
    kin = CapsuleKinematics(robot.model, caps)
    assert kin.compiled
    for _ in range(5):
        q = rng.uniform(robot.position_lower, robot.position_upper)
        A, B = kin.ends(q)
        A2, B2 = capsule_world(robot, caps, q)
        np.testing.assert_allclose(A, A2, atol=1e-12)
        np.testing.assert_allclose(B, B2, atol=1e-12)


def test_ur5_pairs_follow_the_srdf(ur5, ur5_caps):
    ps = self_collision_pairs(ur5, ur5_caps)
    assert ps.source.endswith("ur5.srdf")
    names = {frozenset(n) for n in ps.names}
    # pinocchio's own SRDF reading gives 17 pairs; the 1 cm ee_link box on wrist_3 inherits its 3
    # disabled pairs with wrist 1, wrist 2 and the forearm
    assert len(ps) == 14
    assert frozenset(("upper_arm_link_0", "wrist_1_link_0")) in names
    assert frozenset(("forearm_link_0", "wrist_1_link_0")) not in names  # disabled in the SRDF
    assert frozenset(("base_link_0", "shoulder_link_0")) not in names  # adjacent
    assert frozenset(("wrist_2_link_0", "ee_link_0")) not in names  # inherited from wrist_3_link
    gm = ur5.collision_model.copy()
    gm.addAllCollisionPairs()
    pin.removeCollisionPairs(ur5.model, gm, ps.source)
    pinocchio_pairs = {
        frozenset((gm.geometryObjects[p.first].name, gm.geometryObjects[p.second].name))
        for p in gm.collisionPairs
    }
    assert names <= pinocchio_pairs
    assert pinocchio_pairs - names == {
        frozenset((x, "ee_link_0")) for x in ("forearm_link_0", "wrist_1_link_0", "wrist_2_link_0")
    }


def test_robot_without_srdf_states_its_rule():
    ur10 = robots.load("ur10")
    ps = self_collision_pairs(ur10, link_capsules(ur10))
    assert ps.source.startswith("no SRDF")
    assert len(ps) > 0
    assert len(ps.notes) == 6 and all("apart at the home posture (< 0.1 m, no SRDF)" in n for n in ps.notes)
    assert any("base_link_0-upper_arm_link_0" in n for n in ps.notes)


def test_disabled_pairs_naming_unknown_links_are_refused(ur5, ur5_caps):
    with pytest.raises(InputError, match=r"unknown link 'elbow'; links: base_link, ee_link, forearm_link"):
        self_collision_pairs(ur5, ur5_caps, disabled=[("elbow", "base_link")])


def test_the_package_names_load_at_first_use_and_all_are_listed():
    import importlib

    import planner.collision as C

    assert sorted(C.__all__) == sorted(C._LAZY)
    for name in C.__all__:
        module = importlib.import_module(f"planner.collision.{C._LAZY[name]}")
        assert getattr(C, name) is getattr(module, name)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        C.nope  # noqa: B018


@pytest.mark.parametrize(
    ("make", "what"),
    [
        (lambda: Obstacle.box("b", ["a", 1, 1], [0, 0, 0]), "size"),
        (lambda: Obstacle("b", "box", ("x", 1, 1)), "size"),
        (lambda: Obstacle.box("b", [10**400, 1, 1], [0, 0, 0]), "size"),
        (lambda: Obstacle.box("b", [[1], [1, 2]], [0, 0, 0]), "size"),
        (lambda: Obstacle.box("b", [1, 1, 1], ["q", 0, 0]), "position"),
        (lambda: Obstacle.box("b", [1, 1, 1], [0, 0, 10**400]), "position"),
        (lambda: Obstacle.box("b", [1, 1, 1], [0, 0, 0], rotation=[["r"] * 3] * 3), "rotation"),
        (lambda: Obstacle.plane("b", ["n", 0, 1], 0.0), "normal"),
        (lambda: Obstacle.plane("b", [0, 0, 1], "z"), "size"),
        (lambda: Obstacle("b", "mesh", (), mesh="m.stl", scale=("s", 1, 1)), "scale"),
    ],
)
def test_numbers_that_are_not_numbers_name_the_obstacle_and_field(make, what):
    """Text, an int beyond float range or a ragged list: an InputError naming the obstacle and the
    field, never numpy's ValueError or OverflowError."""
    with pytest.raises(InputError, match=rf"obstacle 'b': {what} must be numbers, got "):
        make()
