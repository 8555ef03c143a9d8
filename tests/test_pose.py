"""Pose trajectory: orientation + position sampling, spatial velocity order, pin.SE3, orientation-only."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planner.errors import InputError
from planner.trajectories.baselines import SlerpTrajectory
from planner.trajectories.orientation import OrientationSpline
from planner.trajectories.pose import SPAN_TOLERANCE, PoseTrajectory
from planner.trajectories.position import PositionSpline


def _waypoints(rng, n: int = 5):
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 1.5, n - 1))])
    return times, Rotation.random(n, random_state=rng).as_matrix(), rng.normal(size=(n, 3))


def test_from_waypoints_samples_both_parts(rng):
    times, rots, pos = _waypoints(rng)
    traj = PoseTrajectory.from_waypoints(times, rots, pos, end_velocity="natural")
    assert traj.has_position and traj.duration == pytest.approx(times[-1])
    np.testing.assert_array_equal(traj.times, times)
    t = np.linspace(times[0], times[-1], 33)
    s = traj.sample(t)
    o = OrientationSpline(times, rots, end_velocity="natural").sample(t)
    p = PositionSpline(times, pos).sample(t)
    np.testing.assert_array_equal(s.rotation, o.rotation)
    np.testing.assert_array_equal(s.angular_velocity, o.angular_velocity)
    np.testing.assert_array_equal(s.angular_acceleration_body, o.angular_acceleration_body)
    np.testing.assert_array_equal(s.position, p.position)
    np.testing.assert_array_equal(s.linear_acceleration, p.acceleration)
    np.testing.assert_allclose(s.position[[0, -1]], pos[[0, -1]], atol=1e-12)
    # linear first, then angular (Pinocchio's LOCAL_WORLD_ALIGNED ordering)
    np.testing.assert_array_equal(s.spatial_velocity[:, :3], p.velocity)
    np.testing.assert_array_equal(s.spatial_velocity[:, 3:], o.angular_velocity)
    np.testing.assert_array_equal(s.spatial_acceleration[:, :3], p.acceleration)
    np.testing.assert_array_equal(s.spatial_acceleration[:, 3:], o.angular_acceleration)
    assert s.spatial_velocity.shape == (33, 6) and traj.sample(0.5).spatial_velocity.shape == (6,)


def test_spatial_velocity_is_the_derivative_of_the_pose(rng):
    """v = d p/dt and omega from Log(R+ R-^T)/2h: the twist of the tool origin in world axes."""
    times, rots, pos = _waypoints(rng, 4)
    traj = PoseTrajectory.from_waypoints(times, rots, pos)
    t = np.linspace(0.1, times[-1] - 0.1, 9)
    h = 1e-6
    sp, sm, s = traj.sample(t + h), traj.sample(t - h), traj.sample(t)
    v = (sp.position - sm.position) / (2 * h)
    w = Rotation.from_matrix(np.einsum("mij,mkj->mik", sp.rotation, sm.rotation)).as_rotvec() / (2 * h)
    np.testing.assert_allclose(s.spatial_velocity, np.hstack([v, w]), atol=1e-6)
    a = (sp.spatial_velocity - sm.spatial_velocity) / (2 * h)
    np.testing.assert_allclose(s.spatial_acceleration, a, atol=1e-5)


def test_se3_matches_sample(rng):
    pin = pytest.importorskip("pinocchio")
    times, rots, pos = _waypoints(rng, 3)
    traj = PoseTrajectory.from_waypoints(times, rots, pos)
    m = traj.se3(0.7)
    assert isinstance(m, pin.SE3)
    s = traj.sample(0.7)
    np.testing.assert_allclose(m.rotation, s.rotation, atol=1e-15)
    np.testing.assert_allclose(m.translation, s.position, atol=1e-15)
    with pytest.raises(InputError, match=r"se3\(t\): expected a scalar time"):
        traj.se3(np.array([0.1, 0.2]))


def test_orientation_only_is_explicit(rng):
    times, rots, _ = _waypoints(rng, 3)
    traj = PoseTrajectory.from_waypoints(times, rots)
    assert not traj.has_position and traj.position is None
    s = traj.sample(times)
    assert s.position is None and s.linear_velocity is None and not s.has_position
    np.testing.assert_allclose(s.rotation, rots, atol=1e-12)
    with pytest.raises(InputError, match="orientation-only"):
        s.spatial_velocity  # noqa: B018
    with pytest.raises(InputError, match=r"use hold_position\(p\) first"):
        traj.se3(0.1)
    held = traj.hold_position([0.4, 0.0, 0.3])
    assert held.has_position
    hs = held.sample(times)
    np.testing.assert_allclose(hs.position, np.tile([0.4, 0.0, 0.3], (3, 1)), atol=1e-15)
    np.testing.assert_array_equal(hs.spatial_velocity[:, :3], 0.0)
    np.testing.assert_array_equal(hs.spatial_velocity[:, 3:], s.angular_velocity)


def test_any_orientation_trajectory_and_hold(rng):
    r0, rf = Rotation.random(2, random_state=rng).as_matrix()
    slerp = SlerpTrajectory(r0, rf, 2.0, start_time=1.0)
    pos = PositionSpline([1.0, 2.0, 3.0], [[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0]])
    traj = PoseTrajectory(slerp, pos)
    np.testing.assert_array_equal(traj.times, [1.0, 2.0, 3.0])  # merged knots
    s = traj.sample(np.array([0.0, 4.0]), extrapolate="hold")
    np.testing.assert_allclose(s.rotation, [r0, rf], atol=1e-12)
    np.testing.assert_allclose(s.position, [[0, 0, 0], [0.1, 0.1, 0]], atol=1e-15)
    np.testing.assert_array_equal(s.spatial_velocity, 0.0)
    with pytest.raises(InputError, match="outside"):
        traj.sample(4.0)


BAD = [
    (
        lambda o, p: PoseTrajectory(o, PositionSpline([0.0, 2.0 + 1e3 * SPAN_TOLERANCE], np.zeros((2, 3)))),
        r"orientation and position end times differ",
    ),
    (
        lambda o, p: PoseTrajectory(o, PositionSpline([0.5, 2.0], np.zeros((2, 3)))),
        r"orientation and position start times differ: 0\.0 s vs 0\.5 s",
    ),
    (lambda o, p: PoseTrajectory(None, p), r"needs an orientation trajectory"),
    (
        lambda o, p: PoseTrajectory(o, np.zeros((2, 3))),
        r"position: expected a trajectory with \.times and \.sample",
    ),
    (
        lambda o, p: PoseTrajectory.from_waypoints(
            [0, 2], [np.eye(3)] * 2, None, end_linear_velocity=[1, 0, 0]
        ),
        r"linear end velocities given without positions",
    ),
    (
        lambda o, p: PoseTrajectory.from_waypoints([0, 2], [np.eye(3)] * 2, np.zeros((3, 3))),
        r"times: expected 3 times for 3 waypoints, got 2",
    ),
    (lambda o, p: PoseTrajectory(o, p).sample(0.5, extrapolate="clip"), r"extrapolate must be None"),
]


@pytest.mark.parametrize(("make", "match"), BAD)
def test_bad_input(make, match):
    o = SlerpTrajectory(np.eye(3), Rotation.from_rotvec([0, 0, 1.0]), 2.0)
    p = PositionSpline([0.0, 2.0], np.zeros((2, 3)))
    with pytest.raises(InputError, match=match):
        make(o, p)
