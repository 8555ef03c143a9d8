"""Compiled spline sampling: knots held for segment durations across the whole accepted range, out=
buffers, the split over threads, one compiled signature per kernel, the scalar paths against the
batch paths, and the position spline against scipy's CubicSpline."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import types
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation

from planner import _kernels
from planner.checks import MAX_SEGMENT_DURATION, MAX_TIME, MIN_SEGMENT_DURATION
from planner.errors import ConvergenceError, InputError
from planner.trajectories import _sampling
from planner.trajectories.orientation import OrientationSpline
from planner.trajectories.pose import PoseTrajectory
from planner.trajectories.position import PositionSpline

# log10 of accepted segment durations [s]
_LOG_DT = st.floats(math.log10(MIN_SEGMENT_DURATION), math.log10(MAX_SEGMENT_DURATION))


def _times(log_dts: list[float]) -> np.ndarray | None:
    t = np.concatenate([[0.0], np.cumsum(10.0 ** np.array(log_dts))])
    if t[-1] > MAX_TIME or np.any(np.diff(t) < MIN_SEGMENT_DURATION):  # the sum rounds a tiny step away
        return None
    return t


def _spline(times, rots, method):
    try:
        return OrientationSpline(times, rots, method=method)
    except ConvergenceError:  # "exact" may refuse extreme ratios; "linear" always builds
        return OrientationSpline(times, rots, method="linear")


@pytest.mark.parametrize(
    "times", [[0.0, 1e-3, 1e12 + 1e-3], [0.0, 1e-6, 1e-6 + 1e6], [0.0, 1e6, 1e6 + 1e-6, 2e6]]
)
@pytest.mark.parametrize("method", ["exact", "linear"])
def test_knots_hold_for_durations_many_orders_apart(times, method):
    """The issue's cases: the last knot used to be missed by up to 0.26 (cancellation of h v ~ 1e15)."""
    rots = Rotation.random(len(times), random_state=3).as_matrix()
    sp = _spline(np.array(times), rots, method)
    s = sp.sample(np.array(times))
    assert np.abs(s.rotation - rots).max() < 1e-12
    for k, t in enumerate(times):  # the scalar path too
        assert np.abs(sp.sample(float(t)).rotation - rots[k]).max() < 1e-12
    assert np.abs(s.angular_velocity[-1]).max() < 1e-12  # rest at the end, exactly


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(_LOG_DT, min_size=1, max_size=5), st.integers(0, 2**31))
def test_knots_hold_on_every_accepted_duration(log_dts, seed):
    times = _times(log_dts)
    if times is None:
        return
    rng = np.random.default_rng(seed)
    rots = Rotation.random(len(times), random_state=rng).as_matrix()
    pos = rng.normal(size=(len(times), 3))
    sp = _spline(times, rots, "exact")
    assert np.abs(sp.sample(times).rotation - sp.rotations).max() < 1e-12
    ps = PositionSpline(times, pos)
    assert np.abs(ps.sample(times).position - pos).max() < 1e-12
    # rest ends: zero rates at the first and last knot (u = 0 and u = 1 exactly)
    assert np.abs(ps.sample(times[[0, -1]]).velocity).max() == 0.0


@pytest.mark.parametrize("ends", [(None, None), ("natural", "natural"), ([0.3, -0.1, 0.2], "natural")])
def test_position_matches_scipy_cubic_spline(rng, ends):
    """Independent truth: scipy's CubicSpline with the same end conditions."""
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 2.0, 8))])
    pos = rng.normal(size=(9, 3))
    bc = tuple(
        (2, np.zeros(3)) if e == "natural" else (1, np.zeros(3) if e is None else np.array(e)) for e in ends
    )
    ref = CubicSpline(times, pos, bc_type=bc)
    ours = PositionSpline(times, pos, start_velocity=ends[0], end_velocity=ends[1])
    tq = np.sort(rng.uniform(times[0], times[-1], 500))
    s = ours.sample(tq)
    for d, got in enumerate((s.position, s.velocity, s.acceleration)):
        np.testing.assert_allclose(got, ref(tq, d), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(ours.knot_velocities, ref(times, 1), atol=1e-10)


def _random_spline(rng, n=40):
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 1.0, n - 1))])
    rots = Rotation.from_rotvec(rng.normal(scale=0.8, size=(n, 3))).as_matrix()
    return OrientationSpline(times, rots), PositionSpline(times, rng.normal(size=(n, 3)))


@pytest.mark.parametrize("sort", [True, False])
def test_threads_give_the_same_bits_as_one(rng, sort):
    sp, ps = _random_spline(rng)
    tq = rng.uniform(sp.start_time, sp.end_time, 2 * _sampling.MIN_CHUNK + 17)
    if sort:
        tq.sort()
    one, two = sp.sample(tq, workers=1), sp.sample(tq, workers=3)
    for name in ("rotation", "angular_velocity", "angular_acceleration"):
        assert np.array_equal(getattr(one, name), getattr(two, name)), name
    p1, p2 = ps.sample(tq, workers=1), ps.sample(tq, workers=2)
    assert np.array_equal(p1.position, p2.position) and np.array_equal(p1.acceleration, p2.acceleration)


def test_chunks_cover_the_batch_once_and_go_to_the_free_thread():
    """run_chunked cuts a batch into chunks that the threads take as they finish: every row once, and a
    thread slowed down (here the calling thread, sleeping in its first chunk) takes fewer of them."""
    import threading
    import time

    m = 8 * _sampling.MIN_CHUNK
    seen: list[tuple[int, int, int]] = []
    caller = threading.get_ident()

    def kernel(tq, lo, out):
        if threading.get_ident() == caller and not any(who == caller for who, _, _ in seen):
            time.sleep(0.5)  # releases the GIL, as the compiled kernels do
        seen.append((threading.get_ident(), lo, lo + tq.shape[0]))
        out[lo : lo + tq.shape[0]] += 1.0

    out = np.zeros(m)
    _sampling.run_chunked(kernel, np.arange(float(m)), (), (out,), 2)
    np.testing.assert_array_equal(out, 1.0)  # every row written exactly once
    assert len(seen) == 2 * _sampling.CHUNKS_PER_WORKER
    assert sorted(hi - lo for _, lo, hi in seen)[0] >= _sampling.MIN_CHUNK // 2
    mine = sum(1 for who, _, _ in seen if who == caller)
    assert mine < len(seen) // 2, f"the slowed thread took {mine} of {len(seen)} chunks"


def test_out_buffers_are_filled_and_reused(rng):
    sp, ps = _random_spline(rng)
    tq = np.sort(rng.uniform(sp.start_time, sp.end_time, 1000))
    R, V = sp.empty_buffers(tq.size)
    s = sp.sample(tq, out=(R, V))
    fresh = sp.sample(tq)
    assert np.shares_memory(s.rotation, R) and np.shares_memory(s.angular_acceleration, V)
    np.testing.assert_array_equal(s.rotation, fresh.rotation)
    np.testing.assert_array_equal(s.angular_velocity, fresh.angular_velocity)
    np.testing.assert_allclose(s.angular_velocity_body, fresh.angular_velocity_body, atol=1e-15)
    with pytest.raises(ValueError, match="read-only"):
        s.rotation[0, 0, 0] = 1.0  # the sample's views are read-only; the caller's buffer is not
    R[0, 0, 0] = 1.0
    P = np.empty((3, tq.size, 3))
    p = ps.sample(tq, out=P)
    np.testing.assert_array_equal(p.velocity, ps.sample(tq).velocity)
    assert np.shares_memory(p.position, P)


@pytest.mark.parametrize(
    ("out", "match"),
    [
        ((np.empty((10, 3, 3)),), "tuple of 2 arrays"),
        ((np.empty((9, 3, 3)), np.empty((2, 10, 3))), r"out rotation: expected shape \(10, 3, 3\)"),
        ((np.empty((10, 3, 3)), np.empty((2, 10, 3), dtype=np.float32)), "out rates: expected dtype float64"),
        ((np.empty((10, 3, 3)), np.empty((2, 10, 3), order="F")), "out rates: expected a C-contiguous"),
        ((np.empty((10, 3, 3)), [0.0]), "out rates: expected a numpy array"),
    ],
)
def test_bad_out_buffers_are_refused(rng, out, match):
    sp, _ = _random_spline(rng)
    with pytest.raises(InputError, match=match):
        sp.sample(np.linspace(sp.start_time, sp.end_time, 10), out=out)


def test_out_read_only_overlapping_and_scalar_are_refused(rng):
    sp, ps = _random_spline(rng)
    tq = np.linspace(sp.start_time, sp.end_time, 10)
    R, V = sp.empty_buffers(10)
    V.flags.writeable = False
    with pytest.raises(InputError, match="out rates: the array is read-only"):
        sp.sample(tq, out=(R, V))
    block = np.empty(90 + 60)
    with pytest.raises(InputError, match="out rates overlaps out rotation"):
        sp.sample(tq, out=(block[:90].reshape(10, 3, 3), block[30:90].reshape(2, 10, 3)))
    with pytest.raises(InputError, match="out= buffers are for a batch"):
        sp.sample(np.float64(1.0), out=sp.empty_buffers(1))
    with pytest.raises(InputError, match=r"out rates: expected shape \(3, 10, 3\)"):
        ps.sample(tq, out=np.empty((10, 3)))
    for bad in (0, -1, 1.5, True):
        with pytest.raises(InputError, match="workers must be None or an int >= 1"):
            sp.sample(tq, workers=bad)


def test_one_compiled_signature_whatever_the_input_layout(rng):
    """Sliced, Fortran-ordered, float32, list and integer inputs reach the kernels as C-contiguous
    float64: no second compile."""
    sp, ps = _random_spline(rng)
    pose = PoseTrajectory(sp, ps)
    tq = np.linspace(sp.start_time, sp.end_time, 20)
    inputs = [
        tq,
        tq[::3],
        np.asfortranarray(tq),
        tq.astype(np.float32),
        list(tq[:4]),
        1,
        np.float32(1.5),
        2.0,
    ]
    for t in inputs:
        sp.sample(t)
        ps.sample(t)
        pose.sample(t)
    sp.sample(tq, workers=2)
    kernels = (_kernels.eval_spline, _kernels.eval_position, _kernels.eval_one, _kernels.eval_position_one)
    for kernel in kernels:
        # on an empty cache, eval_one's compile adds eval_spline's body typed with its literal
        # arguments (lo = 0, ...): a kernel calling a kernel, not an input's layout; so counted apart
        called = [s for s in kernel.signatures if not any(isinstance(a, types.Literal) for a in s)]
        assert len(called) == 1, kernel.signatures


def test_scalar_paths_equal_the_batch_paths(rng):
    sp, ps = _random_spline(rng)
    held = OrientationSpline(sp.times, sp.rotations, extrapolate="hold")
    other_knots = PositionSpline(np.append(sp.times[:-1:2], sp.end_time), rng.normal(size=(21, 3)))
    poses = (
        PoseTrajectory(sp, ps),  # shared knots: one pose table, one kernel call
        PoseTrajectory(sp),
        PoseTrajectory(held, PositionSpline(ps.times, ps.positions, extrapolate="hold")),
        PoseTrajectory(sp, other_knots),  # two kernel calls
        PoseTrajectory(held, ps),  # different extrapolation: two kernel calls
    )
    assert [p._fast[5] is None for p in poses] == [True, True, True, False, False]
    for pose in poses:
        for t in (*rng.uniform(sp.start_time, sp.end_time, 5), sp.start_time, sp.end_time):
            one, batch = pose.sample(float(t)), pose.sample(np.array([t]))
            for name in ("rotation", "angular_velocity", "angular_acceleration", "angular_velocity_body"):
                np.testing.assert_allclose(getattr(one, name), getattr(batch, name)[0], atol=1e-14)
            if pose.has_position:
                for name in ("position", "linear_velocity", "linear_acceleration"):  # one kernel or two
                    np.testing.assert_allclose(getattr(one, name), getattr(batch, name)[0], atol=1e-13)
            else:
                assert one.position is None and not one.has_position
            assert isinstance(one.time, float)
            with pytest.raises(ValueError, match="read-only"):
                one.angular_velocity[0] = 0.0
    hold_pose = PoseTrajectory(held, PositionSpline(ps.times, ps.positions, extrapolate="hold"))
    after = hold_pose.sample(sp.end_time + 5.0)
    np.testing.assert_allclose(after.rotation, sp.rotations[-1], atol=1e-15)
    np.testing.assert_array_equal(after.angular_velocity, 0.0)
    np.testing.assert_allclose(after.position, ps.positions[-1], atol=1e-15)


@pytest.mark.parametrize("t", [-1.0, math.nan, math.inf])
def test_scalar_fast_paths_refuse_like_the_general_path(rng, t):
    sp, ps = _random_spline(rng)
    for traj in (sp, ps, PoseTrajectory(sp, ps)):
        with pytest.raises(InputError, match=r"not finite|outside"):
            traj.sample(t)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**31 - 1),
    hold=st.booleans(),
    step=st.floats(0.05, 3.0),  # rotation-vector steps [rad]: both sides of the series threshold
)
def test_one_time_equals_the_batch_bit_for_bit(seed, hold, step):
    """sample(float) (one (7, 3) block through the scalar entry point) gives the batch's bits for
    the rotation and the world rates, the body rates R^T omega to rounding, and the same as the
    general scalar path (np.float64, 0-d array); with hold, also outside the span."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 12))
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 3.0, n - 1))])
    rots = Rotation.from_rotvec(rng.normal(scale=step, size=(n, 3)))
    method = "linear" if seed % 3 == 0 else "exact"
    sp = OrientationSpline(times, rots, extrapolate="hold" if hold else None, method=method)
    ts = rng.uniform(times[0], times[-1], 6)
    if hold:
        ts = np.append(ts, [times[0] - 1.0, times[-1] + 2.5])
    ts = np.append(ts, times)  # the knots themselves
    batch = sp.sample(ts)
    for i, t in enumerate(ts):
        one = sp.sample(float(t))
        assert one.time == float(t) and type(one.time) is float
        np.testing.assert_array_equal(one.rotation, batch.rotation[i])
        np.testing.assert_array_equal(one.angular_velocity, batch.angular_velocity[i])
        np.testing.assert_array_equal(one.angular_acceleration, batch.angular_acceleration[i])
        np.testing.assert_allclose(
            one.angular_velocity_body, batch.angular_velocity_body[i], rtol=0, atol=1e-12
        )
        np.testing.assert_allclose(
            one.angular_acceleration_body, batch.angular_acceleration_body[i], rtol=0, atol=1e-11
        )
        for general in (sp.sample(np.float64(t)), sp.sample(np.array(t))):
            for name in ("rotation", "angular_velocity", "angular_acceleration", "angular_velocity_body"):
                np.testing.assert_array_equal(getattr(one, name), getattr(general, name))
        for name in ("rotation", "angular_velocity", "angular_acceleration", "angular_velocity_body",
                     "angular_acceleration_body"):  # fmt: skip
            assert not getattr(one, name).flags.writeable, name
        np.testing.assert_allclose(one.quaternion, batch.quaternion[i], atol=1e-15)


def _assert_pose_rows(pose, ts, sp, ps, tolerances) -> None:
    """Each ``pose.sample(float(t))`` against the two splines' batches at ``ts``: the attitude bit for
    bit, the position, velocity and acceleration within ``tolerances`` [m, m/s, m/s^2] (0: exact);
    every field read-only."""
    o_batch, p_batch = sp.sample(ts), ps.sample(ts)
    for i, t in enumerate(ts):
        one = pose.sample(float(t))
        np.testing.assert_array_equal(one.rotation, o_batch.rotation[i])
        np.testing.assert_array_equal(one.angular_velocity, o_batch.angular_velocity[i])
        np.testing.assert_array_equal(one.angular_acceleration, o_batch.angular_acceleration[i])
        for name, ref, tol in zip(("position", "linear_velocity", "linear_acceleration"),
                                  (p_batch.position, p_batch.velocity, p_batch.acceleration),
                                  tolerances, strict=True):  # fmt: skip
            np.testing.assert_allclose(getattr(one, name), ref[i], rtol=0, atol=tol, err_msg=name)
            assert not getattr(one, name).flags.writeable, name


def _pose_times(rng, knots: np.ndarray, hold: bool) -> np.ndarray:
    """Times to sample a pose at: six inside the span (``knots`` from first to last), the knots, and
    with ``hold`` one before and one after the span."""
    ts = np.append(rng.uniform(knots.min(), knots.max(), 6), knots)
    return np.append(ts, [knots.min() - 0.5, knots.max() + 0.5]) if hold else ts


@settings(max_examples=20, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1), hold=st.booleans())
def test_one_pose_time_equals_the_batch_bit_for_bit(seed, hold):
    """PoseTrajectory.sample(float) on shared knots (one kernel call on the pose table) and
    PositionSpline.sample(float) (the position kernel's entry point) give the batch paths' bits."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 10))
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 3.0, n - 1))])
    ex = "hold" if hold else None
    sp = OrientationSpline(times, Rotation.from_rotvec(rng.normal(size=(n, 3))), extrapolate=ex)
    ps = PositionSpline(times, rng.normal(size=(n, 3)), start_velocity="natural", extrapolate=ex)
    pose = PoseTrajectory(sp, ps)
    assert pose._fast[5] is None  # the one-call path
    ts = _pose_times(rng, times, hold)
    _assert_pose_rows(pose, ts, sp, ps, (1e-14, 1e-13, 1e-12))  # the pose table's own arithmetic
    p_batch = ps.sample(ts)
    for i, t in enumerate(ts):
        p_one = ps.sample(float(t))
        np.testing.assert_array_equal(p_one.position, p_batch.position[i])
        np.testing.assert_array_equal(p_one.velocity, p_batch.velocity[i])
        np.testing.assert_array_equal(p_one.acceleration, p_batch.acceleration[i])


@settings(max_examples=15, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1), hold=st.booleans())
def test_one_pose_time_on_other_knots_equals_the_two_batches_bit_for_bit(seed, hold):
    """PoseTrajectory.sample(float) with the position on knots of its own (two scalar kernel calls):
    the attitude and the position are the two splines' batch samples at that time, bit for bit."""
    rng = np.random.default_rng(seed)
    n, k = (int(x) for x in rng.integers(2, 10, 2))
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 3.0, n - 1))])
    inner = np.sort(rng.uniform(times[0], times[-1], k))[1:-1] if k > 2 else np.empty(0)
    ptimes = np.unique(np.concatenate([[times[0]], inner, [times[-1]]]))
    ex = "hold" if hold else None
    sp = OrientationSpline(times, Rotation.from_rotvec(rng.normal(size=(n, 3))), extrapolate=ex)
    ps = PositionSpline(ptimes, rng.normal(size=(ptimes.size, 3)), extrapolate=ex)
    pose = PoseTrajectory(sp, ps)
    shared = ptimes.shape == times.shape and np.array_equal(ptimes, times)
    assert (pose._fast[5] is None) == shared  # the two-call path unless the knots are the same
    ts = _pose_times(rng, np.concatenate([times, ptimes]), hold)
    _assert_pose_rows(pose, ts, sp, ps, (0.0, 0.0, 0.0))


def test_one_time_path_has_its_own_arrays(rng):
    """Two samples of one time never share memory (a fresh block each), and the block is read-only."""
    sp, _ = _random_spline(rng)
    a, b = sp.sample(0.3), sp.sample(0.3)
    assert not np.shares_memory(a.rotation, b.rotation)
    with pytest.raises(ValueError, match="read-only"):
        a.angular_velocity[0] = 1.0


@pytest.mark.parametrize("kind", ["orientation", "position"])
def test_first_scalar_sample_announces_its_own_kernel_once(rng, monkeypatch, capsys, kind):
    """The scalar kernel compiles apart from the spline group (a plan and a batch never need it): a
    process's first scalar sample says so, once, if it is not cached; every later one goes straight to
    the compiled entry point, and both give the batch path's bits."""
    from planner import _numba_cache
    from planner.trajectories import orientation, position

    sp, ps = _random_spline(rng)
    module, label = (orientation, "scalar") if kind == "orientation" else (position, "scalar position")
    monkeypatch.setattr(module, "_one", module._first_one)
    monkeypatch.setattr(_numba_cache, "_checked", set())
    monkeypatch.setattr(_numba_cache, "is_cached", lambda dispatcher: False)  # as on a cold cache
    t = 0.37 * sp.end_time
    spline = sp if kind == "orientation" else ps
    first, later = spline.sample(t), spline.sample(t)
    err = capsys.readouterr().err
    assert err.count(f"compiling {label} sample kernels, once per machine") == 1, err
    assert module._one is not module._first_one
    batch = spline.sample(np.array([t]))
    if kind == "position":
        for s in (first, later):
            for field in ("position", "velocity", "acceleration"):
                np.testing.assert_array_equal(getattr(s, field), getattr(batch, field)[0])
        return
    for s in (first, later):
        np.testing.assert_array_equal(s.rotation, batch.rotation[0])
        np.testing.assert_array_equal(s.angular_velocity, batch.angular_velocity[0])
        np.testing.assert_array_equal(s.angular_acceleration, batch.angular_acceleration[0])
        # a batch derives its body rates from the world ones (R^T omega): equal to rounding
        np.testing.assert_allclose(s.angular_velocity_body, batch.angular_velocity_body[0], atol=1e-12)
