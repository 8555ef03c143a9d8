"""Retiming (planner.retime): exact rates on the new law (finite differences), limits held and used
after tracking, the duration against toppra run directly on the same joint path and grid, the tool
limits, the jerk bound, and every bad input."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace as NS

import numpy as np
import pinocchio as pin
import pytest

import planner
from planner.errors import InputError, LimitError, PlannerError, SingularityError
from planner.ik import DifferentialIK
from planner.retiming import retime
from planner.trajectories.orientation import OrientationSpline
from planner.trajectories.pose import PoseTrajectory
from planner.trajectories.position import PositionSpline
from planner.trajectories.timing import spline_from_limits


class JointPathReference:
    """The tool pose along ``q(t) = q_a + s(t) (q_b - q_a)`` (cubic ``s``) with exact tool rates and
    accelerations (Pinocchio): reachable by construction, through any posture we like."""

    def __init__(self, robot, q_a, q_b, duration):
        self.robot, self.q_a, self.q_b = robot, np.asarray(q_a, float), np.asarray(q_b, float)
        self.times = np.array([0.0, duration])
        self._data = robot.model.createData()

    def sample(self, t):
        T = self.times[-1]
        u = float(t) / T
        s, ds, dds = 3 * u * u - 2 * u**3, (6 * u - 6 * u * u) / T, (6 - 12 * u) / T**2
        dq = self.q_b - self.q_a
        q, v, a = self.q_a + s * dq, ds * dq, dds * dq
        model, data, fid = self.robot.model, self._data, self.robot.tool_frame_id
        pin.forwardKinematics(model, data, q, v, a)
        pin.updateFramePlacements(model, data)
        twist = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector
        M = data.oMf[fid]
        return NS(rotation=M.rotation.copy(), angular_velocity=twist[3:].copy(),
                  angular_acceleration=acc[3:].copy(), position=M.translation.copy(),
                  linear_velocity=twist[:3].copy(), linear_acceleration=acc[:3].copy())  # fmt: skip


@pytest.fixture(scope="module")
def demo(ur5):
    return planner.reference_for_robot(planner.load_waypoints("planner/data/ur5_demo.yaml"), ur5)


@pytest.fixture(scope="module")
def retimed(ur5, demo):
    return retime(ur5, demo)


@pytest.fixture(scope="module")
def home_pose(ur5):
    return DifferentialIK(ur5).tool_pose(ur5.q_home)


@pytest.fixture(scope="module")
def pose_reference(home_pose):
    """Attitudes 17-29 degrees apart and a tool origin moving 10 cm, over 3 s."""
    R0, p0 = home_pose
    rotvecs = [[0, 0, 0], [0.3, -0.2, 0.1], [-0.1, 0.35, 0.25], [0.0, 0.1, -0.3]]
    times = [0.0, 1.0, 2.0, 3.0]
    orientation = OrientationSpline(times, np.array([pin.exp3(np.array(w)) @ R0 for w in rotvecs]))
    offsets = np.array([[0, 0, 0], [0.05, 0.0, 0.02], [0.05, 0.05, 0.0], [0.0, 0.05, -0.03]])
    return PoseTrajectory(orientation, PositionSpline(times, p0 + offsets))


def _fd_rates(ref, t, h=1e-6):
    """Central differences of the attitude (world), the angular velocity and the position."""
    a, b, c = ref.sample(t - h), ref.sample(t), ref.sample(t + h)
    omega = np.array([pin.log3(R1 @ R0.T) for R0, R1 in zip(a.rotation, c.rotation, strict=True)]) / (2 * h)
    alpha = (c.angular_velocity - a.angular_velocity) / (2 * h)
    out = {"angular_velocity": (omega, b.angular_velocity),
           "angular_acceleration": (alpha, b.angular_acceleration)}  # fmt: skip
    if b.position is not None:
        dv = (c.linear_velocity - a.linear_velocity) / (2 * h)
        out["linear_velocity"] = ((c.position - a.position) / (2 * h), b.linear_velocity)
        out["linear_acceleration"] = (dv, b.linear_acceleration)
    return out


def _away_from_switches(law, t, gap):
    switches = law.t if hasattr(law, "t") else np.array([])
    return t[np.min(np.abs(t[:, None] - switches[None, :]), axis=1) > gap] if switches.size else t


@pytest.mark.parametrize("kind", ["topp", "jerk", "pose"])
def test_retimed_rates_are_the_exact_derivatives_of_the_attitude(ur5, demo, pose_reference, rng, kind):
    ref = {"topp": lambda: retime(ur5, demo), "jerk": lambda: retime(ur5, demo, max_jerk=150.0),
           "pose": lambda: retime(ur5, pose_reference, max_linear_velocity=0.2)}[kind]()  # fmt: skip
    t = np.sort(rng.uniform(ref.start_time + 1e-3, ref.end_time - 1e-3, 60))
    if kind != "jerk":  # the TOPP law's sddot jumps at its grid times: differences straddling one are off
        t = _away_from_switches(ref.law, t - ref.start_time, 1e-5) + ref.start_time
    assert t.size > 20
    for name, (fd, exact) in _fd_rates(ref, t).items():
        scale = max(1.0, float(np.abs(exact).max()))
        assert np.abs(fd - exact).max() < 2e-5 * scale, name


def test_tracking_the_retimed_demo_passes_with_the_binding_limit_used(ur5, demo, retimed):
    assert retimed.duration < 0.5 * demo.duration  # the demo's 6 s is far from what the arm allows
    s = planner.track(ur5, retimed).summary()
    assert s["passed"], s["reasons"]
    assert s["joint_position_limits_ok"] and s["joint_velocity_limits_ok"]
    assert s["joint_acceleration_limits_ok"]
    assert max(s["velocity_limit_usage"], s["acceleration_limit_usage"]) >= 0.97
    assert retimed.usage.binding == "joint_acceleration"
    assert retimed.usage.peak("joint_acceleration")[0] == pytest.approx(1.0, abs=0.01)


def test_random_attitude_paths_around_home_are_certified(ur5, home_pose, rng):
    R0, _ = home_pose
    for _ in range(3):
        rotvecs = rng.uniform(-0.35, 0.35, size=(4, 3))
        rotvecs[0] = 0.0
        ref = OrientationSpline([0.0, 1.5, 3.0, 4.5], np.array([pin.exp3(w) @ R0 for w in rotvecs]))
        out = retime(ur5, ref, max_angular_velocity=1.5, max_angular_acceleration=4.0)
        s = planner.track(ur5, out).summary()
        assert s["passed"], s["reasons"]
        tool = [float(out.usage.usage[n].max()) for n in ("angular_velocity", "angular_acceleration")]
        assert max(s["velocity_limit_usage"], s["acceleration_limit_usage"], *tool) >= 0.97
        # within the limits between grid points too (the law is re-solved where its usage exceeds 1)
        dense = out.sample(np.linspace(out.start_time, out.end_time, 3000))
        assert np.linalg.norm(dense.angular_velocity, axis=1).max() <= 1.5 * (1 + 5e-4)
        assert np.linalg.norm(dense.angular_acceleration, axis=1).max() <= 4.0 * (1 + 5e-4)


def test_the_duration_is_toppra_s_on_the_same_joint_path_and_grid(ur5, retimed):
    """toppra run directly, with its own joint constraint classes, on the same q(s), q_s, q_ss."""
    import toppra
    import toppra.algorithm
    import toppra.constraint

    jp = retimed.joint_path

    class GridPath(toppra.interpolator.AbstractGeometricPath):
        def __call__(self, s, order=0):
            idx = np.searchsorted(jp.s, np.atleast_1d(s))
            return (jp.q, jp.q_s, jp.q_ss)[order][idx]

        dof = property(lambda self: 6)
        path_interval = property(lambda self: np.array([jp.s[0], jp.s[-1]]))

    algo = toppra.algorithm.TOPPRA(
        [toppra.constraint.JointVelocityConstraint(np.asarray(ur5.velocity_limit)),
         toppra.constraint.JointAccelerationConstraint(np.asarray(ur5.acceleration_limit))],
        GridPath(), gridpoints=jp.s, solver_wrapper="seidel")  # fmt: skip
    _, sd, _ = algo.compute_parameterization(retimed.law.sdot[0], retimed.law.sdot[-1])
    assert sd is not None and np.all(np.isfinite(sd))
    duration = float(np.sum(2 * np.diff(jp.s) / (sd[:-1] + sd[1:])))
    assert retimed.duration == pytest.approx(duration, rel=1e-3)


def test_rest_ends_and_waypoint_passing_times(ur5, demo, retimed):
    ends = retimed.sample(np.array([retimed.start_time, retimed.end_time]))
    assert np.abs(ends.angular_velocity).max() < 1e-9  # at rest (the path speed vanishes there)
    knots = retimed.time_at(demo.times)
    assert knots[0] == pytest.approx(retimed.start_time) and knots[-1] == pytest.approx(retimed.end_time)
    assert np.all(np.diff(knots) > 0)
    for tk, k in zip(knots, demo.times, strict=True):
        assert np.abs(retimed.sample(float(tk)).rotation - demo.sample(float(k)).rotation).max() < 1e-9


def test_faster_than_allocate_times_for_the_same_tool_limits(ur5, home_pose):
    R0, _ = home_pose
    rotations = np.array([pin.exp3(np.array(w)) @ R0 for w in ([0, 0, 0], [0.4, 0, 0], [0.2, 0.3, 0.1])])
    planned = spline_from_limits(rotations, 0.5, 1.0)
    out = retime(ur5, planned, max_angular_velocity=0.5, max_angular_acceleration=1.0)
    assert out.usage.binding.startswith("angular")
    assert out.duration < planned.duration / 1.1


def test_jerk_bound_holds_on_the_reference_and_after_tracking(ur5, demo, retimed):
    J = 150.0
    out = retime(ur5, demo, max_jerk=J)
    assert retimed.duration < out.duration < 1.2 * retimed.duration
    t = np.linspace(out.start_time, out.end_time, 4001)
    alpha = out.sample(t).angular_acceleration
    assert (np.linalg.norm(np.diff(alpha, axis=0), axis=1) / np.diff(t)).max() <= 1.05 * J
    result = planner.track(ur5, out)
    assert result.summary()["passed"]
    jerk = np.diff(result.v[5:], 2, axis=0) / result.dt**2
    assert np.abs(jerk).max() <= 1.1 * J
    # the TOPP law's own joint jerk is far above the bound: the bound is what shaped the new law
    topp = planner.track(ur5, retimed)
    assert np.abs(np.diff(topp.v[5:], 2, axis=0) / topp.dt**2).max() > 3 * J


@pytest.mark.parametrize("scaling", ["cubic", "quintic"])
def test_the_law_holds_the_limits_between_grid_points_near_a_rest_end(ur5, home_pose, scaling):
    """A quintic end has zero acceleration, so nothing bounds sdot at the end point: the law used to
    leave it at the cap and use the angular acceleration limit 1.445 times inside the first interval
    (then 1.037 inside the second, where the rates change by 100 % over one interval)."""
    from planner.trajectories.orientation import AngleAxisTrajectory

    R0, _ = home_pose
    ref = AngleAxisTrajectory(R0, pin.exp3(np.array([0.5, 0.2, 0.0])) @ R0, 2.0, time_scaling=scaling)
    out = retime(ur5, ref, max_angular_velocity=1.0, max_angular_acceleration=2.0)
    t = np.linspace(out.start_time, out.end_time, 20001)  # 10x denser than the law's own usage samples
    sample = out.sample(t)
    assert np.linalg.norm(sample.angular_velocity, axis=1).max() <= 1.0 * (1 + 1e-3)
    assert np.linalg.norm(sample.angular_acceleration, axis=1).max() <= 2.0 * (1 + 1e-3)
    theta = float(np.linalg.norm(pin.log3(ref.sample(2.0).rotation @ R0.T)))
    assert out.duration >= theta / 1.0 + 1.0 / 2.0 - 1e-9  # bang-coast-bang on the angle: a lower bound
    assert out.usage.binding_limits  # and it is not needlessly slow


def test_position_limits_of_a_pose_reference(ur5, pose_reference):
    out = retime(ur5, pose_reference, max_linear_velocity=0.1, max_linear_acceleration=0.5)
    dense = out.sample(np.linspace(out.start_time, out.end_time, 3000))
    speed = np.linalg.norm(dense.linear_velocity, axis=1)
    assert 0.97 <= speed.max() / 0.1 <= 1.01
    assert np.linalg.norm(dense.linear_acceleration, axis=1).max() <= 0.5 * 1.01
    assert planner.track(ur5, out).summary()["passed"]


# --------------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------------

LIMITS = ("max_angular_velocity", "max_angular_acceleration", "max_linear_velocity",
          "max_linear_acceleration", "max_jerk")  # fmt: skip


@pytest.mark.parametrize("name", LIMITS)
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf"), "fast"])
def test_limits_must_be_finite_and_positive(ur5, demo, name, value):
    with pytest.raises(InputError, match=name) as info:
        retime(ur5, demo, **{name: value})
    assert info.value.item == name


@pytest.mark.parametrize("name", [*LIMITS, "joint_limit_scale", "start_speed"])
@pytest.mark.parametrize("value", ["1.5", True, np.array([1.0, 2.0]), [1.0]])
def test_numbers_given_as_text_or_flags_are_refused_not_converted(ur5, demo, name, value):
    # "1.5" and True used to be read as 1.5 and 1.0: a silent fix of a wrong type
    with pytest.raises(InputError, match=rf"{name} must be a .*number.*, got .*\({type(value).__name__}\)"):
        retime(ur5, demo, **{name: value})


@pytest.mark.parametrize("value", [np.float32(1.2), np.int64(2), 2])
def test_numpy_and_integer_limits_are_numbers(ur5, demo, value):
    out = retime(ur5, demo, max_angular_velocity=value)
    assert out.usage.peak("angular_velocity")[0] <= 1.0 + 2e-3


def test_a_huge_limit_is_no_bound_and_warns_nothing(ur5, demo, retimed):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow in the speed bound used to warn
        out = retime(ur5, demo, max_angular_velocity=1e300)
    assert out.duration == pytest.approx(retimed.duration, rel=1e-9)


def test_a_robot_and_a_reference_of_the_wrong_kind_are_named(ur5, demo):
    wrong = r"robot must be a robots.Robot .* got NoneType without 'model'"
    with pytest.raises(InputError, match=wrong) as info:
        retime(None, demo)
    assert info.value.item == "robot"
    waypoints = planner.load_waypoints("planner/data/ur5_demo.yaml")
    with pytest.raises(InputError, match=r"WaypointSet \(waypoints, no trajectory\).*reference_for_robot"):
        retime(ur5, waypoints)


def test_other_options_are_checked(ur5, demo):
    with pytest.raises(InputError, match=r"joint_limit_scale must be in \(0, 1\]"):
        retime(ur5, demo, joint_limit_scale=1.5)
    with pytest.raises(InputError, match="grid_points must be a whole number >= 2"):
        retime(ur5, demo, grid_points=1)
    with pytest.raises(InputError, match="start_speed must be finite and >= 0"):
        retime(ur5, demo, start_speed=-1.0)
    too_fast = r"start speed sdot = 1000 is too fast .* at most [\d.]+ at s = 0 \(t = 0 s on the original"
    with pytest.raises(PlannerError, match=too_fast):
        retime(ur5, demo, start_speed=1e3)


def test_a_reference_without_a_geometric_path_is_refused(ur5, home_pose):
    R0, _ = home_pose
    no_accel = NS(duration=1.0, sample=lambda t: NS(rotation=R0, angular_velocity=np.zeros(3)))
    with pytest.raises(InputError, match="gives no 'angular_acceleration'"):
        retime(ur5, no_accel)
    no_rates = NS(duration=1.0, sample=lambda t: NS(rotation=R0))  # was refused "for tracking"
    with pytest.raises(InputError, match=r"gives no 'angular_velocity': retiming needs the exact first"):
        retime(ur5, no_rates)
    with pytest.raises(InputError, match="must have a sample"):
        retime(ur5, object())


def test_a_path_leaving_the_workspace_names_s(ur5, home_pose):
    R0, p0 = home_pose
    times = [0.0, 1.0, 2.0]
    far = PoseTrajectory(OrientationSpline(times, np.array([R0, R0, R0])),
                         PositionSpline(times, [p0, p0 + np.array([1.5, 0, 0]), p0]))  # fmt: skip
    out = r"leaves the reachable set at s = [\d.]+ \(t = [\d.]+ s on the original"
    with pytest.raises(InputError, match=out):
        retime(ur5, far)


def test_a_path_leaving_the_joint_range_names_the_joint_and_s(ur5):
    upper = np.array(ur5.position_upper)
    upper[2] = ur5.q_home[2] + 0.05
    tight = dataclasses.replace(ur5, position_upper=upper)
    q_b = np.array(ur5.q_home)
    q_b[2] += 0.4
    with pytest.raises(LimitError, match=r"joint range at s = [\d.]+ .*joint 'elbow_joint'") as info:
        retime(tight, JointPathReference(ur5, ur5.q_home, q_b, 1.0))
    assert info.value.upper == pytest.approx(upper[2])


def test_a_singular_crossing_names_s(ur5):
    q_a = np.array(ur5.q_home)
    q_a[4] = -0.4
    q_b = q_a.copy()
    q_b[4], q_b[3] = 0.4, q_a[3] + 0.3  # wrist 2 through zero
    with pytest.raises(SingularityError, match=r"crosses a singularity at s = [\d.]+ .*manipulability"):
        retime(ur5, JointPathReference(ur5, q_a, q_b, 2.0), q0=q_a)


def test_a_redundant_arm_is_refused():
    import robots

    panda = robots.load("panda")
    R, _ = DifferentialIK(panda).tool_pose(panda.q_home)
    with pytest.raises(InputError, match=r"non-redundant arm .* nv = 7"):
        retime(panda, OrientationSpline([0.0, 1.0], np.array([R, R])))


def test_samples_outside_the_retimed_span_are_refused(retimed):
    with pytest.raises(InputError, match="outside the trajectory"):
        retimed.sample(retimed.end_time + 0.1)


def test_readme_retiming_example_output(capsys):
    """The README's example in the 'retiming' section prints what the README says."""
    import pathlib
    import re

    readme = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme.split("<!-- section: retiming -->")[1].split("<!-- /section: retiming -->")[0]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    expected = re.search(r"```text\n(.*?)```", section, re.S).group(1)
    exec(compile(code, "README.md", "exec"), {})
    assert capsys.readouterr().out == expected


def test_the_grid_has_every_waypoint_and_enough_points_per_segment(home_pose):
    from planner.retiming.path import MIN_SEGMENT_POINTS, path_grid

    R0, _ = home_pose
    times = np.concatenate([[0.0], np.cumsum(np.r_[0.05, np.full(30, 0.4)])])  # one short segment
    ref = OrientationSpline(times, np.array([pin.exp3(np.array([0.01 * k, 0, 0])) @ R0 for k in range(32)]))
    s = path_grid(ref, 150)
    assert np.all(np.isin(times, s)) and np.all(np.diff(s) > 0)
    per_segment = np.diff(np.searchsorted(s, times))
    assert per_segment.min() >= MIN_SEGMENT_POINTS


def test_joint_limit_scale_leaves_a_margin(ur5, demo, retimed):
    out = retime(ur5, demo, joint_limit_scale=0.8)
    s = planner.track(ur5, out).summary()
    assert s["passed"]
    assert np.allclose(out.limits.joint_acceleration, 0.64 * np.asarray(ur5.acceleration_limit))
    full = planner.track(ur5, retimed).summary()
    assert s["velocity_limit_usage"] == pytest.approx(0.8 * full["velocity_limit_usage"], rel=2e-3)
    # below the limit with a margin (one tick at a bang-bang switch overshoots the law's 0.64 by 0.07)
    assert s["acceleration_limit_usage"] < 0.75
    assert out.duration == pytest.approx(retimed.duration / 0.8, rel=1e-3)  # the same law, slower


def test_given_end_speeds_and_a_held_position(ur5, home_pose, pose_reference):
    R0, _ = home_pose
    R1 = pin.exp3(np.array([0.3, -0.2, 0.1])) @ R0
    moving = OrientationSpline([0.0, 1.0], np.array([R0, R1]), start_velocity=[0.1, 0.0, 0.0])
    out = retime(ur5, moving, start_speed=0.5)
    w0 = moving.sample(0.0).angular_velocity
    assert np.allclose(out.sample(out.start_time).angular_velocity, 0.5 * w0, atol=1e-9)
    assert np.abs(out.sample(out.end_time).angular_velocity).max() < 1e-9
    held = retime(ur5, pose_reference, follow_position=False)
    assert not held.has_position and held.sample(1.0).position is None
    assert np.abs(held.geometric_path.v_s).max() == 0.0
