"""Obstacle files: the environment of a run in YAML or JSON, validated like the waypoint files.

An ``obstacles`` list, either at the top of a waypoint file or in its own file (a mapping with an
``obstacles`` key, optionally ``version: 1`` and ``description``, or the bare list)::

    obstacles:
      - name: table                   # unique, required
        box: [1.2, 1.2, 0.05]         # full sizes [m]
        position: [0, 0, -0.025]      # [m], world
        rpy_deg: [0, 0, 0]            # optional: one orientation key as in waypoints (default identity)
        ignore: [shoulder_link]       # optional: robot links never paired with this obstacle
      - name: ball
        sphere: 0.05                  # radius [m]
        position: [0.4, 0.3, 0.4]
      - name: post
        cylinder: [0.04, 0.6]         # [r, length] [m], along the obstacle's z axis (capsule: the same)
        position: [-0.4, 0.3, 0.3]
      - name: wall
        plane: [-1, 0, 0, -0.9]       # [nx, ny, nz, offset]: n . p <= offset is solid; no pose
      - name: fixture
        mesh: fixture.stl             # a mesh file, relative to this file; scale: [sx, sy, sz] optional
        position: [0.5, -0.3, 0.0]

Each obstacle has exactly one shape key (``box``, ``sphere``, ``capsule``, ``cylinder``, ``plane``,
``mesh``). Sizes must be finite and > 0, orientations rigid (as in waypoint files: unit quaternions and
orthonormal matrices within 1e-3), names unique. Errors are :class:`ObstacleFileError` (an
:class:`~planner.errors.InputError`) naming the obstacle (its name, else its index) and, for YAML, the
file line: ``scene.yaml, line 4, obstacle 'table': box: expected a number > 0, got -1``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from planner.collision.geometry import SHAPES, Obstacle, mesh_vertices
from planner.errors import InputError
from planner.io.safeload import FileFormatError, load_json, load_yaml, read_document
from planner.io.waypoints import ORIENTATION_KEYS, _Checker, _yaml_lines

__all__ = ["OBSTACLE_KEYS", "ObstacleFileError", "load_obstacles", "obstacle_to_dict", "obstacles_from_list",
           "parse_obstacles"]

OBSTACLE_KEYS = ("name", *SHAPES, "position", *ORIENTATION_KEYS, "scale", "ignore")
_FILE_KEYS = ("version", "description", "obstacles")


class ObstacleFileError(FileFormatError):
    """An obstacle list that does not validate.

    Attributes:
        item: ``"obstacle 'table'"`` (or ``"obstacle 2"`` before the name is known).
        index: the obstacle's index (from 0), or None.
        line: the 1-based file line (YAML), or None.
        source: the file name.
    """

    _ITEM_IS_SOURCE = False


class _ObstacleChecker(_Checker):
    """The waypoint files' checks, with errors that name the obstacle."""

    def __init__(self, lines: Mapping[tuple, int], source: str, names: dict[int, str]) -> None:
        super().__init__(lines, source)
        self.names = names

    def fail(self, path: tuple, message: str) -> ObstacleFileError:  # type: ignore[override]
        line = None
        for n in range(len(path), 0, -1):
            line = self.lines.get(path[:n])
            if line is not None:
                break
        parts = [self.source] + ([f"line {line}"] if line is not None else [])
        index = path[1] if len(path) >= 2 and isinstance(path[1], int) else None
        item = None
        if index is not None:
            item = f"obstacle '{self.names[index]}'" if index in self.names else f"obstacle {index}"
            parts.append(item)
        key = path[2] if len(path) >= 3 and isinstance(path[2], str) else None
        prefix = ", ".join(parts) + (f": {key}" if key else "")
        return ObstacleFileError(
            f"{prefix}: {message}", item=item or "obstacles", index=index, line=line, source=self.source
        )


def obstacles_from_list(
    items: Any,
    *,
    source: str = "<list>",
    lines: Mapping[tuple, int] | None = None,
    base_dir: str | Path | None = None,
) -> tuple[Obstacle, ...]:
    """Validate a plain ``obstacles`` list (as parsed from YAML/JSON); paths are ``("obstacles", i, key)``.

    Args:
        items: the list of obstacle mappings.
        source: the file name for messages; lines: key path to file line (YAML).
        base_dir: directory that relative ``mesh`` paths are taken from (the file's).

    Raises:
        ObstacleFileError: naming the obstacle and line.
    """
    names: dict[int, str] = {}
    c = _ObstacleChecker(lines or {}, source, names)
    if not isinstance(items, list):
        raise c.fail(("obstacles",), f"expected a list of obstacles, got {type(items).__name__}")
    out: list[Obstacle] = []
    for i, ob in enumerate(items):
        path = ("obstacles", i)
        if not isinstance(ob, Mapping):
            raise c.fail(path, f"expected a mapping, got {ob!r}")
        name = ob.get("name")
        if not isinstance(name, str) or not name:
            raise c.fail((*path, "name"), f"every obstacle needs a non-empty text name, got {name!r}")
        if name in names.values():
            raise c.fail((*path, "name"), f"duplicate obstacle name {name!r}")
        names[i] = name
        bad = [k for k in ob if k not in OBSTACLE_KEYS]
        if bad:
            raise c.fail((*path, str(bad[0])), f"unknown obstacle key; allowed: {', '.join(OBSTACLE_KEYS)}")
        out.append(_obstacle(c, path, ob, base_dir))
    return tuple(out)


def _obstacle(c: _ObstacleChecker, path: tuple, ob: Mapping, base_dir: str | Path | None) -> Obstacle:
    shapes = [k for k in ob if k in SHAPES]
    if len(shapes) != 1:
        what = "no shape" if not shapes else f"two shapes ({' and '.join(shapes)})"
        raise c.fail(
            path if not shapes else (*path, shapes[1]), f"{what}: give exactly one of {', '.join(SHAPES)}"
        )
    shape = shapes[0]
    p = (*path, shape)
    value = ob[shape]
    mesh: str | None = None
    size: tuple[float, ...]
    if shape == "mesh":
        if not isinstance(value, str) or not value:
            raise c.fail(p, f"expected a mesh file path, got {value!r}")
        mesh_path = Path(value) if base_dir is None or Path(value).is_absolute() else Path(base_dir) / value
        if not mesh_path.is_file():
            raise c.fail(p, f"no such mesh file: {str(mesh_path)!r}")
        try:  # a file coal cannot read is named here with its line, not later as a bare C++ message
            mesh_vertices(str(mesh_path))
        except InputError:
            raise c.fail(p, f"cannot read mesh file {str(mesh_path)!r} (not a mesh format coal reads: "
                            "STL, OBJ, DAE, PLY, ...)") from None  # fmt: skip
        mesh, size = str(mesh_path), ()
    elif SHAPES[shape] == 1:
        size = (c.number(p, value, positive=True),)
    else:
        vec = c.vector(p, value, SHAPES[shape])
        if shape != "plane":
            for x in vec:
                if x <= 0:
                    raise c.fail(p, f"sizes must be > 0 [m], got {[float(v) for v in vec]}")
        elif np.linalg.norm(vec[:3]) < 1e-9:
            raise c.fail(p, f"the normal [nx, ny, nz] must be non-zero, got {[float(v) for v in vec[:3]]}")
        size = tuple(vec)
    given = [k for k in ob if k in ORIENTATION_KEYS]
    if shape == "plane" and (given or "position" in ob):
        raise c.fail(
            (*path, (given or ["position"])[0]), "a plane takes no pose (its value is [nx, ny, nz, offset])"
        )
    if len(given) > 1:
        raise c.fail((*path, given[1]), f"two orientations ({' and '.join(given)}); give at most one")
    rotation = c.rotation(path, given[0], ob[given[0]]) if given else None
    if shape != "plane" and "position" not in ob:
        raise c.fail(path, "missing position [x, y, z] [m]")
    position = c.vector((*path, "position"), ob["position"], 3) if "position" in ob else None
    scale: tuple[float, ...] = (1.0, 1.0, 1.0)
    if "scale" in ob:
        if shape != "mesh":
            raise c.fail((*path, "scale"), "only a mesh takes a scale")
        scale = tuple(float(x) for x in c.vector((*path, "scale"), ob["scale"], 3))
        if min(scale) <= 0:
            raise c.fail((*path, "scale"), f"expected 3 numbers > 0, got {[float(v) for v in scale]}")
    ignore = ob.get("ignore", [])
    if not isinstance(ignore, list) or not all(isinstance(x, str) for x in ignore):
        raise c.fail((*path, "ignore"), f"expected a list of link names, got {ignore!r}")
    try:
        return Obstacle(str(ob["name"]), shape, size, rotation, position, mesh, scale, tuple(ignore))  # type: ignore[arg-type]
    except InputError as exc:
        raise c.fail(path, str(exc)) from None


def parse_obstacles(
    text: str, *, format: str = "yaml", source: str = "<string>", base_dir: str | Path | None = None
) -> tuple[Obstacle, ...]:
    """Parse an obstacle file's text (``format`` ``"yaml"`` or ``"json"``).

    Raises:
        ObstacleFileError: a syntax error or an invalid obstacle (naming it and the line).
    """
    lines: dict[tuple, int] = {}
    try:
        if format == "json":
            data = load_json(text, source)
        elif format == "yaml":
            data, node = load_yaml(text, source)
            if node is None:
                raise ObstacleFileError(f"{source}: empty file", source=source)
            _yaml_lines(node, ("obstacles",) if isinstance(node, yaml.SequenceNode) else (), lines, source)
        else:
            raise InputError(f"unknown format {format!r}; known: yaml, json", item="format")
    except FileFormatError as exc:  # the waypoint files' rules: caps, UTF-8, YAML 1.2, no duplicates
        if isinstance(exc, ObstacleFileError):
            raise
        raise ObstacleFileError(str(exc), line=exc.line, source=source) from None
    if isinstance(data, list):
        data = {"obstacles": data}
    if not isinstance(data, Mapping) or "obstacles" not in data:
        raise ObstacleFileError(
            f"{source}: expected an 'obstacles' list (or a mapping with one)", source=source
        )
    unknown = [k for k in data if k not in _FILE_KEYS and k not in _WAYPOINT_FILE_KEYS]
    if unknown:
        raise ObstacleFileError(
            f"{source}: unknown top-level key {unknown[0]!r}; allowed: {', '.join(_FILE_KEYS)}", source=source
        )
    return obstacles_from_list(data["obstacles"], source=source, lines=lines, base_dir=base_dir)


def load_obstacles(path: str | Path) -> tuple[Obstacle, ...]:
    """Load an obstacle file (JSON for a ``.json`` suffix, else YAML); a waypoint file with an
    ``obstacles`` key works too. Relative mesh paths are taken from the file's directory.

    Raises:
        InputError: a missing file; ObstacleFileError: a file that does not validate.
    """
    path = Path(path)
    text, fmt = read_document(path, what="obstacle file", error=ObstacleFileError)
    return parse_obstacles(text, format=fmt, source=str(path), base_dir=path.parent)


def _waypoint_file_keys() -> tuple[str, ...]:
    from planner.io.waypoints import TOP_KEYS

    return TOP_KEYS


_WAYPOINT_FILE_KEYS = _waypoint_file_keys()  # a waypoint file may serve as the obstacle file


def obstacle_to_dict(o: Obstacle) -> dict[str, Any]:
    """One obstacle in the file format (inverse of the parser): its shape's value, ``position`` [m] and
    ``quaternion`` (x, y, z, w), a mesh's absolute path and scale, ``ignore``; a plane has no pose."""
    import os

    from scipy.spatial.transform import Rotation

    out: dict[str, Any] = {"name": o.name}
    if o.shape == "mesh":
        out["mesh"] = os.path.abspath(str(o.mesh))
        if tuple(o.scale) != (1.0, 1.0, 1.0):
            out["scale"] = [float(x) for x in o.scale]
    else:
        out[o.shape] = float(o.size[0]) if SHAPES[o.shape] == 1 else [float(x) for x in o.size]
    if o.shape != "plane":
        out["position"] = [float(x) for x in o.position]
        out["quaternion"] = [float(x) for x in Rotation.from_matrix(o.rotation).as_quat(canonical=True)]
    if o.ignore:
        out["ignore"] = list(o.ignore)
    return out
