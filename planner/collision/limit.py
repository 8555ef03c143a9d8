"""The collision limit of the QP: one velocity-damper row ``G v <= h`` per pair within the influence distance.

For a pair (A, B) with signed distance ``d`` (capsules, :mod:`planner.collision.distance`), witness
points ``p_A``, ``p_B`` and unit normal ``n`` from A to B, the distance rate is
``d_dot = n^T (J_B - J_A) v`` where ``J_X`` is the world-frame linear Jacobian of the witness point
fixed on its body (a fixed obstacle has ``J = 0``). With Pinocchio's ``WORLD`` joint Jacobian
``[J_lin; J_ang]`` (``data.J``, columns of the body's supporting joints), the point ``p`` moves at
``J_lin v + (J_ang v) x p``, so ``n^T J_X = n^T J_lin + (p x n)^T J_ang``.

Faverjon-Tournassoud's velocity damper, for every pair with ``d < d_i`` (the influence distance)::

    d_dot >= -xi (d - d_s) / (d_i - d_s)     <=>     -n^T (J_B - J_A) v <= xi (d - d_s) / (d_i - d_s)

with the safety distance ``d_s`` [m] and the approach speed ``xi`` [m/s] at ``d = d_i``. At ``d = d_s`` the
approach rate is zero; inside ``d_s`` the row pushes the pair apart. In discrete time (``v`` held over
``dt``) the distance falls by at most about ``xi dt (d - d_s)/(d_i - d_s)`` plus second-order terms
per tick, so ``d >= d_s - O(dt^2)``: the tests check ``d >= d_s - 1e-4 m`` at 1 kHz.

The references (Faverjon and Tournassoud, ICRA 1987; Kanoun et al., ICRA 2009) and the derivation are in
the project's ``collision-and-retiming-math`` notes; the rows are checked against finite differences
of the distance in ``tests/test_collision_limit.py``.

:class:`CollisionLimit` implements the IK's extra-limit protocol
``constraint(model, data, q, v_prev, dt) -> (G, h) | None``, called after
``pin.computeJointJacobians`` and ``pin.updateFramePlacements`` ran on that model and data.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from planner import _numba_cache
from planner.collision.distance import (
    COLLISION_COMPILE_SECONDS,
    COLLISION_KERNELS,
    CapsuleKinematics,
    _pair_distances,
    _run_distances,
    _tick_rows,
    damper_rows,
    obstacle_arrays,
)
from planner.collision.geometry import Obstacle, link_capsules
from planner.collision.pairs import PairSet, self_collision_pairs
from planner.collision.settings import CollisionSettings
from planner.errors import InputError
from planner.ik.backends import solve_with_rows

__all__ = ["COLLISION_COMPILE_SECONDS", "COLLISION_KERNELS", "CollisionLimit", "CollisionSettings",
           "solve_with_rows"]


class CollisionLimit:
    """Self-collision and obstacle avoidance as QP rows (see the module docstring).

    Args:
        robot: a :class:`robots.Robot` (its collision model gives the link capsules).
        obstacles: :class:`~planner.collision.geometry.Obstacle` objects (world frame).
        self_collision: include the robot's self-collision pairs (:mod:`planner.collision.pairs`).
        settings: :class:`CollisionSettings` (distances and approach speed), or keyword overrides.
        srdf: passed to :func:`~planner.collision.pairs.self_collision_pairs`.
        disabled: extra ``(link, link)`` self pairs to leave out.

    Obstacles are paired with every link not fixed to the world (those cannot move away), except the
    links an obstacle lists in its ``ignore`` (e.g. the table and the UR5's shoulder, which only turns
    about the vertical: its distance to a horizontal table never changes).

    Attributes:
        name: ``"collision"``.
        capsules: the link capsules; self_pairs: the :class:`~planner.collision.pairs.PairSet`.
        body_pairs: ``(P, 2)`` int, geometry indices ``(i, j)`` or ``(i, -1 - o)`` for obstacle ``o``;
            pair_names: their ``(name, name)``.
        pairs: the capsule pairs of the kernels, ``(i, j)`` / ``(i, -1 - o)``, grouped by body pair;
            pair_owner: the body pair of each.
    """

    name = "collision"

    def __init__(
        self,
        robot: Any,
        obstacles: Any = (),
        *,
        self_collision: bool = True,
        settings: CollisionSettings | None = None,
        srdf: Any = True,
        disabled: Any = (),
        **overrides: float,
    ) -> None:
        _numba_cache.announce("collision", COLLISION_KERNELS, COLLISION_COMPILE_SECONDS)
        self.settings = settings or CollisionSettings(**overrides)
        if settings is not None and overrides:
            from dataclasses import replace

            self.settings = replace(settings, **overrides)
        if isinstance(obstacles, (str, bytes, os.PathLike, Obstacle)):  # a path read as its characters
            raise InputError(f"obstacles must be a list of Obstacle (planner.load_obstacles(path) reads a "
                             f"scene file), got {type(obstacles).__name__} {obstacles!r}"[:300],
                             item="obstacles")  # fmt: skip
        self.obstacles = tuple(obstacles)
        for i, o in enumerate(self.obstacles):
            if not isinstance(o, Obstacle):
                raise InputError(
                    f"obstacles[{i}] must be an Obstacle, got {type(o).__name__}", item=f"obstacles[{i}]"
                )
        names = [o.name for o in self.obstacles]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InputError(
                f"obstacle names must be unique; repeated: {', '.join(dup)}", item=f"obstacle '{dup[0]}'"
            )
        self.capsules = link_capsules(robot)
        self.self_pairs = (
            self_collision_pairs(robot, self.capsules, srdf=srdf, disabled=disabled)
            if self_collision
            else PairSet((), (), "self-collision off")
        )
        links = {c.link for c in self.capsules}
        body_pairs = list(self.self_pairs.pairs)
        pair_names = list(self.self_pairs.names)
        first: dict[int, Any] = {}
        for c in self.capsules:
            first.setdefault(c.geometry, c)
        for o_idx, o in enumerate(self.obstacles):
            ignore = set(o.ignore)
            unknown = sorted(ignore - links)
            if unknown:
                raise InputError(
                    f"obstacle '{o.name}': ignore names unknown link {unknown[0]!r}; links: "
                    f"{', '.join(sorted(links))}",
                    item=f"obstacle '{o.name}'",
                )
            for g, c in first.items():
                if c.joint == 0 or c.link in ignore:
                    continue
                body_pairs.append((g, -1 - o_idx))
                pair_names.append((c.name, o.name))
        self.body_pairs = np.array(body_pairs, dtype=np.int64).reshape(-1, 2)
        self.pair_names = tuple(pair_names)
        caps_of: dict[int, list[int]] = {}
        for i, c in enumerate(self.capsules):
            caps_of.setdefault(c.geometry, []).append(i)
        pairs, owner = [], []
        for p, (ga, gb) in enumerate(body_pairs):
            for i in caps_of[ga]:
                for j in caps_of[gb] if gb >= 0 else [gb]:
                    pairs.append((i, j))
                    owner.append(p)
        self.pairs = np.array(pairs, dtype=np.int64).reshape(-1, 2)  # capsule pairs, grouped by body pair
        self.pair_owner = np.array(owner, dtype=np.int64)
        self._starts = (
            np.flatnonzero(np.r_[True, np.diff(self.pair_owner) != 0]) if owner else np.zeros(0, int)
        )
        self.radii = np.array([c.radius for c in self.capsules])
        self._obs = obstacle_arrays(self.obstacles)
        model = robot.model
        nv = model.nv
        self.masks = np.zeros((len(self.capsules), nv))
        for i, c in enumerate(self.capsules):
            for jid in model.supports[c.joint]:
                if jid > 0:
                    jm = model.joints[jid]
                    self.masks[i, jm.idx_v : jm.idx_v + jm.nv] = 1.0
        P = len(self.pairs)
        self._G = np.zeros((P, nv))
        self._h = np.zeros(P)
        self.kinematics = CapsuleKinematics(model, self.capsules)
        self._d, self._pa, self._pb, self._n = (
            np.zeros(P),
            np.zeros((P, 3)),
            np.zeros((P, 3)),
            np.zeros((P, 3)),
        )
        # the arguments of the whole-chain kernels (_run_distances, _tick_rows) around q: the chain's
        # constants, then its work arrays, the capsules, the obstacles and the pair outputs (all kept)
        kin = self.kinematics
        self._chain = (kin.parents, kin.R0, kin.p0, kin.axes, kin.idx)
        self._chain_rest = (kin._Rj, kin._pj, kin._E, kin.cjoint, kin.ca, kin.cb, kin.A, kin.B, self.radii,
                            self.pairs, *self._obs, self._d, self._pa, self._pb, self._n)  # fmt: skip

    def __len__(self) -> int:
        """The number of body pairs (each has one capsule pair or more)."""
        return len(self.body_pairs)

    def body_distances(self, q: Any) -> np.ndarray:
        """The capsule distance of each body pair at ``q`` [m], ``(len(self),)``: the smallest over its
        capsule pairs, a lower bound of the mesh distance."""
        if not len(self.pairs):
            return np.zeros(0)
        return np.minimum.reduceat(self.distances(q)[0], self._starts)

    def run_distances(self, q: Any) -> np.ndarray:
        """:meth:`body_distances` at every row of ``q`` ``(N, nq)`` [rad]: ``(N, len(self))`` [m]. One
        compiled call for an arm of revolute joints (the capsule kinematics' chain), else a loop."""
        q = np.array(q, dtype=float, order="C")  # writable too (a run's arrays are read-only): one signature
        N, P = len(q), len(self)
        if not len(self.pairs):
            return np.zeros((N, P))
        kin = self.kinematics
        if not kin.compiled:
            return np.array([self.body_distances(qk) for qk in q]).reshape(N, P)
        out = np.empty((N, P))
        _run_distances(*self._chain, q, *self._chain_rest, self._starts, out)
        return out

    def tick_meets(self, data: Any, q: np.ndarray, x: np.ndarray) -> int:
        """The tracking loop's collision tick in one compiled call (:func:`~planner.collision.distance.
        _tick_rows`): the rows of :meth:`constraint` at ``q`` (``data.J`` from
        ``pin.computeJointJacobians`` at ``q``), then whether the command ``x`` [rad/s] meets them.
        Returns the number of rows when it does (0: none), else ``-1 - rows``. Only for an arm whose
        chain is compiled (``self.kinematics.compiled``); ``q`` and ``x`` writable C float64."""
        s = self.settings
        return int(_tick_rows(*self._chain, q, *self._chain_rest, data.J, self.masks,
                              float(s.influence_distance), float(s.safety_distance),
                              float(s.approach_speed), self._G, self._h, x))  # fmt: skip

    def distances(self, q: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``d (P,)`` [m], witness points ``p_A``, ``p_B`` ``(P, 3)``, normals ``(P, 3)`` at ``q``
        (arrays reused by the next call: copy to keep them)."""
        A, B = self.kinematics.ends(q)
        _pair_distances(A, B, self.radii, self.pairs, *self._obs, self._d, self._pa, self._pb, self._n)
        return self._d, self._pa, self._pb, self._n

    def constraint(
        self, model: Any, data: Any, q: Any, v_prev: Any, dt: float
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Rows ``G v <= h`` [m/s] for the pairs within the influence distance, or None.

        Reads ``data.J`` (``pin.computeJointJacobians`` has run at ``q``); the capsules' placements
        come from ``q`` by :class:`~planner.collision.distance.CapsuleKinematics`.
        """
        if not len(self.pairs):
            return None
        d, pa, pb, n = self.distances(q)
        s = self.settings
        m = damper_rows(
            data.J,
            self.masks,
            self.pairs,
            d,
            pa,
            pb,
            n,
            float(s.influence_distance),  # floats: one compiled signature, also for int settings
            float(s.safety_distance),
            float(s.approach_speed),
            self._G,
            self._h,
        )
        if m == 0:
            return None
        return self._G[:m].copy(), self._h[:m].copy()

