"""Obstacle shapes and the fast link representation: one capsule fitted around each collision body.

An :class:`Obstacle` is a fixed body of the environment, in the world frame: a ``box`` (full sizes
``[sx, sy, sz]`` [m]), a ``sphere`` (radius [m]), a ``capsule`` or ``cylinder`` (``[r, length]`` [m],
along the obstacle's z axis), a ``plane`` (``[nx, ny, nz, offset]``: the half-space ``n . p <= offset``
is solid, ``n`` normalized here) or a ``mesh`` (a file path; the collision limit uses its oriented
bounding box, the verdict the mesh itself).

The robot's collision bodies (triangle meshes for the URs) are replaced in the hot loop by capsules
(:func:`fit_capsule`): a segment ``[a, b]`` in the parent joint's frame and a radius such that every
vertex of the body lies inside. A capsule is convex, so it contains the body's convex hull and hence the
body: the capsule distance is a lower bound of the true (mesh) distance, never above it. How far below
is the approximation error, measured by :mod:`planner.collision.clearance` against coal on the meshes.
"""

from __future__ import annotations

import math
import reprlib
import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.errors import InputError

__all__ = ["SHAPES", "LinkCapsule", "Obstacle", "fit_capsule", "fit_capsules", "link_capsules"]

#: the obstacle shapes and the number of size values each takes
SHAPES = {"box": 3, "sphere": 1, "capsule": 2, "cylinder": 2, "plane": 4, "mesh": 0}

_RIGID_TOLERANCE = 1e-6  # max|R^T R - I| accepted for an obstacle's rotation


def _numbers(value: Any, item: str, what: str) -> np.ndarray:
    """``value`` as a float array, or an InputError naming the obstacle and the field (text, a huge
    int or a ragged list would escape from numpy as ValueError, OverflowError or TypeError)."""
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        got = reprlib.repr(value)
        raise InputError(f"{item}: {what} must be numbers, got {got} ({exc})", item=item) from None


@dataclass(frozen=True, eq=False)
class Obstacle:
    """A fixed obstacle in the world frame (validated on construction).

    Attributes:
        name: a unique name, used in pairs and reasons.
        shape: one of :data:`SHAPES`.
        size: the shape's numbers (see the module docstring) [m]; ``()`` for a mesh.
        rotation: obstacle to world, ``(3, 3)`` (identity for a plane).
        position: origin [m], world, ``(3,)`` (zeros for a plane).
        mesh: the mesh file for ``shape == "mesh"``, else None.
        scale: the mesh's scale factors, ``(3,)``.
        ignore: names of robot links never paired with this obstacle (e.g. a link resting on it).
    """

    name: str
    shape: str
    size: tuple[float, ...] = ()
    rotation: Any = None
    position: Any = None
    mesh: str | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ignore: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InputError(f"an obstacle needs a non-empty name, got {self.name!r}", item="obstacle")
        item = f"obstacle '{self.name}'"
        if self.shape not in SHAPES:
            raise InputError(f"{item}: unknown shape {self.shape!r}; known: {', '.join(SHAPES)}", item=item)
        size = tuple(float(x) for x in np.atleast_1d(_numbers(self.size, item, "size")))
        if len(size) != SHAPES[self.shape]:
            raise InputError(
                f"{item}: a {self.shape} takes {SHAPES[self.shape]} size values, got {len(size)}", item=item
            )
        if not all(math.isfinite(x) for x in size):
            raise InputError(f"{item}: sizes must be finite, got {list(size)}", item=item)
        if self.shape == "plane":
            n = np.array(size[:3])
            norm = float(np.linalg.norm(n))
            if norm < 1e-9:
                raise InputError(
                    f"{item}: the plane's normal must be non-zero, got {list(size[:3])}", item=item
                )
            size = (*(n / norm).tolist(), size[3] / norm)
        elif any(x <= 0.0 for x in size):
            raise InputError(f"{item}: sizes must be > 0 [m], got {list(size)}", item=item)
        if self.shape == "mesh":
            if not isinstance(self.mesh, str) or not self.mesh:
                raise InputError(f"{item}: a mesh obstacle needs the mesh file path", item=item)
            sc = _numbers(self.scale, item, "scale")
            if sc.shape != (3,) or not np.all(np.isfinite(sc)) or np.any(sc <= 0):
                raise InputError(f"{item}: scale must be 3 finite numbers > 0, got {self.scale!r}", item=item)
            object.__setattr__(self, "scale", tuple(float(x) for x in sc))
        object.__setattr__(self, "size", size)
        if isinstance(self.ignore, str) or not all(isinstance(x, str) for x in self.ignore):
            raise InputError(f"{item}: ignore must be a list of link names, got {self.ignore!r}", item=item)
        object.__setattr__(self, "ignore", tuple(self.ignore))
        R = np.eye(3) if self.rotation is None else _numbers(self.rotation, item, "rotation")
        p = np.zeros(3) if self.position is None else _numbers(self.position, item, "position")
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise InputError(
                f"{item}: rotation must be a finite (3, 3) matrix, got shape {R.shape}", item=item
            )
        err = float(np.max(np.abs(R.T @ R - np.eye(3))))
        if err > _RIGID_TOLERANCE or np.linalg.det(R) <= 0:
            raise InputError(
                f"{item}: the pose is not a rigid transform: max|R^T R - I| = {err:.3g} "
                f"(allowed {_RIGID_TOLERANCE:g}), det = {np.linalg.det(R):.6g}",
                item=item,
            )
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InputError(
                f"{item}: position must be 3 finite numbers [m], got {self.position!r}", item=item
            )
        if self.shape == "plane" and (self.rotation is not None or self.position is not None):
            if not (np.allclose(R, np.eye(3)) and np.allclose(p, 0.0)):
                raise InputError(
                    f"{item}: a plane takes no pose (its size is [nx, ny, nz, offset])", item=item
                )
        u, _, vt = np.linalg.svd(R)
        for name, arr in (("rotation", u @ vt), ("position", p)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def box(cls, name: str, size: Any, position: Any, rotation: Any = None, *, ignore: Any = ()) -> Obstacle:
        """A box of full sizes ``size`` [m] centred at ``position``."""
        return cls(name, "box", size, rotation, position, ignore=tuple(ignore))

    @classmethod
    def plane(cls, name: str, normal: Any, offset: float) -> Obstacle:
        """The solid half-space ``normal . p <= offset``."""
        n = np.ravel(_numbers(normal, f"obstacle '{name}'", "normal")).tolist()
        return cls(name, "plane", (*n, offset))

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """An oriented box containing the obstacle: rotation, centre [m], half sizes [m] (mesh: from
        its vertices; others: their own extent)."""
        if self.shape == "box":
            return self.rotation, self.position, np.array(self.size) / 2
        if self.shape == "sphere":
            return self.rotation, self.position, np.full(3, self.size[0])
        if self.shape in ("capsule", "cylinder"):
            r, length = self.size
            extra = r if self.shape == "capsule" else 0.0
            return self.rotation, self.position, np.array([r, r, length / 2 + extra])
        if self.shape == "mesh":
            v = mesh_vertices(self.mesh or "", self.scale)
            lo, hi = v.min(axis=0), v.max(axis=0)
            centre = self.rotation @ ((lo + hi) / 2) + self.position
            return self.rotation, centre, np.maximum((hi - lo) / 2, 1e-9)
        raise InputError(
            f"obstacle '{self.name}': a plane has no bounding box", item=f"obstacle '{self.name}'"
        )


def mesh_vertices(path: str, scale: Any = (1.0, 1.0, 1.0)) -> np.ndarray:
    """The vertices of a mesh file [m], ``(n, 3)``, in the mesh's frame (read by coal)."""
    import coal

    try:
        bvh = coal.MeshLoader().load(path, np.asarray(scale, dtype=float))
    except Exception as exc:  # coal raises a plain RuntimeError for a missing or unreadable file
        raise InputError(f"cannot read mesh {path!r}: {exc}", item=path) from None
    return np.array(bvh.vertices(), dtype=float).reshape(-1, 3)


@dataclass(frozen=True)
class LinkCapsule:
    """A capsule around one collision body, fixed to its parent joint.

    Attributes:
        name: the collision geometry's name (e.g. ``forearm_link_0``).
        link: the body (link) it belongs to, for SRDF pairs.
        joint: index of the parent joint in the Pinocchio model.
        a, b: the segment's ends [m] in the joint frame, ``(3,)``.
        radius: [m].
        geometry: index of the body in ``robot.collision_model.geometryObjects`` (a body may have
            several capsules).
    """

    name: str
    link: str
    joint: int
    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float
    geometry: int = 0


def fit_capsule(points: Any) -> tuple[np.ndarray, np.ndarray, float]:
    """The smallest-volume capsule found around ``points`` ``(n, 3)`` [m]: ends ``a``, ``b`` and radius.

    Candidates: each principal axis of the points and each axis of their frame (the joint frame: a joint
    housing is a cylinder along the joint axis), and 41 radii from the largest radial distance
    ``rho_max`` to ``1.5 rho_max``. For an axis and a radius ``r`` the segment is as short as containment
    allows: a vertex at axial ``t_i`` and radial ``rho_i`` is inside when
    ``a - s_i <= t_i <= b + s_i``, ``s_i = sqrt(r^2 - rho_i^2)``. Every point is inside the result
    (with a 1e-9 m margin; tested).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    centre = pts.mean(axis=0)
    x = pts - centre
    axes = np.linalg.svd(x, full_matrices=False)[2] if len(pts) > 1 else np.eye(3)
    best: tuple[float, np.ndarray, np.ndarray, float] = (np.inf, centre, centre, 0.0)
    for axis in np.vstack([axes, np.eye(3)]):
        t = x @ axis
        rho = np.linalg.norm(x - np.outer(t, axis), axis=1)
        rho_max = max(float(rho.max()), 1e-6)
        r = np.linspace(rho_max, 1.5 * rho_max + 1e-6, 41)[:, None]
        s = np.sqrt(np.maximum(r * r - rho * rho, 0.0))
        lo, hi = np.min(t + s, axis=1), np.max(t - s, axis=1)
        length = np.maximum(hi - lo, 0.0)
        volume = np.pi * r[:, 0] ** 2 * length + 4.0 / 3.0 * np.pi * r[:, 0] ** 3
        k = int(np.argmin(volume))
        if lo[k] > hi[k]:  # a sphere-like cloud: one centre point
            mid = 0.5 * (lo[k] + hi[k])
            rk = float(np.max(np.linalg.norm(x - mid * axis, axis=1)))
            vk, a, b = 4.0 / 3.0 * np.pi * rk**3, centre + mid * axis, centre + mid * axis
        else:
            rk, vk, a, b = float(r[k, 0]), float(volume[k]), centre + lo[k] * axis, centre + hi[k] * axis
        if vk < best[0]:
            best = (vk, a, b, rk)
    _, a, b, rk = best
    return a, b, rk + 1e-9


def fit_capsules(
    points: Any, triangles: Any = None, *, max_count: int = 3
) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """A few capsules whose union contains the body: ``k <= max_count`` slices along its main axis.

    With ``triangles`` ``(t, 3)`` (vertex indices) each triangle goes to the slice of its centroid and its
    three vertices to that slice's capsule, so every triangle lies in one (convex) capsule and the union
    contains the whole surface; without triangles (a point set: a box's corners) one capsule is used.
    The slices are equal in length; the result is the count of smallest total volume, each extra capsule
    charged 10 %.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    one = [fit_capsule(pts)]
    if triangles is None or max_count < 2 or len(pts) < 8:
        return one
    tri = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    centre = pts.mean(axis=0)
    axis = np.linalg.svd(pts - centre, full_matrices=False)[2][0]
    tc = (pts[tri].mean(axis=1) - centre) @ axis
    best, best_cost = one, _volume(one)
    for k in range(2, max_count + 1):
        for cuts in (np.linspace(tc.min(), tc.max(), k + 1)[1:-1],):
            slot = np.searchsorted(cuts, tc, side="right")
            caps = [fit_capsule(pts[np.unique(tri[slot == i])]) for i in range(k) if np.any(slot == i)]
            cost = _volume(caps) * (1.0 + 0.1 * (len(caps) - 1))
            if cost < best_cost:
                best, best_cost = caps, cost
    return best


def _volume(caps: list[tuple[np.ndarray, np.ndarray, float]]) -> float:
    return sum(
        math.pi * r * r * float(np.linalg.norm(b - a)) + 4.0 / 3.0 * math.pi * r**3 for a, b, r in caps
    )


def _triangles(geometry: Any) -> np.ndarray | None:
    n = int(getattr(geometry, "num_tris", 0) or 0)
    if not n or not hasattr(geometry, "tri_indices"):
        return None
    return np.array([[geometry.tri_indices(i)[k] for k in range(3)] for i in range(n)], dtype=np.int64)


def _body_points(geometry: Any) -> np.ndarray:
    """Points whose convex hull contains a coal geometry, in its own frame."""
    import coal

    if isinstance(geometry, coal.Box):
        h = np.asarray(geometry.halfSide, dtype=float)
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    if isinstance(geometry, coal.Sphere):  # the bounding cube's corners: conservative
        return (
            np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * geometry.radius
        )
    if isinstance(geometry, (coal.Cylinder, coal.Capsule)):
        r, hl = float(geometry.radius), float(geometry.halfLength)
        ang = np.linspace(0, 2 * np.pi, 65)[:-1]
        ring = np.stack([r / np.cos(np.pi / 64) * np.cos(ang), r / np.cos(np.pi / 64) * np.sin(ang)], axis=1)
        extra = r if isinstance(geometry, coal.Capsule) else 0.0
        return np.vstack([np.column_stack([ring, np.full(64, z)]) for z in (-hl - extra, hl + extra)])
    if hasattr(geometry, "vertices"):
        return np.array(geometry.vertices(), dtype=float).reshape(-1, 3)
    raise InputError(
        f"cannot fit a capsule to a {type(geometry).__name__} collision geometry",
        item=type(geometry).__name__,
    )


_FITTED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # robot -> {max_per_body: capsules}


def link_capsules(robot: Any, *, max_per_body: int = 3) -> tuple[LinkCapsule, ...]:
    """The capsules of every geometry of ``robot.collision_model`` (:func:`fit_capsules`, up to
    ``max_per_body`` each), in its order; ``LinkCapsule.geometry`` is the geometry's index. Fitted once
    per robot object (a few tenths of a second for the UR5) and kept while the robot lives."""
    try:
        return _FITTED[robot][max_per_body]
    except (KeyError, TypeError):
        pass
    out = _fit_links(robot, max_per_body)
    try:
        _FITTED.setdefault(robot, {})[max_per_body] = out
    except TypeError:  # an object that cannot be weakly referenced: not cached
        pass
    return out


def _fit_links(robot: Any, max_per_body: int) -> tuple[LinkCapsule, ...]:
    cm = robot.collision_model
    model = robot.model
    out = []
    for gi, g in enumerate(cm.geometryObjects):
        pts = _body_points(g.geometry) * np.asarray(g.meshScale, dtype=float)
        M = g.placement
        pts_joint = pts @ np.asarray(M.rotation).T + np.asarray(M.translation)
        link = model.frames[g.parentFrame].name if g.parentFrame < len(model.frames) else g.name
        for a, b, r in fit_capsules(pts_joint, _triangles(g.geometry), max_count=max_per_body):
            out.append(LinkCapsule(g.name, link, int(g.parentJoint), tuple(a), tuple(b), r, gi))
    return tuple(out)
