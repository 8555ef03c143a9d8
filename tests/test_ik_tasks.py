"""Tasks of the differential IK: the default composition is today's QP, each task adds the stated
term (checked against Pinocchio's Jacobian), and the compiled box solver is the exact optimum."""

from __future__ import annotations

import itertools
from types import SimpleNamespace as NS

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.errors import InputError
from planner.ik import DifferentialIK, FrameTask, OrientationTask, PositionTask, PostureTask
from planner.ik import _kernels as K

DT = 1e-3


@pytest.fixture(scope="module")
def home(ur5):
    return DifferentialIK(ur5).tool_pose(ur5.q_home)


def moving_tick(ur5, home, rng):
    R0, _ = home
    q = np.array(ur5.q_home) + rng.normal(0.0, 0.2, 6)
    v_prev = rng.uniform(-0.3, 0.3, 6) * ur5.velocity_limit
    sample = NS(rotation=pin.exp3(rng.normal(0.0, 0.2, 3)) @ R0, angular_velocity=rng.normal(0.0, 1.0, 3))
    return q, v_prev, sample


def jacobian(ur5, q):
    return pin.computeFrameJacobian(ur5.model, ur5.model.createData(), q, ur5.tool_frame_id,
                                    pin.LOCAL_WORLD_ALIGNED)  # fmt: skip


@pytest.mark.parametrize("tasks", [
    [OrientationTask(), PositionTask(), PostureTask()],
    [FrameTask(), PostureTask()],
])  # fmt: skip
def test_default_construction_is_the_explicit_default_tasks(ur5, home, rng, tasks):
    q, v_prev, sample = moving_tick(ur5, home, rng)
    a, b = DifferentialIK(ur5), DifferentialIK(ur5, tasks=tasks)
    pa, pb = a.build(q, v_prev, sample, DT), b.build(q, v_prev, sample, DT)
    for name in ("P", "q", "lb", "ub"):
        np.testing.assert_array_equal(getattr(pa, name), getattr(pb, name))
    np.testing.assert_array_equal(a.step(q, v_prev, sample, DT), b.step(q, v_prev, sample, DT))


def test_no_position_task_is_the_free_position(ur5, home, rng):
    q, v_prev, sample = moving_tick(ur5, home, rng)
    free = DifferentialIK(ur5, position="free").build(q, v_prev, sample, DT)
    composed = DifferentialIK(ur5, tasks=[OrientationTask(), PostureTask()]).build(q, v_prev, sample, DT)
    np.testing.assert_array_equal(free.P, composed.P)
    np.testing.assert_array_equal(free.q, composed.q)


@pytest.mark.parametrize("w_o, w_p, w_q", [(1.0, 1.0, 1e-6), (3.0, 250.0, 1e-3), (0.5, 0.0, 0.0)])
def test_each_task_adds_its_weighted_rows(ur5, home, w_o, w_p, w_q):
    """At rest on the target (no error, no rate) the cost is the stated sum of the task rows:
    H = w_o Jw^T Jw + w_p Jp^T Jp + (w_q + damping) I and c = -w_q k_q (q_posture - q)."""
    R0, p0 = home
    q = np.array(ur5.q_home)
    target = np.array(ur5.q_home) + 0.1
    posture = PostureTask(weight=w_q, gain=2.0, target=target)
    tasks = [OrientationTask(weight=w_o), PositionTask(weight=w_p), posture]
    ik = DifferentialIK(ur5, tasks=tasks, damping=1e-8)
    problem = ik.build(q, np.zeros(6), NS(rotation=R0, angular_velocity=np.zeros(3), position=p0), DT)
    J = jacobian(ur5, q)
    H = w_o * J[3:].T @ J[3:] + w_p * J[:3].T @ J[:3] + (w_q + 1e-8) * np.eye(6)
    np.testing.assert_allclose(problem.P, H, rtol=0, atol=1e-12)
    np.testing.assert_allclose(problem.q, -w_q * 2.0 * (target - q), rtol=0, atol=1e-12)


@pytest.mark.parametrize("tasks, match", [
    ([PositionTask(), PostureTask()], "tasks need an OrientationTask"),
    ([OrientationTask(frame="tool0"), PositionTask(frame="wrist_3_link")], "name different frames"),
    ([OrientationTask(), OrientationTask()], "two OrientationTasks"),
    (["orientation"], "unknown task 'orientation'"),
])  # fmt: skip
def test_bad_task_lists_are_refused(ur5, tasks, match):
    with pytest.raises(InputError, match=match):
        DifferentialIK(ur5, tasks=tasks)


@pytest.mark.parametrize("make, match", [
    (lambda: OrientationTask(weight=0.0), r"OrientationTask.weight must be finite and positive, got 0.0"),
    (lambda: PositionTask(gain=np.nan), r"PositionTask.gain must be finite and positive"),
    (lambda: PostureTask(weight=-1.0), r"PostureTask.weight must be finite and non-negative"),
    (lambda: PositionTask(target="chase"), r"PositionTask.target must be one of auto, hold, follow"),
    (lambda: FrameTask(orientation_weight="x"), r"OrientationTask.weight must be a number, got 'x'"),
])  # fmt: skip
def test_bad_task_numbers_are_refused(make, match):
    with pytest.raises(InputError, match=match):
        make()


def test_a_task_on_another_frame(ur5, home, rng):
    """All frame tasks on wrist_3_link: the QP is built from that frame's Jacobian."""
    ik = DifferentialIK(ur5, tasks=[FrameTask(frame="wrist_3_link"), PostureTask()])
    q = np.array(ur5.q_home)
    R, p = ik.tool_pose(q)
    problem = ik.build(q, np.zeros(6), NS(rotation=R, angular_velocity=np.zeros(3), position=p), DT)
    fid = ur5.model.getFrameId("wrist_3_link")
    J = pin.computeFrameJacobian(ur5.model, ur5.model.createData(), q, fid, pin.LOCAL_WORLD_ALIGNED)
    np.testing.assert_allclose(problem.P, J.T @ J + (1e-6 + 1e-8) * np.eye(6), atol=1e-12)


# --------------------------------------------------------------------------- the compiled box QP


def random_box_qp(seed, n=6):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    H = A.T @ A + 1e-3 * np.eye(n)
    c = rng.normal(size=n) * 3
    lb = -rng.uniform(0.0, 1.0, n)
    ub = lb + rng.uniform(0.0, 2.0, n)
    fixed = rng.uniform(size=n) < 0.1
    ub[fixed] = lb[fixed]
    warm = rng.integers(-1, 2, n).astype(float)
    return H, c, lb, ub, warm


def brute_force_box_qp(H, c, lb, ub):
    """The exact optimum by enumerating every face of the box (3^n active sets, numpy solves)."""
    n = len(c)
    best, best_x = np.inf, None
    for code in itertools.product((-1, 0, 1), repeat=n):
        st_ = np.array(code)
        x = np.where(st_ < 0, lb, np.where(st_ > 0, ub, 0.0))
        free = st_ == 0
        if free.any():
            rhs = -(c[free] + H[np.ix_(free, ~free)] @ x[~free])
            x[free] = np.linalg.solve(H[np.ix_(free, free)], rhs)
        if np.all(x >= lb - 1e-12) and np.all(x <= ub + 1e-12):
            cost = 0.5 * x @ H @ x + c @ x
            if cost < best:
                best, best_x = cost, x
    return best_x


@settings(max_examples=150, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), n=st.sampled_from([1, 3, 6]))
def test_box_qp_is_the_exact_optimum_from_any_warm_start(seed, n):
    """Against the enumeration of every face of the box, on random box QPs with random warm active
    sets and some variables fixed (lb = ub): the same minimiser to 1e-9, and the KKT certificate holds."""
    H, c, lb, ub, warm = random_box_qp(seed, n)
    x, st_ = np.zeros(n), warm.copy()
    iters = K.box_qp(H, c, lb, ub, x, st_, 10 * n + 10)
    assert iters >= 1
    np.testing.assert_allclose(x, brute_force_box_qp(H, c, lb, ub), atol=1e-9)
    g = H @ x + c
    assert np.all(x >= lb) and np.all(x <= ub)
    free = st_ == 0
    np.testing.assert_allclose(g[free], 0.0, atol=1e-9 * max(1.0, np.abs(c).max()))
    assert np.all(g[(st_ < 0) & (lb < ub)] >= -1e-9) and np.all(g[(st_ > 0) & (lb < ub)] <= 1e-9)


def test_box_qp_refuses_a_non_convex_cost():
    n = 3
    H = -np.eye(n)
    x, st_ = np.zeros(n), np.zeros(n)
    assert K.box_qp(H, np.ones(n), -np.ones(n), np.ones(n), x, st_, 40) == -1


def test_step_matches_osqp_and_quadprog_on_moving_ticks(ur5, home, rng):
    for _ in range(30):
        q, v_prev, sample = moving_tick(ur5, home, rng)
        box = DifferentialIK(ur5).step(q, v_prev, sample, DT)
        for solver in ("osqp", "quadprog"):
            np.testing.assert_allclose(DifferentialIK(ur5, solver=solver).step(q, v_prev, sample, DT), box,
                                       atol=1e-9)  # fmt: skip


def test_explain_names_the_binding_acceleration_limits(ur5, home):
    """From rest toward a far attitude: every joint is at its acceleration bound, the task residual is
    large; on a reachable tick nothing binds and the residuals vanish."""
    R0, _ = home
    ik = DifferentialIK(ur5)
    far = NS(rotation=pin.exp3(np.array([0.5, 0.3, 0.2])) @ R0, angular_velocity=np.zeros(3))
    v, info = ik.step(ur5.q_home, np.zeros(6), far, DT, explain=True)
    assert {j[1] for j in info.joints} == {"acceleration"} and len(info.joints) >= 1
    a_dt = ur5.acceleration_limit * DT
    for name, _, side in info.joints:
        i = ur5.joint_names.index(name)
        assert abs(v[i]) == pytest.approx(a_dt[i], rel=1e-12) and side == ("upper" if v[i] > 0 else "lower")
    assert info.task_residuals["orientation"] > 1e-3 and not info.fallback
    ik.reset()
    still = NS(rotation=R0, angular_velocity=np.zeros(3))
    _, calm = ik.step(ur5.q_home, np.zeros(6), still, DT, explain=True)
    assert calm.joints == () and calm.rows == ()
    assert calm.task_residuals["orientation"] < 1e-9 and calm.task_residuals["position"] < 1e-9


def test_readme_composing_example(capsys, tmp_path, monkeypatch):
    """The README's tasks-and-limits example (second block of the tracking section) prints what it says."""
    import pathlib
    import re

    readme = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme.split("<!-- section: tracking -->")[1].split("<!-- /section: tracking -->")[0]
    section = section.split("**Tasks and limits**", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    expected = re.search(r"```text\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    assert capsys.readouterr().out == expected
