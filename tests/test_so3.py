"""SO(3) helpers: group identities, Jacobians against finite differences and Pinocchio, the series on
both sides of their threshold (against a 50-digit reference), the half-turn axis, and bad input."""

from __future__ import annotations

import math
from decimal import Decimal, getcontext

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from planner import _kernels
from planner.errors import InputError
from planner.trajectories import so3

# random unit quaternions from hypothesis: 4 floats, normalized, away from zero
quaternions = (
    st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4)
    .map(np.array)
    .filter(lambda q: np.linalg.norm(q) > 0.1)
)
# rotation vectors of every angle in [0, pi)
rotvecs = st.tuples(quaternions, st.floats(0.0, math.pi - 1e-6)).map(
    lambda qa: (
        qa[0][:3] / max(np.linalg.norm(qa[0][:3]), 1e-12) * qa[1]
        if np.linalg.norm(qa[0][:3]) > 1e-6
        else np.array([0.0, 0.0, qa[1]])
    )
)

THRESHOLD = so3.SERIES_THRESHOLD
# angles on both sides of the series threshold, and across the range
ANGLES = [
    0.0,
    1e-12,
    1e-8,
    1e-4,
    0.1,
    0.5,
    THRESHOLD * (1 - 1e-9),
    THRESHOLD,
    THRESHOLD * (1 + 1e-9),
    1.5,
    2.5,
    3.0,
    math.pi - 1e-6,
    math.pi,
]


def _unit(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# ---------------------------------------------------------------------------------------------------
# group identities


@settings(max_examples=40, deadline=None, derandomize=True)
@given(quaternions)
def test_exp_of_log_is_identity(q):
    R = Rotation.from_quat(q).as_matrix()
    np.testing.assert_allclose(so3.exp(so3.log(R)), R, atol=1e-14)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(rotvecs)
def test_log_of_exp_is_identity_and_matches_scipy(phi):
    np.testing.assert_allclose(so3.log(so3.exp(phi)), phi, atol=1e-12)
    np.testing.assert_allclose(so3.exp(phi), Rotation.from_rotvec(phi).as_matrix(), atol=1e-15)


@pytest.mark.parametrize("angle", ANGLES)
def test_exp_log_at_every_angle(rng, angle):
    phi = _unit(rng, 20) * angle
    R = so3.exp(phi)
    np.testing.assert_allclose(R, Rotation.from_rotvec(phi).as_matrix(), atol=2e-16 * 4)
    back = so3.log(R)
    if angle < math.pi - 1e-3:
        np.testing.assert_allclose(back, phi, atol=1e-15 + 1e-15 * angle)
    np.testing.assert_allclose(so3.exp(back), R, atol=1e-15 * 4)


def test_batched_and_single_shapes(rng):
    phi = _unit(rng, 5)
    assert so3.exp(phi).shape == (5, 3, 3) and so3.exp(phi[0]).shape == (3, 3)
    assert so3.log(so3.exp(phi)).shape == (5, 3) and so3.log(np.eye(3)).shape == (3,)
    assert so3.right_jacobian(phi).shape == (5, 3, 3)
    assert so3.right_jacobian_dot(phi[0], phi[1]).shape == (3,)


def test_hat_vee(rng):
    v, w = rng.normal(size=(2, 7, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", so3.hat(v), w), np.cross(v, w), atol=1e-15)
    np.testing.assert_array_equal(so3.vee(so3.hat(v)), v)
    np.testing.assert_array_equal(so3.hat(v[0]), -so3.hat(v[0]).T)


# ---------------------------------------------------------------------------------------------------
# half turn: a deterministic axis


@pytest.mark.parametrize("axis", [[0, 0, 1], [0, 0, -1], [1, 1, 0], [-1, 2, -3], [0, -1, 0]])
def test_half_turn_axis_is_deterministic(axis):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    expected = a if a[np.argmax(np.abs(a))] > 0 else -a
    for sign in (1.0, -1.0):
        R = so3.exp(sign * math.pi * a)
        phi = so3.log(R)
        np.testing.assert_allclose(phi, math.pi * expected, atol=1e-9)
        np.testing.assert_allclose(so3.exp(phi), R, atol=1e-15)
    # a rotation just short of a half turn keeps its own axis (and its exact angle)
    eps = 1e-6
    np.testing.assert_allclose(so3.log(so3.exp(-(math.pi - eps) * a)), -(math.pi - eps) * a, atol=1e-12)


@pytest.mark.parametrize("gap", [0.5e-10, 1.5e-10, 4e-10, 1e-8])
def test_both_sides_of_the_half_turn_tolerance(rng, gap):
    """cos(theta/2) ~ gap/2 against PI_AXIS_TOLERANCE = 1e-10: inside, the canonical sign (norm up to
    pi + 2e-10); outside, the rotation's own axis. Either way an exact logarithm."""
    a = np.array([0.3, -0.9, 0.2])
    a /= np.linalg.norm(a)
    R = so3.exp(-(math.pi - gap) * a)  # largest component of -a is positive: the canonical side
    R2 = so3.exp((math.pi - gap) * a)
    for M, own in ((R, -a), (R2, a)):
        phi = so3.log(M)
        np.testing.assert_allclose(so3.exp(phi), M, atol=1e-15)
        inside = math.cos((math.pi - gap) / 2) < _kernels.PI_AXIS_TOLERANCE
        expected_axis = -a if inside else own
        np.testing.assert_allclose(phi / np.linalg.norm(phi), expected_axis, atol=1e-9)
        assert abs(np.linalg.norm(phi) - math.pi) <= gap + 1e-12


@pytest.mark.parametrize("angle", [2e-6 * (1 - 1e-3), 2e-6 * (1 + 1e-3)])
def test_both_sides_of_the_log_series_threshold(rng, angle):
    """Log switches to the atan series below |sin(theta/2)| = 1e-6 (theta ~ 2e-6)."""
    phi = _unit(rng, 10) * angle
    np.testing.assert_allclose(so3.log(so3.exp(phi)), phi, rtol=1e-12, atol=0)


def test_half_turn_with_rounding_noise_is_stable(rng):
    R = np.diag([-1.0, -1.0, 1.0])
    for _ in range(10):
        noisy = R + rng.normal(scale=1e-15, size=(3, 3))
        phi = so3.log(noisy)
        assert phi[2] > 0 and abs(np.linalg.norm(phi) - math.pi) < 1e-9


# ---------------------------------------------------------------------------------------------------
# Jacobians


def _fd_right_jacobian(phi, eps=1e-6):
    """Column i: Log(Exp(phi)^T Exp(phi + eps e_i)) / eps, central."""
    J = np.empty((3, 3))
    for i in range(3):
        e = np.zeros(3)
        e[i] = eps
        Rp = so3.exp(phi + e)
        Rm = so3.exp(phi - e)
        J[:, i] = so3.log(Rm.T @ Rp) / (2 * eps)
    return J


@pytest.mark.parametrize("angle", [1e-8, 1e-3, 0.5, THRESHOLD * (1 - 1e-6), THRESHOLD * (1 + 1e-6), 2.0, 3.0])
def test_right_jacobian_against_finite_differences(rng, angle):
    for phi in _unit(rng, 4) * angle:
        np.testing.assert_allclose(so3.right_jacobian(phi), _fd_right_jacobian(phi), atol=1e-8)


@pytest.mark.parametrize("angle", ANGLES[:-1])
def test_right_jacobian_times_inverse_is_identity(rng, angle):
    phi = _unit(rng, 6) * angle
    prod = np.einsum("nij,njk->nik", so3.right_jacobian(phi), so3.right_jacobian_inverse(phi))
    np.testing.assert_allclose(prod, np.broadcast_to(np.eye(3), prod.shape), atol=1e-13)
    # J_r(phi) phi = phi and J_r^-1(phi) phi = phi
    np.testing.assert_allclose(np.einsum("nij,nj->ni", so3.right_jacobian(phi), phi), phi, atol=1e-14)


@pytest.mark.parametrize("angle", [0.05, 0.5, 1.5, 2.5, 3.0])
def test_against_pinocchio(rng, angle):
    pin = pytest.importorskip("pinocchio")
    for phi in _unit(rng, 4) * angle:
        np.testing.assert_allclose(so3.right_jacobian(phi), pin.Jexp3(phi), atol=1e-14)
        np.testing.assert_allclose(so3.right_jacobian_inverse(phi), pin.Jlog3(pin.exp3(phi)), atol=1e-11)
        np.testing.assert_allclose(so3.log(pin.exp3(phi)), pin.log3(pin.exp3(phi)), atol=1e-12)


@pytest.mark.parametrize("angle", [0.0, 1e-6, 0.3, THRESHOLD * (1 - 1e-6), THRESHOLD * (1 + 1e-6), 2.0, 3.0])
def test_right_jacobian_dot_against_finite_differences(rng, angle):
    """(d/dt J_r(x)) xdot = d/de J_r(x + e xdot) xdot at e = 0."""
    eps = 1e-6
    for x, v in zip(_unit(rng, 4) * angle, rng.normal(size=(4, 3)), strict=True):
        fd = (so3.right_jacobian(x + eps * v) - so3.right_jacobian(x - eps * v)) @ v / (2 * eps)
        np.testing.assert_allclose(so3.right_jacobian_dot(x, v), fd, atol=2e-9)


# ---------------------------------------------------------------------------------------------------
# the coefficient functions on both sides of the series threshold, against 50-digit references

getcontext().prec = 50


def _dsin_cos(x: Decimal) -> tuple[Decimal, Decimal]:
    s, c, term, k = Decimal(0), Decimal(0), Decimal(1), 0
    while True:  # term = x^k / k!
        if k % 4 == 0:
            c += term
        elif k % 4 == 1:
            s += term
        elif k % 4 == 2:
            c -= term
        else:
            s -= term
        k += 1
        term = term * x / k
        if abs(term) < Decimal(10) ** -60:
            return s, c


def _reference(theta: float) -> list[float]:
    t = Decimal(theta)
    s, c = _dsin_cos(t)
    y = t * t
    half_s, half_c = _dsin_cos(t / 2)
    return [
        float(v)
        for v in (
            s / t,
            (1 - c) / y,
            (t - s) / (y * t),
            (t * s - 2 * (1 - c)) / (y * y),
            (t * (1 - c) - 3 * (t - s)) / (y * y * t),
            1 / y - half_c / (2 * t * half_s),
        )
    ]


@pytest.mark.parametrize(
    "theta",
    [1e-6, 1e-3, 0.2, 0.7, THRESHOLD * (1 - 1e-12), THRESHOLD, THRESHOLD * (1 + 1e-12), 1.3, 2.2, 3.1],
)
def test_coefficients_against_high_precision(theta):
    out = np.empty((1, 6))
    _kernels.coefficients(np.array([theta]), out)
    ref = _reference(theta)
    # the closed forms lose ~1e-14 to cancellation just above the threshold; the series none
    np.testing.assert_allclose(out[0], ref, rtol=5e-14, atol=0)


def test_coefficients_at_zero():
    out = np.empty((1, 6))
    _kernels.coefficients(np.array([0.0]), out)
    np.testing.assert_allclose(out[0], [1.0, 0.5, 1 / 6, -1 / 12, -1 / 60, 1 / 12], rtol=1e-16)


# ---------------------------------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize(
    ("func", "arg", "match"),
    [
        (so3.exp, np.zeros(4), r"phi must have shape \(3,\) or \(n, 3\), got \(4,\)"),
        (so3.exp, [np.nan, 0, 0], "phi contains NaN or inf"),
        (so3.log, np.eye(4), r"R must have shape \(3, 3\) or \(n, 3, 3\), got \(4, 4\)"),
        (so3.log, np.full((3, 3), np.inf), "R contains NaN or inf"),
        (so3.right_jacobian, np.zeros((2, 2)), "phi must have shape"),
        (so3.right_jacobian_inverse, [2 * math.pi, 0, 0], r"needs \|phi\| < 2 pi"),
        (so3.hat, np.zeros(2), r"v must have shape \(..., 3\)"),
        (so3.vee, np.zeros((2, 3)), r"m must have shape \(..., 3, 3\)"),
    ],
)
def test_bad_input(func, arg, match):
    with pytest.raises(InputError, match=match):
        func(arg)


def test_jr_dot_shape_mismatch():
    with pytest.raises(InputError, match="x and xdot must have the same shape"):
        so3.right_jacobian_dot(np.zeros(3), np.zeros((2, 3)))


@pytest.mark.parametrize(
    "theta",
    [1e-6, 1e-3, 0.2, 0.7, THRESHOLD * (1 - 1e-12), THRESHOLD, THRESHOLD * (1 + 1e-12), 1.3, 2.2, 3.1,
     math.pi - 1e-6, math.pi - 1e-9],
)  # fmt: skip
def test_segments_take_the_trigonometry_from_the_relative_quaternion(rng, theta):
    """``segments`` (the build's one pass over the waypoints): the projected rotations in the table and
    dx bit for bit as ``project_batch`` and ``relative_logs`` give them; the
    coefficients (b, da, db), which above the series threshold come from the relative quaternion instead
    of sin and cos calls, against 50-digit references at |dx|; J_r and its inverse against so3's."""
    axes = rng.normal(size=(4, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    R0 = Rotation.random(4, random_state=int(rng.integers(1 << 31)))
    R = np.concatenate([R0.as_matrix(), (R0 * Rotation.from_rotvec(theta * axes)).as_matrix()])
    R = R.reshape(2, 4, 3, 3).transpose(1, 0, 2, 3)  # four pairs (R_0, R_0 Exp(theta axis))
    for pair in R:
        pair = np.ascontiguousarray(pair)
        dx, dx_ref = np.empty((1, 3)), np.empty((1, 3))
        Jr, Jinv, cf = np.empty((1, 3, 3)), np.empty((1, 3, 3)), np.empty((1, 3))
        table, projected = np.empty((2, _kernels.TABLE_WIDTH)), np.empty((2, 3, 3))
        _kernels.segments(pair, table, dx, Jr, Jinv, cf, 0, pair.shape[0], True)
        _kernels.project_batch(pair, projected)
        np.testing.assert_array_equal(table[:, 2:11].reshape(2, 3, 3), projected)
        _kernels.relative_logs(projected, dx_ref)
        np.testing.assert_array_equal(dx, dx_ref)
        angle = float(np.linalg.norm(dx))
        assert abs(angle - theta) < 1e-9 * max(1.0, theta)
        np.testing.assert_allclose(cf[0], _reference(angle)[2:5], rtol=5e-14, atol=0)
        np.testing.assert_allclose(Jr[0], so3.right_jacobian(dx[0]), rtol=0, atol=1e-15)
        np.testing.assert_allclose(Jinv[0], so3.right_jacobian_inverse(dx[0]), rtol=0, atol=2e-15)
