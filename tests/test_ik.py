"""The QP differential IK: convergence, the QP it builds, its constraint boxes, backends, bad input."""

from __future__ import annotations

import itertools
from types import SimpleNamespace as NS

import numpy as np
import pinocchio as pin
import pytest
import qpsolvers
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.errors import InputError, LimitError, QPSolveError
from planner.ik import DifferentialIK, IKGains, make_backend
from planner.ik._kernels import log3 as _log3

DT = 1e-3


def static_target(rotation, position=None):
    return NS(rotation=rotation, angular_velocity=np.zeros(3), position=position)


@pytest.fixture(scope="module")
def home_pose(ur5):
    return DifferentialIK(ur5).tool_pose(ur5.q_home)


rotvecs = st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=3, max_size=3).map(np.array)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    axis=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).filter(lambda a: np.linalg.norm(a) > 0.1),
    angle=st.one_of(
        st.floats(0.0, np.pi),
        st.floats(0.0, 1e-6),
        st.floats(np.pi - 1e-3, np.pi),
        st.floats(np.pi - 0.15, np.pi - 0.13),  # around the switch of the kernel's two branches
        st.just(np.pi),
    ),
)
def test_kernel_log3_agrees_with_pinocchio(axis, angle):
    w = angle * np.asarray(axis) / np.linalg.norm(axis)
    M = pin.exp3(w)
    out = np.zeros(3)
    theta = _log3(M, out)
    assert theta == pytest.approx(np.linalg.norm(out), abs=1e-15)
    np.testing.assert_allclose(pin.exp3(out), M, atol=2e-15)  # a logarithm of M, always
    if angle < np.pi - 1e-6:  # away from the half turn, where -w is as good as w: the same vector
        np.testing.assert_allclose(out, pin.log3(M), atol=1e-12)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(rotvec=rotvecs.filter(lambda w: 0.05 < np.linalg.norm(w) < 1.0))
def test_static_solve_error_decreases_to_the_target(ur5, home_pose, rotvec):
    R0, _ = home_pose
    target = static_target(pin.exp3(rotvec) @ R0)
    ik = DifferentialIK(ur5)
    sol = ik.solve_static(ur5.q_home, target)
    assert sol.converged and sol.iterations <= 12
    err = [np.hypot(*e) for e in sol.history]
    assert all(b < a for a, b in itertools.pairwise(err)), err
    R, p = ik.tool_pose(sol.q)
    assert np.linalg.norm(pin.log3(R.T @ target.rotation)) < 1e-9
    assert np.linalg.norm(p - home_pose[1]) < 1e-9  # the position was held


def test_closed_loop_steps_reach_a_static_target(ur5, home_pose):
    """At 1 kHz, within velocity and acceleration limits, the error goes to zero and stays there.

    The posture pull is made negligible here: on a six-joint arm it has no free direction to act in,
    so it biases the fixed point by about ``w_q k_q |q_home - q| / (w_o k_o)`` (a few 1e-6 rad with
    these gains); ``test_posture_bias_is_as_stated`` checks that figure.
    """
    R0, p0 = home_pose
    target = static_target(pin.exp3(np.array([0.1, -0.2, 0.15])) @ R0)
    ik = DifferentialIK(ur5, orientation_gain=10.0, position_gain=10.0, posture_gain=1e-9)
    q, v = np.array(ur5.q_home), np.zeros(6)
    errors = []
    for _ in range(2500):
        v = ik.step(q, v, target, DT)
        errors.append(ik._logerr[0, 0])
        q = pin.integrate(ur5.model, q, v * DT)
    R, p = ik.tool_pose(q)
    assert np.linalg.norm(pin.log3(R.T @ target.rotation)) < 1e-8
    assert np.linalg.norm(p - p0) < 1e-8
    assert max(errors[-500:]) < 1e-6 < errors[0]


def test_posture_bias_is_as_stated(ur5, home_pose):
    R0, _ = home_pose
    target = static_target(pin.exp3(np.array([0.1, -0.2, 0.15])) @ R0)
    ik = DifferentialIK(ur5, orientation_gain=10.0, position_gain=10.0)
    q = ik.solve_static(ur5.q_home, target).q
    v = np.zeros(6)
    for _ in range(1000):
        v = ik.step(q, v, target, DT)
        q = pin.integrate(ur5.model, q, v * DT)
    g = ik.gains
    bound = g.posture_weight * g.posture_gain * np.linalg.norm(ur5.q_home - q) / (
        g.orientation_weight * g.orientation_gain) * np.linalg.norm(
        np.linalg.inv(pin.computeFrameJacobian(ur5.model, ur5.model.createData(), q, ur5.tool_frame_id,
                                               pin.LOCAL_WORLD_ALIGNED)), 2)  # fmt: skip
    error = ik._logerr[0, 0]
    assert 0.05 * bound < error < bound


def test_feedback_is_the_world_frame_attitude_error(ur5, home_pose):
    """Without feed-forward, the commanded tool rotation is along R Log(R^T R_ref) (world frame)."""
    R0, _ = home_pose
    R_ref = pin.exp3(np.array([0.0, 0.0, 1e-5])) @ R0  # a small error about world z (no box binds)
    ik = DifferentialIK(ur5, position="free", posture_weight=0.0, damping=1e-9)
    q = np.array(ur5.q_home)
    v = ik.step(q, np.zeros(6), static_target(R_ref), DT)
    J = pin.computeFrameJacobian(ur5.model, ur5.model.createData(), q, ur5.tool_frame_id,
                                 pin.LOCAL_WORLD_ALIGNED)  # fmt: skip
    omega = J[3:] @ v
    expected = ik.gains.orientation_gain * R0 @ pin.log3(R0.T @ R_ref)
    np.testing.assert_allclose(omega, expected, rtol=1e-6, atol=1e-9)
    assert abs(expected[2]) > 10 * np.abs(expected[:2]).max()  # about world z, as constructed


def test_feed_forward_gives_the_reference_rate_on_target(ur5, home_pose):
    R0, _ = home_pose
    omega_ref = np.array([0.2, -0.1, 0.3])
    sample = NS(rotation=R0, angular_velocity=omega_ref)
    ik = DifferentialIK(ur5)
    # start already moving with the rate, so the acceleration limit does not bind
    q = np.array(ur5.q_home)
    J = pin.computeFrameJacobian(ur5.model, ur5.model.createData(), q, ur5.tool_frame_id,
                                 pin.LOCAL_WORLD_ALIGNED)  # fmt: skip
    v_prev = np.linalg.solve(J, np.concatenate([np.zeros(3), omega_ref]))
    v = ik.step(q, v_prev, sample, DT)
    np.testing.assert_allclose(J[3:] @ v, omega_ref, atol=1e-4)
    np.testing.assert_allclose(J[:3] @ v, 0.0, atol=1e-4)


@pytest.mark.parametrize("solver", ["osqp", "daqp", "quadprog"])
def test_build_is_the_problem_step_solves(ur5, home_pose, solver):
    R0, _ = home_pose
    sample = NS(rotation=pin.exp3(np.array([0.3, 0.2, -0.1])) @ R0, angular_velocity=np.array([1.0, 0, 2]))
    ik = DifferentialIK(ur5, solver=solver)
    q, v_prev = np.array(ur5.q_home), np.array([0.5, -0.2, 0.1, 0.0, 0.3, -0.4])
    problem = ik.build(q, v_prev, sample, DT)
    assert isinstance(problem, qpsolvers.Problem)
    assert problem.P.shape == (6, 6) and np.allclose(problem.P, problem.P.T)
    assert np.all(problem.lb <= problem.ub)
    v = ik.step(q, v_prev, sample, DT)
    reference = qpsolvers.solve_problem(problem, solver="quadprog").x
    np.testing.assert_allclose(v, reference, atol=1e-9)
    # the generic qpsolvers path gives the same command
    generic = DifferentialIK(ur5, solver=solver, direct=False)
    np.testing.assert_allclose(generic.step(q, v_prev, sample, DT), reference, atol=1e-5)


def test_osqp_public_api_path_gives_the_same_command(ur5, home_pose):
    """The fast path calls the binding behind osqp.OSQP; without it, the public update/solve is used."""
    R0, _ = home_pose
    sample = NS(rotation=pin.exp3(np.array([0.3, 0.2, -0.1])) @ R0, angular_velocity=np.array([1.0, 0, 2]))
    q, v_prev = np.array(ur5.q_home), np.array([0.5, -0.2, 0.1, 0.0, 0.3, -0.4])
    fast, public = DifferentialIK(ur5, solver="osqp"), DifferentialIK(ur5, solver="osqp")
    public._backend._raw = None
    v_public, v_fast = public.step(q, v_prev, sample, DT), fast.step(q, v_prev, sample, DT)
    np.testing.assert_allclose(v_public, v_fast, atol=1e-12)
    assert public._backend.polished == fast._backend.polished == 1


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1))
def test_osqp_polished_solution_is_the_exact_box_qp_optimum(seed):
    """The in-place OSQP with KKT-checked polishing agrees with quadprog on random box QPs."""
    rng = np.random.default_rng(seed)
    n = 6
    A = rng.normal(size=(n, n))
    H = A.T @ A + 1e-3 * np.eye(n)
    c = rng.normal(size=n) * 3
    lb = -rng.uniform(0.0, 1.0, n)
    ub = lb + rng.uniform(0.0, 2.0, n)
    osqp_backend = make_backend("osqp", n)
    quadprog_backend = make_backend("quadprog", n)
    x, status = osqp_backend.solve(H, c, lb, ub)
    x_ref, _ = quadprog_backend.solve(H, c, lb, ub)
    assert status == "solved"
    np.testing.assert_allclose(x, x_ref, atol=1e-8)


def _random_qp_with_rows(rng, n=6, m=4):
    """A strictly convex QP with a box (some bounds infinite) and ``m`` rows ``G x <= h``, feasible (the
    box's centre meets every row), about half of the rows binding at the optimum."""
    A = rng.normal(size=(n, n))
    H = A.T @ A + 1e-3 * np.eye(n)
    c = rng.normal(size=n) * 3
    lb = -rng.uniform(0.2, 1.0, n)
    ub = rng.uniform(0.2, 1.0, n)
    lb[rng.random(n) < 0.2] = -np.inf
    ub[rng.random(n) < 0.2] = np.inf
    G = rng.normal(size=(m, n))
    h = rng.uniform(0.05, 0.5, m)
    return H, c, lb, ub, G, h


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 5))
def test_osqp_polished_solution_with_rows_is_the_exact_optimum(seed, m):
    """General rows through OSQP's compiled binding (infinite bounds too) and the compiled polish: the
    optimum of quadprog to 1e-8, and the public update/solve path gives the same command."""
    H, c, lb, ub, G, h = _random_qp_with_rows(np.random.default_rng(seed), m=m)
    fast, public = make_backend("osqp", 6), make_backend("osqp", 6)
    public._raw = None
    x_ref, _ = make_backend("quadprog", 6).solve(H, c, lb, ub, G, h)
    for _ in range(2):  # the second solve warm-starts from the first
        x, status = fast.solve(H, c, lb, ub, G, h)
        assert status == "solved"
        np.testing.assert_allclose(x, x_ref, atol=1e-8)
    x_public, status = public.solve(H, c, lb, ub, G, h)
    assert status == "solved"
    np.testing.assert_allclose(x_public, x, atol=1e-9)
    assert fast.polished == 2 and public.polished == 1
    assert np.all(G @ x <= h + 1e-9)


def test_osqp_box_only_with_an_infinite_bound_is_solved():
    """OSQP's binding takes bounds as given: an infinite one is passed as OSQP's own infinity (1e30),
    as the public wrapper does, instead of stalling the iterations (status 7 before)."""
    backend = make_backend("osqp", 3)
    lb, ub = np.array([-np.inf, -1.0, -0.5]), np.array([np.inf, 1.0, 1.0])
    x, status = backend.solve(np.eye(3), np.ones(3), lb, ub)
    assert status == "solved"
    np.testing.assert_allclose(x, [-1.0, -1.0, -0.5], atol=1e-12)


@pytest.mark.parametrize("rows", [False, True])
def test_an_osqp_solution_is_not_overwritten_by_the_next_solve(rows):
    """The polished solution is the caller's: a second solve (other data) leaves the first result."""
    backend = make_backend("osqp", 3)
    G, h = (np.array([[1.0, 0.0, 0.0]]), np.array([0.2])) if rows else (None, None)
    first, _ = backend.solve(np.eye(3), np.ones(3), -0.5 * np.ones(3), np.ones(3), G, h)
    kept = first.copy()
    second, _ = backend.solve(np.eye(3), -np.ones(3), -np.ones(3), 0.25 * np.ones(3), G, h)
    np.testing.assert_array_equal(first, kept)
    assert not np.shares_memory(first, second)
    assert backend.polished == 2


def test_polish_general_takes_the_exact_active_set_and_refuses_bad_guesses():
    """The compiled polish of a QP with rows: from the optimum's own primal-dual pair it returns the
    optimum (to rounding); a singular KKT system (a row given twice, both active) and a non-finite
    guess are refused, ``out`` left untouched."""
    from planner.ik._kernels import polish_general

    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(40):
        H, c, lb, ub, G, h = _random_qp_with_rows(rng, m=3)
        lb, ub = np.maximum(lb, -5.0), np.minimum(ub, 5.0)
        problem = qpsolvers.Problem(P=H, q=c, G=G, h=h, lb=lb, ub=ub)
        sol = qpsolvers.solve_problem(problem, solver="quadprog")
        x = sol.x
        y = np.concatenate([sol.z_box, sol.z])  # duals of [I; G], OSQP's sign convention
        out = np.full(6, 7.0)
        assert polish_general(H, c, lb, ub, G, h, x, y, out)
        np.testing.assert_allclose(out, x, atol=1e-9)
        active = np.flatnonzero(sol.z > 1e-9)
        if active.size:  # the same active row twice: the KKT matrix is singular
            r = active[0]
            G2, h2 = np.vstack([G, G[r]]), np.append(h, h[r])
            y2 = np.append(y, sol.z[r])
            out = np.full(6, 7.0)
            assert not polish_general(H, c, lb, ub, G2, h2, x, y2, out)
            np.testing.assert_array_equal(out, 7.0)
            checked += 1
        bad = x.copy()
        bad[0] = np.nan
        out = np.full(6, 7.0)
        assert not polish_general(H, c, lb, ub, G, np.where(np.arange(3) == 0, np.nan, h), bad, y, out)
        np.testing.assert_array_equal(out, 7.0)
    assert checked >= 10


position_near_limit = st.floats(-1.0, 1.0)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    u=st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6),
    w=st.lists(st.floats(-1.5, 1.5), min_size=6, max_size=6),
    dt=st.sampled_from([1e-3, 4e-3, 2e-2]),
)
def test_constraint_box_is_never_empty_and_respects_the_acceleration_limit(ur5, home_pose, u, w, dt):
    """Any q within limits (also right at them) and any previous velocity, even beyond the limit."""
    lo, hi = ur5.position_lower, ur5.position_upper
    q = lo + np.asarray(u) * (hi - lo)
    v_prev = np.asarray(w) * ur5.velocity_limit
    ik = DifferentialIK(ur5)
    problem = ik.build(q, v_prev, static_target(home_pose[0]), dt)
    lb, ub = problem.lb, problem.ub
    a_dt = ur5.acceleration_limit * dt
    tol = 1e-12
    assert np.all(lb <= ub + tol)
    assert np.all(ub - v_prev <= a_dt + tol) and np.all(v_prev - lb <= a_dt + tol)
    inside = np.abs(v_prev) <= ur5.velocity_limit
    assert np.all(np.abs(lb[inside]) <= ur5.velocity_limit[inside] + tol)
    assert np.all(np.abs(ub[inside]) <= ur5.velocity_limit[inside] + tol)
    # where the joint is still able to brake (|v_prev| within its braking speed), the step stays inside
    d_up, d_lo = hi - q, q - lo
    a = ur5.acceleration_limit
    can_brake = (v_prev <= np.sqrt(2 * a * d_up)) & (-v_prev <= np.sqrt(2 * a * d_lo)) & inside
    assert np.all(q[can_brake] + ub[can_brake] * dt <= hi[can_brake] + 1e-9)
    assert np.all(q[can_brake] + lb[can_brake] * dt >= lo[can_brake] - 1e-9)


@pytest.mark.parametrize("q5", [-1.57, -0.05, -0.005, 0.0])
@pytest.mark.parametrize("position", ["hold", "free"])
def test_damping_is_the_stated_sum(ur5, home_pose, q5, position):
    """H = w_o Jw^T Jw + w_p Jp^T Jp + (w_q + damping + lm e^2 + lambda_s (1 - w/w0)^2) I, with the
    singularity term present only below the manipulability threshold (wrist 2 near zero here)."""
    q = np.array(ur5.q_home)
    q[4] = q5
    R0, _ = home_pose
    ik = DifferentialIK(ur5, position=position, singularity_damping=0.5)
    sample = static_target(pin.exp3(np.array([0.01, 0.0, 0.0])) @ R0)
    H = ik.build(q, np.zeros(6), sample, DT).P
    J = pin.computeFrameJacobian(ur5.model, ur5.model.createData(), q, ur5.tool_frame_id,
                                 pin.LOCAL_WORLD_ALIGNED)  # fmt: skip
    g = ik.gains
    wp = 0.0 if position == "free" else g.position_weight * g.hold_priority  # a held position
    rows = J if position == "hold" else J[3:]
    w = np.sqrt(max(np.linalg.det(rows @ rows.T), 0.0))
    e_o, e_p = ik._logerr[0]
    lam = g.posture_weight + g.damping + g.lm_damping * (e_o**2 + (e_p**2 if position == "hold" else 0))
    singular = g.singularity_damping * max(0.0, 1 - w / g.singularity_threshold) ** 2
    expected = g.orientation_weight * J[3:].T @ J[3:] + wp * J[:3].T @ J[:3] + (lam + singular) * np.eye(6)
    # (near w = 0, sqrt(det) amplifies rounding: the kernel's Cholesky and numpy's LU differ by ~1e-7)
    np.testing.assert_allclose(H, expected, rtol=0, atol=1e-6)
    # the singularity term acts only near the wrist singularity, and only on the six-row task
    assert (singular > 1e-3) == (position == "hold" and abs(q5) < 0.1)  # w ~ 0.1 |q5| for the UR5


def test_orientation_only_leaves_the_position_out_of_the_cost(ur5, home_pose):
    R0, _ = home_pose
    sample = NS(rotation=pin.exp3(np.array([0.2, 0.0, 0.1])) @ R0, angular_velocity=np.zeros(3))
    q, v0 = np.array(ur5.q_home), np.zeros(6)
    free, hold = (
        [DifferentialIK(ur5, position=mode, position_weight=w).build(q, v0, sample, DT) for w in (1, 100)]
        for mode in ("free", "hold")
    )
    np.testing.assert_array_equal(free[0].P, free[1].P)
    np.testing.assert_array_equal(free[0].q, free[1].q)
    assert not np.allclose(hold[0].P, hold[1].P)


def test_hold_position_latches_the_start_and_reset_clears_it(ur5, home_pose):
    ik = DifferentialIK(ur5)
    assert ik.hold_position is None
    ik.step(ur5.q_home, np.zeros(6), static_target(home_pose[0]), DT)
    np.testing.assert_allclose(ik.hold_position, home_pose[1], atol=1e-12)
    ik.reset()
    assert ik.hold_position is None
    ik.reset(hold_position=[0.1, 0.2, 0.3])
    np.testing.assert_array_equal(ik.hold_position, [0.1, 0.2, 0.3])


def test_failed_solve_falls_back_to_a_deceleration(ur5, home_pose):
    """OSQP stopped after one iteration: the command is the box point nearest zero, recorded."""
    R0, _ = home_pose
    sample = NS(rotation=pin.exp3(np.array([0.5, 0.3, 0.2])) @ R0, angular_velocity=np.zeros(3))
    ik = DifferentialIK(ur5, solver="osqp", solver_options={"max_iter": 1, "check_termination": 1})
    v_prev = np.array([1.0, -1.0, 0.5, 0.0, 0.2, -0.3])
    v = ik.step(ur5.q_home, v_prev, sample, DT)
    assert ik.last_fallback and "OSQP status" in ik.last_status
    problem = ik.build(ur5.q_home, v_prev, sample, DT)
    np.testing.assert_array_equal(v, np.clip(0.0, problem.lb, problem.ub))
    assert np.all(np.abs(v) < np.abs(v_prev) + 1e-15)  # slower on every moving joint
    assert np.all(np.abs(v - v_prev) <= ur5.acceleration_limit * DT + 1e-12)


def test_failed_solve_can_raise_with_the_problem(ur5, home_pose):
    R0, _ = home_pose
    sample = NS(rotation=pin.exp3(np.array([0.5, 0.3, 0.2])) @ R0, angular_velocity=np.zeros(3))
    ik = DifferentialIK(ur5, solver="osqp", solver_options={"max_iter": 1, "check_termination": 1},
                         on_failure="raise")
    with pytest.raises(QPSolveError, match="QP solver 'osqp' failed") as info:
        ik.step(ur5.q_home, np.array([1.0, -1.0, 0.5, 0.0, 0.2, -0.3]), sample, DT)
    assert isinstance(info.value.problem, qpsolvers.Problem)
    assert info.value.solver == "osqp"


def test_seven_dof_arm(ur5):
    import robots

    panda = robots.load("panda")
    ik = DifferentialIK(panda)
    R0, _ = ik.tool_pose(panda.q_home)
    sol = ik.solve_static(panda.q_home, static_target(pin.exp3(np.array([0.2, -0.3, 0.1])) @ R0))
    assert sol.converged and sol.q.shape == (7,)


# ------------------------------------------------------------------------------------------ bad input


def test_unknown_solver_lists_the_installed_ones(ur5):
    installed = ", ".join(sorted(qpsolvers.available_solvers))
    with pytest.raises(InputError, match=f"unknown or uninstalled QP solver 'gurobo'; installed qpsolvers "
                       f"backends: {installed}"):  # fmt: skip
        DifferentialIK(ur5, solver="gurobo")


def test_unknown_frame_lists_the_frames(ur5):
    with pytest.raises(InputError, match=r"unknown frame 'tcp' for robot 'ur5'; its frames are: .*tool0"):
        DifferentialIK(ur5, frame="tcp")


@pytest.mark.parametrize("name", ["orientation_gain", "position_gain", "posture_gain", "orientation_weight"])
@pytest.mark.parametrize("value", [0.0, -1.0, np.nan, np.inf])
def test_non_positive_gains(ur5, name, value):
    with pytest.raises(InputError, match=f"{name} must be finite and positive"):
        DifferentialIK(ur5, **{name: value})


@pytest.mark.parametrize("value", ["50", 10**400, True, None, 1j])
def test_gains_that_are_not_real_numbers_are_refused(value):
    """Text was accepted (and kept as text) before: every gain and weight is a finite real number."""
    with pytest.raises(InputError, match=r"orientation_gain must be finite and positive, got "):
        IKGains(orientation_gain=value)
    with pytest.raises(InputError, match=r"damping must be finite and non-negative, got "):
        IKGains(damping=value)


@pytest.mark.parametrize("name", ["position_weight", "posture_weight", "damping", "lm_damping"])
def test_negative_weights(name):
    with pytest.raises(InputError, match=f"{name} must be finite and non-negative"):
        IKGains(**{name: -1.0})


def test_zero_regularization_is_refused():
    with pytest.raises(InputError, match="posture_weight \\+ damping must be positive"):
        IKGains(posture_weight=0.0, damping=0.0)


def test_unknown_option(ur5):
    with pytest.raises(InputError, match="unknown IK option\\(s\\) orientation_gian"):
        DifferentialIK(ur5, orientation_gian=3.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"position": "fixed"}, "position must be one of auto, hold, follow, free, got 'fixed'"),
        ({"on_failure": "ignore"}, "on_failure must be 'fallback' or 'raise'"),
    ],
)
def test_bad_modes(ur5, kwargs, match):
    with pytest.raises(InputError, match=match):
        DifferentialIK(ur5, **kwargs)


@pytest.mark.parametrize("dt", [0.0, -1e-3, np.nan])
def test_non_positive_dt(ur5, home_pose, dt):
    with pytest.raises(InputError, match="dt must be finite and positive"):
        DifferentialIK(ur5).step(ur5.q_home, np.zeros(6), static_target(home_pose[0]), dt)


def test_sample_without_the_needed_fields(ur5, home_pose):
    with pytest.raises(InputError, match="must have 'rotation' \\(3, 3\\) and 'angular_velocity' \\(3,\\)"):
        DifferentialIK(ur5).step(ur5.q_home, np.zeros(6), NS(rotation=home_pose[0]), DT)


def test_follow_needs_a_position(ur5, home_pose):
    with pytest.raises(InputError, match="position='follow' needs a reference with 'position'"):
        DifferentialIK(ur5, position="follow").step(ur5.q_home, np.zeros(6), static_target(home_pose[0]), DT)


def test_wrong_sizes(ur5, home_pose):
    with pytest.raises(InputError, match=r"q must have shape \(6,\) and v_prev \(6,\), got \(5,\)"):
        DifferentialIK(ur5).step(np.zeros(5), np.zeros(6), static_target(home_pose[0]), DT)


def test_static_start_outside_limits_names_the_joint(ur5, home_pose):
    q = np.array(ur5.q_home)
    q[1] = 7.0
    with pytest.raises(LimitError, match=r"q_start\[1\] \(joint 'shoulder_lift_joint'\) = 7 rad is outside"):
        DifferentialIK(ur5).solve_static(q, static_target(home_pose[0]))


# ------------------------------------------------------------- bad tick input, and recovering from it


def good_tick(ur5, home_pose):
    sample = NS(rotation=pin.exp3(np.array([0.3, 0.0, 0.0])) @ home_pose[0], angular_velocity=np.zeros(3))
    return np.array(ur5.q_home), np.zeros(6), sample


@pytest.mark.parametrize("solver", ["osqp", "daqp", "quadprog"])
def test_a_refused_non_finite_tick_leaves_the_ik_as_good_as_new(ur5, home_pose, solver):
    """A NaN q used to reach OSQP, which then refused every later update ("new KKT matrix is not
    quasidefinite"): zero commands with fallback for good, even after reset()."""
    q, z, sample = good_tick(ur5, home_pose)
    fresh = DifferentialIK(ur5, solver=solver).step(q, z, sample, DT)
    ik = DifferentialIK(ur5, solver=solver)
    with pytest.raises(InputError, match=r"q\[0\] \(joint 'shoulder_pan_joint'\) is nan, expected a finite"):
        ik.step(np.r_[np.nan, q[1:]], z, sample, DT)
    assert ik.hold_position is None  # a refused tick latches nothing
    np.testing.assert_array_equal(ik.step(q, z, sample, DT), fresh)
    assert not ik.last_fallback and ik.last_status == "solved"
    assert ik.solve_static(q, sample).converged


def test_osqp_rebuilds_its_workspace_after_a_failed_solve(ur5, home_pose):
    """A non-finite problem injected behind the input checks: the next tick, and a reset, recover."""
    q, z, sample = good_tick(ur5, home_pose)
    fresh = DifferentialIK(ur5, solver="osqp").step(q, z, sample, DT)
    for recover in ("next tick", "reset"):
        ik = DifferentialIK(ur5, solver="osqp")
        ik.step(q, z, sample, DT)
        ik._H[0, 0] = np.nan
        ik._solve_current()
        assert ik.last_fallback
        if recover == "reset":
            ik.reset()
        np.testing.assert_array_equal(ik.step(q, z, sample, DT), fresh)
        assert not ik.last_fallback and ik._backend.rebuilds == 1
    # the backend on its own: a failed solve, then a good one equal to a fresh backend's
    H, c, lb, ub = np.eye(6), np.ones(6), -np.ones(6), np.ones(6)
    backend = make_backend("osqp", 6)
    assert backend.solve(np.full((6, 6), np.nan), c, lb, ub)[0] is None
    x, status = backend.solve(H, c, lb, ub)
    assert status == "solved"
    np.testing.assert_array_equal(x, make_backend("osqp", 6).solve(H, c, lb, ub)[0])


def _with(sample, **fields):
    return NS(**{**vars(sample), **fields})


@pytest.mark.parametrize(
    "change, error, match",
    [
        ({"q": "abc"}, InputError, r"q must be numbers, got str 'abc'"),
        ({"q": [0.0] * 5}, InputError, r"q must have shape \(6,\) and v_prev \(6,\), got \(5,\)"),
        ({"q_index": (2, np.inf)}, InputError, r"q\[2\] \(joint 'elbow_joint'\) is inf, expected a finite"),
        ({"q_index": (1, 7.0)}, LimitError,
         r"q\[1\] \(joint 'shoulder_lift_joint'\) = 7 rad is outside its limits \[-6.28319, 6.28319\] rad"),
        ({"v_index": (4, np.nan)}, InputError, r"v_prev\[4\] \(joint 'wrist_2_joint'\) is nan, expected"),
        ({"v_prev": np.full(6, 100.0)}, LimitError,
         r"v_prev\[0\] \(joint 'shoulder_pan_joint'\) = 100 rad/s is beyond its velocity limit 3.15 rad/s"),
        ({"rotation": 2 * np.eye(3)}, InputError,
         r"reference sample field 'rotation' is not a rotation matrix: max \|R\^T R - I\| = 3"),
        ({"rotation": np.diag([1.0, 1.0, -1.0])}, InputError, r"det = -1 \(expected 1\)"),
        ({"rotation": np.full((3, 3), np.nan)}, InputError, r"field 'rotation' is not finite"),
        ({"angular_velocity": [0.0, np.nan, 0.0]}, InputError,
         r"reference sample field 'angular_velocity' is not finite: \[0.0, nan, 0.0\]"),
        ({"angular_acceleration": [np.inf, 0.0, 0.0]}, InputError, r"'angular_acceleration' is not finite"),
        ({"position": np.zeros(2)}, InputError, r"field 'position' must have shape \(3,\), got \(2,\)"),
        ({"position": [np.nan, 0.0, 0.0]}, InputError, r"field 'position' is not finite"),
        ({"linear_velocity": np.zeros((3, 1))}, InputError, r"'linear_velocity' must have shape \(3,\)"),
        ({"angular_velocity": "abc"}, InputError, r"field 'angular_velocity' must be numbers, got str 'abc'"),
    ],
)
def test_step_refuses_bad_input_naming_it(ur5, home_pose, change, error, match):
    q, v_prev, sample = good_tick(ur5, home_pose)
    fresh = DifferentialIK(ur5).step(q, v_prev, sample, DT)
    change = dict(change)
    if "q_index" in change:
        i, x = change.pop("q_index")
        q = q.copy()
        q[i] = x
    if "v_index" in change:
        i, x = change.pop("v_index")
        v_prev = v_prev.copy()
        v_prev[i] = x
    q = change.pop("q", q)
    v_prev = change.pop("v_prev", v_prev)
    bad = _with(sample, **change)
    ik = DifferentialIK(ur5)
    with pytest.raises(error, match=match):
        ik.step(q, v_prev, bad, DT)
    np.testing.assert_array_equal(ik.step(*good_tick(ur5, home_pose), DT), fresh)  # still as good as new


def test_limit_errors_carry_the_joint_and_bounds(ur5, home_pose):
    q, _, sample = good_tick(ur5, home_pose)
    with pytest.raises(LimitError) as info:
        DifferentialIK(ur5).step(q, np.r_[0.0, 0.0, -4.0, 0.0, 0.0, 0.0], sample, DT)
    assert info.value.item == "joint 'elbow_joint'" and info.value.value == -4.0
    assert info.value.upper == ur5.velocity_limit[2] == -info.value.lower


def test_build_still_shows_the_box_of_an_overspeed_joint(ur5, home_pose):
    """build() accepts a v_prev beyond the velocity limit (the maximal deceleration box); step() does not."""
    q, _, sample = good_tick(ur5, home_pose)
    v_prev = np.full(6, 100.0)
    problem = DifferentialIK(ur5).build(q, v_prev, sample, DT)
    np.testing.assert_allclose(problem.lb, v_prev - ur5.acceleration_limit * DT)


@pytest.mark.parametrize("max_iterations", [-1, 1.5, True, "10"])
def test_static_iteration_cap_must_be_a_whole_number(ur5, home_pose, max_iterations):
    q, _, sample = good_tick(ur5, home_pose)
    match = f"max_iterations must be a whole number >= 0, got {max_iterations!r}$"
    with pytest.raises(InputError, match=match):
        DifferentialIK(ur5).solve_static(q, sample, max_iterations=max_iterations)


def test_static_target_must_be_a_rotation(ur5, home_pose):
    with pytest.raises(InputError, match="reference sample field 'rotation' is not a rotation matrix"):
        DifferentialIK(ur5).solve_static(ur5.q_home, static_target(2 * np.eye(3)))
    with pytest.raises(InputError, match=r"q_start must be 6 joint positions \[rad\] for robot 'ur5', got s"):
        DifferentialIK(ur5).solve_static("abc", static_target(home_pose[0]))


def test_zero_static_iterations_report_the_start(ur5, home_pose):
    q, _, sample = good_tick(ur5, home_pose)
    sol = DifferentialIK(ur5).solve_static(q, sample, max_iterations=0)
    assert not sol.converged and sol.iterations == 0 and sol.orientation_error == pytest.approx(0.3)


@pytest.mark.parametrize(
    "q, match",
    [
        (np.zeros(5), r"q must have shape \(6,\), got \(5,\)"),
        (np.full(6, np.nan), r"q\[0\] \(joint 'shoulder_pan_joint'\) is nan, expected a finite number"),
        ("abc", r"q must be numbers, got str 'abc'"),
    ],
)
def test_tool_pose_refuses_bad_q(ur5, q, match):
    with pytest.raises(InputError, match=match):
        DifferentialIK(ur5).tool_pose(q)


def test_reset_refuses_a_bad_hold_position(ur5):
    with pytest.raises(InputError, match=r"hold_position must be 3 finite numbers \[m\], got \[1.0, nan\]"):
        DifferentialIK(ur5).reset(hold_position=[1.0, np.nan])


@pytest.mark.parametrize(
    "solver, match",
    [
        ("osqp", r"unknown OSQP setting\(s\) 'bogus_key' in solver_options; OSQP accepts: .*eps_abs.*max_it"),
        ("daqp", r"unknown DAQP setting\(s\) 'bogus_key' in solver_options; DAQP accepts: .*iter_limit"),
        ("quadprog", r"quadprog takes no solver_options"),
    ],
)
def test_unknown_solver_options_are_refused(ur5, solver, match):
    with pytest.raises(InputError, match=match) as info:
        DifferentialIK(ur5, solver=solver, solver_options={"bogus_key": 1})
    assert info.value.item in ("solver_options['bogus_key']", "solver_options")


def test_input_check_is_cheap(ur5, home_pose):
    """The boundary check of a tick is one compiled pass: well under the ~20 us of the tick."""
    import timeit

    from planner.ik._kernels import tick_ok as _tick_ok

    ik = DifferentialIK(ur5)
    q, v, sample = good_tick(ur5, home_pose)
    args = (q, v, sample.rotation, sample.angular_velocity, np.zeros(3), np.zeros(3), ik._lims, True)
    assert _tick_ok(*args)
    per_call = min(timeit.repeat(lambda: _tick_ok(*args), number=2000, repeat=5)) / 2000
    assert per_call < 5e-6
