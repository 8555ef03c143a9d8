"""One run of a sweep: :func:`run_one` turns a :class:`~planner.sweep.grid.RunConfig` into a table row.

A run loads and plans its trajectory (:func:`planner.load_waypoints` and
:func:`planner.reference_for_robot`, or a random path from :func:`~planner.sweep.grid.random_waypoints`),
tracks it with :func:`planner.track` and the run's options, and keeps :meth:`TrackingResult.summary`.
Every option of the grid is wired here and only here: ``retime: true`` retimes the reference
time-optimally under the robot's joint limits first (:func:`planner.retime`), and an ``obstacles``
scene file is tracked with its obstacles and the robot's self-collision pairs
(``planner.track(..., obstacles=..., self_collision=True)``).

A run never raises: an error (a bad waypoint file, a failed solve, the time limit) becomes the row's
``error`` and ``error_type``, with ``passed`` false. The time limit is checked every 1000 ticks (through
``track``'s progress callback), so a run stops within about a thousand ticks of its limit; the local
engine also kills a worker that overruns it by a margin (a run stuck inside one call).

Robots and planned references are cached per process (loaded once, shared read-only by the runs).
"""

from __future__ import annotations

import functools
import json
import os
import socket
import time
from pathlib import Path
from typing import Any

from planner.errors import PlannerError
from planner.sweep.grid import RunConfig, random_waypoints

__all__ = ["SUMMARY_FIELDS", "TIMING_FIELDS", "RunTimeLimit", "run_one"]

#: summary fields copied into a row's own columns (the others go to ``summary_extra`` as JSON)
SUMMARY_FIELDS = (
    "ticks", "duration", "orientation_error_rms", "orientation_error_max", "position_error_max",
    "angular_velocity_error_max", "initial_orientation_error", "initial_position_error",
    "joint_position_limits_ok", "joint_velocity_limits_ok", "joint_acceleration_limits_ok",
    "velocity_limit_usage", "acceleration_limit_usage", "position_limit_margin_min", "min_manipulability",
    "solve_time_median", "solve_time_p99", "fallbacks", "position_mode", "tool_frame",
    "final_joint_speed_max", "stops_within_position_limits", "min_clearance", "collision_free",
)  # fmt: skip
#: columns that measure time: they differ between two runs of the same inputs
TIMING_FIELDS = ("solve_time_median", "solve_time_p99", "wall_time", "cpu_time", "worker")
_SAME_AS_INPUT = ("robot", "solver", "dt", "passed", "reasons", "tolerances")


class RunTimeLimit(PlannerError, TimeoutError):
    """A run that exceeded its time limit [s] (``limit``)."""

    def __init__(self, message: str, *, limit: float) -> None:
        super().__init__(message)
        self.limit = limit


@functools.lru_cache(maxsize=8)
def _robot(name: str) -> Any:
    import robots

    return robots.load(name)


@functools.lru_cache(maxsize=32)
def _reference(trajectory_hash: str, robot_name: str, path: str | None, random: tuple | None) -> Any:
    import planner

    waypoints = planner.load_waypoints(path) if path is not None else random_waypoints(random)  # type: ignore[arg-type]
    return planner.reference_for_robot(waypoints, _robot(robot_name))


@functools.lru_cache(maxsize=16)
def _obstacles(path: str) -> Any:
    """The obstacles of a scene file (cached per process; the row's hash covers the file's bytes)."""
    from planner.io.obstacles import load_obstacles

    return load_obstacles(path)


def _track(config: RunConfig) -> Any:
    import planner
    from planner.validation.result import Tolerances

    robot = _robot(config.robot)
    reference = _reference(config.trajectory_hash, config.robot, config.trajectory_path, config.random)
    if config.retime:  # time-optimal under the robot's joint limits (planner.retiming)
        reference = planner.retime(robot, reference)
    extra: dict[str, Any] = {}
    if config.obstacles is not None:  # the scene file's obstacles, and the robot's own links
        extra["obstacles"] = _obstacles(config.obstacles)
        extra["self_collision"] = True
    deadline = time.monotonic() + config.time_limit

    def progress(done: int, total: int) -> None:
        if time.monotonic() > deadline:
            raise RunTimeLimit(f"run exceeded its time limit of {config.time_limit:g} s after {done} of "
                               f"{total} ticks", limit=config.time_limit)  # fmt: skip

    result = planner.track(robot, reference, dt=config.dt, solver=config.solver, position=config.position,
                           latency=config.latency, noise_std=config.noise, seed=config.seed,
                           progress=progress, **extra)  # fmt: skip
    tolerances = Tolerances(**dict(config.tolerances))  # type: ignore[arg-type]
    return result, tolerances, reference, robot


def inputs_of(config: RunConfig) -> dict[str, Any]:
    """The row's input columns."""
    return {
        "hash": config.hash, "index": config.index, "trajectory": config.trajectory,
        "trajectory_hash": config.trajectory_hash, "robot": config.robot, "dt": config.dt,
        "solver": config.solver, "latency": config.latency, "noise": config.noise, "seed": config.seed,
        "position": config.position, "retime": config.retime,
        "obstacles": None if config.obstacles is None else Path(config.obstacles).name,
        "tolerances": json.dumps(dict(config.tolerances), sort_keys=True), "time_limit": config.time_limit,
    }  # fmt: skip


def run_one(config: RunConfig, *, report_dir: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """Run one sweep point and return its row (never raises for a failed run).

    Args:
        config: the run (from :func:`planner.sweep.grid.expand`).
        report_dir: also write the full report there (``planner.write_report``: report.json, the time
            series, the plots) and ``scene.html`` (the Meshcat replay).

    Returns:
        a dict: the inputs (:func:`inputs_of`), ``passed``, ``reasons`` (list of text), ``error`` and
        ``error_type`` (None when the run ran), the summary fields (:data:`SUMMARY_FIELDS`; None after
        an error), ``summary_extra`` (JSON of any other summary field), ``wall_time`` and
        ``cpu_time`` (the worker process's CPU time) [s] of the run, and ``worker`` (host:pid).
    """
    tic, cpu = time.perf_counter(), time.process_time()
    row = inputs_of(config)
    row.update(dict.fromkeys(SUMMARY_FIELDS))
    row.update(passed=False, reasons=[], error=None, error_type=None, summary_extra="{}")
    try:
        result, tolerances, reference, robot = _track(config)
        summary = result.summary(tolerances)
        if report_dir is not None:
            _write_full_report(result, tolerances, reference, robot, report_dir)
    except Exception as exc:  # a run's failure is its row, never the end of the sweep
        row.update(error=str(exc) or repr(exc), error_type=type(exc).__name__,
                   reasons=[f"{type(exc).__name__}: {exc}"])  # fmt: skip
    else:
        for key in SUMMARY_FIELDS:
            row[key] = summary.get(key)
        extra = {k: v for k, v in summary.items() if k not in SUMMARY_FIELDS and k not in _SAME_AS_INPUT}
        row.update(passed=bool(summary["passed"]), reasons=[str(r) for r in summary["reasons"]],
                   summary_extra=json.dumps(extra, sort_keys=True, default=str))  # fmt: skip
    row["wall_time"] = time.perf_counter() - tic
    row["cpu_time"] = time.process_time() - cpu
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def _write_full_report(result: Any, tolerances: Any, reference: Any, robot: Any, out: Any) -> None:
    from planner.validation.report import write_report
    from planner.viz import show_tracking

    write_report(result, out, tolerances)
    show_tracking(result, robot, reference=reference).save_html(Path(out) / "scene.html")
