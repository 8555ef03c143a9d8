"""Small result types returned by ``sample(t)`` of every trajectory.

Conventions (the README states them once): SI units and radians; angular velocity and acceleration in
the **world** frame unless the name ends in ``_body``; quaternions ``(x, y, z, w)``. A batch of ``m``
times gives arrays with a leading axis of length ``m``; a scalar time gives unbatched arrays
(``rotation`` ``(3, 3)``, vectors ``(3,)``).

The tracking code reads references through these fields only, so any object whose ``sample(t)``
returns one of these types (or any object with the same attributes) can be tracked.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from planner.errors import InputError

__all__ = ["OrientationSample", "PoseSample", "PositionSample"]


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
        (which computed it), else ``R^T`` times the world one (computed once)."""
        block = getattr(self, "_block", None)
        if block is not None:
            return self._cached(slot, lambda: block[row])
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

    def __len__(self) -> int:
        if np.ndim(self.time) == 0:
            raise TypeError("a sample at a scalar time is not batched; it has no len()")
        return int(np.shape(self.time)[0])

    def __repr__(self) -> str:
        shape = "scalar" if np.ndim(self.time) == 0 else f"m={np.shape(self.time)[0]}"
        return f"{type(self).__name__}({shape})"


_SLOT_SET = {name: OrientationSample.__dict__[name].__set__ for name in OrientationSample.__slots__}
_new = object.__new__


def orientation_sample_fast(
    time,
    block,
    _new=_new,
    _cls=OrientationSample,
    _time=_SLOT_SET["time"],
    _rotation=_SLOT_SET["rotation"],
    _w=_SLOT_SET["angular_velocity"],
    _wd=_SLOT_SET["angular_acceleration"],
    _block=_SLOT_SET["_block"],
) -> OrientationSample:
    """An :class:`OrientationSample` of one time from the kernel's read-only block (one time through
    :func:`planner._kernels.eval_one`: rows 0-2 the rotation, 3 omega, 4 omegadot, 5-6 their
    body versions, then any others), built without ``__init__``'s generic path: the slot setters
    bound once, the body rates taken from the block's rows on first access, the lazy slots left unset
    (read as None). For the producers' scalar hot path."""
    s = _new(_cls)
    _time(s, time)
    _rotation(s, block[:3])
    _w(s, block[3])
    _wd(s, block[4])
    _block(s, block)
    return s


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
    """A :class:`PoseSample` of one time from the scalar kernel's read-only attitude block (see
    :func:`orientation_sample_fast`) and the position fields (None for an orientation-only pose).
    The attitude lines repeat :func:`orientation_sample_fast`'s on purpose: calling it costs 80-100 ns
    of this ~2.4 us pose path (measured)."""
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
