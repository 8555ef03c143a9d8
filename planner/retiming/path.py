"""The geometric path of a reference, as a function of the path parameter ``s``.

The path parameter is the reference's own time: ``s`` runs over ``[t_0, t_end]`` of the original
reference, which gives ``R(s)``, ``p(s)`` and, from the reference's exact rates (world frame),

    omega_s(s) = omega_ref(s),   omega_ss(s) = alpha_ref(s)
    v_s(s)     = v_ref(s),       v_ss(s)     = a_ref(s)

(``d/ds`` of the path, exact: no finite differences or fits). A new time law ``s(t)`` with ``sdot``,
``sddot`` gives ``omega = omega_s sdot`` and ``alpha = omega_ss sdot^2 + omega_s sddot`` (the same for
``v`` and ``a``).

**Rest ends.** A rest-to-rest reference has ``omega_s = v_s = 0`` at its ends, so the path speed in
``s`` vanishes there; forcing ``sdot = 0`` as well would make the tool crawl (and ``sdot`` is
unbounded under velocity limits alone). The parameter is regular in the sense that matters: a rest end
of a spline has a nonzero ``omega_ss`` (its angular acceleration), so the acceleration limits bound
``sdot^2`` there and the time-optimal law starts with ``sdot > 0`` while the tool is at rest
(``omega = omega_s sdot = 0``); see :func:`planner.retiming.topp.solve_topp`'s free end sets. Where the
reference's acceleration vanishes at a rest end as well, ``sdot^2`` is capped at :data:`MAX_PATH_SPEED`
squared.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.errors import InputError
from planner.validation.tracking import reference_horizon, sample_reference

__all__ = ["MAX_PATH_SPEED", "MIN_SEGMENT_POINTS", "GeometricPath", "path_grid", "sample_path"]

#: fewest grid intervals in one segment between two knots
MIN_SEGMENT_POINTS = 8

#: cap on the path speed ``sdot`` [1: the original reference's pace], used only where no limit bounds it
MAX_PATH_SPEED = 1e3


@dataclass(frozen=True, eq=False)
class GeometricPath:
    """The path sampled on a grid of ``n`` values of ``s`` [s of the original reference].

    Attributes:
        s: grid ``(n,)``, strictly increasing, from ``t_0`` to ``t_end`` of the reference.
        rotation: ``R(s)`` ``(n, 3, 3)``, tool to world.
        omega_s, omega_ss: ``dR/ds = [omega_s]x R`` and ``d omega_s/ds``, world frame ``(n, 3)``.
        position: tool position ``(n, 3)`` [m]: the reference's, or the held one.
        v_s, v_ss: ``dp/ds`` and ``d^2p/ds^2`` ``(n, 3)`` (zero for a held position).
        follows_position: whether the reference gives the position (False: held).
    """

    s: np.ndarray
    rotation: np.ndarray
    omega_s: np.ndarray
    omega_ss: np.ndarray
    position: np.ndarray
    v_s: np.ndarray
    v_ss: np.ndarray
    follows_position: bool

    @property
    def twist_s(self) -> np.ndarray:
        """``[v_s; omega_s]`` ``(n, 6)``, Pinocchio's ``LOCAL_WORLD_ALIGNED`` order (linear first)."""
        return np.concatenate([self.v_s, self.omega_s], axis=1)

    @property
    def twist_ss(self) -> np.ndarray:
        """``[v_ss; omega_ss]`` ``(n, 6)`` (the classical acceleration along ``s``)."""
        return np.concatenate([self.v_ss, self.omega_ss], axis=1)


def sample_path(reference: Any, s: np.ndarray, hold_position: np.ndarray | None) -> GeometricPath:
    """Sample ``reference`` at the grid ``s`` into a :class:`GeometricPath`.

    Args:
        reference: any trackable reference (``sample(t)`` with ``rotation``, ``angular_velocity`` and
            ``angular_acceleration``; optionally ``position``, ``linear_velocity``,
            ``linear_acceleration``).
        s: grid ``(n,)`` [s of the reference].
        hold_position: the held tool position [m] ``(3,)`` used when the reference has none (or to
            override it: the position is then held), or None to follow the reference's.

    Raises:
        InputError: the reference has no exact angular acceleration (or position rates), so its path
            has no exact second derivative.
    """
    ref = sample_reference(reference, s)
    if ref.angular_acceleration is None:
        raise InputError(
            f"the reference {type(reference).__name__} gives no 'angular_acceleration': retiming needs "
            "the exact second derivative of its geometric path (omega_ss = alpha_ref)",
            item="reference",
        )
    n = s.shape[0]
    follows = hold_position is None and ref.position is not None
    if follows:
        if ref.linear_velocity is None or ref.linear_acceleration is None:
            raise InputError(
                f"the reference {type(reference).__name__} gives a position without 'linear_velocity' and "
                "'linear_acceleration': retiming needs the exact path derivatives",
                item="reference",
            )
        position, v_s, v_ss = ref.position, ref.linear_velocity, ref.linear_acceleration
    else:
        if hold_position is None:
            raise InputError("an orientation-only reference needs a held position", item="hold_position")
        position = np.broadcast_to(np.asarray(hold_position, dtype=float), (n, 3)).copy()
        v_s = np.zeros((n, 3))
        v_ss = np.zeros((n, 3))
    return GeometricPath(
        s=np.array(s, dtype=float),
        rotation=ref.rotation,
        omega_s=ref.angular_velocity,
        omega_ss=ref.angular_acceleration,
        position=np.ascontiguousarray(position),
        v_s=np.ascontiguousarray(v_s),
        v_ss=np.ascontiguousarray(v_ss),
        follows_position=follows,
    )


def path_grid(reference: Any, points: int) -> np.ndarray:
    """A grid of about ``points`` values of ``s`` over the reference's horizon, uniform within each
    segment between the reference's knot times (``times``, where it has them), so each waypoint is a
    grid point, with at least :data:`MIN_SEGMENT_POINTS` intervals per segment (more points than
    ``points`` on a path of many short segments).

    Raises:
        InputError: ``points`` is not a whole number >= 2, or the horizon is empty.
    """
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 2:
        raise InputError(f"grid_points must be a whole number >= 2, got {points!r}", item="grid_points")
    t0, t1 = reference_horizon(reference)
    if not t1 > t0:
        raise InputError(f"the reference spans no time ([{t0}, {t1}] s): nothing to retime", item="reference")
    given = getattr(reference, "times", None)
    knots = np.asarray([t0, t1] if given is None else given, dtype=float).ravel()
    knots = np.unique(np.concatenate([[t0, t1], knots[(knots > t0) & (knots < t1)]]))
    parts = [np.array([t0])]
    for a, b in itertools.pairwise(knots):
        m = max(MIN_SEGMENT_POINTS, round((int(points) - 1) * (b - a) / (t1 - t0)))
        parts.append(np.linspace(a, b, m + 1)[1:])
    return np.concatenate(parts)
