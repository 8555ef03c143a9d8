"""The compiled (numba) part of the differential IK: one call per control tick.

Private; the validated API is :class:`planner.ik.DifferentialIK`. Three kernels, one signature each
(C-contiguous float64 arrays, int64 layout, enforced by the callers in :mod:`planner.ik.solver`):

- :func:`tick`: assemble the QP of one tick from Pinocchio's kinematics, solve the box QP exactly
  (:func:`_box_qp`: primal active set, warm-started from the previous tick's active set, with a KKT
  certificate), clip/accept the command, record it and integrate the configuration, all in the one
  flat buffer ``buf`` whose layout (:func:`layout`) holds the constants, the work arrays, the
  per-tick reference and every per-tick log. One flat buffer keeps the call to seven arguments
  (numba's dispatch costs about 60 ns per argument), and the logs users read are contiguous views of
  it (nothing is copied at the end of a run).
- :func:`tick_ok`: the boundary check of one tick's inputs (yes or no; the message is built in Python).
- :func:`polish_box`: the exact solve on the active set read from OSQP's duals.

Linear algebra is hand-written (Cholesky on at most ``nv x nv``); there is no ``np.linalg`` call in a
kernel.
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

# where the bound of a joint came from (the per-joint code in the binding record)
SRC_NONE, SRC_ACCELERATION, SRC_VELOCITY, SRC_POSITION = 0, 1, 2, 3
#: the binding record packs 2 bits per joint into one float64: exact up to 26 joints
BINDING_MAX_JOINTS = 26

# layout: sizes, then offsets into buf
(L_N, L_NQ, L_NV, O_PAR, O_LIMS, O_QPOST, O_H, O_C, O_LB, O_UB, O_X, O_SRC, O_STATE, O_Q, O_VPREV,
 O_V0, O_TAU, O_RREF, O_WFF, O_PREF, O_VFF, O_LOGQ, O_LOGR, O_LOGP, O_OE, O_PE, O_MANIP, O_OMEGA,
 O_CMD, O_FALLBACK, O_BIND, O_WORK, O_END) = range(33)  # fmt: skip
NLAY = 33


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
    return lay


_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


@_jit
def log3(M, out):
    """``out = Log(M)`` ``(3,)`` [rad], the rotation vector of a rotation matrix ``M``, angle in [0, pi].

    ``theta = atan2(|w|, (tr M - 1)/2)`` with ``w = vee(M - M^T)/2 = sin(theta) u`` is accurate over the
    whole range; the axis is ``w / sin(theta)`` except within 8 degrees of a half turn, where ``w``
    vanishes and the axis comes from the symmetric part ``(M + M^T)/2 - cos(theta) I = (1 - cos
    theta) u u^T`` (its largest column), signed like ``w``. Returns ``theta``. Checked against
    ``pinocchio.log3`` in the tests.
    """
    wx = 0.5 * (M[2, 1] - M[1, 2])
    wy = 0.5 * (M[0, 2] - M[2, 0])
    wz = 0.5 * (M[1, 0] - M[0, 1])
    c = 0.5 * (M[0, 0] + M[1, 1] + M[2, 2] - 1.0)
    c = min(1.0, max(-1.0, c))
    s = np.sqrt(wx * wx + wy * wy + wz * wz)
    theta = np.arctan2(s, c)
    if c > -0.99:
        f = theta / s if s > 0.0 else 1.0
        out[0] = f * wx
        out[1] = f * wy
        out[2] = f * wz
        return theta
    one_c = 1.0 - c
    i = 0
    if M[1, 1] > M[i, i]:
        i = 1
    if M[2, 2] > M[i, i]:
        i = 2
    ui = np.sqrt(max(M[i, i] - c, 0.0) / one_c)
    u0 = ui if i == 0 else 0.5 * (M[i, 0] + M[0, i]) / (one_c * ui)
    u1 = ui if i == 1 else 0.5 * (M[i, 1] + M[1, i]) / (one_c * ui)
    u2 = ui if i == 2 else 0.5 * (M[i, 2] + M[2, i]) / (one_c * ui)
    if u0 * wx + u1 * wy + u2 * wz < 0.0:
        u0, u1, u2 = -u0, -u1, -u2
    f = theta / np.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    out[0] = f * u0
    out[1] = f * u1
    out[2] = f * u2
    return theta


@_jit
def _cholesky(A, m):
    """In place lower Cholesky factor ``L`` of the leading ``m x m`` block of ``A`` (``A = L L^T``,
    ``det A`` the squared product of ``L``'s diagonal); False if the block is not positive definite."""
    for j in range(m):
        d = A[j, j]
        for t in range(j):
            d -= A[j, t] * A[j, t]
        if not d > 0.0:
            return False
        r = np.sqrt(d)
        A[j, j] = r
        for i in range(j + 1, m):
            s = A[i, j]
            for t in range(j):
                s -= A[i, t] * A[j, t]
            A[i, j] = s / r
    return True


@_jit
def _chol_solve(L, b, m):
    """Solve ``L L^T x = b`` in place in ``b`` (leading ``m`` entries), ``L`` from :func:`_cholesky`."""
    for i in range(m):
        s = b[i]
        for t in range(i):
            s -= L[i, t] * b[t]
        b[i] = s / L[i, i]
    for i in range(m - 1, -1, -1):
        s = b[i]
        for t in range(i + 1, m):
            s -= L[t, i] * b[t]
        b[i] = s / L[i, i]


@_jit
def _eqp(H, c, lb, ub, st, z, F, rhs, idx):
    """Minimise the cost with the variables of ``st != 0`` fixed at their bound: ``z`` gets the
    minimiser. ``F`` ``(n, n)``, ``rhs``, ``idx`` (indices held as floats) are work arrays. False if
    the free block is not positive definite."""
    n = lb.shape[0]
    m = 0
    for a in range(n):
        if st[a] < 0.0:
            z[a] = lb[a]
        elif st[a] > 0.0:
            z[a] = ub[a]
        else:
            idx[m] = a
            m += 1
    for i in range(m):
        a = int(idx[i])
        s = -c[a]
        for b in range(n):
            if st[b] != 0.0:
                s -= H[a, b] * z[b]
        rhs[i] = s
        for j in range(m):
            F[i, j] = H[a, int(idx[j])]
    if not _cholesky(F, m):
        return False
    _chol_solve(F, rhs, m)
    for i in range(m):
        z[int(idx[i])] = rhs[i]
    return True


@_jit
def _kkt_ok(H, c, lb, ub, x, st):
    """The KKT certificate of the box QP at ``x`` with active set ``st``: ``x`` within the bounds,
    the gradient zero on the free variables (to 1e-9 of the cost's scale) and of the right sign on
    the bound ones (pushing outward)."""
    n = lb.shape[0]
    scale = 1.0
    for a in range(n):
        scale = max(scale, abs(c[a]))
        for b in range(n):
            scale = max(scale, abs(H[a, b]) * abs(x[b]))
    tol = 1e-9 * scale
    for a in range(n):
        if not np.isfinite(x[a]) or x[a] < lb[a] or x[a] > ub[a]:
            return False
        g = c[a]
        for b in range(n):
            g += H[a, b] * x[b]
        if lb[a] == ub[a]:
            continue
        if st[a] == 0.0 and abs(g) > tol:
            return False
        if (st[a] < 0.0 and g < -tol) or (st[a] > 0.0 and g > tol):
            return False
    return True


@_jit
def _box_qp(H, c, lb, ub, x, st, F, z, rhs, idx, maxit):
    """Exact minimiser of ``1/2 x^T H x + c^T x`` over ``lb <= x <= ub`` (``H`` positive definite),
    by the primal active-set method (Nocedal and Wright, Algorithm 16.3), into ``x``; ``st`` holds the
    active set (-1 at lower, +1 at upper, 0 free) and comes in as the warm start (the previous tick's).

    The warm active set's equality-constrained minimiser is tried first; when it is feasible and its
    multipliers have the right signs (the usual tick: one Cholesky solve) it is the optimum. Otherwise
    the method starts from its projection on the box, adds a blocking bound at each short step and
    releases the bound with the most wrongly signed multiplier at each full one: finite for a strictly
    convex QP. Returns the number of iterations, or -1 if the result fails the KKT certificate
    (:func:`_kkt_ok`) or the iteration cap ``maxit`` is reached.
    """
    n = lb.shape[0]
    for a in range(n):
        if lb[a] == ub[a]:
            st[a] = -1.0
        elif (st[a] < 0.0 and not np.isfinite(lb[a])) or (st[a] > 0.0 and not np.isfinite(ub[a])):
            st[a] = 0.0
    if not _eqp(H, c, lb, ub, st, z, F, rhs, idx):
        return -1
    # a feasible start: the warm minimiser projected on the box, the projected variables bound
    for a in range(n):
        if z[a] < lb[a]:
            x[a] = lb[a]
            st[a] = -1.0
        elif z[a] > ub[a]:
            x[a] = ub[a]
            st[a] = 1.0
        else:
            x[a] = z[a]
    moved = False
    for a in range(n):
        if x[a] != z[a]:
            moved = True
    for it in range(maxit):
        if moved:
            if not _eqp(H, c, lb, ub, st, z, F, rhs, idx):
                return -1
            # longest step toward z within the box, and the bound that blocks it
            alpha = 1.0
            block = -1
            for a in range(n):
                if st[a] != 0.0:
                    continue
                d = z[a] - x[a]
                if d < 0.0 and z[a] < lb[a]:
                    t = (lb[a] - x[a]) / d
                    if t < alpha:
                        alpha, block = t, a
                elif d > 0.0 and z[a] > ub[a]:
                    t = (ub[a] - x[a]) / d
                    if t < alpha:
                        alpha, block = t, a
            for a in range(n):
                if st[a] == 0.0:
                    x[a] += alpha * (z[a] - x[a])
            if block >= 0:
                if z[block] < lb[block]:
                    x[block] = lb[block]
                    st[block] = -1.0
                else:
                    x[block] = ub[block]
                    st[block] = 1.0
                continue
            for a in range(n):
                if st[a] == 0.0:
                    x[a] = z[a]
        moved = True
        # stationary on the active set: release the most wrongly signed multiplier, if any
        worst = 0.0
        rel = -1
        for a in range(n):
            if st[a] == 0.0 or lb[a] == ub[a]:
                continue
            g = c[a]
            for b in range(n):
                g += H[a, b] * x[b]
            viol = -g if st[a] < 0.0 else g  # at lower the gradient must be >= 0, at upper <= 0
            if viol > worst:
                worst, rel = viol, a
        if rel < 0:
            return it + 1 if _kkt_ok(H, c, lb, ub, x, st) else -1
        st[rel] = 0.0
    return -1


@_jit
def _assemble(J, T, drift, q, v_prev, R_ref, w_ff, p_ref, v_ff, lims, par, q_post, H, c, lb, ub, src, tgt,
              scratch):  # fmt: skip
    """Fill ``H, c, lb, ub`` for one tick (see :mod:`planner.ik.solver` for the math), the source of
    each bound (``src[a]`` lower, ``src[nv + a]`` upper: :data:`SRC_ACCELERATION` ...) and the task
    targets ``tgt = (omega*, pdot*)``. Returns the attitude error angle [rad], the position error [m]
    and the task manipulability. ``scratch`` (48 values) is work space."""
    nv = J.shape[1]
    w_o = par[P_WO]
    w_p = par[P_WP]
    w_q = par[P_WQ]
    dt = par[P_DT]
    track_pos = par[P_TRACKPOS] > 0.5
    Rerr = scratch[0:9].reshape((3, 3))
    for i in range(3):
        for j in range(3):
            Rerr[i, j] = T[0, i] * R_ref[0, j] + T[1, i] * R_ref[1, j] + T[2, i] * R_ref[2, j]
    e_body = scratch[9:12]
    ang = log3(Rerr, e_body)
    tw = tgt[0:3]
    tp = tgt[3:6]
    # feedback gain, capped by the square-root law: the closing speed k |e| never exceeds
    # sqrt(2 a |e|), the speed from which a deceleration a still stops at the target
    k_o = par[P_KO]
    if ang > 0.0 and k_o * k_o * ang > 2.0 * par[P_AO]:
        k_o = np.sqrt(2.0 * par[P_AO] / ang)
    for i in range(3):
        ew = T[i, 0] * e_body[0] + T[i, 1] * e_body[1] + T[i, 2] * e_body[2]
        tw[i] = w_ff[i] - 0.5 * dt * drift[3 + i] + k_o * ew
    ep2 = 0.0
    for i in range(3):
        d = p_ref[i] - T[i, 3]
        ep2 += d * d
    dist = np.sqrt(ep2)
    k_p = par[P_KP]
    if dist > 0.0 and k_p * k_p * dist > 2.0 * par[P_AP]:
        k_p = np.sqrt(2.0 * par[P_AP] / dist)
    for i in range(3):
        tp[i] = v_ff[i] - 0.5 * dt * drift[i] + k_p * (p_ref[i] - T[i, 3])
    lam = par[P_DAMP] + par[P_LM] * (ang * ang + (ep2 if track_pos else 0.0))
    # singularity-robust damping from the manipulability of the task rows
    r0 = 0 if track_pos else 3
    m = 6 - r0
    JJ = scratch[12 : 12 + m * m].reshape((m, m))
    for i in range(m):
        for j in range(i, m):
            s = 0.0
            for a in range(nv):
                s += J[r0 + i, a] * J[r0 + j, a]
            JJ[i, j] = s
            JJ[j, i] = s
    # det(J J^T) as the squared product of the Cholesky pivots (J J^T is positive semi-definite)
    det = 0.0
    if _cholesky(JJ, m):
        det = 1.0
        for i in range(m):
            det *= JJ[i, i] * JJ[i, i]
    w = np.sqrt(det)
    if w < par[P_ST]:
        u = 1.0 - w / par[P_ST]
        lam += par[P_SD] * u * u
    wp = w_p if track_pos else 0.0
    for a in range(nv):
        for b in range(a, nv):
            s = 0.0
            for i in range(3):
                s += w_o * J[3 + i, a] * J[3 + i, b] + wp * J[i, a] * J[i, b]
            H[a, b] = s
            H[b, a] = s
        H[a, a] += w_q + lam
        g = 0.0
        for i in range(3):
            g += w_o * J[3 + i, a] * tw[i] + wp * J[i, a] * tp[i]
        c[a] = -g - w_q * par[P_KQ] * (q_post[a] - q[a])
    # boxes: acceleration, then velocity, then braking-aware position limits
    for a in range(nv):
        vmax = lims[2, a]
        amax = lims[3, a]
        da = amax * dt
        lo = v_prev[a] - da
        hi = v_prev[a] + da
        s_lo = SRC_ACCELERATION
        s_hi = SRC_ACCELERATION
        if lo < -vmax:
            lo = -vmax
            s_lo = SRC_VELOCITY
        if hi > vmax:
            hi = vmax
            s_hi = SRC_VELOCITY
        if lo > hi:  # v_prev beyond the velocity limit by more than one step of deceleration
            lo = v_prev[a] - da if v_prev[a] > 0.0 else v_prev[a] + da
            hi = lo
            s_lo = SRC_ACCELERATION
            s_hi = SRC_ACCELERATION
        d_up = lims[1, a] - q[a]
        d_lo = q[a] - lims[0, a]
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
        lb[a] = lo2
        ub[a] = hi2
        src[a] = s_lo
        src[nv + a] = s_hi
    return ang, dist, w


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
    par = buf[lay[O_PAR] : lay[O_PAR] + NPAR]
    mode = int(par[P_MODE])
    lims = buf[lay[O_LIMS] : lay[O_LIMS] + 4 * nv].reshape((4, nv))
    H = buf[lay[O_H] : lay[O_H] + nv * nv].reshape((nv, nv))
    c = buf[lay[O_C] : lay[O_C] + nv]
    lb = buf[lay[O_LB] : lay[O_LB] + nv]
    ub = buf[lay[O_UB] : lay[O_UB] + nv]
    x = buf[lay[O_X] : lay[O_X] + nv]
    src = buf[lay[O_SRC] : lay[O_SRC] + 2 * nv]
    st = buf[lay[O_STATE] : lay[O_STATE] + nv]
    vprev = buf[lay[O_VPREV] : lay[O_VPREV] + nv]
    cmd = buf[lay[O_CMD] : lay[O_CMD] + n * nv].reshape((n, nv))
    wk = lay[O_WORK]
    if mode == MODE_ASSEMBLE or mode == MODE_BOX:
        o = lay[O_RREF] + 9 * k
        R_ref = buf[o : o + 9].reshape((3, 3))
        w_ff = buf[lay[O_WFF] + 3 * k : lay[O_WFF] + 3 * k + 3]
        p_ref = buf[lay[O_PREF] + 3 * k : lay[O_PREF] + 3 * k + 3]
        v_ff = buf[lay[O_VFF] + 3 * k : lay[O_VFF] + 3 * k + 3]
        q_post = buf[lay[O_QPOST] : lay[O_QPOST] + nq]
        ang, dist, w = _assemble(J, T, drift, qm, vprev, R_ref, w_ff, p_ref, v_ff, lims, par, q_post, H,
                                 c, lb, ub, src, buf[wk + nv * nv + 2 * nv : wk + nv * nv + 2 * nv + 6],
                                 buf[wk + nv * nv + 2 * nv + 6 : wk + nv * nv + 2 * nv + 54])  # fmt: skip
        buf[lay[O_OE] + k] = ang
        buf[lay[O_PE] + k] = dist
        buf[lay[O_MANIP] + k] = w
        o = lay[O_LOGQ] + nq * k
        qtrue = buf[lay[O_Q] : lay[O_Q] + nq]
        for a in range(nq):
            buf[o + a] = qtrue[a]
        for i in range(3):
            buf[lay[O_LOGP] + 3 * k + i] = T[i, 3]
            for j in range(3):
                buf[lay[O_LOGR] + 9 * k + 3 * i + j] = T[i, j]
        if mode == MODE_ASSEMBLE:
            return 0
    ok = True
    if mode == MODE_BOX or mode == MODE_SOLVE:
        F = buf[wk : wk + nv * nv].reshape((nv, nv))
        z = buf[wk + nv * nv : wk + nv * nv + nv]
        rhs = buf[wk + nv * nv + nv : wk + nv * nv + 2 * nv]
        idx = buf[wk + nv * nv + 2 * nv + 54 : wk + nv * nv + 3 * nv + 54]
        ok = _box_qp(H, c, lb, ub, x, st, F, z, rhs, idx, int(par[P_MAXIT])) >= 0
    else:
        for a in range(nv):
            if not np.isfinite(x[a]):
                ok = False
    # accept: clip to the box (rounding of an outside solver), or the fallback nearest zero
    code = 0.0
    weight = 1.0
    for a in range(nv):
        y = x[a] if ok else 0.0
        if y <= lb[a]:
            y = lb[a]
        elif y >= ub[a]:
            y = ub[a]
        cmd[k, a] = y
        vprev[a] = y
        if mode == MODE_ACCEPT or not ok:  # the active set from the primal values
            st[a] = -1.0 if y <= lb[a] else (1.0 if y >= ub[a] else 0.0)
        if st[a] != 0.0 and a < BINDING_MAX_JOINTS:
            s = src[a] if st[a] < 0.0 else src[nv + a]
            code += s * weight
        weight *= 4.0
    if not ok:
        for a in range(nv):
            st[a] = 0.0
    buf[lay[O_BIND] + k] = code
    buf[lay[O_FALLBACK] + k] = 0.0 if ok else 1.0
    # the applied command (latency) and its angular rate; then the integration of the true q
    lat = int(par[P_LAT])
    o = lay[O_OMEGA] + 3 * k
    for i in range(3):
        s = 0.0
        if k >= lat:
            for a in range(nv):
                s += J[3 + i, a] * cmd[k - lat, a]
        buf[o + i] = s
    if par[P_INTEG] > 0.5 and k >= lat:
        tau = buf[lay[O_TAU] : lay[O_TAU] + n]
        h = tau[k + 1] - tau[k] if k + 1 < n else par[P_DT]
        qtrue = buf[lay[O_Q] : lay[O_Q] + nq]
        for a in range(nq):
            qtrue[a] += cmd[k - lat, a] * h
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
    st = np.zeros(n)
    for a in range(n):
        if lb[a] == ub[a] or x[a] - lb[a] < -y[a]:
            st[a] = -1.0
        elif ub[a] - x[a] < y[a]:
            st[a] = 1.0
    z = np.empty(n)
    if not _eqp(H, c, lb, ub, st, z, np.empty((n, n)), np.empty(n), np.empty(n)):
        return False
    tol = 1e-9
    for a in range(n):
        if not np.isfinite(z[a]) or z[a] < lb[a] - tol or z[a] > ub[a] + tol:
            return False
        if st[a] != 0.0 and lb[a] != ub[a]:
            g = c[a]
            for b in range(n):
                g += H[a, b] * z[b]
            if (st[a] < 0.0 and g < -tol) or (st[a] > 0.0 and g > tol):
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
IK_COMPILE_SECONDS = 6.0
POLISH_KERNELS = (polish_box,)  # only the OSQP/DAQP polish of the box-only backends
POLISH_COMPILE_SECONDS = 1.0
