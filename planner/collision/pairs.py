"""Which pairs are checked: self-collision pairs of the robot's links, and each link against each obstacle.

Self-collision rule, in this order:

1. every pair of collision geometries on **different** joints (bodies on one joint never move apart);
2. minus **adjacent** links: a geometry on joint ``j`` and one on its parent joint (they touch at the
   joint by design);
3. minus the SRDF's ``disable_collisions`` pairs where the robot has an SRDF (``example-robot-data``
   ships ``ur_description/srdf/ur5.srdf`` and ``panda_description/srdf/panda.srdf``); a geometry rigidly
   fixed to a link (the same parent joint, e.g. the UR5's 1 cm ``ee_link`` box on ``wrist_3_link``)
   inherits that link's disabled pairs;
4. without an SRDF (the UR10): a rule in the spirit of MoveIt Setup Assistant's "default" pairs (in
   collision at the default posture): pairs whose capsules are closer than :data:`HOME_CLEARANCE`
   (0.1 m, the default influence distance) at the home posture are left out, each listed in
   :attr:`PairSet.notes` (on the UR10: the 6 pairs, base-upper arm and wrist neighbours, that the UR5's
   SRDF disables too, with the inherited ``ee_link`` ones). Those pairs are not checked: give an SRDF.

Links named in an explicit ``disabled=`` list must exist: an unknown one is an ``InputError`` listing
the links.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from planner.errors import InputError

__all__ = ["PairSet", "robot_srdf", "self_collision_pairs", "srdf_disabled_pairs"]

HOME_CLEARANCE = 0.1  # [m] without an SRDF, pairs closer than this at the home posture are left out
_SRDF = {"ur5": ("ur_description", "ur5.srdf"), "panda": ("panda_description", "panda.srdf")}


@dataclass(frozen=True)
class PairSet:
    """Self-collision pairs as indices into the robot's collision geometries (bodies, not capsules).

    Attributes:
        pairs: ``(i, j)`` indices into ``robot.collision_model.geometryObjects``, ``i < j``.
        names: the matching ``(name_i, name_j)``.
        source: where the exclusions came from (the SRDF path, or the rule used).
        notes: pairs left out by the home-posture rule, one line each.
    """

    pairs: tuple[tuple[int, int], ...]
    names: tuple[tuple[str, str], ...]
    source: str
    notes: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.pairs)


def robot_srdf(robot: Any) -> str | None:
    """The SRDF file ``example-robot-data`` ships for ``robot`` (by its registry name), or None."""
    entry = _SRDF.get(str(getattr(robot, "name", "")))
    if entry is None:
        return None
    import example_robot_data

    root = example_robot_data.getModelPath(os.path.join(entry[0], "srdf", entry[1]))
    path = os.path.join(root, entry[0], "srdf", entry[1])
    return path if os.path.isfile(path) else None


def srdf_disabled_pairs(path: str) -> set[frozenset[str]]:
    """The ``disable_collisions`` link pairs of an SRDF file.

    Raises:
        InputError: the file cannot be read or parsed (names the file and the line).
    """
    try:
        tree = ET.parse(path)
    except ET.ParseError as exc:
        raise InputError(f"{path}, line {exc.position[0]}: invalid SRDF: {exc}", item=path) from None
    except OSError as exc:
        raise InputError(f"cannot read SRDF {path!r}: {exc.strerror}", item=path) from None
    out = set()
    for el in tree.getroot().iter("disable_collisions"):
        a, b = el.get("link1"), el.get("link2")
        if a and b:
            out.add(frozenset((a, b)))
    return out


def self_collision_pairs(
    robot: Any,
    capsules: Any,
    *,
    srdf: str | bool | None = True,
    disabled: Iterable[tuple[str, str]] = (),
) -> PairSet:
    """The self-collision pairs of ``robot`` by the module's rule.

    Args:
        robot: a :class:`robots.Robot`.
        capsules: its :func:`~planner.collision.geometry.link_capsules` (bodies, link names, joints).
        srdf: True: the SRDF ``example-robot-data`` ships for the robot (else the home-posture rule);
            a path: that SRDF; False/None: no SRDF (the home-posture rule).
        disabled: extra ``(link, link)`` pairs to leave out.

    Raises:
        InputError: a pair naming an unknown link (lists the links), an unreadable SRDF.
    """
    model = robot.model
    bodies = list({c.geometry: c for c in capsules}.values())  # one entry per collision body
    links = sorted({c.link for c in capsules})
    extra = set()
    for pair in disabled:
        if len(pair) != 2:
            raise InputError(f"a disabled pair must name 2 links, got {pair!r}", item="disabled")
        for name in pair:
            if name not in links:
                raise InputError(
                    f"disabled pair {tuple(pair)!r}: unknown link {name!r}; links: {', '.join(links)}",
                    item=f"link '{name}'",
                )
        extra.add(frozenset(pair))
    path = robot_srdf(robot) if srdf is True else (srdf or None)
    off = srdf_disabled_pairs(path) if path else set()
    off |= extra
    by_joint: dict[int, set[str]] = {}
    for c in capsules:
        by_joint.setdefault(c.joint, set()).add(c.link)
    pairs, names = [], []
    for i, ci in enumerate(bodies):
        for cj in bodies[i + 1 :]:
            if ci.joint == cj.joint:
                continue
            if model.parents[ci.joint] == cj.joint or model.parents[cj.joint] == ci.joint:
                continue
            if any(frozenset((a, b)) in off for a in by_joint[ci.joint] for b in by_joint[cj.joint]):
                continue
            pairs.append((ci.geometry, cj.geometry))
            names.append((ci.name, cj.name))
    notes: list[str] = []
    source = path or f"no SRDF: adjacent links and pairs within {HOME_CLEARANCE:g} m at home left out"
    if not path:
        pairs, names, notes = _drop_touching_at_home(robot, capsules, pairs, names)
    return PairSet(tuple(pairs), tuple(names), source, tuple(notes))


def _drop_touching_at_home(robot: Any, capsules: Any, pairs: list, names: list) -> tuple[list, list, list]:
    from planner.collision.distance import capsule_world, segment_distance

    A, B = capsule_world(robot, capsules, robot.q_home)
    keep_p, keep_n, notes = [], [], []
    for (gi, gj), nm in zip(pairs, names, strict=True):
        d = min(
            segment_distance(A[i], B[i], A[j], B[j])[0] - capsules[i].radius - capsules[j].radius
            for i in range(len(capsules))
            if capsules[i].geometry == gi
            for j in range(len(capsules))
            if capsules[j].geometry == gj
        )
        if d < HOME_CLEARANCE:
            notes.append(f"pair {nm[0]}-{nm[1]} left out: its capsules are {d:.3g} m apart at the home "
                         f"posture (< {HOME_CLEARANCE:g} m, no SRDF)")
            continue
        keep_p.append((gi, gj))
        keep_n.append(nm)
    return keep_p, keep_n, notes
