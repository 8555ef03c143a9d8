"""Scalar and batch samples agree at interior times of EVERY segment of long trajectories (the scalar
path has its own segment search), in increasing, decreasing and random order, and both reproduce the
knots; the scalar rates match central differences of the scalar R(t) inside each segment. (Slerp, RPY
and the angle-axis trajectory have one segment: their own tests cover them.)"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planner.trajectories.orientation import OrientationSpline
from planner.trajectories.pose import PoseTrajectory
from planner.trajectories.position import PositionSpline

N_WAYPOINTS = 12


def _times(rng):
    return np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 1.5, N_WAYPOINTS - 1))])


def _rotations(rng):
    steps = Rotation.from_rotvec(rng.normal(size=(N_WAYPOINTS, 3)) * 0.5)
    out = [Rotation.identity()]
    for s in steps[1:]:
        out.append(s * out[-1])
    return Rotation.concatenate(out).as_matrix()


def _trajectories(rng):
    times, R = _times(rng), _rotations(rng)
    p = rng.normal(size=(N_WAYPOINTS, 3)) * 0.2
    orientation = OrientationSpline(times, R)
    return {
        "exact": orientation,
        "linear": OrientationSpline(times, R, method="linear"),
        "pose": PoseTrajectory(orientation, PositionSpline(times, p)),
        "position": PositionSpline(times, p),
    }


FIELDS = ("rotation", "angular_velocity", "angular_acceleration", "position", "linear_velocity",
          "linear_acceleration")  # fmt: skip


def _fields(sample):
    return {f: np.asarray(getattr(sample, f)) for f in FIELDS if getattr(sample, f, None) is not None}


def _interior_times(times, rng, per_segment=3):
    out = []
    for a, b in itertools.pairwise(times):
        out.extend(a + (b - a) * np.sort(rng.uniform(0.02, 0.98, per_segment)))
    return np.array(out)


@pytest.mark.parametrize("kind", ["exact", "linear", "pose", "position"])
@pytest.mark.parametrize("order", ["increasing", "decreasing", "shuffled"])
def test_scalar_equals_batch_inside_every_segment(kind, order, rng):
    traj = _trajectories(rng)[kind]
    tq = _interior_times(traj.times, rng)
    assert len(tq) == 3 * (N_WAYPOINTS - 1)  # every segment, including the third and later ones
    if order == "decreasing":
        tq = tq[::-1]
    elif order == "shuffled":
        tq = rng.permutation(tq)
    batch = _fields(traj.sample(tq))
    for k, t in enumerate(tq):
        scalar = _fields(traj.sample(float(t)))
        assert scalar.keys() == batch.keys()
        for name, value in scalar.items():
            np.testing.assert_allclose(value, batch[name][k], rtol=1e-12, atol=1e-12,
                                       err_msg=f"{kind} {name} at t = {t} (segment "
                                               f"{np.searchsorted(traj.times, t) - 1})")  # fmt: skip


@pytest.mark.parametrize("kind", ["exact", "linear", "pose", "position"])
def test_knots_are_hit_by_scalar_and_batch(kind, rng):
    traj = _trajectories(rng)
    t = traj[kind]
    times = t.times
    batch = t.sample(times)
    rng2 = np.random.default_rng(20221203)  # the same draws the fixture made: rebuild the inputs
    times2, R = _times(rng2), _rotations(rng2)
    p = rng2.normal(size=(N_WAYPOINTS, 3)) * 0.2
    np.testing.assert_array_equal(times, times2)
    for j, tj in enumerate(times):
        s = t.sample(float(tj))
        if kind != "position":
            np.testing.assert_allclose(s.rotation, R[j], atol=1e-12, err_msg=f"knot {j}")
            np.testing.assert_allclose(batch.rotation[j], R[j], atol=1e-12, err_msg=f"knot {j}")
        if kind in ("pose", "position"):
            np.testing.assert_allclose(s.position, p[j], atol=1e-12, err_msg=f"knot {j}")
            np.testing.assert_allclose(batch.position[j], p[j], atol=1e-12, err_msg=f"knot {j}")


def _vee(S):
    return np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]]) / 2


@pytest.mark.parametrize("kind", ["exact", "linear", "pose"])
def test_scalar_rates_are_derivatives_of_the_scalar_rotation_in_every_segment(kind, rng):
    traj = _trajectories(rng)[kind]
    h = 1e-5
    for t in _interior_times(traj.times, rng, per_segment=2):
        s = traj.sample(float(t))
        Rp, Rm = traj.sample(float(t + h)).rotation, traj.sample(float(t - h)).rotation
        omega_fd = _vee((Rp - Rm) / (2 * h) @ s.rotation.T)  # world frame: Rdot R^T = [omega]x
        np.testing.assert_allclose(s.angular_velocity, omega_fd, atol=5e-6, err_msg=f"{kind} at t = {t}")
        wp, wm = traj.sample(float(t + h)).angular_velocity, traj.sample(float(t - h)).angular_velocity
        np.testing.assert_allclose(s.angular_acceleration, (wp - wm) / (2 * h), atol=5e-5,
                                   err_msg=f"{kind} at t = {t}")  # fmt: skip
