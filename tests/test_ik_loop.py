"""The edges of the tracking loop: time relative to the start, the last tick at the reference's end,
runs that do not leak into each other, the held position's priority, and the memory of a long run."""

from __future__ import annotations

import tracemalloc
from types import SimpleNamespace as NS

import numpy as np
import pinocchio as pin
import pytest

from planner.errors import InputError
from planner.ik import DifferentialIK
from planner.trajectories.orientation import OrientationSpline
from planner.validation.result import TrackingResult
from planner.validation.tracking import tick_times, track

DT = 1e-3


@pytest.fixture(scope="module")
def home(ur5):
    return DifferentialIK(ur5).tool_pose(ur5.q_home)


class Turn:
    """A constant-rate turn about the world z axis from ``R0``, over ``[t0, t0 + duration]``
    (batched ``sample``; rotation from the time since the start, so a large ``t0`` loses nothing here)."""

    def __init__(self, R0, t0, duration, rate=0.2):
        self.R0, self.start_time, self.end_time, self.rate = R0, t0, t0 + duration, rate

    def sample(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        ang = self.rate * (t - self.start_time)
        R = np.array([pin.exp3(np.array([0.0, 0.0, a])) @ self.R0 for a in ang])
        w = np.tile([0.0, 0.0, self.rate], (len(t), 1))
        return NS(rotation=R, angular_velocity=w, angular_acceleration=np.zeros_like(w))


@pytest.mark.parametrize("t0", [0.0, 1.7e9])  # 1.7e9 s: a Unix time stamp
def test_the_loop_runs_in_time_relative_to_the_start(ur5, home, t0):
    run = track(ur5, Turn(home[0], t0, 2.0), q0=ur5.q_home)
    assert len(run) == 2001 and len(np.unique(run.t)) == 2001
    np.testing.assert_allclose(np.diff(run.t), DT, atol=1e-6)
    ref = track(ur5, Turn(home[0], 0.0, 2.0), q0=ur5.q_home)
    np.testing.assert_allclose(run.q, ref.q, atol=1e-9)  # the loop itself does not see t0


def test_a_start_time_too_large_for_the_tick_is_refused(ur5, home):
    with pytest.raises(InputError, match=r"the reference starts at t = 1e\+13 s, where float64 times are "
                       r"0.00195 s apart: ticks of dt = 0.001 s cannot be told apart"):  # fmt: skip
        track(ur5, Turn(home[0], 1e13, 2.0), q0=ur5.q_home)
    assert len(tick_times(1e13, 1e13 + 20.0, 5.0)) == 5  # a coarser tick is fine there


@pytest.mark.parametrize("duration", [1.0005, 0.3337])
def test_the_last_tick_ends_at_the_end_of_the_reference(ur5, home, duration):
    R0, _ = home
    spline = OrientationSpline([0.0, duration], np.array([R0, pin.exp3(np.array([0.0, 0.0, 0.1])) @ R0]))
    run = track(ur5, spline, q0=ur5.q_home)
    whole = int(np.floor(duration / DT + 1e-9))
    assert len(run) == whole + 2 and run.t[-1] == duration
    last = duration - whole * DT
    np.testing.assert_allclose(run.q[-1], run.q[-2] + run.v[-2] * last, atol=1e-15)
    R_end = spline.sample(duration).rotation
    np.testing.assert_array_equal(run.reference_rotation[-1], R_end)
    assert run.summary()["passed"] and run.orientation_error[-1] < 1e-6


def test_a_second_run_of_step_holds_its_own_start(ur5, home):
    """The held position is latched again when a step does not continue the previous one."""
    R0, _ = home
    still = NS(rotation=R0, angular_velocity=np.zeros(3))
    ik = DifferentialIK(ur5)
    q = np.array(ur5.q_home)
    v = np.zeros(6)
    for _ in range(5):  # run 1
        v = ik.step(q, v, still, DT)
        q = q + v * DT
    first = ik.hold_position
    q2 = np.array(ur5.q_home)
    q2[0] += 0.3  # the second run starts elsewhere, from rest
    ik.step(q2, np.zeros(6), still, DT)
    np.testing.assert_allclose(ik.hold_position, ik.tool_pose(q2)[1], atol=1e-12)
    assert np.linalg.norm(ik.hold_position - first) > 0.1
    # while the steps continue each other, the hold stays
    held = ik.hold_position
    v = ik.step(q2, np.zeros(6), still, DT)
    ik.step(q2 + v * DT, v, still, DT)
    np.testing.assert_array_equal(ik.hold_position, held)


def test_under_saturation_the_held_position_wins_over_the_attitude(ur5, home):
    """Attitudes far too fast for the joints: the held position stays within 1e-4 m (it gave up
    0.28 m when weighted like the attitude), the attitude falls behind."""
    R0, _ = home
    rotvecs = [[0, 0, 0], [0.35, 0, 0.1], [0, 0.4, 0.35], [-0.3, -0.1, -0.35], [0, 0, 0]]
    fast = OrientationSpline(np.linspace(0.0, 1.0, 5), np.array([pin.exp3(np.array(w, float)) @ R0
                                                                 for w in rotvecs]))  # fmt: skip
    held = track(ur5, fast, q0=ur5.q_home).summary()
    equal = track(ur5, fast, q0=ur5.q_home, hold_priority=1.0).summary()
    assert held["position_error_max"] < 1e-4 < 0.05 < equal["position_error_max"]
    assert held["orientation_error_max"] > 0.1 and held["joint_acceleration_limits_ok"]


def test_a_wrist_at_its_position_limit_is_the_reason_named(ur5, home, tmp_path):
    """Wrist 3 starts 0.05 rad below its upper limit and the reference turns the tool about its axis:
    the reason names wrist 3's position limit (from the solver's active set)."""
    q0 = np.array(ur5.q_home)
    q0[5] = ur5.position_upper[5] - 0.05
    R0, _ = DifferentialIK(ur5).tool_pose(q0)
    axis = R0[:, 2]  # the tool z axis: wrist 3's axis on the UR5
    sign = 1.0
    spline = OrientationSpline([0.0, 1.0], np.array([R0, pin.exp3(sign * 0.5 * axis) @ R0]))
    run = track(ur5, spline, q0=q0)
    if not np.any(run.q[:, 5] > q0[5] + 0.01):  # the turn went the other way: turn the other way round
        spline = OrientationSpline([0.0, 1.0], np.array([R0, pin.exp3(-0.5 * axis) @ R0]))
        run = track(ur5, spline, q0=q0)
    s = run.summary()
    assert not s["passed"] and s["joint_position_limits_ok"]
    named = [r for r in s["reasons"] if r.startswith("joint position limit binding: joint 'wrist_3_joint'")]
    assert len(named) == 1, s["reasons"]
    assert ("wrist_3_joint", "position") in run.binding_ticks()
    back = TrackingResult.load(run.save(tmp_path))  # the binding record is saved with the run
    np.testing.assert_array_equal(back.binding, run.binding)
    assert back.summary()["reasons"] == s["reasons"]


def test_a_long_run_peaks_below_0_6_kB_per_tick(ur5, home):
    R0, _ = home
    n = 50_000
    spline = OrientationSpline(np.linspace(0.0, (n - 1) * DT, 3),
                               np.array([R0, pin.exp3(np.array([0.2, 0.0, 0.1])) @ R0, R0]))  # fmt: skip
    track(ur5, spline, q0=ur5.q_home, duration=0.01)
    tracemalloc.start()
    try:
        run = track(ur5, spline, q0=ur5.q_home)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(run) == n and peak / n < 600, peak / n
