"""Collision-aware tracking: obstacles, self-collision pairs, compiled capsule distances, the collision
limit of the QP and the verdict's clearances.

- :mod:`~planner.collision.geometry`: :class:`Obstacle` and the capsules fitted to the links;
- :mod:`~planner.collision.pairs`: which pairs are checked (SRDF, adjacent links, obstacles);
- :mod:`~planner.collision.distance`: compiled signed distances with witness points;
- :mod:`~planner.collision.limit`: :class:`CollisionLimit`, velocity-damper rows ``G v <= h``;
- :mod:`~planner.collision.settings`: :class:`CollisionSettings`, its distances and speed (light);
- :mod:`~planner.collision.clearance`: clearances of a recorded run, checked on the meshes with coal.

Only this package (with :mod:`planner.ik` and :mod:`planner.validation`) imports Pinocchio and coal.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from planner import _lazy

if TYPE_CHECKING:
    from planner.collision.clearance import Clearances, clearances
    from planner.collision.geometry import (
        SHAPES,
        LinkCapsule,
        Obstacle,
        fit_capsule,
        fit_capsules,
        link_capsules,
    )
    from planner.collision.limit import CollisionLimit, solve_with_rows
    from planner.collision.pairs import PairSet, self_collision_pairs
    from planner.collision.settings import CollisionSettings

# public name -> its module, imported at the name's first use: unpickling a run's Clearances (the PNG
# worker) then loads only planner.collision.clearance, not Pinocchio, coal and the compiled kernels
_LAZY = {
    "Clearances": "clearance", "clearances": "clearance",
    "SHAPES": "geometry", "LinkCapsule": "geometry", "Obstacle": "geometry", "fit_capsule": "geometry",
    "fit_capsules": "geometry", "link_capsules": "geometry",
    "CollisionLimit": "limit", "CollisionSettings": "settings", "solve_with_rows": "limit",
    "PairSet": "pairs", "self_collision_pairs": "pairs",
}  # fmt: skip

__all__ = [
    "SHAPES",
    "Clearances",
    "CollisionLimit",
    "CollisionSettings",
    "LinkCapsule",
    "Obstacle",
    "PairSet",
    "clearances",
    "fit_capsule",
    "fit_capsules",
    "link_capsules",
    "self_collision_pairs",
    "solve_with_rows",
]


__getattr__, __dir__ = _lazy.attach(__name__, {k: f"{__name__}.{m}" for k, m in _LAZY.items()}, globals())
