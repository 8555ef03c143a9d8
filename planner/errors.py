"""The library's exception family.

Every error the library raises on purpose derives from :class:`PlannerError`, so a caller can catch
them all at once; each subclass also derives from the built-in exception a Python user would expect
(``ValueError`` for bad input, ``RuntimeError`` for a failed solve), so generic handlers keep working.
Members carry the data needed to debug the failure as attributes, not only in the message.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "ConvergenceError",
    "InputError",
    "LimitError",
    "PlannerError",
    "QPSolveError",
    "SingularityError",
]


class PlannerError(Exception):
    """Base class of every error raised on purpose by ``planner`` and ``robots``."""


class InputError(PlannerError, ValueError):
    """Bad input: a shape, a value, a name. The message names the offending item.

    Attributes:
        item: what was wrong (``"waypoint 3"``, ``"joint 'elbow_joint'"``, ``"times"``), or None.
    """

    def __init__(self, message: str, *, item: str | None = None) -> None:
        super().__init__(message)
        self.item = item


class LimitError(InputError):
    """A value outside its allowed range (a joint position outside its bounds, a non-positive limit).

    Attributes:
        item: the offending item, e.g. ``"joint 'elbow_joint'"``.
        value: the value given.
        lower, upper: the allowed bounds (None where unbounded).
    """

    def __init__(
        self,
        message: str,
        *,
        item: str | None = None,
        value: Any = None,
        lower: Any = None,
        upper: Any = None,
    ) -> None:
        super().__init__(message, item=item)
        self.value = value
        self.lower = lower
        self.upper = upper


class SingularityError(InputError):
    """A representation that is singular at the requested point (e.g. roll-pitch-yaw at gimbal lock)."""


class ConvergenceError(PlannerError, RuntimeError):
    """An iterative computation did not converge.

    Attributes:
        iterations: iterations performed.
        residual: the last residual (norm, in the units of the quantity iterated on).
    """

    def __init__(self, message: str, *, iterations: int = 0, residual: float = float("nan")) -> None:
        super().__init__(message)
        self.iterations = iterations
        self.residual = residual


class QPSolveError(PlannerError, RuntimeError):
    """A quadratic program failed to solve (infeasible, numerical failure, non-finite solution).

    Attributes:
        problem: the problem that failed (e.g. a ``qpsolvers.Problem``), for inspection or replay.
        solver: the backend name.
        status: the backend's status string, where it gives one.
    """

    def __init__(
        self, message: str, *, problem: Any = None, solver: str | None = None, status: Any = None
    ) -> None:
        super().__init__(message)
        self.problem = problem
        self.solver = solver
        self.status = status
