"""Position spline: knots, C2 continuity, the design note's velocity equations, end conditions, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.errors import InputError
from planner.trajectories.position import PositionSpline, check_times


def _random(rng, n: int = 7):
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 2.0, n - 1))])
    return times, rng.normal(size=(n, 3))


@pytest.mark.parametrize("ends", [(None, None), ("natural", "natural"), ([0.3, -0.1, 0.2], "natural")])
def test_knots_continuity_and_end_conditions(rng, ends):
    for n in (2, 3, 9):
        times, pos = _random(rng, n)
        spline = PositionSpline(times, pos, start_velocity=ends[0], end_velocity=ends[1])
        s = spline.sample(times)
        np.testing.assert_allclose(s.position, pos, atol=1e-12)
        eps = 1e-9
        left = spline.sample(times[1:-1] - eps)
        right = spline.sample(times[1:-1] + eps)
        np.testing.assert_allclose(left.velocity, right.velocity, atol=1e-6)
        np.testing.assert_allclose(left.acceleration, right.acceleration, atol=1e-5)
        for k, end in ((0, ends[0]), (-1, ends[1])):
            if end is None:
                np.testing.assert_allclose(s.velocity[k], 0.0, atol=1e-12)
            elif end == "natural":
                np.testing.assert_allclose(s.acceleration[k], 0.0, atol=1e-9)
            else:
                np.testing.assert_allclose(s.velocity[k], end, atol=1e-12)


def test_velocities_solve_the_notes_tridiagonal_system(rng):
    """Eq. 4c of the design note: v_{j-1}/h_{j-1} + 2 (1/h_{j-1} + 1/h_j) v_j + v_{j+1}/h_j
    = 3 dx_{j-1}/h_{j-1}^2 + 3 dx_j/h_j^2 at every interior waypoint."""
    times, pos = _random(rng, 10)
    v = PositionSpline(times, pos).sample(times).velocity
    h = np.diff(times)[:, None]
    dx = np.diff(pos, axis=0)
    lhs = v[:-2] / h[:-1] + 2 * (1 / h[:-1] + 1 / h[1:]) * v[1:-1] + v[2:] / h[1:]
    rhs = 3 * dx[:-1] / h[:-1] ** 2 + 3 * dx[1:] / h[1:] ** 2
    np.testing.assert_allclose(lhs, rhs, rtol=1e-10, atol=1e-10)


def test_rates_equal_finite_differences(rng):
    times, pos = _random(rng)
    spline = PositionSpline(times, pos, end_velocity="natural")
    t = np.sort(rng.uniform(times[0] + 1e-3, times[-1] - 1e-3, 50))
    h = 1e-6
    s, sp, sm = spline.sample(t), spline.sample(t + h), spline.sample(t - h)
    np.testing.assert_allclose(s.velocity, (sp.position - sm.position) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(s.acceleration, (sp.velocity - sm.velocity) / (2 * h), atol=1e-5)


def test_scalar_and_batch_shapes_and_readonly(rng):
    times, pos = _random(rng, 4)
    spline = PositionSpline(times, pos)
    one = spline.sample(float(times[1]))
    assert one.position.shape == (3,) and one.velocity.shape == (3,) and isinstance(one.time, float)
    assert spline.sample(times).position.shape == (4, 3)
    assert spline.duration == pytest.approx(times[-1] - times[0]) and len(spline) == 4
    with pytest.raises(ValueError):
        spline.positions[0, 0] = 1.0


def test_constant_and_hold():
    c = PositionSpline.constant([0.1, 0.2, 0.3], 1.0, 3.0)
    s = c.sample(np.linspace(1.0, 3.0, 5))
    np.testing.assert_allclose(s.position, np.tile([0.1, 0.2, 0.3], (5, 1)), atol=1e-15)
    np.testing.assert_array_equal(s.velocity, 0.0)
    moving = PositionSpline([0.0, 1.0], [[0, 0, 0], [1, 0, 0]], end_velocity=[1.0, 0, 0], extrapolate="hold")
    h = moving.sample(np.array([-1.0, 2.0]))
    np.testing.assert_allclose(h.position, [[0, 0, 0], [1, 0, 0]], atol=1e-15)
    np.testing.assert_array_equal(h.velocity, 0.0)
    np.testing.assert_array_equal(h.acceleration, 0.0)
    with pytest.raises(InputError, match=r"sample time 2\.0 is outside the trajectory \[0\.0, 1\.0\] s"):
        moving.sample(2.0, extrapolate=None)


BAD = [
    (
        lambda: PositionSpline([0, 1], [[0, 0], [1, 1]]),
        r"positions: expected shape \(n, 3\) \[m\], got \(2, 2\)",
    ),
    (lambda: PositionSpline([0, 1, 2], np.zeros((2, 3))), r"times: expected 2 times for 2 waypoints, got 3"),
    (lambda: PositionSpline([0], np.zeros((1, 3))), r"need at least 2 waypoints, got 1"),
    (lambda: PositionSpline([0, 1, 1], np.zeros((3, 3))), r"times\[2\] = 1\.0 <= times\[1\] = 1\.0"),
    (lambda: PositionSpline([0, math.nan], np.zeros((2, 3))), r"times\[1\] = nan is not finite"),
    (lambda: PositionSpline([0, 1], [[0, 0, 0], [0, math.inf, 0]]), r"positions\[1\] .* must be finite"),
    (
        lambda: PositionSpline([0, 1], np.zeros((2, 3)), start_velocity="free"),
        r"start_velocity: expected None",
    ),
    (
        lambda: PositionSpline([0, 1], np.zeros((2, 3)), end_velocity=[1, 2]),
        r"end_velocity: expected a \(3,\)",
    ),
    (lambda: PositionSpline([0, 1], np.zeros((2, 3)), end_velocity=[1, 2, np.nan]), r"must be finite"),
    (lambda: PositionSpline([0, 1], np.zeros((2, 3)), extrapolate="clip"), r"extrapolate must be None"),
    (lambda: PositionSpline([0, 1], np.zeros((2, 3))).sample(-0.5), r"sample time -0\.5 is outside"),
    (
        lambda: PositionSpline([0, 1], np.zeros((2, 3))).sample([0.5, np.nan]),
        r"sample time nan is not finite",
    ),
    (lambda: PositionSpline.constant([0, 0], 0, 1), r"position: expected shape \(3,\)"),
    (lambda: check_times(np.zeros((2, 2))), r"times must have shape \(n,\), got \(2, 2\)"),
    (lambda: PositionSpline([0, 1], [[0, 0, 0], [1, 1]]), r"positions: expected numbers, got list"),
    (lambda: PositionSpline(["a", "b"], np.zeros((2, 3))), r"times: expected (real )?numbers"),
]


@pytest.mark.parametrize(("make", "match"), BAD)
def test_bad_input(make, match):
    with pytest.raises(InputError, match=match):
        make()


@pytest.mark.parametrize("last", [49.0, 3.0, 0.1 + 0.2])
def test_every_knot_is_hit_bit_for_bit(rng, last):
    """The evaluation multiplies by 1 / h_j (one division per segment, not per sample), and still hits
    every knot exactly, the last one too, where (t_N - t_{N-1}) (1 / h) is not 1 (49 (1 / 49) =
    1 - 2^-53): there u = 1 exactly, so a last segment that ends where it starts, with a nonzero end
    velocity, gives p_N = 0 exactly (at u = 1 - 2^-53 it would be -2^-53 h v_N); as one time, in a
    batch, sorted or not."""
    times = np.array([0.0, 1.0, 1.0 + last])
    pos = np.concatenate([rng.normal(size=(1, 3)), np.zeros((2, 3))])
    spline = PositionSpline(times, pos, end_velocity=[0.7, -1.3, 2.1])
    for ts, expected in ((times, pos), (times[::-1], pos[::-1])):
        np.testing.assert_array_equal(spline.sample(ts).position, expected)
    for k, t in enumerate(times):
        np.testing.assert_array_equal(spline.sample(float(t)).position, pos[k])
