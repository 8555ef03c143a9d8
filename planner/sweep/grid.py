"""The runs of a sweep: the product of its grid, each run's content hash, and the random attitude paths.

:func:`expand` yields one :class:`RunConfig` per run, lazily (a sweep of millions of runs never holds
its grid in memory), in a fixed order: trajectories (files, then random paths) outermost, then the grid
keys in :data:`planner.sweep.spec.GRID_KEYS` order.

A run's :attr:`RunConfig.hash` is the SHA-256 of its inputs: the trajectory's name and content (the
file's bytes, or the random path's parameters), every grid option, the obstacle file's content and the
tolerances. Re-running a sweep skips the runs whose hash is already in the table, so an edited waypoint
file runs again while an untouched one does not. The per-run time limit is not part of the hash.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from planner.sweep.spec import RandomPaths, SweepSpec

__all__ = ["HASH_VERSION", "RunConfig", "expand", "random_waypoints"]

#: bump when the meaning of a run's inputs changes, so old rows are not taken for new ones
HASH_VERSION = 1


@dataclass(frozen=True)
class RunConfig:
    """Everything one run needs (plain data: it travels to worker processes and Dask workers).

    Attributes:
        index: the run's place in the grid (from 0); not part of the hash.
        trajectory: the trajectory's name (file name relative to the spec, or ``random/<seed>/<i>``).
        trajectory_path: the waypoint file's resolved path, or None for a random path.
        random: ``(seed, i, max_angle_deg, duration, waypoints)`` of a random path, or None.
        trajectory_hash: SHA-256 of the file's bytes or of the random parameters.
        robot, dt [s], solver, latency [ticks], noise [rad], seed, position, retime, obstacles: options.
        obstacles_hash: SHA-256 of the obstacle file's bytes, or None.
        tolerances: the Tolerances fields changed by the spec, sorted pairs.
        time_limit: per-run limit [s].
        hash: SHA-256 of all the inputs above except ``index`` and ``time_limit``.
    """

    index: int
    trajectory: str
    trajectory_path: str | None
    random: tuple[int, int, float, float, int] | None
    trajectory_hash: str
    robot: str
    dt: float
    solver: str
    latency: int
    noise: float
    seed: int
    position: str
    retime: bool
    obstacles: str | None
    obstacles_hash: str | None
    tolerances: tuple[tuple[str, float], ...]
    time_limit: float
    hash: str = ""

    def __post_init__(self) -> None:
        if not self.hash:
            object.__setattr__(self, "hash", _hash_of(self))


def _hash_of(config: RunConfig) -> str:
    data = asdict(config)
    for key in ("index", "time_limit", "hash", "trajectory_path", "obstacles"):
        del data[key]  # paths differ between machines; the content hashes stand for them
    data["version"] = HASH_VERSION
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def _file_hash(path: str) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:  # the run reports the file's error; the hash still names the situation
        return hashlib.sha256(f"unreadable {path}: {exc.strerror}".encode()).hexdigest()


def _trajectories(spec: SweepSpec) -> Iterator[tuple[str, str | None, tuple | None, str]]:
    for name, path in spec.trajectories:
        yield name, path, None, _file_hash(path)
    r = spec.random
    if r is not None:
        for i in range(r.count):
            params = (r.seed, i, r.max_angle_deg, r.duration, r.waypoints)
            digest = hashlib.sha256(json.dumps(["random", *params]).encode()).hexdigest()
            yield f"random/{r.seed}/{i}", None, params, digest


def expand(spec: SweepSpec) -> Iterator[RunConfig]:
    """Every run of ``spec``, lazily, in the grid order (see the module docstring)."""
    obstacle_hashes = {p: _file_hash(p) for p in spec.obstacles if p is not None}
    index = 0
    for name, path, random, digest in _trajectories(spec):
        for robot, dt, solver, latency, noise, seed, position, retime, obstacles in itertools.product(
            spec.robots, spec.dt, spec.solver, spec.latency, spec.noise, spec.seeds, spec.position,
            spec.retime, spec.obstacles,
        ):  # fmt: skip
            yield RunConfig(
                index=index, trajectory=name, trajectory_path=path, random=random, trajectory_hash=digest,
                robot=robot, dt=dt, solver=solver, latency=latency, noise=noise, seed=seed,
                position=position, retime=retime, obstacles=obstacles,
                obstacles_hash=None if obstacles is None else obstacle_hashes[obstacles],
                tolerances=spec.tolerances, time_limit=spec.time_limit,
            )  # fmt: skip
            index += 1


def random_waypoints(params: RandomPaths | tuple[int, int, float, float, int]):
    """The waypoints of random path ``i``: ``frame: home_tool``, the first at home, rest to rest.

    ``params`` is ``(seed, i, max_angle_deg, duration, waypoints)`` (or a :class:`RandomPaths` for path
    0). Each later attitude is ``exp(theta u)`` about a uniform random axis ``u`` with ``theta``
    uniform in ``[0, max_angle_deg]`` [deg] (an angle from home, not from the previous waypoint); the
    times are ``duration * k / (waypoints - 1)`` [s]. Drawn from ``default_rng([seed, i])``.

    Returns:
        a :class:`~planner.io.waypoints.WaypointSet`.
    """
    from planner.io.waypoints import WaypointSet

    if isinstance(params, RandomPaths):
        params = (params.seed, 0, params.max_angle_deg, params.duration, params.waypoints)
    seed, i, max_angle_deg, duration, n = params
    rng = np.random.default_rng([int(seed), int(i)])
    axes = rng.normal(size=(n - 1, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.deg2rad(rng.uniform(0.0, max_angle_deg, size=n - 1))
    rotvecs = np.vstack([np.zeros((1, 3)), axes * angles[:, None]])
    return WaypointSet(
        rotations=Rotation.from_rotvec(rotvecs).as_matrix(),
        times=np.linspace(0.0, float(duration), n),
        frame="home_tool",
        description=f"random attitude path {i} of seed {seed}",
        source=f"random/{seed}/{i}",
    )
