"""Differential inverse kinematics: the QP of one control tick, its terms and its solver backends.

:mod:`planner.ik.solver` holds :class:`DifferentialIK` (the QP in the joint velocity, the compiled
assembly and the backends). Only this package and :mod:`planner.validation` import Pinocchio.
"""

from __future__ import annotations

from planner.ik.solver import (
    LIMIT_TOLERANCE,
    POSITION_MODES,
    DifferentialIK,
    IKGains,
    StaticSolution,
    make_backend,
)

__all__ = ["LIMIT_TOLERANCE", "POSITION_MODES", "DifferentialIK", "IKGains", "StaticSolution", "make_backend"]
