"""The settings of the differential IK that the command line reads: :class:`IKGains` (gains, weights,
damping) and :data:`POSITION_MODES`.

A light module of its own (no numpy, Pinocchio or compiled kernels): the flags' defaults and choices
come from here without importing the solver stack (about 0.6 s), so a command's parser is built at
once and its work (loading the robot first) starts earlier.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from planner._numbers import finite_real
from planner.errors import InputError

__all__ = ["POSITION_MODES", "IKGains"]

#: how the tool position is treated: follow the reference's position when it has one, else hold
#: ("auto"); always hold the start position ("hold"); follow ("follow", the reference must have a
#: position); or leave it free (orientation only, "free").
POSITION_MODES = ("auto", "hold", "follow", "free")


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
        hold_priority: factor on ``w_p`` while the position is *held* (the reference has none, or
            ``position="hold"``): the held position then outweighs the attitude, so under saturation
            the tool stays in place and the attitude falls behind (measured on the benchmark's
            attitudes squeezed into 2 s, 1 s, 0.5 s: position error max 0.28 / 0.23 / 0.14 m with
            factor 1, 1.5e-5 / 2.6e-5 / 4.1e-5 m with 1e4, attitude error max 0.31 / 1.05 / 0.75 rad
            and 0.65 / 0.98 / 0.64 rad). A followed position keeps ``w_p``.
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
    hold_priority: float = 1e4

    def __post_init__(self) -> None:
        for name in ("orientation_gain", "position_gain", "posture_gain", "orientation_weight",
                     "hold_priority", "recovery_angular_acceleration",
                     "recovery_linear_acceleration"):  # fmt: skip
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


def _check_positive(name: str, value: Any) -> float:
    if not finite_real(value) or value <= 0.0:
        raise InputError(f"{name} must be finite and positive, got {value!r}", item=name)
    return float(value)


def _check_nonnegative(name: str, value: Any) -> float:
    if not finite_real(value) or value < 0.0:
        raise InputError(f"{name} must be finite and non-negative, got {value!r}", item=name)
    return float(value)
