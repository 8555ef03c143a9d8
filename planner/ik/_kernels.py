"""The compiled (numba) part of the differential IK: one call per control tick.

Private; the validated API is :class:`planner.ik.DifferentialIK`. Four kernels, one signature each
(C-contiguous float64 arrays, int64 layout, enforced by the callers in :mod:`planner.ik.solver`):

- :func:`tick`: assemble the QP of one tick from Pinocchio's kinematics, solve the box QP exactly
  (:func:`_box_qp`: primal active set, warm-started from the previous tick's active set, with a KKT
  certificate), clip/accept the command, record it and integrate the configuration, all in the one
  flat buffer ``buf`` whose layout (:func:`layout`) holds the constants, the work arrays, the
  per-tick reference and every per-tick log. One flat buffer keeps the call to seven arguments
  (numba's dispatch costs about 60 ns per argument), and the logs users read are contiguous views of
  it (nothing is copied at the end of a run).
- :func:`tick_ok`: the boundary check of one tick's inputs (yes or no; the message is built in Python).
- :func:`polish_box`, :func:`polish_general`: the exact solve on the active set read from OSQP's duals
  (box-only ticks; ticks with general rows ``G v <= h``).

Linear algebra is hand-written (Cholesky on at most ``nv x nv``; LU with partial pivoting for the
indefinite KKT system of :func:`polish_general`); there is no ``np.linalg`` call in a kernel.
"""

from __future__ import annotations

import os

import numba
import numpy as np

from planner import _numba_cache
from planner.checks import ROTATION_TOLERANCE

_numba_cache.configure(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # planner/

#: slack of the input checks [rad] (q beyond its position limits) and relative (v_prev beyond its
#: velocity limit): rounding only
LIMIT_TOLERANCE = 1e-9

# parameter vector: weights, gains, damping, the tick's dt, flags
(P_WO, P_WP, P_WQ, P_KO, P_KP, P_KQ, P_DAMP, P_LM, P_DT, P_TRACKPOS, P_AO, P_AP, P_SD, P_ST, P_MODE,
 P_INTEG, P_LAT, P_MAXIT) = range(18)  # fmt: skip
NPAR = 18

# modes of tick()
MODE_ASSEMBLE = 0  # assemble H, c, lb, ub (and log the pose and errors) only
MODE_BOX = 1  # assemble, solve the box QP, accept, record, integrate
MODE_ACCEPT = 2  # accept the x in the work slot (from another backend), record, integrate
MODE_SOLVE = 3  # solve the box QP already in the buffer, accept, record, integrate
MODE_TRY = 4  # solve the box QP already in the buffer into x and the active set; nothing else
MODE_ASSEMBLE_TRY = 5  # assemble (and log), then as MODE_TRY
MODE_KEEP = 6  # accept the box solution of MODE_(ASSEMBLE_)TRY with its active set, as MODE_BOX does

# where the bound of a joint came from (the per-joint code in the binding record)
SRC_NONE, SRC_ACCELERATION, SRC_VELOCITY, SRC_POSITION = 0, 1, 2, 3
#: the binding record packs 2 bits per joint into one float64: exact up to 26 joints
BINDING_MAX_JOINTS = 26

# layout: sizes, then offsets into buf
(L_N, L_NQ, L_NV, O_PAR, O_LIMS, O_QPOST, O_H, O_C, O_LB, O_UB, O_X, O_SRC, O_STATE, O_Q, O_VPREV,
 O_V0, O_TAU, O_RREF, O_WFF, O_PREF, O_VFF, O_LOGQ, O_LOGR, O_LOGP, O_OE, O_PE, O_MANIP, O_OMEGA,
 O_CMD, O_FALLBACK, O_BIND, O_WORK, O_END) = range(33)  # fmt: skip
# the parts of the work block (set by layout): the box QP's F (nv x nv), z, rhs, idx; the task targets
# (omega*, pdot*: 6 values) and the assembly's scratch (48 values)
O_F, O_Z, O_RHS, O_TGT, O_SCR, O_IDX = range(33, 39)
NLAY = 39


def layout(n: int, nq: int, nv: int) -> np.ndarray:
    """Offsets of every block of the flat buffer of an ``n``-tick run (int64 ``(NLAY,)``)."""
    sizes = [
        (O_PAR, NPAR), (O_LIMS, 4 * nv), (O_QPOST, nq), (O_H, nv * nv), (O_C, nv), (O_LB, nv),
        (O_UB, nv), (O_X, nv), (O_SRC, 2 * nv), (O_STATE, nv), (O_Q, nq), (O_VPREV, nv), (O_V0, nv),
        (O_TAU, n), (O_RREF, 9 * n), (O_WFF, 3 * n), (O_PREF, 3 * n), (O_VFF, 3 * n), (O_LOGQ, n * nq),
        (O_LOGR, 9 * n), (O_LOGP, 3 * n), (O_OE, n), (O_PE, n), (O_MANIP, n), (O_OMEGA, 3 * n),
        (O_CMD, n * nv), (O_FALLBACK, n), (O_BIND, n), (O_WORK, nv * nv + 3 * nv + 54),
    ]  # fmt: skip
    lay = np.zeros(NLAY, dtype=np.int64)
    lay[L_N], lay[L_NQ], lay[L_NV] = n, nq, nv
    off = 0
    for slot, size in sizes:
        lay[slot] = off
        off += size
    lay[O_END] = off
    wk = lay[O_WORK]
    lay[O_F], lay[O_Z], lay[O_RHS] = wk, wk + nv * nv, wk + nv * nv + nv
    wt = wk + nv * nv + 2 * nv
    lay[O_TGT], lay[O_SCR], lay[O_IDX] = wt, wt + 6, wt + 54
    return lay


_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


def log3(M, out):
    """``out = Log(M)`` ``(3,)`` [rad], the rotation vector of a rotation matrix ``M``, angle in [0, pi];
    returns the angle. The compiled tick's :func:`_log3_at` on a copy of ``M`` (checked against
    ``pinocchio.log3`` in the tests)."""
    w = np.empty(12)
    w[:9] = np.asarray(M, dtype=float).reshape(9)
    theta = _log3_at(w, 0, 9)
    out[:3] = w[9:]
    return float(theta)


# The kernels below address one flat float64 array ``b`` by offsets (``b[o + i * ld + j]`` is entry
# (i, j) of a row-major block of leading dimension ``ld``): no slice or reshape view is created inside
# a kernel, which keeps numba's compile time down (each view costs tens of milliseconds of compile),
# and every integer argument is an int64 (no literal-typed duplicate of a kernel).


@_jit
def _log3_at(b, o, oo):
    """``b[oo:oo+3] = Log(M)`` [rad] for the row-major rotation matrix ``M = b[o:o+9]``, angle in [0, pi].

    ``theta = atan2(|w|, (tr M - 1)/2)`` with ``w = vee(M - M^T)/2 = sin(theta) u`` is accurate over the
    whole range; the axis is ``w / sin(theta)`` except within 8 degrees of a half turn, where ``w``
    vanishes and the axis comes from the symmetric part ``(M + M^T)/2 - cos(theta) I = (1 - cos
    theta) u u^T`` (its largest column), signed like ``w``. Returns ``theta``.
    """
    wx = 0.5 * (b[o + 7] - b[o + 5])
    wy = 0.5 * (b[o + 2] - b[o + 6])
    wz = 0.5 * (b[o + 3] - b[o + 1])
    c = 0.5 * (b[o] + b[o + 4] + b[o + 8] - 1.0)
    c = min(1.0, max(-1.0, c))
    s = np.sqrt(wx * wx + wy * wy + wz * wz)
    theta = np.arctan2(s, c)
    if c > -0.99:
        f = theta / s if s > 0.0 else 1.0
        b[oo] = f * wx
        b[oo + 1] = f * wy
        b[oo + 2] = f * wz
        return theta
    one_c = 1.0 - c
    i = 0
    if b[o + 4] > b[o]:
        i = 1
    if b[o + 8] > b[o + 4 * i]:
        i = 2
    ui = np.sqrt(max(b[o + 4 * i] - c, 0.0) / one_c)
    u0 = ui if i == 0 else 0.5 * (b[o + 3 * i] + b[o + i]) / (one_c * ui)
    u1 = ui if i == 1 else 0.5 * (b[o + 3 * i + 1] + b[o + 3 + i]) / (one_c * ui)
    u2 = ui if i == 2 else 0.5 * (b[o + 3 * i + 2] + b[o + 6 + i]) / (one_c * ui)
    if u0 * wx + u1 * wy + u2 * wz < 0.0:
        u0, u1, u2 = -u0, -u1, -u2
    f = theta / np.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    b[oo] = f * u0
    b[oo + 1] = f * u1
    b[oo + 2] = f * u2
    return theta


@_jit
def _cholesky(b, o, ld, m):
    """In place lower Cholesky factor ``L`` of the leading ``m x m`` block of the matrix ``A`` at ``b[o]``
    (leading dimension ``ld``): ``A = L L^T``, ``det A`` the squared product of ``L``'s diagonal. False if
    the block is not positive definite."""
    for j in range(m):
        rj = o + j * ld
        d = b[rj + j]
        for t in range(j):
            d -= b[rj + t] * b[rj + t]
        if not d > 0.0:
            return False
        r = np.sqrt(d)
        b[rj + j] = r
        for i in range(j + 1, m):
            ri = o + i * ld
            s = b[ri + j]
            for t in range(j):
                s -= b[ri + t] * b[rj + t]
            b[ri + j] = s / r
    return True


@_jit
def _chol_solve(b, o, ld, ox, m):
    """Solve ``L L^T x = y`` in place in ``b[ox:ox+m]``, ``L`` at ``b[o]`` (leading dimension ``ld``) from
    :func:`_cholesky`."""
    for i in range(m):
        ri = o + i * ld
        s = b[ox + i]
        for t in range(i):
            s -= b[ri + t] * b[ox + t]
        b[ox + i] = s / b[ri + i]
    for i in range(m - 1, -1, -1):
        s = b[ox + i]
        for t in range(i + 1, m):
            s -= b[o + t * ld + i] * b[ox + t]
        b[ox + i] = s / b[o + i * ld + i]


@_jit
def _eqp(b, lay, n):
    """Minimise the box QP's cost with the variables of ``st != 0`` fixed at their bound: ``z`` gets the
    minimiser. The blocks are at ``b[lay[O_H]]``, ``b[lay[O_C]]`` ... (``H`` and the work matrix ``F``
    ``n x n`` row-major; ``idx`` holds indices as floats). False if the free block is not positive
    definite."""
    oH, oc, olb, oub, ost = lay[O_H], lay[O_C], lay[O_LB], lay[O_UB], lay[O_STATE]
    oF, oz, orhs, oidx = lay[O_F], lay[O_Z], lay[O_RHS], lay[O_IDX]
    m = n - n
    for a in range(n):
        if b[ost + a] < 0.0:
            b[oz + a] = b[olb + a]
        elif b[ost + a] > 0.0:
            b[oz + a] = b[oub + a]
        else:
            b[oidx + m] = a
            m += 1
    for i in range(m):
        a = int(b[oidx + i])
        s = -b[oc + a]
        for j in range(n):
            if b[ost + j] != 0.0:
                s -= b[oH + a * n + j] * b[oz + j]
        b[orhs + i] = s
        for j in range(m):
            b[oF + i * n + j] = b[oH + a * n + int(b[oidx + j])]
    if not _cholesky(b, oF, n, m):
        return False
    _chol_solve(b, oF, n, orhs, m)
    for i in range(m):
        b[oz + int(b[oidx + i])] = b[orhs + i]
    return True


@_jit
def _grad(b, oH, oc, ox, n, a):
    """Entry ``a`` of the cost's gradient ``H x + c``."""
    g = b[oc + a]
    for j in range(n):
        g += b[oH + a * n + j] * b[ox + j]
    return g


@_jit
def _kkt_ok(b, lay, n):
    """The KKT certificate of the box QP (blocks at ``lay`` as in :func:`_eqp`) at ``x`` with active set
    ``st``: ``x`` within the bounds, the gradient zero on the free variables (to 1e-9 of the cost's
    scale) and of the right sign on the bound ones (pushing outward)."""
    oH, oc, olb, oub, ox, ost = lay[O_H], lay[O_C], lay[O_LB], lay[O_UB], lay[O_X], lay[O_STATE]
    scale = 1.0
    for a in range(n):
        scale = max(scale, abs(b[oc + a]))
        for j in range(n):
            scale = max(scale, abs(b[oH + a * n + j]) * abs(b[ox + j]))
    tol = 1e-9 * scale
    for a in range(n):
        xa = b[ox + a]
        if not np.isfinite(xa) or xa < b[olb + a] or xa > b[oub + a]:
            return False
        g = _grad(b, oH, oc, ox, n, a)
        if b[olb + a] == b[oub + a]:
            continue
        sa = b[ost + a]
        if sa == 0.0 and abs(g) > tol:
            return False
        if (sa < 0.0 and g < -tol) or (sa > 0.0 and g > tol):
            return False
    return True


@_jit
def _box_qp(b, lay, n, maxit):
    """Exact minimiser of ``1/2 x^T H x + c^T x`` over ``lb <= x <= ub`` (``H`` positive definite),
    by the primal active-set method (Nocedal and Wright, Algorithm 16.3), into ``x``; ``st`` holds the
    active set (-1 at lower, +1 at upper, 0 free) and comes in as the warm start (the previous tick's).
    The blocks ``H, c, lb, ub, x, st`` and the work ``F, z, rhs, idx`` are at ``b[lay[O_*]]``.

    The warm active set's equality-constrained minimiser is tried first; when it is feasible and its
    multipliers have the right signs (the usual tick: one Cholesky solve) it is the optimum. Otherwise
    the method starts from its projection on the box, adds a blocking bound at each short step and
    releases the bound with the most wrongly signed multiplier at each full one: finite for a strictly
    convex QP. Returns the number of iterations, or -1 if the result fails the KKT certificate
    (:func:`_kkt_ok`) or the iteration cap ``maxit`` is reached.
    """
    oH, oc, olb, oub, ox, ost, oz = lay[O_H], lay[O_C], lay[O_LB], lay[O_UB], lay[O_X], lay[O_STATE], lay[O_Z]
    for a in range(n):
        lo, hi, sa = b[olb + a], b[oub + a], b[ost + a]
        if lo == hi:
            b[ost + a] = -1.0
        elif (sa < 0.0 and not np.isfinite(lo)) or (sa > 0.0 and not np.isfinite(hi)):
            b[ost + a] = 0.0
    if not _eqp(b, lay, n):
        return -1
    # a feasible start: the warm minimiser projected on the box, the projected variables bound
    moved = False
    for a in range(n):
        za, lo, hi = b[oz + a], b[olb + a], b[oub + a]
        if za < lo:
            b[ox + a] = lo
            b[ost + a] = -1.0
        elif za > hi:
            b[ox + a] = hi
            b[ost + a] = 1.0
        else:
            b[ox + a] = za
        if b[ox + a] != za:
            moved = True
    for it in range(maxit):
        if moved:
            if not _eqp(b, lay, n):
                return -1
            # longest step toward z within the box, and the bound that blocks it
            alpha = 1.0
            block = -1
            for a in range(n):
                if b[ost + a] != 0.0:
                    continue
                za, xa = b[oz + a], b[ox + a]
                d = za - xa
                if d < 0.0 and za < b[olb + a]:
                    t = (b[olb + a] - xa) / d
                    if t < alpha:
                        alpha, block = t, a
                elif d > 0.0 and za > b[oub + a]:
                    t = (b[oub + a] - xa) / d
                    if t < alpha:
                        alpha, block = t, a
            for a in range(n):
                if b[ost + a] == 0.0:
                    b[ox + a] += alpha * (b[oz + a] - b[ox + a])
            if block >= 0:
                if b[oz + block] < b[olb + block]:
                    b[ox + block] = b[olb + block]
                    b[ost + block] = -1.0
                else:
                    b[ox + block] = b[oub + block]
                    b[ost + block] = 1.0
                continue
            for a in range(n):
                if b[ost + a] == 0.0:
                    b[ox + a] = b[oz + a]
        moved = True
        # stationary on the active set: release the most wrongly signed multiplier, if any
        worst = 0.0
        rel = -1
        for a in range(n):
            sa = b[ost + a]
            if sa == 0.0 or b[olb + a] == b[oub + a]:
                continue
            g = _grad(b, oH, oc, ox, n, a)
            viol = -g if sa < 0.0 else g  # at lower the gradient must be >= 0, at upper <= 0
            if viol > worst:
                worst, rel = viol, a
        if rel < 0:
            return it + 1 if _kkt_ok(b, lay, n) else -1
        b[ost + rel] = 0.0
    return -1


def box_qp(H, c, lb, ub, x, st, maxit):
    """The compiled box-QP solve (:func:`_box_qp`) on separate arrays: ``x`` and the active set ``st``
    (the warm start, updated) are written back. Returns the iterations, or -1 (see :func:`_box_qp`)."""
    n = len(c)
    lay = _qp_layout(n)
    b = np.zeros(2 * n * n + 8 * n)
    for slot, value in zip((O_H, O_C, O_LB, O_UB, O_X, O_STATE), (H, c, lb, ub, x, st), strict=True):
        b[lay[slot] : lay[slot] + np.size(value)] = np.ravel(value)
    it = int(_box_qp(b, lay, n, int(maxit)))
    x[:] = b[lay[O_X] : lay[O_X] + n]
    st[:] = b[lay[O_STATE] : lay[O_STATE] + n]
    return it


def _qp_layout(n: int) -> np.ndarray:
    """The layout of a lone box QP of ``n`` variables: ``H, c, lb, ub, x, st, F, z, rhs, idx`` packed in
    one array of ``2 n^2 + 8 n`` values (the other slots unused; :func:`polish_box` builds the same)."""
    lay = np.zeros(NLAY, dtype=np.int64)
    o = 0
    for slot in (O_H, O_C, O_LB, O_UB, O_X, O_STATE, O_F, O_Z, O_RHS, O_IDX):
        lay[slot] = o
        o += n * n if slot in (O_H, O_F) else n
    return lay


@_jit
def _assemble(b, lay, k, J, T, drift, q, nv):
    """Fill ``H, c, lb, ub`` of tick ``k`` in ``b`` (blocks at ``lay``; see :mod:`planner.ik.solver`
    for the math), the source of each bound (``src[a]`` lower, ``src[nv + a]`` upper:
    :data:`SRC_ACCELERATION` ...) and the task targets ``tgt = (omega*, pdot*)``. Returns the attitude
    error angle [rad], the position error [m] and the task manipulability. ``scr`` (48 values) is work
    space: the attitude error ``R^T R_ref`` (9), its log (3), ``J J^T`` of the task rows (up to 36)."""
    oH, oc, olb, oub, osrc = lay[O_H], lay[O_C], lay[O_LB], lay[O_UB], lay[O_SRC]
    otg, osc, olim, opar = lay[O_TGT], lay[O_SCR], lay[O_LIMS], lay[O_PAR]
    oqp, ovp = lay[O_QPOST], lay[O_VPREV]
    orr, owf, opr, ovf = lay[O_RREF] + 9 * k, lay[O_WFF] + 3 * k, lay[O_PREF] + 3 * k, lay[O_VFF] + 3 * k
    w_o = b[opar + P_WO]
    w_p = b[opar + P_WP]
    w_q = b[opar + P_WQ]
    dt = b[opar + P_DT]
    track_pos = b[opar + P_TRACKPOS] > 0.5
    for i in range(3):
        for j in range(3):
            b[osc + 3 * i + j] = T[0, i] * b[orr + j] + T[1, i] * b[orr + 3 + j] + T[2, i] * b[orr + 6 + j]
    ang = _log3_at(b, osc, osc + 9)
    oe = osc + 9
    # feedback gain, capped by the square-root law: the closing speed k |e| never exceeds
    # sqrt(2 a |e|), the speed from which a deceleration a still stops at the target
    k_o = b[opar + P_KO]
    if ang > 0.0 and k_o * k_o * ang > 2.0 * b[opar + P_AO]:
        k_o = np.sqrt(2.0 * b[opar + P_AO] / ang)
    for i in range(3):
        ew = T[i, 0] * b[oe] + T[i, 1] * b[oe + 1] + T[i, 2] * b[oe + 2]
        b[otg + i] = b[owf + i] - 0.5 * dt * drift[3 + i] + k_o * ew
    ep2 = 0.0
    for i in range(3):
        d = b[opr + i] - T[i, 3]
        ep2 += d * d
    dist = np.sqrt(ep2)
    k_p = b[opar + P_KP]
    if dist > 0.0 and k_p * k_p * dist > 2.0 * b[opar + P_AP]:
        k_p = np.sqrt(2.0 * b[opar + P_AP] / dist)
    for i in range(3):
        b[otg + 3 + i] = b[ovf + i] - 0.5 * dt * drift[i] + k_p * (b[opr + i] - T[i, 3])
    lam = b[opar + P_DAMP] + b[opar + P_LM] * (ang * ang + (ep2 if track_pos else 0.0))
    # singularity-robust damping from the manipulability of the task rows
    r0 = 0 if track_pos else 3
    m = 6 - r0
    oj = osc + 12
    for i in range(m):
        for j in range(i, m):
            s = 0.0
            for a in range(nv):
                s += J[r0 + i, a] * J[r0 + j, a]
            b[oj + i * m + j] = s
            b[oj + j * m + i] = s
    # det(J J^T) as the squared product of the Cholesky pivots (J J^T is positive semi-definite)
    det = 0.0
    if _cholesky(b, oj, m, m):
        det = 1.0
        for i in range(m):
            det *= b[oj + i * m + i] * b[oj + i * m + i]
    wm = np.sqrt(det)
    if wm < b[opar + P_ST]:
        u = 1.0 - wm / b[opar + P_ST]
        lam += b[opar + P_SD] * u * u
    wp = w_p if track_pos else 0.0
    for a in range(nv):
        for j in range(a, nv):
            s = 0.0
            for i in range(3):
                s += w_o * J[3 + i, a] * J[3 + i, j] + wp * J[i, a] * J[i, j]
            b[oH + a * nv + j] = s
            b[oH + j * nv + a] = s
        b[oH + a * nv + a] += w_q + lam
        g = 0.0
        for i in range(3):
            g += w_o * J[3 + i, a] * b[otg + i] + wp * J[i, a] * b[otg + 3 + i]
        b[oc + a] = -g - w_q * b[opar + P_KQ] * (b[oqp + a] - q[a])
    # boxes: acceleration, then velocity, then braking-aware position limits
    for a in range(nv):
        _joint_box(b, olim, nv, a, b[ovp + a], q[a], dt, olb, oub, osrc)
    return ang, dist, wm


@_jit
def _joint_box(b, olim, nv, a, vp, qa, dt, olb, oub, osrc):
    """The velocity box of joint ``a`` (acceleration, then velocity, then braking-aware position
    limits; ``lims`` rows: q min, q max, v max, a max) into ``lb``, ``ub`` and its sources."""
    vmax = b[olim + 2 * nv + a]
    amax = b[olim + 3 * nv + a]
    da = amax * dt
    lo = vp - da
    hi = vp + da
    s_lo = SRC_ACCELERATION
    s_hi = SRC_ACCELERATION
    if lo < -vmax:
        lo = -vmax
        s_lo = SRC_VELOCITY
    if hi > vmax:
        hi = vmax
        s_hi = SRC_VELOCITY
    if lo > hi:  # v_prev beyond the velocity limit by more than one step of deceleration
        lo = vp - da if vp > 0.0 else vp + da
        hi = lo
        s_lo = SRC_ACCELERATION
        s_hi = SRC_ACCELERATION
    d_up = b[olim + nv + a] - qa
    d_lo = qa - b[olim + a]
    if d_up <= 0.0 or not np.isfinite(amax):
        p_hi = d_up / dt
    else:
        p_hi = -da + np.sqrt(da * da + 2.0 * amax * d_up)
    if d_lo <= 0.0 or not np.isfinite(amax):
        p_lo = -d_lo / dt
    else:
        p_lo = da - np.sqrt(da * da + 2.0 * amax * d_lo)
    lo2 = lo
    hi2 = hi
    if p_lo > lo:
        lo2 = p_lo
        s_lo = SRC_POSITION
    if p_hi < hi:
        hi2 = p_hi
        s_hi = SRC_POSITION
    if lo2 > hi2:  # the position box misses the reachable box: take its nearest end
        if p_hi < lo:
            lo2 = lo
        else:
            lo2 = hi
        hi2 = lo2
        s_lo = SRC_POSITION
        s_hi = SRC_POSITION
    b[olb + a] = lo2
    b[oub + a] = hi2
    b[osrc + a] = s_lo
    b[osrc + nv + a] = s_hi


@_jit
def tick(buf, lay, k, J, T, drift, qm):
    """One control tick ``k`` on the flat buffer ``buf`` (blocks at the offsets ``lay``, see
    :func:`layout`): Pinocchio's frame Jacobian ``J`` ``(6, nv)`` (``LOCAL_WORLD_ALIGNED``), the frame
    placement ``T`` ``(4, 4)`` and the drift ``Jdot v_prev`` ``(6,)`` at the measured configuration
    ``qm``. What is done depends on the mode in the parameters (``MODE_*``). Returns 0, or 1 when the
    solve failed and the fallback (the box velocity nearest zero) was recorded."""
    n = lay[L_N]
    nq = lay[L_NQ]
    nv = lay[L_NV]
    opar = lay[O_PAR]
    mode = int(buf[opar + P_MODE])
    olb, oub, ox, osrc, ost = lay[O_LB], lay[O_UB], lay[O_X], lay[O_SRC], lay[O_STATE]
    ovp = lay[O_VPREV]
    ocmd = lay[O_CMD]
    if mode == MODE_ASSEMBLE or mode == MODE_BOX or mode == MODE_ASSEMBLE_TRY:
        ang, dist, wm = _assemble(buf, lay, k, J, T, drift, qm, nv)
        buf[lay[O_OE] + k] = ang
        buf[lay[O_PE] + k] = dist
        buf[lay[O_MANIP] + k] = wm
        o = lay[O_LOGQ] + nq * k
        oq = lay[O_Q]
        for a in range(nq):
            buf[o + a] = buf[oq + a]
        for i in range(3):
            buf[lay[O_LOGP] + 3 * k + i] = T[i, 3]
            for j in range(3):
                buf[lay[O_LOGR] + 9 * k + 3 * i + j] = T[i, j]
        if mode == MODE_ASSEMBLE:
            return 0
    if mode == MODE_TRY or mode == MODE_ASSEMBLE_TRY:  # the caller checks x against its rows, then
        # accepts it (MODE_ACCEPT, or MODE_KEEP with the solver's active set) or solves again
        return 0 if _box_qp(buf, lay, nv, int(buf[opar + P_MAXIT])) >= 0 else 1
    ok = True
    if mode == MODE_BOX or mode == MODE_SOLVE:
        ok = _box_qp(buf, lay, nv, int(buf[opar + P_MAXIT])) >= 0
    else:
        for a in range(nv):
            if not np.isfinite(buf[ox + a]):
                ok = False
    # accept: clip to the box (rounding of an outside solver), or the fallback nearest zero
    code = 0.0
    weight = 1.0
    for a in range(nv):
        lo, hi = buf[olb + a], buf[oub + a]
        y = buf[ox + a] if ok else 0.0
        if y <= lo:
            y = lo
        elif y >= hi:
            y = hi
        buf[ocmd + k * nv + a] = y
        buf[ovp + a] = y
        if mode == MODE_ACCEPT or not ok:  # the active set from the primal values
            buf[ost + a] = -1.0 if y <= lo else (1.0 if y >= hi else 0.0)
        sa = buf[ost + a]
        if sa != 0.0 and a < BINDING_MAX_JOINTS:
            s = buf[osrc + a] if sa < 0.0 else buf[osrc + nv + a]
            code += s * weight
        weight *= 4.0
    if not ok:
        for a in range(nv):
            buf[ost + a] = 0.0
    buf[lay[O_BIND] + k] = code
    buf[lay[O_FALLBACK] + k] = 0.0 if ok else 1.0
    # the applied command (latency) and its angular rate; then the integration of the true q
    lat = int(buf[opar + P_LAT])
    o = lay[O_OMEGA] + 3 * k
    for i in range(3):
        s = 0.0
        if k >= lat:
            for a in range(nv):
                s += J[3 + i, a] * buf[ocmd + (k - lat) * nv + a]
        buf[o + i] = s
    if buf[opar + P_INTEG] > 0.5 and k >= lat:
        otau = lay[O_TAU]
        h = buf[otau + k + 1] - buf[otau + k] if k + 1 < n else buf[opar + P_DT]
        oq = lay[O_Q]
        for a in range(nq):
            buf[oq + a] += buf[ocmd + (k - lat) * nv + a] * h
    return 0 if ok else 1


@_jit
def polish_box(H, c, lb, ub, x, y, out):
    """Exact solution of the box QP on the active set guessed from an approximate primal-dual pair.

    The active set follows OSQP's polishing rule: bound ``a`` is lower-active when
    ``x_a - lb_a < -y_a``, upper-active when ``ub_a - x_a < y_a``. The free variables then solve
    ``H_ff x_f = -(c_f + H_fa x_a)`` exactly (Cholesky). The result is written to ``out`` and True
    returned only if it satisfies the KKT conditions (primal bounds and dual signs, to 1e-9);
    otherwise ``out`` is left untouched and False returned.
    """
    n = lb.shape[0]
    b = np.zeros(2 * n * n + 8 * n)
    lay = np.zeros(NLAY, dtype=np.int64)  # as _qp_layout: H, c, lb, ub, x, st, F, z, rhs, idx
    lay[O_C], lay[O_LB], lay[O_UB], lay[O_X] = n * n, n * n + n, n * n + 2 * n, n * n + 3 * n
    lay[O_STATE], lay[O_F] = n * n + 4 * n, n * n + 5 * n
    lay[O_Z], lay[O_RHS], lay[O_IDX] = 2 * n * n + 5 * n, 2 * n * n + 6 * n, 2 * n * n + 7 * n
    oH, oc, olb, oub, ost, oz = lay[O_H], lay[O_C], lay[O_LB], lay[O_UB], lay[O_STATE], lay[O_Z]
    for a in range(n):
        b[oc + a], b[olb + a], b[oub + a] = c[a], lb[a], ub[a]
        for j in range(n):
            b[oH + a * n + j] = H[a, j]
        if lb[a] == ub[a] or x[a] - lb[a] < -y[a]:
            b[ost + a] = -1.0
        elif ub[a] - x[a] < y[a]:
            b[ost + a] = 1.0
    if not _eqp(b, lay, n):
        return False
    tol = 1e-9
    for a in range(n):
        za = b[oz + a]
        if not np.isfinite(za) or za < lb[a] - tol or za > ub[a] + tol:
            return False
        sa = b[ost + a]
        if sa != 0.0 and lb[a] != ub[a]:
            g = _grad(b, oH, oc, oz, n, a)
            if (sa < 0.0 and g < -tol) or (sa > 0.0 and g > tol):
                return False
    for a in range(n):
        out[a] = b[oz + a]
    return True


@_jit
def _lu_solve(K, r, m):
    """Solve ``K z = r`` in place (``z`` into ``r``, ``K`` overwritten by its LU factors) for the leading
    ``m x m`` block: Gaussian elimination with partial pivoting, as LAPACK's ``gesv``. False on an exact
    zero pivot (a singular ``K``, where ``gesv`` fails too).

    ``planner.retiming.joint_path._solve`` is the same elimination with another contract (a zero pivot
    gives a zero unknown, not a refusal). It is not shared: numba's cache does not see a change in a
    kernel defined in another file, so a caller's cached code would keep an old callee."""
    for j in range(m):
        p, big = j, abs(K[j, j])
        for i in range(j + 1, m):
            if abs(K[i, j]) > big:
                p, big = i, abs(K[i, j])
        if big == 0.0:
            return False
        if p != j:
            for t in range(j, m):
                K[j, t], K[p, t] = K[p, t], K[j, t]
            r[j], r[p] = r[p], r[j]
        d = K[j, j]
        for i in range(j + 1, m):
            f = K[i, j] / d
            if f != 0.0:
                for t in range(j + 1, m):
                    K[i, t] -= f * K[j, t]
                r[i] -= f * r[j]
    for i in range(m - 1, -1, -1):
        s = r[i]
        for t in range(i + 1, m):
            s -= K[i, t] * r[t]
        r[i] = s / K[i, i]
    return True


@_jit
def polish_general(H, c, lb, ub, G, h, x, y, out):
    """Exact solution of ``min 1/2 v^T H v + c^T v`` s.t. ``lb <= v <= ub``, ``G v <= h`` on the active set
    guessed from an approximate primal-dual pair ``(x, y)`` (``y``: the duals of the rows ``[I; G]``).

    OSQP's polishing rule: bound ``a`` is lower-active when ``lb_a = ub_a`` or ``x_a - lb_a < -y_a``,
    upper-active when ``ub_a - x_a < y_a``; row ``r`` is active when ``y_r > max(h_r - G_r x, 0)``. The
    free variables ``f`` and the active rows' multipliers ``mu`` then solve the KKT system
    ``[[H_ff, G_af^T], [G_af, 0]] [v_f; mu] = [-(c_f + H_fb v_b); h_a - G_ab v_b]`` (LU with partial
    pivoting). The result is written to ``out`` and True returned only if it satisfies the KKT
    conditions to ``1e-9``: within the bounds, ``G v <= h`` (to ``1e-9 max(1, |h|_inf)``), ``mu >= 0``,
    and the gradient ``H v + c + G_a^T mu`` pushing outward on the bound variables; otherwise ``out``
    is left untouched and False returned.
    """
    n, m = lb.shape[0], h.shape[0]
    tol = 1e-9
    st = np.zeros(n, dtype=np.int64)
    z = np.zeros(n)
    free = np.empty(n, dtype=np.int64)
    k = 0
    for a in range(n):
        if lb[a] == ub[a] or x[a] - lb[a] < -y[a]:
            st[a], z[a] = -1, lb[a]
        elif ub[a] - x[a] < y[a]:
            st[a], z[a] = 1, ub[a]
        else:
            free[k] = a
            k += 1
    act = np.empty(m, dtype=np.int64)
    na = 0
    for r in range(m):
        s = h[r]
        for j in range(n):
            s -= G[r, j] * x[j]
        if y[n + r] > max(s, 0.0):
            act[na] = r
            na += 1
    N = k + na
    K = np.zeros((N, N))
    rhs = np.zeros(N)
    for i in range(k):
        a = free[i]
        s = -c[a]
        for j in range(n):
            if st[j] != 0:
                s -= H[a, j] * z[j]
        rhs[i] = s
        for t in range(k):
            K[i, t] = H[a, free[t]]
        for q in range(na):
            K[i, k + q] = K[k + q, i] = G[act[q], a]
    for q in range(na):
        r = act[q]
        s = h[r]
        for j in range(n):
            if st[j] != 0:
                s -= G[r, j] * z[j]
        rhs[k + q] = s
    if not _lu_solve(K, rhs, N):
        return False
    for i in range(k):
        z[free[i]] = rhs[i]
    hmax = 1.0
    for r in range(m):
        hmax = max(hmax, abs(h[r]))
    for a in range(n):
        if not np.isfinite(z[a]) or z[a] < lb[a] - tol or z[a] > ub[a] + tol:
            return False
    for r in range(m):
        s = 0.0
        for j in range(n):
            s += G[r, j] * z[j]
        if not s <= h[r] + tol * hmax:
            return False
    for q in range(na):
        if not rhs[k + q] >= -tol:
            return False
    for a in range(n):
        if st[a] == 0 or lb[a] == ub[a]:
            continue
        g = c[a]
        for j in range(n):
            g += H[a, j] * z[j]
        for q in range(na):
            g += G[act[q], a] * rhs[k + q]
        if (st[a] < 0 and g < -tol) or (st[a] > 0 and g > tol):
            return False
    for a in range(n):
        out[a] = z[a]
    return True


@_jit
def tick_ok(q, v_prev, R_ref, w_ff, p_ref, v_ff, lims, check_speed):
    """The inputs of one tick are usable: every value finite, ``q`` within its position limits (to
    :data:`LIMIT_TOLERANCE`), ``|v_prev|`` within the velocity limit (to a relative
    :data:`LIMIT_TOLERANCE`, when ``check_speed``), and ``R_ref`` a rotation (``max |R^T R - I|`` within
    :data:`ROTATION_TOLERANCE`, ``det R > 0``). Only says yes or no, in a few hundred nanoseconds; the
    message naming the offending item is built by the caller on the rare no."""
    tol = LIMIT_TOLERANCE
    for a in range(q.shape[0]):
        x = q[a]
        if not np.isfinite(x) or x < lims[0, a] - tol or x > lims[1, a] + tol:
            return False
    for a in range(v_prev.shape[0]):
        x = v_prev[a]
        if not np.isfinite(x) or (check_speed and abs(x) > lims[2, a] * (1.0 + tol)):
            return False
    for i in range(3):
        if not (np.isfinite(w_ff[i]) and np.isfinite(p_ref[i]) and np.isfinite(v_ff[i])):
            return False
        for j in range(3):
            if not np.isfinite(R_ref[i, j]):
                return False
    for i in range(3):
        for j in range(i, 3):
            d = R_ref[0, i] * R_ref[0, j] + R_ref[1, i] * R_ref[1, j] + R_ref[2, i] * R_ref[2, j]
            if abs(d - (1.0 if i == j else 0.0)) > ROTATION_TOLERANCE:
                return False
    det = (R_ref[0, 0] * (R_ref[1, 1] * R_ref[2, 2] - R_ref[1, 2] * R_ref[2, 1])
           - R_ref[0, 1] * (R_ref[1, 0] * R_ref[2, 2] - R_ref[1, 2] * R_ref[2, 0])
           + R_ref[0, 2] * (R_ref[1, 0] * R_ref[2, 1] - R_ref[1, 1] * R_ref[2, 0]))  # fmt: skip
    return det > 0.0


# The kernels a first tracking run compiles, for the one notice a cold cache gives
# (planner._numba_cache.announce, called by DifferentialIK); compile seconds measured on the project's
# 2-core machine (an empty cache, `python -m planner demo`).
IK_KERNELS = (tick, tick_ok)
IK_COMPILE_SECONDS = 4.6
# OSQP's polish (box-only ticks, ticks with general rows): compiled at the first OSQP solve, announced,
# not at install: the default solver never calls them, and they would add 4-6 s to the install's
# compile on two cores (measured part by part, 2026-12-24)
POLISH_KERNELS = (polish_box, polish_general)
POLISH_COMPILE_SECONDS = 5.0  # 2.6 + 2.6 s (polish_box, polish_general) at 2026-12-24's slower pace
