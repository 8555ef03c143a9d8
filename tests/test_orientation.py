"""Orientation trajectories: knots, exact rates against finite differences on SO(3), continuity at the
waypoints (exact) and the measured jump (linear), end conditions, the two-orientation closed form,
near-0 and near-180-degree segments, uneven spacing, and every bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import planner
from planner.errors import ConvergenceError, InputError
from planner.trajectories import exact_rates as er
from planner.trajectories import so3
from planner.trajectories.orientation import AngleAxisTrajectory, OrientationSpline
from planner.trajectories.timescaling import CUBIC, QUINTIC

METHODS = ["exact", "linear"]
ENDS = [(None, None), ("natural", "natural"), ([0.3, -0.2, 0.5], [-0.4, 0.1, 0.2]), ("natural", None)]


def _waypoints(rng, n, step=1.0, dt=(0.5, 1.5)):
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(*dt, n - 1))])
    steps = so3.exp(rng.normal(scale=step / math.sqrt(3), size=(n - 1, 3)))
    R = [Rotation.random(random_state=rng).as_matrix()]
    for S in steps:
        R.append(R[-1] @ S)
    return times, np.array(R)


def _fd_errors(traj, tq, eps=1e-5):
    """Largest differences between the reported rates and central differences of R(t) on SO(3)."""
    p, m, c = traj.sample(tq + eps), traj.sample(tq - eps), traj.sample(tq)
    w_world = so3.log(np.einsum("nij,nkj->nik", p.rotation, m.rotation)) / (2 * eps)
    w_body = so3.log(np.einsum("nji,njk->nik", m.rotation, p.rotation)) / (2 * eps)
    a_world = (p.angular_velocity - m.angular_velocity) / (2 * eps)
    a_body = (p.angular_velocity_body - m.angular_velocity_body) / (2 * eps)
    return (
        np.abs(w_world - c.angular_velocity).max(),
        np.abs(w_body - c.angular_velocity_body).max(),
        np.abs(a_world - c.angular_acceleration).max(),
        np.abs(a_body - c.angular_acceleration_body).max(),
    )


def _interior(times, m=301, gap=3e-5):
    tq = np.linspace(times[0] + gap, times[-1] - gap, m)
    return tq[np.abs(tq[:, None] - times[None, :]).min(axis=1) > gap]


def _jumps(traj, eps=1e-10):
    """Largest world-frame jumps of the angular velocity and acceleration across interior waypoints."""
    k = traj.times[1:-1]
    left, right = traj.sample(k - eps), traj.sample(k + eps)
    return (
        np.abs(left.angular_velocity - right.angular_velocity).max(),
        np.abs(left.angular_acceleration - right.angular_acceleration).max(),
    )


# ---------------------------------------------------------------------------------------------------
# knots, rates, continuity


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("ends", ENDS, ids=["rest", "natural", "given", "mixed"])
def test_knots_rates_and_continuity(rng, method, ends):
    times, R = _waypoints(rng, 9)
    traj = OrientationSpline(times, R, method=method, start_velocity=ends[0], end_velocity=ends[1])
    np.testing.assert_allclose(traj.sample(times).rotation, R, atol=1e-12)
    for err in _fd_errors(traj, _interior(times)):
        assert err < 1e-6
    jw, ja = _jumps(traj)
    if method == "exact":
        assert jw < 1e-8 and ja < 1e-8
        assert traj.iterations >= 1 and traj.residual <= 1e-12
    else:
        assert jw > 1e-2  # the note's linear solution: the true angular velocity jumps


def test_linear_jump_is_the_chart_mismatch(rng):
    """method='linear': at waypoint k the body rate jumps from J_r(dx_{k-1}) xdot_k to xdot_k."""
    times, R = _waypoints(rng, 6)
    traj = OrientationSpline(times, R, method="linear")
    xdot = traj.waypoint_angular_velocities_body[:-1]  # right limits = the shared chart rates
    k = times[1:-1]
    left = traj.sample(k - 1e-10).angular_velocity_body
    right = traj.sample(k + 1e-10).angular_velocity_body
    expected = np.einsum("nij,nj->ni", so3.right_jacobian(traj.segment_rotvecs[:-1]), xdot[1:])
    np.testing.assert_allclose(right, xdot[1:], atol=1e-8)
    np.testing.assert_allclose(left, expected, atol=1e-8)
    assert np.abs(left - right).max() > 0.05


@pytest.mark.parametrize("method", METHODS)
def test_end_conditions(rng, method):
    times, R = _waypoints(rng, 5)
    rest = OrientationSpline(times, R, method=method)
    ends = rest.sample(times[[0, -1]])
    np.testing.assert_allclose(ends.angular_velocity, 0.0, atol=1e-13)
    w0, w1 = np.array([0.3, -0.2, 0.5]), np.array([-0.4, 0.1, 0.2])
    given_ = OrientationSpline(times, R, method=method, start_velocity=w0, end_velocity=w1)
    ends = given_.sample(times[[0, -1]])
    np.testing.assert_allclose(ends.angular_velocity, [w0, w1], atol=1e-13)
    natural = OrientationSpline(times, R, method=method, start_velocity="natural", end_velocity="natural")
    ends = natural.sample(times[[0, -1]])
    np.testing.assert_allclose(ends.angular_acceleration[0], 0.0, atol=1e-12)
    if method == "exact":  # the true angular acceleration (linear: only xddot in its chart)
        np.testing.assert_allclose(ends.angular_acceleration[1], 0.0, atol=1e-10)


@pytest.mark.parametrize("method", METHODS)
def test_waypoint_velocities_are_the_sampled_ones(rng, method):
    times, R = _waypoints(rng, 6)
    traj = OrientationSpline(times, R, method=method, start_velocity="natural")
    s = traj.sample(times)
    np.testing.assert_allclose(traj.waypoint_angular_velocities[:-1], s.angular_velocity[:-1], atol=1e-13)
    np.testing.assert_allclose(traj.waypoint_angular_velocities[-1], s.angular_velocity[-1], atol=1e-12)
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", traj.rotations, traj.waypoint_angular_velocities_body),
        traj.waypoint_angular_velocities,
        atol=1e-14,
    )


quaternions = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.2)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(st.lists(quaternions, min_size=2, max_size=6), st.integers(0, 2**31 - 1))
def test_random_rotations_property(quats, seed):
    """Any waypoints (hypothesis): knots, rates against finite differences, C2 at the knots."""
    q = np.array(quats)
    times = np.concatenate([[0.0], np.cumsum(np.random.default_rng(seed).uniform(0.5, 2.0, len(q) - 1))])
    traj = OrientationSpline.from_quaternions(times, q / np.linalg.norm(q, axis=1, keepdims=True))
    np.testing.assert_allclose(traj.sample(times).rotation, Rotation.from_quat(q).as_matrix(), atol=1e-12)
    for err in _fd_errors(traj, _interior(times, m=60)):
        assert err < 1e-5
    if len(q) > 2:
        jw, ja = _jumps(traj)
        assert jw < 1e-8 and ja < 1e-7


@pytest.mark.parametrize("method", METHODS)
def test_uneven_spacing_20x_converges(rng, method):
    n = 30
    dt = np.where(np.arange(n - 1) % 2 == 0, 0.1, 2.0)  # consecutive durations differ by 20x
    times = np.concatenate([[0.0], np.cumsum(dt)])
    _, R = _waypoints(rng, n, step=1.5)
    traj = OrientationSpline(times, R, method=method)
    for err in _fd_errors(traj, _interior(times, m=400, gap=3e-5), eps=1e-6):
        assert err < 1e-4
    if method == "exact":
        assert traj.residual <= 1e-12 and traj.iterations <= 10
        jw, ja = _jumps(traj)
        assert jw < 1e-7 and ja < 1e-6


@pytest.mark.parametrize(
    "angle",
    [
        0.0,
        1e-12,
        1e-7,
        so3.SERIES_THRESHOLD * (1 - 1e-9),
        so3.SERIES_THRESHOLD * (1 + 1e-9),
        3.0,
        math.pi - 1e-4,
        math.pi - 1e-9,
        math.pi,
    ],
)
def test_segments_near_0_and_180_degrees(rng, angle):
    """Every segment turns by `angle`; rates exact, C2, knots kept, on both sides of the series threshold."""
    n = 5
    times = np.arange(n, dtype=float)
    axes = rng.normal(size=(n - 1, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    R = [np.eye(3)]
    for a in axes:
        R.append(R[-1] @ so3.exp(angle * a))
    R = np.array(R)
    traj = OrientationSpline(times, R)
    np.testing.assert_allclose(np.linalg.norm(traj.segment_rotvecs, axis=1), angle, atol=1e-9)
    np.testing.assert_allclose(traj.sample(times).rotation, R, atol=1e-12)
    for err in _fd_errors(traj, _interior(times)):
        assert err < 1e-6
    jw, ja = _jumps(traj)
    assert jw < 1e-8 and ja < 1e-8


def test_constant_attitude_gives_zero_rates(rng):
    R = np.repeat(Rotation.random(random_state=rng).as_matrix()[None], 4, axis=0)
    for method in METHODS:
        s = OrientationSpline([0.0, 1.0, 1.5, 4.0], R, method=method).sample(np.linspace(0, 4, 50))
        np.testing.assert_allclose(s.rotation, np.broadcast_to(R[0], s.rotation.shape), atol=1e-15)
        for field in ("angular_velocity", "angular_acceleration", "angular_velocity_body"):
            np.testing.assert_array_equal(getattr(s, field), 0.0)


def test_repeated_waypoints_give_finite_rates(rng):
    times, R = _waypoints(rng, 4)
    R = np.concatenate([R[:2], R[1:2], R[2:]])  # waypoint 1 twice
    times = np.concatenate([times[:2], [times[1] + 0.5], times[2:] + 0.5])
    traj = OrientationSpline(times, R)
    s = traj.sample(np.linspace(times[0], times[-1], 200))
    assert np.isfinite(s.angular_velocity).all() and np.isfinite(s.angular_acceleration).all()
    np.testing.assert_allclose(traj.sample(times).rotation, R, atol=1e-12)
    assert _jumps(traj)[1] < 1e-8


# ---------------------------------------------------------------------------------------------------
# two orientations


@pytest.mark.parametrize("scaling", [CUBIC, QUINTIC], ids=lambda s: s.name)
@pytest.mark.parametrize("angle", [0.0, 1e-9, 0.7, 2.5, math.pi])
def test_two_orientation_closed_form(rng, scaling, angle):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    R0 = Rotation.random(random_state=rng).as_matrix()
    Rf = R0 @ so3.exp(angle * axis)
    T, t0 = 2.5, 1.0
    traj = AngleAxisTrajectory(R0, Rf, T, start_time=t0, time_scaling=scaling)
    t = np.linspace(t0, t0 + T, 41)
    s, ds, dds = scaling.evaluate((t - t0) / T)
    out = traj.sample(t)
    dx = traj.rotvec
    np.testing.assert_allclose(np.linalg.norm(dx), angle, atol=1e-9)
    np.testing.assert_allclose(out.rotation, R0 @ so3.exp(np.outer(s, dx)), atol=1e-15)
    np.testing.assert_allclose(out.angular_velocity_body, np.outer(ds / T, dx), atol=1e-15)
    np.testing.assert_allclose(out.angular_acceleration_body, np.outer(dds / T**2, dx), atol=1e-15)
    np.testing.assert_allclose(out.rotation[-1], Rf, atol=1e-12)
    np.testing.assert_allclose(out.angular_velocity[[0, -1]], 0.0, atol=1e-15)
    if angle > 0:  # constant axis: the world rate is always along R0 dx
        u = R0 @ dx / np.linalg.norm(dx)
        np.testing.assert_allclose(np.cross(out.angular_velocity, u), 0.0, atol=1e-13)
    for err in _fd_errors(traj, t[1:-1]):
        assert err < 1e-6


def test_spline_with_two_waypoints_is_the_cubic_two_orientation_trajectory(rng):
    R0, Rf = Rotation.random(2, random_state=rng).as_matrix()
    a = AngleAxisTrajectory(R0, Rf, 3.0, start_time=0.5)
    t = np.linspace(0.5, 3.5, 31)
    for method in METHODS:
        b = OrientationSpline([0.5, 3.5], [R0, Rf], method=method)
        sa, sb = a.sample(t), b.sample(t)
        for field in ("rotation", "angular_velocity", "angular_acceleration", "angular_acceleration_body"):
            np.testing.assert_allclose(getattr(sb, field), getattr(sa, field), atol=1e-13)


def test_two_orientations_half_turn_takes_the_deterministic_axis():
    Rf = so3.exp([0.0, 0.0, -math.pi])  # a half turn about -z is a half turn about +z
    traj = AngleAxisTrajectory(np.eye(3), Rf, 1.0)
    np.testing.assert_allclose(traj.axis, [0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(traj.angle, math.pi, atol=1e-12)
    assert traj.sample(0.5).angular_velocity[2] > 0


def test_two_orientations_take_the_short_way(rng):
    R0 = Rotation.random(random_state=rng).as_matrix()
    Rf = R0 @ so3.exp([0.0, 2 * math.pi - 0.5, 0.0])  # the short way is -0.5 about y
    traj = AngleAxisTrajectory(R0, Rf, 1.0)
    np.testing.assert_allclose(traj.rotvec, [0.0, -0.5, 0.0], atol=1e-12)


# ---------------------------------------------------------------------------------------------------
# construction routes, sampling contract, properties


def test_inputs_scipy_rotation_and_quaternions(rng):
    times, R = _waypoints(rng, 4)
    rot = Rotation.from_matrix(R)
    ref = OrientationSpline(times, R).sample(times[1] + 0.3)
    q = rot.as_quat()
    q[1] *= -1  # q and -q are the same waypoint
    wxyz = np.roll(rot.as_quat(), 1, axis=1)
    for traj in (
        OrientationSpline(times, rot),
        OrientationSpline.from_quaternions(times, q),
        OrientationSpline.from_quaternions(times, wxyz, scalar_first=True),
        planner.OrientationSpline(list(times), R.tolist()),
    ):
        s = traj.sample(times[1] + 0.3)
        np.testing.assert_allclose(s.rotation, ref.rotation, atol=1e-12)
        np.testing.assert_allclose(s.angular_acceleration, ref.angular_acceleration, atol=1e-10)


def test_sampling_contract(rng):
    times, R = _waypoints(rng, 4)
    traj = OrientationSpline(times, R)
    one = traj.sample(float(times[1]) + 0.1)
    assert (
        one.rotation.shape == (3, 3) and one.angular_velocity.shape == (3,) and one.quaternion.shape == (4,)
    )
    assert isinstance(one.time, float)
    many = traj(np.linspace(times[0], times[-1], 7))
    assert many.rotation.shape == (7, 3, 3) and many.angular_acceleration_body.shape == (7, 3)
    assert many.quaternion.shape == (7, 4) and len(many) == 7
    np.testing.assert_allclose(Rotation.from_quat(many.quaternion).as_matrix(), many.rotation, atol=1e-14)
    assert traj.sample(np.array([])).rotation.shape == (0, 3, 3)
    listed = traj.sample([times[0], times[1]])
    assert isinstance(listed.time, np.ndarray) and listed.time.shape == (2,)
    assert len(traj) == 4 and traj.duration == pytest.approx(times[-1] - times[0])
    assert traj.start_time == times[0] and traj.end_time == times[-1]
    assert traj.method == "exact" and "OrientationSpline(n=4" in repr(traj)
    assert traj.times.shape == (4,) and traj.rotations.shape == (4, 3, 3)
    with pytest.raises(ValueError):
        traj.times[0] = 1.0  # read-only views


@pytest.mark.parametrize("make", ["spline", "two"])
def test_outside_the_range(rng, make):
    times, R = _waypoints(rng, 3)
    traj = OrientationSpline(times, R) if make == "spline" else AngleAxisTrajectory(R[0], R[1], 2.0)
    t0 = traj.times[0]
    tN = traj.times[-1]
    with pytest.raises(InputError, match=r"time t = .* s is outside the trajectory's range \[0\.0, .*\] s"):
        traj.sample(tN + 0.1)
    with pytest.raises(InputError, match=r"time t\[1\] = -0\.5 s is outside"):
        traj.sample(np.array([0.0, -0.5]))
    with pytest.raises(InputError, match="is not finite"):
        traj.sample(np.nan)
    with pytest.raises(InputError, match=r"t\[0\] = nan is not finite"):
        traj.sample(np.array([np.nan, 0.0]))
    held = traj.sample(np.array([t0 - 1.0, tN + 1.0]), extrapolate="hold")
    np.testing.assert_allclose(held.rotation, traj.rotations[[0, -1]], atol=1e-15)
    np.testing.assert_array_equal(held.angular_velocity, 0.0)
    np.testing.assert_array_equal(held.angular_acceleration, 0.0)
    with pytest.raises(InputError, match="extrapolate must be None"):
        traj.sample(0.0, extrapolate="linear")


def test_hold_option_in_constructor(rng):
    times, R = _waypoints(rng, 3)
    traj = OrientationSpline(times, R, extrapolate="hold")
    np.testing.assert_allclose(traj.sample(times[-1] + 5.0).rotation, R[-1], atol=1e-15)
    with pytest.raises(InputError, match="outside"):
        traj.sample(times[-1] + 5.0, extrapolate=None)


def test_non_convergence_raises(rng):
    times, R = _waypoints(rng, 6, step=2.5)
    with pytest.raises(
        ConvergenceError,
        match=r"no C2 solution found \(Newton; 1 linear solves, the limit max_iterations=1\): the smallest "
        r"relative residual reached is .* > tol 1e-15, largest in the acceleration-continuity row of "
        r"waypoint \d",
    ) as info:
        OrientationSpline(times, R, max_iterations=1, tol=1e-15)
    assert info.value.iterations == 1 and info.value.residual > 1e-15


# ---------------------------------------------------------------------------------------------------
# bad input

GOOD_T = [0.0, 1.0, 2.0]


def _good_R():
    return Rotation.from_rotvec([[0, 0, 0], [0.3, 0, 0], [0.3, 0.4, 0]]).as_matrix()


def _bad(i, M):
    R = _good_R()
    R[i] = M
    return R


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (
            {"rotations": _bad(1, np.diag([1.0, 1.0, 1.01]))},
            r"rotations\[1\] is not a rotation matrix: max \|R\^T R - I\| = 0\.0201 exceeds the "
            r"tolerance 1e-06",
        ),
        ({"rotations": _bad(2, np.diag([1.0, 1.0, -1.0]))}, r"rotations\[2\] has det = -1: a reflection"),
        ({"rotations": _bad(0, np.full((3, 3), np.nan))}, r"rotations\[0\] contains NaN or inf"),
        ({"rotations": np.zeros((3, 3))}, r"rotations must have shape \(n, 3, 3\), got \(3, 3\)"),
        ({"rotations": _good_R()[:1], "times": [0.0]}, "needs at least 2 waypoints, got 1"),
        ({"times": [0.0, 1.0]}, "expected 3 times for 3 rotations, got 2"),
        ({"times": [0.0, 1.0, 1.0]}, r"strictly increasing: times\[2\] = 1\.0 <= times\[1\] = 1\.0"),
        ({"times": [0.0, np.inf, 2.0]}, r"times\[1\] = inf is not finite"),
        ({"times": [[0.0, 1.0, 2.0]]}, r"times must have shape \(n,\), got \(1, 3\)"),
        ({"method": "cubic"}, "unknown method 'cubic'; known: exact, linear"),
        ({"start_velocity": "free"}, "start_velocity must be a .3,. angular velocity"),
        ({"end_velocity": [1.0, 2.0]}, r"end_velocity must have shape \(3,\), got \(2,\)"),
        ({"end_velocity": [1.0, np.nan, 2.0]}, "end_velocity contains NaN or inf"),
        ({"extrapolate": "clamp"}, "extrapolate must be None"),
        ({"tol": 0.0}, "tol must be a finite float > 0"),
        ({"max_iterations": 0}, "max_iterations must be an int >= 1"),
    ],
)
def test_bad_spline_input(kwargs, match):
    args = {"times": GOOD_T, "rotations": _good_R(), **kwargs}
    times, rotations = args.pop("times"), args.pop("rotations")
    with pytest.raises(InputError, match=match) as info:
        OrientationSpline(times, rotations, **args)
    assert info.value.item


def test_single_scipy_rotation_is_refused():
    with pytest.raises(InputError, match="at least 2 waypoints, got a single Rotation"):
        OrientationSpline([0.0], Rotation.identity())


@pytest.mark.parametrize(
    ("q", "match"),
    [
        ([[0, 0, 0, 1], [0, 0, 0, 0]], r"quaternions\[1\] is zero"),
        ([[0, 0, 0, 1], [0, 0, 0, 1.1]], r"quaternions\[1\] has norm 1\.1, not 1"),
        ([[0, 0, np.nan, 1], [0, 0, 0, 1]], r"quaternions\[0\] contains NaN or inf"),
        ([[0, 0, 1], [0, 0, 1]], r"quaternions must have shape \(n, 4\), got \(2, 3\)"),
    ],
)
def test_bad_quaternions(q, match):
    with pytest.raises(InputError, match=match):
        OrientationSpline.from_quaternions([0.0, 1.0], q)


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        ((np.eye(3), np.eye(3), 0.0), {}, r"duration must be finite and > 0 s, got 0\.0"),
        ((np.eye(3), np.eye(3), float("nan")), {}, "duration must be finite"),
        ((np.eye(3), np.eye(2), 1.0), {}, r"end_rotation must be a \(3, 3\) rotation matrix"),
        ((np.diag([1.0, -1.0, 1.0]), np.eye(3), 1.0), {}, r"start_rotation has det = -1: a reflection"),
        ((Rotation.random(2), np.eye(3), 1.0), {}, "start_rotation must be a single rotation"),
        ((np.eye(3), np.eye(3), 1.0), {"time_scaling": "septic"}, "unknown time scaling 'septic'"),
        ((np.eye(3), np.eye(3), 1.0), {"start_time": np.inf}, "start_time must be a finite time"),
    ],
)
def test_bad_two_orientation_input(args, kwargs, match):
    with pytest.raises(InputError, match=match):
        AngleAxisTrajectory(*args, **kwargs)


def test_block_solvers_agree(rng):
    """The fused assembly + block-Thomas solve (both right-hand sides) equals the pivoted banded
    fallback on the stored blocks and the dense solve of the block-tridiagonal matrix."""
    from planner.trajectories.exact_rates import _solve_block_banded

    for ends in (None, np.zeros(3)):
        n = 7
        _, R = _waypoints(rng, n, step=2.0)
        h = rng.uniform(0.2, 2.0, n - 1)
        dx = so3.log(np.einsum("nji,njk->nik", R[:-1], R[1:]))
        system = er._System(dx, h, so3.right_jacobian(dx), so3.right_jacobian_inverse(dx), ends, ends)
        system.keep_blocks = True
        W = rng.normal(size=(n, 3))
        system.evaluate(W, 0.7, quad=True)
        X, Z = system.X.copy(), system.Z.copy()
        L, D, U = system.L, system.D, system.U
        np.testing.assert_allclose(_solve_block_banded(L, D, U, system.F), X, atol=1e-12)
        np.testing.assert_allclose(_solve_block_banded(L, D, U, system.Q), Z, atol=1e-12)
        A = np.zeros((3 * n, 3 * n))
        for k in range(n):
            A[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] = D[k]
            if k > 0:
                A[3 * k : 3 * k + 3, 3 * k - 3 : 3 * k] = L[k]
            if k < n - 1:
                A[3 * k : 3 * k + 3, 3 * k + 3 : 3 * k + 6] = U[k]
        np.testing.assert_allclose(A @ X.reshape(-1), system.F.reshape(-1), atol=1e-11)
        np.testing.assert_allclose(A @ Z.reshape(-1), system.Q.reshape(-1), atol=1e-11)
        # Q is the quadratic term: F_0 - F_1
        F = {}
        for s in (0.0, 1.0):
            system.evaluate(W, s, False)
            F[s] = system.F.copy()
        np.testing.assert_allclose(F[0.0] - F[1.0], system.Q, rtol=1e-12, atol=1e-12 * np.abs(F[0.0]).max())
        # the step without stored blocks is the same
        system.keep_blocks = False
        system.evaluate(W, 0.7, quad=True)
        np.testing.assert_array_equal(system.X, X)
        np.testing.assert_array_equal(system.Z, Z)


def test_readme_trajectories_example_output(capsys):
    """The README's example in the 'trajectories' section prints what the README says."""
    import pathlib
    import re

    readme = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme.split("<!-- section: trajectories -->")[1].split("<!-- /section: trajectories -->")[0]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    expected = re.search(r"```text\n(.*?)```", section, re.S).group(1)
    exec(compile(code, "README.md", "exec"), {})
    assert capsys.readouterr().out == expected


@pytest.mark.parametrize("ends", [(False, False), (True, True)], ids=["given", "natural"])
def test_newton_jacobian_against_finite_differences(rng, ends):
    """The blocks (L, D, U) of the exact system are -dF/dW (checked by central differences)."""
    from planner import _kernels

    n = 5
    _, R = _waypoints(rng, n, step=2.0)
    h = rng.uniform(0.2, 2.0, n - 1)
    dx = np.empty((n - 1, 3))
    Jr, Jinv, cf = np.empty((n - 1, 3, 3)), np.empty((n - 1, 3, 3)), np.empty((n - 1, 3))
    _kernels.segments(R, np.empty((n, _kernels.TABLE_WIDTH)), dx, Jr, Jinv, cf, 0, n, True)
    W = rng.normal(size=(n, 3))
    w_ends = rng.normal(size=(2, 3))
    mode = _kernels.SYSTEM_JACOBIAN | _kernels.SYSTEM_BLOCKS

    def F(Wc):
        out, Q, X = np.empty((3, n, 3))
        blocks = np.empty((3, n, 3, 3))
        _kernels.exact_system(
            Wc, dx, 1.0 / h, Jr, Jinv, cf, *ends, w_ends, 1.0, mode, out, Q, X, *blocks, np.empty((n, 3, 3)),
            np.empty((n, 3)), np.zeros((3, 12)),
        )  # fmt: skip
        return out, blocks

    _, (L, D, U) = F(W)
    G = np.zeros((3 * n, 3 * n))
    for k in range(n):
        G[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] = D[k]
        if k > 0:
            G[3 * k : 3 * k + 3, 3 * k - 3 : 3 * k] = L[k]
        if k < n - 1:
            G[3 * k : 3 * k + 3, 3 * k + 3 : 3 * k + 6] = U[k]
    eps = 1e-6
    G_fd = np.empty((3 * n, 3 * n))
    for i in range(3 * n):
        e = np.zeros(3 * n)
        e[i] = eps
        G_fd[:, i] = -(F(W + e.reshape(n, 3))[0] - F(W - e.reshape(n, 3))[0]).reshape(-1) / (2 * eps)
    np.testing.assert_allclose(G, G_fd, atol=1e-7)


@pytest.mark.parametrize("t", [0.7, np.array([0.1, 0.7, 1.9])])
def test_sample_arrays_are_read_only(t):
    """A sample's body rates and quaternion derive from its arrays: they cannot be edited under them."""
    rots = Rotation.from_rotvec([[0.0, 0.0, 0.0], [0.4, 0.1, 0.0], [0.0, 0.3, 0.2]]).as_matrix()
    s = OrientationSpline([0.0, 1.0, 2.0], rots).sample(t)
    for name in ("rotation", "angular_velocity", "angular_acceleration", "angular_velocity_body"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(s, name)[...] = 0.0
    with pytest.raises(AttributeError, match="read-only"):
        s.rotation = np.eye(3)
