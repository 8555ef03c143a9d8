"""Differential inverse kinematics: one quadratic program in the joint velocity per control tick.

Each tick solves, for the joint velocity ``v`` [rad/s] (``nv`` values),

.. math::

    \\min_v \\tfrac12 w_o \\|J_\\omega v - \\omega^*\\|^2 + \\tfrac12 w_p \\|J_p v - \\dot p^*\\|^2
          + \\tfrac12 w_q \\|v - k_q (q_{post} - q)\\|^2 + \\tfrac12 \\lambda \\|v\\|^2
    \\quad \\text{s.t.} \\quad l \\le v \\le u

with every quantity in the **world** frame:

- ``J = [J_p; J_omega]``: the frame Jacobian of the tool in Pinocchio's ``LOCAL_WORLD_ALIGNED``
  convention (linear velocity of the tool origin and angular velocity, both in world coordinates).
- Orientation task: ``omega* = omega_ff - dt/2 (Jdot v_prev)_omega + k R Log(R^T R_ref)``.
  ``Log(R^T R_ref)`` is the attitude error in the **tool** frame (``pinocchio.log3``); ``R`` maps it to
  the world frame, where the rows of ``J_omega`` live. The feed-forward is the reference's angular
  velocity at the middle of the step, ``omega_ff = omega_ref + dt/2 * alpha_ref`` (``alpha_ref`` taken
  as zero when the reference has none).
- Second-order term: under a constant joint velocity the tool twist still changes over the step,
  by ``Jdot v`` per second (Pinocchio's classical frame acceleration at zero joint acceleration,
  evaluated at ``v_prev``). Subtracting half a step of it makes the step's *mean* twist, not its
  initial one, match the target. On the benchmark spline (``benchmarks/bench_ik.py``) the attitude
  error RMS was 3.9e-6 rad with neither this term nor the small regularization below, 2.6e-6 with
  this term only, 3.4e-6 with the small regularization only, and is 2.0e-8 rad with both.
- Position task (unless ``position="free"``): ``pdot* = v_ff - dt/2 (Jdot v_prev)_p + k (p_ref - p)``;
  ``p_ref`` is the reference position, or the held start position when the reference has only an
  attitude.
- Feedback gains: ``k = min(k_o, sqrt(2 a_o / |e_o|))`` (and likewise with ``k_p``, ``a_p`` for the
  position), the square-root law of a time-optimal approach: a large error (a start off the reference,
  a reference out of reach for a while) is closed at a speed from which the tool can still stop at
  the target, so the acceleration-limited joints do not overshoot; for errors below ``2 a / k^2``
  (1.6e-3 rad with the defaults) the gain is plain ``k_o``.
- Posture: a small pull toward ``q_posture`` (the home posture by default) for the remaining freedom.
- Damping: ``lambda = damping + lm_damping (|e_o|^2 + |e_p|^2) + lambda_s (1 - w / w_0)^2`` where
  ``w < w_0``. The Levenberg-Marquardt term shortens steps far from the target; the last term, with
  ``w = sqrt(det(J_t J_t^T))`` the manipulability of the task rows ``J_t`` (all six, or the three
  angular ones when the position is free), is the singularity-robust damping of Nakamura and
  Hanafusa (1986): zero away from singularities, so tracking is not biased there, and rising to
  ``lambda_s`` at one, so the command stays bounded (the joint boxes bound it in any case).

Regularization biases the solution by about ``(w_q + lambda) / sigma_min(J)^2`` relative to the task
rate, which is why the defaults are small (``w_q = 1e-6``, ``damping = 1e-8``). On a six-joint arm
tracking a full pose the posture term has no free direction to act in: it biases the fixed point by
about ``w_q k_q |q_post - q| / (w_o k_o)`` times ``|J^-1|`` (below 1e-7 rad with the defaults); a
seven-joint arm uses it in its null space.

Constraints are boxes on ``v``, intersected in a fixed order of priority so that the box is never empty:

1. acceleration: ``|v - v_prev| <= a_max dt``;
2. velocity: ``|v| <= v_max`` (if ``v_prev`` is so far outside that the two do not meet, the box
   becomes the maximal deceleration ``v_prev -/+ a_max dt``);
3. position over the step, braking-aware: ``v <= -a dt + sqrt((a dt)^2 + 2 a (q_max - q))``, the
   fastest speed from which the joint can still stop before its limit with deceleration ``a_max``
   (and symmetrically for the lower limit). This never exceeds ``(q_max - q)/dt``, so
   ``q + v dt <= q_max``; where it does not meet the box from 1-2, the velocity closest to it is used
   (again a deceleration within the acceleration limit).

The QP is built separately from being solved: :meth:`DifferentialIK.build` returns a
``qpsolvers.Problem`` to inspect or replay; :meth:`DifferentialIK.step` builds and solves. OSQP (the
default) is set up once and updated in place with warm start between ticks; DAQP and quadprog are
called directly; any other ``qpsolvers`` backend goes through ``qpsolvers.solve_problem``.

The inputs of each tick are checked at the boundary (numbers of the right shapes, finite, ``q`` within
the joint limits, the reference rotation a rotation) in one compiled pass of well under a microsecond;
what fails is named in an :class:`~planner.errors.InputError` built only then.

A failed solve (infeasible, iteration limit, non-finite result) never gives NaN: with
``on_failure="fallback"`` (default) the command becomes the velocity of the box closest to zero,
a deceleration within the acceleration limits, and :attr:`DifferentialIK.last_fallback` says so; with
``on_failure="raise"`` a :class:`~planner.errors.QPSolveError` carrying the problem is raised.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
import pinocchio as pin
import qpsolvers

from planner.checks import ROTATION_TOLERANCE
from planner.errors import ConvergenceError, InputError, LimitError, QPSolveError

__all__ = ["LIMIT_TOLERANCE", "POSITION_MODES", "DifferentialIK", "IKGains", "StaticSolution"]

#: slack of the input checks of :meth:`DifferentialIK.step`: a ``q`` may exceed its position limits by
#: this much [rad] (as in :meth:`robots.Robot.check_configuration`), a ``v_prev`` its velocity limit by
#: this fraction (rounding only: a command of this IK never exceeds its box)
LIMIT_TOLERANCE = 1e-9

#: how the tool position is treated: follow the reference's position when it has one, else hold
#: ("auto"); always hold the start position ("hold"); follow ("follow", the reference must have a
#: position); or leave it free (orientation only, "free").
POSITION_MODES = ("auto", "hold", "follow", "free")

# indices into the float parameter vector handed to the compiled kernel
_W_O, _W_P, _W_Q, _K_O, _K_P, _K_Q, _DAMP, _LM, _DT, _TRACK_POS, _A_O, _A_P, _SD, _ST = range(14)
_NPAR = 14


@dataclass(frozen=True)
class IKGains:
    """Gains, weights and damping of the differential IK (all checked positive where stated).

    Attributes:
        orientation_gain: ``k_o`` [1/s], feedback on the attitude error.
        position_gain: ``k_p`` [1/s], feedback on the position error.
        posture_gain: ``k_q`` [1/s], pull toward the posture target.
        orientation_weight: ``w_o`` [(rad/s)^-2], weight of the orientation task.
        position_weight: ``w_p`` [(m/s)^-2], weight of the position task.
        posture_weight: ``w_q`` [(rad/s)^-2], weight of the posture term (small: remaining freedom).
        damping: constant Tikhonov damping [(rad/s)^-2].
        lm_damping: Levenberg-Marquardt damping per squared task error [(rad/s)^-2 per rad^2 or m^2].
        recovery_angular_acceleration: ``a_o`` [rad/s^2] of the square-root cap on the attitude
            feedback (how hard a large attitude error is closed).
        recovery_linear_acceleration: ``a_p`` [m/s^2], the same for the position feedback.
        singularity_damping: ``lambda_s`` [(rad/s)^-2], the extra damping at a singularity.
        singularity_threshold: ``w_0``, the manipulability below which it starts (see the module
            docstring).
    """

    orientation_gain: float = 50.0
    position_gain: float = 50.0
    posture_gain: float = 1.0
    orientation_weight: float = 1.0
    position_weight: float = 1.0
    posture_weight: float = 1e-6
    damping: float = 1e-8
    lm_damping: float = 1e-3
    recovery_angular_acceleration: float = 2.0
    recovery_linear_acceleration: float = 1.0
    singularity_damping: float = 1e-3
    singularity_threshold: float = 1e-2

    def __post_init__(self) -> None:
        for name in ("orientation_gain", "position_gain", "posture_gain", "orientation_weight",
                     "recovery_angular_acceleration", "recovery_linear_acceleration"):  # fmt: skip
            _check_positive(name, getattr(self, name))
        for name in ("position_weight", "posture_weight", "damping", "lm_damping", "singularity_damping",
                     "singularity_threshold"):  # fmt: skip
            _check_nonnegative(name, getattr(self, name))
        if self.posture_weight + self.damping <= 0.0:
            raise InputError(
                "posture_weight + damping must be positive (the QP needs a positive-definite cost "
                f"near singularities), got {self.posture_weight} + {self.damping}",
                item="damping",
            )


@dataclass(frozen=True)
class StaticSolution:
    """Result of :meth:`DifferentialIK.solve_static`.

    Attributes:
        q: the configuration reached [rad], ``(nq,)``.
        iterations: IK iterations performed.
        orientation_error: remaining attitude error [rad] (geodesic angle).
        position_error: remaining position error [m] (0 when the position is free).
        converged: whether both errors went below the tolerance.
        history: ``(orientation error, position error)`` before each iteration and at the end.
    """

    q: np.ndarray
    iterations: int
    orientation_error: float
    position_error: float
    converged: bool
    history: tuple[tuple[float, float], ...] = ()


def _check_positive(name: str, value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a positive number, got {value!r}", item=name) from None
    if not np.isfinite(x) or x <= 0.0:
        raise InputError(f"{name} must be finite and positive, got {value!r}", item=name)
    return x


def _check_nonnegative(name: str, value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a non-negative number, got {value!r}", item=name) from None
    if not np.isfinite(x) or x < 0.0:
        raise InputError(f"{name} must be finite and non-negative, got {value!r}", item=name)
    return x


# --------------------------------------------------------------------------------------------------
# the compiled kernel: cost and bounds of one tick, written into preallocated buffers
# --------------------------------------------------------------------------------------------------


@numba.njit(cache=True)
def _log3(M, out):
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
    u = np.empty(3)
    for j in range(3):
        u[j] = 0.5 * (M[i, j] + M[j, i]) / (one_c * ui) if j != i else ui
    if u[0] * wx + u[1] * wy + u[2] * wz < 0.0:
        for j in range(3):
            u[j] = -u[j]
    n = np.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    for j in range(3):
        out[j] = theta * u[j] / n
    return theta


@numba.njit(cache=True)
def _assemble(J, R, p, R_ref, w_ff, p_ref, v_ff, kr, drift, q, v_prev, q_post, lims, par, H, c, lb, ub,
              log_q, log_R, log_p, log_J, log_err, k):  # fmt: skip
    """Fill ``H, c, lb, ub`` for one tick and log ``q, R, p, J`` and the errors at index ``k``.

    The reference of the tick is row ``kr`` of ``R_ref`` ``(n, 3, 3)``, ``w_ff``, ``p_ref``, ``v_ff``
    ``(n, 3)``. ``drift = Jdot v_prev`` ``(6,)`` (linear, angular; world frame): the tool acceleration
    at zero joint acceleration. ``lims`` rows: position lower, position upper, velocity limit,
    acceleration limit (``inf`` disables the last two). ``log_err[k] = (orientation error angle
    [rad], position error [m])``.
    """
    nv = J.shape[1]
    w_o = par[_W_O]
    w_p = par[_W_P]
    w_q = par[_W_Q]
    dt = par[_DT]
    track_pos = par[_TRACK_POS] > 0.5
    # attitude error Log(R^T R_ref) in the tool frame, then in the world frame, and the task targets
    Rerr = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            Rerr[i, j] = R[0, i] * R_ref[kr, 0, j] + R[1, i] * R_ref[kr, 1, j] + R[2, i] * R_ref[kr, 2, j]
    e_body = np.empty(3)
    ang = _log3(Rerr, e_body)
    tw = np.empty(3)
    tp = np.empty(3)
    ew = np.empty(3)
    for i in range(3):
        ew[i] = R[i, 0] * e_body[0] + R[i, 1] * e_body[1] + R[i, 2] * e_body[2]
    e2 = ang * ang
    # feedback gain, capped by the square-root law: the closing speed k |e| never exceeds
    # sqrt(2 a |e|), the speed from which a deceleration a still stops at the target
    k_o = par[_K_O]
    if ang > 0.0 and k_o * k_o * ang > 2.0 * par[_A_O]:
        k_o = np.sqrt(2.0 * par[_A_O] / ang)
    for i in range(3):
        tw[i] = w_ff[kr, i] - 0.5 * dt * drift[3 + i] + k_o * ew[i]
    ep2 = 0.0
    for i in range(3):
        d = p_ref[kr, i] - p[i]
        ep2 += d * d
    dist = np.sqrt(ep2)
    k_p = par[_K_P]
    if dist > 0.0 and k_p * k_p * dist > 2.0 * par[_A_P]:
        k_p = np.sqrt(2.0 * par[_A_P] / dist)
    for i in range(3):
        tp[i] = v_ff[kr, i] - 0.5 * dt * drift[i] + k_p * (p_ref[kr, i] - p[i])
    lam = par[_DAMP] + par[_LM] * (e2 + (ep2 if track_pos else 0.0))
    # singularity-robust damping: grows as the manipulability of the task rows falls below a threshold
    r0 = 0 if track_pos else 3
    m = 6 - r0
    JJ = np.empty((m, m))
    for i in range(m):
        for j in range(i, m):
            s = 0.0
            for a in range(nv):
                s += J[r0 + i, a] * J[r0 + j, a]
            JJ[i, j] = s
            JJ[j, i] = s
    # det(JJ^T) as the squared product of the Cholesky pivots (JJ^T is positive semi-definite)
    det = 1.0
    for j in range(m):
        d = JJ[j, j]
        for t in range(j):
            d -= JJ[j, t] * JJ[j, t]
        if d <= 0.0:
            det = 0.0
            break
        det *= d
        r = np.sqrt(d)
        JJ[j, j] = r
        for i in range(j + 1, m):
            s = JJ[i, j]
            for t in range(j):
                s -= JJ[i, t] * JJ[j, t]
            JJ[i, j] = s / r
    w = np.sqrt(det)
    if w < par[_ST]:
        u = 1.0 - w / par[_ST]
        lam += par[_SD] * u * u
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
        c[a] = -g - w_q * par[_K_Q] * (q_post[a] - q[a])
    # boxes: acceleration, then velocity, then braking-aware position limits
    for a in range(nv):
        vmax = lims[2, a]
        amax = lims[3, a]
        da = amax * dt
        lo = v_prev[a] - da
        hi = v_prev[a] + da
        if lo < -vmax:
            lo = -vmax
        if hi > vmax:
            hi = vmax
        if lo > hi:  # v_prev beyond the velocity limit by more than one step of deceleration
            if v_prev[a] > 0.0:
                lo = v_prev[a] - da
            else:
                lo = v_prev[a] + da
            hi = lo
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
        lo2 = max(lo, p_lo)
        hi2 = min(hi, p_hi)
        if lo2 > hi2:  # the position box misses the reachable box: take its nearest end
            if p_hi < lo:
                lo2 = lo
                hi2 = lo
            else:
                lo2 = hi
                hi2 = hi
        lb[a] = lo2
        ub[a] = hi2
    # logging
    for a in range(q.shape[0]):
        log_q[k, a] = q[a]
    for i in range(3):
        log_p[k, i] = p[i]
        for j in range(3):
            log_R[k, i, j] = R[i, j]
    for i in range(6):
        for a in range(nv):
            log_J[k, i, a] = J[i, a]
    log_err[k, 0] = ang
    log_err[k, 1] = dist


@numba.njit(cache=True)
def _polish_box(H, c, lb, ub, x, y, out):
    """Exact solution of the box QP on the active set guessed from an approximate primal-dual pair.

    The active set follows OSQP's polishing rule: bound ``a`` is lower-active when
    ``x_a - lb_a < -y_a``, upper-active when ``ub_a - x_a < y_a``. The free variables then solve
    ``H_ff x_f = -(c_f + H_fa x_a)`` exactly. The result is written to ``out`` and True returned only
    if it satisfies the KKT conditions (primal bounds and dual signs, to 1e-9); otherwise ``out`` is
    left untouched and False returned.
    """
    n = lb.shape[0]
    state = np.zeros(n, dtype=np.int64)  # 0 free, -1 at lower, +1 at upper
    nf = 0
    for a in range(n):
        if lb[a] == ub[a] or x[a] - lb[a] < -y[a]:
            state[a] = -1
        elif ub[a] - x[a] < y[a]:
            state[a] = 1
        else:
            nf += 1
    z = np.empty(n)
    for a in range(n):
        z[a] = lb[a] if state[a] < 0 else (ub[a] if state[a] > 0 else 0.0)
    if nf > 0:
        free = np.empty(nf, dtype=np.int64)
        m = 0
        for a in range(n):
            if state[a] == 0:
                free[m] = a
                m += 1
        Hf = np.empty((nf, nf))
        rhs = np.empty(nf)
        for i in range(nf):
            a = free[i]
            s = -c[a]
            for b in range(n):
                if state[b] != 0:
                    s -= H[a, b] * z[b]
            rhs[i] = s
            for j in range(nf):
                Hf[i, j] = H[a, free[j]]
        xf = np.linalg.solve(Hf, rhs)
        for i in range(nf):
            z[free[i]] = xf[i]
    tol = 1e-9
    for a in range(n):
        if not np.isfinite(z[a]) or z[a] < lb[a] - tol or z[a] > ub[a] + tol:
            return False
        if state[a] != 0 and lb[a] != ub[a]:
            g = c[a]
            for b in range(n):
                g += H[a, b] * z[b]
            # at the lower bound the gradient must push down (g >= 0), at the upper bound up (g <= 0)
            if (state[a] < 0 and g < -tol) or (state[a] > 0 and g > tol):
                return False
    for a in range(n):
        out[a] = z[a]
    return True


@numba.njit(cache=True)
def _accept(x, lb, ub, out, k):
    """Copy the solution ``x`` clipped to ``[lb, ub]`` into ``out[k]``; False if ``x`` is not finite.

    On failure ``out[k]`` gets the fallback: the velocity of the box closest to zero.
    """
    n = lb.shape[0]
    ok = x.shape[0] == n
    if ok:
        for a in range(n):
            if not np.isfinite(x[a]):
                ok = False
                break
    for a in range(n):
        y = x[a] if ok else 0.0
        if y < lb[a]:
            y = lb[a]
        elif y > ub[a]:
            y = ub[a]
        out[k, a] = y
    return ok


@numba.njit(cache=True)
def _tick_ok(q, v_prev, R_ref, w_ff, p_ref, v_ff, lims, check_speed):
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


# --------------------------------------------------------------------------------------------------
# QP backends: solve min 1/2 x^T H x + c^T x s.t. lb <= x <= ub, return (x or None, status)
# --------------------------------------------------------------------------------------------------


class _OSQPBackend:
    """OSQP set up once, then updated in place each tick (cost matrix values, vectors) with warm start.

    Default settings: ``eps_rel = 1e-6`` (OSQP's default 1e-3 is as large as a whole 1 ms step of joint
    motion) and ``eps_abs = 1e-9``, so the relative test decides: the cost's scale can be tiny (a
    seven-joint arm holding its tool still is driven only by the 1e-6 posture weight, and with ``eps_abs =
    1e-6`` OSQP stopped at ``v = 0`` there); warm start on. Polishing is done here rather than by OSQP
    (``polish=True``, the default): OSQP 1.1's own polishing prints to stdout on every solve where no
    bound is active. The method is the same (exact solve on the active set read from OSQP's duals, kept
    only if it satisfies the KKT conditions), and for a box-constrained QP it returns the exact optimum.
    Override OSQP's settings with ``solver_options`` (plus ``polish=False`` to keep OSQP's iterate as is);
    a name OSQP does not know is an InputError listing the ones it does.

    After a failed solve (or :meth:`reset`) the next solve sets up a fresh workspace (about 0.2 ms, on
    failures only): OSQP refuses every later update once it was handed a matrix it could not factor, so
    keeping the old workspace would turn one bad tick into failures for good.
    """

    name = "osqp"
    defaults: dict[str, Any] = {  # noqa: RUF012
        "eps_abs": 1e-9,
        "eps_rel": 1e-6,
        "polishing": False,
        "warm_starting": True,
        "verbose": False,
        "max_iter": 4000,
    }

    def __init__(self, n: int, options: dict[str, Any]) -> None:
        import osqp
        from osqp.interface import SolverStatus

        options = dict(options)
        self.polish = bool(options.pop("polish", True))
        accepted = _osqp_setting_names()
        unknown = sorted(k for k in options if k not in accepted)
        if unknown:
            raise InputError(
                f"unknown OSQP setting(s) {', '.join(map(repr, unknown))} in solver_options; OSQP accepts: "
                f"{', '.join(sorted(accepted))}",
                item=f"solver_options[{unknown[0]!r}]",
            )
        self._osqp = osqp
        self._n = n
        rows, cols = np.triu_indices(n)
        order = np.lexsort((rows, cols))  # CSC order: by column, then row
        self._rows, self._cols = rows[order], cols[order]
        self._settings = {**self.defaults, **options}
        self._ok = (int(SolverStatus.OSQP_SOLVED), int(SolverStatus.OSQP_SOLVED_INACCURATE))
        self._x = np.zeros(n)
        self.polished = 0  # solves whose polished solution passed the KKT check
        self.rebuilds = 0  # workspaces set up again after a failed solve or a reset
        self._raw: Any = None
        self._setup(first=True)

    def _setup(self, *, first: bool = False) -> None:
        """Set up a fresh OSQP workspace (at construction, and after a failure or a reset)."""
        import scipy.sparse as sp

        n = self._n
        indptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])
        H0 = np.eye(n)
        P = sp.csc_matrix((H0[self._rows, self._cols], self._rows.astype(np.int64), indptr), shape=(n, n))
        A = sp.identity(n, format="csc")
        solver = self._osqp.OSQP()
        try:
            solver.setup(P, np.zeros(n), A, -np.ones(n), np.ones(n), **self._settings)
        except (TypeError, ValueError, AssertionError) as exc:  # a setting OSQP refuses (bad value)
            raise InputError(f"OSQP refused solver_options {self._settings}: {exc}",
                             item="solver_options") from None  # fmt: skip
        self._solver = solver
        self._stale = False
        # the compiled binding behind osqp.OSQP (same backend): calling it directly skips the wrapper's
        # per-call bookkeeping (derivative cache, info namespace); fall back to the public API if absent
        # (or if a caller switched the fast path off by setting ``_raw = None``)
        if first or self._raw is not None:
            raw = getattr(solver, "_solver", None)
            self._raw = raw if raw is not None and hasattr(raw, "update_data_vec") else None

    def reset(self) -> None:
        """Start over: the next solve sets up a fresh workspace (no warm start, no state of a failure)."""
        self._stale = True

    def solve(self, H, c, lb, ub):
        if self._stale:
            # a failed solve can leave the workspace unusable (a non-finite matrix makes OSQP refuse
            # every later update: "new KKT matrix is not quasidefinite"), so it is rebuilt first
            self._setup()
            self.rebuilds += 1
        px = H[self._rows, self._cols]
        raw = self._raw
        if raw is not None:
            if raw.update_data_mat(P_x=px, P_i=None, A_x=None, A_i=None):
                self._stale = True
                return None, "OSQP refused the cost matrix (not positive semi-definite or not finite)"
            raw.update_data_vec(q=c, l=lb, u=ub)
            raw.solve()
            status = int(raw.info.status_val)
            sol = raw.solution
            x, y = sol.x, sol.y
        else:
            try:
                self._solver.update(Px=px, q=c, l=lb, u=ub)
            except (ValueError, RuntimeError) as exc:
                self._stale = True
                return None, f"OSQP refused the update: {exc}"
            res = self._solver.solve(raise_error=False)
            status = int(res.info.status_val)
            x, y = res.x, res.y
        if status not in self._ok:
            self._stale = True
            return None, f"OSQP status {status}"
        if self.polish and _polish_box(H, c, lb, ub, x, y, self._x):
            self.polished += 1
            return self._x, "solved"
        return x, "solved"


def _osqp_setting_names() -> set[str]:
    """Names OSQP's ``setup`` accepts (its settings struct, plus the wrapper's own), and ``polish``."""
    import osqp

    ext = osqp.OSQP().ext
    names = {k for k in ext.OSQPSettings.__dict__ if not k.startswith("_")}
    return names | {"solver_type", "cg_preconditioner", "warm_start", "polish"}


class _DAQPBackend:
    """DAQP's reusable workspace (``daqp.Model``): variable bounds only, no constraint matrix."""

    name = "daqp"

    def __init__(self, n: int, options: dict[str, Any]) -> None:
        import daqp

        self._A = np.zeros((0, n))
        self._model = daqp.Model()
        self._model.setup(np.eye(n), np.zeros(n), self._A, np.ones(n), -np.ones(n))
        if options:
            known = self._model.settings
            unknown = sorted(k for k in options if k not in known)
            if unknown:
                raise InputError(
                    f"unknown DAQP setting(s) {', '.join(map(repr, unknown))} in solver_options; DAQP "
                    f"accepts: {', '.join(sorted(known))}",
                    item=f"solver_options[{unknown[0]!r}]",
                )
            self._model.settings = {**known, **options}

    def reset(self) -> None:
        """Nothing to forget: DAQP keeps no state between solves that a failure could spoil."""

    def solve(self, H, c, lb, ub):
        m = self._model
        m.update(H=H, f=c, bupper=ub, blower=lb)
        x, _, flag, _ = m.solve()
        if flag < 1:
            return None, f"exitflag {flag}"
        return x, "solved"


class _QuadprogBackend:
    """quadprog's Goldfarb-Idnani dual active set: bounds as ``C^T x >= b`` with ``C = [I, -I]``."""

    name = "quadprog"

    def __init__(self, n: int, options: dict[str, Any]) -> None:
        import quadprog

        if options:
            raise InputError("quadprog takes no solver_options", item="solver_options")
        self._solve = quadprog.solve_qp
        self._C = np.hstack([np.eye(n), -np.eye(n)])
        self._b = np.empty(2 * n)
        self._n = n

    def reset(self) -> None:
        """Nothing to forget: quadprog is stateless."""

    def solve(self, H, c, lb, ub):
        n = self._n
        b = self._b
        b[:n] = lb
        b[n:] = -ub
        try:
            x = self._solve(H, -c, self._C, b, 0)[0]
        except ValueError as exc:
            return None, str(exc)
        return x, "solved"


class _QpsolversBackend:
    """Any ``qpsolvers`` backend through ``qpsolvers.solve_problem`` (rebuilt each call).

    OSQP on this path gets ``eps_abs = 1e-9, eps_rel = 1e-6`` unless ``solver_options`` say otherwise
    (qpsolvers' defaults are looser than a 1 ms step of joint motion needs). The ``solver_options`` are
    passed to ``qpsolvers.solve_problem`` unchecked: the settings of these backends cannot be listed
    here, so a misspelt one either is ignored by the backend or makes every solve fail (reported as a
    failed solve, with the backend's message in :attr:`DifferentialIK.last_status`).
    """

    _defaults: dict[str, dict[str, Any]] = {"osqp": {"eps_abs": 1e-9, "eps_rel": 1e-6}}  # noqa: RUF012

    def __init__(self, name: str, n: int, options: dict[str, Any]) -> None:
        self.name = name
        self._options = {**self._defaults.get(name, {}), **options}

    def reset(self) -> None:
        """Nothing to forget: the problem is handed to ``qpsolvers`` afresh at each call."""

    def solve(self, H, c, lb, ub):
        import warnings

        from qpsolvers.warnings import SparseConversionWarning

        problem = qpsolvers.Problem(P=H.copy(), q=c.copy(), lb=lb.copy(), ub=ub.copy())
        with warnings.catch_warnings():
            # the dense P built for inspection, converted by qpsolvers for sparse backends; and
            # warnings that backends raise about their own future defaults
            warnings.simplefilter("ignore", SparseConversionWarning)
            warnings.simplefilter("ignore", PendingDeprecationWarning)
            try:
                sol = qpsolvers.solve_problem(problem, solver=self.name, **self._options)
            except Exception as exc:  # a backend failing in its own way: reported as a failed solve
                return None, f"{type(exc).__name__}: {exc}"
        if not sol.found or sol.x is None:
            return None, "not found"
        return sol.x, "solved"


_DIRECT = {"osqp": _OSQPBackend, "daqp": _DAQPBackend, "quadprog": _QuadprogBackend}


def make_backend(name: str, n: int, options: dict[str, Any] | None = None, *, direct: bool = True):
    """A QP backend for ``n`` variables; ``direct=False`` forces the generic ``qpsolvers`` path.

    Raises:
        InputError: ``name`` is not an installed ``qpsolvers`` backend (lists the installed ones).
    """
    key = str(name).lower()
    installed = list(qpsolvers.available_solvers)
    if key not in installed:
        raise InputError(
            f"unknown or uninstalled QP solver '{name}'; installed qpsolvers backends: "
            f"{', '.join(sorted(installed))}",
            item="solver",
        )
    opts = dict(options or {})
    if direct and key in _DIRECT:
        return _DIRECT[key](n, opts)
    return _QpsolversBackend(key, n, opts)


# --------------------------------------------------------------------------------------------------
# the IK object
# --------------------------------------------------------------------------------------------------


def _field(sample: Any, name: str) -> Any:
    value = getattr(sample, name, None)
    if value is None:
        return None
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"reference sample field '{name}' must be numbers, got {type(value).__name__} {value!r:.80}",
            item=f"sample.{name}",
        ) from None


def _as_numbers(value: Any, name: str) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be numbers, got {type(value).__name__} {value!r:.80}",
                         item=name) from None  # fmt: skip


_SAMPLE_FIELDS = ("rotation", "angular_velocity", "angular_acceleration", "position", "linear_velocity",
                  "linear_acceleration")  # fmt: skip


class DifferentialIK:
    """QP differential IK of one robot's tool frame (see the module docstring for the math).

    Args:
        robot: a :class:`robots.Robot` (or any object with ``model``, ``tool_frame``, ``q_home``,
            ``position_lower/upper``, ``velocity_limit``, ``acceleration_limit``, ``joint_names``).
        solver: a ``qpsolvers`` backend name (``"osqp"`` default; ``"daqp"``, ``"quadprog"``, ...).
        frame: tracked frame (default ``robot.tool_frame``).
        position: one of :data:`POSITION_MODES`.
        gains: an :class:`IKGains`; keyword overrides (``orientation_gain=...``) are applied on top.
        q_posture: posture target [rad] (default ``robot.q_home``).
        solver_options: passed to the backend (OSQP settings, DAQP settings, qpsolvers keywords).
            OSQP's and DAQP's names are checked (InputError listing the accepted ones); quadprog takes
            none; other backends (``direct=False`` or not built in) get them unchecked, as
            ``qpsolvers.solve_problem`` keywords: a name the backend does not know is ignored or fails
            every solve there, depending on the backend.
        on_failure: ``"fallback"`` (decelerate, recorded in :attr:`last_fallback`) or ``"raise"``.
        direct: call OSQP/DAQP/quadprog directly (default); False routes every solve through
            ``qpsolvers.solve_problem``.

    The object keeps solver state (OSQP's workspace and warm start) and the held position between
    calls of :meth:`step`; use one object per closed loop, and :meth:`reset` to start over.
    """

    def __init__(
        self,
        robot: Any,
        *,
        solver: str = "osqp",
        frame: str | None = None,
        position: str = "auto",
        gains: IKGains | None = None,
        q_posture: Any = None,
        solver_options: dict[str, Any] | None = None,
        on_failure: str = "fallback",
        direct: bool = True,
        **gain_overrides: float,
    ) -> None:
        self.robot = robot
        model = robot.model
        self.model = model
        self.data = model.createData()
        self.frame = robot.tool_frame if frame is None else str(frame)
        if not model.existFrame(self.frame):
            names = ", ".join(f.name for f in model.frames)
            raise InputError(
                f"unknown frame '{self.frame}' for robot '{getattr(robot, 'name', '?')}'; "
                f"its frames are: {names}",
                item="frame",
            )
        self.frame_id = int(model.getFrameId(self.frame))
        if position not in POSITION_MODES:
            raise InputError(
                f"position must be one of {', '.join(POSITION_MODES)}, got {position!r}", item="position"
            )
        self.position_mode = position
        if on_failure not in ("fallback", "raise"):
            raise InputError(f"on_failure must be 'fallback' or 'raise', got {on_failure!r}",
                             item="on_failure")
        self.on_failure = on_failure
        base = gains or IKGains()
        if gain_overrides:
            known = set(IKGains.__dataclass_fields__)
            unknown = sorted(set(gain_overrides) - known)
            if unknown:
                raise InputError(
                    f"unknown IK option(s) {', '.join(unknown)}; gains and weights are: "
                    f"{', '.join(sorted(known))}",
                    item=unknown[0],
                )
            base = IKGains(**{**base.__dict__, **gain_overrides})
        self.gains = base
        nv = int(model.nv)
        self.nv = nv
        self.nq = int(model.nq)
        self.q_posture = (
            np.array(robot.q_home, dtype=float)
            if q_posture is None
            else robot.check_configuration(q_posture, name="q_posture").copy()
        )
        self.solver = str(solver).lower()
        self.solver_options = dict(solver_options or {})
        self._backend = make_backend(self.solver, nv, self.solver_options, direct=direct)
        self._lims = np.vstack(
            [
                np.asarray(robot.position_lower, dtype=float),
                np.asarray(robot.position_upper, dtype=float),
                np.asarray(robot.velocity_limit, dtype=float),
                np.asarray(robot.acceleration_limit, dtype=float),
            ]
        )
        self._lims_static = self._lims.copy()
        self._lims_static[2:] = np.inf
        self._par = self._params(base, dt=1e-3)
        # preallocated buffers of one tick
        self._H = np.zeros((nv, nv))
        self._c = np.zeros(nv)
        self._lb = np.zeros(nv)
        self._ub = np.zeros(nv)
        self._v = np.zeros((1, nv))
        self._logq = np.zeros((1, self.nq))
        self._logR = np.zeros((1, 3, 3))
        self._logp = np.zeros((1, 3))
        self._logJ = np.zeros((1, 6, nv))
        self._logerr = np.zeros((1, 2))
        self._zero3 = np.zeros(3)
        self._zero_v = np.zeros(nv)
        self._hold: np.ndarray | None = None
        self.last_fallback = False
        self.last_status = ""

    # ----------------------------------------------------------------------------------------------
    def _params(self, g: IKGains, *, dt: float, track_pos: bool = True, posture_gain: float | None = None):
        par = np.zeros(_NPAR)
        par[_W_O] = g.orientation_weight
        par[_W_P] = g.position_weight
        par[_W_Q] = g.posture_weight
        par[_K_O] = g.orientation_gain
        par[_K_P] = g.position_gain
        par[_K_Q] = g.posture_gain if posture_gain is None else posture_gain
        par[_DAMP] = g.damping
        par[_LM] = g.lm_damping
        par[_DT] = dt
        par[_TRACK_POS] = 1.0 if track_pos else 0.0
        par[_A_O] = g.recovery_angular_acceleration
        par[_A_P] = g.recovery_linear_acceleration
        par[_SD] = g.singularity_damping
        par[_ST] = g.singularity_threshold
        return par

    def reset(self, hold_position: Any = None) -> None:
        """Start over: forget the held position (or set it [m], world frame), the fallback flag and the
        solver state (OSQP sets up a fresh workspace at the next solve, as a new object would)."""
        if hold_position is None:
            self._hold = None
        else:
            hold = _as_numbers(hold_position, "hold_position")
            if hold.shape != (3,) or not np.isfinite(hold).all():
                raise InputError(f"hold_position must be 3 finite numbers [m], got {hold.tolist()!r}",
                                 item="hold_position")  # fmt: skip
            self._hold = hold.copy()
        self._backend.reset()
        self.last_fallback = False
        self.last_status = ""

    @property
    def hold_position(self) -> np.ndarray | None:
        """The position [m] held when the reference has none (latched at the first step), or None."""
        return None if self._hold is None else self._hold.copy()

    def tool_pose(self, q: Any) -> tuple[np.ndarray, np.ndarray]:
        """Tool rotation (tool to world) ``(3, 3)`` and position [m] ``(3,)`` at configuration ``q``.

        ``q`` is not checked against the joint limits (the pose outside them is still defined).

        Raises:
            InputError: ``q`` is not ``nq`` finite numbers.
        """
        q = _as_numbers(q, "q")
        if q.shape != (self.nq,):
            raise InputError(f"q must have shape ({self.nq},), got {q.shape}", item="q")
        if not np.isfinite(q).all():
            self._raise_joint_value(q, "q")
        pin.framesForwardKinematics(self.model, self.data, q)
        M = self.data.oMf[self.frame_id]
        return np.array(M.rotation), np.array(M.translation)

    def _targets(self, sample: Any, dt: float, p_now: np.ndarray):
        """Reference quantities of one sample: R_ref, omega_ff, p_ref, v_ff, track_pos, and whether
        ``p_ref`` is the start position to latch as the held one (done once the tick passed its checks,
        so a refused tick latches nothing)."""
        R_ref = _field(sample, "rotation")
        omega = _field(sample, "angular_velocity")
        if R_ref is None or omega is None:
            raise InputError(
                "the reference sample must have 'rotation' (3, 3) and 'angular_velocity' (3,) "
                f"(world frame); got {type(sample).__name__}",
                item="reference",
            )
        alpha = _field(sample, "angular_acceleration")
        pos = _field(sample, "position")
        lv = _field(sample, "linear_velocity")
        la = _field(sample, "linear_acceleration")
        if (R_ref.shape != (3, 3) or omega.shape != (3,) or (alpha is not None and alpha.shape != (3,))
                or (pos is not None and pos.shape != (3,)) or (lv is not None and lv.shape != (3,))
                or (la is not None and la.shape != (3,))):  # fmt: skip
            for name, value in zip(_SAMPLE_FIELDS, (R_ref, omega, alpha, pos, lv, la), strict=True):
                want = (3, 3) if name == "rotation" else (3,)
                if value is not None and value.shape != want:
                    raise InputError(
                        f"reference sample field '{name}' must have shape {want}, got {value.shape}",
                        item=f"sample.{name}",
                    )
        w_ff = omega if alpha is None else omega + 0.5 * dt * alpha
        mode = self.position_mode
        if mode == "free":
            return R_ref, w_ff, p_now, self._zero3, False, False
        if mode == "follow" or (mode == "auto" and pos is not None):
            if pos is None:
                raise InputError(
                    "position='follow' needs a reference with 'position'; this one has none",
                    item="reference",
                )
            v_ff = self._zero3 if lv is None else (lv if la is None else lv + 0.5 * dt * la)
            return R_ref, w_ff, pos, v_ff, True, False
        # the start position to hold: latched by the caller once the tick's inputs passed the checks
        if self._hold is None:
            return R_ref, w_ff, p_now.copy(), self._zero3, True, True
        return R_ref, w_ff, self._hold, self._zero3, True, False

    def _assemble(self, q, v_prev, sample, dt, *, par=None, lims=None, check_speed=False, q_name="q"):
        q = _as_numbers(q, q_name)
        v_prev = _as_numbers(v_prev, "v_prev")
        if q.shape != (self.nq,) or v_prev.shape != (self.nv,):
            raise InputError(
                f"q must have shape ({self.nq},) and v_prev ({self.nv},), got {q.shape} and {v_prev.shape}",
                item="q" if q.shape != (self.nq,) else "v_prev",
            )
        dt = _check_positive("dt", dt)
        lims = self._lims if lims is None else lims
        J = pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, pin.LOCAL_WORLD_ALIGNED)
        M = self.data.oMf[self.frame_id]
        R = M.rotation
        p = M.translation
        R_ref, w_ff, p_ref, v_ff, track, latch = self._targets(sample, dt, p)
        if not _tick_ok(q, v_prev, R_ref, w_ff, p_ref, v_ff, lims, check_speed):
            self._raise_bad_tick(q, v_prev, sample, lims, check_speed, q_name)
        if latch:
            self._hold = p_ref
        if par is None:
            par = self._par
            par[_DT] = dt
            par[_TRACK_POS] = 1.0 if track else 0.0
        drift = self._drift(q, v_prev)
        _assemble(J, R, p, R_ref[None], w_ff[None], p_ref[None], v_ff[None], 0, drift, q, v_prev,
                  self.q_posture, lims, par, self._H, self._c, self._lb,
                  self._ub, self._logq, self._logR, self._logp, self._logJ, self._logerr, 0)  # fmt: skip
        return self._logerr[0]

    def _joint(self, i: int) -> str:
        names = getattr(self.robot, "joint_names", None)
        return f"joint '{names[i]}'" if names is not None and i < len(names) else f"joint {i}"

    def _raise_joint_value(self, x: np.ndarray, name: str, what: str = "a finite number") -> None:
        i = int(np.flatnonzero(~np.isfinite(x))[0])
        raise InputError(f"{name}[{i}] ({self._joint(i)}) is {x[i]}, expected {what}", item=self._joint(i))

    def _raise_bad_tick(self, q, v_prev, sample, lims, check_speed, q_name) -> None:
        """Raise the InputError naming what :func:`_tick_ok` refused (the slow path, on failure only)."""
        tol = LIMIT_TOLERANCE
        if not np.isfinite(q).all():
            self._raise_joint_value(q, q_name)
        out = np.flatnonzero((q < lims[0] - tol) | (q > lims[1] + tol))
        if out.size:
            i = int(out[0])
            raise LimitError(
                f"{q_name}[{i}] ({self._joint(i)}) = {q[i]:.6g} rad is outside its limits "
                f"[{lims[0, i]:.6g}, {lims[1, i]:.6g}] rad",
                item=self._joint(i), value=float(q[i]), lower=float(lims[0, i]), upper=float(lims[1, i]),
            )  # fmt: skip
        if not np.isfinite(v_prev).all():
            self._raise_joint_value(v_prev, "v_prev", "a finite number [rad/s]")
        fast = np.flatnonzero(np.abs(v_prev) > lims[2] * (1.0 + tol)) if check_speed else np.zeros(0, int)
        if fast.size:
            i = int(fast[0])
            raise LimitError(
                f"v_prev[{i}] ({self._joint(i)}) = {v_prev[i]:.6g} rad/s is beyond its velocity limit "
                f"{lims[2, i]:.6g} rad/s: v_prev must be the previous command of this IK, which never "
                "exceeds the limit (a measured velocity or one in other units?)",
                item=self._joint(i),
                value=float(v_prev[i]),
                lower=-float(lims[2, i]),
                upper=float(lims[2, i]),
            )
        for name in _SAMPLE_FIELDS:
            value = _field(sample, name)
            if value is not None and not np.isfinite(value).all():
                raise InputError(f"reference sample field '{name}' is not finite: {value.tolist()}",
                                 item=f"sample.{name}")  # fmt: skip
        if self._hold is not None and not np.isfinite(self._hold).all():
            raise InputError(f"the held position {self._hold.tolist()} is not finite", item="hold_position")
        R = _field(sample, "rotation")
        dev = float(np.abs(R.T @ R - np.eye(3)).max())
        raise InputError(
            f"reference sample field 'rotation' is not a rotation matrix: max |R^T R - I| = {dev:.3g} "
            f"(tolerance {ROTATION_TOLERANCE:g}), det = {np.linalg.det(R):.6g} (expected 1)",
            item="sample.rotation",
        )

    def _drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``Jdot v`` ``(6,)`` [m/s^2, rad/s^2], world frame: the tool's classical acceleration at zero
        joint acceleration (Pinocchio's ``getFrameClassicalAcceleration``, ``LOCAL_WORLD_ALIGNED``)."""
        pin.forwardKinematics(self.model, self.data, q, v, self._zero_v)
        return pin.getFrameClassicalAcceleration(self.model, self.data, self.frame_id,
                                                 pin.LOCAL_WORLD_ALIGNED).vector  # fmt: skip

    def build(self, q: Any, v_prev: Any, sample: Any, dt: float) -> qpsolvers.Problem:
        """The QP of one tick as a ``qpsolvers.Problem`` (``P, q, lb, ub``; copies, safe to keep).

        Args:
            q: configuration [rad], ``(nq,)``, within the joint position limits (to
                :data:`LIMIT_TOLERANCE`).
            v_prev: previous joint velocity command [rad/s], ``(nv,)``. Here it may exceed the velocity
                limit, to inspect the box of an overspeed joint (the maximal deceleration); :meth:`step`
                refuses that.
            sample: reference sample (``rotation``, ``angular_velocity`` world; optional
                ``angular_acceleration``, ``position``, ``linear_velocity``, ``linear_acceleration``).
            dt: time step [s].

        Raises:
            InputError: an argument that is not numbers, of the wrong shape or not finite, a rotation
                that is not one (names the field, expected vs got); :class:`~planner.errors.LimitError`
                for ``q`` outside the joint limits (names the joint and its bounds).
        """
        self._assemble(q, v_prev, sample, dt)
        return qpsolvers.Problem(P=self._H.copy(), q=self._c.copy(), lb=self._lb.copy(), ub=self._ub.copy())

    def step(self, q: Any, v_prev: Any, sample: Any, dt: float) -> np.ndarray:
        """Joint velocity command [rad/s] ``(nv,)`` for one tick (arguments as in :meth:`build`).

        The result always lies in the constraint box. A failed solve gives the fallback (see the
        module docstring) and sets :attr:`last_fallback`, or raises :class:`QPSolveError`; either way the
        next step starts from a fresh solver state, so one bad tick does not spoil the later ones.

        The inputs are checked as in :meth:`build` (a few hundred nanoseconds; the message is built
        only on failure), and ``v_prev`` must also lie within the velocity limits: a previous command
        of this IK never exceeds them, so a faster ``v_prev`` (a measured velocity, or other units) is
        refused with a :class:`~planner.errors.LimitError` naming the joint rather than decelerated from.
        """
        self._assemble(q, v_prev, sample, dt, check_speed=True)
        return self._solve_current().copy()

    def _solve_current(self) -> np.ndarray:
        x, status = self._backend.solve(self._H, self._c, self._lb, self._ub)
        self.last_status = status
        x = self._zero_v if x is None else np.asarray(x, dtype=float)
        ok = _accept(x, self._lb, self._ub, self._v, 0) and status == "solved"
        self.last_fallback = not ok
        if not ok:
            self._backend.reset()  # the next solve starts from a fresh workspace
        if not ok and self.on_failure == "raise":
            raise QPSolveError(
                f"QP solver '{self.solver}' failed: {status}",
                problem=qpsolvers.Problem(P=self._H.copy(), q=self._c.copy(), lb=self._lb.copy(),
                                          ub=self._ub.copy()),
                solver=self.solver,
                status=status,
            )
        return self._v[0]

    def solve_static(
        self,
        q_start: Any,
        sample: Any,
        *,
        tol: float = 1e-10,
        max_iterations: int = 200,
        raise_on_failure: bool = False,
    ) -> StaticSolution:
        """Run the same IK as a damped Gauss-Newton iteration toward a fixed pose until converged.

        Each iteration is one QP with unit gain over a unit step (``k dt = 1``, a full Newton step),
        zero feed-forward, joint position limits only, and no pull toward the posture (the posture
        weight stays as damping). The held position (position mode "hold") is the start position.

        Args:
            q_start: start configuration [rad].
            sample: the target (``rotation``; ``position`` where followed).
            tol: convergence threshold on both the attitude error [rad] and position error [m].
            max_iterations: iteration cap, a whole number >= 0.
            raise_on_failure: raise :class:`ConvergenceError` instead of returning ``converged=False``.

        Raises:
            InputError: bad ``q_start`` (names the joint; :class:`~planner.errors.LimitError` outside
                the limits), ``tol`` or ``max_iterations``, or a target as refused by :meth:`build`.
        """
        q = self.robot.check_configuration(q_start, name="q_start").copy()
        _check_positive("tol", tol)
        if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)) or (
                max_iterations < 0):  # fmt: skip
            raise InputError(f"max_iterations must be a whole number >= 0, got {max_iterations!r}",
                             item="max_iterations")  # fmt: skip
        static = _StaticSample(sample)
        g = self.gains
        par = self._params(g, dt=1.0, posture_gain=0.0)
        par[_K_O] = 1.0
        par[_K_P] = 1.0
        par[_A_O] = par[_A_P] = np.inf  # full Newton steps: no square-root cap
        zero = np.zeros(self.nv)
        track = self.position_mode != "free"
        par[_TRACK_POS] = 1.0 if track else 0.0
        history: list[tuple[float, float]] = []
        for it in range(max_iterations + 1):
            e = self._assemble(q, zero, static, 1.0, par=par, lims=self._lims_static, q_name="q_start")
            err = (float(e[0]), float(e[1]) if track else 0.0)
            history.append(err)
            if err[0] <= tol and err[1] <= tol:
                return StaticSolution(q, it, err[0], err[1], True, tuple(history))
            if it == max_iterations:
                break
            v = self._solve_current()
            q = pin.integrate(self.model, q, v)
        if raise_on_failure:
            raise ConvergenceError(
                f"static IK did not converge in {max_iterations} iterations: attitude error "
                f"{err[0]:.3g} rad, position error {err[1]:.3g} m (target out of reach?)",
                iterations=max_iterations,
                residual=max(err),
            )
        return StaticSolution(q, max_iterations, err[0], err[1], False, tuple(history))


class _StaticSample:
    """A reference sample frozen in place: same pose, zero rates."""

    def __init__(self, sample: Any) -> None:
        self.rotation = _field(sample, "rotation")
        self.angular_velocity = np.zeros(3)
        self.position = _field(sample, "position")
        self.linear_velocity = None if self.position is None else np.zeros(3)
