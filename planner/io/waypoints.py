"""Waypoint files: tool orientations (and optionally positions) in YAML or JSON, validated.

A file is a mapping with a ``waypoints`` list and a few top-level options. Every waypoint gives exactly
one orientation and, optionally, a position; either every waypoint has a ``time`` or none has, and then
the top-level limits are required and the times are allocated from them
(:func:`planner.trajectories.timing.allocate_times`).

Example (YAML; JSON with the same keys works too)::

    # orientation-planner waypoints
    version: 1                    # optional, the only version is 1
    method: exact                 # exact | linear  (OrientationSpline method), default exact
    frame: world                  # world | home_tool, default world
    robot: ur5                    # optional robot name, for the caller (e.g. to find the home pose)
    start_velocity: [0, 0, 0]     # optional angular velocity [rad/s] or "natural"; default rest (0)
    end_velocity: natural         # same
    waypoints:
      - time: 0.0                 # [s]
        rpy_deg: [180, 0, 0]      # roll, pitch, yaw [deg], extrinsic xyz: R = Rz(yaw) Ry(pitch) Rx(roll)
        position: [0.4, 0.1, 0.3] # optional tool position [m]
      - time: 2.0
        quaternion: [1, 0, 0, 0]  # (x, y, z, w)
        position: [0.4, 0.1, 0.4]

Untimed waypoints with limits instead of times::

    max_angular_velocity: 1.0       # [rad/s], > 0
    max_angular_acceleration: 2.0   # [rad/s^2], > 0
    max_linear_velocity: 0.25       # [m/s], > 0; required with untimed positions, else not allowed
    max_linear_acceleration: 1.0    # [m/s^2], > 0; same
    dwell: 0.5                      # optional [s]: duration of a zero-motion segment (default 0.5)
    waypoints:
      - rotvec: [0, 0, 0]
      - matrix: [[1, 0, 0], [0, 0, -1], [0, 1, 0]]

Top-level keys: ``version``, ``description`` (free text), ``method``, ``frame``, ``robot``,
``start_velocity``, ``end_velocity``, ``start_linear_velocity``, ``end_linear_velocity`` (the last two
[m/s] or ``"natural"``, only with positions), ``max_angular_velocity``, ``max_angular_acceleration``,
``max_linear_velocity``, ``max_linear_acceleration``, ``dwell``, ``waypoints`` (required, at least 2).

Waypoint keys: ``time`` [s]; exactly one orientation among ``quaternion`` (x, y, z, w),
``quaternion_wxyz`` (w, x, y, z), ``rpy_deg`` [deg], ``rpy`` [rad] (both extrinsic xyz, as above),
``matrix`` (3x3, rows; tool-to-world), ``rotvec`` (rotation vector [rad]); optional ``position`` [m].

Frames: with ``frame: world`` the orientations (tool-to-world), positions and end velocities are in the
world frame. With ``frame: home_tool`` they are relative to the tool pose at the robot's home posture:
the caller who knows the robot passes that pose to :meth:`WaypointSet.to_trajectory`, which composes
``T_world_i = T_home T_i`` (``R = R_home R_i``, ``p = R_home p_i + p_home``) and rotates the end
velocities by ``R_home``.

Tolerances: a quaternion's norm must be within :data:`UNIT_TOLERANCE` (1e-3, enough for four printed
digits) of 1, and a matrix must satisfy ``max|R^T R - I| <= UNIT_TOLERANCE`` with ``det R > 0``; both are
then made exactly unit/orthonormal (normalized; nearest rotation by SVD). Zero quaternions, NaN or inf,
wrong lengths, unknown keys (the error lists the allowed ones), duplicate keys, two orientations or none,
mixed timed and untimed waypoints, and times not strictly increasing are errors.

Errors are :class:`WaypointFileError` (an :class:`~planner.errors.InputError`) and name the waypoint
(numbered from 0) and, for YAML, the file line (from the YAML node marks); JSON errors name the waypoint.

Reading follows :mod:`planner.io.safeload`: regular files of at most 1 MiB, UTF-8 without control
characters, nesting and alias expansion capped, YAML scalars by the 1.2 core schema with YAML
1.1-ambiguous plain values (``010``, ``1:30``, ``yes``) refused, no explicit tags, integers of at most 18
digits. After parsing, times are checked as :func:`planner.checks.check_times` does (within +-1e15 s,
segments of 1e-9 s to 1e12 s), rotation angles must be within :data:`MAX_ANGLE` and positions within
:data:`MAX_POSITION`, each with the line and the waypoint.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from planner.checks import (
    MAX_SEGMENT_DURATION,
    MAX_TIME,
    MIN_SEGMENT_DURATION,
    UNIT_QUATERNION_TOLERANCE,
    as_float_array,
)
from planner.errors import InputError
from planner.io.files import atomic_write
from planner.io.safeload import FileFormatError, load_json, load_yaml, read_document
from planner.trajectories.timing import DEFAULT_DWELL

__all__ = [
    "FRAMES",
    "MAX_ANGLE",
    "MAX_POSITION",
    "METHODS",
    "ORIENTATION_KEYS",
    "UNIT_TOLERANCE",
    "WaypointFileError",
    "WaypointSet",
    "load_waypoints",
    "parse_waypoints",
]

UNIT_TOLERANCE = UNIT_QUATERNION_TOLERANCE
"""Allowed ``abs(norm(q) - 1)`` for a quaternion (the API's :data:`planner.checks.UNIT_QUATERNION_TOLERANCE`,
1e-3) and ``max|R^T R - I|`` for a matrix in a file."""

MAX_ANGLE = 1e3
"""Largest accepted ``|rotvec|`` and ``|roll|``, ``|pitch|``, ``|yaw|`` [rad] (57 296 deg): beyond it the
angle modulo a turn keeps too few digits to mean what was written."""

MAX_POSITION = 1e6
"""Largest accepted position component [m]."""

FORMAT_VERSION = 1
METHODS = ("exact", "linear")
FRAMES = ("world", "home_tool")
ORIENTATION_KEYS = ("quaternion", "quaternion_wxyz", "rpy_deg", "rpy", "matrix", "rotvec")
WAYPOINT_KEYS = ("time", *ORIENTATION_KEYS, "position")
TOP_KEYS = (
    "version",
    "description",
    "method",
    "frame",
    "robot",
    "start_velocity",
    "end_velocity",
    "start_linear_velocity",
    "end_linear_velocity",
    "max_angular_velocity",
    "max_angular_acceleration",
    "max_linear_velocity",
    "max_linear_acceleration",
    "dwell",
    "waypoints",
    "obstacles",  # the run's environment, validated by planner.io.obstacles
)


class WaypointFileError(FileFormatError):
    """A waypoint file (or dict) that does not validate.

    Attributes:
        item: ``"waypoint 3"`` or the top-level key, e.g. ``"max_angular_velocity"``.
        index: the waypoint index (from 0), or None for a top-level problem.
        line: the 1-based file line (YAML only), or None.
        source: the file name, or ``"<string>"``.
    """

    _ITEM_IS_SOURCE = False  # item None: a problem of the whole set


# ----------------------------------------------------------------------------------------------- YAML


def _yaml_lines(node: yaml.Node, path: tuple, lines: dict[tuple, int], source: str) -> None:
    """Record the 1-based line of every mapping value and sequence item, keyed by its path."""
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        seen: dict[Any, int] = {}
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else repr(key_node)
            line = key_node.start_mark.line + 1
            if key in seen:
                where = _where(path, lines, source, line=line)
                raise WaypointFileError(
                    f"{where}: duplicate key {key!r} (first at line {seen[key]})",
                    item=_item_of(path) or str(key),
                    index=_index_of(path),
                    line=line,
                    source=source,
                )
            seen[key] = line
            key_path = (*path, key)
            _yaml_lines(value_node, key_path, lines, source)
            lines[key_path] = line
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _yaml_lines(item, (*path, i), lines, source)


def _index_of(path: tuple) -> int | None:
    if len(path) >= 2 and path[0] == "waypoints" and isinstance(path[1], int):
        return path[1]
    return None


def _item_of(path: tuple) -> str | None:
    index = _index_of(path)
    if index is not None:
        return f"waypoint {index}"
    return str(path[0]) if path else None


def _where(path: tuple, lines: Mapping[tuple, int], source: str, *, line: int | None = None) -> str:
    if line is None:
        line = lines.get(path)
    parts = [source]
    if line is not None:
        parts.append(f"line {line}")
    index = _index_of(path)
    if index is not None:
        parts.append(f"waypoint {index}")
    return ", ".join(parts)


# ----------------------------------------------------------------------------------------- validation


class _Checker:
    """Validates the plain data of one file, raising errors that carry the waypoint and line."""

    def __init__(self, lines: Mapping[tuple, int], source: str) -> None:
        self.lines = lines
        self.source = source

    def fail(self, path: tuple, message: str) -> WaypointFileError:
        line = self.lines.get(path)
        if line is None and len(path) > 2:
            line = self.lines.get(path[:2])
        where = _where(path, self.lines, self.source, line=line)
        key = path[-1] if path and not isinstance(path[-1], int) else None
        prefix = f"{where}: {key}" if key is not None else where
        return WaypointFileError(
            f"{prefix}: {message}",
            item=_item_of(path),
            index=_index_of(path),
            line=line,
            source=self.source,
        )

    def number(self, path: tuple, value: Any, *, positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(path, f"expected a number, got {value!r}")
        x = float(value)
        if not math.isfinite(x):
            raise self.fail(path, f"expected a finite number, got {value!r}")
        if positive and x <= 0.0:
            raise self.fail(path, f"expected a number > 0, got {value!r}")
        return x

    def vector(self, path: tuple, value: Any, length: int) -> np.ndarray:
        if not isinstance(value, (list, tuple)):
            raise self.fail(path, f"expected a list of {length} numbers, got {value!r}")
        if len(value) != length:
            raise self.fail(path, f"expected {length} numbers, got {len(value)}")
        return np.array([self.number(path, v) for v in value], dtype=float)

    def position(self, path: tuple, value: Any) -> np.ndarray:
        p = self.vector(path, value, 3)
        if np.max(np.abs(p)) > MAX_POSITION:
            raise self.fail(
                path, f"component {float(np.max(np.abs(p))):.6g} m beyond the supported {MAX_POSITION:g} m"
            )
        return p

    def choice(self, path: tuple, value: Any, allowed: tuple[str, ...]) -> str:
        if not isinstance(value, str) or value not in allowed:
            raise self.fail(path, f"expected one of {', '.join(allowed)}; got {value!r}")
        return value

    def end_velocity(self, path: tuple, value: Any) -> np.ndarray | str:
        if isinstance(value, str):
            if value != "natural":
                raise self.fail(path, f"expected a list of 3 numbers or 'natural', got {value!r}")
            return "natural"
        return self.vector(path, value, 3)

    def rotation(self, path: tuple, key: str, value: Any) -> np.ndarray:
        """One validated orientation as a rotation matrix (see :meth:`rotation_spec`)."""
        return _matrices([self.rotation_spec(path, key, value)])[0]

    def rotation_spec(self, path: tuple, key: str, value: Any) -> tuple[str, np.ndarray]:
        """One orientation validated, not yet converted: ``("quat", unit (x, y, z, w))``, ``("xyz",
        angles [rad])``, ``("rotvec", [rad])`` or ``("matrix", projected (3, 3))``, so that a file's
        waypoints convert in one scipy call per kind (:func:`_matrices`)."""
        p = (*path, key)
        if key in ("quaternion", "quaternion_wxyz"):
            q = self.vector(p, value, 4)
            if key == "quaternion_wxyz":
                q = np.roll(q, -1)
            norm = _norm(q)
            if norm == 0.0:
                raise self.fail(p, "zero quaternion")
            if abs(norm - 1.0) > UNIT_TOLERANCE:
                raise self.fail(p, f"not a unit quaternion: norm {norm:.6g}, allowed 1 +- {UNIT_TOLERANCE:g}")
            return "quat", q / norm
        if key in ("rpy_deg", "rpy"):
            rpy = self.vector(p, value, 3)
            rad = np.radians(rpy) if key == "rpy_deg" else rpy
            if np.max(np.abs(rad)) > MAX_ANGLE:
                deg = key == "rpy_deg"
                limit, unit = (math.degrees(MAX_ANGLE), "deg") if deg else (MAX_ANGLE, "rad")
                raise self.fail(
                    p,
                    f"angle {float(np.max(np.abs(rpy))):.6g} {unit} beyond the supported {limit:.6g} {unit}",
                )
            return "xyz", rad
        if key == "rotvec":
            rv = self.vector(p, value, 3)
            angle = _norm(rv)
            if angle > MAX_ANGLE:
                raise self.fail(
                    p, f"rotation angle |rotvec| = {angle:.6g} rad beyond the supported {MAX_ANGLE:g} rad"
                )
            return "rotvec", rv
        # matrix
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            raise self.fail(p, f"expected 3 rows of 3 numbers, got {value!r}")
        m = np.array([self.vector(p, row, 3) for row in value])
        err = float(np.max(np.abs(m.T @ m - np.eye(3))))
        if err > UNIT_TOLERANCE:
            raise self.fail(p, f"not orthonormal: max|R^T R - I| = {err:.3g}, allowed {UNIT_TOLERANCE:g}")
        det = float(np.linalg.det(m))
        if det <= 0.0:
            raise self.fail(p, f"det = {det:.6g}: a reflection, not a rotation")
        u, _, vt = np.linalg.svd(m)
        return "matrix", u @ vt


def _matrices(specs: list[tuple[str, np.ndarray]]) -> np.ndarray:
    """``(n, 3, 3)`` rotation matrices of validated orientations (:meth:`_Checker.rotation_spec`), one
    scipy conversion per kind (a 10,000-waypoint file: 0.1 s against 1.2 s one by one, 2026-12-21);
    each row as the same conversion of that one orientation gives."""
    out = np.empty((len(specs), 3, 3))
    for kind in ("quat", "xyz", "rotvec", "matrix"):
        rows = [i for i, (k, _) in enumerate(specs) if k == kind]
        if not rows:
            continue
        values = np.array([specs[i][1] for i in rows])
        if kind == "quat":
            out[rows] = Rotation.from_quat(values).as_matrix()
        elif kind == "xyz":
            out[rows] = Rotation.from_euler("xyz", values).as_matrix()
        elif kind == "rotvec":
            out[rows] = Rotation.from_rotvec(values).as_matrix()
        else:
            out[rows] = values
    return out


@dataclass(frozen=True, eq=False)
class WaypointSet:
    """Validated waypoints: orientations, optional times and positions, and the file's options.

    Build it with :func:`load_waypoints`, :func:`parse_waypoints` or :meth:`from_dict`, which validate;
    the plain constructor only stores (the trajectory classes check what they receive).

    Attributes:
        rotations: ``(n, 3, 3)`` tool-to-``frame`` rotation matrices, n >= 2.
        times: ``(n,)`` strictly increasing [s], or None (allocate from the limits).
        positions: ``(n, 3)`` tool positions in ``frame`` [m], or None (orientation only).
        method: ``"exact"`` or ``"linear"`` (the OrientationSpline method).
        frame: ``"world"`` or ``"home_tool"`` (see the module docstring).
        robot: robot name or None.
        start_velocity, end_velocity: angular end conditions: ``(3,)`` [rad/s] in ``frame``,
            ``"natural"``, or None (rest).
        start_linear_velocity, end_linear_velocity: the same for the position [m/s].
        max_angular_velocity, max_angular_acceleration: limits [rad/s], [rad/s^2], or None.
        max_linear_velocity, max_linear_acceleration: limits [m/s], [m/s^2], or None.
        dwell: duration [s] of a zero-motion segment when times are allocated.
        description: free text or None.
        lines: ``(n,)`` 1-based file line of each waypoint (YAML), or None.
        source: file name or ``"<string>"``/``"<dict>"``.
        obstacles: the file's ``obstacles`` list (:mod:`planner.io.obstacles`), ``()`` when it has none;
            not written back by :meth:`save`.
    """

    rotations: np.ndarray
    times: np.ndarray | None = None
    positions: np.ndarray | None = None
    method: str = "exact"
    frame: str = "world"
    robot: str | None = None
    start_velocity: np.ndarray | str | None = None
    end_velocity: np.ndarray | str | None = None
    start_linear_velocity: np.ndarray | str | None = None
    end_linear_velocity: np.ndarray | str | None = None
    max_angular_velocity: float | None = None
    max_angular_acceleration: float | None = None
    max_linear_velocity: float | None = None
    max_linear_acceleration: float | None = None
    dwell: float = DEFAULT_DWELL
    description: str | None = None
    lines: tuple[int, ...] | None = None
    source: str = "<dict>"
    obstacles: tuple = ()

    def __post_init__(self) -> None:
        for name in ("rotations", "times", "positions"):
            value = getattr(self, name)
            if value is not None:
                value = np.array(value, dtype=float)
                value.flags.writeable = False
                object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def has_times(self) -> bool:
        """True when the waypoints carry times (else they are allocated from the limits)."""
        return self.times is not None

    @property
    def has_position(self) -> bool:
        """True when the waypoints carry tool positions."""
        return self.positions is not None

    # ------------------------------------------------------------------------------------ building

    @classmethod
    def from_dict(
        cls, data: Any, *, source: str = "<dict>", lines: Mapping[tuple, int] | None = None
    ) -> WaypointSet:
        """Validate plain data (as parsed from YAML/JSON) into a :class:`WaypointSet`.

        Args:
            data: the top-level mapping.
            source: name used in error messages.
            lines: optional map from a key path (``("waypoints", 3, "quaternion")``) to its file line.

        Raises:
            WaypointFileError: naming the waypoint (and line where known).
        """
        c = _Checker(lines or {}, source)
        if not isinstance(data, Mapping):
            raise c.fail((), f"expected a mapping with a 'waypoints' list, got {type(data).__name__}")
        unknown = [k for k in data if k not in TOP_KEYS]
        if unknown:
            raise c.fail(
                (str(unknown[0]),),
                f"unknown top-level key; allowed: {', '.join(TOP_KEYS)}",
            )
        if "version" in data and (isinstance(data["version"], bool) or data["version"] != FORMAT_VERSION):
            raise c.fail(
                ("version",), f"unsupported version {data['version']!r}; supported: {FORMAT_VERSION}"
            )
        if "waypoints" not in data:
            raise c.fail((), "missing the 'waypoints' list")
        items = data["waypoints"]
        if not isinstance(items, list):
            raise c.fail(("waypoints",), f"expected a list of waypoints, got {type(items).__name__}")
        if len(items) < 2:
            raise c.fail(("waypoints",), f"need at least 2 waypoints, got {len(items)}")

        rotations, times, positions = [], [], []
        for i, wp in enumerate(items):
            path = ("waypoints", i)
            if not isinstance(wp, Mapping):
                raise c.fail(path, f"expected a mapping, got {wp!r}")
            bad = [k for k in wp if k not in WAYPOINT_KEYS]
            if bad:
                raise c.fail(
                    (*path, str(bad[0])), f"unknown waypoint key; allowed: {', '.join(WAYPOINT_KEYS)}"
                )
            given = [k for k in wp if k in ORIENTATION_KEYS]
            if not given:
                raise c.fail(path, f"missing orientation: give exactly one of {', '.join(ORIENTATION_KEYS)}")
            if len(given) > 1:
                raise c.fail(
                    (*path, given[1]),
                    f"two orientations ({' and '.join(given)}); give exactly one",
                )
            rotations.append(c.rotation_spec(path, given[0], wp[given[0]]))
            times.append(c.number((*path, "time"), wp["time"]) if "time" in wp else None)
            positions.append(c.position((*path, "position"), wp["position"]) if "position" in wp else None)

        times_arr = _all_or_none(c, times, "time")
        positions_arr = _all_or_none(c, positions, "position")
        if times_arr is not None:
            _check_file_times(c, times_arr)

        kw: dict[str, Any] = {}
        kw["method"] = c.choice(("method",), data["method"], METHODS) if "method" in data else "exact"
        kw["frame"] = c.choice(("frame",), data["frame"], FRAMES) if "frame" in data else "world"
        for key in ("robot", "description"):
            if key in data:
                if not isinstance(data[key], str):
                    raise c.fail((key,), f"expected text, got {data[key]!r}")
                kw[key] = data[key]
        for key in ("start_velocity", "end_velocity", "start_linear_velocity", "end_linear_velocity"):
            if key in data:
                if "linear" in key and positions_arr is None:
                    raise c.fail((key,), "linear end conditions need waypoint positions")
                kw[key] = c.end_velocity((key,), data[key])
        limit_keys = ("max_angular_velocity", "max_angular_acceleration")
        linear_keys = ("max_linear_velocity", "max_linear_acceleration")
        for key in (*limit_keys, *linear_keys, "dwell"):
            if key in data:
                kw[key] = c.number((key,), data[key], positive=True)
        if "dwell" in kw and not MIN_SEGMENT_DURATION <= kw["dwell"] <= MAX_SEGMENT_DURATION:
            raise c.fail(("dwell",), f"expected a duration within the supported [{MIN_SEGMENT_DURATION:g}, "
                                     f"{MAX_SEGMENT_DURATION:g}] s, got {data['dwell']!r}")  # fmt: skip
        if times_arr is not None:
            given_limits = [k for k in (*limit_keys, *linear_keys, "dwell") if k in data]
            if given_limits:
                raise c.fail(
                    (given_limits[0],),
                    "the waypoints have times, so limits are not used; give either times or limits",
                )
        else:
            for key in limit_keys:
                if key not in data:
                    raise c.fail((), f"waypoints without times need {key} (and the other angular limit)")
            if positions_arr is not None:
                for key in linear_keys:
                    if key not in data:
                        raise c.fail((), f"untimed waypoints with positions need {key}")
            else:
                for key in linear_keys:
                    if key in data:
                        raise c.fail((key,), "linear limits need waypoint positions")
        if "obstacles" in data:  # the environment: validated by its own module
            from planner.io.obstacles import obstacles_from_list

            base = Path(source).parent if Path(source).is_file() else None
            kw["obstacles"] = obstacles_from_list(data["obstacles"], source=source, lines=c.lines,
                                                  base_dir=base)
        line_list = [c.lines.get(("waypoints", i)) for i in range(len(items))]
        return cls(
            rotations=_matrices(rotations),
            times=times_arr,
            positions=positions_arr,
            lines=tuple(line_list) if all(v is not None for v in line_list) else None,  # type: ignore[arg-type]
            source=source,
            **kw,
        )

    # --------------------------------------------------------------------------------- trajectories

    def to_trajectory(
        self,
        base_rotation: Any = None,
        base_position: Any = None,
        *,
        start_time: float = 0.0,
    ):
        """Build the trajectory: an ``OrientationSpline`` (no positions) or a ``PoseTrajectory``.

        Args:
            base_rotation: ``(3, 3)`` rotation (or scipy ``Rotation``) of the home tool pose in the world,
                required with ``frame: home_tool``, refused with ``frame: world``.
            base_position: ``(3,)`` [m] home tool position; required with ``frame: home_tool`` and
                positions.
            start_time: first time [s] when the times are allocated from the limits (file times are
                used as written).

        Raises:
            InputError: a missing or unexpected base pose; an error of the trajectory that names a
                waypoint (``times[3]``, ``waypoint 3``) comes back as a :class:`WaypointFileError`
                with this set's source and that waypoint's line.
        """
        rotations, positions, ends = self._in_world(base_rotation, base_position)
        try:
            return self._build(rotations, positions, ends, start_time)
        except WaypointFileError:
            raise
        except InputError as exc:
            raise self._located(exc) from None

    def _located(self, exc: InputError) -> InputError:
        """``exc`` with the file, line and waypoint where its item names a waypoint, else as it is."""
        found = re.fullmatch(r"(?:waypoint |[a-z_]+\[)(\d+)\]?", str(exc.item or ""))
        if found is None or int(found.group(1)) >= len(self):
            return exc
        i = int(found.group(1))
        line = None if self.lines is None else self.lines[i]
        where = ", ".join([self.source, *([f"line {line}"] if line else []), f"waypoint {i}"])
        error = WaypointFileError(
            f"{where}: {exc}", item=f"waypoint {i}", index=i, line=line, source=self.source
        )
        return error

    def _build(
        self, rotations: np.ndarray, positions: np.ndarray | None, ends: dict[str, Any], start_time: float
    ):
        if self.times is None:
            from planner.trajectories.timing import allocate_times

            # None (a set built without limits) reaches allocate_times' own check, which raises LimitError.
            alloc = allocate_times(
                rotations,
                cast(float, self.max_angular_velocity),
                cast(float, self.max_angular_acceleration),
                positions=positions,
                max_linear_velocity=self.max_linear_velocity,
                max_linear_acceleration=self.max_linear_acceleration,
                method=self.method,
                dwell=self.dwell,
                start_time=start_time,
                **ends,
            )
            times = alloc.times
        else:
            times = self.times
        if positions is None:
            from planner.trajectories.orientation import OrientationSpline

            return OrientationSpline(
                times,
                rotations,
                method=self.method,
                start_velocity=ends["start_velocity"],
                end_velocity=ends["end_velocity"],
            )
        from planner.trajectories.pose import PoseTrajectory

        return PoseTrajectory.from_waypoints(times, rotations, positions, method=self.method, **ends)

    def _in_world(self, base_rotation: Any, base_position: Any):
        rotations = np.array(self.rotations)
        positions = None if self.positions is None else np.array(self.positions)
        names = ("start_velocity", "end_velocity", "start_linear_velocity", "end_linear_velocity")
        ends: dict[str, Any] = {k: getattr(self, k) for k in names}
        if not self.has_position:
            del ends["start_linear_velocity"], ends["end_linear_velocity"]
        if self.frame == "world":
            if base_rotation is not None or base_position is not None:
                raise InputError(
                    f"{self.source}: frame is 'world', so base_rotation/base_position must not be given "
                    "(they compose poses given relative to the home tool pose, frame 'home_tool')",
                    item="frame",
                )
            return rotations, positions, ends
        if base_rotation is None:
            raise InputError(
                f"{self.source}: frame is 'home_tool': pass base_rotation (and base_position with "
                "positions), the tool pose at the robot's home posture",
                item="base_rotation",
            )
        rb = _as_rotation(base_rotation, "base_rotation")
        rotations = np.einsum("ij,njk->nik", rb, rotations)
        if positions is not None:
            if base_position is None:
                raise InputError(
                    f"{self.source}: frame is 'home_tool' with positions: pass base_position [m]",
                    item="base_position",
                )
            pb = as_float_array(base_position, "base_position")
            if pb.shape != (3,) or not np.all(np.isfinite(pb)):
                raise InputError(
                    f"base_position: expected 3 finite numbers [m], got {base_position!r}",
                    item="base_position",
                )
            positions = positions @ rb.T + pb
        for k, v in ends.items():
            if isinstance(v, np.ndarray):
                ends[k] = rb @ v
        return rotations, positions, ends

    # ---------------------------------------------------------------------------------- round trip

    def to_dict(self) -> dict[str, Any]:
        """Plain data in the file format (orientations as ``quaternion`` x, y, z, w); inverse of from_dict."""
        out: dict[str, Any] = {"version": FORMAT_VERSION}
        if self.description is not None:
            out["description"] = self.description
        out["method"] = self.method
        out["frame"] = self.frame
        if self.robot is not None:
            out["robot"] = self.robot
        for key in ("start_velocity", "end_velocity", "start_linear_velocity", "end_linear_velocity"):
            v = getattr(self, key)
            if v is not None:
                out[key] = v if isinstance(v, str) else [float(x) for x in v]
        if self.times is None:
            for key in (
                "max_angular_velocity",
                "max_angular_acceleration",
                "max_linear_velocity",
                "max_linear_acceleration",
                "dwell",
            ):
                v = getattr(self, key)
                if v is not None:
                    out[key] = float(v)
        quats = Rotation.from_matrix(self.rotations).as_quat(canonical=True)
        waypoints = []
        for i in range(len(self)):
            wp: dict[str, Any] = {}
            if self.times is not None:
                wp["time"] = float(self.times[i])
            wp["quaternion"] = [float(x) for x in quats[i]]
            if self.positions is not None:
                wp["position"] = [float(x) for x in self.positions[i]]
            waypoints.append(wp)
        out["waypoints"] = waypoints
        if self.obstacles:  # the run's environment travels with the file (plan's output kept none)
            from planner.io.obstacles import obstacle_to_dict

            out["obstacles"] = [obstacle_to_dict(o) for o in self.obstacles]
        return out

    def dumps(self, format: str = "yaml") -> str:
        """The file text (``"yaml"`` or ``"json"``); floats are written in full precision."""
        data = self.to_dict()
        if format == "json":
            return json.dumps(data, indent=2) + "\n"
        if format == "yaml":
            return yaml.safe_dump(data, sort_keys=False, default_flow_style=None)
        raise InputError(f"unknown format {format!r}; known: yaml, json", item="format")

    def save(self, path: str | Path) -> Path:
        """Write the file; the format follows the suffix (``.json``, else YAML). Returns the path."""
        path = Path(path)
        return atomic_write(path, self.dumps("json" if path.suffix.lower() == ".json" else "yaml"))


def _norm(v: np.ndarray) -> float:
    """Euclidean norm without overflow for finite entries up to the largest double (scaled first)."""
    scale = float(np.max(np.abs(v)))
    return 0.0 if scale == 0.0 else float(np.linalg.norm(v / scale)) * scale


def _num(x: float) -> str:
    """Shortest text that reads back as ``x`` (every digit that differs is shown): 2 s, 1.0000001 s."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


def _check_file_times(c: _Checker, times: np.ndarray) -> None:
    """The knot-time rules of :func:`planner.checks.check_times`, failing with the waypoint and line."""
    for i, t in enumerate(times):
        if abs(t) > MAX_TIME:
            raise c.fail(("waypoints", i, "time"), f"{_num(t)} s is beyond the supported +-{MAX_TIME:g} s")
    for i in range(1, len(times)):
        step = times[i] - times[i - 1]
        if not step > 0:
            raise c.fail(
                ("waypoints", i, "time"),
                f"times must be strictly increasing: {_num(times[i])} s after {_num(times[i - 1])} s",
            )
        if not MIN_SEGMENT_DURATION <= step <= MAX_SEGMENT_DURATION:
            raise c.fail(
                ("waypoints", i, "time"),
                f"the segment from waypoint {i - 1} lasts {step:.6g} s, outside the supported "
                f"[{MIN_SEGMENT_DURATION:g}, {MAX_SEGMENT_DURATION:g}] s",
            )


def _all_or_none(c: _Checker, values: list, key: str) -> np.ndarray | None:
    have = [v is not None for v in values]
    if all(have):
        return np.array(values, dtype=float)
    if not any(have):
        return None
    first_with = have.index(True)
    first_without = have.index(False)
    raise c.fail(
        ("waypoints", first_without),
        f"has no {key} but waypoint {first_with} has one: give {key} for every waypoint or for none",
    )


def _as_rotation(value: Any, name: str) -> np.ndarray:
    if isinstance(value, Rotation):
        if not value.single:
            raise InputError(f"{name}: expected a single rotation", item=name)
        return value.as_matrix()
    m = as_float_array(value, name)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        raise InputError(f"{name}: expected a finite (3, 3) rotation matrix, got shape {m.shape}", item=name)
    err = float(np.max(np.abs(m.T @ m - np.eye(3))))
    if err > 1e-6 or np.linalg.det(m) <= 0:
        raise InputError(
            f"{name}: not a rotation matrix (max|R^T R - I| = {err:.3g}, det must be +1)", item=name
        )
    return m


# ------------------------------------------------------------------------------------------- loading


def parse_waypoints(text: str, *, format: str = "yaml", source: str = "<string>") -> WaypointSet:
    """Parse waypoint file text (``format`` ``"yaml"`` or ``"json"``) into a :class:`WaypointSet`.

    Raises:
        WaypointFileError: a syntax error or a validation error (naming waypoint and line).
    """
    try:
        if format == "json":
            return WaypointSet.from_dict(load_json(text, source), source=source)
        if format != "yaml":
            raise InputError(f"unknown format {format!r}; known: yaml, json", item="format")
        data, node = load_yaml(text, source)
        lines: dict[tuple, int] = {}
        _yaml_lines(node, (), lines, source)
    except FileFormatError as exc:
        if isinstance(exc, WaypointFileError):
            raise
        raise WaypointFileError(str(exc), line=exc.line, source=source) from None
    return WaypointSet.from_dict(data, source=source, lines=lines)


def load_waypoints(path: str | Path) -> WaypointSet:
    """Load a waypoint file: JSON for a ``.json`` suffix, else YAML (``.yaml``/``.yml``).

    Raises:
        InputError: a missing file; WaypointFileError: a file that does not validate.
    """
    path = Path(path)
    text, fmt = read_document(path, what="waypoint file", error=WaypointFileError)
    return parse_waypoints(text, format=fmt, source=str(path))
