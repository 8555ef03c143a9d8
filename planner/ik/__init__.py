"""Differential inverse kinematics: the QP of one control tick, composed of tasks and limits.

- :mod:`planner.ik.tasks`: what the QP asks of the joint velocity (orientation, position, posture);
- :mod:`planner.ik.limits`: the constraints (joint position/velocity/acceleration boxes and the
  protocol of general linear inequality limits ``G v <= h``);
- :mod:`planner.ik.backends`: the QP solvers other than the compiled box solver;
- :mod:`planner.ik._kernels`: the compiled tick (assembly, exact box-QP solve, integration);
- :mod:`planner.ik.solver`: :class:`DifferentialIK`, which composes them.

Only this package and :mod:`planner.validation` import Pinocchio.
"""

from __future__ import annotations

from planner.ik.backends import make_backend
from planner.ik.limits import AccelerationLimit, ConfigurationLimit, GeneralLimit, LinearLimit, VelocityLimit
from planner.ik.solver import (
    LIMIT_TOLERANCE,
    POSITION_MODES,
    Binding,
    DifferentialIK,
    IKGains,
    StaticSolution,
)
from planner.ik.tasks import FrameTask, OrientationTask, PositionTask, PostureTask

__all__ = [
    "LIMIT_TOLERANCE",
    "POSITION_MODES",
    "AccelerationLimit",
    "Binding",
    "ConfigurationLimit",
    "DifferentialIK",
    "FrameTask",
    "GeneralLimit",
    "IKGains",
    "LinearLimit",
    "OrientationTask",
    "PositionTask",
    "PostureTask",
    "StaticSolution",
    "VelocityLimit",
    "make_backend",
]
