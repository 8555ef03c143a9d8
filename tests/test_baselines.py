"""Slerp and roll-pitch-yaw baselines: exact rates, the same path as the angle-axis trajectory, RPY's
longer path, gimbal lock, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from planner.errors import InputError, LimitError, SingularityError
from planner.trajectories.baselines import (
    GIMBAL_TOLERANCE,
    RPYTrajectory,
    SlerpTrajectory,
    path_angle,
    rpy_rate_matrix,
)
from planner.trajectories.orientation import AngleAxisTrajectory

SCALINGS = ["cubic", "quintic", "linear"]
seeds = st.integers(0, 2**32 - 1)


def _pair(seed: int) -> tuple[np.ndarray, np.ndarray]:
    r = Rotation.random(2, random_state=seed).as_matrix()
    return r[0], r[1]


def _log(m: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(m).as_rotvec()


def _fd_rates(traj, t: np.ndarray, h: float = 1e-5):
    """Central differences on SO(3): world ``Log(R+ R-^T)/2h``, body ``Log(R-^T R+)/2h``, and the
    derivatives of the reported rates."""
    sp, sm = traj.sample(t + h), traj.sample(t - h)
    w = _log(np.einsum("mij,mkj->mik", sp.rotation, sm.rotation)) / (2 * h)
    wb = _log(np.einsum("mji,mjk->mik", sm.rotation, sp.rotation)) / (2 * h)
    a = (sp.angular_velocity - sm.angular_velocity) / (2 * h)
    ab = (sp.angular_velocity_body - sm.angular_velocity_body) / (2 * h)
    return w, wb, a, ab


def _interior(traj, m: int = 25) -> np.ndarray:
    t0, t1 = traj.times
    return np.linspace(t0, t1, m + 2)[1:-1]


@pytest.mark.parametrize("scaling", SCALINGS)
@pytest.mark.parametrize("cls", [SlerpTrajectory, RPYTrajectory])
def test_rates_equal_finite_differences(cls, scaling, rng):
    for _ in range(5):
        r0, rf = Rotation.random(2, random_state=rng).as_matrix()
        traj = cls(r0, rf, 1.7, start_time=0.3, time_scaling=scaling)
        t = _interior(traj)
        s = traj.sample(t)
        w, wb, a, ab = _fd_rates(traj, t)
        scale = 1.0 + np.abs(s.angular_velocity).max()
        np.testing.assert_allclose(s.angular_velocity, w, atol=1e-7 * scale)
        np.testing.assert_allclose(s.angular_velocity_body, wb, atol=1e-7 * scale)
        np.testing.assert_allclose(s.angular_acceleration, a, atol=1e-6 * scale)
        np.testing.assert_allclose(s.angular_acceleration_body, ab, atol=1e-6 * scale)
        np.testing.assert_allclose(
            np.einsum("mij,mj->mi", s.rotation, s.angular_velocity_body), s.angular_velocity, atol=1e-12
        )


@pytest.mark.parametrize("cls", [SlerpTrajectory, RPYTrajectory])
def test_ends_reproduced_and_at_rest(cls, rng):
    r0, rf = Rotation.random(2, random_state=rng).as_matrix()
    for scaling in ("cubic", "quintic"):
        traj = cls(r0, rf, 2.0, start_time=-1.0, time_scaling=scaling)
        s = traj.sample(np.array([-1.0, 1.0]))
        np.testing.assert_allclose(s.rotation[0], r0, atol=1e-12)
        np.testing.assert_allclose(s.rotation[1], rf, atol=1e-12)
        np.testing.assert_array_equal(s.angular_velocity, 0.0)
        if scaling == "quintic":
            np.testing.assert_allclose(s.angular_acceleration, 0.0, atol=1e-15)
    one = traj.sample(0.0)
    assert one.rotation.shape == (3, 3) and one.angular_velocity.shape == (3,) and one.time == 0.0


@settings(max_examples=30, deadline=None, derandomize=True)
@given(seed=seeds, scaling=st.sampled_from(["cubic", "quintic"]))
def test_slerp_traces_the_angle_axis_path(seed, scaling):
    """The same s(t): slerp on quaternions and R0 Exp(s Log(R0^T Rf)) are the same trajectory."""
    r0, rf = _pair(seed)
    a = SlerpTrajectory(r0, rf, 1.3, time_scaling=scaling)
    b = AngleAxisTrajectory(r0, rf, 1.3, time_scaling=scaling)
    t = np.linspace(0.0, 1.3, 41)
    sa, sb = a.sample(t), b.sample(t)
    np.testing.assert_allclose(sa.rotation, sb.rotation, atol=1e-12)
    np.testing.assert_allclose(sa.angular_velocity, sb.angular_velocity, atol=1e-12)
    np.testing.assert_allclose(sa.angular_acceleration, sb.angular_acceleration, atol=1e-12)
    np.testing.assert_allclose(sa.angular_velocity_body, sb.angular_velocity_body, atol=1e-12)


@pytest.mark.parametrize("angle", [1e-9, 1e-6, 0.3, math.pi - 1e-3, math.pi - 1e-7])
def test_slerp_near_zero_and_half_turn(angle, rng):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    r0 = Rotation.random(random_state=rng)
    rf = r0 * Rotation.from_rotvec(angle * axis)
    traj = SlerpTrajectory(r0, rf, 1.0)
    assert traj.angle == pytest.approx(angle, rel=1e-6)
    t = np.linspace(0, 1, 11)
    s = traj.sample(t)
    ref = Slerp([0.0, 1.0], Rotation.concatenate([r0, rf]))(3 * t**2 - 2 * t**3)
    np.testing.assert_allclose(s.rotation, ref.as_matrix(), atol=1e-9)
    # fixed axis: the world rate is parallel to R0 axis at every time
    np.testing.assert_allclose(np.cross(s.angular_velocity, r0.apply(axis)), 0.0, atol=1e-12)
    assert np.all(np.isfinite(s.angular_acceleration))


def test_slerp_equal_orientations_is_constant(rng):
    r = Rotation.random(random_state=rng).as_matrix()
    s = SlerpTrajectory(r, r, 1.0).sample(np.linspace(0, 1, 5))
    np.testing.assert_allclose(s.rotation, np.broadcast_to(r, (5, 3, 3)), atol=1e-15)
    np.testing.assert_array_equal(s.angular_velocity, 0.0)
    np.testing.assert_array_equal(s.angular_acceleration, 0.0)


@settings(max_examples=20, deadline=None, derandomize=True)
@given(seed=seeds)
def test_long_way_goes_round_the_other_side(seed):
    r0, rf = _pair(seed)
    short = SlerpTrajectory(r0, rf, 1.0)
    long = SlerpTrajectory(r0, rf, 1.0, long_way=True)
    assert long.angle == pytest.approx(2 * math.pi - short.angle, abs=1e-12)
    np.testing.assert_allclose(long.sample(1.0).rotation, rf, atol=1e-12)
    # same axis, opposite direction
    np.testing.assert_allclose(
        long.rotation_vector / long.angle, -short.rotation_vector / short.angle, atol=1e-9
    )
    assert path_angle(long) == pytest.approx(long.angle, rel=1e-5)
    t = np.linspace(0.05, 0.95, 7)
    w, _, _, _ = _fd_rates(long, t)
    np.testing.assert_allclose(long.sample(t).angular_velocity, w, atol=1e-6)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(seed=seeds)
def test_rpy_path_is_not_shorter_than_slerp(seed):
    r0, rf = _pair(seed)
    slerp = SlerpTrajectory(r0, rf, 1.0)
    rpy = RPYTrajectory(r0, rf, 1.0)
    assert path_angle(slerp) == pytest.approx(slerp.angle, rel=1e-5)
    assert path_angle(rpy) >= slerp.angle * (1 - 1e-5)


def test_rpy_is_longer_on_a_generic_pair_and_equal_on_one_axis():
    r0 = Rotation.from_euler("xyz", [0.0, 0.0, 0.0])
    rf = Rotation.from_euler("xyz", [1.2, 0.9, -1.0])
    slerp, rpy = SlerpTrajectory(r0, rf, 1.0), RPYTrajectory(r0, rf, 1.0)
    assert path_angle(rpy) > 1.02 * path_angle(slerp)  # measured: 2.059 vs 2.014 rad
    yaw_only = Rotation.from_euler("xyz", [0.0, 0.0, 1.0])
    a, b = SlerpTrajectory(r0, yaw_only, 1.0), RPYTrajectory(r0, yaw_only, 1.0)
    t = np.linspace(0, 1, 9)
    np.testing.assert_allclose(a.sample(t).rotation, b.sample(t).rotation, atol=1e-12)


def test_rpy_convention_and_rate_matrix():
    rpy = np.array([0.3, -0.4, 1.1])
    traj = RPYTrajectory.from_rpy(rpy, rpy + np.array([0.1, 0.2, 0.3]), 1.0)
    rx, ry, rz = (Rotation.from_rotvec(v * e).as_matrix() for v, e in zip(rpy, np.eye(3), strict=True))
    np.testing.assert_allclose(traj.sample(0.0).rotation, rz @ ry @ rx, atol=1e-15)
    # E's columns: world x rotated by Rz Ry, world y rotated by Rz, world z
    e = rpy_rate_matrix(rpy)
    np.testing.assert_allclose(e[:, 0], rz @ ry @ [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(e[:, 1], rz @ [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(e[:, 2], [0, 0, 1], atol=1e-15)


@pytest.mark.parametrize(("wrap", "angle_deg"), [(True, 20.0), (False, 340.0)])
def test_rpy_wrap(wrap, angle_deg):
    r0 = Rotation.from_euler("xyz", [0, 0, 170], degrees=True)
    rf = Rotation.from_euler("xyz", [0, 0, -170], degrees=True)
    traj = RPYTrajectory(r0, rf, 1.0, wrap=wrap)
    assert path_angle(traj) == pytest.approx(math.radians(angle_deg), rel=1e-5)
    np.testing.assert_allclose(traj.sample(1.0).rotation, rf.as_matrix(), atol=1e-12)


@pytest.mark.parametrize("which", [0, 1])
def test_rpy_gimbal_lock_names_the_waypoint(which):
    ok = Rotation.from_euler("xyz", [0.1, 0.2, 0.3])
    near = Rotation.from_euler("xyz", [0.1, math.pi / 2 - 0.5 * GIMBAL_TOLERANCE, 0.3])
    ends = [ok, ok]
    ends[which] = near
    name = "start" if which == 0 else "end"
    with pytest.raises(SingularityError, match=rf"waypoint {which} \({name}\) is at gimbal lock") as info:
        RPYTrajectory(*ends, 1.0)
    assert info.value.item == f"waypoint {which}"
    with pytest.raises(SingularityError, match=rf"waypoint {which} \({name}\) is at gimbal lock"):
        RPYTrajectory.from_rpy(*[[0, -math.pi / 2, 0] if k == which else [0, 0, 0] for k in (0, 1)], 1.0)
    # just outside the tolerance is fine, and its rates are still exact
    fine = [ok, ok]
    fine[which] = Rotation.from_euler("xyz", [0.1, -(math.pi / 2 - 2 * GIMBAL_TOLERANCE), 0.3])
    traj = RPYTrajectory(*fine, 1.0)
    t = np.linspace(0.1, 0.9, 5)
    w, _, _, _ = _fd_rates(traj, t, h=1e-6)
    np.testing.assert_allclose(traj.sample(t).angular_velocity, w, atol=1e-6)


def test_extrapolate_hold():
    r0, rf = np.eye(3), Rotation.from_rotvec([0, 0, 1.0]).as_matrix()
    for cls in (SlerpTrajectory, RPYTrajectory):
        traj = cls(r0, rf, 1.0, extrapolate="hold")
        s = traj.sample(np.array([-1.0, 2.0]))
        np.testing.assert_allclose(s.rotation, [r0, rf], atol=1e-15)
        np.testing.assert_array_equal(s.angular_velocity, 0.0)
        lin = cls(r0, rf, 1.0, time_scaling="linear")
        assert np.all(lin.sample(2.0, extrapolate="hold").angular_velocity == 0.0)
        with pytest.raises(InputError, match=r"sample time 2\.0 is outside the trajectory \[0\.0, 1\.0\] s"):
            lin.sample(2.0)


BAD = [
    (
        lambda: SlerpTrajectory(np.eye(3) * 1.01, np.eye(3), 1.0),
        InputError,
        r"start_rotation is not a rotation matrix: max \|R\^T R - I\|",
    ),
    (
        lambda: SlerpTrajectory(np.eye(3), -np.eye(3), 1.0),
        InputError,
        r"end_rotation has det = -1: a reflection",
    ),
    (
        lambda: SlerpTrajectory(np.eye(3), np.full((3, 3), np.nan), 1.0),
        InputError,
        r"end_rotation contains NaN or inf",
    ),
    (
        lambda: SlerpTrajectory(np.eye(2), np.eye(3), 1.0),
        InputError,
        r"start_rotation must be a \(3, 3\) rotation matrix, got shape \(2, 2\)",
    ),
    (lambda: SlerpTrajectory(Rotation.random(2, random_state=1), np.eye(3), 1.0), InputError, r"single"),
    (lambda: SlerpTrajectory(np.eye(3), np.eye(3), 0.0), LimitError, r"duration must be finite and > 0"),
    (lambda: SlerpTrajectory(np.eye(3), np.eye(3), math.inf), LimitError, r"duration must be finite"),
    (lambda: SlerpTrajectory(np.eye(3), np.eye(3), "1"), LimitError, r"duration must be a number"),
    (lambda: SlerpTrajectory(np.eye(3), np.eye(3), 1.0, start_time=math.nan), InputError, r"start_time"),
    (lambda: SlerpTrajectory(np.eye(3), np.eye(3), 1.0, time_scaling="cosine"), InputError, r"unknown time"),
    (lambda: SlerpTrajectory(np.eye(3), np.eye(3), 1.0, long_way=True), InputError, r"full turn"),
    (lambda: SlerpTrajectory(np.eye(3), np.eye(3), 1.0, extrapolate="clamp"), InputError, r"extrapolate"),
    (lambda: RPYTrajectory.from_rpy([0, 0], [0, 0, 0], 1.0), InputError, r"start_rpy: expected 3 finite"),
    (lambda: RPYTrajectory.from_rpy([0, 0, 0], [0, np.nan, 0], 1.0), InputError, r"end_rpy"),
    (lambda: RPYTrajectory(np.eye(3), np.eye(3), 1.0, gimbal_tolerance=-1), LimitError, r"gimbal_tolerance"),
    (lambda: SlerpTrajectory(np.eye(3), np.eye(3), 1.0).sample(np.nan), InputError, r"not finite"),
    (lambda: SlerpTrajectory(np.eye(3), np.eye(3), 1.0).sample(np.zeros((2, 2))), InputError, r"shape"),
    (lambda: path_angle(SlerpTrajectory(np.eye(3), np.eye(3), 1.0), num=1), InputError, r"num"),
]


@pytest.mark.parametrize(("make", "error", "match"), BAD)
def test_bad_input(make, error, match):
    with pytest.raises(error, match=match):
        make()


@pytest.mark.parametrize("seed", range(6))
def test_slerp_takes_the_deterministic_axis_at_a_half_turn(seed):
    """At exactly 180 degrees both ways are shortest; slerp must take the same one as AngleAxisTrajectory
    (so3.log's axis, largest component positive), so 'same s(t), same path' holds there too."""
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    r0 = Rotation.random(random_state=seed).as_matrix()
    rf = r0 @ Rotation.from_rotvec(np.pi * axis).as_matrix()
    slerp, angle_axis = SlerpTrajectory(r0, rf, 1.0), AngleAxisTrajectory(r0, rf, 1.0)
    np.testing.assert_allclose(slerp.rotation_vector, angle_axis.rotvec, atol=1e-9)
    t = np.linspace(0.0, 1.0, 11)
    np.testing.assert_allclose(slerp.sample(t).rotation, angle_axis.sample(t).rotation, atol=1e-9)


@pytest.mark.parametrize(
    "angle",
    [1e-13, 1.9e-12, 2.1e-12, 1e-11, math.pi - 1e-9, math.pi - 1e-10, math.pi - 1e-11, math.pi],
    ids=["1e-13", "below-2e-12", "above-2e-12", "1e-11", "pi-1e-9", "pi-1e-10", "pi-1e-11", "pi"],
)
def test_slerp_on_both_sides_of_its_thresholds(angle, rng):
    """Both sides of slerp's small-angle switch (sin(alpha) = 1e-12, a rotation of 2e-12 rad) and of
    the half-turn tolerance (|q0 . qf| = 1e-10, pi - 2e-10 rad): the attitude is R0 Exp(s phi) by the
    independent closed form, phi is the rotation (up to its sign at a half turn), all rates finite."""
    from planner.trajectories import so3

    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    r0 = Rotation.random(random_state=rng).as_matrix()
    rf = r0 @ so3.exp(angle * axis)
    traj = SlerpTrajectory(r0, rf, 2.0, time_scaling="quintic")
    phi = traj.rotation_vector
    assert np.linalg.norm(phi) == pytest.approx(angle, rel=1e-6, abs=1e-15)
    assert abs(abs(float(phi @ axis)) - angle) <= 1e-6 * angle + 1e-15
    t = np.linspace(0.0, 2.0, 9)
    s = traj.sample(t)
    tau = t / 2.0
    expected = r0 @ so3.exp(np.outer(10 * tau**3 - 15 * tau**4 + 6 * tau**5, phi))
    np.testing.assert_allclose(s.rotation, expected, atol=1e-12)
    np.testing.assert_allclose(s.rotation[-1], rf, atol=1e-9)
    assert all(np.isfinite(a).all() for a in (s.angular_velocity, s.angular_acceleration))
