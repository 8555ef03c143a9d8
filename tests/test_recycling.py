"""Scalar samples are recycled only when nothing references them (planner.trajectories.samples).

A dropped sample's object and block are rewritten by the next scalar call; a sample that is still held,
or any array taken from it (a field, a view of a field, a body rate, a buffer export, an object sharing
its arrays), keeps its values whatever is sampled afterwards. Every recycled sample equals a fresh
sample of its own time (recycling off) bit for bit; fresh samples against the batch path are checked
in test_sampling.py.
"""

from __future__ import annotations

import copy
import threading

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planner.trajectories import samples as samples_module
from planner.trajectories.orientation import OrientationSpline
from planner.trajectories.pose import PoseTrajectory
from planner.trajectories.position import PositionSpline
from planner.trajectories.samples import recycle_scalar_samples

ATTITUDE = ("rotation", "angular_velocity", "angular_acceleration", "angular_velocity_body",
            "angular_acceleration_body")  # fmt: skip
FIELDS = {
    "orientation": ATTITUDE,
    "pose": (*ATTITUDE, "position", "linear_velocity", "linear_acceleration"),
    "pose-attitude": ATTITUDE,
    "pose-two-knots": (*ATTITUDE, "position", "linear_velocity", "linear_acceleration"),
    "position": ("position", "velocity", "acceleration"),
}


def _trajectory(kind: str, seed: int):
    """A random trajectory of ``kind`` on [0, 4] s, and its field names."""
    rng = np.random.default_rng(seed)
    times = np.sort(np.r_[0.0, rng.uniform(0.0, 4.0, 5), 4.0])
    times = np.unique(times)
    sp = OrientationSpline(times, Rotation.from_rotvec(rng.normal(size=(times.size, 3))))
    ps = PositionSpline(times, rng.normal(size=(times.size, 3)))
    if kind == "orientation":
        return sp
    if kind == "position":
        return ps
    if kind == "pose":
        return PoseTrajectory(sp, ps)
    if kind == "pose-attitude":
        return PoseTrajectory(sp)
    other = np.linspace(0.0, 4.0, 9)  # the position on its own knots: two blocks, never recycled
    return PoseTrajectory(sp, PositionSpline(other, rng.normal(size=(other.size, 3))))


def _values(sample, fields) -> dict[str, np.ndarray]:
    return {name: np.array(getattr(sample, name), copy=True) for name in fields}


def _fresh(traj, ts, fields) -> list[dict[str, np.ndarray]]:
    """The values of fresh scalar samples (recycling off) at the times ``ts``."""
    recycle_scalar_samples(False)
    try:
        return [_values(traj.sample(float(t)), fields) for t in ts]
    finally:
        recycle_scalar_samples(True)


def _assert_values(sample, expected: dict[str, np.ndarray], what: str) -> None:
    for name, value in expected.items():
        np.testing.assert_array_equal(getattr(sample, name), value, err_msg=f"{what}: {name}")


@pytest.fixture(autouse=True)
def _recycling_on():
    assert recycle_scalar_samples(True), "recycling should be on under CPython with the GIL"
    yield
    recycle_scalar_samples(True)


@pytest.mark.parametrize("kind", ["orientation", "pose", "pose-attitude", "position"])
def test_a_dropped_sample_is_rewritten_with_the_new_times_values(kind):
    """The recycling is active (the same object comes back), and what it holds is a fresh sample's
    values at the new time, bit for bit, with the cached quaternion of the old time forgotten."""
    traj = _trajectory(kind, 1)
    fields = FIELDS[kind]
    ts = np.array([0.3, 1.7, 2.9, 4.0, 0.0])
    fresh = _fresh(traj, ts, fields)
    batch = traj.sample(ts)
    s = traj.sample(float(ts[0]))
    first = id(s)
    for i, t in enumerate(ts):
        if kind != "position":
            s.quaternion  # noqa: B018  # cached on the object: must not survive the recycling
        del s
        s = traj.sample(float(t))
        if i > 0:  # the previous tick's sample was dropped first: its entry comes back
            assert id(s) == first, "a dropped sample was not recycled"
        assert s.time == t
        _assert_values(s, fresh[i], f"t = {t}")
        if kind != "position":
            np.testing.assert_allclose(s.quaternion, batch.quaternion[i], rtol=0, atol=1e-15)


@pytest.mark.parametrize("kind", ["orientation", "pose", "pose-attitude", "pose-two-knots", "position"])
@pytest.mark.parametrize("seed", [3, 4])
def test_anything_still_held_keeps_its_values(kind, seed):
    """Each way a caller can hold on to a scalar sample's data, while the sample itself is dropped and
    more samples are taken: the field, a view of it, its transpose, an ``np.asarray`` of it, a
    memoryview, the sample's shallow copy, a pose built from it; the held data never changes."""
    traj = _trajectory(kind, seed)
    fields = FIELDS[kind]
    rng = np.random.default_rng(seed)
    holders = {
        "field": lambda s, name: getattr(s, name),
        "view": lambda s, name: getattr(s, name)[..., 1:],
        "transpose": lambda s, name: getattr(s, name).T,
        "asarray": lambda s, name: np.asarray(getattr(s, name)),
        "memoryview": lambda s, name: memoryview(getattr(s, name)),
    }
    for how, hold in holders.items():
        for name in fields:
            s = traj.sample(float(rng.uniform(0.0, 4.0)))
            held = hold(s, name)
            before = np.array(held, copy=True)
            del s
            for _ in range(2 * samples_module.POOL_SIZE + 1):  # every entry of the pool goes round
                traj.sample(float(rng.uniform(0.0, 4.0)))
            np.testing.assert_array_equal(np.asarray(held), before, err_msg=f"{how} of {name}")
    s = traj.sample(1.25)
    expected = _values(s, fields)
    others = [copy.copy(s)]  # a shallow copy shares the arrays
    if kind != "position":  # so does a pose built from the sample (attitude fields, and the position's)
        others.append(samples_module.PoseSample.from_orientation(
            s, getattr(s, "position", None), getattr(s, "linear_velocity", None),
            getattr(s, "linear_acceleration", None),
        ))  # fmt: skip
    del s
    for _ in range(2 * samples_module.POOL_SIZE + 1):
        traj.sample(float(rng.uniform(0.0, 4.0)))
    for other in others:
        _assert_values(other, expected, f"a {type(other).__name__} sharing the sample's arrays")


@pytest.mark.parametrize("kind", ["orientation", "pose", "pose-attitude", "position"])
def test_held_samples_in_a_loop_keep_their_values(kind):
    """A loop that keeps every other sample and drops the rest: each kept one still equals a fresh
    sample of its own time after the loop; the dropped ones were recycled (few distinct objects overall)."""
    traj = _trajectory(kind, 5)
    fields = FIELDS[kind]
    ts = np.linspace(0.0, 4.0, 41)
    fresh = _fresh(traj, ts, fields)
    kept = {}
    for i, t in enumerate(ts):
        s = traj.sample(float(t))
        if i % 2 == 0:
            kept[i] = s
        del s
    for i, s in kept.items():
        _assert_values(s, fresh[i], f"kept sample {i}")
    ids = []
    s = None
    for t in ts:
        s = traj.sample(float(t))  # the usual 1 kHz loop: the previous sample dropped on rebinding
        ids.append(id(s))
    # once the pool has let go of the kept samples' entries, the loop cycles through two
    assert len(set(ids[-20:])) == 2, "the rebinding loop should cycle through two entries"


def test_threads_sampling_one_spline_never_see_each_others_writes():
    """Four threads sample the same splines at their own times and keep some samples: every kept sample
    equals a fresh sample of its time afterwards (an entry is taken from the pool before its counts are
    read, so two threads never rewrite one entry)."""
    sp = _trajectory("orientation", 6)
    pose = _trajectory("pose", 6)
    ts = np.linspace(0.0, 4.0, 2001)
    o_fresh, p_fresh = _fresh(sp, ts, FIELDS["orientation"]), _fresh(pose, ts, FIELDS["pose"])
    kept: list[list] = [[] for _ in range(4)]
    errors: list[BaseException] = []

    def work(k: int) -> None:
        try:
            for i in range(k, ts.size, 4):
                o, p = sp.sample(float(ts[i])), pose.sample(float(ts[i]))
                if i % 3 == 0:
                    kept[k].append((i, o, p))
        except BaseException as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    assert sum(len(k) for k in kept) == len(range(0, ts.size, 3))
    for rows in kept:
        for i, o, p in rows:
            _assert_values(o, o_fresh[i], f"orientation {i}")
            _assert_values(p, p_fresh[i], f"pose {i}")


@pytest.mark.parametrize("kind", ["orientation", "pose", "pose-attitude", "position"])
def test_recycling_off_builds_a_fresh_sample_each_call(kind):
    """recycle_scalar_samples(False): every call a new object (and new memory), the same values."""
    traj = _trajectory(kind, 7)
    fields = FIELDS[kind]
    on = traj.sample(2.2)
    expected = _values(on, fields)
    del on
    assert recycle_scalar_samples(False) is False
    a = traj.sample(2.2)
    first, block = id(a), getattr(a, fields[0])
    del a
    b = traj.sample(2.2)
    assert id(b) != first or not np.shares_memory(getattr(b, fields[0]), block)
    _assert_values(b, expected, "recycling off")
    assert recycle_scalar_samples(True) is True


@pytest.mark.parametrize("kind", ["orientation", "pose", "pose-attitude"])
def test_recycled_arrays_are_read_only(kind):
    """The attitude fields of a recycled sample stay read-only (the kernel writes the block's owner,
    which the sample does not hand out)."""
    traj = _trajectory(kind, 8)
    s = traj.sample(0.5)
    del s
    s = traj.sample(1.5)
    for name in FIELDS[kind]:
        assert not getattr(s, name).flags.writeable, name
        with pytest.raises(ValueError, match="read-only"):
            getattr(s, name)[0] = 0.0


def test_the_import_time_check_rejects_counts_that_would_rewrite_a_held_sample():
    """The soundness check fails, and recycling stays off, when the expected counts are one too high
    (as if a reference held by a caller were the entry's own): the case the check exists for."""
    assert recycle_scalar_samples(True)
    cell = samples_module._FREE["orientation"]
    free = cell[0]
    try:
        cell[0] = tuple(c + 1 for c in free)
        assert not samples_module._recycling_is_sound("orientation")
        cell[0] = tuple(c - 1 for c in free)
        assert not samples_module._recycling_is_sound("orientation")  # never recycles: reported as unsound
    finally:
        cell[0] = free
    assert samples_module._recycling_is_sound("orientation")
