"""Sample types: quaternion order and sign, batching, and the error family's contracts."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planner.errors import ConvergenceError, InputError, LimitError, PlannerError, QPSolveError
from planner.trajectories.samples import OrientationSample


def _sample(rot: np.ndarray, t) -> OrientationSample:
    z = np.zeros(rot.shape[:-1])
    return OrientationSample(t, rot, z, z, z, z)


def test_quaternion_is_xyzw_with_nonnegative_w(rng):
    rots = Rotation.random(50, random_state=rng)
    s = _sample(rots.as_matrix(), np.arange(50.0))
    q = s.quaternion
    assert q.shape == (50, 4)
    assert np.all(q[:, 3] >= 0.0)
    np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), rots.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(s.quaternion_wxyz()[:, 0], q[:, 3])
    assert len(s) == 50


def test_scalar_sample_is_unbatched():
    s = _sample(np.eye(3), 0.5)
    np.testing.assert_allclose(s.quaternion, [0.0, 0.0, 0.0, 1.0])
    with pytest.raises(TypeError, match="not batched"):
        len(s)


def test_error_family():
    assert issubclass(InputError, ValueError) and issubclass(InputError, PlannerError)
    assert issubclass(LimitError, InputError)
    assert issubclass(QPSolveError, RuntimeError) and issubclass(ConvergenceError, PlannerError)
    e = LimitError("joint 'a' out", item="joint 'a'", value=2.0, lower=-1.0, upper=1.0)
    assert (e.item, e.value, e.lower, e.upper) == ("joint 'a'", 2.0, -1.0, 1.0)
    c = ConvergenceError("no", iterations=7, residual=1e-3)
    assert (c.iterations, c.residual) == (7, 1e-3)


@pytest.mark.parametrize("kind", ["orientation-scalar", "orientation-batch", "pose-scalar", "pose-batch",
                                  "pose-attitude"])  # fmt: skip
def test_samples_copy_and_pickle(kind):
    """copy.copy shares the arrays, copy.deepcopy and pickle copy them; every field survives (the body
    rates of a scalar sample, which come from its kernel block, too)."""
    import copy
    import pickle

    from scipy.spatial.transform import Rotation

    from planner.trajectories.orientation import OrientationSpline
    from planner.trajectories.pose import PoseTrajectory
    from planner.trajectories.position import PositionSpline

    times = np.array([0.0, 0.7, 1.5, 3.0])
    sp = OrientationSpline(times, Rotation.from_rotvec(np.random.default_rng(3).normal(size=(4, 3))))
    ps = PositionSpline(times, np.random.default_rng(4).normal(size=(4, 3)))
    traj = sp if kind.startswith("orientation") else PoseTrajectory(sp) if kind == "pose-attitude" else (
        PoseTrajectory(sp, ps))
    t = np.array([0.2, 1.1, 2.9]) if kind.endswith("batch") else 1.1
    s = traj.sample(t)
    names = ["time", "rotation", "angular_velocity", "angular_acceleration", "angular_velocity_body",
             "angular_acceleration_body"]  # fmt: skip
    if kind.startswith("pose"):
        names += ["position", "linear_velocity", "linear_acceleration"]
    shallow, deep, pickled = copy.copy(s), copy.deepcopy(s), pickle.loads(pickle.dumps(s))
    for other in (shallow, deep, pickled):
        assert type(other) is type(s)
        for name in names:
            a, b = getattr(s, name), getattr(other, name)
            if a is None:
                assert b is None, name
            else:
                np.testing.assert_array_equal(b, a, err_msg=name)
    assert np.shares_memory(shallow.rotation, s.rotation)
    assert not np.shares_memory(deep.rotation, s.rotation)
