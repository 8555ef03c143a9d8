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
