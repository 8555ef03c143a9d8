"""SO(3) helpers on stacks: hat/vee, Exp/Log, the right Jacobian, its inverse and its time derivative.

Every function takes a single item (``(3,)`` vector or ``(3, 3)`` matrix) or a stack (``(n, 3)`` /
``(n, 3, 3)``) and returns the same batching. The work is done by compiled loops
(:mod:`planner._kernels`, numba, cached on disk), so stacks of 1e6 cost no Python per item.

Notation (Sola, Deray, Atchuthan, "A micro Lie theory for state estimation in robotics", 2018), with
``theta = |phi|``:

- ``hat(v) = [v]x``, the skew matrix with ``[v]x w = v x w``; ``vee`` is its inverse.
- ``exp(phi) = I + sin(theta)/theta [phi]x + (1 - cos theta)/theta^2 [phi]x^2`` (Rodrigues).
- ``log(R)``: the rotation vector ``phi`` with ``exp(phi) = R`` and ``theta <= pi``. At a half turn
  (``theta`` within about ``2e-10`` rad of ``pi``) both ``phi`` and ``-phi`` are valid; the one returned
  is the one whose largest-magnitude component is positive (a deterministic axis), and its norm can then
  exceed ``pi`` by up to ``2e-10`` (it is still an exact logarithm of ``R``).
- ``right_jacobian(phi) = J_r(phi) = I - (1 - cos theta)/theta^2 [phi]x + (theta - sin theta)/theta^3
  [phi]x^2``: ``exp(phi + d) = exp(phi) exp(J_r(phi) d + O(d^2))``; equal to Pinocchio's ``Jexp3``. So a
  curve ``R(t) = R0 exp(x(t))`` has body angular velocity ``omega_body = J_r(x) xdot``.
- ``right_jacobian_inverse(phi) = J_r^-1(phi) = I + 1/2 [phi]x + (1/theta^2 - (1 + cos theta) /
  (2 theta sin theta)) [phi]x^2`` (Pinocchio's ``Jlog3(exp(phi))``); singular at ``theta = 2 pi``.
- ``right_jacobian_dot(x, xdot) = (d/dt J_r(x)) xdot``, the term that makes the body angular
  acceleration ``omega_body_dot = J_r(x) xddot + (d/dt J_r(x)) xdot``.

Range (the shared rule of :mod:`planner.checks`): rotation vectors up to ``|phi| <= MAX_ANGLE = 1e15``
rad (beyond it a double does not resolve the angle; ``|phi|^2`` would overflow at 1.3e154 and give
NaN) and rates ``xdot`` up to ``MAX_ANGULAR_RATE = 1e12`` rad/s are accepted, larger ones raise
InputError: every accepted input gives a finite result.

Small angles: the coefficient functions switch to Taylor series below ``theta = 1`` rad
(:data:`SERIES_THRESHOLD`): measured against 50-digit references, ~1e-16 relative below it and at
most ~1e-14 relative (the ``b'/theta`` term, from cancellation in its closed form) above it.
"""

from __future__ import annotations

import numpy as np

from planner import _kernels as _k
from planner.checks import (
    MAX_ANGLE,
    MAX_ANGULAR_RATE,
    ROTATION_TOLERANCE,
    as_float_array,
    check_angles,
    check_magnitudes,
)
from planner.errors import InputError

__all__ = [
    "MAX_ANGLE",
    "SERIES_THRESHOLD",
    "exp",
    "hat",
    "log",
    "right_jacobian",
    "right_jacobian_dot",
    "right_jacobian_inverse",
    "vee",
]

SERIES_THRESHOLD = _k.SERIES_THRESHOLD


def _vectors(v, name: str, limited: bool = True) -> tuple[np.ndarray, bool]:
    """``(n, 3)`` finite vectors (and whether one was given); with ``limited``, rotation vectors within
    :data:`planner.checks.MAX_ANGLE` (the shared range rule)."""
    a = as_float_array(v, name)
    if a.ndim not in (1, 2) or a.shape[-1] != 3:
        raise InputError(f"{name} must have shape (3,) or (n, 3), got {a.shape}", item=name)
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains NaN or inf", item=name)
    single = a.ndim == 1
    out = np.ascontiguousarray(a.reshape(-1, 3))
    if limited:
        check_angles(out, name)
    return out, single


def _matrices(m, name: str) -> tuple[np.ndarray, bool]:
    a = as_float_array(m, name)
    if a.ndim not in (2, 3) or a.shape[-2:] != (3, 3):
        raise InputError(f"{name} must have shape (3, 3) or (n, 3, 3), got {a.shape}", item=name)
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains NaN or inf", item=name)
    single = a.ndim == 2
    return np.ascontiguousarray(a.reshape(-1, 3, 3)), single


def hat(v) -> np.ndarray:
    """Skew matrix ``[v]x`` of ``v`` ``(3,)`` or ``(n, 3)``, so that ``hat(v) @ w = cross(v, w)``."""
    v = as_float_array(v, "v")
    if v.shape[-1:] != (3,):
        raise InputError(f"v must have shape (..., 3), got {v.shape}", item="v")
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def vee(m) -> np.ndarray:
    """Vector of the skew-symmetric part of ``m`` ``(3, 3)`` or ``(n, 3, 3)`` (inverse of :func:`hat`)."""
    m = as_float_array(m, "m")
    if m.shape[-2:] != (3, 3):
        raise InputError(f"m must have shape (..., 3, 3), got {m.shape}", item="m")
    return 0.5 * np.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], axis=-1
    )


def exp(phi) -> np.ndarray:
    """Rotation matrix ``Exp(phi)`` of rotation vectors ``phi`` [rad], ``(3,)`` -> ``(3, 3)`` or
    ``(n, 3)`` -> ``(n, 3, 3)``; ``|phi| <= MAX_ANGLE`` (InputError beyond)."""
    p, single = _vectors(phi, "phi")
    out = np.empty((p.shape[0], 3, 3))
    _k.exp_batch(p, out)
    return out[0] if single else out


def log(R) -> np.ndarray:
    """Rotation vector ``Log(R)`` [rad] of rotation matrices, ``(3, 3)`` -> ``(3,)`` or ``(n, 3, 3)`` ->
    ``(n, 3)``; ``|phi| <= pi`` with the deterministic half-turn axis described in the module docstring.

    Raises:
        InputError: a matrix off orthonormal by more than :data:`planner.checks.ROTATION_TOLERANCE`
            (``max |R^T R - I|``) or with det < 0, naming it; within the tolerance, the Log of the nearest
            unit quaternion.
    """
    m, single = _matrices(R, "R")
    err = np.empty(m.shape[0])
    det = np.empty(m.shape[0])
    _k.rotation_check(m, err, det)
    bad = np.flatnonzero((err > ROTATION_TOLERANCE) | (det < 0.0))
    if bad.size:
        i = int(bad[0])
        which = "R" if single else f"R[{i}]"
        raise InputError(
            f"{which} is not a rotation matrix: max |R^T R - I| = {err[i]:.3g}, det = {det[i]:.6g} "
            f"(tolerance {ROTATION_TOLERANCE:g})",
            item=which,
        )
    out = np.empty((m.shape[0], 3))
    _k.log_batch(m, out)
    return out[0] if single else out


def right_jacobian(phi) -> np.ndarray:
    """Right Jacobian ``J_r(phi)`` of Exp, ``(3,)`` -> ``(3, 3)`` or ``(n, 3)`` -> ``(n, 3, 3)``;
    ``|phi| <= MAX_ANGLE`` (InputError beyond)."""
    p, single = _vectors(phi, "phi")
    out = np.empty((p.shape[0], 3, 3))
    _k.jr_batch(p, out)
    return out[0] if single else out


def right_jacobian_inverse(phi) -> np.ndarray:
    """Inverse right Jacobian ``J_r^-1(phi)``, ``(3,)`` -> ``(3, 3)`` or ``(n, 3)`` -> ``(n, 3, 3)``.

    Defined for ``|phi| < 2 pi``; raises InputError beyond (where it is singular or meaningless).
    """
    p, single = _vectors(phi, "phi")
    if p.size and np.max(np.einsum("ij,ij->i", p, p)) >= (2.0 * np.pi) ** 2:
        raise InputError("right_jacobian_inverse needs |phi| < 2 pi", item="phi")
    out = np.empty((p.shape[0], 3, 3))
    _k.jr_inv_batch(p, out)
    return out[0] if single else out


def right_jacobian_dot(x, xdot) -> np.ndarray:
    """``(d/dt J_r(x)) xdot`` for a curve ``x(t)`` with rate ``xdot`` (same shapes, ``(3,)`` or ``(n, 3)``).

    With ``a = (1 - cos theta)/theta^2``, ``b = (theta - sin theta)/theta^3`` and ``thetadot = x . xdot /
    theta``: ``-a'(theta) thetadot (x x xdot) + b'(theta) thetadot x x (x x xdot) + b xdot x (x x xdot)``.
    """
    p, single = _vectors(x, "x")
    v, single_v = _vectors(xdot, "xdot", limited=False)
    check_magnitudes(v, "xdot", MAX_ANGULAR_RATE, "rad/s")
    if p.shape != v.shape or single != single_v:
        raise InputError(
            f"x and xdot must have the same shape, got {np.shape(x)} and {np.shape(xdot)}", item="xdot"
        )
    out = np.empty((p.shape[0], 3))
    _k.jr_dot_batch(p, v, out)
    return out[0] if single else out
