"""Tasks of the differential IK: what each tick's QP asks of the joint velocity ``v`` [rad/s].

Each task states its frame, its weight (cost) and its gain, and the term it adds to the cost
``1/2 sum_tasks w ||A v - b||^2`` (world frame, Pinocchio's ``LOCAL_WORLD_ALIGNED`` Jacobian
``J = [J_p; J_omega]`` of the frame):

- :class:`OrientationTask`: rows ``J_omega`` (3), target ``omega_ff - dt/2 (Jdot v_prev)_omega +
  k R Log(R^T R_ref)``, weight in (rad/s)^-2;
- :class:`PositionTask`: rows ``J_p`` (3), target ``pdot_ff - dt/2 (Jdot v_prev)_p + k (p_ref - p)``,
  weight in (m/s)^-2 (times ``hold_priority`` while the position is held);
- :class:`PostureTask`: rows ``I`` (nv), target ``k_q (q_posture - q)``, weight in (rad/s)^-2;
- :class:`FrameTask`: both frame tasks on one frame.

``k = min(gain, sqrt(2 a / |e|))`` with ``a`` the task's ``recovery_acceleration`` (see
:mod:`planner.ik.solver`). The tasks are declarations: :class:`~planner.ik.DifferentialIK` reads their
numbers into the one compiled assembly of the tick (all frame tasks act on one frame there).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from planner.errors import InputError

__all__ = ["FrameTask", "OrientationTask", "PositionTask", "PostureTask", "Task"]

#: what a position task does with the reference's position: follow it when there is one, else hold
#: the start ("auto"); always hold the start ("hold"); follow it ("follow", it must have one)
POSITION_TARGETS = ("auto", "hold", "follow")


def _positive(owner: str, name: str, value: Any, *, zero: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{owner}.{name} must be a number, got {value!r}", item=name) from None
    if not (x >= 0.0 if zero else x > 0.0) or x == float("inf"):
        want = "finite and non-negative" if zero else "finite and positive"
        raise InputError(f"{owner}.{name} must be {want}, got {value!r}", item=name)
    return x


@dataclass(frozen=True)
class OrientationTask:
    """Track the reference attitude of ``frame`` (None: the robot's tool frame).

    Attributes:
        frame: the frame, None for the tool frame.
        weight: ``w_o`` [(rad/s)^-2].
        gain: ``k_o`` [1/s], feedback on the attitude error.
        recovery_acceleration: ``a_o`` [rad/s^2] of the square-root cap on the feedback.
    """

    frame: str | None = None
    weight: float = 1.0
    gain: float = 50.0
    recovery_acceleration: float = 2.0

    def __post_init__(self) -> None:
        for name in ("weight", "gain", "recovery_acceleration"):
            _positive("OrientationTask", name, getattr(self, name))


@dataclass(frozen=True)
class PositionTask:
    """Track (or hold) the position of ``frame``'s origin [m], world frame.

    Attributes:
        frame: the frame, None for the tool frame.
        weight: ``w_p`` [(m/s)^-2]. 1.0 weighs a position rate of 1 m/s like an attitude rate of
            1 rad/s (the default); a held position may be preferred over the attitude under saturation
            with a larger one.
        gain: ``k_p`` [1/s].
        recovery_acceleration: ``a_p`` [m/s^2] of the square-root cap on the feedback.
        target: one of ``"auto"`` (follow the reference's position when it has one, else hold the
            position at the start of the run), ``"hold"``, ``"follow"``.
        hold_priority: factor on ``weight`` while the position is held: the held position outweighs
            the attitude (1e4: under saturation the tool stays within about 4e-5 m of it and the
            attitude falls behind; see :class:`~planner.ik.IKGains`).
    """

    frame: str | None = None
    weight: float = 1.0
    gain: float = 50.0
    recovery_acceleration: float = 1.0
    target: str = "auto"
    hold_priority: float = 1e4

    def __post_init__(self) -> None:
        _positive("PositionTask", "weight", self.weight, zero=True)
        for name in ("gain", "recovery_acceleration", "hold_priority"):
            _positive("PositionTask", name, getattr(self, name))
        if self.target not in POSITION_TARGETS:
            raise InputError(f"PositionTask.target must be one of {', '.join(POSITION_TARGETS)}, got "
                             f"{self.target!r}", item="target")  # fmt: skip


@dataclass(frozen=True)
class PostureTask:
    """Pull the joints toward ``target`` [rad] (None: the robot's home posture) in the remaining freedom.

    Attributes:
        weight: ``w_q`` [(rad/s)^-2], small (1e-6): it also regularises the QP.
        gain: ``k_q`` [1/s].
        target: posture [rad], ``(nq,)``, checked against the joint limits by the IK.
    """

    weight: float = 1e-6
    gain: float = 1.0
    target: Any = None

    def __post_init__(self) -> None:
        _positive("PostureTask", "weight", self.weight, zero=True)
        _positive("PostureTask", "gain", self.gain)


@dataclass(frozen=True)
class FrameTask:
    """Both frame tasks on one frame: :class:`OrientationTask` and :class:`PositionTask` together."""

    frame: str | None = None
    orientation_weight: float = 1.0
    position_weight: float = 1.0
    orientation_gain: float = 50.0
    position_gain: float = 50.0
    target: str = "auto"

    def parts(self) -> tuple[OrientationTask, PositionTask]:
        """The two tasks it stands for."""
        orientation = OrientationTask(self.frame, self.orientation_weight, self.orientation_gain)
        position = PositionTask(self.frame, self.position_weight, self.position_gain, target=self.target)
        return orientation, position

    def __post_init__(self) -> None:
        self.parts()  # checks the numbers


Task = OrientationTask | PositionTask | PostureTask | FrameTask
