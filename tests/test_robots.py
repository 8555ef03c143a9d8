"""The robot registry: models from example-robot-data, tool frames, home postures, limits, bad input."""

from __future__ import annotations

import os
import re

import numpy as np
import pinocchio as pin
import pytest

import robots
from planner.errors import InputError, LimitError


@pytest.fixture(scope="module")
def arms():
    return {name: robots.load(name) for name in robots.available()}


def test_registry_lists_the_arms():
    assert {"ur3", "ur5", "ur10", "panda", "xarm7", "z1", "talos_arm"} <= set(robots.available())
    assert robots.available() == sorted(robots.available())


@pytest.mark.parametrize(
    "name, nv, frame", [("ur5", 6, "tool0"), ("ur10", 6, "tool0"), ("panda", 7, "panda_hand_tcp")]
)
def test_model_frame_and_sizes(arms, name, nv, frame):
    r = arms[name]
    assert r.name == name
    assert r.nq == r.nv == nv == len(r.joint_names)
    assert r.tool_frame == frame
    assert r.model.frames[r.tool_frame_id].name == frame
    assert frame in r.frame_names
    assert os.path.isfile(r.source) and r.source.endswith(".urdf")
    assert r.visual_model.ngeoms > 0 and r.collision_model.ngeoms > 0


@pytest.mark.parametrize("name", robots.available())
def test_limits_come_from_the_urdf_and_are_sane(arms, name):
    r = arms[name]
    np.testing.assert_array_equal(r.position_lower, r.model.lowerPositionLimit)
    np.testing.assert_array_equal(r.position_upper, r.model.upperPositionLimit)
    np.testing.assert_array_equal(r.velocity_limit, r.model.velocityLimit)
    assert np.all(r.position_lower < r.position_upper)
    for limit in (r.velocity_limit, r.acceleration_limit):
        assert limit.shape == (r.nv,)
        assert np.all(np.isfinite(limit)) and np.all(limit > 0)
    assert len(r.acceleration_limit_source) > 20  # the source is stated in words


@pytest.mark.parametrize("name", robots.available())
def test_home_posture_is_inside_the_limits_and_not_singular(arms, name):
    r = arms[name]
    assert np.all(r.q_home > r.position_lower) and np.all(r.q_home < r.position_upper)
    data = r.model.createData()
    J = pin.computeFrameJacobian(r.model, data, r.q_home, r.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
    sigma = np.linalg.svd(J, compute_uv=False)
    assert sigma.min() > 0.1, f"{name} home posture is close to singular: sigma_min = {sigma.min():.3g}"


def test_arrays_are_read_only(ur5):
    with pytest.raises(ValueError, match="read-only"):
        ur5.q_home[0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        ur5.velocity_limit[:] = 0.0


def test_unknown_robot_lists_the_known_ones():
    known = ", ".join(robots.available())
    match = rf"unknown robot 'kuka'; known robots: {known} \(or give a URDF"
    with pytest.raises(InputError, match=match) as info:
        robots.load("kuka")
    assert info.value.item == "robot"


@pytest.mark.parametrize("name", sorted(robots.UNSUPPORTED))
def test_an_unsupported_arm_says_why_not_unknown(name):
    # these are example-robot-data arms: "unknown robot 'kinova'" read as a typo and hid the reason
    match = rf"robot '{name}' is not supported: {re.escape(robots.UNSUPPORTED[name])}; supported robots: "
    with pytest.raises(InputError, match=match) as info:
        robots.load(name)
    assert info.value.item == "robot"


def test_name_is_case_insensitive():
    assert robots.load("UR5").name == "ur5"


def test_unknown_tool_frame_lists_the_frames():
    with pytest.raises(InputError, match=r"no frame 'flange9'; its frames are: .*tool0"):
        robots.load("ur5", tool_frame="flange9")


def test_tool_frame_override():
    r = robots.load("ur5", tool_frame="wrist_3_link")
    assert r.tool_frame == "wrist_3_link" and r.spec.tool_frame == "wrist_3_link"


@pytest.mark.parametrize("value, expected", [(3.0, np.full(6, 3.0)), ([1, 2, 3, 4, 5, 6], np.arange(1.0, 7))])
def test_acceleration_limit_override(value, expected):
    r = robots.load("ur5", acceleration_limit=value)
    np.testing.assert_array_equal(r.acceleration_limit, expected)
    assert "caller" in r.acceleration_limit_source


@pytest.mark.parametrize(
    "value, error, match",
    [
        ([1.0, 2.0], InputError, r"scalar or have 6 values for robot 'ur5', got shape \(2,\)"),
        ([1, 1, 1, -1, 1, 1], LimitError, r"joint 'wrist_1_joint' must be finite and positive, got -1"),
        (np.nan, LimitError, r"joint 'shoulder_pan_joint' must be finite and positive, got nan"),
    ],
)
def test_bad_acceleration_limit(value, error, match):
    with pytest.raises(error, match=match):
        robots.load("ur5", acceleration_limit=value)


def test_check_configuration_accepts_home(ur5):
    np.testing.assert_array_equal(ur5.check_configuration(ur5.q_home), ur5.q_home)


def test_check_configuration_wrong_size(ur5):
    with pytest.raises(InputError, match=r"q must have shape \(6,\) for robot 'ur5', got \(5,\)"):
        ur5.check_configuration(np.zeros(5))


def test_check_configuration_nan_names_the_joint(ur5):
    q = np.array(ur5.q_home)
    q[2] = np.nan
    with pytest.raises(InputError, match=r"q\[2\] \(joint 'elbow_joint'\) is nan, expected a finite number"):
        ur5.check_configuration(q)


def test_check_configuration_outside_limits_names_joint_and_bounds(ur5):
    q = np.array(ur5.q_home)
    q[2] = 3.5
    with pytest.raises(LimitError, match=r"joint 'elbow_joint'\) = 3.5 rad is outside its limits "
                       r"\[-3.14159, 3.14159\] rad") as info:  # fmt: skip
        ur5.check_configuration(q)
    assert info.value.lower == pytest.approx(-np.pi) and info.value.upper == pytest.approx(np.pi)
    assert info.value.value == 3.5


@pytest.mark.parametrize("q", ["abc", {"a": 1}, [0.0, "x", 0.0, 0.0, 0.0, 0.0]])
def test_check_configuration_not_numbers(ur5, q):
    with pytest.raises(InputError, match=r"q0 must be 6 joint positions \[rad\] for robot 'ur5', got "):
        ur5.check_configuration(q, name="q0")
