"""Time allocation: the closed form for two orientations, and spline times that meet the limits with the
binding one close to 1 (checked independently by dense sampling)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from planner.errors import InputError, LimitError
from planner.trajectories.orientation import AngleAxisTrajectory, OrientationSpline
from planner.trajectories.pose import PoseTrajectory
from planner.trajectories.position import PositionSpline
from planner.trajectories.timescaling import get_time_scaling
from planner.trajectories.timing import (
    DEFAULT_DWELL,
    TimeAllocation,
    allocate_times,
    pose_from_limits,
    spline_from_limits,
    two_orientation_times,
)


def _true_peaks(times, rotations, positions=None, per_segment: int = 1500, **kw):
    """Peaks by independent dense sampling (not the allocator's grid)."""
    spline = OrientationSpline(times, rotations, **{k: v for k, v in kw.items() if "linear" not in k})
    t = np.linspace(times[0], times[-1], per_segment * (len(times) - 1) + 1)
    s = spline.sample(t)
    out = [
        np.linalg.norm(s.angular_velocity, axis=1).max(),
        np.linalg.norm(s.angular_acceleration, axis=1).max(),
    ]
    if positions is not None:
        lin = {k.replace("_linear", ""): v for k, v in kw.items() if "linear" in k}
        p = PositionSpline(times, positions, **lin).sample(t)
        out += [np.linalg.norm(p.velocity, axis=1).max(), np.linalg.norm(p.acceleration, axis=1).max()]
    return np.array(out)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    w=st.floats(0.1, 5.0),
    a=st.floats(0.1, 20.0),
    scaling=st.sampled_from(["cubic", "quintic"]),
)
def test_two_orientations_closed_form(seed, w, a, scaling):
    r0, rf = Rotation.random(2, random_state=seed).as_matrix()
    alloc = two_orientation_times(r0, rf, w, a, time_scaling=scaling, start_time=0.5)
    theta = (Rotation.from_matrix(r0).inv() * Rotation.from_matrix(rf)).magnitude()
    ts = get_time_scaling(scaling)
    expected = max(ts.peak_velocity * theta / w, math.sqrt(ts.peak_acceleration * theta / a))
    assert alloc.duration == pytest.approx(expected, rel=1e-12)
    assert alloc.times[0] == 0.5
    # measured on the trajectory itself
    traj = AngleAxisTrajectory(r0, rf, alloc.duration, start_time=0.5, time_scaling=scaling)
    s = traj.sample(np.linspace(0.5, 0.5 + alloc.duration, 4001))
    assert np.linalg.norm(s.angular_velocity, axis=1).max() == pytest.approx(
        alloc.peak_angular_velocity, rel=1e-6
    )
    assert np.linalg.norm(s.angular_acceleration, axis=1).max() == pytest.approx(
        alloc.peak_angular_acceleration, rel=1e-6
    )
    assert alloc.within_limits() and alloc.binding_ratio == pytest.approx(1.0, rel=1e-12)


def test_two_equal_orientations_dwell():
    alloc = two_orientation_times(np.eye(3), np.eye(3), 1.0, 1.0, dwell=0.25)
    assert alloc.duration == 0.25 and alloc.peak_angular_velocity == 0.0


@pytest.mark.parametrize("method", ["exact", "linear"])
@pytest.mark.parametrize("n", [2, 5, 12])
def test_spline_allocation_meets_limits_and_binds(rng, method, n):
    rots = Rotation.random(n, random_state=rng).as_matrix()
    w, a = 0.8, 1.5
    alloc = allocate_times(rots, w, a, method=method, start_time=2.0)
    assert alloc.times[0] == 2.0 and np.all(np.diff(alloc.times) > 0)
    assert alloc.within_limits() and alloc.binding_ratio >= 0.99
    peaks = _true_peaks(alloc.times, rots, method=method)
    ratios = peaks / [w, a]
    assert ratios.max() <= 1.0 + 1e-5  # within the limits (to the allocator's sampling accuracy)
    assert ratios.max() >= 0.99  # and not needlessly slow
    np.testing.assert_allclose(
        peaks, [alloc.peak_angular_velocity, alloc.peak_angular_acceleration], rtol=1e-4
    )
    # 2 % faster everywhere breaks a limit
    t_fast = alloc.times[0] + 0.98 * (alloc.times - alloc.times[0])
    assert (_true_peaks(t_fast, rots, method=method) / [w, a]).max() > 1.0


def test_two_waypoint_spline_equals_the_closed_form(rng):
    """n = 2 rest to rest is the cubic angle-axis trajectory, so the allocation is the closed form."""
    r0, rf = Rotation.random(2, random_state=rng).as_matrix()
    for w, a in ((1.0, 100.0), (100.0, 1.0)):  # speed-bound, acceleration-bound
        spline = allocate_times([r0, rf], w, a)
        closed = two_orientation_times(r0, rf, w, a)
        assert spline.duration == pytest.approx(closed.duration, rel=1e-4)
        assert spline.binding == ("angular_velocity" if w == 1.0 else "angular_acceleration")


def test_balancing_is_not_slower_than_one_global_scale(rng):
    rots = Rotation.random(10, random_state=rng).as_matrix()
    plain = allocate_times(rots, 1.0, 2.0, balance_passes=0)
    balanced = allocate_times(rots, 1.0, 2.0)
    assert balanced.duration <= plain.duration * (1 + 1e-9)
    assert balanced.within_limits() and plain.within_limits()


def test_zero_segments_get_a_dwell_and_finite_rates(rng):
    r = Rotation.random(3, random_state=rng).as_matrix()
    rots = np.stack([r[0], r[1], r[1], r[2]])
    alloc = allocate_times(rots, 1.0, 2.0, dwell=0.3)
    assert np.diff(alloc.times)[1] >= 0.3 - 1e-12
    assert alloc.within_limits() and alloc.binding_ratio >= 0.99
    assert np.all(np.isfinite(_true_peaks(alloc.times, rots, per_segment=200)))
    still = allocate_times(np.stack([r[0]] * 3), 1.0, 2.0)
    np.testing.assert_allclose(np.diff(still.times), DEFAULT_DWELL)
    assert still.peak_angular_velocity == 0.0


def test_positions_and_linear_limits(rng):
    rots = Rotation.random(6, random_state=rng).as_matrix()
    pos = rng.normal(scale=0.3, size=(6, 3))
    lims = (1.0, 2.0, 0.25, 0.5)
    alloc = allocate_times(
        rots,
        lims[0],
        lims[1],
        positions=pos,
        max_linear_velocity=lims[2],
        max_linear_acceleration=lims[3],
        end_linear_velocity="natural",
    )
    assert set(alloc.ratios) == {
        "angular_velocity",
        "angular_acceleration",
        "linear_velocity",
        "linear_acceleration",
    }
    peaks = _true_peaks(alloc.times, rots, pos, per_segment=600, end_linear_velocity="natural")
    ratios = peaks / lims
    assert ratios.max() <= 1.0 + 1e-5 and ratios.max() >= 0.99
    traj = pose_from_limits(rots, pos, *lims, end_linear_velocity="natural")
    assert isinstance(traj, PoseTrajectory) and traj.has_position
    np.testing.assert_allclose(traj.times, alloc.times, rtol=1e-12)


def test_given_end_velocities_converge(rng):
    rots = Rotation.random(5, random_state=rng).as_matrix()
    start = np.array([0.3, -0.2, 0.1])
    alloc = allocate_times(rots, 1.0, 2.0, start_velocity=start, end_velocity="natural")
    assert alloc.within_limits() and alloc.binding_ratio >= 0.99
    peaks = _true_peaks(alloc.times, rots, start_velocity=start, end_velocity="natural")
    assert (peaks / [1.0, 2.0]).max() <= 1.0 + 1e-5
    spline = spline_from_limits(rots, 1.0, 2.0, start_velocity=start, end_velocity="natural")
    assert isinstance(spline, OrientationSpline)
    np.testing.assert_allclose(spline.times, alloc.times, rtol=1e-12)
    np.testing.assert_allclose(spline.sample(spline.times[0]).angular_velocity, start, atol=1e-9)


@pytest.mark.parametrize("seed", [14, 18, 34, 38, 101, 7, 23])
def test_given_end_velocities_within_limits_and_not_slow(seed):
    """Given nonzero end rates (both ends): a feasible problem gets an allocation within the limits, whose
    binding ratio is in the band (cases that defeated a plain rescaling loop)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    rots = Rotation.random(n, random_state=seed).as_matrix()
    start, end = rng.normal(size=3) * 0.3, rng.normal(size=3) * 0.3
    w, a = float(rng.uniform(0.3, 3.0)), float(rng.uniform(0.3, 3.0))
    if max(np.linalg.norm(start), np.linalg.norm(end)) > w:
        start, end = start * 0.5 * w / np.linalg.norm(start), end * 0.5 * w / np.linalg.norm(end)
    alloc = allocate_times(rots, w, a, start_velocity=start, end_velocity=end)
    assert alloc.within_limits(rtol=0.0), alloc.ratios
    # the band is on the time factor: [0.99, 1] for a speed ratio, its square for an acceleration ratio
    assert alloc.binding_ratio >= 0.99**2, alloc.ratios
    peaks = _true_peaks(alloc.times, rots, start_velocity=start, end_velocity=end)
    assert (peaks / [w, a]).max() <= 1.0 + 1e-5


def test_result_type_is_small_and_frozen():
    alloc = TimeAllocation(np.array([0.0, 2.0]), 0.5, 3.0, 1.0, 3.0)
    assert alloc.ratios == {"angular_velocity": 0.5, "angular_acceleration": 1.0}
    assert alloc.binding == "angular_acceleration" and alloc.duration == 2.0
    assert not TimeAllocation(np.array([0.0, 1.0]), 1.1, 0.0, 1.0, 1.0).within_limits()
    with pytest.raises(AttributeError):
        alloc.times = np.zeros(2)  # type: ignore[misc]


R2 = np.stack([np.eye(3), Rotation.from_rotvec([0, 0, 1.0]).as_matrix()])
BAD = [
    (
        lambda: allocate_times(R2, 0.0, 1.0),
        LimitError,
        r"max_angular_velocity must be finite and > 0, got 0\.0",
    ),
    (lambda: allocate_times(R2, 1.0, -2.0), LimitError, r"max_angular_acceleration must be finite and > 0"),
    (lambda: allocate_times(R2, math.nan, 1.0), LimitError, r"max_angular_velocity must be finite"),
    (lambda: allocate_times(R2, True, 1.0), LimitError, r"max_angular_velocity must be a number"),
    (lambda: allocate_times(R2, 1.0, 1.0, dwell=0.0), LimitError, r"dwell must be finite and > 0"),
    (lambda: two_orientation_times(R2[0], R2[1], -1.0, 1.0), LimitError, r"max_angular_velocity"),
    (lambda: two_orientation_times(R2[0], R2[1], 1.0, 1.0, time_scaling="sine"), InputError, r"unknown time"),
    (
        lambda: allocate_times(R2, 1.0, 1.0, start_velocity=[2.0, 0, 0]),
        LimitError,
        r"start_velocity: \|start_velocity\| = 2 exceeds the speed limit 1",
    ),
    (
        lambda: allocate_times(R2, 1.0, 1.0, positions=np.zeros((2, 3))),
        InputError,
        r"positions need max_linear_velocity and max_linear_acceleration",
    ),
    (
        lambda: allocate_times(R2, 1.0, 1.0, max_linear_velocity=1.0),
        InputError,
        r"linear limits given without positions",
    ),
    (
        lambda: allocate_times(
            R2, 1, 1, positions=np.zeros((3, 3)), max_linear_velocity=1, max_linear_acceleration=1
        ),
        InputError,
        r"positions: expected shape \(2, 3\) for 2 rotations, got \(3, 3\)",
    ),
    (
        lambda: allocate_times(
            R2, 1, 1, positions=[[0, 0, 0], [0, np.nan, 0]], max_linear_velocity=1, max_linear_acceleration=1
        ),
        InputError,
        r"waypoint 1: position has NaN",
    ),
    (
        lambda: allocate_times(
            R2, 1, 1, positions=np.zeros((2, 3)), max_linear_velocity=1, max_linear_acceleration=0
        ),
        LimitError,
        r"max_linear_acceleration must be finite and > 0",
    ),
    (
        lambda: allocate_times(np.stack([np.eye(3), 1.1 * np.eye(3)]), 1.0, 1.0),
        InputError,
        r"rotations\[1\] is not a rotation matrix",
    ),
    (
        lambda: allocate_times(np.stack([np.eye(3), np.full((3, 3), np.nan)]), 1.0, 1.0),
        InputError,
        r"rotations\[1\] contains NaN or inf",
    ),
    (lambda: allocate_times(R2[:1], 1.0, 1.0), InputError, r"need at least 2 waypoints, got 1"),
    (
        lambda: allocate_times(np.eye(3), 1.0, 1.0),
        InputError,
        r"rotations must have shape \(n, 3, 3\), got \(3, 3\)",
    ),
    (lambda: allocate_times(R2, 1.0, 1.0, samples_per_segment=2), InputError, r"samples_per_segment must be"),
    (
        lambda: allocate_times([np.eye(3), [[1, 0], [0, 1]]], 1, 1),
        InputError,
        r"rotations must be an \(n, 3, 3\) array of rotation matrices",
    ),
    (lambda: allocate_times(R2, 1.0, 1.0, end_velocity="free"), InputError, r"end_velocity must be a \(3,\)"),
]


@pytest.mark.parametrize(("make", "error", "match"), BAD)
def test_bad_input(make, error, match):
    with pytest.raises(error, match=match):
        make()
