"""Boundary checks shared by the trajectories: times, rotations, sample times, and what reaches users."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planner.checks import (
    MAX_SEGMENT_DURATION,
    MIN_SEGMENT_DURATION,
    as_rotation,
    as_rotations,
    check_times,
)
from planner.errors import InputError
from planner.trajectories import so3
from planner.trajectories.orientation import OrientationSpline

R3 = Rotation.from_rotvec([[0.0, 0.0, 0.0], [0.3, 0.0, 0.1], [0.0, 0.2, -0.4]]).as_matrix()


@pytest.mark.parametrize(
    ("times", "match"),
    [
        ([0.0, 1e-150, 2e-150], r"segment 0 \(times\[0\] to times\[1\]\) lasts 1e-150 s, outside"),
        ([0.0, 1.0, 1.0 + 1e-12], r"segment 1 .* lasts 1.0\d*e-12 s"),
        ([0.0, 1e308, 1.7e308], r"times\[1\] = 1e\+308 s is beyond the supported"),
        ([0.0, 2e12], r"segment 0 .* lasts 2e\+12 s"),
    ],
)
def test_times_outside_double_precision_are_refused(times, match):
    with pytest.raises(InputError, match=match):
        check_times(times)


def test_supported_extremes_still_work():
    times = [0.0, MIN_SEGMENT_DURATION, 3 * MIN_SEGMENT_DURATION]
    s = OrientationSpline(times, R3).sample(np.array(times))
    assert np.all(np.isfinite(s.angular_acceleration))
    np.testing.assert_allclose(s.rotation, R3, atol=1e-12)
    long = OrientationSpline([0.0, 0.5 * MAX_SEGMENT_DURATION, MAX_SEGMENT_DURATION], R3)
    np.testing.assert_allclose(long.sample(long.times).rotation, R3, atol=1e-9)


def test_rotation_checks_name_the_waypoint():
    bad = R3.copy()
    bad[1] *= 1.01
    with pytest.raises(InputError, match=r"rotations\[1\] is not a rotation matrix") as info:
        as_rotations(bad)
    assert info.value.item == "waypoint 1"
    with pytest.raises(InputError, match=r"start_rotation has det = -1: a reflection"):
        as_rotation(-np.eye(3), "start_rotation")
    with pytest.raises(InputError, match=r"must be a single rotation, got a stack of 3"):
        as_rotation(Rotation.from_matrix(R3), "r")
    assert as_rotations(np.zeros((0, 3, 3))).shape == (0, 3, 3)


def test_empty_or_non_numeric_input_is_an_input_error():
    with pytest.raises(InputError, match="needs at least 2 waypoints, got 0"):
        OrientationSpline([], np.zeros((0, 3, 3)))
    with pytest.raises(InputError, match=r"end_velocity must be a \(3,\) angular velocity"):
        OrientationSpline([0.0, 1.0, 2.0], R3, end_velocity=["a", "b", "c"])
    with pytest.raises(InputError, match="phi: expected real numbers, got text"):
        so3.exp("abc")
    with pytest.raises(InputError, match=r"R is not a rotation matrix"):
        so3.log(np.ones((3, 3)))


@pytest.mark.parametrize("t", ["1.0", True, None, b"1"])
def test_sample_times_must_be_numbers(t):
    traj = OrientationSpline([0.0, 1.0, 2.0], R3)
    with pytest.raises(InputError, match="t must be a time"):
        traj.sample(t)


def test_sample_times_are_the_samples_own():
    traj = OrientationSpline([0.0, 1.0, 2.0], R3)
    ts = np.linspace(0.0, 2.0, 5)
    s = traj.sample(ts)
    ts[0] = 1.5
    assert s.time[0] == 0.0 and s.time is not ts
