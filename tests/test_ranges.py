"""The one range rule (planner.checks): every finite input inside the supported ranges gives finite
results, every finite input outside them is refused with an InputError naming it, for every class and
helper that takes a time, a duration, a rate or a rotation vector; both sides of each bound are checked.
Also the time allocation's peak check sees both one-sided values at every waypoint."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planner.checks import (
    MAX_ANGLE,
    MAX_ANGULAR_RATE,
    MAX_SEGMENT_DURATION,
    MAX_TIME,
    MIN_SEGMENT_DURATION,
    check_span,
)
from planner.errors import ConvergenceError, InputError, LimitError
from planner.trajectories import so3
from planner.trajectories.baselines import RPYTrajectory, SlerpTrajectory
from planner.trajectories.orientation import AngleAxisTrajectory, OrientationSpline
from planner.trajectories.timing import allocate_times, two_orientation_times

RZ = Rotation.from_rotvec([0.0, 0.0, 1.0]).as_matrix()
R0 = Rotation.from_rotvec([0.2, -0.1, 0.3]).as_matrix()
TWO_POINT = [AngleAxisTrajectory, SlerpTrajectory, RPYTrajectory]


def _finite(sample) -> bool:
    return all(
        np.isfinite(getattr(sample, name)).all()
        for name in ("rotation", "angular_velocity", "angular_acceleration", "angular_velocity_body")
    )


@pytest.mark.parametrize("cls", TWO_POINT)
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"duration": 1e-200}, r"duration = 1e-200 s is outside the supported \[1e-09, 1e\+12\] s"),
        ({"duration": 2e12}, r"duration = 2e\+12 s is outside the supported"),
        (
            {"duration": 1.0, "start_time": 1e300},
            r"start_time = 1e\+300 s is beyond the supported \+-1e\+15 s",
        ),
        ({"duration": 2.0, "start_time": MAX_TIME - 1.0}, r"start_time \+ duration = .* is beyond"),
        ({"duration": 1.0, "start_time": np.nan}, r"start_time must be a finite time"),
    ],
)
def test_two_orientation_trajectories_share_the_time_rule(cls, kwargs, match):
    """AngleAxis, Slerp and RPY refuse what OrientationSpline refuses (they used to accept 1e-200 s,
    giving NaN accelerations, and start_time=1e300)."""
    kw = dict(kwargs)
    with pytest.raises(InputError, match=match):
        cls(R0, RZ, kw.pop("duration"), **kw)


@pytest.mark.parametrize("cls", TWO_POINT)
@pytest.mark.parametrize(
    ("duration", "start_time"),
    [(MIN_SEGMENT_DURATION, 0.0), (MAX_SEGMENT_DURATION, 0.0), (1.0, MAX_TIME - 2.0), (1.0, -MAX_TIME)],
)
def test_two_orientation_trajectories_at_the_bounds_are_finite(cls, duration, start_time):
    """Just inside each bound: finite samples at the ends and the middle, the end attitude reached."""
    traj = cls(R0, RZ, duration, start_time=start_time)
    t = np.array([traj.start_time, 0.5 * (traj.start_time + traj.end_time), traj.end_time])
    s = traj.sample(t)
    assert _finite(s)
    np.testing.assert_allclose(s.rotation[-1], RZ, atol=1e-9)


def test_check_span_refuses_a_duration_lost_to_the_time_resolution():
    with pytest.raises(InputError, match="below the time resolution at start_time"):
        check_span(1e15, 1e-9)


@pytest.mark.parametrize("rate", [1e155, 1e300, 1.0001 * MAX_ANGULAR_RATE])
@pytest.mark.parametrize("which", ["start_velocity", "end_velocity"])
def test_end_rates_beyond_the_range_are_refused(rate, which):
    """End rates of 1e155 rad/s used to give NaN samples and a NaN residual without an error."""
    with pytest.raises(InputError, match=rf"{which}: \|{which}\| = .* rad/s is beyond the supported 1e\+12"):
        OrientationSpline([0.0, 1.0, 2.0], [R0, RZ, R0], **{which: [0.0, rate, 0.0]})


@pytest.mark.parametrize("method", ["exact", "linear"])
@pytest.mark.parametrize("ends", ["natural", None])
@pytest.mark.parametrize("h", [MIN_SEGMENT_DURATION, 1.0, 1e6])
def test_end_rates_at_the_bound_give_finite_splines_or_a_refusal(method, ends, h):
    """At |w| = MAX_ANGULAR_RATE every built spline is finite everywhere (samples, waypoint rates,
    residual); the exact solver may refuse (ConvergenceError), never return NaN."""
    w = MAX_ANGULAR_RATE * np.array([0.6, -0.8, 0.0])
    try:
        traj = OrientationSpline(
            [0.0, h, 2.0 * h], [R0, RZ, R0], method=method, start_velocity=w, end_velocity=ends
        )
    except ConvergenceError:
        assert method == "exact"
        return
    assert np.isfinite(traj.residual) and np.isfinite(traj.waypoint_angular_velocities).all()
    assert _finite(traj.sample(np.linspace(0.0, 2.0 * h, 101)))
    np.testing.assert_allclose(traj.waypoint_angular_velocities[0], w, atol=1e-12 * MAX_ANGULAR_RATE)


@pytest.mark.parametrize("fn", [so3.exp, so3.right_jacobian])
def test_so3_refuses_rotation_vectors_beyond_the_range(fn):
    """so3.exp and right_jacobian returned NaN above |phi| ~ 1.3e154 (|phi|^2 overflows)."""
    for big in (2e154, 1e200, 1.01 * MAX_ANGLE):
        with pytest.raises(InputError, match=r"phi: \|phi\| = .* rad is beyond the supported 1e\+15 rad"):
            fn([big, 0.0, 0.0])
    with pytest.raises(InputError, match=r"phi\[1\]: \|phi\|"):
        fn([[0.0, 0.0, 1.0], [0.0, 1e300, 1e300]])


@pytest.mark.parametrize("fn", [so3.exp, so3.right_jacobian])
def test_so3_at_the_angle_bound_is_finite_and_orthonormal(fn):
    phi = np.array([[MAX_ANGLE, 0.0, 0.0], [0.0, 0.6, 0.8]]) * np.array([[1.0], [MAX_ANGLE]])
    out = fn(phi)
    assert np.isfinite(out).all()
    if fn is so3.exp:
        np.testing.assert_allclose(
            np.einsum("nji,njk->nik", out, out), np.broadcast_to(np.eye(3), out.shape), atol=1e-12
        )


def test_right_jacobian_dot_refuses_rates_beyond_the_range():
    with pytest.raises(InputError, match=r"xdot: \|xdot\| = 1e\+155 rad/s is beyond the supported"):
        so3.right_jacobian_dot([0.1, 0.2, 0.3], [1e155, 0.0, 0.0])
    assert np.isfinite(so3.right_jacobian_dot([0.1, 0.2, 0.3], [MAX_ANGULAR_RATE, 0.0, 0.0])).all()


def test_rpy_angles_beyond_the_range_are_refused():
    with pytest.raises(InputError, match=r"start_rpy: \|start_rpy\| = 1e\+300 rad is beyond"):
        RPYTrajectory.from_rpy([1e300, 0.0, 0.0], [0.0, 0.0, 0.0], 1.0)


@pytest.mark.parametrize(
    ("w", "a", "match"),
    [
        (1e-320, 1e-320, r"max_angular_velocity = .* gives a duration of inf s for a rotation of 1 rad"),
        (1.0, 1e-30, r"max_angular_acceleration = 1e-30 gives a duration of .* outside the supported"),
        (1e300, 1e300, r"max_angular_acceleration = 1e\+300 gives a duration of 2.4\d*e-150 s"),
    ],
)
def test_limits_whose_duration_leaves_the_range_are_refused(w, a, match):
    """two_orientation_times(I, Rz, 1e-320, 1e-320) returned an infinite time; allocate_times too."""
    with pytest.raises(LimitError, match=match):
        two_orientation_times(np.eye(3), RZ, w, a)
    with pytest.raises(LimitError, match=match):
        allocate_times(np.stack([np.eye(3), RZ, np.eye(3)]), w, a)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"start_time": 1e300}, r"start_time = 1e\+300 s is beyond"),
        ({"dwell": 1e-200}, r"dwell = 1e-200 s is outside the supported"),
        ({"start_time": "0"}, r"start_time must be a finite time"),
    ],
)
def test_time_allocation_start_and_dwell_follow_the_rule(kwargs, match):
    for call in (
        lambda: two_orientation_times(np.eye(3), RZ, 1.0, 1.0, **kwargs),
        lambda: allocate_times(np.stack([np.eye(3), RZ]), 1.0, 1.0, **kwargs),
    ):
        with pytest.raises(InputError, match=match):
            call()


def test_two_orientation_times_just_inside_the_duration_range():
    """The fastest limits that still give >= 1e-9 s are accepted, and their times are finite."""
    alloc = two_orientation_times(np.eye(3), RZ, 1e8, 1e16)
    assert MIN_SEGMENT_DURATION <= alloc.duration <= 1e-7 and np.isfinite(alloc.times).all()


# ---------------------------------------------------------------------------------------------------
# allocate_times: both one-sided limits at every waypoint


def _true_peaks(traj, per_segment=4001):
    """Dense peaks of |omega| and |omega_dot| with both one-sided values at every waypoint (the left
    limit one ulp before it), independent of the allocation's sampling."""
    t = traj.times
    parts = [np.linspace(t[j], np.nextafter(t[j + 1], -np.inf), per_segment) for j in range(len(t) - 1)]
    s = traj.sample(np.concatenate([*parts, t[-1:]]))
    return np.linalg.norm(s.angular_velocity, axis=1).max(), np.linalg.norm(
        s.angular_acceleration, axis=1
    ).max()


def _case(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 7))
    steps = rng.normal(size=(n - 1, 3))
    steps *= rng.uniform(2.5, 3.14, (n - 1, 1)) / np.linalg.norm(steps, axis=1, keepdims=True)
    steps[-1] *= rng.uniform() < 0.5  # sometimes a repeated last waypoint
    R = [np.eye(3)]
    for s in so3.exp(steps):
        R.append(R[-1] @ s)
    sv = rng.normal(size=3)
    sv *= rng.uniform(0.9, 1.0) / np.linalg.norm(sv)
    ev = [None, "natural", rng.normal(size=3) * 0.3][int(rng.integers(3))]
    return np.array(R), 10 ** rng.uniform(-1.5, 1.5), sv, ev


def test_linear_allocation_with_a_start_rate_is_within_the_limits_it_reports():
    """method='linear' with a nonzero start rate: the true peaks (both one-sided values at each
    waypoint, where the linear method's acceleration jumps) are within the limits whenever
    within_limits() says so, and the reported peaks are not below them. Before, the left limit at a
    waypoint was never sampled and a case of this set exceeded the acceleration limit by 15 %."""
    for seed in range(40):
        R, a_max, sv, ev = _case(seed)
        alloc = allocate_times(R, 1.0, a_max, method="linear", start_velocity=sv, end_velocity=ev)
        traj = OrientationSpline(alloc.times, R, method="linear", start_velocity=sv, end_velocity=ev)
        w, a = _true_peaks(traj)
        assert alloc.within_limits()
        assert w <= 1.0 + 1e-3 and a <= a_max * (1.0 + 1e-3), (seed, w, a / a_max)
        assert alloc.peak_angular_acceleration >= a * (1.0 - 1e-3)


STEPS = [[-1.966767, 0.053069, -2.161501], [1.619724, -1.853177, 1.304945], [0.0, 0.0, 0.0]]


def _repeated_waypoint_case(scale):
    R = [np.eye(3)]
    for step in so3.exp(np.array(STEPS)):
        R.append(R[-1] @ step)
    sv = scale * np.array([-0.879929, 0.427799, -0.011856])
    ev = scale * np.array([0.18272, -0.861677, 0.14887])
    return np.array(R), sv, ev, 0.032928 * scale


@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_left_limit_at_a_repeated_waypoint_is_measured(scale):
    """Two large steps, then a repeated waypoint, a start rate near the speed limit and a given end
    rate (a case found by a random search): the acceleration's left limit at waypoint 2 is the peak
    (1.13x the limit, its right limit 0.02x). Without the left-limit sample the allocation reported
    0.99 and within_limits() True while the true peak was 1.15x the limit."""
    R, sv, ev, a_max = _repeated_waypoint_case(scale)
    alloc = allocate_times(R, scale, a_max, method="linear", start_velocity=sv, end_velocity=ev)
    traj = OrientationSpline(alloc.times, R, method="linear", start_velocity=sv, end_velocity=ev)
    true_w, true_a = _true_peaks(traj)
    assert alloc.within_limits()
    assert true_a <= a_max * (1.0 + 1e-3) and true_w <= scale * (1.0 + 1e-3), (true_w / scale, true_a / a_max)


def test_allocation_that_no_time_scale_fits_raises_instead_of_claiming_the_limits():
    """The same case with the rates doubled: the left-limit peak at the repeated waypoint stays above
    the limit however far time is stretched (1.05x at the longest supported segment), from the
    balanced, the unbalanced and equal durations; the allocation says so instead of returning."""
    R, sv, ev, a_max = _repeated_waypoint_case(2.0)
    with pytest.raises(
        ConvergenceError,
        match=r"no time scale within the limits found in \d+ scalings up to the longest supported segment "
        r"\(1e\+12 s\) \(binding peak/limit ratio 1\.0\d+ in segment \d, waypoints \d to \d, at",
    ):
        allocate_times(R, 2.0, a_max, method="linear", start_velocity=sv, end_velocity=ev)
