"""Limits of the differential IK: box limits can be composed, and general rows ``G v <= h`` follow
the protocol, bind exactly and reach ``build``'s problem and ``track``."""

from __future__ import annotations

from types import SimpleNamespace as NS

import numpy as np
import pinocchio as pin
import pytest
import qpsolvers
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.errors import InputError
from planner.ik import (
    AccelerationLimit,
    ConfigurationLimit,
    DifferentialIK,
    GeneralLimit,
    LinearLimit,
    VelocityLimit,
)
from planner.trajectories.orientation import OrientationSpline
from planner.validation.tracking import track

DT = 1e-3


@pytest.fixture(scope="module")
def home(ur5):
    return DifferentialIK(ur5).tool_pose(ur5.q_home)


def far_tick(ur5, home):
    R0, _ = home
    sample = NS(rotation=pin.exp3(np.array([0.0, 0.0, 0.3])) @ R0, angular_velocity=np.array([0.0, 0.0, 1.0]))
    return np.array(ur5.q_home), np.zeros(6), sample


def unconstrained_row(ur5, home):
    """A row ``g . v <= h`` that the command without it violates by a margin (half its value)."""
    q, v0, sample = far_tick(ur5, home)
    v = DifferentialIK(ur5).step(q, v0, sample, DT)
    g = np.zeros(6)
    i = int(np.argmax(np.abs(v)))
    g[i] = np.sign(v[i])
    g[(i + 1) % 6] = 0.5
    return g, 0.5 * float(g @ v)


@pytest.mark.parametrize("solver", ["box", "daqp", "quadprog", "osqp"])
def test_a_binding_general_row_is_respected(ur5, home, solver):
    g, h = unconstrained_row(ur5, home)
    q, v0, sample = far_tick(ur5, home)
    boxes = [ConfigurationLimit(), VelocityLimit(), AccelerationLimit()]
    ik = DifferentialIK(ur5, solver=solver, limits=[*boxes, LinearLimit([g], [h], name="wall")])
    problem = ik.build(q, v0, sample, DT)
    np.testing.assert_array_equal(problem.G, [g])
    np.testing.assert_array_equal(problem.h, [h])
    v, info = ik.step(q, v0, sample, DT, explain=True)
    tol = 1e-9  # OSQP too: its iterate is polished on the active set (rows and bounds)
    assert g @ v <= h + tol
    assert g @ v == pytest.approx(h, abs=tol)  # it binds
    assert ("wall", 0) in info.rows
    reference = qpsolvers.solve_problem(problem, solver="quadprog").x
    np.testing.assert_allclose(v, reference, atol=tol)
    assert np.all(v >= problem.lb - 1e-12) and np.all(v <= problem.ub + 1e-12)


class Probe:
    """A general limit that checks what the protocol promises about ``data``, and binds nothing."""

    name = "probe"

    def __init__(self, frame_id):
        self.frame_id, self.calls = frame_id, 0

    def constraint(self, model, data, q, v_prev, dt):
        fresh = model.createData()
        pin.computeJointJacobians(model, fresh, q)
        pin.updateFramePlacements(model, fresh)
        for f in range(model.nframes):
            np.testing.assert_allclose(data.oMf[f].homogeneous, fresh.oMf[f].homogeneous, atol=1e-12)
        np.testing.assert_allclose(data.J, fresh.J, atol=1e-12)
        assert v_prev.shape == (model.nv,) and dt == DT
        self.calls += 1
        return None


def test_a_general_limit_sees_current_kinematics_and_none_keeps_the_box_path(ur5, home, rng):
    probe = Probe(ur5.tool_frame_id)
    assert isinstance(probe, GeneralLimit)
    ik = DifferentialIK(ur5, limits=[ConfigurationLimit(), VelocityLimit(), AccelerationLimit(), probe])
    plain = DifferentialIK(ur5)
    R0, _ = home
    for _ in range(5):
        q = np.array(ur5.q_home) + rng.normal(0.0, 0.3, 6)
        v_prev = rng.uniform(-0.2, 0.2, 6)
        sample = NS(rotation=pin.exp3(rng.normal(0, 0.2, 3)) @ R0, angular_velocity=rng.normal(0, 1, 3))
        ik.reset()
        plain.reset()
        np.testing.assert_array_equal(ik.step(q, v_prev, sample, DT), plain.step(q, v_prev, sample, DT))
        assert ik.build(q, v_prev, sample, DT).G is None
    assert probe.calls == 10


def test_track_applies_extra_limits_at_every_tick(ur5, home):
    R0, _ = home
    spline = OrientationSpline([0.0, 0.5], np.array([R0, pin.exp3(np.array([0.0, 0.0, 0.4])) @ R0]))
    free = track(ur5, spline, q0=ur5.q_home)
    i = int(np.argmax(np.abs(free.v).max(axis=0)))
    cap = 0.5 * float(np.abs(free.v[:, i]).max())
    g = np.zeros(6)
    g[i] = np.sign(free.v[np.argmax(np.abs(free.v[:, i])), i])
    run = track(ur5, spline, q0=ur5.q_home, limits=[LinearLimit([g], [cap], name="cap")])
    assert np.all(run.v @ g <= cap + 1e-9)
    assert np.max(run.v @ g) == pytest.approx(cap, abs=1e-9)
    assert run.solver == "box" and not run.fallback.any()


def test_a_box_limit_given_to_track_replaces_the_default(ur5, home):
    R0, _ = home
    spline = OrientationSpline([0.0, 0.3], np.array([R0, pin.exp3(np.array([0.0, 0.0, 0.4])) @ R0]))
    slow = np.full(6, 0.5)
    run = track(ur5, spline, q0=ur5.q_home, limits=[VelocityLimit(slow)])
    assert np.abs(run.v).max() == pytest.approx(0.5, abs=1e-12)


def test_left_out_limits_are_not_applied(ur5, home):
    q, v0, sample = far_tick(ur5, home)
    box = DifferentialIK(ur5, limits=[ConfigurationLimit(), VelocityLimit()]).build(q, v0, sample, DT)
    full = DifferentialIK(ur5).build(q, v0, sample, DT)
    np.testing.assert_allclose(full.ub - full.lb, 2 * ur5.acceleration_limit * DT)
    assert np.all(box.ub - box.lb > 2 * ur5.acceleration_limit * DT)  # no acceleration box
    assert np.all(np.abs(box.ub) <= ur5.velocity_limit + 1e-12)


@pytest.mark.parametrize("limits, match", [
    ([VelocityLimit(), VelocityLimit()], "two VelocityLimits: give each box limit once"),
    (["wall"], r"unknown limit 'wall': limits are ConfigurationLimit"),
    ([VelocityLimit(limit=[1.0, 2.0])], r"VelocityLimit.limit must have shape \(6,\)"),
    ([AccelerationLimit(limit=-1.0)], r"AccelerationLimit.limit\[0\] must be positive, got -1.0"),
    ([ConfigurationLimit(lower=1.0, upper=0.0)], r"lower\[0\] = 1.0 > upper\[0\] = 0.0"),
])  # fmt: skip
def test_bad_limits_are_refused(ur5, limits, match):
    with pytest.raises(InputError, match=match):
        DifferentialIK(ur5, limits=limits)


@pytest.mark.parametrize("G, h, match", [
    (np.ones((2, 6)), [1.0], r"LinearLimit 'w': G must be \(m, nv\) and h \(m,\), got \(2, 6\) and \(1,\)"),
    ([[np.nan] * 6], [1.0], "LinearLimit 'w': G and h must be finite"),
])  # fmt: skip
def test_bad_linear_limits_are_refused(G, h, match):
    with pytest.raises(InputError, match=match):
        LinearLimit(G, h, name="w")


class Broken:
    name = "broken"

    def constraint(self, model, data, q, v_prev, dt):
        return np.ones((1, 5)), np.ones(1)


def test_a_limit_returning_wrong_rows_is_named(ur5, home):
    q, v0, sample = far_tick(ur5, home)
    with pytest.raises(InputError, match=r"limit 'broken' returned G \(1, 5\) and h \(1,\); expected \(m, 6"):
        DifferentialIK(ur5, limits=[Broken()]).step(q, v0, sample, DT)
    with pytest.raises(InputError, match=r"LinearLimit 'w': G has 5 columns, the robot has nv = 6 joints"):
        DifferentialIK(ur5, limits=[LinearLimit(np.ones((1, 5)), [1.0], name="w")]).step(q, v0, sample, DT)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(u=st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6), dt=st.sampled_from([0.05, 1.0, 30.0]),
       brake=st.booleans())  # fmt: skip
def test_a_large_dt_never_steps_past_the_joint_limits(ur5, home, u, dt, brake):
    """Any q (also right at a limit), any dt: q + v dt stays within the position limits (the position
    bound is at most (q_max - q) / dt; from rest every joint can brake)."""
    lo, hi = ur5.position_lower, ur5.position_upper
    q = lo + np.asarray(u) * (hi - lo)
    R0, _ = home
    sample = NS(rotation=pin.exp3(np.array([1.0, -0.5, 0.3])) @ R0, angular_velocity=np.array([3.0, 0, -2]))
    limits = None if brake else [ConfigurationLimit(), VelocityLimit()]
    v = DifferentialIK(ur5, limits=limits).step(q, np.zeros(6), sample, dt)
    assert np.all(q + v * dt <= hi + 1e-9) and np.all(q + v * dt >= lo - 1e-9)


def test_without_daqp_general_rows_go_to_osqp_exactly(ur5, home, monkeypatch):
    """DAQP is an extra: without it, the box solver's ticks with rows use OSQP (a core dependency),
    polished to the same optimum."""
    g, h = unconstrained_row(ur5, home)
    q, v0, sample = far_tick(ur5, home)
    wall = LinearLimit([g], [h], name="wall")
    with_daqp = DifferentialIK(ur5, limits=[wall]).step(q, v0, sample, DT)
    from planner.ik import backends

    real = backends.installed
    monkeypatch.setattr(backends, "installed", lambda name: name != "daqp" and real(name))
    ik = DifferentialIK(ur5, limits=[wall])
    assert ik._general_backend.name == "osqp"
    v = ik.step(q, v0, sample, DT)
    assert g @ v <= h + 1e-9
    np.testing.assert_allclose(v, with_daqp, atol=1e-9)


def test_rows_the_box_solution_meets_keep_it_and_skip_the_general_backend(ur5, home, monkeypatch):
    """A row with slack at the box QP's solution: the step is the box step without the row, bit for
    bit, and the general backend is never called (the box minimiser lies in the smaller set)."""
    g, _ = unconstrained_row(ur5, home)
    q, v0, sample = far_tick(ur5, home)
    free = DifferentialIK(ur5).step(q, v0, sample, DT)
    loose = LinearLimit([g, -g], [float(g @ free) + 1e-3, 1.0], name="loose")
    ik = DifferentialIK(ur5, limits=[ConfigurationLimit(), VelocityLimit(), AccelerationLimit(), loose])

    def no_call(*args, **kwargs):
        raise AssertionError("the general backend was called for rows that do not bind")

    monkeypatch.setattr(ik._general_backend, "solve", no_call)
    v, info = ik.step(q, v0, sample, DT, explain=True)
    np.testing.assert_array_equal(v, free)
    assert info.rows == () and ik.last_status == "solved" and not ik.last_fallback


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([0.2, 0.9, 1.0, 1.5]))
def test_box_first_or_daqp_the_step_is_the_qp_solution_with_its_rows(ur5, home, seed, scale):
    """Random rows, binding or not (``scale`` < 1 cuts into the box step, 1 puts it on the row,
    > 1 leaves slack): the box solver's step meets every row and equals quadprog's solution of the
    same problem, rows included."""
    rng = np.random.default_rng(seed)
    q, v0, sample = far_tick(ur5, home)
    free = DifferentialIK(ur5).step(q, v0, sample, DT)
    G = rng.normal(size=(3, 6))
    along = G @ free
    h = np.where(along > 0, scale * along, np.abs(along) + 0.1)  # rows the box step points away from: slack
    ik = DifferentialIK(ur5, limits=[LinearLimit(G, h, name="rows")])
    problem = ik.build(q, v0, sample, DT)
    v = ik.step(q, v0, sample, DT)
    assert np.all(G @ v <= h + 1e-9)
    reference = qpsolvers.solve_problem(problem, solver="quadprog").x
    np.testing.assert_allclose(v, reference, atol=1e-8)
