"""Small result types returned by ``sample(t)`` of every trajectory.

Conventions (the README states them once): SI units and radians; angular velocity and acceleration in
the **world** frame unless the name ends in ``_body``; quaternions ``(x, y, z, w)``. A batch of ``m``
times gives arrays with a leading axis of length ``m``; a scalar time gives unbatched arrays
(``rotation`` ``(3, 3)``, vectors ``(3,)``).

The tracking code reads references through these fields only, so any object whose ``sample(t)``
returns one of these types (or any object with the same attributes) can be tracked.
"""

from __future__ import annotations

import sys
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from planner.errors import InputError

__all__ = ["OrientationSample", "PoseSample", "PositionSample", "recycle_scalar_samples"]


class OrientationSample:
    """Attitude and its exact time derivatives at one or many times (read-only).

    Attributes:
        time: sample time(s) [s], scalar or ``(m,)``.
        rotation: rotation matrix tool-to-world, ``(3, 3)`` or ``(m, 3, 3)``.
        angular_velocity: world-frame angular velocity ``omega`` [rad/s], ``(3,)`` or ``(m, 3)``,
            with ``Rdot = [omega]x R``.
        angular_acceleration: world-frame angular acceleration ``d omega / dt`` [rad/s^2].
        angular_velocity_body: body-frame angular velocity ``R^T omega`` [rad/s], with
            ``Rdot = R [omega_body]x``.
        angular_acceleration_body: body-frame angular acceleration ``R^T d omega/dt`` [rad/s^2]
            (equal to ``d omega_body / dt``, since the ``omega x omega`` term vanishes).

    The body-frame rates may be given by the producer or, when omitted, are computed from the world
    ones on first access (so a large batch does not pay for arrays nobody reads).
    """

    __slots__ = (
        "_block",
        "_quaternion",
        "_w_body",
        "_wd_body",
        "angular_acceleration",
        "angular_velocity",
        "rotation",
        "time",
    )

    time: Any
    rotation: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray
    _w_body: np.ndarray | None
    _wd_body: np.ndarray | None
    _quaternion: np.ndarray | None
    _block: np.ndarray | None

    def __init__(
        self,
        time: Any,
        rotation: np.ndarray,
        angular_velocity: np.ndarray,
        angular_acceleration: np.ndarray,
        angular_velocity_body: np.ndarray | None = None,
        angular_acceleration_body: np.ndarray | None = None,
    ) -> None:
        _set = object.__setattr__
        _set(self, "time", time)
        _set(self, "rotation", rotation)
        _set(self, "angular_velocity", angular_velocity)
        _set(self, "angular_acceleration", angular_acceleration)
        _set(self, "_w_body", angular_velocity_body)
        _set(self, "_wd_body", angular_acceleration_body)
        _set(self, "_quaternion", None)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"{type(self).__name__} is read-only; cannot set '{name}'")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"{type(self).__name__} is read-only; cannot delete '{name}'")

    def _to_body(self, v: np.ndarray) -> np.ndarray:
        out = np.einsum("...ji,...j->...i", self.rotation, v)
        out.flags.writeable = self.rotation.flags.writeable  # read-only when the sample's arrays are
        return out

    def _cached(self, slot: str, compute: Any) -> np.ndarray:
        value = getattr(self, slot, None)  # the fast constructors leave the lazy slots unset
        if value is None:
            value = compute()
            object.__setattr__(self, slot, value)
        return value

    def _body(self, slot: str, row: int, world: np.ndarray) -> np.ndarray:
        """A body-frame rate: given by the producer, else row ``row`` of the scalar kernel's block
        (which computed it; a new read-only view each access), else ``R^T`` times the world one
        (computed once)."""
        block = getattr(self, "_block", None)
        if block is not None:  # a view of the block's row, not cached: a recycled sample keeps no views
            return block[row]
        return self._cached(slot, lambda: self._to_body(world))

    @property
    def angular_velocity_body(self) -> np.ndarray:
        """Body-frame angular velocity ``R^T omega`` [rad/s], ``(3,)`` or ``(m, 3)``."""
        return self._body("_w_body", 5, self.angular_velocity)

    @property
    def angular_acceleration_body(self) -> np.ndarray:
        """Body-frame angular acceleration ``R^T d omega/dt`` [rad/s^2], ``(3,)`` or ``(m, 3)``."""
        return self._body("_wd_body", 6, self.angular_acceleration)

    @property
    def quaternion(self) -> np.ndarray:
        """Unit quaternion ``(x, y, z, w)`` with ``w >= 0``, ``(4,)`` or ``(m, 4)``."""
        return self._cached(
            "_quaternion", lambda: np.asarray(Rotation.from_matrix(self.rotation).as_quat(canonical=True))
        )

    def quaternion_wxyz(self) -> np.ndarray:
        """The same unit quaternion in ``(w, x, y, z)`` order."""
        return np.roll(self.quaternion, 1, axis=-1)

    def __reduce__(self) -> tuple:
        """Copies and pickles rebuild the sample from its fields (``copy.copy`` shares the arrays,
        ``copy.deepcopy`` and pickle copy them); the read-only ``__setattr__`` would refuse the
        default slot-by-slot state."""
        return (type(self), self._fields())

    def _fields(self) -> tuple:
        return (self.time, self.rotation, self.angular_velocity, self.angular_acceleration,
                self.angular_velocity_body, self.angular_acceleration_body)  # fmt: skip

    def __len__(self) -> int:
        if np.ndim(self.time) == 0:
            raise TypeError("a sample at a scalar time is not batched; it has no len()")
        return int(np.shape(self.time)[0])

    def __repr__(self) -> str:
        shape = "scalar" if np.ndim(self.time) == 0 else f"m={np.shape(self.time)[0]}"
        return f"{type(self).__name__}({shape})"


_SLOT_SET = {name: OrientationSample.__dict__[name].__set__ for name in OrientationSample.__slots__}
_new = object.__new__


class PoseSample(OrientationSample):
    """Tool pose and its derivatives: an :class:`OrientationSample` plus the tool position.

    Attributes:
        position: tool origin in the world frame [m], ``(3,)`` or ``(m, 3)``.
        linear_velocity: world-frame velocity of the tool origin [m/s].
        linear_acceleration: world-frame acceleration of the tool origin [m/s^2].
    """

    __slots__ = ("linear_acceleration", "linear_velocity", "position")

    position: np.ndarray | None
    linear_velocity: np.ndarray | None
    linear_acceleration: np.ndarray | None

    def __init__(
        self,
        time: Any,
        rotation: np.ndarray,
        angular_velocity: np.ndarray,
        angular_acceleration: np.ndarray,
        angular_velocity_body: np.ndarray | None = None,
        angular_acceleration_body: np.ndarray | None = None,
        position: np.ndarray | None = None,
        linear_velocity: np.ndarray | None = None,
        linear_acceleration: np.ndarray | None = None,
    ) -> None:
        super().__init__(
            time,
            rotation,
            angular_velocity,
            angular_acceleration,
            angular_velocity_body,
            angular_acceleration_body,
        )
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "linear_velocity", linear_velocity)
        object.__setattr__(self, "linear_acceleration", linear_acceleration)

    @classmethod
    def from_orientation(
        cls,
        orientation: OrientationSample,
        position: np.ndarray | None = None,
        linear_velocity: np.ndarray | None = None,
        linear_acceleration: np.ndarray | None = None,
    ) -> PoseSample:
        """Pair an orientation sample with position fields (sharing its arrays, no copies)."""
        block = getattr(orientation, "_block", None)  # the scalar kernel's body rates, or derived later
        w_body = getattr(orientation, "_w_body", None)
        wd_body = getattr(orientation, "_wd_body", None)
        return cls(
            orientation.time,
            orientation.rotation,
            orientation.angular_velocity,
            orientation.angular_acceleration,
            block[5] if w_body is None and block is not None else w_body,
            block[6] if wd_body is None and block is not None else wd_body,
            position,
            linear_velocity,
            linear_acceleration,
        )

    def _fields(self) -> tuple:
        return (*super()._fields(), self.position, self.linear_velocity, self.linear_acceleration)

    @property
    def has_position(self) -> bool:
        """False for an orientation-only reference (position fields None: the tracker holds its own)."""
        return self.position is not None

    @property
    def spatial_velocity(self) -> np.ndarray:
        """``[v; omega]`` [m/s, rad/s], ``(6,)`` or ``(m, 6)``: world-frame velocity of the tool origin,
        then world angular velocity (Pinocchio's ``LOCAL_WORLD_ALIGNED`` twist, linear first)."""
        self._need_position("spatial_velocity")
        return np.concatenate([self.linear_velocity, self.angular_velocity], axis=-1)

    @property
    def spatial_acceleration(self) -> np.ndarray:
        """``[a; alpha]`` [m/s^2, rad/s^2]: the time derivative of :attr:`spatial_velocity`, i.e.
        Pinocchio's *classical* acceleration in ``LOCAL_WORLD_ALIGNED`` (its spatial acceleration differs
        by ``omega x v`` in the linear part)."""
        self._need_position("spatial_acceleration")
        return np.concatenate([self.linear_acceleration, self.angular_acceleration], axis=-1)

    def _need_position(self, name: str) -> None:
        if self.position is None:
            raise InputError(
                f"{name}: this pose sample is orientation-only (no position trajectory); "
                "use the angular fields, or give the trajectory a position (PoseTrajectory.hold_position)",
                item=name,
            )


_POSE_SET = {name: PoseSample.__dict__[name].__set__ for name in PoseSample.__slots__}


def pose_sample_fast(
    time,
    block,
    position,
    v,
    a,
    _new=_new,
    _cls=PoseSample,
    _time=_SLOT_SET["time"],
    _rotation=_SLOT_SET["rotation"],
    _w=_SLOT_SET["angular_velocity"],
    _wd=_SLOT_SET["angular_acceleration"],
    _block=_SLOT_SET["_block"],
    _p=_POSE_SET["position"],
    _v=_POSE_SET["linear_velocity"],
    _a=_POSE_SET["linear_acceleration"],
) -> PoseSample:
    """A fresh :class:`PoseSample` of one time from the scalar kernel's read-only attitude block (rows
    0-2 the rotation, 3 omega, 4 omegadot, 5-6 their body versions) and the position fields (None for
    an orientation-only pose), built without ``__init__``'s generic path. For the pose whose position
    has its own knots (two blocks); the other scalar paths recycle (see :func:`orientation_one`)."""
    s = _new(_cls)
    _time(s, time)
    _rotation(s, block[:3])
    _w(s, block[3])
    _wd(s, block[4])
    _block(s, block)
    _p(s, position)
    _v(s, v)
    _a(s, a)
    return s


@dataclass(frozen=True, eq=False)
class PositionSample:
    """Tool position and its derivatives, world frame.

    Attributes:
        time: sample time(s) [s], scalar or ``(m,)``.
        position: ``(3,)`` or ``(m, 3)`` [m].
        velocity: ``(3,)`` or ``(m, 3)`` [m/s].
        acceleration: ``(3,)`` or ``(m, 3)`` [m/s^2].
    """

    time: Any
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


def position_sample_fast(
    time, position, velocity, acceleration, _new=_new, _cls=PositionSample, _set=object.__setattr__
) -> PositionSample:
    """A :class:`PositionSample` built without the frozen dataclass's ``__init__`` (the same fields)."""
    s = _new(_cls)
    _set(s, "time", time)
    _set(s, "position", position)
    _set(s, "velocity", velocity)
    _set(s, "acceleration", acceleration)
    return s


# ---------------------------------------------------------------------------------------------------
# Recycled scalar samples
#
# A 1 kHz loop drops each scalar sample before, or right after, it asks for the next one. A fresh
# sample costs about three times the kernel: a block (np.empty), its read-only views and the object's
# slots (1.1 us against the kernel call's 0.3 us, measured 2026-12-24). So each kind keeps a few
# entries (sample, the block the kernel writes, the views the sample hands out) and rewrites one in
# place when nothing outside the entry references any of its objects: the reference counts of the
# sample, of each array it hands out and of the block (which every view derived from them references,
# e.g. ``s.rotation.T`` or ``s.angular_velocity_body``) are those of the entry alone. No caller can
# then observe the rewrite: it holds nothing that reaches the memory. numpy reuses its temporaries by
# the same test, and CPython its ``zip`` and ``enumerate`` result tuples. A sample, or any array taken
# from it, that is still held is never rewritten: the next call builds a new entry.
#
# The entries wait in a queue, each put back last once handed out, and the two oldest are tried: a
# loop's previous sample, still held while it asks for the next, is among the newest. An entry leaves
# the queue before its counts are read and returns only once the sample is bound in the call (so that
# it reads as held): two threads never take the same entry. An entry still held when it comes first
# in a full queue has been kept for at least POOL_SIZE - 1 calls: it is left to its holder (dropped
# from the queue) so that it does not push a free entry out.
#
# The counts are CPython's (``sys.getrefcount``); where they cannot be trusted (another interpreter, a
# free-threaded build) or the import-time check below fails, every call builds a fresh sample, as
# :func:`recycle_scalar_samples` (False) also asks. A weak reference to an array does not hold it.

POOL_SIZE = 4  # entries per kind: a loop holding the previous tick's samples of two trajectories
_rc: Any = getattr(sys, "getrefcount", None)
_set_time, _set_rotation = _SLOT_SET["time"], _SLOT_SET["rotation"]
_set_w, _set_wd = _SLOT_SET["angular_velocity"], _SLOT_SET["angular_acceleration"]
_set_block, _set_quaternion = _SLOT_SET["_block"], _SLOT_SET["_quaternion"]
_set_p, _set_v, _set_a = (PoseSample.__dict__[name].__set__ for name in ("position", "linear_velocity",
                                                                          "linear_acceleration"))  # fmt: skip


def _attitude_entry(cls: type = OrientationSample, rows: int = 7, _empty=np.empty) -> tuple:
    """A fresh entry: (sample, the ``(rows, 3)`` block the kernel writes, its read-only view, the
    rotation, omega and omegadot views[, and for a pose's ``rows=10`` its position, velocity and
    acceleration views, rows 7-9]); a pose of 7 rows has no position (fields None)."""
    base = _empty((rows, 3))
    ro = base.view()
    ro.setflags(False)  # write=False, positional: 0.2 us less than the keyword
    s: Any = _new(cls)
    R, w, wd = ro[:3], ro[3], ro[4]
    _set_rotation(s, R)
    _set_w(s, w)
    _set_wd(s, wd)
    _set_block(s, ro)
    _set_quaternion(s, None)
    if cls is OrientationSample:
        return (s, base, ro, R, w, wd)
    if rows == 7:
        _set_p(s, None)
        _set_v(s, None)
        _set_a(s, None)
        return (s, base, ro, R, w, wd)
    p, v, a = ro[7], ro[8], ro[9]
    _set_p(s, p)
    _set_v(s, v)
    _set_a(s, a)
    return (s, base, ro, R, w, wd, p, v, a)


def _position_entry(_empty=np.empty) -> tuple:
    """A fresh entry: (sample, its ``(3, 3)`` block, the position, velocity and acceleration views)."""
    base = _empty((3, 3))
    p, v, a = base[0], base[1], base[2]
    return (position_sample_fast(None, p, v, a), base, p, v, a)


def _counts(e: tuple) -> tuple:
    """The reference counts of an entry's objects when nothing else holds them, read as the hot paths
    read them (``_rc(e[i])``)."""
    return tuple(_rc(e[i]) for i in range(len(e)))


_KINDS = ("orientation", "pose", "pose-attitude", "position")
_POOLS: dict[str, deque] = {kind: deque(maxlen=POOL_SIZE) for kind in _KINDS}
# each kind's counts of a free entry (see _counts), in a one-item list the hot paths hold; None:
# recycling off (recycle_scalar_samples sets them)
_FREE: dict[str, list] = {kind: [None] for kind in _KINDS}


def _take_attitude(pool: deque, n: tuple, wide: bool = False, _rc: Any = _rc) -> tuple | None:
    """The oldest entry of an attitude kind (sample, block, its read-only view, R, omega, omegadot;
    ``wide``: the pose kind, then p, v, a) if it is free (see the section's comment), out of the queue
    (the caller puts it back once it holds the sample); else None, the entry put back last unless the
    queue was full (then it is left to its holder). The hot paths' second try; their first is written
    out inline, and the checks are written out (the attitude's six objects, the pose's three more
    behind ``wide``, the position's five): a generic check over the entry costs about 1 us more a call
    where no entry is free (a loop that keeps its samples), measured; the ``wide`` test, nothing
    measurable (alternated 4 times, 2026-12-24)."""
    try:
        e = pool.popleft()
    except IndexError:  # no entry yet, or another thread took the last one
        return None
    if (_rc(e[0]) == n[0] and _rc(e[3]) == n[3] and _rc(e[4]) == n[4] and _rc(e[5]) == n[5]
            and (not wide or (_rc(e[6]) == n[6] and _rc(e[7]) == n[7] and _rc(e[8]) == n[8]))
            and _rc(e[2]) == n[2] and _rc(e[1]) == n[1]):  # fmt: skip
        return e
    if len(pool) < POOL_SIZE - 1:  # else dropped: left to its holder
        pool.append(e)
    return None


def _take_position(pool: deque, n: tuple, _rc: Any = _rc) -> tuple | None:
    """As :func:`_take_attitude` for the position kind (sample, block, p, v, a)."""
    try:
        e = pool.popleft()
    except IndexError:  # no entry yet, or another thread took the last one
        return None
    if (_rc(e[0]) == n[0] and _rc(e[2]) == n[2] and _rc(e[3]) == n[3] and _rc(e[4]) == n[4]
            and _rc(e[1]) == n[1]):  # fmt: skip
        return e
    if len(pool) < POOL_SIZE - 1:  # else dropped: left to its holder
        pool.append(e)
    return None


def _attitude_one(kind: str, cls: type, rows: int = 7) -> Any:
    """The scalar path of an attitude kind over a ``(rows, 3)`` block: ``orientation`` (an
    :class:`OrientationSample`), ``pose-attitude`` (a :class:`PoseSample` without position) or, with
    ``rows=10``, ``pose`` (rows 7-9 the position, velocity and acceleration: three more objects in the
    entry, checked only there)."""

    def one(kernel, t, table, hold, _pool=_POOLS[kind], _free=_FREE[kind], _take=_take_attitude, _rc=_rc,
            _time=_set_time, _quat=_set_quaternion, _entry=_attitude_entry, _cls=cls, _rows=rows,
            _wide=rows > 7):  # fmt: skip
        n = _free[0]
        if n is not None:
            try:
                e = _pool.popleft()
            except IndexError:  # no entry yet, or another thread took the last one
                e = None
            if e is not None and not (
                    _rc(e[0]) == n[0] and _rc(e[3]) == n[3] and _rc(e[4]) == n[4] and _rc(e[5]) == n[5]
                    and (not _wide or (_rc(e[6]) == n[6] and _rc(e[7]) == n[7] and _rc(e[8]) == n[8]))
                    and _rc(e[2]) == n[2] and _rc(e[1]) == n[1]):  # fmt: skip
                if len(_pool) < POOL_SIZE - 1:  # still referenced: last in the queue, unless it was full
                    _pool.append(e)
                e = _take(_pool, n, _wide)  # one more try, the next oldest
            if e is not None:  # free: no one else can reach it until it is back in the queue
                kernel(t, table, hold, e[1])
                s = e[0]
                _time(s, t)
                _quat(s, None)
                _pool.append(e)  # after s is bound: another thread now sees the sample held
                return s
        e = _entry(_cls, _rows)
        kernel(t, table, hold, e[1])
        s = e[0]
        _time(s, t)
        if n is not None:
            _pool.append(e)
        return s

    return one


orientation_one = _attitude_one("orientation", OrientationSample)
orientation_one.__name__ = orientation_one.__qualname__ = "orientation_one"
orientation_one.__doc__ = """``orientation_one(kernel, t, table, hold)``: the :class:`OrientationSample` at
    the checked time ``t`` [s] (a float): ``kernel(t, table, hold, block)``
    (:func:`planner._kernels.eval_one`) writes the ``(7, 3)`` block (rows 0-2 the rotation, 3 omega, 4
    omegadot, 5-6 their body versions) of a recycled entry, or of a fresh one when the two oldest
    entries are still referenced (see the section's comment). The arrays are read-only."""
pose_attitude_one = _attitude_one("pose-attitude", PoseSample)
pose_attitude_one.__name__ = pose_attitude_one.__qualname__ = "pose_attitude_one"
pose_attitude_one.__doc__ = """``pose_attitude_one(kernel, t, table, hold)``: the :class:`PoseSample` of an
    orientation-only pose (position fields None) at the checked time ``t`` [s]: as
    :func:`orientation_one`."""


pose_one = _attitude_one("pose", PoseSample, rows=10)
pose_one.__name__ = pose_one.__qualname__ = "pose_one"
pose_one.__doc__ = """``pose_one(kernel, t, table, hold)``: the :class:`PoseSample` at the checked time
    ``t`` [s] from one pose table (orientation and position on the same knots): as
    :func:`orientation_one` with a ``(10, 3)`` block, rows 7-9 the position, velocity and
    acceleration."""


def position_one(kernel, t, table, hold, _pool=_POOLS["position"], _free=_FREE["position"],
                 _take=_take_position, _rc=_rc, _set=object.__setattr__, _entry=_position_entry):  # fmt: skip
    """The :class:`PositionSample` at the checked time ``t`` [s]: ``kernel`` writes the ``(3, 3)``
    block (position, velocity, acceleration; :func:`planner._kernels.eval_position_one`) of a
    recycled entry, or of a fresh one (see the section's comment). The arrays are writable, as a
    batch's."""
    n = _free[0]
    if n is not None:
        try:
            e = _pool.popleft()
        except IndexError:  # no entry yet, or another thread took the last one
            e = None
        if e is not None and not (
                _rc(e[0]) == n[0] and _rc(e[2]) == n[2] and _rc(e[3]) == n[3] and _rc(e[4]) == n[4]
                and _rc(e[1]) == n[1]):  # fmt: skip
            if len(_pool) < POOL_SIZE - 1:  # still referenced: last in the queue, unless it was full
                _pool.append(e)
            e = _take(_pool, n)  # one more try, the next oldest
        if e is not None:  # free: no one else can reach it until it is back in the queue
            kernel(t, table, hold, e[1])
            s = e[0]
            _set(s, "time", t)
            _pool.append(e)  # after s is bound: another thread now sees the sample held
            return s
    e = _entry()
    kernel(t, table, hold, e[1])
    s = e[0]
    _set(s, "time", t)
    if n is not None:
        _pool.append(e)
    return s


_ONES: dict[str, Any] = {"orientation": orientation_one, "pose": pose_one, "pose-attitude": pose_attitude_one,
         "position": position_one}  # fmt: skip
_ATTITUDE = ("rotation", "angular_velocity", "angular_acceleration", "angular_velocity_body",
             "angular_acceleration_body", "_block")  # fmt: skip
_FIELDS = {
    "orientation": _ATTITUDE,
    "pose": (*_ATTITUDE, "position", "linear_velocity", "linear_acceleration"),
    "pose-attitude": _ATTITUDE,
    "position": ("position", "velocity", "acceleration"),
}


def _fill(t, table, hold, block) -> None:
    """A stand-in kernel for the check: the whole block set to ``t``."""
    block[...] = t


def _recycling_is_sound(kind: str) -> bool:
    """Check, on this interpreter, that ``kind``'s scalar path recycles a dropped sample, and never
    rewrites a sample still held, nor one of whose arrays (or a view of one) is still held."""
    one = _ONES[kind]
    _POOLS[kind].clear()
    try:
        a = one(_fill, 1.0, None, False)
        first = id(a)
        del a
        b = one(_fill, 2.0, None, False)
        if id(b) != first:  # not recycling: safe, but the counts are not what this code expects
            return False
        del b
        for name in _FIELDS[kind]:
            for derived in (False, True):
                b = one(_fill, 2.0, None, False)
                arr = getattr(b, name)
                held = arr[..., :1] if derived else arr
                del arr
                c = one(_fill, 3.0, None, False)  # b still held
                if c is b or b.time != 2.0 or float(held.flat[0]) != 2.0:
                    return False
                del b, c
                c = one(_fill, 4.0, None, False)  # b dropped, one of its arrays (or a view) held
                if float(held.flat[0]) != 2.0:
                    return False
                del c, held
        return True
    finally:
        _POOLS[kind].clear()


def recycle_scalar_samples(enabled: bool = True) -> bool:
    """Turn the recycling of scalar samples on (the default) or off; return whether it is on.

    On, ``sample(t)`` at a float time rewrites a sample that nobody references any more instead of
    building a new one (about 1 us less a call on this project's machine; see the section's comment in
    this module). Off, every call builds a fresh sample. Recycling stays off where CPython's reference
    counts are not available or not reliable (another interpreter, a free-threaded build), and where
    the import-time check that a held sample or array is never rewritten fails.
    """
    for cell in _FREE.values():
        cell[0] = None
    for pool in _POOLS.values():
        pool.clear()
    gil = getattr(sys, "_is_gil_enabled", lambda: True)()
    if not (enabled and _rc is not None and gil):
        return False
    _FREE["orientation"][0] = _counts(_attitude_entry(OrientationSample, 7))
    _FREE["pose"][0] = _counts(_attitude_entry(PoseSample, 10))
    _FREE["pose-attitude"][0] = _counts(_attitude_entry(PoseSample, 7))
    _FREE["position"][0] = _counts(_position_entry())
    if all(_recycling_is_sound(kind) for kind in _ONES):
        return True
    for cell in _FREE.values():
        cell[0] = None
    return False


recycle_scalar_samples()
