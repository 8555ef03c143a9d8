"""``python -m planner demo``: plan, track, validate and show the built-in UR5 attitude spline.

Plans an orientation spline through the waypoint file (the built-in ``planner/data/ur5_demo.yaml`` by
default: five UR5 tool attitudes relative to the tool at home), tracks it with the QP differential IK
from the home posture (solved to match the first waypoint), validates the run, prints the summary
table and writes ``report.json``, the time series, the plots, ``report.html`` (the report page:
summary, interactive plots, robot replay, one time cursor) and ``scene.html`` (the Meshcat replay,
self-contained) to ``--out``. Headless by default; ``--serve`` keeps a live Meshcat scene up on
127.0.0.1 until Ctrl-C. Exit code 0 when the validation passes, 1 when it fails (2 for bad input, from
the dispatcher).
"""

from __future__ import annotations

import argparse
import math
import time
from importlib import resources
from pathlib import Path
from typing import Any

DEMO_WAYPOINTS = "ur5_demo.yaml"
DEFAULT_OUT = "planner-out"


def demo_waypoints_path() -> Path:
    """Path of the built-in demo waypoint file (package data)."""
    return Path(str(resources.files("planner") / "data" / DEMO_WAYPOINTS))


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "demo",
        help="plan, track, validate and show the built-in UR5 attitude spline",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", type=Path, default=Path(DEFAULT_OUT), help="output folder")
    p.add_argument(
        "--waypoints",
        type=Path,
        default=None,
        help="waypoint file (YAML/JSON); default: the built-in UR5 demo",
    )
    p.add_argument(
        "--robot", default=None, help="robot name (robots.available()); default: the file's, else ur5"
    )
    p.add_argument("--dt", type=float, default=0.001, help="control period [s]")
    p.add_argument("--solver", default="osqp", help="QP solver (any installed qpsolvers backend)")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate of the Meshcat replay [1/s]")
    p.add_argument(
        "--serve", action="store_true", help="keep a live Meshcat scene up (127.0.0.1) until Ctrl-C"
    )
    p.add_argument("--open", action="store_true", help="with --serve: open the scene in a web browser")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import robots
    from planner.cli.validate import check_out_folder
    from planner.errors import InputError
    from planner.io.waypoints import load_waypoints
    from planner.validation.report import format_summary, write_report
    from planner.validation.tracking import reference_for_robot, track
    from planner.viz import show_tracking

    if args.open and not args.serve:
        raise InputError("--open needs --serve (the headless run writes scene.html instead)", item="--open")
    if not (args.fps > 0 and math.isfinite(args.fps)):
        raise InputError(f"--fps must be finite and positive [1/s], got {args.fps}", item="--fps")
    check_out_folder(args.out)
    path = args.waypoints if args.waypoints is not None else demo_waypoints_path()
    waypoints = load_waypoints(path)
    robot = robots.load(args.robot or waypoints.robot or "ur5")

    # plan: waypoints relative to the home tool pose are composed with it
    reference = reference_for_robot(waypoints, robot)
    print(
        f"planned: {len(waypoints)} waypoints from {path.name}, {reference.duration:.3g} s, "
        f"method '{waypoints.method}', robot '{robot.name}'"
    )

    # track and validate
    start = time.perf_counter()
    # q0=None: start from the configuration near home that matches the first waypoint
    result = track(robot, reference, q0=None, dt=args.dt, solver=args.solver)
    elapsed = time.perf_counter() - start
    print(f"tracked: {len(result.t)} ticks of {args.dt * 1e3:g} ms in {elapsed:.2f} s")
    scene = show_tracking(result, robot, reference=reference, fps=args.fps, serve=args.serve)
    files = write_report(result, args.out, scene=scene)  # report.html shows the scene beside the plots
    summary = result.summary()
    print(format_summary(summary))

    # show
    files = {**files, "scene": scene.save_html(Path(args.out) / "scene.html")}
    print("wrote:")
    for name in sorted(files):
        print(f"  {files[name]}")
    if args.serve:
        with scene:
            if args.open:
                scene.open()
            print(f"serving the live scene at {scene.url}; press Ctrl-C to stop", flush=True)
            try:
                while True:
                    time.sleep(1.0)
            except KeyboardInterrupt:
                print()
    return 0 if summary["passed"] else 1
