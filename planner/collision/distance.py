"""Compiled signed distances with witness points: link capsules against each other and against obstacles.

For a pair (A, B) the kernels return the signed distance ``d`` [m] (negative: penetration depth), the
witness points ``p_A`` on A and ``p_B`` on B (world, [m]) and the unit normal ``n`` from A to B, the
direction in which ``d`` grows when B moves (``d_dot = n^T (v_B - v_A)``; for ``d <= 0`` the normal
pointing out of A, i.e. ``-grad`` of B's signed distance field). A is always a link capsule.

- capsule-capsule: closest points of the two segments (Ericson, *Real-Time Collision Detection*, 5.1.9),
  ``d = |c_B - c_A| - r_A - r_B``;
- capsule-sphere: closest point of the segment to the centre;
- capsule-plane: ``min(n . a, n . b) - offset - r`` (linear along the segment);
- capsule-box, capsule-cylinder: the box's / cylinder's signed distance field is convex, so its minimum
  along the capsule's segment is found by golden-section search (50 steps: ``0.618^50 < 4e-11`` of the
  segment), then ``d = sdf - r``;
- capsule-capsule obstacle: as capsule-capsule.

Obstacle kinds (``OBSTACLE_KIND``): 0 sphere, 1 capsule, 2 box, 3 cylinder, 4 plane; a mesh obstacle is
its oriented bounding box here (conservative: the box contains the mesh).
"""

from __future__ import annotations

import os
from typing import Any

import numba as nb
import numpy as np

from planner import _numba_cache

_numba_cache.configure(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # planner/

__all__ = [
    "COLLISION_COMPILE_SECONDS",
    "COLLISION_KERNELS",
    "OBSTACLE_KIND",
    "capsule_world",
    "damper_rows",
    "obstacle_arrays",
    "pair_distances",
    "segment_distance",
]

OBSTACLE_KIND = {"sphere": 0, "capsule": 1, "box": 2, "cylinder": 3, "plane": 4, "mesh": 2}

_EPS = 1e-12
_GOLDEN_STEPS = 50  # 0.618^50 < 4e-11 of the segment


@nb.njit(cache=True)
def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


@nb.njit(cache=True)
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


# vectors are 3-tuples inside the kernels: no heap allocation per operation
@nb.njit(cache=True)
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@nb.njit(cache=True)
def _axpy(s, x, y):
    """y + s x."""
    return (y[0] + s * x[0], y[1] + s * x[1], y[2] + s * x[2])


@nb.njit(cache=True)
def _row(M, i):
    return (M[i, 0], M[i, 1], M[i, 2])


@nb.njit(cache=True)
def _seg_seg(p1, q1, p2, q2):
    """Closest points of segments [p1, q1] and [p2, q2]: (s, t) parameters in [0, 1]."""
    d1 = _sub(q1, p1)
    d2 = _sub(q2, p2)
    r = _sub(p1, p2)
    a = _dot(d1, d1)
    e = _dot(d2, d2)
    f = _dot(d2, r)
    if a <= _EPS and e <= _EPS:
        return 0.0, 0.0
    if a <= _EPS:
        return 0.0, _clamp(f / e, 0.0, 1.0)
    c = _dot(d1, r)
    if e <= _EPS:
        return _clamp(-c / a, 0.0, 1.0), 0.0
    b = _dot(d1, d2)
    denom = a * e - b * b
    s = _clamp((b * f - c * e) / denom, 0.0, 1.0) if denom > _EPS * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = _clamp(-c / a, 0.0, 1.0)
    elif t > 1.0:
        t = 1.0
        s = _clamp((b - c) / a, 0.0, 1.0)
    return s, t


@nb.njit(cache=True)
def _any_normal(u):
    """A unit vector perpendicular to u (x when u is zero)."""
    w = (0.0, -u[2], u[1]) if abs(u[0]) < 0.9 else (u[2], 0.0, -u[0])  # u x e_x or u x e_y, up to sign
    nw = np.sqrt(_dot(w, w))
    return (w[0] / nw, w[1] / nw, w[2] / nw) if nw > _EPS else (1.0, 0.0, 0.0)


@nb.njit(cache=True)
def _normal(v, u):
    nv = np.sqrt(_dot(v, v))
    if nv > _EPS:
        return nv, (v[0] / nv, v[1] / nv, v[2] / nv)
    return nv, _any_normal(u)


@nb.njit(cache=True)
def _sdf_value(kind, x0, x1, x2, h0, h1, h2):
    """Signed distance of a local point to a box (half sizes h) or a cylinder (h0 radius, h1 half length)."""
    if kind == 2:
        q0, q1, q2 = abs(x0) - h0, abs(x1) - h1, abs(x2) - h2
        m = max(q0, max(q1, q2))
        if m > 0.0:
            a, b, c = max(q0, 0.0), max(q1, 0.0), max(q2, 0.0)
            return np.sqrt(a * a + b * b + c * c)
        return m
    dr = np.sqrt(x0 * x0 + x1 * x1) - h0
    dz = abs(x2) - h1
    if dr > 0.0 or dz > 0.0:
        a, b = max(dr, 0.0), max(dz, 0.0)
        return np.sqrt(a * a + b * b)
    return max(dr, dz)


@nb.njit(cache=True)
def _closest_local(kind, x, h):
    """The closest surface point (local) of the box / cylinder to the local point x."""
    c0, c1, c2 = x
    if kind == 2:
        q0, q1, q2 = abs(x[0]) - h[0], abs(x[1]) - h[1], abs(x[2]) - h[2]
        if max(q0, max(q1, q2)) > 0.0:
            return (_clamp(c0, -h[0], h[0]), _clamp(c1, -h[1], h[1]), _clamp(c2, -h[2], h[2]))
        if q0 >= q1 and q0 >= q2:
            return (h[0] if c0 >= 0.0 else -h[0], c1, c2)
        if q1 >= q2:
            return (c0, h[1] if c1 >= 0.0 else -h[1], c2)
        return (c0, c1, h[2] if c2 >= 0.0 else -h[2])
    r, hl = h[0], h[1]
    rho = np.sqrt(c0 * c0 + c1 * c1)
    ux, uy = (c0 / rho, c1 / rho) if rho > _EPS else (1.0, 0.0)
    dr, dz = rho - r, abs(c2) - hl
    if dr > 0.0 or dz > 0.0:
        cr = min(rho, r)
        return (ux * cr, uy * cr, _clamp(c2, -hl, hl))
    if dr > dz:
        return (ux * r, uy * r, c2)
    return (c0, c1, hl if c2 >= 0.0 else -hl)


@nb.njit(cache=True)
def _capsule_obstacle(a, b, r, kind, R, p, prm):
    """(d, p_A, p_B, n) of a capsule (segment a-b, radius r) against one obstacle (tuples)."""
    u = _sub(b, a)
    pc = (p[0], p[1], p[2])
    if kind == 4:  # plane: n . x <= offset is solid, s(x) = n . x - offset its signed distance
        nrm = (prm[0], prm[1], prm[2])
        y = a if _dot(nrm, a) <= _dot(nrm, b) else b  # linear along the segment: the lower end
        s = _dot(nrm, y) - prm[3]
        n = (-nrm[0], -nrm[1], -nrm[2])
        return s - r, _axpy(r, n, y), _axpy(-s, nrm, y), n
    if kind == 0 or kind == 1:  # sphere centre / capsule segment
        if kind == 0:
            uu = _dot(u, u)
            t = _clamp(_dot(_sub(pc, a), u) / uu, 0.0, 1.0) if uu > _EPS else 0.0
            y = _axpy(t, u, a)
            c = pc
        else:
            e = (R[0, 2] * 0.5 * prm[1], R[1, 2] * 0.5 * prm[1], R[2, 2] * 0.5 * prm[1])
            e0 = _sub(pc, e)
            s1, t1 = _seg_seg(a, b, e0, _axpy(1.0, e, pc))
            y = _axpy(s1, u, a)
            c = _axpy(2.0 * t1, e, e0)
        rb = prm[0]
        nv, n = _normal(_sub(c, y), u)
        return nv - r - rb, _axpy(r, n, y), _axpy(-rb, n, c), n
    # box or cylinder: golden-section search of the convex sdf along the segment, in the local frame
    w = _sub(a, pc)
    la0 = R[0, 0] * w[0] + R[1, 0] * w[1] + R[2, 0] * w[2]
    la1 = R[0, 1] * w[0] + R[1, 1] * w[1] + R[2, 1] * w[2]
    la2 = R[0, 2] * w[0] + R[1, 2] * w[1] + R[2, 2] * w[2]
    lu0 = R[0, 0] * u[0] + R[1, 0] * u[1] + R[2, 0] * u[2]
    lu1 = R[0, 1] * u[0] + R[1, 1] * u[1] + R[2, 1] * u[2]
    lu2 = R[0, 2] * u[0] + R[1, 2] * u[1] + R[2, 2] * u[2]
    h0, h1, h2 = prm[0], prm[1], prm[2]
    g = 0.6180339887498949
    lo, hi = 0.0, 1.0
    x1 = hi - g * (hi - lo)
    x2 = lo + g * (hi - lo)
    f1 = _sdf_value(kind, la0 + x1 * lu0, la1 + x1 * lu1, la2 + x1 * lu2, h0, h1, h2)
    f2 = _sdf_value(kind, la0 + x2 * lu0, la1 + x2 * lu1, la2 + x2 * lu2, h0, h1, h2)
    for _ in range(_GOLDEN_STEPS):
        if f1 <= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - g * (hi - lo)
            f1 = _sdf_value(kind, la0 + x1 * lu0, la1 + x1 * lu1, la2 + x1 * lu2, h0, h1, h2)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + g * (hi - lo)
            f2 = _sdf_value(kind, la0 + x2 * lu0, la1 + x2 * lu1, la2 + x2 * lu2, h0, h1, h2)
    best_t = 0.5 * (lo + hi)
    best_s = _sdf_value(kind, la0 + best_t * lu0, la1 + best_t * lu1, la2 + best_t * lu2, h0, h1, h2)
    for t in (0.0, 1.0):  # the ends, in case the minimum sits there
        s = _sdf_value(kind, la0 + t * lu0, la1 + t * lu1, la2 + t * lu2, h0, h1, h2)
        if s < best_s:
            best_t, best_s = t, s
    cl = _closest_local(kind, (la0 + best_t * lu0, la1 + best_t * lu1, la2 + best_t * lu2), (h0, h1, h2))
    c = (
        R[0, 0] * cl[0] + R[0, 1] * cl[1] + R[0, 2] * cl[2] + p[0],
        R[1, 0] * cl[0] + R[1, 1] * cl[1] + R[1, 2] * cl[2] + p[1],
        R[2, 0] * cl[0] + R[2, 1] * cl[1] + R[2, 2] * cl[2] + p[2],
    )
    y = _axpy(best_t, u, a)
    _, n = _normal(_sub(c, y), u)
    if best_s < 0.0:
        n = (-n[0], -n[1], -n[2])
    return best_s - r, _axpy(r, n, y), c, n


@nb.njit(cache=True)
def _put(M, k, v):
    M[k, 0], M[k, 1], M[k, 2] = v[0], v[1], v[2]


@nb.njit(cache=True)
def _pair_distances(A, B, rad, pairs, okind, oR, op, oprm, d, pa, pb, nrm):
    """Fill d, pa, pb, nrm for every pair; pairs[k] = (capsule i, capsule j) or (capsule i, -1 - obstacle)."""
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        ai, bi = _row(A, i), _row(B, i)
        if j >= 0:
            aj, bj = _row(A, j), _row(B, j)
            s, t = _seg_seg(ai, bi, aj, bj)
            ci = _axpy(s, _sub(bi, ai), ai)
            cj = _axpy(t, _sub(bj, aj), aj)
            nv, n = _normal(_sub(cj, ci), _sub(bi, ai))
            d[k] = nv - rad[i] - rad[j]
            _put(pa, k, _axpy(rad[i], n, ci))
            _put(pb, k, _axpy(-rad[j], n, cj))
            _put(nrm, k, n)
        else:
            o = -1 - j
            dk, pak, pbk, nk = _capsule_obstacle(ai, bi, rad[i], okind[o], oR[o], op[o], oprm[o])
            d[k] = dk
            _put(pa, k, pak)
            _put(pb, k, pbk)
            _put(nrm, k, nk)


@nb.njit(cache=True)
def _forward(parents, R0, p0, axes, idx, q, Rj, pj, E):
    """Placements of revolute joints (world): ``R_j = R_parent R0_j Rot(axis_j, q_j)``,
    ``p_j = R_parent p0_j + p_parent``. ``E`` ``(3, 3)`` is work space (no allocation in the kernel)."""
    for r in range(3):  # the identity, written out: np.eye costs ~5 s of compile in numba
        pj[0, r] = 0.0
        for col in range(3):
            Rj[0, r, col] = 1.0 if r == col else 0.0
    for j in range(1, parents.shape[0]):
        par = parents[j]
        x, y, z = axes[j, 0], axes[j, 1], axes[j, 2]
        th = q[idx[j]]
        c, s = np.cos(th), np.sin(th)
        C = 1.0 - c
        # Rodrigues
        E[0, 0], E[0, 1], E[0, 2] = c + x * x * C, x * y * C - z * s, x * z * C + y * s
        E[1, 0], E[1, 1], E[1, 2] = y * x * C + z * s, c + y * y * C, y * z * C - x * s
        E[2, 0], E[2, 1], E[2, 2] = z * x * C - y * s, z * y * C + x * s, c + z * z * C
        for r in range(3):
            for col in range(3):
                acc = 0.0
                for m in range(3):
                    t = 0.0
                    for l in range(3):  # noqa: E741
                        t += R0[j, m, l] * E[l, col]
                    acc += Rj[par, r, m] * t
                Rj[j, r, col] = acc
            pj[j, r] = (
                pj[par, r] + Rj[par, r, 0] * p0[j, 0] + Rj[par, r, 1] * p0[j, 1] + Rj[par, r, 2] * p0[j, 2]
            )


@nb.njit(cache=True)
def _ends(Rj, pj, cjoint, ca, cb, A, B):
    for i in range(cjoint.shape[0]):
        j = cjoint[i]
        for r in range(3):
            A[i, r] = pj[j, r] + Rj[j, r, 0] * ca[i, 0] + Rj[j, r, 1] * ca[i, 1] + Rj[j, r, 2] * ca[i, 2]
            B[i, r] = pj[j, r] + Rj[j, r, 0] * cb[i, 0] + Rj[j, r, 1] * cb[i, 1] + Rj[j, r, 2] * cb[i, 2]


@nb.njit(cache=True)
def _run_distances(parents, R0, p0, axes, idx, Q, Rj, pj, E, cjoint, ca, cb, A, B, rad, pairs, okind, oR,
                   op, oprm, d, pa, pb, nrm, starts, out):  # fmt: skip
    """``out[k, b]``: the smallest capsule distance [m] of body pair ``b`` at the configuration ``Q[k]``
    (``Q`` ``(N, nq)``), for a whole recorded run in one call: per row, the chain (:func:`_forward`),
    the segment ends (:func:`_ends`) and every capsule pair (:func:`_pair_distances`), whose pairs
    are grouped by body pair, pair ``b``'s from ``starts[b]`` on."""
    nb_ = starts.shape[0]
    P = pairs.shape[0]
    for k in range(Q.shape[0]):
        _forward(parents, R0, p0, axes, idx, Q[k], Rj, pj, E)
        _ends(Rj, pj, cjoint, ca, cb, A, B)
        _pair_distances(A, B, rad, pairs, okind, oR, op, oprm, d, pa, pb, nrm)
        for b in range(nb_):
            hi = starts[b + 1] if b + 1 < nb_ else P
            m = d[starts[b]]
            for i in range(starts[b] + 1, hi):
                if d[i] < m:
                    m = d[i]
            out[k, b] = m


@nb.njit(cache=True)
def _tick_rows(parents, R0, p0, axes, idx, q, Rj, pj, E, cjoint, ca, cb, A, B, rad, pairs, okind, oR, op,
               oprm, d, pa, pb, nrm, J, masks, d_i, d_s, xi, G, h, x):  # fmt: skip
    """The collision limit's tick in one call, for the tracking loop: the chain and the capsule ends at
    ``q``, every pair's distance, the damper rows ``G, h`` of the pairs within ``d_i`` (exactly as
    :meth:`~planner.collision.limit.CollisionLimit.constraint`), then whether the command ``x`` meets
    them. Returns the number of rows ``m`` when ``G[:m] x <= h[:m]`` (0: no row), else ``-1 - m``."""
    _forward(parents, R0, p0, axes, idx, q, Rj, pj, E)
    _ends(Rj, pj, cjoint, ca, cb, A, B)
    _pair_distances(A, B, rad, pairs, okind, oR, op, oprm, d, pa, pb, nrm)
    m = damper_rows(J, masks, pairs, d, pa, pb, nrm, d_i, d_s, xi, G, h)
    for r in range(m):
        s = 0.0
        for c in range(G.shape[1]):
            s += G[r, c] * x[c]
        if not s <= h[r]:
            return -1 - m
    return m


def pair_distances(
    A: np.ndarray, B: np.ndarray, radii: np.ndarray, pairs: np.ndarray, obstacles: tuple
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Signed distances [m], witness points on A and B (world, [m]) and normals A to B of every pair.

    Args:
        A, B: capsule segment ends in the world, ``(m, 3)`` each; radii ``(m,)`` [m].
        pairs: ``(P, 2)`` int, ``(i, j)`` for capsules i, j, or ``(i, -1 - o)`` for capsule i and obstacle o.
        obstacles: :func:`obstacle_arrays` of the obstacles.

    Returns:
        ``d (P,)``, ``p_A (P, 3)``, ``p_B (P, 3)``, ``n (P, 3)``.
    """
    P = pairs.shape[0]
    d, pa, pb, n = np.empty(P), np.empty((P, 3)), np.empty((P, 3)), np.empty((P, 3))
    kind, R, p, prm = obstacles
    _pair_distances(A, B, radii, pairs, kind, R, p, prm, d, pa, pb, n)
    return d, pa, pb, n


def obstacle_arrays(obstacles: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Kinds ``(k,)``, rotations ``(k, 3, 3)``, positions ``(k, 3)`` and parameters ``(k, 4)`` of the
    obstacles for the kernels (a mesh becomes its oriented bounding box; half sizes for boxes; ``[r,
    length]`` for capsules/cylinders except that cylinders store the half length)."""
    k = len(obstacles)
    kind = np.zeros(k, dtype=np.int64)
    R = np.tile(np.eye(3), (max(k, 1), 1, 1))[:k].copy()
    p = np.zeros((k, 3))
    prm = np.zeros((k, 4))
    for i, o in enumerate(obstacles):
        kind[i] = OBSTACLE_KIND[o.shape]
        if o.shape in ("box", "mesh"):
            R[i], p[i], prm[i, :3] = o.bounding_box()
        elif o.shape == "plane":
            prm[i] = o.size
        else:
            R[i], p[i] = o.rotation, o.position
            prm[i, 0] = o.size[0]
            if o.shape == "capsule":
                prm[i, 1] = o.size[1]
            elif o.shape == "cylinder":
                prm[i, 1] = 0.5 * o.size[1]
    return kind, R, p, prm


def segment_distance(
    a1: np.ndarray, b1: np.ndarray, a2: np.ndarray, b2: np.ndarray
) -> tuple[float, np.ndarray, np.ndarray]:
    """Distance [m] between segments [a1, b1] and [a2, b2] and their closest points."""
    a1, b1, a2, b2 = (np.asarray(x, dtype=float) for x in (a1, b1, a2, b2))
    s, t = _seg_seg(a1, b1, a2, b2)
    c1, c2 = a1 + s * (b1 - a1), a2 + t * (b2 - a2)
    return float(np.linalg.norm(c2 - c1)), c1, c2


def capsule_world(
    robot_or_model: Any, capsules: Any, q: Any, data: Any = None
) -> tuple[np.ndarray, np.ndarray]:
    """World segment ends ``(m, 3)``, ``(m, 3)`` of the capsules at configuration ``q`` (runs forward
    kinematics on ``data``, or on a fresh data)."""
    import pinocchio as pin

    model = getattr(robot_or_model, "model", robot_or_model)
    data = model.createData() if data is None else data
    pin.forwardKinematics(model, data, np.asarray(q, dtype=float))
    return capsule_ends(data, capsules)


def capsule_ends(data: Any, capsules: Any) -> tuple[np.ndarray, np.ndarray]:
    """World segment ends of the capsules from ``data.oMi`` (forward kinematics already run)."""
    m = len(capsules)
    A, B = np.empty((m, 3)), np.empty((m, 3))
    for i, c in enumerate(capsules):
        M = data.oMi[c.joint]
        R, t = M.rotation, M.translation
        A[i] = R @ np.asarray(c.a) + t
        B[i] = R @ np.asarray(c.b) + t
    return A, B


class CapsuleKinematics:
    """Compiled forward kinematics of the capsules' segment ends for arms of revolute joints.

    Reading ``data.oMi`` from Python costs about 2 us per joint; this evaluates the chain
    ``oMi[j] = oMi[parent] jointPlacement[j] Rot(axis_j, q_j)`` in one compiled call (checked against
    Pinocchio in the tests). Arms with other joint types read ``data.oMi`` after ``pin.forwardKinematics``.
    """

    def __init__(self, model: Any, capsules: Any) -> None:
        import pinocchio as pin

        nj = model.njoints
        self._model = model
        self.parents = np.array([model.parents[j] for j in range(nj)], dtype=np.int64)
        self.R0 = np.array([np.asarray(model.jointPlacements[j].rotation) for j in range(nj)])
        self.p0 = np.array([np.asarray(model.jointPlacements[j].translation) for j in range(nj)])
        self.axes = np.zeros((nj, 3))
        self.idx = np.zeros(nj, dtype=np.int64)
        self.compiled = True
        for j in range(1, nj):
            jm = model.joints[j]
            short = jm.shortname()
            self.idx[j] = jm.idx_q
            if short in ("JointModelRX", "JointModelRY", "JointModelRZ"):
                self.axes[j, "XYZ".index(short[-1])] = 1.0
            elif short == "JointModelRevoluteUnaligned":
                self.axes[j] = np.asarray(jm.axis, dtype=float)
            else:
                self.compiled = False
        self.cjoint = np.array([c.joint for c in capsules], dtype=np.int64)
        self.ca = np.array([c.a for c in capsules], dtype=float).reshape(-1, 3)
        self.cb = np.array([c.b for c in capsules], dtype=float).reshape(-1, 3)
        self.capsules = tuple(capsules)
        self._Rj = np.zeros((nj, 3, 3))
        self._pj = np.zeros((nj, 3))
        self._E = np.zeros((3, 3))
        self.A = np.zeros((len(capsules), 3))
        self.B = np.zeros((len(capsules), 3))
        self._data = model.createData()
        self._pin = pin
        self._q = np.zeros(model.nq)

    def ends(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World segment ends ``(m, 3)`` of the capsules at ``q`` (arrays reused between calls)."""
        self._q[:] = q  # a writable copy: one compiled specialization for every caller's array
        if self.compiled:
            _forward(self.parents, self.R0, self.p0, self.axes, self.idx, self._q, self._Rj, self._pj,
                     self._E)  # fmt: skip
        else:
            self._pin.forwardKinematics(self._model, self._data, self._q)
            for j in range(self._model.njoints):
                M = self._data.oMi[j]
                self._Rj[j] = M.rotation
                self._pj[j] = M.translation
        _ends(self._Rj, self._pj, self.cjoint, self.ca, self.cb, self.A, self.B)
        return self.A, self.B


@nb.njit(cache=True)
def damper_rows(J, masks, pairs, d, pa, pb, nrm, d_i, d_s, xi, G, h):
    """Write the velocity-damper rows (:mod:`planner.collision.limit`) of the pairs with ``d < d_i``
    into ``G``, ``h``; return how many. ``J``: Pinocchio's ``WORLD`` joint Jacobian ``data.J`` ``(6,
    nv)`` (Fortran-ordered); ``masks[i, c]`` 1 where joint velocity ``c`` moves capsule ``i``; distances
    [m], approach speed ``xi`` [m/s]."""
    nv = J.shape[1]
    m = 0
    for k in range(pairs.shape[0]):
        if d[k] >= d_i:
            continue
        n = nrm[k]
        i, j = pairs[k, 0], pairs[k, 1]
        # (p x n) for the witness points
        a0 = pa[k, 1] * n[2] - pa[k, 2] * n[1]
        a1 = pa[k, 2] * n[0] - pa[k, 0] * n[2]
        a2 = pa[k, 0] * n[1] - pa[k, 1] * n[0]
        b0 = pb[k, 1] * n[2] - pb[k, 2] * n[1]
        b1 = pb[k, 2] * n[0] - pb[k, 0] * n[2]
        b2 = pb[k, 0] * n[1] - pb[k, 1] * n[0]
        for c in range(nv):
            ja = masks[i, c] * (
                n[0] * J[0, c] + n[1] * J[1, c] + n[2] * J[2, c] + a0 * J[3, c] + a1 * J[4, c] + a2 * J[5, c]
            )
            jb = 0.0
            if j >= 0:
                jb = masks[j, c] * (
                    n[0] * J[0, c]
                    + n[1] * J[1, c]
                    + n[2] * J[2, c]
                    + b0 * J[3, c]
                    + b1 * J[4, c]
                    + b2 * J[5, c]
                )
            G[m, c] = ja - jb  # -n^T (J_B - J_A)
        h[m] = xi * (d[k] - d_s) / (d_i - d_s)
        m += 1
    return m


# The kernels a first collision-aware run compiles, for the one notice a cold cache gives
# (planner._numba_cache.announce, called by CollisionLimit and planner.cli.precompile); compile seconds
# measured on the project's 2-core machine (an empty cache).
COLLISION_KERNELS = (_forward, _ends, _pair_distances, damper_rows, _run_distances, _tick_rows)
# _run_distances and _tick_rows took the group's in-process compile from 5.4 to 6.2 s of CPU (on a
# slower day): 3.0 -> 3.5
COLLISION_COMPILE_SECONDS = 3.5
