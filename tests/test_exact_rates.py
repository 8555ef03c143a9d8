"""The exact spline's globalised solver: the hard class (large steps, natural ends, extreme duration
ratios) converges, each strategy solves the true system on its own, and a failure says what is known.

Independent truth: the angular acceleration sampled on both sides of every interior waypoint (one ulp
before ``t_k`` against ``t_k``) and the natural ends' zero acceleration, measured on the built spline,
not the solver's own residual."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planner.errors import ConvergenceError
from planner.trajectories import exact_rates as er
from planner.trajectories import so3
from planner.trajectories.orientation import OrientationSpline

ISSUE_ROTVECS = [
    [-1.736219, -1.567155, 2.007965],
    [-2.358065, 1.215841, -0.86803],
    [1.119128, -0.200872, -2.490636],
]
ISSUE_TIMES = [0.0, 5.739104, 36.52254]


def _hard_set(rng):
    """The hard class of issue #8 (as in benchmarks/bench_spline_convergence.py)."""
    n = int(rng.integers(3, 9))
    axes = rng.normal(size=(n - 1, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    steps = axes * rng.uniform(2.0, 3.14, size=(n - 1, 1))
    R = [Rotation.random(random_state=rng).as_matrix()]
    for s in so3.exp(steps):
        R.append(R[-1] @ s)
    h = 10.0 ** rng.uniform(-1.0, 1.0) * 3000.0 ** rng.uniform(0.0, 1.0, size=n - 1)
    return np.concatenate([[0.0], np.cumsum(h)]), np.array(R)


def _acceleration_jump(traj) -> float:
    """Largest interior jump of the world angular acceleration over the largest one at the waypoints."""
    inner = traj.times[1:-1]
    right = traj.sample(inner).angular_acceleration
    left = traj.sample(np.nextafter(inner, -np.inf)).angular_acceleration
    scale = max(np.abs(right).max(), np.abs(left).max())
    return float(np.abs(right - left).max() / scale)


def _natural_end_acceleration(traj) -> float:
    s = traj.sample(traj.times[[0, -1]])
    scale = np.abs(traj.sample(traj.times).angular_acceleration).max()
    return float(np.abs(s.angular_acceleration).max() / scale)


def test_issue_example_converges_to_a_c2_spline():
    """The issue's example (Newton alone stalled at a relative residual of 0.008) now converges: the
    acceleration is continuous at the middle waypoint and zero at both natural ends."""
    traj = OrientationSpline(
        ISSUE_TIMES, Rotation.from_rotvec(ISSUE_ROTVECS), start_velocity="natural", end_velocity="natural"
    )
    assert traj.residual <= 1e-12 and traj.solver in ("continuation", "trust region")
    assert _acceleration_jump(traj) < 1e-9
    assert _natural_end_acceleration(traj) < 1e-9
    np.testing.assert_allclose(
        traj.sample(traj.times).rotation, Rotation.from_rotvec(ISSUE_ROTVECS).as_matrix(), atol=1e-12
    )


def test_hard_class_converges_with_continuous_acceleration():
    """400 seeded sets of the hard class: every one converges (the benchmark measures 10000), a part of
    them only thanks to the globalisation, and every spline is C2 by independent sampling."""
    rng = np.random.default_rng(8)
    strategies = []
    for _ in range(400):
        times, R = _hard_set(rng)
        traj = OrientationSpline(times, R, start_velocity="natural", end_velocity="natural")
        strategies.append(traj.solver)
        assert _acceleration_jump(traj) < 1e-8, (times, traj.solver)
        assert _natural_end_acceleration(traj) < 1e-8
    assert strategies.count("newton") < 400 and strategies.count("continuation") >= 5


def _system(times, R, ends=(None, None)):
    dx = so3.log(np.einsum("nji,njk->nik", R[:-1], R[1:]))
    h = np.diff(times)
    return dx, h, so3.right_jacobian(dx), so3.right_jacobian_inverse(dx), ends


def _linear_start(system):
    W = np.zeros((system.n, 3))
    step = np.empty_like(W)
    system.evaluate(W, 1.0)
    assert system.newton_step(step)
    return W + step


def _dense(system) -> np.ndarray:
    """G = -dF/dW as a dense (3n, 3n) matrix from the stored blocks."""
    n = system.n
    G = np.zeros((3 * n, 3 * n))
    for k in range(n):
        G[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] = system.D[k]
        if k > 0:
            G[3 * k : 3 * k + 3, 3 * k - 3 : 3 * k] = system.L[k]
        if k < n - 1:
            G[3 * k : 3 * k + 3, 3 * k + 3 : 3 * k + 6] = system.U[k]
    return G


def test_continuation_alone_solves_the_issue_example():
    """Pseudo-arclength continuation from the linear start reaches the true root on its own (Newton from
    the same start stalls at 0.008): the full system's residual is below tol, the rates are the spline's."""
    R = Rotation.from_rotvec(ISSUE_ROTVECS).as_matrix()
    dx, h, Jr, Jinv, _ = _system(np.array(ISSUE_TIMES), R)
    system = er._System(dx, h, Jr, Jinv, None, None)
    W = _linear_start(system)
    assert not er._newton(system, W.copy(), 1.0, 1e-12, er._Budget(300, system.n), 40)[1]
    assert er._continuation(system, W, 1e-12, er._Budget(300, system.n))
    assert system.evaluate(W, 1.0, False) <= 1e-12
    ref = OrientationSpline(ISSUE_TIMES, R, start_velocity="natural", end_velocity="natural")
    np.testing.assert_allclose(W, ref.waypoint_angular_velocities_body, rtol=1e-8, atol=1e-10)


def test_trust_region_alone_reaches_the_root_from_rest(rng):
    """The dogleg trust region from W = 0 converges to the same rates as Newton where Newton needs no
    help (attitudes with rotation vectors of std 0.9 rad per component, durations within 10x); on the
    issue's example it stops at a local minimum of the merit (0.006), which is why continuation comes
    first."""
    for _ in range(10):
        times = np.concatenate([[0.0], np.cumsum(10.0 ** rng.uniform(-0.5, 0.5, 4))])
        R = so3.exp(rng.normal(scale=0.9, size=(5, 3)))
        dx, h, Jr, Jinv, _ = _system(times, R)
        system = er._System(dx, h, Jr, Jinv, None, None)
        W = np.zeros((system.n, 3))
        assert er._dogleg(system, W, 1e-12, er._Budget(300, system.n), 300)
        ref = OrientationSpline(times, R, start_velocity="natural", end_velocity="natural")
        assert ref.solver == "newton"
        np.testing.assert_allclose(W, ref.waypoint_angular_velocities_body, rtol=1e-8, atol=1e-10)


def test_homotopy_parameter_scales_only_the_quadratic_term(rng):
    """F_s = linear - s q: F_s is affine in s, F_0 is the linear part (zero at W = 0's Newton step)."""
    times, R = _hard_set(rng)
    dx, h, Jr, Jinv, _ = _system(times, R)
    system = er._System(dx, h, Jr, Jinv, None, None)
    W = rng.normal(size=(system.n, 3))
    F = {}
    for s in (0.0, 0.3, 1.0):
        system.evaluate(W, s, False)
        F[s] = system.F.copy()
    np.testing.assert_allclose(
        F[0.3], 0.7 * F[0.0] + 0.3 * F[1.0], rtol=1e-12, atol=1e-12 * np.abs(F[1.0]).max()
    )
    W0 = _linear_start(system)
    assert system.evaluate(W0, 0.0, False) < 1e-12


def test_block_transpose_products_match_the_dense_jacobian(rng):
    """G x and G^T y of the trust region equal the dense block-tridiagonal matrix's products."""
    times, R = _hard_set(rng)
    dx, h, Jr, Jinv, _ = _system(times, R)
    system = er._System(dx, h, Jr, Jinv, None, np.zeros(3))
    system.keep_blocks = True  # as the trust region does
    n = system.n
    system.evaluate(rng.normal(size=(n, 3)), 1.0)
    G = _dense(system)
    x = rng.normal(size=(n, 3))
    np.testing.assert_allclose(system.G(x).reshape(-1), G @ x.reshape(-1), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(system.GT(x).reshape(-1), G.T @ x.reshape(-1), rtol=1e-12, atol=1e-12)


def test_failure_names_residual_and_waypoint():
    """Out of budget: the message gives the smallest residual reached, the strategies tried and the
    waypoint row where the residual is largest, and the exception carries them."""
    R = Rotation.from_rotvec(ISSUE_ROTVECS)
    with pytest.raises(
        ConvergenceError,
        match=r"no C2 solution found \(Newton[a-z ,]*; 14 linear solves, the limit max_iterations=14\): the"
        r" smallest relative residual reached is [0-9.e-]+ > tol 1e-12, "
        r"largest in the acceleration-continuity row of waypoint [0-2] \(",
    ) as info:
        OrientationSpline(ISSUE_TIMES, R, start_velocity="natural", end_velocity="natural", max_iterations=14)
    assert info.value.iterations == 14 and 1e-12 < info.value.residual < 1.0


def test_given_end_rates_are_kept_exactly_by_every_strategy():
    """With given end rates the fixed rows hold exactly, whichever strategy converged."""
    rng = np.random.default_rng(3)
    seen = set()
    for _ in range(150):
        times, R = _hard_set(rng)
        w0, w1 = rng.normal(scale=0.3, size=(2, 3))
        traj = OrientationSpline(times, R, start_velocity=w0, end_velocity=w1)
        seen.add(traj.solver)
        np.testing.assert_allclose(traj.waypoint_angular_velocities[[0, -1]], [w0, w1], atol=1e-12)
        assert _acceleration_jump(traj) < 1e-8
    assert "continuation" in seen


EDGE_ANGLES = [
    1e-8,
    1e-3,
    so3.SERIES_THRESHOLD * (1 - 1e-9),
    so3.SERIES_THRESHOLD * (1 + 1e-9),
    3.14159,
    math.pi,
]


def _chain(angle, n=4, seed=0):
    """Waypoints whose every step turns by ``angle`` about a random axis (exactly pi: a half turn)."""
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(n - 1, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    R = [Rotation.random(random_state=rng).as_matrix()]
    for s in so3.exp(angle * axes):
        R.append(R[-1] @ s)
    return np.array(R)


@pytest.mark.parametrize("angle", EDGE_ANGLES)
@pytest.mark.parametrize("ends", [("natural", "natural"), (None, [0.2, -0.1, 0.3])])
def test_both_sides_of_the_series_threshold_and_half_turns_are_c2(angle, ends):
    """Segment angles on both sides of the series switch (1 rad) and at / just below 180 degrees, with
    3000x duration ratios: the spline converges, hits the knots and its acceleration is continuous."""
    R = _chain(angle)
    times = np.concatenate([[0.0], np.cumsum([0.01, 30.0, 0.05])])
    traj = OrientationSpline(times, R, start_velocity=ends[0], end_velocity=ends[1])
    np.testing.assert_allclose(traj.sample(times).rotation, R, atol=1e-11)
    assert _acceleration_jump(traj) < 1e-8
    np.testing.assert_allclose(np.linalg.norm(traj.segment_rotvecs, axis=1), angle, rtol=1e-9, atol=3e-10)


@pytest.mark.parametrize("angle", EDGE_ANGLES)
def test_exact_jacobian_against_finite_differences_at_edge_angles(angle):
    """-dF/dW of the exact system (with the homotopy's s) by central differences, at the edge angles."""
    from planner import _kernels

    R = _chain(angle, n=4, seed=1)
    dx, h, Jr, Jinv, _ = _system(np.array([0.0, 0.3, 2.0, 2.1]), R)
    system = er._System(dx, h, Jr, Jinv, None, None)
    system.keep_blocks = True
    rng = np.random.default_rng(2)
    W = rng.normal(size=(system.n, 3))
    for s in (0.4, 1.0):
        system.evaluate(W, s)
        L, D, U = system.L.copy(), system.D.copy(), system.U.copy()
        eps = 1e-6
        for k in range(system.n):
            for q in range(3):
                Wp, Wm = W.copy(), W.copy()
                Wp[k, q] += eps
                Wm[k, q] -= eps
                system.evaluate(Wp, s, False)
                Fp = system.F.copy()
                system.evaluate(Wm, s, False)
                col = -(Fp - system.F) / (2 * eps)  # column (k, q) of G
                np.testing.assert_allclose(col[k], D[k][:, q], atol=2e-6)
                if k > 0:
                    np.testing.assert_allclose(col[k - 1], U[k - 1][:, q], atol=2e-6)
                if k < system.n - 1:
                    np.testing.assert_allclose(col[k + 1], L[k + 1][:, q], atol=2e-6)
    assert _kernels.SERIES_THRESHOLD == so3.SERIES_THRESHOLD


# set 6873 of benchmarks/bench_spline_convergence.py (seed 2026): continuation and the trust region miss
# its root (they stop at ~1e-5); Newton from a seeded second start reaches it
RESTART_TIMES = [
    0.0,
    13.515878816682955,
    385.55338992195004,
    387.0134728737774,
    491.77807277237656,
    523.3685909247691,
    2374.5420515172723,
    2580.2241618403004,
]
RESTART_QUATS = [
    [0.7130939230675091, -0.3716248059776859, 0.16239033949372997, 0.5718578827867531],
    [-0.01769466002448766, -0.2205498167556506, 0.7988539502337451, 0.5593541307004067],
    [-0.548612406414858, 0.2698879280255386, 0.19328310978495927, 0.7673503589010928],
    [-0.37869014833220327, 0.6271179340729582, -0.6727166960653869, 0.10377434728808888],
    [-0.6209746822108674, -0.3956099941927089, 0.04530392868498251, 0.6751523758335324],
    [-0.2662762033591896, -0.3332984323779327, -0.8594965887143078, -0.2815577249650526],
    [-0.30027717074922805, 0.7028796941547568, -0.6406595056537236, -0.07313791142274317],
    [0.2516780740242338, 0.5672325657434291, 0.3567816292098635, 0.6982923689071323],
]


def test_seeded_second_start_reaches_a_root_the_continuation_misses():
    """The set the benchmark could not solve before the second starts: converges (solver 'restart'),
    deterministically, to a C2 spline with zero acceleration at both natural ends."""
    kw = dict(start_velocity="natural", end_velocity="natural")
    traj = OrientationSpline.from_quaternions(RESTART_TIMES, RESTART_QUATS, **kw)
    again = OrientationSpline.from_quaternions(RESTART_TIMES, RESTART_QUATS, **kw)
    assert traj.solver == "restart" and traj.residual <= 1e-12
    np.testing.assert_array_equal(traj.waypoint_angular_velocities, again.waypoint_angular_velocities)
    assert _acceleration_jump(traj) < 1e-8 and _natural_end_acceleration(traj) < 1e-8
    with pytest.raises(ConvergenceError, match="Newton from seeded starts"):
        OrientationSpline.from_quaternions(RESTART_TIMES, RESTART_QUATS, max_iterations=350, **kw)


@pytest.mark.parametrize("seed", range(12))
def test_predicted_last_trial_gives_the_same_iterates(seed, monkeypatch):
    """The last Newton trial evaluated without factorizing (when the quadratic rate predicts
    convergence) changes only the work: the rates, the iterations, the residual and the strategy are
    the same as with the factorization at every trial (PREDICTION_MARGIN = inf: never predicted)."""
    rng = np.random.default_rng(seed)
    times, R = _hard_set(rng) if seed % 2 else (
        np.concatenate([[0.0], np.cumsum(rng.uniform(0.1, 2.0, 30))]),
        Rotation.from_rotvec(rng.normal(scale=0.9, size=(31, 3))).as_matrix(),
    )  # fmt: skip
    ends = {} if seed % 3 else {"start_velocity": "natural", "end_velocity": "natural"}

    def build():
        try:
            sp = OrientationSpline(times, R, **ends)
        except ConvergenceError as e:
            return str(e)
        return sp.waypoint_angular_velocities_body.copy(), sp.iterations, sp.residual, sp.solver

    fast = build()
    monkeypatch.setattr(er, "PREDICTION_MARGIN", math.inf)
    slow = build()
    if isinstance(fast, str):
        assert fast == slow
        return
    np.testing.assert_array_equal(fast[0], slow[0])
    assert fast[1:] == slow[1:]


def test_pivot_breakdown_falls_back_to_the_banded_solve(rng):
    """Where block-Thomas reports a broken-down pivot, the step comes from scipy's pivoted banded
    solve of the blocks (stored for it), and equals the compiled step to rounding."""
    times, R = _hard_set(rng)
    dx, h, Jr, Jinv, _ = _system(times, R)

    class Broken(er._System):
        def _run(self, W, s, mode, X):
            res, scale, _ = super()._run(W, s, mode, X)
            return res, scale, 0.0  # as if a pivot had broken down

    W = rng.normal(size=(len(times), 3))
    good, broken = er._System(dx, h, Jr, Jinv, None, None), Broken(dx, h, Jr, Jinv, None, None)
    for system in (good, broken):
        system.evaluate(W, 0.8, quad=True)
    assert broken._step_ok
    np.testing.assert_allclose(broken.X, good.X, rtol=1e-10, atol=1e-12 * np.abs(good.X).max())
    np.testing.assert_allclose(broken.Z, good.Z, rtol=1e-10, atol=1e-12 * np.abs(good.Z).max())
    a, b = np.empty_like(W), np.empty_like(W)
    assert good.newton_step(a) and broken.newton_step(b)
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12 * np.abs(a).max())


# -- the twisted block elimination and the build's two halves ---------------------------------------



@pytest.mark.parametrize("n", [2, 3, 4, 5, 6, 9])
@pytest.mark.parametrize("workers", [1, 2])
@pytest.mark.parametrize("ends", ["natural", "given"])
def test_twisted_step_solves_the_newton_system(rng, n, workers, ends):
    """The step of the elimination from both ends toward row n // 2 solves G X = F (and G Z = Q) to
    rounding, against a dense solve of the same blocks; on one thread and on two."""
    times = np.cumsum(np.r_[0.0, rng.uniform(0.2, 2.0, n - 1)])
    R = Rotation.random(n, random_state=rng).as_matrix()
    dx, h, Jr, Jinv, _ = _system(times, R)
    given = (rng.normal(size=3), rng.normal(size=3)) if ends == "given" else (None, None)
    system = er._System(dx, h, Jr, Jinv, *given, workers=workers)
    assert system.threaded == (workers == 2 and n >= 4)
    system.keep_blocks = True
    W = rng.normal(size=(n, 3))
    for s in (0.0, 0.6, 1.0):
        system.evaluate(W, s, quad=True)
        assert system._step_ok
        G = _dense(system)
        for rhs, sol in ((system.F, system.X), (system.Q, system.Z)):
            expected = np.linalg.solve(G, rhs.reshape(-1)).reshape(n, 3)
            np.testing.assert_allclose(sol, expected, rtol=0, atol=1e-10 * np.abs(expected).max())


@pytest.mark.parametrize("n", [4, 5, 12, 101])
@pytest.mark.parametrize("ends", ["rest", "natural", "given"])
def test_two_threads_build_the_same_bits(rng, n, ends):
    """workers=2 (the passes' two halves on two threads, and the waypoints projected in two halves)
    gives the spline workers=1 gives, bit for bit: the same operations in the same order."""
    times = np.cumsum(np.r_[0.0, rng.uniform(0.3, 1.5, n - 1)])
    R = Rotation.random(n, random_state=rng)
    kw = {"natural": {"start_velocity": "natural", "end_velocity": "natural"},
          "given": {"start_velocity": rng.normal(size=3), "end_velocity": rng.normal(size=3)},
          "rest": {}}[ends]  # fmt: skip
    for method in ("exact", "linear"):
        one = OrientationSpline(times, R, method=method, workers=1, **kw)
        two = OrientationSpline(times, R, method=method, workers=2, **kw)
        np.testing.assert_array_equal(one._table, two._table)
        np.testing.assert_array_equal(one.waypoint_angular_velocities, two.waypoint_angular_velocities)
        np.testing.assert_array_equal(one.segment_rotvecs, two.segment_rotvecs)
        assert (one.iterations, one.solver, one.residual) == (two.iterations, two.solver, two.residual)


def test_two_threads_follow_every_strategy_to_the_same_bits(rng):
    """On sets whose Newton fails (the continuation, the trust region and the restarts run), the
    two-thread passes reach the same root as the one-thread ones, bit for bit."""
    strategies = set()
    for _ in range(12):
        times, R = _hard_set(rng)
        if len(times) < 4:
            continue
        kw = {"start_velocity": "natural", "end_velocity": "natural"}
        try:
            one = OrientationSpline(times, R, workers=1, **kw)
        except ConvergenceError as e:
            with pytest.raises(ConvergenceError) as two:
                OrientationSpline(times, R, workers=2, **kw)
            assert str(two.value) == str(e)
            continue
        two = OrientationSpline(times, R, workers=2, **kw)
        np.testing.assert_array_equal(one._table, two._table)
        assert (one.iterations, one.solver) == (two.iterations, two.solver)
        strategies.add(one.solver)
    assert strategies - {"newton"}, strategies  # the seed reaches beyond Newton


def test_a_long_spline_splits_by_default_with_the_same_bits(rng, monkeypatch):
    """From PARALLEL_BUILD_MIN waypoints the default build takes two threads where two CPUs are
    available (one below it, or on one CPU), and gives the one-thread spline's bits."""
    from planner.trajectories import _sampling

    n = 3000
    monkeypatch.setattr(_sampling, "PARALLEL_BUILD_MIN", n)
    monkeypatch.setattr(_sampling, "available_cpus", lambda: 2)
    assert _sampling.build_in_halves(n) and not _sampling.build_in_halves(n - 1)
    steps = rng.normal(scale=0.6, size=(n - 1, 3))
    R = [Rotation.identity()]
    for r in Rotation.from_rotvec(steps):
        R.append(R[-1] * r)
    rotations = Rotation.concatenate(R)
    times = np.cumsum(np.r_[0.0, rng.uniform(0.5, 1.5, n - 1)])
    calls = []
    real = _sampling.run_both
    monkeypatch.setattr(er, "run_both", lambda a, b: calls.append(1) or real(a, b))
    default = OrientationSpline(times, rotations)
    assert calls  # the passes ran in halves
    one = OrientationSpline(times, rotations, workers=1)
    np.testing.assert_array_equal(default._table, one._table)
    monkeypatch.setattr(_sampling, "available_cpus", lambda: 1)
    assert not _sampling.build_in_halves(n)


@pytest.mark.parametrize("workers", [0, -1, 1.5, True, "2"])
def test_bad_workers_are_named(workers):
    from planner.errors import InputError

    with pytest.raises(InputError, match="workers must be None or an int >= 1") as e:
        OrientationSpline([0.0, 1.0], Rotation.random(2, random_state=1), workers=workers)
    assert e.value.item == "workers"
