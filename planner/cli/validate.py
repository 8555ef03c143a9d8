"""``python -m planner validate WAYPOINTS.yaml --robot ur5 --out DIR``: offline tracking validation.

Plans the trajectory of a waypoint file (YAML or JSON; ``frame: home_tool`` files are composed with
the tool pose at the robot's home posture), tracks it with the QP differential IK in closed loop,
prints the summary table and writes ``report.json``, ``timeseries.npz``, the PNG plots and
``report.html`` (summary, interactive plots and the robot replay under one time cursor) to ``--out``
(and ``scene.html``, the Meshcat replay alone, with ``--scene``; the exports with ``--export``).
Exit code 0 when the run is within the tolerances, 1 when it is not, 2 for bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from planner.cli.flags import (
    WORKER_MAX_TICKS,
    HelpFormatter,
    add_gain_flags,
    check_gains,
    check_number,
    check_out_folder,
    check_ticks,
    plain,
    plot_worker_unless,
    stdout_to_stderr,
)
from planner.cli.robot_export import (
    add_export_options,
    add_robot_options,
    check_export_args,
    export_from_args,
    robot_from_args,
)

__all__ = ["check_flags", "check_out_folder", "check_run_flags", "prestart", "register", "run"]

DEFAULT_OUT = "planner-validate"
PROGRESS_MIN_TICKS = 5000  # shorter runs finish too fast for a progress bar to help


def register(subparsers: Any) -> None:
    from planner.ik.settings import POSITION_MODES
    from planner.validation.result import Tolerances

    tol = Tolerances()
    p = subparsers.add_parser(
        "validate",
        help="track a waypoint file on a robot model and validate the tracking offline",
        description=plain(__doc__.split("\n\n", 1)[1]),
        formatter_class=HelpFormatter,
    )
    p.add_argument("waypoints", type=Path, help="waypoint file (YAML or JSON)")
    p.add_argument("--robot", default=None, help="robot name; default: the file's 'robot', else ur5")
    p.add_argument("--out", type=Path, default=Path(DEFAULT_OUT), help="output folder for the report")
    p.add_argument("--solver", default="box",
                   help="QP solver: box (the compiled exact box-QP solver) or a qpsolvers backend")
    rate = p.add_mutually_exclusive_group()
    rate.add_argument("--dt", type=float, default=None, help="control period [s] (default 0.001)")
    rate.add_argument("--rate", type=float, default=None, help="control rate [Hz] (sets dt = 1/rate)")
    p.add_argument("--latency", type=int, default=0, help="command latency [ticks]")
    p.add_argument("--noise", type=float, default=0.0, help="std of the measurement noise on q [rad]")
    p.add_argument("--seed", type=int, default=0, help="seed of the measurement noise (a whole number >= 0)")
    add_gain_flags(p)
    p.add_argument("--settle-time", type=float, default=tol.settle_time, metavar="S",
                   help="errors before t0 + S [s] are not checked (S shorter than the run)")  # fmt: skip
    p.add_argument("--position", choices=POSITION_MODES, default="auto",
                   help="tool position: follow the file's positions or hold the start (auto), hold, "
                        "follow, or free (orientation only)")  # fmt: skip
    p.add_argument("--q0", default=None,
                   help="start configuration [rad], comma-separated (write --q0=-0.1,... when it starts "
                        "with a minus); default: solved from the home posture to match the first "
                        "waypoint")  # fmt: skip
    p.add_argument("--tol-orientation-rms", type=float, default=tol.orientation_error_rms,
                   help="tolerance on the RMS attitude error [rad]")  # fmt: skip
    p.add_argument("--tol-orientation-max", type=float, default=tol.orientation_error_max,
                   help="tolerance on the maximum attitude error [rad]")  # fmt: skip
    p.add_argument("--tol-position-max", type=float, default=tol.position_error_max,
                   help="tolerance on the maximum position error [m]")  # fmt: skip
    p.add_argument("--min-manipulability", type=float, default=tol.min_manipulability,
                   help="lowest allowed manipulability (closer to a singularity fails)")  # fmt: skip
    p.add_argument("--no-plots", action="store_true",
                   help="write report.json and the time series only (no PNG plots, no report.html)")
    p.add_argument("--scene", action="store_true",
                   help="also write scene.html, the Meshcat replay of the run (self-contained)")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the summary as JSON instead of a table")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--retime", action="store_true",
                   help="retime the file time-optimally (joint limits and the file's tool limits) first; "
                        "also writes retiming.json and limit_usage.png")  # fmt: skip
    add_collision_options(p)
    # robot from a URDF, tool offset, exports (planner/cli/robot_export.py)
    add_robot_options(p)
    add_export_options(p)
    p.set_defaults(func=run)


def add_collision_options(p: Any, *, default_obstacles: str = "the waypoint file's, if any") -> None:
    """The scene and margin options shared by ``validate`` and ``demo`` (planner.collision)."""
    from planner.collision.settings import CollisionSettings

    cs = CollisionSettings()
    p.add_argument("--obstacles", type=Path, default=None,
                   help=f"obstacle file (YAML/JSON, see the README); default: {default_obstacles}")
    p.add_argument("--no-self-collision", action="store_true",
                   help="do not keep the robot's links apart (on by default here)")  # fmt: skip
    p.add_argument("--safety-distance", type=float, default=cs.safety_distance,
                   help="clearance the collision limit keeps and the verdict requires [m]")  # fmt: skip
    p.add_argument("--influence-distance", type=float, default=cs.influence_distance,
                   help="pairs closer than this get a collision row [m]")  # fmt: skip
    p.add_argument("--approach-speed", type=float, default=cs.approach_speed,
                   help="largest approach speed of a pair at the influence distance [m/s]")  # fmt: skip


def collision_options(args: argparse.Namespace, file_obstacles: Any = ()) -> dict[str, Any]:
    """``track`` keyword arguments from the options: obstacles (the file's unless ``--obstacles``),
    self-collision and the margins."""
    from planner.collision.settings import CollisionSettings
    from planner.io.obstacles import load_obstacles

    obstacles = load_obstacles(args.obstacles) if args.obstacles is not None else tuple(file_obstacles)
    settings = CollisionSettings(args.safety_distance, args.influence_distance, args.approach_speed)
    return {"obstacles": obstacles, "self_collision": not args.no_self_collision,
            "collision": settings if obstacles or not args.no_self_collision else None}  # fmt: skip


def check_flags(args: argparse.Namespace) -> tuple[float, Any]:
    """Every flag that can be checked without the waypoint file, before any work: returns ``dt`` [s] and
    the :class:`~planner.validation.result.Tolerances`."""
    from planner.errors import InputError
    from planner.validation.result import Tolerances

    check_out_folder(args.out)
    check_export_args(args)
    if args.rate is not None:
        dt = 1.0 / check_number(args.rate, "--rate", "Hz", positive=True)
    else:
        dt = check_number(0.001 if args.dt is None else args.dt, "--dt", "s", positive=True)
    if args.latency < 0:
        raise InputError(
            f"--latency must be a whole number of ticks >= 0, got {args.latency}", item="--latency"
        )
    check_number(args.noise, "--noise", "rad", minimum=0.0)
    if args.seed < 0:
        raise InputError(f"--seed must be a whole number >= 0, got {args.seed}", item="--seed")
    check_gains(args, dt, _rate_flag(args))
    for flag in ("--safety-distance", "--influence-distance", "--approach-speed"):
        check_number(getattr(args, flag[2:].replace("-", "_")), flag, "m/s" if "speed" in flag else "m",
                     positive=True)  # fmt: skip
    values: dict[str, Any] = {}
    for flag, field in TOLERANCE_FLAGS.items():
        unit = _TOLERANCE_UNITS.get(field, "rad")
        values[field] = check_number(getattr(args, flag[2:].replace("-", "_")), flag, unit, minimum=0.0)
    return dt, Tolerances(**values)


TOLERANCE_FLAGS = {
    "--tol-orientation-rms": "orientation_error_rms",
    "--tol-orientation-max": "orientation_error_max",
    "--tol-position-max": "position_error_max",
    "--min-manipulability": "min_manipulability",
    "--settle-time": "settle_time",
}


#: the manipulability sqrt(det(J J^T)) mixes metres and radians: no unit (it was printed as [rad])
_TOLERANCE_UNITS = {"settle_time": "s", "position_error_max": "m", "min_manipulability": "no unit"}


def _rate_flag(args: argparse.Namespace) -> str:
    return "--rate" if args.rate is not None else "--dt"


def check_run_flags(args: argparse.Namespace, reference: Any, dt: float, tolerances: Any) -> int:
    """The flags that need the reference's horizon, before the run: the tick count of ``--dt`` and
    ``--latency`` against it, ``--settle-time`` shorter than the run. Returns the tick count."""
    from planner.errors import InputError
    from planner.validation.tracking import reference_horizon

    t0, t1 = reference_horizon(reference)
    ticks = check_ticks(t0, t1, dt, args.latency, _rate_flag(args))
    if tolerances.settle_time > 0 and not tolerances.settle_time < t1 - t0:
        raise InputError(
            f"--settle-time {tolerances.settle_time:g} s is not shorter than the {t1 - t0:g} s run: no error "
            "would be checked",
            item="--settle-time",
        )
    return ticks


def _parse_q0(text: str | None) -> Any:
    from planner.errors import InputError

    if text is None:
        return None
    try:
        return [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        raise InputError(f"--q0 must be numbers separated by commas, got {text!r}", item="--q0") from None


def check_q0(robot: Any, text: str | None) -> Any:
    """``--q0`` parsed and checked against the robot (count, finite, joint limits), naming the flag."""
    from planner.errors import InputError

    q0 = _parse_q0(text)
    if q0 is None:
        return None
    try:
        return robot.check_configuration(q0, name="--q0")
    except InputError as exc:
        raise InputError(str(exc), item="--q0") from None


def _retime(robot: Any, reference: Any, waypoints: Any, q0: Any) -> Any:
    """``--retime``: the reference retimed under the robot's joint limits and the file's tool limits."""
    from planner.retiming import retime

    names = ("max_angular_velocity", "max_angular_acceleration", "max_linear_velocity",
             "max_linear_acceleration")  # fmt: skip
    return retime(robot, reference, q0=q0, **{n: getattr(waypoints, n) for n in names})


def prestart(argv: list[str]) -> Any:
    """Before the parser is built (see :mod:`planner.cli`): start the PNG worker (not for
    ``--no-plots`` or ``--help``), so that it imports matplotlib while this process plans and tracks,
    draws the plots while the page and ``timeseries.npz`` are written here; the same files as drawn
    here. It is stopped when the command ends, also on an error."""
    return plot_worker_unless(argv, {"--no-plots"})


def run(args: argparse.Namespace) -> int:
    from planner.errors import InputError
    from planner.io.waypoints import load_waypoints
    from planner.validation.report import format_summary
    from planner.validation.tracking import reference_for_robot

    worker = getattr(args, "prestarted", None)
    if worker is not None and args.no_plots:  # (an abbreviated --no-plots, which prestart cannot see)
        worker.close()
        worker = None
    dt, tolerances = check_flags(args)
    waypoints = load_waypoints(args.waypoints)
    if args.position == "follow" and waypoints.positions is None:
        raise InputError(f"--position follow needs waypoint positions; {args.waypoints} has none (use auto "
                         "or hold to hold the start position)", item="--position")  # fmt: skip
    robot = robot_from_args(args, args.robot or waypoints.robot or "ur5")
    if worker is not None:  # it makes its figures for this robot while we plan and track
        worker.prepare(robot.nv, position_tracked=args.position != "free")
    q0 = check_q0(robot, args.q0)
    reference = reference_for_robot(waypoints, robot)
    collision = collision_options(args, waypoints.obstacles)
    with stdout_to_stderr(args.json):  # solver chatter, even from C, stays off the JSON on stdout
        retimed = _retime(robot, reference, waypoints, q0) if args.retime else None
        if retimed is not None:
            reference = retimed
        ticks = check_run_flags(args, reference, dt, tolerances)
        gains = check_gains(args, dt, _rate_flag(args))
        if worker is not None and ticks > WORKER_MAX_TICKS:  # its arrays are not copied to a second process
            worker.close()
            worker = None
        result, files = _track_and_report(args, robot, reference, q0, dt, ticks, tolerances, gains,
                                          collision, retimed, worker)  # fmt: skip
    summary = result.summary(tolerances)
    if args.json:
        from planner.retiming.report import retiming_summary

        print(json.dumps(summary if retimed is None else {**summary, "retiming": retiming_summary(retimed)},
                         indent=2))  # fmt: skip
    else:
        print(f"{args.waypoints}: {len(waypoints)} waypoints, {result.duration:.3g} s, robot {robot.name}")
        if retimed is not None:
            from planner.retiming.report import format_retiming

            print(format_retiming(retimed))
        print(format_summary(summary))
        print("wrote:")
        for name in files:
            print(f"  {files[name]}")
    return 0 if summary["passed"] else 1


def _track_and_report(
    args, robot, reference, q0, dt, ticks, tolerances, gains, collision, retimed, worker=None
) -> tuple[Any, dict[str, Path]]:
    from planner.validation.report import begin_run, write_report
    from planner.validation.tracking import track

    bar = None
    if not args.quiet and sys.stderr.isatty() and ticks >= PROGRESS_MIN_TICKS:
        from tqdm import tqdm

        bar = tqdm(total=ticks, unit="tick", file=sys.stderr, desc="tracking", leave=False)

    def progress(done: int, total: int) -> None:
        if bar is not None:
            bar.total = total
            bar.update(done - bar.n)

    def loop_done(run: Any) -> None:
        begin_run(args.out)  # the old report goes before new files are written beside it
        if worker is not None:  # the worker draws the time-series plots from here on
            worker.submit(run, args.out, tolerances)

    try:
        result = track(robot, reference, q0=q0, dt=dt, solver=args.solver, position=args.position,
                       latency=args.latency, noise_std=args.noise, seed=args.seed, progress=progress,
                       loop_done=loop_done, **gains, **collision)  # fmt: skip
    finally:
        if bar is not None:
            bar.close()
    extra: dict[str, Path] = {}
    if worker is not None:  # the clearance plot, while the scene, the page and the time series are made here
        worker.submit(result, args.out, tolerances)
    scene = None
    if args.scene or not args.no_plots:  # the replay, for scene.html and for report.html's robot view
        from planner.viz import show_tracking

        scene = show_tracking(result, robot, reference=reference, obstacles=collision["obstacles"])
    if args.scene and scene is not None:
        extra["scene"] = scene.save_html(Path(args.out) / "scene.html")
    extra.update(export_from_args(args, result, tolerances))
    if retimed is not None:
        from planner.retiming.report import write_retiming_report

        extra.update(write_retiming_report(retimed, args.out, plots=not args.no_plots))
    files = write_report(result, args.out, tolerances, plots=not args.no_plots, page=not args.no_plots,
                         scene=scene, extra_files=extra, plot_worker=worker)  # fmt: skip
    return result, files
