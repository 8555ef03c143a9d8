"""``python -m planner plan WAYPOINTS.yaml --robot ur5 --out RETIMED.yaml``: retime a waypoint file.

Plans the file's trajectory (``frame: home_tool`` files composed with the tool pose at home; untimed
files get their times from their limits), retimes it time-optimally under the robot's joint limits and
the tool limits (the file's ``max_*`` keys, or the options), prints the duration before and after and
which limit binds where, and writes the file back with new waypoint times: the times at which the
retimed reference passes the waypoints, stretched uniformly by the factor that keeps the spline
through them within every limit (the optimal law is not a spline through its passing times; with
``--exact-times`` they are written unstretched) or, where that is shorter, the file's own times
scaled uniformly to the limits (a stretched spline can be slower than the input's: the written file is
never slower than its own timing scaled to the limits). ``--report DIR`` writes ``retiming.json`` and
``limit_usage.png``. Exit code 0, or 2 for bad input.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

_LIMITS = ("max_angular_velocity", "max_angular_acceleration", "max_linear_velocity",
           "max_linear_acceleration")  # fmt: skip


_WRITTEN = {"passing": "optimal passing times", "own": "own times scaled"}


def _scaled_own_times(reference: Any, usage_of: Any, uniform_scale: Any):
    """The reference's own waypoint times (from 0) scaled uniformly so its spline uses its most used
    limit once (scaled again if a scaled spline with given end rates, whose path changes with the
    scale, still exceeds one), and the total scale."""
    import numpy as np

    own = np.asarray(reference.times, dtype=float) - float(reference.times[0])
    scale = uniform_scale(usage_of(own))
    again = uniform_scale(usage_of(own * scale))
    if again > 1.0:
        scale *= again
    return own * scale, scale


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "plan",
        help="retime a waypoint file time-optimally on a robot and write the new times back",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("waypoints", type=Path, help="waypoint file (YAML or JSON)")
    p.add_argument("--robot", default=None, help="robot name; default: the file's 'robot', else ur5")
    p.add_argument("--out", type=Path, default=None,
                   help="the retimed waypoint file (default: <name>.retimed<suffix> beside the "
                        "input)")  # fmt: skip
    p.add_argument("--report", type=Path, default=None, help="folder for retiming.json and limit_usage.png")
    for name in _LIMITS:
        unit = "m/s" if "linear" in name else "rad/s"
        unit += "^2" if name.endswith("acceleration") else ""
        p.add_argument(f"--{name.replace('_', '-')}", type=float, default=None,
                       help=f"tool limit [{unit}] (default: the file's)")  # fmt: skip
    p.add_argument("--max-jerk", type=float, default=None, help="joint and tool angular jerk bound [rad/s^3]")
    p.add_argument("--grid-points", type=int, default=None,
                   help="path grid points (default: planner.retime's, 150)")  # fmt: skip
    p.add_argument("--exact-times", action="store_true",
                   help="write the optimal law's passing times, not stretched for the spline")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the retiming summary as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    import robots
    from planner.cli.flags import check_out_folder
    from planner.errors import InputError
    from planner.io.waypoints import load_waypoints
    from planner.retiming.report import format_retiming, retiming_summary, write_retiming_report
    from planner.retiming.retime import (
        DEFAULT_GRID_POINTS,
        limit_usage_of,
        retime,
        stretch_factor,
        uniform_scale,
    )
    from planner.validation.tracking import reference_for_robot

    out = args.out or args.waypoints.with_name(f"{args.waypoints.stem}.retimed{args.waypoints.suffix}")
    if out.exists() and out.is_dir():
        raise InputError(f"--out {out} is a folder; expected a waypoint file name", item="--out")
    if args.report is not None:
        check_out_folder(args.report, "--report")  # before the work, not a traceback after it
    waypoints = load_waypoints(args.waypoints)
    robot = robots.load(args.robot or waypoints.robot or "ur5")
    reference = reference_for_robot(waypoints, robot)
    limits = {n: getattr(args, n) if getattr(args, n) is not None else getattr(waypoints, n) for n in _LIMITS}
    grid = DEFAULT_GRID_POINTS if args.grid_points is None else args.grid_points
    retimed = retime(robot, reference, max_jerk=args.max_jerk, grid_points=grid, **limits)
    passing = retimed.time_at(np.asarray(reference.times)) - retimed.start_time
    factor, written = 1.0, "passing"
    if not args.exact_times:

        def usage_of(times):
            planned = reference_for_robot(dataclasses.replace(waypoints, times=times), robot)
            return limit_usage_of(robot, planned, max_jerk=args.max_jerk, grid_points=grid, **limits)

        factor = stretch_factor(usage_of(passing))
        own, scale = _scaled_own_times(reference, usage_of, uniform_scale)
        if own[-1] < passing[-1] * factor:  # the input's own timing, scaled, is the shorter spline
            passing, factor, written = own, scale, "own"
    times = passing if written == "own" else passing * factor
    dataclasses.replace(waypoints, times=times).save(out)
    files = write_retiming_report(retimed, args.report) if args.report is not None else {}
    if args.json:
        summary = {**retiming_summary(retimed), "stretch": factor, "written_times": _WRITTEN[written],
                   "file_duration": float(times[-1]), "out": str(out)}  # fmt: skip
        print(json.dumps(summary, indent=2))
        return 0
    print(f"planned: {len(waypoints)} waypoints from {args.waypoints}, {reference.duration:.4g} s, "
          f"robot {robot.name}")  # fmt: skip
    print(format_retiming(retimed))
    how = {"passing": "the optimal law's passing times" if args.exact_times else
           f"the optimal passing times stretched {factor:.4g}x so the spline through them holds every limit",
           "own": f"the file's own times scaled {factor:.4g}x to the limits (shorter than the optimal "
                  "passing times stretched for their spline)"}[written]  # fmt: skip
    print(f"written times: {how}: {times[-1]:.4g} s")
    print("wrote:")
    for path in (out, *files.values()):
        print(f"  {path}")
    return 0
