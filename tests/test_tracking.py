"""Closed-loop tracking: limits held, tolerances reached, singular and unreachable references reported,
orientation-only mode, latency and noise, duck-typed references, save/load, and every bad input."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace as NS

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.errors import InputError, LimitError, QPSolveError
from planner.ik import DifferentialIK
from planner.trajectories.orientation import OrientationSpline
from planner.trajectories.pose import PoseTrajectory
from planner.validation.result import Tolerances, TrackingResult
from planner.validation.tracking import track


class JointPathReference:
    """The tool pose along a smooth joint path ``q(t) = q_a + s(t) (q_b - q_a)`` (cubic ``s``): a
    reference that is exactly reachable, with the exact tool rates, through any posture we like."""

    def __init__(self, robot, q_a, q_b, duration):
        self.robot, self.q_a, self.q_b = robot, np.asarray(q_a, float), np.asarray(q_b, float)
        self.times = np.array([0.0, duration])
        self._data = robot.model.createData()

    def sample(self, t):  # scalar times only: the tracker falls back to one call per tick
        T = self.times[-1]
        u = float(t) / T
        s, ds = 3 * u * u - 2 * u**3, (6 * u - 6 * u * u) / T
        q = self.q_a + s * (self.q_b - self.q_a)
        J = pin.computeFrameJacobian(self.robot.model, self._data, q, self.robot.tool_frame_id,
                                     pin.LOCAL_WORLD_ALIGNED)  # fmt: skip
        twist = J @ (ds * (self.q_b - self.q_a))
        M = self._data.oMf[self.robot.tool_frame_id]
        return NS(rotation=M.rotation.copy(), angular_velocity=twist[3:], position=M.translation.copy(),
                  linear_velocity=twist[:3])  # fmt: skip


@pytest.fixture(scope="module")
def home_pose(ur5):
    return DifferentialIK(ur5).tool_pose(ur5.q_home)


@pytest.fixture(scope="module")
def spline(home_pose):
    """Four attitudes 17-29 degrees apart around the home tool attitude, over 3 s."""
    R0, _ = home_pose
    rotvecs = [[0, 0, 0], [0.3, -0.2, 0.1], [-0.1, 0.35, 0.25], [0.0, 0.1, -0.3]]
    return OrientationSpline([0.0, 1.0, 2.0, 3.0], np.array([pin.exp3(np.array(w)) @ R0 for w in rotvecs]))


@pytest.fixture(scope="module")
def tracked(ur5, spline):
    return track(ur5, spline)


def test_tracking_a_spline_holds_the_limits_and_reaches_the_tolerances(tracked):
    s = tracked.summary()
    assert s["passed"], s["reasons"]
    assert s["orientation_error_max"] < 1e-6 and s["position_error_max"] < 1e-6
    assert s["joint_position_limits_ok"] and s["joint_velocity_limits_ok"]
    assert s["joint_acceleration_limits_ok"]
    assert s["fallbacks"] == 0 and s["initial_orientation_error"] < 1e-9
    assert 0 < s["solve_time_median"] <= s["solve_time_p99"]
    assert s["angular_velocity_error_max"] < 2e-3  # the feed-forward is followed


@settings(max_examples=8, deadline=None, derandomize=True)
@given(rotvecs=st.lists(st.lists(st.floats(-0.25, 0.25), min_size=3, max_size=3), min_size=2, max_size=3))
def test_random_attitude_splines_are_tracked_within_limits(ur5, home_pose, rotvecs):
    R0, _ = home_pose
    rotations = [R0] + [pin.exp3(np.array(w)) @ R0 for w in rotvecs]
    spline = OrientationSpline(1.5 * np.arange(len(rotations)), np.array(rotations))
    s = track(ur5, spline, solver="daqp").summary()
    assert s["passed"], s["reasons"]
    assert s["orientation_error_max"] < 1e-6 and s["position_error_max"] < 1e-6
    assert s["joint_velocity_limits_ok"] and s["joint_acceleration_limits_ok"]


def test_result_arrays_and_names(tracked, ur5):
    n = len(tracked)
    assert n == 3001 and tracked.t[0] == 0.0 and tracked.t[-1] == pytest.approx(3.0)
    shapes = {
        "q": (n, 6), "v": (n, 6), "rotation": (n, 3, 3), "position": (n, 3),
        "reference_rotation": (n, 3, 3), "reference_position": (n, 3), "orientation_error": (n,),
        "position_error": (n,), "angular_velocity": (n, 3), "reference_angular_velocity": (n, 3),
        "angular_velocity_error": (n,), "manipulability": (n,), "solve_time": (n,), "fallback": (n,),
    }  # fmt: skip
    for name, shape in shapes.items():
        assert getattr(tracked, name).shape == shape, name
        assert not getattr(tracked, name).flags.writeable, name
    assert (tracked.robot_name, tracked.tool_frame, tracked.solver) == ("ur5", "tool0", "box")
    assert tracked.position_mode == "hold"
    # the recorded attitude error is the geodesic angle between the recorded rotations
    k = 1234
    R, R_ref = tracked.rotation[k], tracked.reference_rotation[k]
    assert tracked.orientation_error[k] == pytest.approx(np.linalg.norm(pin.log3(R.T @ R_ref)), abs=1e-15)
    # and the recorded pose is the forward kinematics of the recorded q
    R_fk, p_fk = DifferentialIK(ur5).tool_pose(tracked.q[k])
    np.testing.assert_allclose(R, R_fk, atol=1e-14)
    np.testing.assert_allclose(tracked.position[k], p_fk, atol=1e-14)


@pytest.mark.parametrize("solver", ["osqp", "daqp", "quadprog"])
def test_backends_agree(ur5, spline, tracked, solver):
    other = track(ur5, spline, solver=solver, duration=0.5)
    n = len(other)
    np.testing.assert_allclose(other.q, tracked.q[:n], atol=1e-9)


def test_acceleration_limit_holds_on_a_reference_asking_for_more(ur5, home_pose):
    R0, _ = home_pose
    fast = OrientationSpline([0.0, 0.15], np.array([R0, pin.exp3(np.array([0.0, 0.0, 1.0])) @ R0]))
    result = track(ur5, fast, q0=ur5.q_home)
    s = result.summary()
    assert s["joint_acceleration_limits_ok"] and s["joint_velocity_limits_ok"]
    assert s["acceleration_limit_usage"] == pytest.approx(1.0, abs=1e-9)  # the limit is what binds
    acc = np.abs(result.joint_acceleration()) / ur5.acceleration_limit
    assert acc.max() <= 1 + 1e-9
    assert not s["passed"] and any("orientation error" in r for r in s["reasons"])
    assert s["fallbacks"] == 0


def test_position_limit_holds_when_the_reference_asks_to_cross_it(ur5, home_pose):
    """The elbow's upper limit is put just above home; the reference needs the elbow to go past it."""
    upper = np.array(ur5.position_upper)
    upper[2] = ur5.q_home[2] + 0.05
    tight = dataclasses.replace(ur5, position_upper=upper)
    q_b = np.array(ur5.q_home)
    q_b[2] += 0.4
    result = track(tight, JointPathReference(ur5, ur5.q_home, q_b, 1.0), q0=ur5.q_home)
    s = result.summary()
    assert s["joint_position_limits_ok"] and s["joint_acceleration_limits_ok"]
    assert result.q[:, 2].max() <= upper[2] + 1e-12
    assert result.q[:, 2].max() > upper[2] - 1e-3  # it went right up to the limit
    assert not s["passed"] and s["fallbacks"] == 0


def test_a_wrist_singular_pass_is_survived_and_reported(ur5):
    q_a = np.array(ur5.q_home)
    q_a[4] = -0.4
    q_b = q_a.copy()
    q_b[4], q_b[3] = 0.4, q_a[3] + 0.3  # wrist 2 through zero: wrist 1 and 3 axes align
    result = track(ur5, JointPathReference(ur5, q_a, q_b, 2.0), q0=q_a)
    s = result.summary()
    for name in ("q", "v", "rotation", "position", "orientation_error", "manipulability"):
        assert np.all(np.isfinite(getattr(result, name))), name
    assert s["min_manipulability"] < 1e-4
    assert not s["passed"]
    assert any(r.startswith("singular pass: manipulability") for r in s["reasons"])
    assert s["joint_velocity_limits_ok"] and s["joint_acceleration_limits_ok"] and s["fallbacks"] == 0
    assert s["orientation_error_max"] < 1e-2  # damped, it still tracks through


def test_unreachable_reference_is_reported_not_raised(ur5, home_pose):
    R0, _ = home_pose
    far = NS(duration=0.5, sample=lambda t: NS(rotation=R0, angular_velocity=np.zeros(3),
                                              position=np.array([2.0, 0.0, 0.3])))  # fmt: skip
    result = track(ur5, far)
    s = result.summary()
    assert np.all(np.isfinite(result.q))
    assert not s["passed"]
    assert any(r.startswith("initial pose unreachable") for r in s["reasons"])
    assert any(r.startswith("position error max") for r in s["reasons"])


def test_orientation_only_leaves_the_position_free(ur5, spline, tracked):
    free = track(ur5, spline, position="free")
    s = free.summary()
    assert s["passed"], s["reasons"]
    assert free.position_mode == "free" and not free.position_tracked
    assert s["orientation_error_max"] < 1e-4
    moved = np.linalg.norm(free.position - free.position[0], axis=1).max()
    held = np.linalg.norm(tracked.position - tracked.position[0], axis=1).max()
    assert moved > 0.05 and held < 1e-4
    # the free run's joint motion is smaller: it need not hold the tool in place
    assert np.abs(np.diff(free.q, axis=0)).sum() < np.abs(np.diff(tracked.q, axis=0)).sum()


def test_following_a_pose_trajectory(ur5, home_pose):
    R0, p0 = home_pose
    rotations = np.array([R0, pin.exp3(np.array([0.2, 0.0, 0.2])) @ R0, R0])
    positions = p0 + np.array([[0.0, 0.0, 0.0], [0.05, -0.05, 0.05], [0.0, 0.05, 0.0]])
    pose = PoseTrajectory.from_waypoints([0.0, 1.0, 2.0], rotations, positions)
    result = track(ur5, pose)
    s = result.summary()
    assert result.position_mode == "follow"
    assert s["passed"], s["reasons"]
    np.testing.assert_allclose(result.reference_position[-1], positions[-1], atol=1e-12)
    assert s["position_error_max"] < 1e-4


def test_seven_joint_arm_uses_the_posture_in_its_null_space():
    """Panda started off its home posture along the Jacobian's null space, holding the tool still:
    the posture term brings the elbow back (about exp(-k_q t)) without moving the tool."""
    import robots

    panda = robots.load("panda")
    data = panda.model.createData()
    J = pin.computeFrameJacobian(panda.model, data, panda.q_home, panda.tool_frame_id,
                                 pin.LOCAL_WORLD_ALIGNED)  # fmt: skip
    null = np.linalg.svd(J)[2][-1]
    q0 = panda.q_home + 0.2 * null
    R0, _ = DifferentialIK(panda).tool_pose(q0)
    still = NS(duration=2.0, sample=lambda t: NS(rotation=R0, angular_velocity=np.zeros(3)))
    result = track(panda, still, q0=q0)
    s = result.summary()
    assert s["passed"], s["reasons"]
    assert s["orientation_error_max"] < 1e-6 and s["position_error_max"] < 1e-6
    offset = np.linalg.norm(result.q - panda.q_home, axis=1)
    assert offset[-1] < 0.2 * offset[0]  # exp(-2) = 0.14, plus what the held pose cannot give back
    daqp = track(panda, still, q0=q0, solver="daqp", duration=0.5)
    np.testing.assert_allclose(result.q[: len(daqp)], daqp.q, atol=1e-9)  # OSQP as exact as DAQP here


def test_q0_none_starts_on_the_reference(ur5, home_pose):
    R0, _ = home_pose
    R_start = pin.exp3(np.array([0.4, -0.3, 0.3])) @ R0
    hold = NS(duration=2.0, sample=lambda t: NS(rotation=R_start, angular_velocity=np.zeros(3)))
    result = track(ur5, hold)
    assert result.initial_orientation_error < 1e-9 and result.passed
    started_off = track(ur5, hold, q0=ur5.q_home)
    assert started_off.initial_orientation_error == pytest.approx(np.linalg.norm([0.4, -0.3, 0.3]), rel=1e-9)
    s = started_off.summary(Tolerances(settle_time=1.5))
    assert s["orientation_error_max"] < 1e-3 < s["initial_orientation_error"]


@pytest.mark.parametrize("latency, noise", [(1, 0.0), (0, 1e-5), (2, 1e-5)])
def test_latency_and_noise_still_pass(ur5, spline, latency, noise):
    result = track(ur5, spline, latency=latency, noise_std=noise, duration=1.0)
    s = result.summary()
    assert s["passed"], s["reasons"]
    if latency:
        np.testing.assert_array_equal(result.v[:latency], 0.0)  # nothing applied before it arrives
    assert result.options["latency"] == latency and result.options["noise_std"] == noise


def test_noise_is_seeded(ur5, spline):
    a, b, c = (track(ur5, spline, noise_std=1e-4, seed=s, duration=0.2) for s in (7, 7, 8))
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.array_equal(a.q, c.q)
    # the recorded errors are those of the true configuration, not the noisy reading
    R_fk, _ = DifferentialIK(ur5).tool_pose(a.q[100])
    np.testing.assert_allclose(a.rotation[100], R_fk, atol=1e-14)


def test_failed_solves_are_recorded_or_raised(ur5, spline):
    opts = {"max_iter": 1, "check_termination": 1}
    result = track(ur5, spline, solver="osqp", solver_options=opts, duration=0.05)
    s = result.summary()
    assert s["fallbacks"] > 0 and not s["passed"]
    assert np.all(np.isfinite(result.v)) and s["joint_acceleration_limits_ok"]
    with pytest.raises(QPSolveError, match=r"QP solver 'osqp' failed at t = 0 s") as info:
        track(ur5, spline, solver="osqp", solver_options=opts, duration=0.05, on_failure="raise")
    assert info.value.problem is not None


def test_save_and_load_round_trip(tracked, tmp_path):
    path = tracked.save(tmp_path / "run")
    assert path.name == "timeseries.npz"
    assert [p.name for p in path.parent.iterdir()] == ["timeseries.npz"]  # no temporary file left
    back = TrackingResult.load(tmp_path / "run")
    for name in ("t", "q", "v", "rotation", "orientation_error", "solve_time", "fallback"):
        np.testing.assert_array_equal(getattr(back, name), getattr(tracked, name))
    assert back.summary() == tracked.summary()
    assert back.joint_names == tracked.joint_names


def test_load_of_something_else(tmp_path):
    with pytest.raises(InputError, match="no saved tracking result at"):
        TrackingResult.load(tmp_path)
    np.savez(tmp_path / "timeseries.npz", t=np.zeros(3))
    with pytest.raises(InputError, match="is not a saved tracking result: missing q, v"):
        TrackingResult.load(tmp_path)


def test_tolerances_decide_the_verdict(tracked):
    assert tracked.passed
    strict = tracked.summary(Tolerances(orientation_error_max=1e-9))
    assert not strict["passed"]
    assert strict["reasons"][0].startswith("orientation error max")
    assert strict["tolerances"]["orientation_error_max"] == 1e-9


@pytest.mark.parametrize("field", ["orientation_error_rms", "position_error_max", "settle_time"])
def test_bad_tolerances(field):
    with pytest.raises(InputError, match=f"tolerance {field} must be a finite number >= 0"):
        Tolerances(**{field: -1.0})


# ------------------------------------------------------------------------------ references, bad input


def test_any_duck_typed_reference(ur5, home_pose):
    """Scalar-only sampling, no angular acceleration, horizon from start_time/end_time."""
    R0, _ = home_pose
    w = np.array([0.0, 0.0, 0.2])

    class Spin:
        start_time, end_time = 1.0, 1.5

        def sample(self, t):
            if np.ndim(t):
                raise TypeError("scalar times only")
            return NS(rotation=pin.exp3(w * (t - 1.0)) @ R0, angular_velocity=w)

    result = track(ur5, Spin())
    assert result.t[0] == 1.0 and result.t[-1] == pytest.approx(1.5)
    assert result.passed


def test_reference_without_angular_velocity(ur5, home_pose):
    ref = NS(duration=0.1, sample=lambda t: NS(rotation=home_pose[0]))
    with pytest.raises(InputError, match="need 'angular_velocity' \\(shape \\(3,\\), world frame\\) for "
                       "tracking; SimpleNamespace has: rotation"):  # fmt: skip
        track(ur5, ref)


def test_reference_without_sample(ur5):
    with pytest.raises(InputError, match="the reference must have a sample\\(t\\) method; got dict"):
        track(ur5, {"times": [0, 1]})


def test_reference_without_horizon(ur5, home_pose):
    ref = NS(sample=lambda t: NS(rotation=home_pose[0], angular_velocity=np.zeros(3)))
    with pytest.raises(InputError, match=r"cannot tell the time horizon of SimpleNamespace.*pass duration="):
        track(ur5, ref)
    assert len(track(ur5, ref, duration=0.01)) == 11


def test_reference_with_nan(ur5, home_pose):
    def sample(t):
        return NS(rotation=home_pose[0], angular_velocity=np.array([0.0, np.nan if t > 0.05 else 0.0, 0.0]))

    with pytest.raises(InputError, match=r"reference field 'angular_velocity' is not finite at t = 0\.051 s"):
        track(ur5, NS(duration=0.1, sample=sample))


def test_follow_without_positions(ur5, spline):
    with pytest.raises(InputError, match="position='follow' needs a reference with 'position'"):
        track(ur5, spline, position="follow")


def test_q0_wrong_size(ur5, spline):
    with pytest.raises(InputError, match=r"q0 must have shape \(6,\) for robot 'ur5', got \(7,\)"):
        track(ur5, spline, q0=np.zeros(7))


def test_q0_nan_names_the_joint(ur5, spline):
    q0 = np.array(ur5.q_home)
    q0[3] = np.nan
    with pytest.raises(InputError, match=r"q0\[3\] \(joint 'wrist_1_joint'\) is nan"):
        track(ur5, spline, q0=q0)


def test_q0_outside_limits_names_joint_and_bounds(ur5, spline):
    q0 = np.array(ur5.q_home)
    q0[2] = -4.0
    with pytest.raises(LimitError, match=r"q0\[2\] \(joint 'elbow_joint'\) = -4 rad is outside its limits "
                       r"\[-3.14159, 3.14159\] rad"):  # fmt: skip
        track(ur5, spline, q0=q0)


@pytest.mark.parametrize("dt", [0.0, -0.001, np.nan, "fast"])
def test_bad_dt(ur5, spline, dt):
    with pytest.raises(InputError, match="dt must be"):
        track(ur5, spline, dt=dt)


@pytest.mark.parametrize("gain", ["orientation_gain", "position_gain", "posture_gain"])
def test_non_positive_gain(ur5, spline, gain):
    with pytest.raises(InputError, match=f"{gain} must be finite and positive, got -2"):
        track(ur5, spline, **{gain: -2})


def test_gain_too_high_for_the_rate(ur5, spline):
    with pytest.raises(InputError, match="orientation_gain \\* dt = 2 > 1: the discrete feedback would "
                       "overshoot"):  # fmt: skip
        track(ur5, spline, dt=0.01, orientation_gain=200.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"latency": -1}, "latency must be a whole number of ticks >= 0"),
        ({"latency": 0.5}, "latency must be a whole number of ticks >= 0"),
        ({"noise_std": -1e-3}, "noise_std must be finite and >= 0"),
        ({"solver": "cplex"}, "unknown or uninstalled QP solver 'cplex'; installed qpsolvers backends: "),
        ({"frame": "tcp"}, "unknown frame 'tcp' for robot 'ur5'; its frames are: "),
    ],
)
def test_bad_options(ur5, spline, kwargs, match):
    with pytest.raises(InputError, match=match):
        track(ur5, spline, **kwargs)


def test_readme_example(capsys, tmp_path, monkeypatch):
    """The README's example in the 'tracking' section prints what the README says."""
    import pathlib
    import re

    readme = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme.split("<!-- section: tracking -->")[1].split("<!-- /section: tracking -->")[0]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    expected = re.search(r"```text\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    assert capsys.readouterr().out == expected
    assert (tmp_path / "tracking-report" / "report.json").is_file()


# ------------------------------------------------------------------ more bad input, clearer reasons


def test_too_many_ticks_are_refused_before_allocating(ur5, spline):
    with pytest.raises(InputError, match=r"dt = 1e-07 s over the 3 s horizon makes 3e\+07 ticks, more than "
                       r"max_ticks = 10000000") as info:  # fmt: skip
        track(ur5, spline, dt=1e-7)
    assert info.value.item == "dt"
    with pytest.raises(InputError, match=r"makes 101 ticks, more than max_ticks = 100"):
        track(ur5, spline, duration=0.1, max_ticks=100)
    assert len(track(ur5, spline, duration=0.1, max_ticks=101)) == 101
    with pytest.raises(InputError, match="max_ticks must be a whole number >= 1, got 0"):
        track(ur5, spline, max_ticks=0)


def test_a_progress_that_cannot_be_called_is_refused_before_the_run(ur5, spline):
    reason = r"progress must be None or a callable progress\(ticks_done, ticks_total\), got str 'x'"
    with pytest.raises(InputError, match=reason) as info:
        track(ur5, spline, progress="x")
    assert info.value.item == "progress"


@pytest.mark.parametrize("q0", ["abc", {"a": 1}])
def test_q0_not_numbers(ur5, spline, q0):
    with pytest.raises(InputError, match=r"q0 must be 6 joint positions \[rad\] for robot 'ur5', got "):
        track(ur5, spline, q0=q0)


@pytest.mark.parametrize(
    "solver, match",
    [
        ("osqp", r"unknown OSQP setting\(s\) 'bogus_key' in solver_options; OSQP accepts: .*eps_rel"),
        ("daqp", r"unknown DAQP setting\(s\) 'bogus_key' in solver_options; DAQP accepts: .*primal_tol"),
    ],
)
def test_unknown_solver_option(ur5, spline, solver, match):
    with pytest.raises(InputError, match=match):
        track(ur5, spline, solver=solver, solver_options={"bogus_key": 1})


def test_load_of_a_file_that_is_not_an_archive(tmp_path):
    (tmp_path / "garbage.npz").write_text("not a zip")
    with pytest.raises(InputError, match=r"garbage.npz is not a saved tracking result: not an \.npz \(zip\)"):
        TrackingResult.load(tmp_path / "garbage.npz")
    with open(tmp_path / "single.npz", "wb") as fh:  # one .npy array under an .npz name
        np.save(fh, np.zeros(3))
    with pytest.raises(InputError, match=r"single.npz is not a saved tracking result: not an \.npz"):
        TrackingResult.load(tmp_path / "single.npz")


def test_gain_too_high_names_dt_and_the_supported_rate(ur5, spline):
    with pytest.raises(InputError, match=r"lower the gain or dt \(dt = 0.05 s, orientation_gain = 50 1/s: dt "
                       r"must be <= 0.02 s, a control rate >= 50 Hz\)"):  # fmt: skip
        track(ur5, spline, dt=0.05)
    assert "50 Hz and above" in " ".join(track.__doc__.split())
    assert track(ur5, spline, dt=0.02).passed  # the slowest supported rate with the default gains


def test_limit_violations_name_the_joint_the_time_and_the_excess(tracked):
    i = 3
    upper = np.array(tracked.position_upper)
    upper[i] = tracked.q[:, i].max() - 0.01  # the wrist 1 limit 0.01 rad below the run's highest point
    k = int(np.argmax(tracked.q[:, i]))
    s = dataclasses.replace(tracked, position_upper=upper).summary()
    assert not s["joint_position_limits_ok"]
    assert (f"joint position limit violated: joint 'wrist_1_joint' at t = {tracked.t[k]:.4g} s is 0.01 rad "
            "above its upper limit") in s["reasons"][0]  # fmt: skip
    vlim = np.array(tracked.velocity_limit)
    vlim[0] = 0.5 * np.abs(tracked.v[:, 0]).max()
    s = dataclasses.replace(tracked, velocity_limit=vlim).summary()
    k = int(np.argmax(np.abs(tracked.v[:, 0])))
    assert any(r.startswith(f"joint velocity limit violated: joint 'shoulder_pan_joint' at t = "
                            f"{tracked.t[k]:.4g} s: ") and r.endswith("(2 of it)") for r in s["reasons"])


def test_a_binding_limit_is_named_when_errors_exceed_the_tolerances(ur5, home_pose, tracked):
    R0, _ = home_pose
    fast = OrientationSpline([0.0, 0.15], np.array([R0, pin.exp3(np.array([0.0, 0.0, 1.0])) @ R0]))
    s = track(ur5, fast, q0=ur5.q_home).summary()
    binding = [r for r in s["reasons"] if r.startswith("joint acceleration limit binding: joint '")]
    assert len(binding) == 1, s["reasons"]
    assert "rad/s^2 at t = " in binding[0] and binding[0].endswith(
        "the reference asks for more than the joint limits allow")
    strict = tracked.summary(Tolerances(orientation_error_max=1e-12))["reasons"]
    assert not any("binding" in r for r in strict)  # no limit ran at 1.0 there


def test_manipulability_figure_in_the_tolerances_docstring(tracked, ur5):
    J = pin.computeFrameJacobian(ur5.model, ur5.model.createData(), ur5.q_home, ur5.tool_frame_id,
                                 pin.LOCAL_WORLD_ALIGNED)  # fmt: skip
    w = np.sqrt(np.linalg.det(J @ J.T))
    assert w == pytest.approx(0.10, abs=0.005)
    assert "home posture has about 0.10" in " ".join(Tolerances.__doc__.split())
