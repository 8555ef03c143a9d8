"""Differential inverse kinematics: the QP of one control tick, composed of tasks and limits.

- :mod:`planner.ik.tasks`: what the QP asks of the joint velocity (orientation, position, posture);
- :mod:`planner.ik.limits`: the constraints (joint position/velocity/acceleration boxes and the
  protocol of general linear inequality limits ``G v <= h``);
- :mod:`planner.ik.backends`: the QP solvers other than the compiled box solver;
- :mod:`planner.ik._kernels`: the compiled tick (assembly, exact box-QP solve, integration);
- :mod:`planner.ik.solver`: :class:`DifferentialIK`, which composes them;
- :mod:`planner.ik.settings`: :class:`IKGains` and :data:`POSITION_MODES` (light: the command line's
  flags read them without the solver stack).

Only this package and :mod:`planner.validation` import Pinocchio. The public names are imported at their
first use (PEP 562), so ``planner.ik.settings`` loads without Pinocchio, numba and the kernels.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from planner import _lazy

if TYPE_CHECKING:
    from planner.ik.backends import make_backend
    from planner.ik.limits import (
        AccelerationLimit,
        ConfigurationLimit,
        GeneralLimit,
        LinearLimit,
        VelocityLimit,
    )
    from planner.ik.settings import POSITION_MODES, IKGains
    from planner.ik.solver import LIMIT_TOLERANCE, Binding, DifferentialIK, StaticSolution
    from planner.ik.tasks import FrameTask, OrientationTask, PositionTask, PostureTask

# public name -> its module, imported at the name's first use
_LAZY = {
    "make_backend": "backends",
    "AccelerationLimit": "limits", "ConfigurationLimit": "limits", "GeneralLimit": "limits",
    "LinearLimit": "limits", "VelocityLimit": "limits",
    "POSITION_MODES": "settings", "IKGains": "settings",
    "LIMIT_TOLERANCE": "solver", "Binding": "solver", "DifferentialIK": "solver", "StaticSolution": "solver",
    "FrameTask": "tasks", "OrientationTask": "tasks", "PositionTask": "tasks", "PostureTask": "tasks",
}  # fmt: skip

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


__getattr__, __dir__ = _lazy.attach(__name__, {k: f"{__name__}.{m}" for k, m in _LAZY.items()}, globals())
