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
import math
import sys
from pathlib import Path
from typing import Any

from planner.cli.robot_export import (
    add_export_options,
    add_robot_options,
    check_export_args,
    export_from_args,
    robot_from_args,
)

DEFAULT_OUT = "planner-validate"
PROGRESS_MIN_TICKS = 5000  # shorter runs finish too fast for a progress bar to help


def register(subparsers: Any) -> None:
    from planner.ik import POSITION_MODES
    from planner.validation.result import Tolerances

    tol = Tolerances()
    p = subparsers.add_parser(
        "validate",
        help="track a waypoint file on a robot model and validate the tracking offline",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("waypoints", type=Path, help="waypoint file (YAML or JSON)")
    p.add_argument("--robot", default=None, help="robot name; default: the file's 'robot', else ur5")
    p.add_argument("--out", type=Path, default=Path(DEFAULT_OUT), help="output folder for the report")
    p.add_argument("--solver", default="osqp", help="QP solver (any installed qpsolvers backend)")
    rate = p.add_mutually_exclusive_group()
    rate.add_argument("--dt", type=float, default=None, help="control period [s] (default 0.001)")
    rate.add_argument("--rate", type=float, default=None, help="control rate [Hz] (sets dt = 1/rate)")
    p.add_argument("--latency", type=int, default=0, help="command latency [ticks]")
    p.add_argument("--noise", type=float, default=0.0, help="std of the measurement noise on q [rad]")
    p.add_argument("--seed", type=int, default=0, help="seed of the measurement noise")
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
    # robot from a URDF, tool offset, exports (planner/cli/robot_export.py)
    add_robot_options(p)
    add_export_options(p)
    p.set_defaults(func=run)


def check_out_folder(out: Path) -> None:
    """Refuse an ``--out`` that exists and is not a folder, before any work is done."""
    from planner.errors import InputError

    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder", item="--out")


def _parse_q0(text: str | None) -> Any:
    from planner.errors import InputError

    if text is None:
        return None
    try:
        return [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        raise InputError(f"--q0 must be numbers separated by commas, got {text!r}", item="--q0") from None


def run(args: argparse.Namespace) -> int:
    from planner.errors import InputError
    from planner.io.waypoints import load_waypoints
    from planner.validation.report import format_summary, write_report
    from planner.validation.result import Tolerances
    from planner.validation.tracking import reference_for_robot, reference_horizon, track

    check_out_folder(args.out)
    check_export_args(args)
    if args.rate is not None:
        if not (args.rate > 0 and math.isfinite(args.rate)):
            raise InputError(f"--rate must be finite and positive [Hz], got {args.rate}", item="--rate")
        dt = 1.0 / args.rate
    else:
        dt = 0.001 if args.dt is None else args.dt
    tolerances = Tolerances(
        orientation_error_rms=args.tol_orientation_rms,
        orientation_error_max=args.tol_orientation_max,
        position_error_max=args.tol_position_max,
        min_manipulability=args.min_manipulability,
    )
    waypoints = load_waypoints(args.waypoints)
    robot = robot_from_args(args, args.robot or waypoints.robot or "ur5")
    reference = reference_for_robot(waypoints, robot)

    t0, t1 = reference_horizon(reference)
    ticks = int((t1 - t0) / dt) + 1 if dt > 0 else 0
    bar = None
    if not args.quiet and sys.stderr.isatty() and ticks >= PROGRESS_MIN_TICKS:
        from tqdm import tqdm

        bar = tqdm(total=ticks, unit="tick", file=sys.stderr, desc="tracking", leave=False)

    def progress(done: int, total: int) -> None:
        if bar is not None:
            bar.total = total
            bar.update(done - bar.n)

    try:
        result = track(robot, reference, q0=_parse_q0(args.q0), dt=dt, solver=args.solver,
                       position=args.position, latency=args.latency, noise_std=args.noise,
                       seed=args.seed, progress=progress)  # fmt: skip
    finally:
        if bar is not None:
            bar.close()
    scene = None
    if args.scene or not args.no_plots:  # the replay, for scene.html and for report.html's robot view
        from planner.viz import show_tracking

        scene = show_tracking(result, robot, reference=reference)
    files = write_report(result, args.out, tolerances, plots=not args.no_plots, page=not args.no_plots,
                         scene=scene)  # fmt: skip
    if args.scene and scene is not None:
        files = {**files, "scene": scene.save_html(Path(args.out) / "scene.html")}
    files = {**files, **export_from_args(args, result, tolerances)}
    summary = result.summary(tolerances)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{args.waypoints}: {len(waypoints)} waypoints, {result.duration:.3g} s, robot {robot.name}")
        print(format_summary(summary))
        print("wrote:")
        for name in files:
            print(f"  {files[name]}")
    return 0 if summary["passed"] else 1
