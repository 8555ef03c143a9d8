"""The verdict guarded by independent truth: every figure of ``summary()`` recomputed here from the
recorded ``t``, ``q``, ``v`` with Pinocchio and plain numpy, the log checked against the plant
(``q_{k+1} = q_k (+) v_k dt``, logged pose = forward kinematics of the TRUE ``q``, noise on), and
results crafted just past each limit (``1 +- 1e-6`` of it, lower and upper side, every limit kind) so
that the verdict must flip exactly there."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from planner.ik import DifferentialIK
from planner.trajectories.orientation import OrientationSpline
from planner.validation.result import Tolerances, TrackingResult
from planner.validation.tracking import track

EPS = 1e-6  # how far past (or short of) a limit the crafted results sit, relative


@pytest.fixture(scope="module")
def spline(ur5):
    R0, _ = DifferentialIK(ur5).tool_pose(ur5.q_home)
    rotvecs = [[0, 0, 0], [0.35, -0.2, 0.1], [-0.1, 0.4, 0.25], [0.0, 0.1, -0.3]]
    return OrientationSpline([0.0, 1.0, 2.0, 3.0], np.array([pin.exp3(np.array(w)) @ R0 for w in rotvecs]))


@pytest.fixture(scope="module")
def noisy_run(ur5, spline):
    """A run whose controller reads a noisy q (errors must still be measured on the true q)."""
    return track(ur5, spline, dt=0.004, noise_std=1e-4, seed=3)


@pytest.fixture(scope="module")
def free_run(ur5, spline):
    return track(ur5, spline, dt=0.004, position="free")


# --------------------------------------------------------------------------------------------------
# the log is the plant's
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["noisy_run", "free_run"])
def test_logged_q_is_the_integrated_plant(ur5, request, name):
    r = request.getfixturevalue(name)
    for k in range(len(r) - 1):
        q_next = pin.integrate(ur5.model, r.q[k], r.v[k] * r.dt)
        np.testing.assert_allclose(r.q[k + 1], q_next, rtol=0, atol=1e-12, err_msg=f"tick {k}")


@pytest.mark.parametrize("name", ["noisy_run", "free_run"])
def test_logged_pose_and_rates_are_the_kinematics_of_the_true_q(ur5, request, name):
    r = request.getfixturevalue(name)
    data = ur5.model.createData()
    fid = ur5.tool_frame_id
    rows = slice(0, 6) if r.position_tracked else slice(3, 6)
    for k in range(0, len(r), 7):
        J = pin.computeFrameJacobian(ur5.model, data, r.q[k], fid, pin.LOCAL_WORLD_ALIGNED)
        M = data.oMf[fid]
        np.testing.assert_allclose(r.rotation[k], M.rotation, atol=1e-12, err_msg=f"tick {k}")
        np.testing.assert_allclose(r.position[k], M.translation, atol=1e-12, err_msg=f"tick {k}")
        np.testing.assert_allclose(r.angular_velocity[k], J[3:] @ r.v[k], atol=1e-12)
        Jt = J[rows]
        w = np.sqrt(max(np.linalg.det(Jt @ Jt.T), 0.0))  # Yoshikawa's, on the rows of the mode
        assert r.manipulability[k] == pytest.approx(w, rel=1e-9, abs=1e-15), f"tick {k}"


def test_errors_are_measured_on_the_true_q(noisy_run):
    r = noisy_run
    # geodesic angle between achieved and reference attitudes, by scipy (independent of so3.log)
    angle = (Rotation.from_matrix(np.swapaxes(r.rotation, 1, 2) @ r.reference_rotation)).magnitude()
    np.testing.assert_allclose(r.orientation_error, angle, rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(r.position_error, np.linalg.norm(r.reference_position - r.position, axis=1),
                               rtol=1e-12, atol=1e-15)  # fmt: skip
    np.testing.assert_allclose(
        r.angular_velocity_error, np.linalg.norm(r.angular_velocity - r.reference_angular_velocity, axis=1),
        rtol=1e-12, atol=1e-15,
    )  # fmt: skip
    # the noise reached the controller: the run is not the noise-free one
    assert r.orientation_error.max() > 1e-6


# --------------------------------------------------------------------------------------------------
# every figure of the summary, recomputed
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["noisy_run", "free_run"])
def test_summary_figures_recomputed_independently(request, name):
    r = request.getfixturevalue(name)
    s = r.summary()
    oe, pe = np.asarray(r.orientation_error), np.asarray(r.position_error)
    assert s["orientation_error_rms"] == pytest.approx(np.sqrt(np.sum(oe * oe) / oe.size), rel=1e-12)
    assert s["orientation_error_max"] == pytest.approx(max(oe), rel=1e-15)
    assert s["position_error_max"] == pytest.approx(max(pe), rel=1e-15)
    assert s["angular_velocity_error_max"] == pytest.approx(max(r.angular_velocity_error), rel=1e-15)
    v = np.asarray(r.v)
    acc = np.diff(np.vstack([np.zeros((1, v.shape[1])), v]), axis=0) / r.dt
    assert s["velocity_limit_usage"] == pytest.approx(np.max(np.abs(v) / r.velocity_limit), rel=1e-12)
    acc_usage = np.max(np.abs(acc) / r.acceleration_limit)
    assert s["acceleration_limit_usage"] == pytest.approx(acc_usage, rel=1e-9)
    q, lo, hi = np.asarray(r.q), r.position_lower, r.position_upper
    margin = min(float(np.min((q[:, i] - lo[i]) / (hi[i] - lo[i]))) for i in range(q.shape[1]))
    margin = min(margin, min(float(np.min((hi[i] - q[:, i]) / (hi[i] - lo[i]))) for i in range(q.shape[1])))
    assert s["position_limit_margin_min"] == pytest.approx(margin, rel=1e-12)
    assert s["min_manipulability"] == pytest.approx(min(r.manipulability), rel=1e-15)
    assert s["solve_time_median"] == pytest.approx(float(np.median(r.solve_time)), rel=1e-12)
    assert s["ticks"] == len(r.t) and s["duration"] == pytest.approx(r.t[-1] - r.t[0], rel=1e-15)
    assert s["fallbacks"] == int(sum(bool(x) for x in r.fallback))
    assert s["passed"] == (not s["reasons"])


def test_orientation_only_manipulability_uses_the_three_angular_rows(ur5, free_run):
    data = ur5.model.createData()
    k = len(free_run) // 2
    J = pin.computeFrameJacobian(ur5.model, data, free_run.q[k], ur5.tool_frame_id, pin.LOCAL_WORLD_ALIGNED)
    w3 = np.sqrt(np.linalg.det(J[3:] @ J[3:].T))
    w6 = np.sqrt(abs(np.linalg.det(J @ J.T)))
    assert abs(w3 - w6) > 1e-3 * w3  # the two differ here, so the check below can tell them apart
    assert free_run.manipulability[k] == pytest.approx(w3, rel=1e-9)


# --------------------------------------------------------------------------------------------------
# crafted results: the verdict flips exactly at each limit
# --------------------------------------------------------------------------------------------------

N, NQ, DT = 40, 6, 0.01


def _crafted(**over) -> TrackingResult:
    """A run that passes: at rest in the middle of the joint ranges, on the reference, far from singular."""
    lo = np.array([-6.0, -6.0, -3.0, -6.0, -6.0, -6.0])
    hi = np.array([6.0, 5.0, 3.0, 6.0, 6.0, 6.0])
    eye = np.broadcast_to(np.eye(3), (N, 3, 3))
    base = dict(
        t=np.arange(N) * DT, q=np.zeros((N, NQ)), v=np.zeros((N, NQ)), rotation=eye,
        position=np.zeros((N, 3)), reference_rotation=eye, reference_position=np.zeros((N, 3)),
        reference_angular_velocity=np.zeros((N, 3)),
        angular_velocity=np.zeros((N, 3)), orientation_error=np.zeros(N), position_error=np.zeros(N),
        angular_velocity_error=np.zeros(N), manipulability=np.full(N, 0.1), solve_time=np.full(N, 1e-5),
        fallback=np.zeros(N, bool), position_lower=lo, position_upper=hi,
        velocity_limit=np.array([3.0, 3.0, 3.2, 3.2, 3.2, 3.2]),
        acceleration_limit=np.array([8.0, 8.0, 6.0, 6.0, 6.0, 6.0]), robot_name="crafted", tool_frame="tool",
        solver="osqp", position_mode="hold", dt=DT, joint_names=tuple(f"j{i}" for i in range(NQ)),
        initial_orientation_error=0.0, initial_position_error=0.0,
    )  # fmt: skip
    base.update(over)
    return TrackingResult(**base)


def _empty() -> TrackingResult:
    """A run of zero ticks."""
    e3 = np.zeros((0, 3))
    return _crafted(t=np.zeros(0), q=np.zeros((0, NQ)), v=np.zeros((0, NQ)), rotation=np.zeros((0, 3, 3)),
                    position=e3, reference_rotation=np.zeros((0, 3, 3)), reference_position=e3,
                    reference_angular_velocity=e3, angular_velocity=e3, orientation_error=np.zeros(0),
                    position_error=np.zeros(0), angular_velocity_error=np.zeros(0),
                    manipulability=np.zeros(0), solve_time=np.zeros(0),
                    fallback=np.zeros(0, bool))  # fmt: skip


def test_the_crafted_base_run_passes():
    s = _crafted().summary()
    assert s["passed"], s["reasons"]


JOINTS = range(NQ)


@pytest.mark.parametrize("joint", JOINTS)
@pytest.mark.parametrize("side", ["lower", "upper"])
def test_position_limit_flips_exactly_at_the_limit(joint, side):
    base = _crafted()
    bound = (base.position_lower if side == "lower" else base.position_upper)[joint]
    outward = -1.0 if side == "lower" else 1.0
    for factor, ok in ((1 - EPS, True), (1 + EPS, False)):
        q = np.zeros((N, NQ))
        q[N // 2 :, joint] = bound + outward * (factor - 1.0) * abs(bound)
        s = _crafted(q=q).summary()
        assert s["joint_position_limits_ok"] is ok, (side, factor)
        assert s["passed"] is ok, s["reasons"]
        if not ok:
            assert any(f"'j{joint}'" in r and f"{side} limit" in r for r in s["reasons"]), s["reasons"]
        span = base.position_upper[joint] - base.position_lower[joint]
        expected_margin = (1.0 - factor) * abs(bound) / span
        assert s["position_limit_margin_min"] == pytest.approx(expected_margin, rel=1e-6, abs=1e-15)


@pytest.mark.parametrize("joint", JOINTS)
@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_velocity_limit_flips_exactly_at_the_limit(joint, sign):
    limit = _crafted().velocity_limit[joint]
    for factor, ok in ((1 - EPS, True), (1 + EPS, False)):
        # ramp up within the acceleration limit, hold the speed, so only the velocity check can fail
        v = np.zeros((N, NQ))
        target = sign * factor * limit
        ramp = np.linspace(0.0, target, 21)[1:]
        v[1:21, joint] = ramp
        v[21:, joint] = target
        acc_limit = _crafted().acceleration_limit.copy()
        acc_limit[joint] = 1e3  # keep the ramp inside the acceleration limit
        s = _crafted(v=v, acceleration_limit=acc_limit).summary()
        assert s["joint_velocity_limits_ok"] is ok, (sign, factor)
        assert s["joint_acceleration_limits_ok"]
        assert s["passed"] is ok, s["reasons"]
        assert s["velocity_limit_usage"] == pytest.approx(factor, rel=1e-12)
        if not ok:
            assert any("velocity limit violated" in r and f"'j{joint}'" in r for r in s["reasons"])


@pytest.mark.parametrize("joint", JOINTS)
@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_acceleration_limit_flips_exactly_at_the_limit(joint, sign):
    base = _crafted()
    a = base.acceleration_limit[joint]
    for factor, ok in ((1 - EPS, True), (1 + EPS, False)):
        v = np.zeros((N, NQ))
        v[10:, joint] = sign * factor * a * DT  # one step of the speed: |dv/dt| = factor * a at tick 10
        s = _crafted(v=v).summary()
        assert s["joint_acceleration_limits_ok"] is ok, (sign, factor)
        assert s["joint_velocity_limits_ok"]
        assert s["passed"] is ok, s["reasons"]
        assert s["acceleration_limit_usage"] == pytest.approx(factor, rel=1e-9)
        if not ok:
            assert any("acceleration limit violated" in r and f"'j{joint}'" in r for r in s["reasons"])


def test_acceleration_from_rest_counts_at_the_first_tick():
    base = _crafted()
    v = np.zeros((N, NQ))
    v[:, 2] = base.acceleration_limit[2] * DT * (1 + EPS)  # already moving at t_0: a jump from rest
    s = _crafted(v=v).summary()
    assert not s["joint_acceleration_limits_ok"]


def test_rms_is_a_root_mean_square_not_a_mean():
    tol = Tolerances()
    for factor, ok in ((1 - EPS, True), (1 + EPS, False)):
        # half the ticks at a, half at 0: RMS = a / sqrt(2), mean = a / 2
        a = np.sqrt(2.0) * tol.orientation_error_rms * factor
        oe = np.where(np.arange(N) % 2 == 0, a, 0.0)
        s = _crafted(orientation_error=oe).summary()
        assert s["orientation_error_rms"] == pytest.approx(a / np.sqrt(2.0), rel=1e-12)
        assert s["orientation_error_max"] == pytest.approx(a, rel=1e-15)
        assert s["passed"] is ok, s["reasons"]


@pytest.mark.parametrize(
    "field, key, tol_name",
    [
        ("orientation_error", "orientation_error_max", "orientation_error_max"),
        ("position_error", "position_error_max", "position_error_max"),
    ],
)
def test_error_maxima_flip_exactly_at_the_tolerance(field, key, tol_name):
    tol = Tolerances(orientation_error_rms=1.0)  # only the maximum can fail
    limit = getattr(tol, tol_name)
    for factor, ok in ((1 - EPS, True), (1 + EPS, False)):
        e = np.zeros(N)
        e[N - 3] = factor * limit  # a single late spike
        s = _crafted(**{field: e}).summary(tol)
        assert s[key] == pytest.approx(factor * limit, rel=1e-15)
        assert s["passed"] is ok, s["reasons"]


def test_manipulability_flips_exactly_at_the_tolerance():
    tol = Tolerances()
    for factor, ok in ((1 + EPS, True), (1 - EPS, False)):
        w = np.full(N, 0.1)
        w[7] = factor * tol.min_manipulability
        s = _crafted(manipulability=w).summary()
        assert s["passed"] is ok, s["reasons"]
        if not ok:
            assert any(r.startswith("singular pass") for r in s["reasons"])


def test_fallbacks_fail_beyond_the_allowed_count():
    fb = np.zeros(N, bool)
    fb[5] = True
    assert not _crafted(fallback=fb).summary()["passed"]
    assert _crafted(fallback=fb).summary(Tolerances(max_fallbacks=1))["passed"]


def test_settle_time_masks_only_the_errors_before_it():
    oe = np.zeros(N)
    oe[2] = 1.0  # a large error at t = 0.02 s
    r = _crafted(orientation_error=oe)
    assert not r.summary()["passed"]
    assert r.summary(Tolerances(settle_time=0.025))["passed"]
    assert not r.summary(Tolerances(settle_time=0.015))["passed"]


def test_the_callers_arrays_keep_their_flags():
    q = np.zeros((N, NQ))
    r = _crafted(q=q)
    assert not r.q.flags.writeable and q.flags.writeable
    q[0, 0] = 1.0  # the caller may still write its own array (the result holds a read-only view)


def test_replace_keeps_the_result_consistent():
    # dataclasses.replace is how these tests craft runs: it must re-freeze the arrays
    r = dataclasses.replace(_crafted(), q=np.ones((N, NQ)))
    assert not r.q.flags.writeable


# --------------------------------------------------------------------------------------------------
# how the run ends: can the arm still stop?
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_a_run_ending_too_fast_near_a_limit_fails_exactly_when_it_cannot_stop(sign):
    base = _crafted()
    j = 3
    a, vmax = base.acceleration_limit[j], base.velocity_limit[j]
    speed = 0.5 * vmax
    brake = speed**2 / (2 * a)
    bound = base.position_upper[j] if sign > 0 else base.position_lower[j]
    for factor, ok in ((1 + EPS, True), (1 - EPS, False)):
        room = factor * brake
        v = np.zeros((N, NQ))
        v[:, j] = sign * np.minimum(np.arange(N) * a * DT * 0.9, speed)  # ramp within the limits
        q = np.zeros((N, NQ))
        q[-1, j] = bound - sign * (room + speed * DT)  # after the last tick: `room` rad from the limit
        s = _crafted(v=v, q=q).summary()
        assert s["final_joint_speed_max"] == pytest.approx(speed, rel=1e-12)
        assert s["final_velocity_usage"] == pytest.approx(0.5, rel=1e-12)
        assert s["final_stop_time"] == pytest.approx(speed / a, rel=1e-12)
        assert s["stops_within_position_limits"] is ok, factor
        assert s["passed"] is ok, s["reasons"]
        if not ok:
            assert any("cannot stop" in r and f"'j{j}'" in r for r in s["reasons"]), s["reasons"]


def test_a_run_ending_at_rest_reports_zero_final_speed(ur5, spline):
    run = track(ur5, spline, dt=0.004)  # tool position held, no noise: no free direction left to drift
    s = run.summary()
    assert s["final_joint_speed_max"] == pytest.approx(float(np.max(np.abs(run.v[-1]))), rel=1e-15)
    assert s["final_joint_speed_max"] < 1e-2  # a rest-to-rest spline: the arm ends (nearly) at rest
    assert s["stops_within_position_limits"] and s["passed"]
    assert s["stops_within_position_limits"]


# --------------------------------------------------------------------------------------------------
# exactly at a limit, the limit slack, infinite limits, the reasons' figures
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["position_lower", "position_upper", "velocity", "acceleration"])
def test_exactly_at_each_limit_passes(kind):
    base = _crafted()
    j = 2
    q, v = np.zeros((N, NQ)), np.zeros((N, NQ))
    over: dict = {}
    if kind == "position_lower":
        q[5:, j] = base.position_lower[j]
    elif kind == "position_upper":
        q[5:, j] = base.position_upper[j]
    elif kind == "velocity":
        v[1:, j] = base.velocity_limit[j]
        over["acceleration_limit"] = np.full(NQ, 1e6)
    else:
        v[10:, j] = 0.5  # a step of exactly a_max dt: dv/dt = a_max (to rounding)
        over["acceleration_limit"] = np.full(NQ, 0.5 / DT)
    s = _crafted(q=q, v=v, **over).summary()
    assert s["passed"], s["reasons"]
    usage = {"velocity": "velocity_limit_usage", "acceleration": "acceleration_limit_usage"}.get(kind)
    if usage:
        assert s[usage] == pytest.approx(1.0, rel=1e-12)
    else:
        assert s["position_limit_margin_min"] == 0.0


@pytest.mark.parametrize("bound", [0.5, 6.0])
def test_the_position_slack_is_relative_to_max_one_and_the_bound(bound):
    lt = Tolerances().limit_tolerance
    slack = lt * max(1.0, bound)
    lo, hi = np.full(NQ, -bound), np.full(NQ, bound)
    for extra, ok in ((0.5 * slack, True), (1.5 * slack, False)):
        for side in (-1.0, 1.0):
            q = np.zeros((N, NQ))
            q[-1, 4] = side * (bound + extra)
            s = _crafted(q=q, position_lower=lo, position_upper=hi).summary()
            assert s["joint_position_limits_ok"] is ok, (bound, extra, side)


def test_infinite_position_limits_are_left_out_of_the_margin():
    base = _crafted()
    lo, hi = base.position_lower.copy(), base.position_upper.copy()
    lo[0], hi[0] = -np.inf, np.inf  # a continuous joint
    q = np.zeros((N, NQ))
    q[:, 0] = 1e3
    q[:, 1] = 0.5 * hi[1]  # margin of joint 1: (hi - q) / span
    s = _crafted(q=q, position_lower=lo, position_upper=hi).summary()
    assert s["passed"], s["reasons"]
    expected = min((0.5 * hi[1]) / (hi[1] - lo[1]), 3.0 / 6.0)
    assert s["position_limit_margin_min"] == pytest.approx(expected, rel=1e-12)


def test_the_summary_describes_the_run():
    r = _crafted(initial_orientation_error=2e-9, initial_position_error=3e-9)
    s = r.summary()
    described = (s["robot"], s["tool_frame"], s["solver"], s["position_mode"])  # as given
    assert described == ("crafted", "tool", "osqp", "hold")
    assert s["ticks"] == N and s["dt"] == DT
    assert s["duration"] == pytest.approx((N - 1) * DT, rel=1e-15)
    assert s["initial_orientation_error"] == 2e-9 and s["initial_position_error"] == 3e-9
    assert s["tolerances"] == dataclasses.asdict(Tolerances())


def test_an_empty_run_fails_and_reports_zeros():
    r = _empty()
    s = r.summary()
    assert not s["passed"] and s["reasons"][0] == "empty run"
    for key in ("orientation_error_rms", "orientation_error_max", "position_error_max",
                "angular_velocity_error_max", "velocity_limit_usage", "acceleration_limit_usage",
                "position_limit_margin_min", "min_manipulability", "solve_time_median",
                "duration"):  # fmt: skip
        assert s[key] == 0.0, key
    assert s["joint_velocity_limits_ok"] and s["joint_acceleration_limits_ok"] and s["ticks"] == 0


def test_reasons_name_the_joint_the_time_and_the_figures():
    base = _crafted()
    q, v = np.zeros((N, NQ)), np.zeros((N, NQ))
    q[17, 1] = base.position_upper[1] + 0.25
    v[23:, 4] = 1.1 * base.velocity_limit[4]
    oe, w = np.zeros(N), np.full(N, 0.1)
    oe[31] = 0.01
    w[29] = 1e-4
    acc = np.full(NQ, 1e6)
    s = _crafted(q=q, v=v, orientation_error=oe, manipulability=w, acceleration_limit=acc).summary()
    text = "\n".join(s["reasons"])
    assert "joint 'j1' at t = 0.17 s is 0.25 rad above its upper limit (5.25 vs 5 rad)" in text
    assert "joint velocity limit violated: joint 'j4' at t = 0.23 s: |3.52| rad/s > limit 3.2 rad/s" in text
    assert "orientation error max 0.01 rad > tolerance 0.005 rad at t = 0.31 s" in text
    assert "singular pass: manipulability 0.0001 < 0.001 at t = 0.29 s" in text


def test_reasons_fall_back_to_the_joint_index_without_names():
    q = np.zeros((N, NQ))
    q[3, 5] = -7.0
    s = _crafted(q=q, joint_names=()).summary()
    assert any("joint '5'" in r and "below its lower limit" in r for r in s["reasons"]), s["reasons"]


@pytest.mark.parametrize("field", [f.name for f in dataclasses.fields(Tolerances)])
@pytest.mark.parametrize("bad", [-1e-3, float("nan"), float("inf"), True, "0.1", None, 10**400])
def test_every_tolerance_refuses_what_is_not_a_finite_number_at_least_zero(field, bad):
    from planner.errors import InputError

    with pytest.raises(InputError, match=f"tolerance {field} must be a finite number >= 0"):
        Tolerances(**{field: bad})
    Tolerances(**{field: 0})  # zero is allowed for every field


def test_summary_refuses_what_is_not_tolerances():
    from planner.errors import InputError

    with pytest.raises(InputError, match="tolerances must be a Tolerances, got dict"):
        _crafted().summary({"orientation_error_max": 1.0})


# --------------------------------------------------------------------------------------------------
# from the first mutation sample: exact slack, the reasons' times, the solver's binding record
# --------------------------------------------------------------------------------------------------


def test_exactly_at_the_slack_edge_still_passes():
    base = _crafted()
    lt = Tolerances().limit_tolerance
    hi = base.position_upper
    q = np.zeros((N, NQ))
    q[-1, 1] = hi[1] + lt * max(1.0, abs(hi[1]))  # the last value the check accepts (computed alike)
    assert _crafted(q=q).summary()["joint_position_limits_ok"]
    v = np.zeros((N, NQ))
    a = np.full(NQ, 1.0)
    v[5:, 0] = (1.0 + max(lt, 1e-9)) * DT  # |dv/dt| / a = 1 + slack, to rounding at most
    s = _crafted(v=v, acceleration_limit=a).summary()
    assert s["acceleration_limit_usage"] <= 1.0 + max(lt, 1e-9) or not s["joint_acceleration_limits_ok"]
    assert s["joint_acceleration_limits_ok"] == (s["acceleration_limit_usage"] <= 1.0 + max(lt, 1e-9))


def test_the_position_error_reason_names_the_time_of_the_maximum():
    pe = np.zeros(N)
    pe[27] = 0.01
    s = _crafted(position_error=pe).summary()
    assert any("position error max 0.01 m > tolerance 0.001 m at t = 0.27 s" in r for r in s["reasons"])


def _binding(codes: dict[int, list[tuple[int, int]]]) -> np.ndarray:
    """A binding record: per tick, 2 bits per joint (1 acceleration, 2 velocity, 3 position)."""
    out = np.zeros(N)
    for k, pairs in codes.items():
        out[k] = float(sum(s << (2 * a) for a, s in pairs))
    return out


def test_the_binding_record_decodes_per_joint_and_limit_and_is_read_only():
    rec = _binding({3: [(0, 1)], 4: [(0, 1), (5, 3)], 9: [(2, 2)], 10: [(5, 3)]})
    r = _crafted(binding=rec)
    assert not r.binding.flags.writeable
    assert rec.flags.writeable  # the caller's array is not made read-only behind its back
    ticks = {key: list(v) for key, v in r.binding_ticks().items()}
    assert ticks == {("j0", "acceleration"): [3, 4], ("j5", "position"): [4, 10], ("j2", "velocity"): [9]}
    assert _crafted().binding_ticks() == {}


def test_binding_reasons_come_from_the_record_and_name_each_kind():
    rec = _binding({k: [(5, 3)] for k in range(12, 30)} | {k: [(1, 2)] for k in range(20, 24)}
                   | {25: [(3, 1)], 26: [(3, 1), (4, 1)], 27: [(4, 1)], 28: [(4, 1)]})  # fmt: skip
    oe = np.zeros(N)
    oe[30] = 0.02  # a missed tolerance: the binding limits are named as the cause
    s = _crafted(binding=rec, orientation_error=oe).summary()
    text = "\n".join(s["reasons"])
    # j5 at 12..29 except the 8 ticks the later entries take over: 10 ticks
    assert "joint position limit binding: joint 'j5' held at its position limit [-6, 6] rad at t = 0.12 s " \
           "and on 10 of 40 ticks (25%, from the solver's active set)" in text
    assert "joint velocity limit binding: joint 'j1' held at its velocity limit 3 rad/s at t = 0.2 s and " \
           "on 4 of 40 ticks" in text
    # the acceleration limit bound longest by j4 (3 ticks) rather than j3 (2 ticks)
    assert "joint acceleration limit binding: joint 'j4' held at its acceleration limit 6 rad/s^2 at " \
           "t = 0.26 s and on 3 of 40 ticks" in text
    assert text.count("limit binding") == 3
    assert "the reference asks for more than the joint limits allow" in text
    # without a missed tolerance, binding is no reason to fail
    assert _crafted(binding=rec).summary()["passed"]


def test_usage_based_binding_reasons_for_a_result_without_a_record():
    base = _crafted()
    v = np.zeros((N, NQ))
    v[15:, 2] = base.velocity_limit[2]  # at the limit from t = 0.15 s on
    oe = np.zeros(N)
    oe[35] = 0.02
    acc = np.full(NQ, 1e6)
    s = _crafted(v=v, orientation_error=oe, acceleration_limit=acc).summary()
    assert any("joint velocity limit binding: joint 'j2' reached its limit 3.2 rad/s at t = 0.15 s (25 "
               "ticks at a limit)" in r for r in s["reasons"]), s["reasons"]


def test_an_empty_run_reports_how_it_ends_as_at_rest():
    r = _empty()
    s = r.summary()
    assert (s["final_joint_speed_max"], s["final_velocity_usage"], s["final_stop_time"]) == (0.0, 0.0, 0.0)
    assert s["stops_within_position_limits"] is True


def test_final_motion_with_more_configuration_than_velocity_coordinates():
    # a configuration with one more coordinate than the velocity (a continuous joint as cos/sin): the
    # speed figures come from v; the stop check needs q = angles and is left out (reported as True)
    base = _crafted()
    q = np.zeros((N, NQ + 1))
    v = np.zeros((N, NQ))
    v[:, 2] = np.minimum(np.arange(N) * 0.05, 1.6)  # ends at 1.6 rad/s within both limits
    lo, hi = np.append(base.position_lower, -1.0), np.append(base.position_upper, 1.0)
    s = _crafted(q=q, v=v, position_lower=lo, position_upper=hi).summary()
    assert s["final_joint_speed_max"] == pytest.approx(1.6, rel=1e-12)
    assert s["final_velocity_usage"] == pytest.approx(1.6 / 3.2, rel=1e-12)
    assert s["final_stop_time"] == pytest.approx(1.6 / 6.0, rel=1e-12)
    assert s["stops_within_position_limits"] is True


def test_errors_name_the_item():
    from planner.errors import InputError

    with pytest.raises(InputError) as info:
        Tolerances(orientation_error_max=-1.0)
    assert info.value.item == "orientation_error_max"
    with pytest.raises(InputError) as info:
        _crafted().summary(3)
    assert info.value.item == "tolerances"


def test_a_non_finite_record_names_its_first_time_only_for_per_tick_arrays():
    oe = np.zeros(N)
    oe[13] = np.nan
    s = _crafted(orientation_error=oe).summary()
    assert any(r == f"orientation_error is not finite (1 of {N} rows, first at t = 0.13 s): the run is not "
                    "checked" for r in s["reasons"]), s["reasons"]
    lim = _crafted().velocity_limit.copy()
    lim[3] = np.inf
    s = _crafted(velocity_limit=lim).summary()
    assert any(r == f"velocity_limit is not finite (1 of {NQ} rows): the run is not checked"
               for r in s["reasons"]), s["reasons"]
    lo = _crafted().position_lower.copy()
    lo[0] = np.inf  # +inf is no lower limit: refused (only -inf means "none")
    reasons = _crafted(position_lower=lo).summary()["reasons"]
    assert any(r.startswith("position_lower is not finite") for r in reasons)


def test_a_single_kind_of_binding_is_named_and_unnamed_joints_fall_back_to_their_index():
    rec = _binding({k: [(4, 2)] for k in range(5, 9)})  # velocity only
    oe = np.zeros(N)
    oe[20] = 0.02
    for names, label in ((tuple(f"j{i}" for i in range(NQ)), "j4"), ((), "4")):
        s = _crafted(binding=rec, orientation_error=oe, joint_names=names).summary()
        text = "\n".join(s["reasons"])
        assert f"joint velocity limit binding: joint '{label}' held at its velocity limit 3.2 rad/s" in text
        assert text.count("limit binding") == 1


def test_a_clearance_verdict_joins_the_summary():
    class FakeClearance:  # what planner.collision.clearance.Clearances gives the summary
        def summary(self):
            return {"min_clearance": 0.012, "collision_free": True}

        def reasons(self):
            return []

    s = _crafted(clearance=FakeClearance()).summary()
    assert s["min_clearance"] == 0.012 and s["collision_free"] is True and s["passed"]


@pytest.mark.parametrize(("q0", "cause"), [
    (None, "the start solved from the home posture did not reach the first waypoint"),
    ([0.0] * NQ, "the given q0 does not put the tool on the first waypoint"),
])  # fmt: skip
def test_an_off_reference_start_names_its_cause(q0, cause):
    oe = np.full(N, 0.01)  # the whole run off by 0.01 rad: missed because of the start
    s = _crafted(orientation_error=oe, initial_orientation_error=0.01, options={"q0": q0}).summary()
    assert f"the run started off the reference by 0.01 rad (tolerance 0.005): {cause}" in s["reasons"]
