"""Limits of the differential IK: the constraints of each tick's QP on the joint velocity ``v`` [rad/s].

Box limits (fused into the compiled tick, intersected in this order of priority so the box is never
empty; a limit left out of ``limits=`` is not applied):

- :class:`AccelerationLimit`: ``|v - v_prev| <= a_max dt``;
- :class:`VelocityLimit`: ``|v| <= v_max`` (beyond it: the maximal deceleration);
- :class:`ConfigurationLimit`: braking-aware ``v <= -a dt + sqrt((a dt)^2 + 2 a (q_max - q))`` (and
  the lower side), so ``q + v dt`` stays within ``[q_min, q_max]``; ``(q_max - q)/dt`` without an
  acceleration limit.

General linear inequality limits (collision, clearance, anything else) follow one duck-typed
protocol::

    class AnyLimit:
        name: str
        def constraint(self, model, data, q, v_prev, dt) -> tuple[np.ndarray, np.ndarray] | None

``constraint`` returns ``(G, h)``, rows ``G @ v <= h`` on the joint velocity ``v`` [rad/s] (``G``
``(m, nv)``, ``h`` ``(m,)``, finite), or None when no row is active this tick. It is called after the
IK has run the tick's Pinocchio kinematics for ``q`` (the measured configuration [rad]) on ``data``:
``data.oMi``, ``data.oMf`` (all frames) and ``data.J`` are current (as after
``pin.computeJointJacobians(model, data, q)`` and ``pin.updateFramePlacements(model, data)``);
``model``/``data`` are the IK's own, ``v_prev`` [rad/s] is the previous command and ``dt`` [s] the
tick. A tick with general rows is solved by a backend that handles them (DAQP when the solver is the
default ``"box"``; OSQP, DAQP, quadprog or any ``qpsolvers`` backend when named); without them, by the
compiled box path. :class:`LinearLimit` (constant rows) is the simplest member.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from planner.errors import InputError

__all__ = ["AccelerationLimit", "ConfigurationLimit", "GeneralLimit", "LinearLimit", "VelocityLimit"]


@runtime_checkable
class GeneralLimit(Protocol):
    """The protocol of general linear inequality limits (see the module docstring)."""

    name: str

    def constraint(self, model: Any, data: Any, q: np.ndarray, v_prev: np.ndarray,
                   dt: float) -> tuple[np.ndarray, np.ndarray] | None: ...  # fmt: skip


def _joint_vector(owner: str, value: Any, nv: int, *, positive: bool) -> np.ndarray:
    try:
        x = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{owner} must be numbers, got {value!r:.80}", item=owner) from None
    if x.ndim == 0:
        x = np.full(nv, float(x))
    if x.shape != (nv,):
        raise InputError(f"{owner} must have shape ({nv},) (one per joint), got {x.shape}", item=owner)
    bad = np.flatnonzero(~(x > 0) if positive else np.isnan(x))
    if bad.size:
        i = int(bad[0])
        raise InputError(f"{owner}[{i}] must be {'positive' if positive else 'a number'}, got {x[i]}",
                         item=f"{owner}[{i}]")  # fmt: skip
    return x


@dataclass(frozen=True)
class ConfigurationLimit:
    """Joint position limits [rad]; None takes the robot's (``position_lower``/``position_upper``)."""

    lower: Any = None
    upper: Any = None
    name: str = "configuration"

    def bounds(self, robot: Any, nv: int) -> tuple[np.ndarray, np.ndarray]:
        lo = np.asarray(robot.position_lower if self.lower is None else self.lower, dtype=float)
        hi = np.asarray(robot.position_upper if self.upper is None else self.upper, dtype=float)
        lo = _joint_vector("ConfigurationLimit.lower", lo, nv, positive=False)
        hi = _joint_vector("ConfigurationLimit.upper", hi, nv, positive=False)
        bad = np.flatnonzero(lo > hi)
        if bad.size:
            i = int(bad[0])
            raise InputError(f"ConfigurationLimit: lower[{i}] = {lo[i]} > upper[{i}] = {hi[i]}",
                             item=f"ConfigurationLimit.lower[{i}]")  # fmt: skip
        return lo, hi


@dataclass(frozen=True)
class VelocityLimit:
    """Joint speed limits ``|v| <= v_max`` [rad/s]; None takes the robot's ``velocity_limit``."""

    limit: Any = None
    name: str = "velocity"

    def bound(self, robot: Any, nv: int) -> np.ndarray:
        value = robot.velocity_limit if self.limit is None else self.limit
        return _joint_vector("VelocityLimit.limit", value, nv, positive=True)


@dataclass(frozen=True)
class AccelerationLimit:
    """Joint acceleration limits ``|v - v_prev| <= a_max dt`` [rad/s^2]; None takes the robot's
    ``acceleration_limit``. They also make the position limit braking-aware."""

    limit: Any = None
    name: str = "acceleration"

    def bound(self, robot: Any, nv: int) -> np.ndarray:
        value = robot.acceleration_limit if self.limit is None else self.limit
        return _joint_vector("AccelerationLimit.limit", value, nv, positive=True)


class LinearLimit:
    """Constant rows ``G @ v <= h`` on the joint velocity [rad/s] (``G`` ``(m, nv)``, ``h`` ``(m,)``).

    Raises:
        InputError: ``G`` not a finite 2-D array, ``h`` not ``m`` finite numbers; at the first tick,
            ``G`` with a column count other than the robot's ``nv``.
    """

    def __init__(self, G: Any, h: Any, name: str = "linear") -> None:
        try:
            G = np.array(G, dtype=float, ndmin=2)
            h = np.array(h, dtype=float, ndmin=1)
        except (TypeError, ValueError):
            raise InputError(f"LinearLimit '{name}': G and h must be numbers", item=name) from None
        if G.ndim != 2 or h.shape != (G.shape[0],):
            raise InputError(f"LinearLimit '{name}': G must be (m, nv) and h (m,), got {G.shape} and "
                             f"{h.shape}", item=name)  # fmt: skip
        if not (np.isfinite(G).all() and np.isfinite(h).all()):
            raise InputError(f"LinearLimit '{name}': G and h must be finite", item=name)
        G.setflags(write=False)
        h.setflags(write=False)
        self.G, self.h, self.name = G, h, str(name)

    def constraint(self, model: Any, data: Any, q: np.ndarray, v_prev: np.ndarray,
                   dt: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """The constant rows (see the module docstring for the protocol)."""
        if self.G.shape[1] != model.nv:
            raise InputError(f"LinearLimit '{self.name}': G has {self.G.shape[1]} columns, the robot has "
                             f"nv = {model.nv} joints", item=self.name)  # fmt: skip
        return self.G, self.h

    def __repr__(self) -> str:
        return f"LinearLimit({self.G.shape[0]} rows, name={self.name!r})"


BOX_LIMITS = (ConfigurationLimit, VelocityLimit, AccelerationLimit)
