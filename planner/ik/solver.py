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

Constraints (the default limits) are boxes on ``v``, intersected in a fixed order of priority so that
the box is never empty:

1. acceleration: ``|v - v_prev| <= a_max dt``;
2. velocity: ``|v| <= v_max`` (if ``v_prev`` is so far outside that the two do not meet, the box
   becomes the maximal deceleration ``v_prev -/+ a_max dt``);
3. position over the step, braking-aware: ``v <= -a dt + sqrt((a dt)^2 + 2 a (q_max - q))``, the
   fastest speed from which the joint can still stop before its limit with deceleration ``a_max``
   (and symmetrically for the lower limit). This never exceeds ``(q_max - q)/dt``, so
   ``q + v dt <= q_max``; where it does not meet the box from 1-2, the velocity closest to it is used
   (again a deceleration within the acceleration limit).

The terms are composed from task objects (:mod:`planner.ik.tasks`: orientation, position, posture,
with their weights and gains) and limit objects (:mod:`planner.ik.limits`: the three boxes above, and
general linear inequality rows ``G v <= h`` such as collision limits), and fused into one compiled call
per tick (:mod:`planner.ik._kernels`).

The QP is built separately from being solved: :meth:`DifferentialIK.build` returns a
``qpsolvers.Problem`` to inspect or replay; :meth:`DifferentialIK.step` builds and solves. The default
solver, ``"box"``, solves the box QP exactly inside the same compiled call as the assembly: a primal
active-set method warm-started from the previous tick's active set, whose result is accepted only
with a KKT certificate (on the tracking benchmark no bound is active on most ticks and the solve is
one Cholesky factorisation of the ``nv x nv`` cost). It is the default because it is exact (OSQP's
iterate needs a polish to be) and close to the floor of the Pinocchio calls themselves. A tick with
general rows first gets the same compiled box solve: when its solution meets the rows (``G x <= h``,
exactly) it is also the solution with them (the QP is strictly convex, and the box's minimiser lies in
the smaller feasible set), as on the tracking demo's ticks, whose collision rows are active but do not
bind. A tick whose rows bind is solved by DAQP (exact, dual active set). Named backends: OSQP is set
up once and updated in place with warm start between ticks; DAQP and quadprog are called directly; any
other ``qpsolvers`` backend goes through ``qpsolvers.solve_problem``.

The inputs of each tick are checked at the boundary (numbers of the right shapes, finite, ``q`` within
the joint limits, the reference rotation a rotation) in one compiled pass of well under a microsecond;
what fails is named in an :class:`~planner.errors.InputError` built only then.

A failed solve (infeasible, iteration limit, non-finite result) never gives NaN: with
``on_failure="fallback"`` (default) the command becomes the velocity of the box closest to zero,
a deceleration within the acceleration limits, and :attr:`DifferentialIK.last_fallback` says so; with
``on_failure="raise"`` a :class:`~planner.errors.QPSolveError` carrying the problem is raised.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from planner import _numba_cache
from planner.checks import ROTATION_TOLERANCE
from planner.errors import ConvergenceError, InputError, LimitError, QPSolveError
from planner.ik import _kernels as K
from planner.ik._kernels import LIMIT_TOLERANCE
from planner.ik.backends import BOX, general_default, make_backend, solve_with_rows
from planner.ik.limits import AccelerationLimit, ConfigurationLimit, VelocityLimit
from planner.ik.options import check_solver_options
from planner.ik.settings import POSITION_MODES, IKGains, _check_positive
from planner.ik.tasks import FrameTask, OrientationTask, PositionTask, PostureTask

if TYPE_CHECKING:  # imported where a Problem is built: qpsolvers costs about 0.8 s to import
    import qpsolvers

__all__ = ["LIMIT_TOLERANCE", "NEW_RUN_JUMP", "POSITION_MODES", "Binding", "DifferentialIK", "IKGains",
           "StaticSolution", "make_backend"]  # fmt: skip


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
_SOURCES = {K.SRC_ACCELERATION: "acceleration", K.SRC_VELOCITY: "velocity", K.SRC_POSITION: "position"}
#: a step whose ``q`` is further than this [rad] from where the previous step's command led starts a
#: new run (see :meth:`DifferentialIK.step`)
NEW_RUN_JUMP = 0.05


@dataclass(frozen=True)
class Binding:
    """What bound one tick's command (from the solver's active set), returned by ``step(explain=True)``.

    Attributes:
        joints: ``(joint name, limit, side)`` for each joint at a bound of its box: ``limit`` is
            ``"acceleration"``, ``"velocity"`` or ``"position"`` (the box limit that set that bound),
            ``side`` ``"lower"`` or ``"upper"``.
        rows: ``(limit name, row index)`` of each general inequality row at equality (to 1e-9).
        task_residuals: ``{"orientation": |J_omega v - omega*| [rad/s], "position": |J_p v - pdot*|
            [m/s]}`` (position absent when free): how far the command falls short of each task's
            target rate (about 0 when nothing binds).
        fallback: whether the solve failed and the command is the fallback.
    """

    joints: tuple[tuple[str, str, str], ...]
    rows: tuple[tuple[str, int], ...]
    task_residuals: dict[str, float]
    fallback: bool


def decode_binding(code: float, nv: int) -> list[tuple[int, int]]:
    """``(joint index, source)`` pairs of a binding record (2 bits per joint; source ``SRC_*``)."""
    c = int(code)
    return [(a, (c >> (2 * a)) & 3) for a in range(min(nv, K.BINDING_MAX_JOINTS)) if (c >> (2 * a)) & 3]


class DifferentialIK:
    """QP differential IK of one robot (see the module docstring for the math), composed of tasks
    (:mod:`planner.ik.tasks`) and limits (:mod:`planner.ik.limits`).

    Args:
        robot: a :class:`robots.Robot` (or any object with ``model``, ``tool_frame``, ``q_home``,
            ``position_lower/upper``, ``velocity_limit``, ``acceleration_limit``, ``joint_names``).
        tasks: task objects (:class:`~planner.ik.tasks.OrientationTask`, ``PositionTask``,
            ``PostureTask``, ``FrameTask``); None: an orientation task, a position task (unless
            ``position="free"``) and a posture task, with the numbers of ``gains``. When given, the
            tasks' weights and gains replace those of ``gains`` (damping stays there), the position
            mode is the position task's ``target`` ("free" without one), and an orientation task is
            required. All frame tasks act on one frame (the fused kernel tracks one frame).
        limits: limit objects: any of ``ConfigurationLimit``, ``VelocityLimit``,
            ``AccelerationLimit`` (each at most once; one left out is not applied) and any number of
            general limits (the ``constraint`` protocol of :mod:`planner.ik.limits`); None: the three
            box limits with the robot's numbers.
        solver: ``"box"`` (default: the compiled exact box-QP active-set solver, one compiled call per
            tick; a tick with general rows that its box solution violates goes to DAQP, or OSQP
            without the ``[solvers]`` extra) or a
            ``qpsolvers`` backend name (``"osqp"``, ``"daqp"``, ``"quadprog"``, ...), used for every
            tick.
        frame: tracked frame (default ``robot.tool_frame``).
        position: one of :data:`POSITION_MODES` (without ``tasks``).
        gains: an :class:`IKGains`; keyword overrides (``orientation_gain=...``) are applied on top.
        q_posture: posture target [rad] (default ``robot.q_home``).
        solver_options: passed to the backend (OSQP settings, DAQP settings, qpsolvers keywords; for
            ``"box"`` only ``max_iter``, the active-set iteration cap, default ``10 nv + 10``).
            OSQP's and DAQP's names are checked (InputError listing the accepted ones); quadprog takes
            none; other backends (``direct=False`` or not built in) get them unchecked, as
            ``qpsolvers.solve_problem`` keywords.
        on_failure: ``"fallback"`` (decelerate, recorded in :attr:`last_fallback`) or ``"raise"``.
        direct: call OSQP/DAQP/quadprog directly (default); False routes every solve through
            ``qpsolvers.solve_problem``.

    State between calls of :meth:`step`: the solver's warm start and the held position, both tied to
    one run; a step that does not continue the previous one starts a new run (see :meth:`step`), and
    :meth:`reset` starts one explicitly. :func:`~planner.validation.tracking.track` uses its own object.
    """

    def __init__(
        self,
        robot: Any,
        *,
        tasks: Any = None,
        limits: Any = None,
        solver: str = BOX,
        frame: str | None = None,
        position: str = "auto",
        gains: IKGains | None = None,
        q_posture: Any = None,
        solver_options: dict[str, Any] | None = None,
        on_failure: str = "fallback",
        direct: bool = True,
        **gain_overrides: float,
    ) -> None:
        _numba_cache.announce("IK", K.IK_KERNELS, K.IK_COMPILE_SECONDS)
        self.robot = robot
        model = robot.model
        self.model = model
        self.data = model.createData()
        if position not in POSITION_MODES:
            raise InputError(
                f"position must be one of {', '.join(POSITION_MODES)}, got {position!r}", item="position"
            )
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
        self.nv = nv = int(model.nv)
        self.nq = nq = int(model.nq)
        self.tasks, self.gains, self.position_mode, task_frame, task_posture = _resolve_tasks(
            tasks, base, position, q_posture)
        self.frame = robot.tool_frame if (frame if task_frame is None else task_frame) is None else str(
            frame if task_frame is None else task_frame)  # fmt: skip
        if not model.existFrame(self.frame):
            names = ", ".join(f.name for f in model.frames)
            raise InputError(
                f"unknown frame '{self.frame}' for robot '{getattr(robot, 'name', '?')}'; "
                f"its frames are: {names}",
                item="frame",
            )
        self.frame_id = int(model.getFrameId(self.frame))
        self.q_posture = (
            np.array(robot.q_home, dtype=float)
            if task_posture is None
            else robot.check_configuration(task_posture, name="q_posture").copy()
        )
        self.limits, self._general, lims = _resolve_limits(limits, robot, nv)
        self.solver = str(solver).lower()
        self.solver_options = check_solver_options(solver_options)
        self._maxit = 10 * nv + 10
        if self.solver == BOX:
            self._maxit = _box_options(self.solver_options, nv)
            self._backend: Any = None
            self._general_backend: Any = make_backend(general_default(), nv) if self._general else None
        else:
            self._backend = make_backend(self.solver, nv, self.solver_options, direct=direct)
            self._general_backend = self._backend
        # vector-space joints only (nq == nv, e.g. revolute joints with limits): q + v dt is exact and
        # integrated in the kernel; other models go through pinocchio.integrate
        self.euclidean = nq == nv
        self._lay = K.layout(1, nq, nv)
        self._buf = np.zeros(int(self._lay[K.O_END]))
        self._init_buffer(self._buf, self._lay, lims, self.q_posture)
        self._lims = self._view(K.O_LIMS, (4, nv))
        self._par = self._view(K.O_PAR, (K.NPAR,))
        self._H = self._view(K.O_H, (nv, nv))
        self._c, self._lb, self._ub = (self._view(o, (nv,)) for o in (K.O_C, K.O_LB, K.O_UB))
        self._x = self._view(K.O_X, (nv,))
        self._st = self._view(K.O_STATE, (nv,))
        self._q = self._view(K.O_Q, (nq,))
        self._vprev = self._view(K.O_VPREV, (nv,))
        self._cmd = self._view(K.O_CMD, (nv,))
        self._lims_static = lims.copy()
        self._lims_static[2:] = np.inf
        self._zero3 = np.zeros(3)
        self._zero_v = np.zeros(nv)
        self._J = np.zeros((6, nv))
        self._hold: np.ndarray | None = None
        self._last: tuple[np.ndarray, np.ndarray, float] | None = None  # q, command, dt of the last step
        self._rows: tuple[np.ndarray, np.ndarray, list[tuple[str, int]]] | None = None
        self.last_fallback = False
        self.last_status = ""
        self.rows_relaxed = 0

    # ---------------------------------------------------------------------------------- buffers
    def _view(self, slot: int, shape: tuple[int, ...], buf: np.ndarray | None = None,
              lay: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
        buf = self._buf if buf is None else buf
        lay = self._lay if lay is None else lay
        o = int(lay[slot])
        return buf[o : o + math.prod(shape)].reshape(shape)

    def _init_buffer(self, buf: np.ndarray, lay: np.ndarray, lims: np.ndarray, q_post: np.ndarray,
                     *, dt: float = 1e-3, track_pos: bool | None = None) -> None:  # fmt: skip
        """Write the constants of a run into a (fresh) buffer."""
        nv = self.nv
        self._view(K.O_LIMS, (4, nv), buf, lay)[:] = lims
        self._view(K.O_QPOST, (self.nq,), buf, lay)[:] = q_post
        self._view(K.O_PAR, (K.NPAR,), buf, lay)[:] = self._params(
            self.gains, dt=dt, track_pos=self.position_mode != "free" if track_pos is None else track_pos)

    def _params(self, g: IKGains, *, dt: float, track_pos: bool = True, posture_gain: float | None = None):
        par = np.zeros(K.NPAR)
        par[K.P_WO] = g.orientation_weight
        par[K.P_WP] = g.position_weight
        par[K.P_WQ] = g.posture_weight
        par[K.P_KO] = g.orientation_gain
        par[K.P_KP] = g.position_gain
        par[K.P_KQ] = g.posture_gain if posture_gain is None else posture_gain
        par[K.P_DAMP] = g.damping
        par[K.P_LM] = g.lm_damping
        par[K.P_DT] = dt
        par[K.P_TRACKPOS] = 1.0 if track_pos else 0.0
        par[K.P_AO] = g.recovery_angular_acceleration
        par[K.P_AP] = g.recovery_linear_acceleration
        par[K.P_SD] = g.singularity_damping
        par[K.P_ST] = g.singularity_threshold
        par[K.P_MAXIT] = self._maxit
        return par

    def position_weight(self, held: bool) -> float:
        """``w_p`` [(m/s)^-2] of a followed position, times ``hold_priority`` for a held one."""
        return self.gains.position_weight * (self.gains.hold_priority if held else 1.0)

    @property
    def _logerr(self) -> np.ndarray:
        """``[[attitude error [rad], position error [m]]]`` of the last assembled tick."""
        b, lay = self._buf, self._lay
        return np.array([[b[lay[K.O_OE]], b[lay[K.O_PE]]]])

    def reset(self, hold_position: Any = None) -> None:
        """Start a new run: forget the held position (or set it [m], world frame), the warm start, the
        fallback flag and the solver state (OSQP sets up a fresh workspace at the next solve, as a new
        object would)."""
        if hold_position is None:
            self._hold = None
        else:
            hold = _as_numbers(hold_position, "hold_position")
            if hold.shape != (3,) or not np.isfinite(hold).all():
                raise InputError(f"hold_position must be 3 finite numbers [m], got {hold.tolist()!r}",
                                 item="hold_position")  # fmt: skip
            self._hold = hold.copy()
        self._new_run()

    def _new_run(self) -> None:
        self._st[:] = 0.0
        self._last = None
        for backend in (self._backend, self._general_backend):
            if backend is not None:
                backend.reset()
        self.last_fallback = False
        self.last_status = ""
        #: ticks of this run whose general rows were infeasible and solved with a slack
        self.rows_relaxed = 0

    @property
    def hold_position(self) -> np.ndarray | None:
        """The position [m] held when the reference has none (latched at a run's first step), or None."""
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

    # ---------------------------------------------------------------------------------- one tick
    def kinematics(self, q: np.ndarray, v_prev: np.ndarray):
        """The tick's Pinocchio calls at ``q`` [rad]: frame Jacobian ``J`` ``(6, nv)``
        (``LOCAL_WORLD_ALIGNED``), placement ``T`` ``(4, 4)`` and drift ``Jdot v_prev`` ``(6,)``
        [m/s^2, rad/s^2] (the frame's classical acceleration at zero joint acceleration).

        One forward pass with velocity, the joint Jacobians, the frame placement (all frames when a
        general limit is present, as its protocol promises) and the frame Jacobian: the floor of
        ``benchmarks/bench_ik.py``."""
        model, data, fid = self.model, self.data, self.frame_id
        pin.forwardKinematics(model, data, q, v_prev, self._zero_v)
        pin.computeJointJacobians(model, data)
        if self._general:
            pin.updateFramePlacements(model, data)
            M = data.oMf[fid]
        else:
            M = pin.updateFramePlacement(model, data, fid)
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        drift = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector
        return J, M.homogeneous, drift

    def general_rows(self, q: np.ndarray, v_prev: np.ndarray, dt: float):
        """The stacked rows ``(G, h)`` of the general limits for this tick (after :meth:`kinematics`),
        and the ``(limit name, row)`` of each; None when no row is active."""
        Gs, hs, names = [], [], []
        for lim in self._general:
            out = lim.constraint(self.model, self.data, q, v_prev, dt)
            if out is None:
                continue
            G = np.asarray(out[0], dtype=float)
            h = np.asarray(out[1], dtype=float)
            if G.ndim != 2 or G.shape[1] != self.nv or h.shape != (G.shape[0],):
                raise InputError(f"limit '{lim.name}' returned G {G.shape} and h {h.shape}; expected "
                                 f"(m, {self.nv}) and (m,)", item=str(lim.name))  # fmt: skip
            # a finite sum means finite entries (an inf or a NaN would make it non-finite); a sum that
            # overflows gets the entry-wise test
            if not math.isfinite(G.sum() + h.sum()) and not (np.isfinite(G).all() and np.isfinite(h).all()):
                raise InputError(f"limit '{lim.name}' returned non-finite rows", item=str(lim.name))
            Gs.append(G)
            hs.append(h)
            name = str(lim.name)
            names += [(name, i) for i in range(G.shape[0])]
        if not Gs:
            return None
        if len(Gs) == 1:  # the usual tick: one limit with rows (copied, as the stacking does)
            return np.array(Gs[0], order="C"), hs[0].copy(), names
        return np.ascontiguousarray(np.vstack(Gs)), np.concatenate(hs), names

    def _targets(self, sample: Any, dt: float, p_now: np.ndarray):
        """Reference quantities of one sample: R_ref, omega_ff, p_ref, v_ff, track_pos, whether
        ``p_ref`` is the start position to latch as the held one (done once the tick passed its checks,
        so a refused tick latches nothing), and whether the position is held."""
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
            return R_ref, w_ff, p_now, self._zero3, False, False, False
        if mode == "follow" or (mode == "auto" and pos is not None):
            if pos is None:
                raise InputError(
                    "position='follow' needs a reference with 'position'; this one has none",
                    item="reference",
                )
            v_ff = self._zero3 if lv is None else (lv if la is None else lv + 0.5 * dt * la)
            return R_ref, w_ff, pos, v_ff, True, False, False
        # the start position to hold: latched by the caller once the tick's inputs passed the checks
        if self._hold is None:
            return R_ref, w_ff, p_now.copy(), self._zero3, True, True, True
        return R_ref, w_ff, self._hold, self._zero3, True, False, True

    def _prepare(self, q, v_prev, sample, dt, *, check_speed=False, q_name="q", static=False):
        """Check one tick's inputs, run its kinematics and write it into the one-tick buffer (or the
        static one); returns ``(q, v_prev, dt, J, T, drift)``."""
        q = _as_numbers(q, q_name)
        v_prev = _as_numbers(v_prev, "v_prev")
        if q.shape != (self.nq,) or v_prev.shape != (self.nv,):
            raise InputError(
                f"q must have shape ({self.nq},) and v_prev ({self.nv},), got {q.shape} and {v_prev.shape}",
                item="q" if q.shape != (self.nq,) else "v_prev",
            )
        dt = _check_positive("dt", dt)
        buf, lay = (self._sbuf, self._slay) if static else (self._buf, self._lay)
        lims = self._view(K.O_LIMS, (4, self.nv), buf, lay)
        if not (np.isfinite(q).all() and np.isfinite(v_prev).all()):
            self._raise_bad_tick(q, v_prev, sample, lims, check_speed, q_name)
        # every array the kernels see is a writable C-contiguous float64 view of the buffer (read-only
        # inputs, e.g. a robot's q_home or a trajectory's samples, would compile a second signature)
        qb = self._view(K.O_Q, (self.nq,), buf, lay)
        vb = self._view(K.O_VPREV, (self.nv,), buf, lay)
        qb[:] = q
        vb[:] = v_prev
        J, T, drift = self.kinematics(qb, vb)
        R_ref, w_ff, p_ref, v_ff, track, latch, held = self._targets(sample, dt, T[:3, 3])
        refs = [self._view(s, sh, buf, lay) for s, sh in ((K.O_RREF, (3, 3)), (K.O_WFF, (3,)),
                                                           (K.O_PREF, (3,)), (K.O_VFF, (3,)))]  # fmt: skip
        for view, value in zip(refs, (R_ref, w_ff, p_ref, v_ff), strict=True):
            view[:] = value
        if not K.tick_ok(qb, vb, *refs, lims, check_speed):
            self._raise_bad_tick(q, v_prev, sample, lims, check_speed, q_name)
        if latch:
            self._hold = np.array(p_ref)
        par = self._view(K.O_PAR, (K.NPAR,), buf, lay)
        par[K.P_WP] = self.position_weight(held)
        if not static:
            par[K.P_DT] = dt
            par[K.P_TRACKPOS] = 1.0 if track else 0.0
        self._J = J
        return qb.copy(), vb.copy(), dt, J, T, drift

    def _run_tick(self, buf, lay, J, T, drift, q, rows=None, mode=None) -> bool:
        """Assemble and solve the prepared tick; True if solved (else the fallback was recorded)."""
        par = self._view(K.O_PAR, (K.NPAR,), buf, lay)
        par[K.P_INTEG] = 0.0
        if rows is None and self.solver == BOX:
            par[K.P_MODE] = K.MODE_BOX if mode is None else mode
            ok = K.tick(buf, lay, 0, J, T, drift, q) == 0
            self.last_status = "solved" if ok else "box QP: no KKT point within the iteration cap"
            return ok
        if mode is None:
            par[K.P_MODE] = K.MODE_ASSEMBLE
            K.tick(buf, lay, 0, J, T, drift, q)
        return self._solve_backend(buf, lay, J, T, drift, q, rows)

    def _backend_views(self, buf: np.ndarray, lay: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(H, c, lb, ub, x, par)``: the views of a buffer a backend solve reads and writes."""
        nv = self.nv
        return (self._view(K.O_H, (nv, nv), buf, lay),
                *(self._view(o, (nv,), buf, lay) for o in (K.O_C, K.O_LB, K.O_UB, K.O_X)),
                self._view(K.O_PAR, (K.NPAR,), buf, lay))  # fmt: skip

    def _solve_backend(self, buf, lay, J, T, drift, q, rows, k: int = 0, views=None,
                       try_box: bool = True) -> bool:  # fmt: skip
        """Solve the assembled tick ``k`` with the backend (the general one when ``rows``), then let
        the kernel accept the result (or record the fallback). ``try_box=False``: the caller already
        found that the box solution violates the rows, so it is not solved again."""
        H, c, lb, ub, x, par = self._backend_views(buf, lay) if views is None else views
        if rows is not None and self.solver == BOX and try_box and self._box_meets_rows(
                buf, lay, J, T, drift, q, rows, k, x, par):  # fmt: skip
            par[K.P_MODE] = K.MODE_ACCEPT
            ok = K.tick(buf, lay, k, J, T, drift, q) == 0
            self.last_status = "solved" if ok else "non-finite solution"
            return ok
        backend = self._backend if rows is None else self._general_backend
        if rows is None:
            xs, status = backend.solve(H, c, lb, ub)
        else:
            xs, status = backend.solve(H, c, lb, ub, rows[0], rows[1])
            if xs is None or status != "solved":
                # infeasible rows (a collision pair inside its safety distance while the acceleration
                # box forbids leaving it at once): relax them by one heavily weighted slack and count it
                xs, relaxed = solve_with_rows(H, c, lb, ub, rows[0], rows[1])
                if xs is not None:
                    status = "solved"
                    self.rows_relaxed += int(relaxed)
        ok = xs is not None and status == "solved" and len(xs) == self.nv
        if ok:
            x[:] = xs
        else:
            x[:] = np.nan
        par[K.P_MODE] = K.MODE_ACCEPT
        ok = K.tick(buf, lay, k, J, T, drift, q) == 0 and ok
        if not ok:
            self.last_status = status if status != "solved" else "non-finite solution"
            backend.reset()  # the next solve starts from a fresh workspace
        else:
            self.last_status = status
        return ok

    @staticmethod
    def _box_meets_rows(buf, lay, J, T, drift, q, rows, k: int, x: np.ndarray, par: np.ndarray) -> bool:
        """Solve the assembled tick's box QP (compiled, exact) into ``x``; True when that solution meets
        the general rows ``G x <= h`` exactly. Then it is the solution with the rows too: the QP is
        strictly convex, and the minimiser over the box that lies in the smaller feasible set minimises
        over it. A tick whose rows bind (or a failed box solve) returns False: the general backend
        solves it. ``x`` is the buffer's work slot, which that backend overwrites."""
        par[K.P_MODE] = K.MODE_TRY
        if K.tick(buf, lay, k, J, T, drift, q) != 0:
            return False
        G, h = rows[0], rows[1]
        return bool((G @ x <= h).all())

    def _problem(self, rows=None, buf=None, lay=None) -> qpsolvers.Problem:
        """The QP now in the buffer (the one-tick buffer by default) as a ``qpsolvers.Problem`` (copies)."""
        nv = self.nv
        H = self._view(K.O_H, (nv, nv), buf, lay)
        c, lb, ub = (self._view(o, (nv,), buf, lay) for o in (K.O_C, K.O_LB, K.O_UB))
        G, h = (None, None) if rows is None else (rows[0].copy(), rows[1].copy())
        import qpsolvers

        return qpsolvers.Problem(P=H.copy(), q=c.copy(), lb=lb.copy(), ub=ub.copy(), G=G, h=h)

    def build(self, q: Any, v_prev: Any, sample: Any, dt: float) -> qpsolvers.Problem:
        """The QP of one tick as a ``qpsolvers.Problem`` (``P, q, lb, ub``, and ``G, h`` when a general
        limit has rows this tick; copies, safe to keep).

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
        q, v_prev, dt, J, T, drift = self._prepare(q, v_prev, sample, dt)
        self._par[K.P_MODE] = K.MODE_ASSEMBLE
        K.tick(self._buf, self._lay, 0, J, T, drift, q)
        rows = self.general_rows(q, v_prev, dt) if self._general else None
        return self._problem(rows)

    def step(self, q: Any, v_prev: Any, sample: Any, dt: float, *, explain: bool = False) -> Any:
        """Joint velocity command [rad/s] ``(nv,)`` for one tick (arguments as in :meth:`build`);
        with ``explain=True`` the pair ``(command, Binding)``: what bound it (see :class:`Binding`).

        The result always lies in the constraint box (and within the general rows, to the backend's
        tolerance: exact for DAQP and quadprog). Whatever ``dt``, ``q + v dt`` stays within the joint
        position limits whenever the joint can still brake (the position bound never exceeds ``(q_max
        - q) / dt``); a joint already moving toward its limit faster than it can stop gets the maximal
        deceleration instead, stated in the module docstring. A failed solve gives the fallback and
        sets :attr:`last_fallback`, or raises :class:`QPSolveError`; either way the next step starts
        from a fresh solver state, so one bad tick does not spoil the later ones.

        Runs: consecutive steps form one run when each ``v_prev`` is the command the previous step
        returned and ``q`` is within :data:`NEW_RUN_JUMP` (0.05 rad) of where that command led. A step
        that does not continue the previous one starts a new run, as :meth:`reset` does: the held
        position is latched again there and the warm start is dropped, so a second run on the same
        object does not drift toward the first run's point.

        The inputs are checked as in :meth:`build`, and ``v_prev`` must also lie within the velocity
        limits: a previous command of this IK never exceeds them, so a faster ``v_prev`` (a measured
        velocity, or other units) is refused with a :class:`~planner.errors.LimitError` naming the
        joint rather than decelerated from.
        """
        self._check_continuation(q, v_prev)
        q, v_prev, dt, J, T, drift = self._prepare(q, v_prev, sample, dt, check_speed=True)
        rows = self.general_rows(q, v_prev, dt) if self._general else None
        ok = self._run_tick(self._buf, self._lay, J, T, drift, q, rows)
        self._rows = rows
        v = self._finish(ok, rows)
        self._last = (q.copy(), v.copy(), dt)
        return (v, self._explain(v, rows)) if explain else v

    def _check_continuation(self, q: Any, v_prev: Any) -> None:
        """Start a new run unless this step continues the last one (see :meth:`step`)."""
        if self._last is None:
            return
        q_last, v_last, dt_last = self._last
        try:
            q = np.asarray(q, dtype=float)
            v_prev = np.asarray(v_prev, dtype=float)
            same = (v_prev.shape == v_last.shape and q.shape == q_last.shape
                    and np.array_equal(v_prev, v_last)
                    and float(np.max(np.abs(q - q_last - v_last * dt_last))) <= NEW_RUN_JUMP)  # fmt: skip
        except (TypeError, ValueError):
            return  # bad input: refused with its message by the checks
        if not same:
            self._hold = None
            self._new_run()

    def _finish(self, ok: bool, rows) -> np.ndarray:
        self.last_fallback = not ok
        if not ok:
            self._st[:] = 0.0
        if not ok and self.on_failure == "raise":
            raise QPSolveError(
                f"QP solver '{self.solver}' failed: {self.last_status}",
                problem=self._problem(rows),
                solver=self.solver,
                status=self.last_status,
            )
        return self._cmd.copy()

    def _solve_current(self) -> np.ndarray:
        """Solve the problem now in the buffers (as last assembled) again; the command (for tests)."""
        q = self._q.copy()
        J = self._J
        T = np.eye(4)
        if self.solver == BOX and self._rows is None:
            ok = self._run_tick(self._buf, self._lay, J, T, np.zeros(6), q, mode=K.MODE_SOLVE)
        else:
            ok = self._solve_backend(self._buf, self._lay, J, T, np.zeros(6), q, self._rows)
        return self._finish(ok, self._rows)

    def _explain(self, v: np.ndarray, rows) -> Binding:
        names = getattr(self.robot, "joint_names", None) or [str(i) for i in range(self.nv)]
        src = self._view(K.O_SRC, (2 * self.nv,))
        joints = []
        for a in range(self.nv):
            s = self._st[a]
            if s != 0.0:
                code = int(src[a] if s < 0 else src[self.nv + a])
                joints.append((str(names[a]), _SOURCES.get(code, "box"), "lower" if s < 0 else "upper"))
        bound_rows: list[tuple[str, int]] = []
        if rows is not None:
            G, h, rnames = rows
            slack = h - G @ v
            scale = 1e-9 * np.maximum(1.0, np.abs(h))
            bound_rows = [rnames[i] for i in np.flatnonzero(slack <= scale)]
        wk = int(self._lay[K.O_WORK]) + self.nv * self.nv + 2 * self.nv
        tw, tp = self._buf[wk : wk + 3], self._buf[wk + 3 : wk + 6]
        J = self._J
        res = {"orientation": float(np.linalg.norm(J[3:] @ v - tw))}
        if self.position_mode != "free":
            res["position"] = float(np.linalg.norm(J[:3] @ v - tp))
        return Binding(tuple(joints), tuple(bound_rows), res, self.last_fallback)

    # ---------------------------------------------------------------------------------- errors
    def _joint(self, i: int) -> str:
        names = getattr(self.robot, "joint_names", None)
        return f"joint '{names[i]}'" if names is not None and i < len(names) else f"joint {i}"

    def _raise_joint_value(self, x: np.ndarray, name: str, what: str = "a finite number") -> None:
        i = int(np.flatnonzero(~np.isfinite(x))[0])
        raise InputError(f"{name}[{i}] ({self._joint(i)}) is {x[i]}, expected {what}", item=self._joint(i))

    def _raise_bad_tick(self, q, v_prev, sample, lims, check_speed, q_name) -> None:
        """Raise the InputError naming what :func:`tick_ok` refused (the slow path, on failure only)."""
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

    # ---------------------------------------------------------------------------------- static IK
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
        General limits are not applied (they constrain velocities of a run, not a static pose).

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
        self._slay = K.layout(1, self.nq, self.nv)
        self._sbuf = np.zeros(int(self._slay[K.O_END]))
        track = self.position_mode != "free"
        self._init_buffer(self._sbuf, self._slay, self._lims_static, self.q_posture, dt=1.0, track_pos=track)
        par = self._view(K.O_PAR, (K.NPAR,), self._sbuf, self._slay)
        par[K.P_KQ] = 0.0
        par[K.P_KO] = par[K.P_KP] = 1.0
        par[K.P_AO] = par[K.P_AP] = np.inf  # full Newton steps: no square-root cap
        zero = np.zeros(self.nv)
        hold, general = self._hold, self._general
        self._general = []
        history: list[tuple[float, float]] = []
        try:
            for it in range(max_iterations + 1):
                q, _, _, J, T, drift = self._prepare(q, zero, static, 1.0, q_name="q_start", static=True)
                par[K.P_MODE] = K.MODE_ASSEMBLE
                K.tick(self._sbuf, self._slay, 0, J, T, drift, q)
                lay = self._slay
                err = (float(self._sbuf[lay[K.O_OE]]), float(self._sbuf[lay[K.O_PE]]) if track else 0.0)
                history.append(err)
                if err[0] <= tol and err[1] <= tol:
                    return StaticSolution(q, it, err[0], err[1], True, tuple(history))
                if it == max_iterations:
                    break
                ok = self._run_tick(self._sbuf, self._slay, J, T, drift, q, None, mode=K.MODE_SOLVE)
                v = self._view(K.O_CMD, (self.nv,), self._sbuf, self._slay).copy()
                if not ok:
                    self.last_fallback = True
                q = pin.integrate(self.model, q, v)
        finally:
            self._general = general
            if self.position_mode in ("hold", "auto"):
                self._hold = hold
        if raise_on_failure:
            raise ConvergenceError(
                f"static IK did not converge in {max_iterations} iterations: attitude error "
                f"{err[0]:.3g} rad, position error {err[1]:.3g} m (target out of reach?)",
                iterations=max_iterations,
                residual=max(err),
            )
        return StaticSolution(q, max_iterations, err[0], err[1], False, tuple(history))


def _box_options(options: dict[str, Any], nv: int) -> int:
    unknown = sorted(k for k in options if k != "max_iter")
    if unknown:
        raise InputError(f"unknown box-QP setting(s) {', '.join(map(repr, unknown))} in solver_options; "
                         "the box solver accepts: max_iter",
                         item=f"solver_options[{unknown[0]!r}]")  # fmt: skip
    it = options.get("max_iter", 10 * nv + 10)
    if isinstance(it, bool) or not isinstance(it, (int, np.integer)) or it < 1:
        raise InputError(f"solver_options['max_iter'] must be a whole number >= 1, got {it!r}",
                         item="solver_options['max_iter']")  # fmt: skip
    return int(it)


def _resolve_tasks(tasks: Any, g: IKGains, position: str, q_posture: Any):
    """``(tasks, gains, position mode, frame, posture target)`` from the task list (or the defaults)."""
    if tasks is None:
        defaults: list[Any] = [OrientationTask(None, g.orientation_weight, g.orientation_gain,
                                               g.recovery_angular_acceleration)]  # fmt: skip
        if position != "free":
            defaults.append(PositionTask(None, g.position_weight, g.position_gain,
                                         g.recovery_linear_acceleration, target=position,
                                         hold_priority=g.hold_priority))  # fmt: skip
        defaults.append(PostureTask(g.posture_weight, g.posture_gain, q_posture))
        return tuple(defaults), g, position, None, q_posture
    flat: list[Any] = []
    for t in tasks:
        flat.extend(t.parts() if isinstance(t, FrameTask) else [t])
    kinds: dict[type, Any] = {}
    for t in flat:
        if not isinstance(t, (OrientationTask, PositionTask, PostureTask)):
            raise InputError(f"unknown task {t!r}: tasks are OrientationTask, PositionTask, PostureTask, "
                             "FrameTask", item="tasks")  # fmt: skip
        if type(t) in kinds:
            raise InputError(f"two {type(t).__name__}s: the fused kernel takes one of each (one frame)",
                             item="tasks")  # fmt: skip
        kinds[type(t)] = t
    o, p, q = kinds.get(OrientationTask), kinds.get(PositionTask), kinds.get(PostureTask)
    if o is None:
        raise InputError("tasks need an OrientationTask (or a FrameTask): the IK tracks an attitude",
                         item="tasks")  # fmt: skip
    frames = {t.frame for t in (o, p) if t is not None}
    if len(frames) > 1:
        raise InputError(f"the frame tasks name different frames {sorted(map(str, frames))}: the fused "
                         "kernel tracks one frame", item="tasks")  # fmt: skip
    fields = {"orientation_weight": o.weight, "orientation_gain": o.gain,
              "recovery_angular_acceleration": o.recovery_acceleration,
              "posture_weight": 0.0 if q is None else q.weight,
              "posture_gain": 1.0 if q is None else q.gain}  # fmt: skip
    if p is not None:
        fields.update(position_weight=p.weight, position_gain=p.gain, hold_priority=p.hold_priority,
                      recovery_linear_acceleration=p.recovery_acceleration)  # fmt: skip
    gains = IKGains(**{**g.__dict__, **fields})
    posture = q_posture if q is None or q.target is None else q.target
    return tuple(flat), gains, "free" if p is None else p.target, frames.pop(), posture


def _resolve_limits(limits: Any, robot: Any, nv: int):
    """``(limits, general limits, lims (4, nv))``: the box rows (inf where a limit is left out)."""
    if limits is None:
        limits = (ConfigurationLimit(), VelocityLimit(), AccelerationLimit())
    lims = np.full((4, nv), np.inf)
    lims[0] = -np.inf
    seen: set[type] = set()
    general = []
    for lim in limits:
        if isinstance(lim, (ConfigurationLimit, VelocityLimit, AccelerationLimit)):
            if type(lim) in seen:
                raise InputError(f"two {type(lim).__name__}s: give each box limit once", item="limits")
            seen.add(type(lim))
            if isinstance(lim, ConfigurationLimit):
                lims[0], lims[1] = lim.bounds(robot, nv)
            elif isinstance(lim, VelocityLimit):
                lims[2] = lim.bound(robot, nv)
            else:
                lims[3] = lim.bound(robot, nv)
        elif callable(getattr(lim, "constraint", None)) and isinstance(getattr(lim, "name", None), str):
            general.append(lim)
        else:
            raise InputError(f"unknown limit {lim!r}: limits are ConfigurationLimit, VelocityLimit, "
                             "AccelerationLimit, or objects with a str 'name' and "
                             "constraint(model, data, q, v_prev, dt) -> (G, h) | None",
                             item="limits")  # fmt: skip
    return tuple(limits), general, lims


class _StaticSample:
    """A reference sample frozen in place: same pose, zero rates."""

    def __init__(self, sample: Any) -> None:
        self.rotation = _field(sample, "rotation")
        self.angular_velocity = np.zeros(3)
        self.position = _field(sample, "position")
        self.linear_velocity = None if self.position is None else np.zeros(3)
