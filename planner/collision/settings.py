"""The collision limit's distances and speed, :class:`CollisionSettings`.

A light module of its own (no numpy, Pinocchio or compiled kernels): the command line's flags read the
defaults without importing the distance kernels, so a command's parser is built at once.
"""

from __future__ import annotations

from dataclasses import dataclass

from planner._numbers import finite_real
from planner.errors import InputError

__all__ = ["CollisionSettings"]


@dataclass(frozen=True)
class CollisionSettings:
    """The damper's distances and speed (all in metres, seconds).

    Attributes:
        safety_distance: ``d_s`` [m], the clearance the damper keeps (default 0.005 m).
        influence_distance: ``d_i`` [m], pairs closer than this get a row (default 0.1 m).
        approach_speed: ``xi`` [m/s], the largest approach rate allowed at ``d_i`` (default 0.3 m/s; at
            1 kHz that is 0.3 mm per tick, 1/300 of ``d_i - d_s``).
    """

    safety_distance: float = 0.005
    influence_distance: float = 0.1
    approach_speed: float = 0.3

    def __post_init__(self) -> None:
        for name in ("safety_distance", "influence_distance", "approach_speed"):
            x = getattr(self, name)
            if not finite_real(x) or x < 0:
                raise InputError(f"{name} must be a finite number >= 0, got {x!r}", item=name)
        if self.approach_speed <= 0:
            raise InputError(
                f"approach_speed must be > 0 [m/s], got {self.approach_speed!r}", item="approach_speed"
            )
        if not self.influence_distance > self.safety_distance:
            raise InputError(
                f"influence_distance ({self.influence_distance:g} m) must exceed safety_distance "
                f"({self.safety_distance:g} m)",
                item="influence_distance",
            )

