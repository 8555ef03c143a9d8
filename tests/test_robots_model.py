"""robots.load beyond the registry: a user's URDF (paths, SRDF, tool offset), computed homes, the
default acceleration limits, every registered arm on the demo path, and the arms that cannot load."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import planner
import robots
from planner.cli.demo import demo_waypoints_path
from planner.errors import InputError, SingularityError
from robots.home import sigma_min
from robots.model import parse_tool_offset


def _ur5_urdf() -> tuple[str, str]:
    from example_robot_data.robots_loader import getModelPath

    root = getModelPath("ur_description")
    return f"{root}/ur_description/urdf/ur5_robot.urdf", f"{root}/../.."


def test_user_urdf_loads_with_defaults_stated(arm_urdf):
    r = robots.load(arm_urdf)
    assert r.name == "testarm" and r.nv == 6 and r.tool_frame == "flange" == r.flange_frame
    np.testing.assert_allclose(r.acceleration_limit, r.velocity_limit / robots.DEFAULT_ACCELERATION_TIME)
    assert "velocity limit / 0.5 s" in r.acceleration_limit_source
    assert r.home_source.startswith("computed")
    assert np.all(r.q_home > r.position_lower) and np.all(r.q_home < r.position_upper)
    assert sigma_min(r.model, r.model.createData(), r.q_home, r.tool_frame_id) > 0.05
    np.testing.assert_array_equal(r.tool_offset, np.eye(4))


def test_computed_home_is_reproducible_and_beats_the_range_middle(arm_urdf):
    a, b = robots.load(arm_urdf), robots.load(arm_urdf)
    np.testing.assert_array_equal(a.q_home, b.q_home)
    mid = 0.5 * (a.position_lower + a.position_upper)
    data = a.model.createData()
    best = sigma_min(a.model, data, a.q_home, a.tool_frame_id)
    assert best >= sigma_min(a.model, data, mid, a.tool_frame_id)


@pytest.mark.parametrize("offset", [[0.01, -0.02, 0.15, 0.2, -0.1, 0.3], "se3", "matrix"])
def test_tool_offset_frame_is_flange_times_offset(arm_urdf, rng, offset):
    T = pin.SE3(pin.exp3(np.array([0.2, -0.1, 0.3])), np.array([0.01, -0.02, 0.15]))
    given = {"se3": T, "matrix": T.homogeneous}.get(offset, offset) if isinstance(offset, str) else offset
    r = robots.load(arm_urdf, tool_offset=given)
    assert r.tool_frame == "flange_tcp" and r.flange_frame == "flange"
    np.testing.assert_allclose(r.tool_offset, T.homogeneous, atol=1e-12)
    data = r.model.createData()
    for _ in range(5):  # independent truth: the flange pose from Pinocchio composed with the offset
        q = rng.uniform(r.position_lower, r.position_upper)
        pin.framesForwardKinematics(r.model, data, q)
        expected = data.oMf[r.model.getFrameId("flange")].homogeneous @ T.homogeneous
        np.testing.assert_allclose(data.oMf[r.tool_frame_id].homogeneous, expected, atol=1e-12)


@pytest.mark.parametrize(
    "offset, match",
    [
        ([0.0, 0.1], r"must be \(x, y, z, rx, ry, rz\) \[m, rad\] or a 4x4 matrix, got shape \(2,\)"),
        ([0, 0, np.nan, 0, 0, 0], r"tool_offset must be finite"),
        (2.0 * np.eye(4), r"tool_offset is not a rigid transform: max\|R\^T R - I\| = 3"),
        ("abc", r"tool_offset must be .*got shape \(\)|tool_offset must be an SE3"),
    ],
)
def test_bad_tool_offset(offset, match):
    with pytest.raises(InputError, match=match):
        parse_tool_offset(offset)


def test_srdf_home_is_used_and_a_singular_one_refused(arm_urdf, tmp_path):
    srdf = tmp_path / "testarm.srdf"
    values = [0.3, -0.8, 1.2, -0.9, 1.1, 0.4]
    joints = "".join(f'<joint name="j{i + 1}" value="{v}"/>' for i, v in enumerate(values))
    state = '<robot name="testarm"><group_state name="home" group="arm">{}</group_state></robot>'
    srdf.write_text(state.format(joints))
    r = robots.load(arm_urdf, srdf=srdf)
    np.testing.assert_allclose(r.q_home, values)
    assert r.home_source == "the SRDF's 'home' group state"
    srdf.write_text(state.format("".join(f'<joint name="j{i + 1}" value="0"/>' for i in range(6))))
    with pytest.raises(SingularityError, match=r"home posture of robot 'testarm' \(the SRDF's 'home' group "
                       r"state\) is singular"):  # fmt: skip
        robots.load(arm_urdf, srdf=srdf)


def test_given_home_and_acceleration_limit(arm_urdf):
    r = robots.load(arm_urdf, home=[0.3, -0.8, 1.2, -0.9, 1.1, 0.4], acceleration_limit=3.0)
    np.testing.assert_allclose(r.q_home, [0.3, -0.8, 1.2, -0.9, 1.1, 0.4])
    np.testing.assert_array_equal(r.acceleration_limit, np.full(6, 3.0))
    assert r.home_source == "given by the caller to robots.load"
    with pytest.raises(planner.LimitError, match=r"home\[1\] \(joint 'j2'\) = 3.5 rad is outside"):
        robots.load(arm_urdf, home=[0.3, 3.5, 1.2, -0.9, 1.1, 0.4])


def test_urdf_errors_name_the_item(arm_urdf, tmp_path):
    from conftest import arm_urdf_text

    with pytest.raises(InputError, match=r"URDF file not found: .*nothere.urdf"):
        robots.load(tmp_path / "nothere.urdf")
    with pytest.raises(InputError, match=r"SRDF file not found"):
        robots.load(arm_urdf, srdf=tmp_path / "no.srdf")
    with pytest.raises(InputError, match=r"package_dirs: .* is not a folder"):
        robots.load(arm_urdf, package_dirs=[tmp_path / "nodir"])
    with pytest.raises(InputError, match=r"package_dirs and srdf apply to a URDF path, not to the regist"):
        robots.load("ur5", srdf=arm_urdf)
    slow = tmp_path / "slow.urdf"
    slow.write_text(arm_urdf_text(velocity=0.0))
    with pytest.raises(InputError, match=r"joint 'j1' has no usable velocity limit in its URDF \(got 0.0\)"):
        robots.load(slow)


def test_example_robot_data_urdf_by_path_matches_by_name(ur5, rng):
    urdf, package = _ur5_urdf()
    r = robots.load(urdf, package_dirs=[package], tool_frame="tool0", home=ur5.q_home,
                    acceleration_limit=ur5.acceleration_limit)  # fmt: skip
    assert r.visual_model.ngeoms == ur5.visual_model.ngeoms
    np.testing.assert_array_equal(r.velocity_limit, ur5.velocity_limit)
    d1, d2 = r.model.createData(), ur5.model.createData()
    for _ in range(5):
        q = rng.uniform(-3.0, 3.0, 6)
        pin.framesForwardKinematics(r.model, d1, q)
        pin.framesForwardKinematics(ur5.model, d2, q)
        np.testing.assert_allclose(d1.oMf[r.tool_frame_id].homogeneous, d2.oMf[ur5.tool_frame_id].homogeneous,
                                   atol=1e-12)  # fmt: skip


def test_ur3_is_the_ur3_and_not_the_ur5():
    # example-robot-data 5.0 maps "ur3" to its UR5 loader; the registry reads the UR3 URDF itself
    ur3, ur5 = robots.load("ur3"), robots.load("ur5")
    assert ur3.source.endswith("ur3_robot.urdf")
    reach = [np.linalg.norm(pin.framesForwardKinematics(r.model, d := r.model.createData(), np.zeros(6))
                            or d.oMf[r.tool_frame_id].translation) for r in (ur3, ur5)]  # fmt: skip
    assert reach[0] < 0.7 * reach[1]


@pytest.mark.parametrize("name", robots.available())
def test_every_registered_arm_passes_the_demo_path(name):
    robot = robots.load(name)
    reference = planner.reference_for_robot(planner.load_waypoints(demo_waypoints_path()), robot)
    result = planner.track(robot, reference, dt=0.002)
    summary = result.summary()
    assert summary["passed"], summary["reasons"]


@pytest.mark.parametrize("name", sorted(robots.UNSUPPORTED))
def test_unsupported_arms_are_in_example_robot_data_with_a_reason(name):
    from example_robot_data.robots_loader import ROBOTS

    assert name in ROBOTS and name not in robots.available()
    assert len(robots.UNSUPPORTED[name]) > 20


def test_a_continuous_joint_arm_is_refused_plainly():
    import example_robot_data

    urdf, package = example_robot_data.load("kinova").urdf, _ur5_urdf()[1]
    with pytest.raises(InputError, match=r"only fixed-base arms of one-dof joints are supported \(nq 9, nv"):
        robots.load(urdf, package_dirs=package, tool_frame="j2s6s200_end_effector")
    with pytest.raises(InputError, match=r"cannot read the URDF .*kinova.urdf: Mesh package://.* could not"):
        robots.load(urdf)  # without package_dirs the meshes are not found: said plainly


def test_urdf_parser_errors_are_in_the_message_not_on_the_terminal(tmp_path, capfd):
    """urdfdom writes its reasons to file descriptor 2 itself; they belong in the one error raised."""
    bad = tmp_path / "bad.urdf"
    bad.write_text(
        '<robot name="x"><link name="a"/><joint name="j" type="revolute">'
        '<parent link="a"/><child link="b"/></joint><link name="b"/></robot>'
    )
    reason = r"bad.urdf: .*Joint \[j\] is of type REVOLUTE but it does not specify limits"
    with pytest.raises(InputError, match=reason):
        robots.load(str(bad))
    out, err = capfd.readouterr()
    assert "Error:" not in err and "joint.cpp" not in err and out == ""
