"""Compiled (numba) kernels behind :mod:`planner.trajectories.so3`,
:mod:`planner.trajectories.orientation` and :mod:`planner.trajectories.position`.

Private: the public, validated API is in those modules. Every kernel is compiled with ``cache=True``
(the compiled code is written next to this file, or where :mod:`planner._numba_cache` finds room when
this folder is read-only, so only the very first call on a machine compiles), for one signature:
C-contiguous float64 arrays (the callers enforce it), writing into caller-allocated outputs; the
per-sample loops allocate nothing.

Coefficient functions of the rotation angle ``theta`` (all even, evaluated from ``y = theta^2``):

| name | closed form | at 0 |
| --- | --- | --- |
| ``A`` | ``sin(theta) / theta`` | 1 |
| ``a`` | ``(1 - cos theta) / theta^2`` | 1/2 |
| ``b`` | ``(theta - sin theta) / theta^3`` | 1/6 |
| ``da`` | ``a'(theta) / theta = (theta sin theta - 2 (1 - cos theta)) / theta^4`` | -1/12 |
| ``db`` | ``b'(theta) / theta = (theta (1 - cos theta) - 3 (theta - sin theta)) / theta^5`` | -1/60 |
| ``c`` | ``1/theta^2 - (1 + cos theta) / (2 theta sin theta)`` (in ``J_r^-1``) | 1/12 |

Below ``theta = 1`` (``SERIES_THRESHOLD``) all are evaluated from their Taylor series in ``y`` (Horner,
enough terms that the truncation is below 1e-17 relative at the threshold), above it from the closed
forms, whose cancellation error there is below ~1e-14 relative. ``da`` and ``db`` are the derivatives
divided by ``theta`` so that ``d/dt a(theta) = da * (x . xdot)`` needs no division by ``theta``.
"""

from __future__ import annotations

import math
import os
from fractions import Fraction

import numba as nb
import numpy as np

from planner import _numba_cache

_numba_cache.configure(os.path.dirname(os.path.abspath(__file__)))  # planner/, where __pycache__ goes

SERIES_THRESHOLD = 1.0  # theta below which the series are used [rad]
PI_AXIS_TOLERANCE = 1e-10  # |cos(theta/2)| below which Log picks the canonical axis sign (see log)


# ----------------------------------------------------------------------------------------------------
# Series coefficients (exact rationals, computed once at import, then constants for numba)


def _factorial(k: int) -> Fraction:
    return Fraction(math.factorial(k))


def _bernoulli_abs(m: int) -> list[Fraction]:
    """|B_0| .. |B_m| (Akiyama-Tanigawa)."""
    out = []
    a = [Fraction(0)] * (m + 1)
    for i in range(m + 1):
        a[i] = Fraction(1, i + 1)
        for j in range(i, 0, -1):
            a[j - 1] = j * (a[j - 1] - a[j])
        out.append(abs(a[0]))
    return out


_K = 12  # terms in y = theta^2
_SER_A = tuple(float(Fraction((-1) ** k) / _factorial(2 * k + 1)) for k in range(_K))
_SER_a = tuple(float(Fraction((-1) ** k) / _factorial(2 * k + 2)) for k in range(_K))
_SER_b = tuple(float(Fraction((-1) ** k) / _factorial(2 * k + 3)) for k in range(_K))
_SER_da = tuple(float(Fraction((-1) ** (k + 1) * (2 * k + 2)) / _factorial(2 * k + 4)) for k in range(_K))
_SER_db = tuple(float(Fraction((-1) ** (k + 1) * (2 * k + 2)) / _factorial(2 * k + 5)) for k in range(_K))
_BERN = _bernoulli_abs(2 * _K + 2)
# c(theta) = sum_{k>=1} |B_2k| theta^(2k-2) / (2k)!  (radius of convergence 2 pi: more terms needed)
_SER_c = tuple(float(_BERN[2 * k] / _factorial(2 * k)) for k in range(1, _K + 1))

(A0, A1, A2, A3, A4, A5, A6, A7, A8, A9, A10, A11) = _SER_A
(a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11) = _SER_a
(b0, b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11) = _SER_b
(da0, da1, da2, da3, da4, da5, da6, da7, da8, da9, da10, da11) = _SER_da
(db0, db1, db2, db3, db4, db5, db6, db7, db8, db9, db10, db11) = _SER_db
(c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11) = _SER_c

_Y_SERIES = SERIES_THRESHOLD**2

_jit = nb.njit(cache=True, nogil=True, error_model="numpy")
_jit_inline = nb.njit(cache=True, nogil=True, error_model="numpy", inline="always")
# small helpers compiled once and called (LLVM inlines such small callees into the kernels at link time,
# while numba types them once instead of once per caller: less compile time for the same code)
_jit_helper = nb.njit(cache=True, nogil=True, error_model="numpy")


# ----------------------------------------------------------------------------------------------------
# Scalar coefficient functions


@_jit_inline
def _h9(y, k0, k1, k2, k3, k4, k5, k6, k7, k8):
    return k0 + y * (k1 + y * (k2 + y * (k3 + y * (k4 + y * (k5 + y * (k6 + y * (k7 + y * k8)))))))


@_jit_inline
def coef_exp(y):
    """(A, a) from y = theta^2."""
    if y < _Y_SERIES:
        return (
            _h9(y, A0, A1, A2, A3, A4, A5, A6, A7, A8),
            _h9(y, a0, a1, a2, a3, a4, a5, a6, a7, a8),
        )
    th = math.sqrt(y)
    return math.sin(th) / th, (1.0 - math.cos(th)) / y


@_jit_inline
def coef_all(y):
    """(A, a, b, da, db) from y = theta^2 (see the module docstring); the closed forms with one
    division (1/y, and 1/theta = theta / y)."""
    if y < _Y_SERIES:
        return (
            _h9(y, A0, A1, A2, A3, A4, A5, A6, A7, A8),
            _h9(y, a0, a1, a2, a3, a4, a5, a6, a7, a8),
            _h9(y, b0, b1, b2, b3, b4, b5, b6, b7, b8),
            _h9(y, da0, da1, da2, da3, da4, da5, da6, da7, da8),
            _h9(y, db0, db1, db2, db3, db4, db5, db6, db7, db8),
        )
    th = math.sqrt(y)
    s = math.sin(th)
    omc = 1.0 - math.cos(th)
    tms = th - s
    iy = 1.0 / y
    ith = th * iy
    return (
        s * ith,
        omc * iy,
        tms * iy * ith,
        (th * s - 2.0 * omc) * (iy * iy),
        (th * omc - 3.0 * tms) * (iy * iy * ith),
    )


@_jit_inline
def coef_c(y):
    """c(theta) of J_r^-1 from y = theta^2 (valid for theta < 2 pi)."""
    if y < _Y_SERIES:
        return c0 + y * (
            c1
            + y * (c2 + y * (c3 + y * (c4 + y * (c5 + y * (c6 + y * (c7 + y * (c8 + y * (c9 + y * c10))))))))
        )
    th = math.sqrt(y)
    half = 0.5 * th
    return 1.0 / y - math.cos(half) / (2.0 * th * math.sin(half))


@_jit
def coefficients(theta, out):
    """Fill out (m, 6) with (A, a, b, da, db, c) at the angles theta (m,) [rad] (for tests)."""
    for i in range(theta.shape[0]):
        y = theta[i] * theta[i]
        A, a, b, da, db = coef_all(y)
        out[i, 0] = A
        out[i, 1] = a
        out[i, 2] = b
        out[i, 3] = da
        out[i, 4] = db
        out[i, 5] = coef_c(y)


# ----------------------------------------------------------------------------------------------------
# Exp, Log, Jacobians on stacks


@_jit_inline
def _exp_into(x0, x1, x2, out):
    """out (3, 3) = Exp(x) = I + A [x]x + a [x]x^2."""
    y = x0 * x0 + x1 * x1 + x2 * x2
    A, a = coef_exp(y)
    out[0, 0] = 1.0 - a * (x1 * x1 + x2 * x2)
    out[1, 1] = 1.0 - a * (x0 * x0 + x2 * x2)
    out[2, 2] = 1.0 - a * (x0 * x0 + x1 * x1)
    p01 = a * x0 * x1
    p02 = a * x0 * x2
    p12 = a * x1 * x2
    out[0, 1] = p01 - A * x2
    out[1, 0] = p01 + A * x2
    out[0, 2] = p02 + A * x1
    out[2, 0] = p02 - A * x1
    out[1, 2] = p12 - A * x0
    out[2, 1] = p12 + A * x0


@_jit
def exp_batch(phi, out):
    """out (n, 3, 3) = Exp(phi (n, 3))."""
    for i in range(phi.shape[0]):
        _exp_into(phi[i, 0], phi[i, 1], phi[i, 2], out[i])


@_jit_inline
def _quat_from_matrix(R, i):
    """Unit quaternion (x, y, z, w) of the rotation matrix R[i] (R: (n, 3, 3)), as _quat_of."""
    return _quat_of(
        R[i, 0, 0], R[i, 0, 1], R[i, 0, 2],
        R[i, 1, 0], R[i, 1, 1], R[i, 1, 2],
        R[i, 2, 0], R[i, 2, 1], R[i, 2, 2],
    )  # fmt: skip


@_jit_inline
def _quat_of(r00, r01, r02, r10, r11, r12, r20, r21, r22):
    """Unit quaternion (x, y, z, w) of a rotation matrix given by its entries (Shepperd's method),
    w >= 0 (scalars, not a view: one compiled type less per caller).

    Within PI_AXIS_TOLERANCE of a half turn (|w| tiny) the sign is chosen so that the vector part's
    largest-magnitude component is positive (a deterministic axis at 180 degrees).
    """
    tr = r00 + r11 + r22
    if tr >= r00 and tr >= r11 and tr >= r22:
        w = 0.5 * math.sqrt(max(1.0 + tr, 0.0))
        f = 0.25 / w
        x = (r21 - r12) * f
        y = (r02 - r20) * f
        z = (r10 - r01) * f
    elif r00 >= r11 and r00 >= r22:
        x = 0.5 * math.sqrt(max(1.0 + r00 - r11 - r22, 0.0))
        f = 0.25 / x
        w = (r21 - r12) * f
        y = (r01 + r10) * f
        z = (r02 + r20) * f
    elif r11 >= r22:
        y = 0.5 * math.sqrt(max(1.0 - r00 + r11 - r22, 0.0))
        f = 0.25 / y
        w = (r02 - r20) * f
        x = (r01 + r10) * f
        z = (r12 + r21) * f
    else:
        z = 0.5 * math.sqrt(max(1.0 - r00 - r11 + r22, 0.0))
        f = 0.25 / z
        w = (r10 - r01) * f
        x = (r02 + r20) * f
        y = (r12 + r21) * f
    nrm = math.sqrt(x * x + y * y + z * z + w * w)
    x /= nrm
    y /= nrm
    z /= nrm
    w /= nrm
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    if w < PI_AXIS_TOLERANCE:
        ax, ay, az = abs(x), abs(y), abs(z)
        if ax >= ay and ax >= az:
            big = x
        elif ay >= az:
            big = y
        else:
            big = z
        if big < 0.0:
            x, y, z, w = -x, -y, -z, -w
    return x, y, z, w


@_jit_inline
def _log_quat(x, y, z, w):
    """Rotation vector of the unit quaternion (x, y, z, w), norm 2 atan2(|v|, w)."""
    s, _, _ = _log_factor(x * x + y * y + z * z, w)
    return s * x, s * y, s * z


@_jit_inline
def _log_factor(n2, w):
    """(s, |v|, atan2(|v|, w)) for a unit quaternion with |v|^2 = n2: its rotation vector is s v
    (below |v| = 1e-6 by the series, where the angle returned is 0, unused)."""
    n = math.sqrt(n2)
    if n < 1e-6:
        u2 = n2 / (w * w)
        return (2.0 / w) * (1.0 - u2 / 3.0 + u2 * u2 / 5.0), n, 0.0
    half = math.atan2(n, w)
    return 2.0 * half / n, n, half


@_jit
def log_batch(R, out):
    """out (n, 3) = Log(R (n, 3, 3)), |phi| <= pi (up to pi + 2e-10 at a half turn, see _quat_from_matrix)."""
    for i in range(R.shape[0]):
        x, y, z, w = _quat_from_matrix(R, i)
        out[i, 0], out[i, 1], out[i, 2] = _log_quat(x, y, z, w)


@_jit
def quat_batch(R, out):
    """out (n, 4) = quaternion (x, y, z, w) of R (n, 3, 3), as in _quat_from_matrix."""
    for i in range(R.shape[0]):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = _quat_from_matrix(R, i)


@_jit_inline
def _quat_to_matrix(x, y, z, w, out, i):
    """out[i] (out: (n, 3, 3)) = the rotation matrix of the unit quaternion (x, y, z, w)."""
    m = _quat_entries(x, y, z, w)
    for p in range(3):
        for q in range(3):
            out[i, p, q] = m[3 * p + q]


@_jit_inline
def _quat_entries(x, y, z, w):
    """The rotation matrix of the unit quaternion (x, y, z, w) as a row-major 9-tuple."""
    return (
        1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w),
        2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w),
        2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y),
    )  # fmt: skip


@_jit
def rotation_check(R, err, det):
    """err[i] = max |R^T R - I| and det[i] = det R, for R (n, 3, 3)."""
    for i in range(R.shape[0]):
        m = 0.0
        for p in range(3):
            for q in range(3):
                s = R[i, 0, p] * R[i, 0, q] + R[i, 1, p] * R[i, 1, q] + R[i, 2, p] * R[i, 2, q]
                if p == q:
                    s -= 1.0
                m = max(m, abs(s))
        err[i] = m
        det[i] = (
            R[i, 0, 0] * (R[i, 1, 1] * R[i, 2, 2] - R[i, 1, 2] * R[i, 2, 1])
            - R[i, 0, 1] * (R[i, 1, 0] * R[i, 2, 2] - R[i, 1, 2] * R[i, 2, 0])
            + R[i, 0, 2] * (R[i, 1, 0] * R[i, 2, 1] - R[i, 1, 1] * R[i, 2, 0])
        )


@_jit
def project_batch(R, out):
    """out (n, 3, 3): the rotation of R's unit quaternion (re-orthonormalizes near-rotations)."""
    for i in range(R.shape[0]):
        x, y, z, w = _quat_from_matrix(R, i)
        _quat_to_matrix(x, y, z, w, out, i)


@_jit_inline
def _jr_into(x0, x1, x2, sign, out):
    """out = I - sign a [x]x + b [x]x^2 (sign=+1: J_r; sign=-1: J_l)."""
    y = x0 * x0 + x1 * x1 + x2 * x2
    _, a, b, _, _ = coef_all(y)
    a = sign * a
    out[0, 0] = 1.0 - b * (x1 * x1 + x2 * x2)
    out[1, 1] = 1.0 - b * (x0 * x0 + x2 * x2)
    out[2, 2] = 1.0 - b * (x0 * x0 + x1 * x1)
    p01 = b * x0 * x1
    p02 = b * x0 * x2
    p12 = b * x1 * x2
    out[0, 1] = p01 + a * x2
    out[1, 0] = p01 - a * x2
    out[0, 2] = p02 - a * x1
    out[2, 0] = p02 + a * x1
    out[1, 2] = p12 + a * x0
    out[2, 1] = p12 - a * x0


@_jit_inline
def _jr_inv_into(x0, x1, x2, out):
    """out = J_r^-1(x) = I + 1/2 [x]x + c [x]x^2."""
    y = x0 * x0 + x1 * x1 + x2 * x2
    c = coef_c(y)
    out[0, 0] = 1.0 - c * (x1 * x1 + x2 * x2)
    out[1, 1] = 1.0 - c * (x0 * x0 + x2 * x2)
    out[2, 2] = 1.0 - c * (x0 * x0 + x1 * x1)
    p01 = c * x0 * x1
    p02 = c * x0 * x2
    p12 = c * x1 * x2
    out[0, 1] = p01 - 0.5 * x2
    out[1, 0] = p01 + 0.5 * x2
    out[0, 2] = p02 + 0.5 * x1
    out[2, 0] = p02 - 0.5 * x1
    out[1, 2] = p12 - 0.5 * x0
    out[2, 1] = p12 + 0.5 * x0


@_jit
def jr_batch(phi, out):
    for i in range(phi.shape[0]):
        _jr_into(phi[i, 0], phi[i, 1], phi[i, 2], 1.0, out[i])


@_jit
def jr_inv_batch(phi, out):
    for i in range(phi.shape[0]):
        _jr_inv_into(phi[i, 0], phi[i, 1], phi[i, 2], out[i])


@_jit_inline
def _jr_dot_v(x0, x1, x2, v0, v1, v2, b, da, db):
    """(d/dt J_r(x)) v for xdot = v: -da s (x x v) + db s x x (x x v) + b v x (x x v), s = x . v."""
    s = x0 * v0 + x1 * v1 + x2 * v2
    c0 = x1 * v2 - x2 * v1  # x x v
    c1 = x2 * v0 - x0 * v2
    c2 = x0 * v1 - x1 * v0
    d0 = x1 * c2 - x2 * c1  # x x (x x v)
    d1 = x2 * c0 - x0 * c2
    d2 = x0 * c1 - x1 * c0
    e0 = v1 * c2 - v2 * c1  # v x (x x v)
    e1 = v2 * c0 - v0 * c2
    e2 = v0 * c1 - v1 * c0
    k1 = -da * s
    k2 = db * s
    return k1 * c0 + k2 * d0 + b * e0, k1 * c1 + k2 * d1 + b * e1, k1 * c2 + k2 * d2 + b * e2


@_jit
def jr_dot_batch(x, v, out):
    """out (n, 3) = (d/dt J_r(x)) xdot with xdot = v, for x, v (n, 3)."""
    for i in range(x.shape[0]):
        y = x[i, 0] ** 2 + x[i, 1] ** 2 + x[i, 2] ** 2
        _, _, b, da, db = coef_all(y)
        out[i, 0], out[i, 1], out[i, 2] = _jr_dot_v(
            x[i, 0], x[i, 1], x[i, 2], v[i, 0], v[i, 1], v[i, 2], b, da, db
        )


@_jit
def relative_logs(R, out):
    """out (n-1, 3) = Log(R_j^T R_{j+1}) for R (n, 3, 3)."""
    M = np.empty((3, 3, 3))  # M[0] = R_j^T R_{j+1}, as a 3-D array: _quat_from_matrix's one type
    for j in range(R.shape[0] - 1):
        for p in range(3):
            for q in range(3):
                M[0, p, q] = (
                    R[j, 0, p] * R[j + 1, 0, q] + R[j, 1, p] * R[j + 1, 1, q] + R[j, 2, p] * R[j + 1, 2, q]
                )
        x, y, z, w = _quat_from_matrix(M, 0)
        out[j, 0], out[j, 1], out[j, 2] = _log_quat(x, y, z, w)


# ----------------------------------------------------------------------------------------------------
# Spline evaluation in each segment's local normalised time u = (t - t_j) / h_j in [0, 1]:
# x(u) = dx H01(u) + (h v0) H10(u) + (h v1) H11(u) (cubic Hermite basis), so that x(0) = 0 and
# x(1) = dx exactly whatever the sizes of h v0, h v1 and dx (no cancellation at the knots);
# R(t) = R_j Exp(x), rates from xdot = x'(u) / h, xddot = x''(u) / h^2.
#
# Segment table (n, TABLE_WIDTH), one row per knot j (the last row: t_N, h = 0, R_N, zeros):
#   [t_j, h_j, R_j (9, row-major), then the row's payload (dx_j, h v0_j, h v1_j for a rotation; p_j, v_j
#   for a position)]. One array holds all a sample needs, so a call passes few arguments (the
#   dispatcher's cost grows with their number).

TABLE_WIDTH = 20  # orientation rows: t, h, R (9), dx (3), h v0 (3), h v1 (3)
POSITION_WIDTH = 8  # position rows: t, h, p (3), v (3)
POSE_WIDTH = TABLE_WIDTH + 6  # a pose on shared knots: an orientation row, then p (3), v (3)


@_jit_inline
def _segment(tq, table, hint):
    """Index j with table[j, 0] <= tq < table[j+1, 0], clipped to [0, n-2]; tries hint and hint+1
    first (sorted queries), then bisects."""
    n1 = table.shape[0] - 1
    j = hint
    if j < n1 and table[j, 0] <= tq:
        if tq < table[j + 1, 0]:
            return j
        if j + 1 < n1 and tq < table[j + 2, 0]:
            return j + 1
    if tq < table[0, 0]:
        return 0
    if tq >= table[n1, 0]:
        return n1 - 1
    lo = 0
    hi = n1  # table[lo, 0] <= tq < table[hi, 0]
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if table[mid, 0] <= tq:
            lo = mid
        else:
            hi = mid
    return lo


@_jit_inline
def _segment_constants(table, j):
    """(t_j, t_{j+1}, h_j, 1 / h_j) of segment j: computed when a sample enters a new segment, not per
    sample (the two divisions per sample were 12% of an orientation sample's time, measured)."""
    h = table[j, 1]
    return table[j, 0], table[j + 1, 0], h, 1.0 / h


@_jit_inline
def _unit(t, tj, tn, ih):
    """The segment parameter u = (t - t_j) / h_j in [0, 1] as (t - t_j) (1 / h_j): exactly 0 at t_j and
    exactly 1 at t_{j+1} (which only the last segment's end reaches), within 1.5 ulp of the quotient
    in between."""
    if t == tn:
        return 1.0
    return (t - tj) * ih


@_jit_inline
def _hermite_basis(u):
    """Cubic Hermite basis at u in [0, 1] and its first and second derivatives in u:
    (H01, H10, H11), (H01', H10', H11'), (H01'', H10'', H11''), with H01 = u^2 (3 - 2u),
    H10 = u (1-u)^2, H11 = -u^2 (1-u); exact 0 / 1 values at both ends."""
    w = 1.0 - u
    return (
        u * u * (3.0 - 2.0 * u),
        u * w * w,
        -u * u * w,
        6.0 * u * w,
        w * (1.0 - 3.0 * u),
        u * (3.0 * u - 2.0),
        6.0 * (w - u),
        6.0 * u - 4.0,
        6.0 * u - 2.0,
    )


@_jit_inline
def _position_into(table, j, c, h, ih, B0, B1, B2, D0, D1, D2, S0, S1, S2, out, r, o):
    """Cubic Hermite position of segment j (columns c .. c+2: p, c+3 .. c+5: v of the table) into
    out[r, o], its velocity into out[r+1, o], its acceleration into out[r+2, o]:
    p = p_j (1 - H01) + p_{j+1} H01 + h (v_j H10 + v_{j+1} H11), both knots held exactly."""
    for p in range(3):
        pa = table[j, c + p]
        pb = table[j + 1, c + p]
        va = h * table[j, c + 3 + p]
        vb = h * table[j + 1, c + 3 + p]
        d = pb - pa
        out[r, o, p] = pa * (1.0 - B0) + pb * B0 + va * B1 + vb * B2
        out[r + 1, o, p] = (d * D0 + va * D1 + vb * D2) * ih
        out[r + 2, o, p] = (d * S0 + va * S1 + vb * S2) * (ih * ih)


_jit_eval = nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})


@_jit_eval
def eval_spline(tq, table, hold, lo, out_R, out_V, vofs, M, K):
    """Evaluate the orientation spline at the times tq, samples lo .. lo+m-1 of M (m = the length of tq,
    at most M - lo), into 2-D row blocks: the rotation of sample o in rows 3o .. 3o+2 of out_R, its
    K rates in rows vofs + r M + o of out_V: r = 0 omega, 1 omegadot (world), and with K >= 4
    2 omega_body, 3 omegadot_body; with a pose table (POSE_WIDTH columns) and K = 7 also 4 position,
    5 velocity, 6 acceleration (as eval_position).

    A batch passes its (m, 3, 3) and (K, m, 3) buffers reshaped ((3m, 3), (K m, 3): the same memory),
    vofs = 0 and M = m. One time (:func:`eval_one`) passes one (3 + K, 3) block as out_R and out_V
    with vofs = 3, M = 1: rows 0-2 the rotation, 3 .. 2 + K the rates (so that the sample's fields are
    rows of one fresh array). With hold,
    times outside [t_0, t_N] give the end rotation and zero rates (otherwise the caller has checked
    the range). One signature: C-contiguous float64 arrays, a bool and int64s.
    """
    last = table.shape[0] - 1
    t0 = table[0, 0]
    tN = table[last, 0]
    body = K >= 4
    pose = K >= 7 and table.shape[1] >= POSE_WIDTH
    j = 0  # the segment of the previous sample, and its constants
    tj, tn, h, ih = _segment_constants(table, 0)
    ih2 = ih * ih
    for i in range(min(tq.shape[0], M - lo)):
        t = tq[i]
        o = lo + i
        if hold and (t < t0 or t > tN):
            k = 0 if t < t0 else last
            for p in range(3):
                for q in range(3):
                    out_R[3 * o + p, q] = table[k, 2 + 3 * p + q]
            for r in range(K):
                for p in range(3):
                    out_V[vofs + r * M + o, p] = 0.0
            if pose:
                for p in range(3):
                    out_V[vofs + 4 * M + o, p] = table[k, TABLE_WIDTH + p]
            continue
        k = _segment(t, table, j)
        # a new segment (rare for sorted times): its constants, one division. No first-sample flag:
        # eval_one's one iteration would fold it away, and LLVM then fused one product otherwise than
        # here (1 ulp off the batch, which test_one_time_equals_the_batch_bit_for_bit caught)
        if k != j:
            j = k
            tj, tn, h, ih = _segment_constants(table, j)
            ih2 = ih * ih
        u = _unit(t, tj, tn, ih)
        B0, B1, B2, D0, D1, D2, S0, S1, S2 = _hermite_basis(u)
        x0 = table[j, 11] * B0 + table[j, 14] * B1 + table[j, 17] * B2
        x1 = table[j, 12] * B0 + table[j, 15] * B1 + table[j, 18] * B2
        x2 = table[j, 13] * B0 + table[j, 16] * B1 + table[j, 19] * B2
        v0 = (table[j, 11] * D0 + table[j, 14] * D1 + table[j, 17] * D2) * ih
        v1 = (table[j, 12] * D0 + table[j, 15] * D1 + table[j, 18] * D2) * ih
        v2 = (table[j, 13] * D0 + table[j, 16] * D1 + table[j, 19] * D2) * ih
        g0 = (table[j, 11] * S0 + table[j, 14] * S1 + table[j, 17] * S2) * ih2
        g1 = (table[j, 12] * S0 + table[j, 15] * S1 + table[j, 18] * S2) * ih2
        g2 = (table[j, 13] * S0 + table[j, 16] * S1 + table[j, 19] * S2) * ih2
        y = x0 * x0 + x1 * x1 + x2 * x2
        A, a, b, da, db = coef_all(y)
        # Exp(x)
        e00 = 1.0 - a * (x1 * x1 + x2 * x2)
        e11 = 1.0 - a * (x0 * x0 + x2 * x2)
        e22 = 1.0 - a * (x0 * x0 + x1 * x1)
        p01 = a * x0 * x1
        p02 = a * x0 * x2
        p12 = a * x1 * x2
        e01 = p01 - A * x2
        e10 = p01 + A * x2
        e02 = p02 + A * x1
        e20 = p02 - A * x1
        e12 = p12 - A * x0
        e21 = p12 + A * x0
        # body rate J_r(x) v = v - a x x v + b x x (x x v)
        s0 = x1 * v2 - x2 * v1
        s1 = x2 * v0 - x0 * v2
        s2 = x0 * v1 - x1 * v0
        wb0 = v0 - a * s0 + b * (x1 * s2 - x2 * s1)
        wb1 = v1 - a * s1 + b * (x2 * s0 - x0 * s2)
        wb2 = v2 - a * s2 + b * (x0 * s1 - x1 * s0)
        # body acceleration J_r(x) g + (d/dt J_r) v
        u0 = x1 * g2 - x2 * g1
        u1 = x2 * g0 - x0 * g2
        u2 = x0 * g1 - x1 * g0
        q0, q1, q2 = _jr_dot_v(x0, x1, x2, v0, v1, v2, b, da, db)
        ab0 = g0 - a * u0 + b * (x1 * u2 - x2 * u1) + q0
        ab1 = g1 - a * u1 + b * (x2 * u0 - x0 * u2) + q1
        ab2 = g2 - a * u2 + b * (x0 * u1 - x1 * u0) + q2
        # R = R_j Exp(x), world rates R w_body
        r0, r1, r2 = table[j, 2], table[j, 3], table[j, 4]
        R00 = r0 * e00 + r1 * e10 + r2 * e20
        R01 = r0 * e01 + r1 * e11 + r2 * e21
        R02 = r0 * e02 + r1 * e12 + r2 * e22
        r0, r1, r2 = table[j, 5], table[j, 6], table[j, 7]
        R10 = r0 * e00 + r1 * e10 + r2 * e20
        R11 = r0 * e01 + r1 * e11 + r2 * e21
        R12 = r0 * e02 + r1 * e12 + r2 * e22
        r0, r1, r2 = table[j, 8], table[j, 9], table[j, 10]
        R20 = r0 * e00 + r1 * e10 + r2 * e20
        R21 = r0 * e01 + r1 * e11 + r2 * e21
        R22 = r0 * e02 + r1 * e12 + r2 * e22
        out_R[3 * o, 0], out_R[3 * o, 1], out_R[3 * o, 2] = R00, R01, R02
        out_R[3 * o + 1, 0], out_R[3 * o + 1, 1], out_R[3 * o + 1, 2] = R10, R11, R12
        out_R[3 * o + 2, 0], out_R[3 * o + 2, 1], out_R[3 * o + 2, 2] = R20, R21, R22
        r = vofs + o
        out_V[r, 0] = R00 * wb0 + R01 * wb1 + R02 * wb2
        out_V[r, 1] = R10 * wb0 + R11 * wb1 + R12 * wb2
        out_V[r, 2] = R20 * wb0 + R21 * wb1 + R22 * wb2
        r += M
        out_V[r, 0] = R00 * ab0 + R01 * ab1 + R02 * ab2
        out_V[r, 1] = R10 * ab0 + R11 * ab1 + R12 * ab2
        out_V[r, 2] = R20 * ab0 + R21 * ab1 + R22 * ab2
        if body:
            r += M
            out_V[r, 0], out_V[r, 1], out_V[r, 2] = wb0, wb1, wb2
            r += M
            out_V[r, 0], out_V[r, 1], out_V[r, 2] = ab0, ab1, ab2
        if pose:
            for p in range(3):
                pa = table[j, TABLE_WIDTH + p]
                pb = table[j + 1, TABLE_WIDTH + p]
                va = h * table[j, TABLE_WIDTH + 3 + p]
                vb = h * table[j + 1, TABLE_WIDTH + 3 + p]
                d = pb - pa
                out_V[vofs + 4 * M + o, p] = pa * (1.0 - B0) + pb * B0 + va * B1 + vb * B2
                out_V[vofs + 5 * M + o, p] = (d * D0 + va * D1 + vb * D2) * ih
                out_V[vofs + 6 * M + o, p] = (d * S0 + va * S1 + vb * S2) * ih2


@nb.njit(cache=True, error_model="numpy", fastmath={"contract"})
def eval_one(t, table, hold, block):
    """:func:`eval_spline` at the one time ``t`` into one ``(3 + K, 3)`` block: rows 0-2 the rotation,
    3 .. 2 + K the K rates (K = the block's rows - 3; 4, or 7 with a pose table). The scalar
    ``sample(t)`` path: two arrays and two scalars to unbox instead of four arrays and five scalars
    (0.41 us a call against 0.81 us with the row slice, measured on 2026-12-21), and the GIL kept (the
    call is too short for another thread to gain from it, and taking it back costs ~0.1 us)."""
    tq = np.empty(1)
    tq[0] = t
    eval_spline(tq, table, hold, 0, block, block, 3, 1, block.shape[0] - 3)


def entry_point(dispatcher, signature):
    """The compiled entry point of ``dispatcher`` for ``signature`` (compiled, or loaded from the cache,
    now): a call without numba's type dispatch (about 0.2 us less per call). Only for arguments of
    exactly that signature, which the callers build themselves. Under ``NUMBA_DISABLE_JIT`` (no
    compiled code), the function itself."""
    if not hasattr(dispatcher, "compile"):
        return dispatcher
    return dispatcher.compile(signature)  # numba returns the overload's entry point


def lazy_entry(dispatcher, signature, label, seconds, install):
    """A stand-in for ``dispatcher``'s compiled entry point that is compiled (or loaded from the cache)
    only at its first call: that call announces a cold kernel (:func:`planner._numba_cache.announce`,
    ``label``, ``seconds`` of compile), takes :func:`entry_point`, hands it to ``install`` (which
    rebinds the caller's module-level name, so that later calls pay nothing for this) and runs it."""

    def first(*args):
        _numba_cache.announce(label, (dispatcher,), seconds)
        entry = entry_point(dispatcher, signature)
        install(entry)
        return entry(*args)

    return first


_F1 = nb.types.Array(nb.float64, 1, "C")
_F2 = nb.types.Array(nb.float64, 2, "C")
_F3 = nb.types.Array(nb.float64, 3, "C")
EVAL_SPLINE_SIGNATURE = (_F1, _F2, nb.boolean, nb.int64, _F2, _F2, nb.int64, nb.int64, nb.int64)
EVAL_ONE_SIGNATURE = (nb.float64, _F2, nb.boolean, _F2)  # eval_one and eval_position_one
EVAL_POSITION_SIGNATURE = (_F1, _F2, nb.boolean, nb.int64, _F3)


@nb.njit(cache=True, nogil=True, error_model="numpy", fastmath={"contract"})
def eval_position(tq, table, hold, lo, out):
    """Evaluate the cubic Hermite position spline at tq (m,) into rows lo .. lo+m-1 of out (3, M, 3):
    position [m], velocity [m/s], acceleration [m/s^2]. table (n, POSITION_WIDTH) rows: t_j, h_j,
    p_j (3), v_j (3).

    p(u) = p_j (1 - H01) + p_{j+1} H01 + h (v_j H10 + v_{j+1} H11): both knots held exactly. With hold,
    times outside [t_0, t_N] give the end position and zero rates.
    """
    last = table.shape[0] - 1
    t0 = table[0, 0]
    tN = table[last, 0]
    j = 0  # the segment of the previous sample, and its constants
    tj, tn, h, ih = _segment_constants(table, 0)
    for i in range(tq.shape[0]):
        t = tq[i]
        o = lo + i
        if hold and (t < t0 or t > tN):
            k = 0 if t < t0 else last
            for p in range(3):
                out[0, o, p] = table[k, 2 + p]
                out[1, o, p] = 0.0
                out[2, o, p] = 0.0
            continue
        k = _segment(t, table, j)
        if k != j:  # a new segment: its constants (see eval_spline)
            j = k
            tj, tn, h, ih = _segment_constants(table, j)
        B0, B1, B2, D0, D1, D2, S0, S1, S2 = _hermite_basis(_unit(t, tj, tn, ih))
        _position_into(table, j, 2, h, ih, B0, B1, B2, D0, D1, D2, S0, S1, S2, out, 0, o)


@nb.njit(cache=True, error_model="numpy", fastmath={"contract"})
def eval_position_one(t, table, hold, block):
    """:func:`eval_position` at the one time ``t`` into one ``(3, 3)`` block: rows position,
    velocity, acceleration. The scalar ``PositionSpline.sample(t)`` path (see :func:`eval_one`): no
    time array to make and two arrays to unbox, the GIL kept."""
    tq = np.empty(1)
    tq[0] = t
    eval_position(tq, table, hold, 0, block.reshape((3, 1, 3)))


# ----------------------------------------------------------------------------------------------------
# Exact spline: Newton on the block-tridiagonal continuity system


@_jit_helper
def _dq_dv(x0, x1, x2, v0, v1, v2, b, da, db):
    """d/dv of q(x, v) = (d/dt J_r(x)) v with xdot = v (x fixed; b, da, db at |x|), as a row-major
    9-tuple.

    q = -da s (x x v) + db s x x (x x v) + b v x (x x v), s = x . v, so with c = x x v,
    d = x x c = s x - y v: dq/dv = u x^T + 2 b x v^T - s (db y + b) I - da s [x]x,
    u = -da c + db d - b v + db s x.
    """
    y = x0 * x0 + x1 * x1 + x2 * x2
    s = x0 * v0 + x1 * v1 + x2 * v2
    c0 = x1 * v2 - x2 * v1
    c1 = x2 * v0 - x0 * v2
    c2 = x0 * v1 - x1 * v0
    d0 = x1 * c2 - x2 * c1
    d1 = x2 * c0 - x0 * c2
    d2 = x0 * c1 - x1 * c0
    u0 = -da * c0 + db * d0 - b * v0 + db * s * x0
    u1 = -da * c1 + db * d1 - b * v1 + db * s * x1
    u2 = -da * c2 + db * d2 - b * v2 + db * s * x2
    b2 = 2.0 * b
    dg = -s * (db * y + b)
    k = -da * s
    return (
        u0 * x0 + b2 * x0 * v0 + dg,
        u0 * x1 + b2 * x0 * v1 - k * x2,
        u0 * x2 + b2 * x0 * v2 + k * x1,
        u1 * x0 + b2 * x1 * v0 + k * x2,
        u1 * x1 + b2 * x1 * v1 + dg,
        u1 * x2 + b2 * x1 * v2 - k * x0,
        u2 * x0 + b2 * x2 * v0 - k * x1,
        u2 * x1 + b2 * x2 * v1 + k * x0,
        u2 * x2 + b2 * x2 * v2 + dg,
    )


# 3x3 matrices as row-major 9-tuples in the solver (they stay in registers; small arrays would not)


@_jit_helper
def _m3(A, k):
    """A[k] (A: (n, 3, 3)) as a 9-tuple."""
    return (
        A[k, 0, 0], A[k, 0, 1], A[k, 0, 2],
        A[k, 1, 0], A[k, 1, 1], A[k, 1, 2],
        A[k, 2, 0], A[k, 2, 1], A[k, 2, 2],
    )  # fmt: skip


@_jit_helper
def _put3(A, k, a):
    """A[k] = the 9-tuple a."""
    A[k, 0, 0], A[k, 0, 1], A[k, 0, 2] = a[0], a[1], a[2]
    A[k, 1, 0], A[k, 1, 1], A[k, 1, 2] = a[3], a[4], a[5]
    A[k, 2, 0], A[k, 2, 1], A[k, 2, 2] = a[6], a[7], a[8]


@_jit_helper
def _mm(a, b):
    """a b for 9-tuples (each entry a[p,0] b[0,q] + a[p,1] b[1,q] + a[p,2] b[2,q])."""
    return (
        a[0] * b[0] + a[1] * b[3] + a[2] * b[6],
        a[0] * b[1] + a[1] * b[4] + a[2] * b[7],
        a[0] * b[2] + a[1] * b[5] + a[2] * b[8],
        a[3] * b[0] + a[4] * b[3] + a[5] * b[6],
        a[3] * b[1] + a[4] * b[4] + a[5] * b[7],
        a[3] * b[2] + a[4] * b[5] + a[5] * b[8],
        a[6] * b[0] + a[7] * b[3] + a[8] * b[6],
        a[6] * b[1] + a[7] * b[4] + a[8] * b[7],
        a[6] * b[2] + a[7] * b[5] + a[8] * b[8],
    )


@_jit_helper
def _minus(a, b):
    """a - b for 9-tuples."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3], a[4] - b[4], a[5] - b[5], a[6] - b[6],
            a[7] - b[7], a[8] - b[8])  # fmt: skip


@_jit_helper
def _scaled(g, a):
    """g a for a scalar g and a 9-tuple a."""
    return (g * a[0], g * a[1], g * a[2], g * a[3], g * a[4], g * a[5], g * a[6], g * a[7], g * a[8])


@_jit_helper
def _mv(a, v0, v1, v2):
    """a v for a 9-tuple a."""
    return (
        a[0] * v0 + a[1] * v1 + a[2] * v2,
        a[3] * v0 + a[4] * v1 + a[5] * v2,
        a[6] * v0 + a[7] * v1 + a[8] * v2,
    )


@_jit_helper
def _inv3t(m):
    """(m^-1, |det| / max|m|^3) for a 9-tuple m, by cofactors; the ratio is 0 when m is singular."""
    k00 = m[4] * m[8] - m[5] * m[7]
    k01 = m[2] * m[7] - m[1] * m[8]
    k02 = m[1] * m[5] - m[2] * m[4]
    k10 = m[5] * m[6] - m[3] * m[8]
    k11 = m[0] * m[8] - m[2] * m[6]
    k12 = m[2] * m[3] - m[0] * m[5]
    k20 = m[3] * m[7] - m[4] * m[6]
    k21 = m[1] * m[6] - m[0] * m[7]
    k22 = m[0] * m[4] - m[1] * m[3]
    det = m[0] * k00 + m[1] * k10 + m[2] * k20
    big = 0.0
    for i in range(9):
        big = max(big, abs(m[i]))
    if big == 0.0 or det == 0.0 or not math.isfinite(det):
        return (k00, k01, k02, k10, k11, k12, k20, k21, k22), 0.0
    r = 1.0 / det
    return (k00 * r, k01 * r, k02 * r, k10 * r, k11 * r, k12 * r, k20 * r, k21 * r, k22 * r), abs(det) / (
        big * big * big
    )


@_jit
def segment_coefficients(dx, out):
    """out (n-1, 3) = (b, da, db) at |dx_j| (constants of the Newton solve)."""
    for j in range(dx.shape[0]):
        y = dx[j, 0] ** 2 + dx[j, 1] ** 2 + dx[j, 2] ** 2
        _, _, b, da, db = coef_all(y)
        out[j, 0] = b
        out[j, 1] = da
        out[j, 2] = db


@_jit
def segments(M, table, dx, Jr, Jinv, cf, lo, hi, project):
    """For the waypoints' validated rotation matrices M (n, 3, 3), in one pass: each re-orthonormalized
    through its unit quaternion (as :func:`project_batch`) into its row of the spline's evaluation
    table (columns 2-10, see :func:`spline_table`); dx_j = Log(R_j^T R_{j+1}) of the projected
    matrices (n-1, 3) (the same bits as :func:`relative_logs` on them); Jr = J_r(dx) = I - a [x]x +
    b [x]x^2, Jinv = J_r(dx)^-1 = I + [x]x / 2 + c [x]x^2 (n-1, 3, 3) and cf = (b, da, db) at |dx|
    (n-1, 3) (what jr_batch, jr_inv_batch and segment_coefficients give one by one). The projected
    matrices are written once, where they are kept: the table.

    At and above the series threshold the trigonometric functions of theta = |dx_j| come from the
    relative unit quaternion (x, y, z, w) = (v, w), w >= 0, instead of sin and cos calls: theta =
    2 atan2(|v|, w), sin theta = 2 w |v| / r, 1 - cos theta = 2 |v|^2 / r (r = w^2 + |v|^2, 1 to
    rounding; no cancellation) and cot(theta / 2) = w / |v| for c = 1 / theta^2 - cot(theta / 2) /
    (2 theta). Below it, the series of :func:`coef_all` and :func:`coef_c`, as before.

    Rows lo .. hi-1 (all: 0, n), ``project`` True: each waypoint is projected, then the segment ending
    there computed, but the one ending at row lo (its first row is another call's). ``project``
    False: only the segments ending at rows lo .. hi-1, from rows projected already (a boundary
    between two calls that ran on two threads)."""
    for j in range(lo, hi):
        if project:
            px, py, pz, pw = _quat_from_matrix(M, j)
            r = _quat_entries(px, py, pz, pw)
            for k in range(9):
                table[j, 2 + k] = r[k]
            if j == lo:
                continue
        if j == 0:
            continue
        i = j - 1  # segment i: R_i (table row i) to R_j
        qx, qy, qz, qw = _quat_of(
            _dot_cols(table, i, 0, 0), _dot_cols(table, i, 0, 1), _dot_cols(table, i, 0, 2),
            _dot_cols(table, i, 1, 0), _dot_cols(table, i, 1, 1), _dot_cols(table, i, 1, 2),
            _dot_cols(table, i, 2, 0), _dot_cols(table, i, 2, 1), _dot_cols(table, i, 2, 2),
        )  # fmt: skip  # the entries of R_i^T R_j
        n2 = qx * qx + qy * qy + qz * qz
        f, n, half = _log_factor(n2, qw)  # the log as _log_quat computes it, keeping atan2's angle
        x0, x1, x2 = f * qx, f * qy, f * qz
        dx[i, 0] = x0
        dx[i, 1] = x1
        dx[i, 2] = x2
        y = x0 * x0 + x1 * x1 + x2 * x2
        if y < _Y_SERIES:  # theta < 1 rad; above it n = sin(theta / 2) > 1e-6, so half is set
            _, a, b, da, db = coef_all(y)
            c = coef_c(y)
        else:
            ir = 1.0 / (qw * qw + n2)
            th = 2.0 * half
            y = th * th
            sn = 2.0 * qw * n * ir
            omc = 2.0 * n2 * ir
            tms = th - sn
            iy = 1.0 / y
            ith = th * iy
            a = omc * iy
            b = tms * iy * ith
            da = (th * sn - 2.0 * omc) * (iy * iy)
            db = (th * omc - 3.0 * tms) * (iy * iy * ith)
            c = iy - qw / (2.0 * th * n)
        cf[i, 0] = b
        cf[i, 1] = da
        cf[i, 2] = db
        _put_jacobians(Jr, Jinv, i, x0, x1, x2, a, b, c)


@_jit_inline
def _dot_cols(table, i, p, q):
    """(R_i^T R_{i+1})[p, q] for the rotations in table rows i and i + 1 (columns 2-10, row-major):
    column p of R_i dotted with column q of R_{i+1}, summed as relative_logs sums."""
    return (
        table[i, 2 + p] * table[i + 1, 2 + q]
        + table[i, 5 + p] * table[i + 1, 5 + q]
        + table[i, 8 + p] * table[i + 1, 8 + q]
    )


@_jit_inline
def _put_jacobians(Jr, Jinv, j, x0, x1, x2, a, b, c):
    """Jr[j] = I - a [x]x + b [x]x^2 and Jinv[j] = I + [x]x / 2 + c [x]x^2 for x = (x0, x1, x2)."""
    s00 = -(x1 * x1 + x2 * x2)  # [x]x^2 = x x^T - y I
    s11 = -(x0 * x0 + x2 * x2)
    s22 = -(x0 * x0 + x1 * x1)
    s01 = x0 * x1
    s02 = x0 * x2
    s12 = x1 * x2
    Jr[j, 0, 0] = 1.0 + b * s00
    Jr[j, 1, 1] = 1.0 + b * s11
    Jr[j, 2, 2] = 1.0 + b * s22
    Jr[j, 0, 1] = b * s01 + a * x2
    Jr[j, 1, 0] = b * s01 - a * x2
    Jr[j, 0, 2] = b * s02 - a * x1
    Jr[j, 2, 0] = b * s02 + a * x1
    Jr[j, 1, 2] = b * s12 + a * x0
    Jr[j, 2, 1] = b * s12 - a * x0
    Jinv[j, 0, 0] = 1.0 + c * s00
    Jinv[j, 1, 1] = 1.0 + c * s11
    Jinv[j, 2, 2] = 1.0 + c * s22
    Jinv[j, 0, 1] = c * s01 - 0.5 * x2
    Jinv[j, 1, 0] = c * s01 + 0.5 * x2
    Jinv[j, 0, 2] = c * s02 + 0.5 * x1
    Jinv[j, 2, 0] = c * s02 - 0.5 * x1
    Jinv[j, 1, 2] = c * s12 - 0.5 * x0
    Jinv[j, 2, 1] = c * s12 + 0.5 * x0


# modes of exact_system (bits)
SYSTEM_JACOBIAN = 1  # the Newton step X = G^-1 F (block-Thomas fused with the assembly)
SYSTEM_BLOCKS = 2  # also store the blocks L, D, U of G (for products with G and the banded fallback)
SYSTEM_QUADRATIC = 4  # also Q = the quadratic term per row (F_0 - F_1)
SYSTEM_SOLVE_Q = 8  # the step solves G X = Q instead of F


@_jit_eval
def exact_sweep(
    W, dx, ih_, Jr, Jinv, cf, natural_start, natural_end, ends, qscale, mode, F, Q, X, L, D, U, Cp, dp,
    lo, hi, down, start, other, close, edge,
):  # fmt: skip
    """Rows lo .. hi-1 of the exact system (:func:`exact_system`): F (and Q, and the blocks, as
    ``mode`` asks) and, with SYSTEM_JACOBIAN, their block elimination toward the middle row, each row
    eliminated as soon as it is assembled (the blocks need not be stored).

    ``down`` (the rows above the middle, from lo): S = D_k - L_k C'_{k-1}, C'_k = S^-1 U_k, d'_k =
    S^-1 (F_k - L_k d'_{k-1}); otherwise (the rows below it, from hi - 1 up): S = D_k - U_k E'_{k+1},
    E'_k = S^-1 L_k, e'_k = S^-1 (F_k - U_k e'_{k+1}). ``start`` (12,): the factor (9 entries) and
    vector of the row eliminated before lo (zeros: none). The factors go to Cp[k] and dp[k] (the two
    sweeps' rows are disjoint), the last one also to ``edge`` (12,). With ``close`` the last row is the
    middle one, where the sweeps meet: ``other`` (12,) holds the other sweep's last factor and
    vector, which its far block B also eliminates (S = D_m - L_m C'_{m-1} - U_m E'_{m+1}), and X[m] =
    S^-1 (F_m - L_m d'_{m-1} - U_m e'_{m+1}) is the solution's middle row.

    Returns (max |F| over the rows not fixed, the largest magnitude of their terms, smallest relative
    pivot; 0 when one broke down or no elimination was asked for)."""
    n = W.shape[0]
    jac = (mode & SYSTEM_JACOBIAN) != 0
    store = (mode & SYSTEM_BLOCKS) != 0
    quad = (mode & SYSTEM_QUADRATIC) != 0
    solve_q = (mode & SYSTEM_SOLVE_Q) != 0
    res = 0.0
    scale = 0.0
    worst = np.inf if jac else 0.0
    zero9 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    C = (start[0], start[1], start[2], start[3], start[4], start[5], start[6], start[7], start[8])
    d0, d1, d2 = start[9], start[10], start[11]
    count = hi - lo
    first = lo if down else hi - 1
    step = 1 if down else -1
    for i in range(count):
        k = first + step * i
        Lk = zero9
        Uk = zero9
        q0 = q1 = q2 = 0.0
        fixed = (k == 0 and not natural_start) or (k == n - 1 and not natural_end)
        if fixed:
            e = 0 if k == 0 else 1
            f0 = ends[e, 0] - W[k, 0]
            f1 = ends[e, 1] - W[k, 1]
            f2 = ends[e, 2] - W[k, 2]
            Dk = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        else:
            f0 = f1 = f2 = 0.0
            Dk = zero9
            rowmag = 0.0
            # the segment after k (k -> k+1): 6 dx_k/h_k^2 - (4 w_k + 2 Jinv_k w_{k+1})/h_k
            if k < n - 1:
                ih = ih_[k]
                Ji = _m3(Jinv, k)
                j0, j1, j2 = _mv(Ji, W[k + 1, 0], W[k + 1, 1], W[k + 1, 2])
                f0, m0 = _row_terms(f0, 6.0 * dx[k, 0] * ih * ih, 4.0 * W[k, 0] * ih, 2.0 * j0 * ih, 0.0)
                f1, m1 = _row_terms(f1, 6.0 * dx[k, 1] * ih * ih, 4.0 * W[k, 1] * ih, 2.0 * j1 * ih, 0.0)
                f2, m2 = _row_terms(f2, 6.0 * dx[k, 2] * ih * ih, 4.0 * W[k, 2] * ih, 2.0 * j2 * ih, 0.0)
                rowmag = max(rowmag, m0, m1, m2)
                g = 4.0 * ih
                Dk = (g, 0.0, 0.0, 0.0, g, 0.0, 0.0, 0.0, g)
                g = 2.0 * ih
                Uk = _scaled(g, Ji)
            # the segment before k (k-1 -> k):
            # 6 dx_{k-1}/h^2 - (2 J_{k-1} w_{k-1} + 4 w_k)/h - q(dx_{k-1}, Jinv_{k-1} w_k)
            if k > 0:
                m = k - 1
                ih = ih_[m]
                Jm = _m3(Jinv, m)
                v0, v1, v2 = _mv(Jm, W[k, 0], W[k, 1], W[k, 2])
                b = cf[m, 0]
                da = cf[m, 1]
                db = cf[m, 2]
                x0, x1, x2 = dx[m, 0], dx[m, 1], dx[m, 2]
                q0, q1, q2 = _jr_dot_v(x0, x1, x2, v0, v1, v2, b, da, db)
                Rm = _m3(Jr, m)
                j0, j1, j2 = _mv(Rm, W[m, 0], W[m, 1], W[m, 2])
                f0, m0 = _row_terms(f0, 6.0 * x0 * ih * ih, 2.0 * j0 * ih, 4.0 * W[k, 0] * ih, q0 * qscale)
                f1, m1 = _row_terms(f1, 6.0 * x1 * ih * ih, 2.0 * j1 * ih, 4.0 * W[k, 1] * ih, q1 * qscale)
                f2, m2 = _row_terms(f2, 6.0 * x2 * ih * ih, 2.0 * j2 * ih, 4.0 * W[k, 2] * ih, q2 * qscale)
                rowmag = max(rowmag, m0, m1, m2)
                if (jac or store) and qscale != 0.0:
                    T = _mm(_dq_dv(x0, x1, x2, v0, v1, v2, b, da, db), Jm)
                    g = 4.0 * ih
                    Dk = (
                        Dk[0] + g + qscale * T[0], Dk[1] + qscale * T[1], Dk[2] + qscale * T[2],
                        Dk[3] + qscale * T[3], Dk[4] + g + qscale * T[4], Dk[5] + qscale * T[5],
                        Dk[6] + qscale * T[6], Dk[7] + qscale * T[7], Dk[8] + g + qscale * T[8],
                    )  # fmt: skip
                elif jac or store:  # no quadratic term (the homotopy's start): its Jacobian is not needed
                    g = 4.0 * ih
                    Dk = (Dk[0] + g, Dk[1], Dk[2], Dk[3], Dk[4] + g, Dk[5], Dk[6], Dk[7], Dk[8] + g)
                if jac or store:
                    g = 2.0 * ih
                    Lk = _scaled(g, Rm)
            scale = max(scale, rowmag)
            res = max(res, abs(f0), abs(f1), abs(f2))
        F[k, 0], F[k, 1], F[k, 2] = f0, f1, f2
        if quad:
            Q[k, 0], Q[k, 1], Q[k, 2] = q0, q1, q2
        if store:
            _put3(L, k, Lk)
            _put3(D, k, Dk)
            _put3(U, k, Uk)
        if worst > 0.0:
            # A: the block toward the rows eliminated already, B: toward the middle
            A, B = (Lk, Uk) if down else (Uk, Lk)
            S = _minus(Dk, _mm(A, C))
            if solve_q:
                r0, r1, r2 = q0, q1, q2
            else:
                r0, r1, r2 = f0, f1, f2
            l0, l1, l2 = _mv(A, d0, d1, d2)
            r0, r1, r2 = r0 - l0, r1 - l1, r2 - l2
            meet = close and i == count - 1
            if meet:  # the middle row: the other sweep's side too
                E = (other[0], other[1], other[2], other[3], other[4], other[5], other[6], other[7], other[8])
                S = _minus(S, _mm(B, E))
                u0, u1, u2 = _mv(B, other[9], other[10], other[11])
                r0, r1, r2 = r0 - u0, r1 - u1, r2 - u2
            Si, piv = _inv3t(S)
            worst = min(worst, piv)
            if piv < 1e-14:
                worst = 0.0
            else:
                d0, d1, d2 = _mv(Si, r0, r1, r2)
                dp[k, 0], dp[k, 1], dp[k, 2] = d0, d1, d2
                if meet:
                    X[k, 0], X[k, 1], X[k, 2] = d0, d1, d2
                else:
                    C = _mm(Si, B)
                    _put3(Cp, k, C)
    for p in range(9):
        edge[p] = C[p]
    edge[9], edge[10], edge[11] = d0, d1, d2
    return res, scale, worst


@_jit_eval
def exact_back(X, Cp, dp, lo, hi, down):
    """The back substitution of one sweep of :func:`exact_sweep`, outward from the middle row: ``down``
    (the rows above it) X_k = d'_k - C'_k X_{k+1} for k = hi - 1 .. lo (X[hi] solved already);
    otherwise X_k = e'_k - E'_k X_{k-1} for k = lo .. hi - 1 (X[lo - 1] solved). Returns False if a
    component of X is not finite."""
    finite = 0.0  # stays finite unless a component of X is not
    if hi <= lo:
        return True
    nxt = hi if down else lo - 1
    x0, x1, x2 = X[nxt, 0], X[nxt, 1], X[nxt, 2]
    for i in range(hi - lo):
        k = hi - 1 - i if down else lo + i
        c0, c1, c2 = _mv(_m3(Cp, k), x0, x1, x2)
        x0, x1, x2 = dp[k, 0] - c0, dp[k, 1] - c1, dp[k, 2] - c2
        X[k, 0], X[k, 1], X[k, 2] = x0, x1, x2
        finite += 0.0 * (x0 + x1 + x2)
    return math.isfinite(finite)


@_jit_eval
def exact_system(
    W, dx, ih_, Jr, Jinv, cf, natural_start, natural_end, ends, qscale, mode, F, Q, X, L, D, U, Cp, dp, edge
):
    """Residual F (n, 3) of the exact continuity conditions at W (n, 3), the blocks of G = -dF/dW (row
    k reads L[k] W[k-1] + D[k] W[k] + U[k] W[k+1]) and the Newton step, in one O(n) pass; ``ih_`` (n-1,)
    holds ``1 / h_j`` [1/s] (computed once per build rather than twice per row and pass).

    ``mode`` (bits): SYSTEM_JACOBIAN solves G X = F by a twisted block LU without pivoting between
    blocks: block-Thomas from both ends toward the middle row m = n // 2 (:func:`exact_sweep`, the
    rows eliminated as soon as they are assembled, so the blocks need not be stored), the middle row
    solved where the sweeps meet (a third :func:`exact_sweep` call), then the back substitution outward
    (:func:`exact_back`). The two halves are independent until they meet: ``_System`` runs them on two
    threads for a long spline, the same operations in the same order, so the same bits, as this
    sequential composition. SYSTEM_BLOCKS stores L, D, U; SYSTEM_QUADRATIC writes Q, the quadratic
    term of each row; SYSTEM_SOLVE_Q solves G X = Q instead (the continuation's tangent). ``qscale``
    multiplies the quadratic term ``q`` (1: the exact system; in [0, 1): the homotopy from the linear
    part, ``qscale = 0``). ``ends`` (2, 3): the given body rates at the first and last waypoint (rows
    fixed unless natural). Cp (n, 3, 3), dp (n, 3) and edge (3, 12) are work arrays (the factors).

    Returns (max |F| over the non-fixed rows, max row magnitude of their terms, smallest relative pivot
    |det S| / max|S|^3 met; 0 when a pivot broke down, the step is not finite, or no step was asked
    for: X is then not to be used, and the caller falls back to a pivoted banded solve of the stored
    blocks).
    """
    n = W.shape[0]
    m = n // 2
    head = (W, dx, ih_, Jr, Jinv, cf, natural_start, natural_end, ends, qscale, mode,
            F, Q, X, L, D, U, Cp, dp)  # fmt: skip
    zero = edge[2]
    zero[:] = 0.0
    r0, s0, w0 = exact_sweep(*head, 0, m, True, zero, zero, False, edge[0])
    r1, s1, w1 = exact_sweep(*head, m + 1, n, False, zero, zero, False, edge[1])
    r2, s2, w2 = exact_sweep(*head, m, m + 1, True, edge[0], edge[1], True, zero)
    worst = min(w0, w1, w2)
    back = (X, Cp, dp)  # the constants passed after a star argument are typed as int64 and bool, not
    # as literals: exact_back and exact_sweep keep the one signature their callers from Python use
    if worst > 0.0 and not (exact_back(*back, 0, m, True) and exact_back(*back, m + 1, n, False)):
        worst = 0.0  # a step that is not finite: the caller's fallback decides
    return max(r0, r1, r2), max(s0, s1, s2), worst


@_jit_helper
def _row_terms(f, t1, t2, t3, t4):
    """f + t1 - t2 - t3 - t4 and |t1| + |t2| + |t3| + |t4| (one component of a continuity row)."""
    return f + (t1 - t2 - t3 - t4), abs(t1) + abs(t2) + abs(t3) + abs(t4)


@_jit
def spline_table(times, dx, h, W, Jr, Jinv, exact, table, wb, w):
    """The evaluation table (n, TABLE_WIDTH) of an orientation spline and its waypoint rates, in one
    pass: rows ``t_j, h_j, R_j (9), dx_j, h_j v0_j, h_j v1_j`` (the last ``t_N, 0, R_N, 0``; the
    rotations ``R_j`` are already in place, written by :func:`segments`), where
    ``v0_j, v1_j`` are the chart rates ``x'`` at both ends of segment j: with ``exact``, W holds the body
    rates ``w_k`` and ``v0_j = w_j``, ``v1_j = J_r(dx_j)^-1 w_{j+1}``; otherwise W holds the chart
    rates ``xdot`` shared by consecutive charts (``v0_j = xdot_j``, ``v1_j = xdot_{j+1}``).

    wb (n, 3): the true body rate at each waypoint (``v0_j``, and ``J_r(dx) v1`` at the last), w (n, 3):
    the world one ``R_k wb_k``. The sampler evaluates each segment in its local time from the table
    (see :func:`eval_spline`), so knots hold to rounding for any durations.
    """
    n = times.shape[0]
    for j in range(n):
        table[j, 0] = times[j]
        if j == n - 1:
            table[j, 1] = 0.0
            for c in range(11, TABLE_WIDTH):
                table[j, c] = 0.0
            break
        hj = h[j]
        table[j, 1] = hj
        for p in range(3):
            if exact:
                v1 = Jinv[j, p, 0] * W[j + 1, 0] + Jinv[j, p, 1] * W[j + 1, 1] + Jinv[j, p, 2] * W[j + 1, 2]
            else:
                v1 = W[j + 1, p]
            table[j, 11 + p] = dx[j, p]
            table[j, 14 + p] = hj * W[j, p]
            table[j, 17 + p] = hj * v1
            wb[j, p] = W[j, p]
    m = n - 2  # the last waypoint: the left limit J_r(dx_m) v1_m
    v0, v1, v2 = W[n - 1, 0], W[n - 1, 1], W[n - 1, 2]
    if exact:
        v0, v1, v2 = (
            Jinv[m, 0, 0] * v0 + Jinv[m, 0, 1] * v1 + Jinv[m, 0, 2] * v2,
            Jinv[m, 1, 0] * v0 + Jinv[m, 1, 1] * v1 + Jinv[m, 1, 2] * v2,
            Jinv[m, 2, 0] * v0 + Jinv[m, 2, 1] * v1 + Jinv[m, 2, 2] * v2,
        )
    for p in range(3):
        wb[n - 1, p] = Jr[m, p, 0] * v0 + Jr[m, p, 1] * v1 + Jr[m, p, 2] * v2
    for k in range(n):
        for p in range(3):
            c = 2 + 3 * p  # R_k[p, :] in the table
            w[k, p] = table[k, c] * wb[k, 0] + table[k, c + 1] * wb[k, 1] + table[k, c + 2] * wb[k, 2]


# ----------------------------------------------------------------------------------------------------
# The kernels a first build and sample compile, for the one notice a cold cache gives
# (planner._numba_cache.announce, called by the spline constructors); the compile times together as
# measured with numba's compile events on an empty NUMBA_CACHE_DIR on the project's 2-core machine
# (2026-12-15: 5.2 s for the 7 kernels of then, the first build and sample 5.7 s of CPU; before, 5.1 s
# for 10 kernels). On 2026-12-24 ``segments`` replaced ``relative_logs`` and ``segment_jacobians``: the
# group's cold warm-up took 10.6-15.4 s against 11.0-14.1 s before (alternated, 2 x 4 runs, a slower
# and noisy machine), about the same.

SPLINE_KERNELS = (
    rotation_check,
    project_batch,
    segments,
    exact_sweep,
    exact_back,
    exact_system,
    spline_table,
    eval_spline,
)
SPLINE_COMPILE_SECONDS = 5.5
#: the scalar ``sample(t)`` entries, compiled apart (first scalar sample, or the install's precompile):
#: they recompile :func:`eval_spline`'s and :func:`eval_position`'s bodies, 2.2-2.3 s and 1.0 s on an
#: empty cache (2026-12-21), which a plan and a batch need not pay
SCALAR_KERNELS = (eval_one, eval_position_one)
EVAL_ONE_COMPILE_SECONDS = 2.3
EVAL_POSITION_ONE_COMPILE_SECONDS = 1.0
SCALAR_COMPILE_SECONDS = EVAL_ONE_COMPILE_SECONDS + EVAL_POSITION_ONE_COMPILE_SECONDS
POSITION_KERNELS = (eval_position,)
POSITION_COMPILE_SECONDS = 0.5
