"""Sweep spec files: which trajectories, and the grid of options to track them with, validated.

A spec is a YAML (or JSON) mapping. Every grid key is a list; the sweep runs every trajectory with every
combination (the product) of the grid values. Example::

    # orientation-planner sweep
    version: 1                        # optional, the only version is 1
    description: UR5 rates and noise  # optional free text
    trajectories: ["paths/*.yaml"]    # waypoint files or globs, relative to the spec file
    random: {count: 20, seed: 7, max_angle_deg: 40, duration: 2.0}   # and/or random attitude paths
    robots: [ur5]                     # registered robot names (robots.available())
    dt: [0.001, 0.004]                # control periods [s]
    solver: [osqp]                    # qpsolvers backends
    latency: [0, 2]                   # command latency [ticks]
    noise: [0.0, 1.0e-4]              # std of the measurement noise on q [rad]
    seeds: [0, 1]                     # seeds of that noise
    position: [auto]                  # optional: auto | hold | follow | free (default [auto])
    retime: [false]                   # optional: retime the reference first (planner.retime)
    obstacles: [null]                 # optional: obstacle scene files (relative to the spec), or null
    tolerances: {orientation_error_max: 0.01}   # optional, the Tolerances fields to change
    time_limit: 60                    # optional per-run limit [s] (default 600)

``random`` draws ``count`` paths of ``waypoints`` (default 4) attitudes, each within ``max_angle_deg`` of
the robot's home tool attitude (``frame: home_tool``), the first at home, evenly timed over ``duration``
[s], rest to rest; path ``i`` is drawn from ``numpy.random.default_rng([seed, i])`` so it does not
depend on the other paths. At least one of ``trajectories`` and ``random`` is required.

Errors are :class:`SweepSpecError` (an :class:`~planner.errors.InputError`) naming the key and, for
YAML, the file line, in the style of :mod:`planner.io.waypoints`: unknown keys (the error lists the
allowed ones), empty grids, unknown robots or solvers, globs that match no file, bad numbers. A waypoint
file that does not validate is not a spec error: that run's row carries the file's error.
"""

from __future__ import annotations

import glob
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import yaml

from planner.errors import InputError
from planner.ik.settings import POSITION_MODES
from planner.io.safeload import FileFormatError, load_json, load_yaml, read_document

__all__ = [
    "GRID_KEYS",
    "POSITION_MODES",
    "SPEC_KEYS",
    "SweepSpec",
    "SweepSpecError",
    "load_sweep_spec",
    "parse_sweep_spec",
]

FORMAT_VERSION = 1
DEFAULT_TIME_LIMIT = 600.0
#: grid keys: each a non-empty list; the grid is their product
GRID_KEYS = ("robots", "dt", "solver", "latency", "noise", "seeds", "position", "retime", "obstacles")
SPEC_KEYS = ("version", "description", "trajectories", "random", *GRID_KEYS, "tolerances", "time_limit")
RANDOM_KEYS = ("count", "seed", "max_angle_deg", "duration", "waypoints")
MAX_RUNS = 10_000_000


class SweepSpecError(InputError):
    """A sweep spec that does not validate.

    Attributes:
        item: the offending key (``"dt"``, ``"random.count"``), or None.
        line: the 1-based file line (YAML only), or None.
        source: the file name, or ``"<dict>"``.
    """

    def __init__(
        self, message: str, *, item: str | None = None, line: int | None = None, source: str | None = None
    ) -> None:
        super().__init__(message, item=item)
        self.line = line
        self.source = source


@dataclass(frozen=True)
class RandomPaths:
    """Random attitude paths: ``count`` paths of ``waypoints`` attitudes within ``max_angle_deg`` [deg]
    of home, over ``duration`` [s], drawn from ``default_rng([seed, i])``."""

    count: int
    seed: int
    max_angle_deg: float
    duration: float
    waypoints: int = 4


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep spec (see the module docstring). Grid values are tuples, in file order.

    Attributes:
        trajectories: ``(name, path)`` pairs: the name as matched relative to the spec folder, the
            resolved path (each glob expanded, sorted; duplicates removed).
        random: the random paths, or None.
        robots, dt [s], solver, latency [ticks], noise [rad], seeds, position, retime, obstacles
            (resolved scene paths or None): the grid.
        tolerances: the :class:`~planner.validation.result.Tolerances` fields given, as sorted pairs.
        time_limit: per-run limit [s].
        base_dir: the folder relative paths are resolved against.
        source: the file name or ``"<dict>"``.
    """

    trajectories: tuple[tuple[str, str], ...]
    random: RandomPaths | None
    robots: tuple[str, ...]
    dt: tuple[float, ...]
    solver: tuple[str, ...]
    latency: tuple[int, ...]
    noise: tuple[float, ...]
    seeds: tuple[int, ...]
    position: tuple[str, ...] = ("auto",)
    retime: tuple[bool, ...] = (False,)
    obstacles: tuple[str | None, ...] = (None,)
    tolerances: tuple[tuple[str, float], ...] = ()
    time_limit: float = DEFAULT_TIME_LIMIT
    base_dir: str = "."
    source: str = "<dict>"
    description: str | None = None

    @property
    def trajectory_count(self) -> int:
        """Trajectories per grid point (files plus random paths)."""
        return len(self.trajectories) + (self.random.count if self.random else 0)

    @property
    def run_count(self) -> int:
        """Number of runs: trajectories times the product of the grid sizes."""
        n = self.trajectory_count
        for key in GRID_KEYS:
            n *= len(getattr(self, key))
        return n

    @classmethod
    def from_dict(
        cls, data: Any, *, base_dir: str | Path = ".", source: str = "<dict>",
        lines: Mapping[str, int] | None = None,
    ) -> SweepSpec:  # fmt: skip
        """Validate plain data (as parsed from YAML/JSON); relative paths resolve against ``base_dir``.

        Raises:
            SweepSpecError: naming the key (and line where known).
        """
        return _Checker(lines or {}, source, Path(base_dir)).spec(data)


class _Checker:
    def __init__(self, lines: Mapping[str, int], source: str, base: Path) -> None:
        self.lines, self.source, self.base = lines, source, base

    def fail(self, key: str | None, message: str) -> SweepSpecError:
        line = self.lines.get(key.split(".")[0]) if key else None
        if key and key in self.lines:
            line = self.lines[key]
        where = self.source + (f", line {line}" if line is not None else "")
        prefix = f"{where}: {key}" if key else where
        return SweepSpecError(f"{prefix}: {message}", item=key, line=line, source=self.source)

    def number(self, key: str, value: Any, *, integer: bool = False, positive: bool = False,
               nonnegative: bool = False) -> Any:  # fmt: skip
        kind = "a whole number" if integer else "a number"
        ok = not isinstance(value, bool) and isinstance(value, int if integer else (int, float))
        if not ok or not math.isfinite(float(value)):
            raise self.fail(key, f"expected {kind}, got {value!r}")
        if positive and not value > 0:
            raise self.fail(key, f"expected {kind} > 0, got {value!r}")
        if nonnegative and not value >= 0:
            raise self.fail(key, f"expected {kind} >= 0, got {value!r}")
        return int(value) if integer else float(value)

    def grid(self, data: Mapping, key: str, default: Any = None) -> list[Any]:
        if key not in data:
            if default is None:
                raise self.fail(None, f"missing the grid key '{key}' (a non-empty list)")
            return list(default)
        values = data[key]
        if not isinstance(values, list):
            raise self.fail(key, f"expected a list (one value is [{values!r}]), got {values!r}")
        if not values:
            raise self.fail(key, "empty list: the grid would have no runs; give at least one value")
        return values

    def spec(self, data: Any) -> SweepSpec:
        if not isinstance(data, Mapping):
            raise self.fail(None, f"expected a mapping of sweep keys, got {type(data).__name__}")
        unknown = [k for k in data if k not in SPEC_KEYS]
        if unknown:
            raise self.fail(str(unknown[0]), f"unknown key; allowed: {', '.join(SPEC_KEYS)}")
        if "version" in data and (isinstance(data["version"], bool) or data["version"] != FORMAT_VERSION):
            raise self.fail("version", f"unsupported version {data['version']!r}; "
                                       f"supported: {FORMAT_VERSION}")
        description = data.get("description")
        if description is not None and not isinstance(description, str):
            raise self.fail("description", f"expected text, got {description!r}")
        if "trajectories" not in data and "random" not in data:
            raise self.fail(None, "no trajectories: give 'trajectories' (files or globs) or 'random'")
        trajectories = self.trajectories(data["trajectories"]) if "trajectories" in data else ()
        random = self.random(data["random"]) if "random" in data else None
        kw: dict[str, Any] = {}
        kw["robots"] = tuple(self.robot(v) for v in self.grid(data, "robots"))
        kw["dt"] = tuple(self.number("dt", v, positive=True) for v in self.grid(data, "dt"))
        kw["solver"] = tuple(self.solver(v) for v in self.grid(data, "solver"))
        kw["latency"] = tuple(self.number("latency", v, integer=True, nonnegative=True)
                              for v in self.grid(data, "latency"))  # fmt: skip
        kw["noise"] = tuple(self.number("noise", v, nonnegative=True) for v in self.grid(data, "noise"))
        kw["seeds"] = tuple(self.number("seeds", v, integer=True, nonnegative=True)
                            for v in self.grid(data, "seeds"))  # fmt: skip
        kw["position"] = tuple(self.choice("position", v, POSITION_MODES)
                               for v in self.grid(data, "position", ["auto"]))  # fmt: skip
        kw["retime"] = tuple(self.flag("retime", v) for v in self.grid(data, "retime", [False]))
        kw["obstacles"] = tuple(self.scene(v) for v in self.grid(data, "obstacles", [None]))
        for key in GRID_KEYS:
            values = kw[key]
            if len(set(values)) != len(values):
                raise self.fail(key, f"repeated value in {list(values)}: each grid value once")
        kw["tolerances"] = self.tolerances(data.get("tolerances", {}))
        if "time_limit" in data:
            kw["time_limit"] = self.number("time_limit", data["time_limit"], positive=True)
        spec = SweepSpec(trajectories=trajectories, random=random, base_dir=str(self.base),
                         source=self.source, description=description, **kw)  # fmt: skip
        if spec.trajectory_count == 0:
            raise self.fail("random.count", "no trajectories: random count is 0 and no files are given")
        if spec.run_count > MAX_RUNS:
            raise self.fail(None, f"the grid has {spec.run_count} runs, more than {MAX_RUNS}")
        return spec

    def trajectories(self, value: Any) -> tuple[tuple[str, str], ...]:
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not value:
            raise self.fail("trajectories", f"expected a non-empty list of files or globs, got {value!r}")
        out: dict[str, str] = {}
        for pattern in value:
            if not isinstance(pattern, str) or not pattern:
                raise self.fail("trajectories", f"expected a file name or glob, got {pattern!r}")
            full = pattern if Path(pattern).is_absolute() else str(self.base / pattern)
            matches = sorted(glob.glob(full, recursive=True)) if any(c in pattern for c in "*?[") else [full]
            matches = [m for m in matches if not Path(m).is_dir()]
            if not matches:
                raise self.fail("trajectories", f"'{pattern}' matches no file (relative to {self.base})")
            for m in matches:
                path = Path(m)
                name = str(path.relative_to(self.base)) if not Path(pattern).is_absolute() else str(path)
                out.setdefault(str(path.resolve()), name)
        return tuple((name, path) for path, name in out.items())

    def random(self, value: Any) -> RandomPaths:
        if not isinstance(value, Mapping):
            raise self.fail("random", f"expected a mapping with {', '.join(RANDOM_KEYS)}, got {value!r}")
        bad = [k for k in value if k not in RANDOM_KEYS]
        if bad:
            raise self.fail(f"random.{bad[0]}", f"unknown key; allowed: {', '.join(RANDOM_KEYS)}")
        for key in ("count", "seed", "max_angle_deg", "duration"):
            if key not in value:
                raise self.fail("random", f"missing '{key}' (needs {', '.join(RANDOM_KEYS[:4])})")
        angle = self.number("random.max_angle_deg", value["max_angle_deg"], positive=True)
        if angle > 180.0:
            raise self.fail("random.max_angle_deg", f"expected at most 180 degrees, got {angle:g}")
        n_wp = self.number("random.waypoints", value.get("waypoints", 4), integer=True, positive=True)
        if n_wp < 2:
            raise self.fail("random.waypoints", f"expected at least 2 waypoints, got {n_wp}")
        return RandomPaths(
            count=self.number("random.count", value["count"], integer=True, nonnegative=True),
            seed=self.number("random.seed", value["seed"], integer=True, nonnegative=True),
            max_angle_deg=angle,
            duration=self.number("random.duration", value["duration"], positive=True),
            waypoints=n_wp,
        )

    def robot(self, value: Any) -> str:
        import robots

        if not isinstance(value, str) or value.lower() not in robots.available():
            known = ", ".join(robots.available())
            raise self.fail("robots", f"unknown robot {value!r}; known robots: {known}")
        return value.lower()

    def solver(self, value: Any) -> str:
        import qpsolvers

        from planner.ik.backends import BOX

        known = [BOX, *sorted(qpsolvers.available_solvers)]  # the IK's own box-QP solver, the default
        if not isinstance(value, str) or value not in known:
            raise self.fail("solver", f"unknown or uninstalled QP solver {value!r}; "
                                     f"installed: {', '.join(known)}")
        return value

    def choice(self, key: str, value: Any, allowed: tuple[str, ...]) -> str:
        if not isinstance(value, str) or value not in allowed:
            raise self.fail(key, f"expected one of {', '.join(allowed)}; got {value!r}")
        return value

    def flag(self, key: str, value: Any) -> bool:
        if not isinstance(value, bool):
            raise self.fail(key, f"expected true or false, got {value!r}")
        return value

    def scene(self, value: Any) -> str | None:
        if value is None:
            return None
        if not isinstance(value, str) or not value:
            raise self.fail("obstacles", f"expected a scene file name or null, got {value!r}")
        path = Path(value) if Path(value).is_absolute() else self.base / value
        if not path.is_file():
            raise self.fail("obstacles", f"no scene file '{value}' (relative to {self.base})")
        return str(path.resolve())

    def tolerances(self, value: Any) -> tuple[tuple[str, float], ...]:
        from planner.validation.result import Tolerances

        names = [f.name for f in fields(Tolerances)]
        if not isinstance(value, Mapping):
            raise self.fail("tolerances", f"expected a mapping of Tolerances fields, got {value!r}")
        out = {}
        for key, x in value.items():
            if key not in names:
                raise self.fail(f"tolerances.{key}", f"unknown tolerance; allowed: {', '.join(names)}")
            out[key] = self.number(f"tolerances.{key}", x, nonnegative=True)
        try:
            Tolerances(**out)
        except InputError as exc:
            raise self.fail("tolerances", str(exc)) from None
        return tuple(sorted(out.items()))


# ------------------------------------------------------------------------------------------- loading


def _top_lines(node: yaml.Node) -> dict[str, int]:
    """1-based line of each top-level key and of each ``random.*``/``tolerances.*`` key."""
    lines: dict[str, int] = {}
    if not isinstance(node, yaml.MappingNode):
        return lines
    for key_node, value_node in node.value:
        key = str(key_node.value)
        if key in lines:
            raise SweepSpecError(f"line {key_node.start_mark.line + 1}: duplicate key '{key}' "
                                 f"(first at line {lines[key]})", item=key, line=key_node.start_mark.line + 1)
        lines[key] = key_node.start_mark.line + 1
        if isinstance(value_node, yaml.MappingNode):
            for sub_key, _ in value_node.value:
                lines[f"{key}.{sub_key.value}"] = sub_key.start_mark.line + 1
    return lines


def parse_sweep_spec(
    text: str, *, format: str = "yaml", base_dir: str | Path = ".", source: str = "<string>"
) -> SweepSpec:
    """Parse spec text (``"yaml"`` or ``"json"``) into a :class:`SweepSpec`.

    Raises:
        SweepSpecError: a syntax or validation error, naming the key and line.
    """
    try:  # the waypoint files' rules: size and depth caps, UTF-8, YAML 1.2, no duplicate keys
        if format == "json":
            return SweepSpec.from_dict(load_json(text, source), base_dir=base_dir, source=source)
        if format != "yaml":
            raise InputError(f"unknown format {format!r}; known: yaml, json", item="format")
        data, node = load_yaml(text, source)
    except FileFormatError as exc:
        if isinstance(exc, SweepSpecError):
            raise
        raise SweepSpecError(str(exc), line=exc.line, source=source) from None
    try:
        lines = _top_lines(node)
    except SweepSpecError as exc:
        raise SweepSpecError(f"{source}, {exc}", item=exc.item, line=exc.line, source=source) from None
    return SweepSpec.from_dict(data, base_dir=base_dir, source=source, lines=lines)


def load_sweep_spec(path: str | Path) -> SweepSpec:
    """Load a spec file (JSON for ``.json``, else YAML); paths in it are relative to its folder.

    Raises:
        InputError: a missing file; SweepSpecError: a spec that does not validate.
    """
    path = Path(path)
    text, fmt = read_document(path, what="sweep spec", error=SweepSpecError)
    return parse_sweep_spec(text, format=fmt, base_dir=path.resolve().parent, source=str(path))
