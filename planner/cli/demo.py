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
import contextlib
import signal
import threading
import time
from collections.abc import Iterator
from importlib import resources
from pathlib import Path
from typing import Any

from planner.cli.flags import (
    WORKER_MAX_TICKS,
    HelpFormatter,
    add_gain_flags,
    check_gains,
    check_number,
    check_out_folder,
    check_replay,
    check_ticks,
    plain,
    plot_worker_unless,
)

DEMO_WAYPOINTS = "ur5_demo.yaml"
DEMO_TABLE = "ur5_table.yaml"  # the demo's environment (planner/data)
DEFAULT_OUT = "planner-out"


def demo_waypoints_path() -> Path:
    """Path of the built-in demo waypoint file (package data)."""
    return Path(str(resources.files("planner") / "data" / DEMO_WAYPOINTS))


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "demo",
        help="plan, track, validate and show the built-in UR5 attitude spline",
        description=plain(__doc__.split("\n\n", 1)[1]),
        formatter_class=HelpFormatter,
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
    p.add_argument("--solver", default="box",
                   help="QP solver: box (the compiled exact box-QP solver) or a qpsolvers backend")
    add_gain_flags(p)
    p.add_argument("--fps", type=float, default=30.0, help="frame rate of the Meshcat replay [1/s]")
    p.add_argument(
        "--serve", action="store_true", help="keep a live Meshcat scene up (127.0.0.1) until Ctrl-C"
    )
    p.add_argument("--open", action="store_true", help="with --serve: open the scene in a web browser")
    from planner.cli.validate import add_collision_options

    add_collision_options(p, default_obstacles="the waypoint file's, else a table under the robot "
                                               f"({DEMO_TABLE})")  # fmt: skip
    p.set_defaults(func=run)


def check_flags(args: argparse.Namespace) -> float:
    """Every flag that can be checked without the waypoint file, before any work; returns ``dt`` [s]."""
    from planner.errors import InputError

    if args.open and not args.serve:
        raise InputError("--open needs --serve (the headless run writes scene.html instead)", item="--open")
    check_number(args.fps, "--fps", "1/s", positive=True)
    dt = check_number(args.dt, "--dt", "s", positive=True)
    check_gains(args, dt, "--dt")
    check_out_folder(args.out)
    return dt


def prestart(argv: list[str]) -> contextlib.AbstractContextManager[Any]:
    """Before the parser is built (see :mod:`planner.cli`): start the PNG worker of a headless run (not
    for ``--serve`` or ``--help``), so that it imports matplotlib while this process imports the rest;
    it is stopped when the command ends, also on an error."""
    return plot_worker_unless(argv, {"--serve"})


def run(args: argparse.Namespace) -> int:
    dt = check_flags(args)
    if args.serve:
        return _run(args, dt, None)
    worker = getattr(args, "prestarted", None)
    if worker is not None:
        return _run(args, dt, worker)
    from planner.validation.plot_worker import PlotWorker

    # the PNGs are drawn in a child process (matplotlib imported there while we plan and track, the
    # figures drawn while we write the page and the scene); it is stopped if anything fails first
    with PlotWorker() as plot_worker:
        return _run(args, dt, plot_worker)


def _run(args: argparse.Namespace, dt: float, plot_worker: Any) -> int:
    from planner.cli import precompile

    # a cold cache: the kernel groups compile in background processes from here on (one per core);
    # each is waited for right before its first use, and an error on the way stops them
    with precompile.start(precompile.DEMO_WORKERS) as background:
        import robots
        from planner.io.waypoints import load_waypoints

        path = args.waypoints if args.waypoints is not None else demo_waypoints_path()
        waypoints = load_waypoints(path)
        robot = robots.load(args.robot or waypoints.robot or "ur5")
        if plot_worker is not None:  # the worker makes its figures for this robot while we go on
            plot_worker.prepare(robot.nv, position_tracked=True)  # position="auto": held or followed

        from planner.validation.report import begin_run, write_report
        from planner.validation.tracking import reference_for_robot, reference_horizon, track

        # plan: waypoints relative to the home tool pose are composed with it
        background.wait("spline")
        reference = reference_for_robot(waypoints, robot)
        t0, t1 = reference_horizon(reference)
        if check_ticks(t0, t1, dt, 0) > WORKER_MAX_TICKS and plot_worker is not None:
            plot_worker.close()  # a very long run: its arrays are not copied to a second process
            plot_worker = None
        check_replay(t1 - t0, args.fps)
        print(
            f"planned: {len(waypoints)} waypoints from {path.name}, {reference.duration:.3g} s, "
            f"method '{waypoints.method}', robot '{robot.name}'"
        )
        from planner.cli.validate import collision_options
        from planner.io.obstacles import load_obstacles

        table = load_obstacles(demo_waypoints_path().with_name(DEMO_TABLE)) if robot.name == "ur5" else ()
        collision = collision_options(args, waypoints.obstacles or table)
        background.wait("ik", *(("collision",) if collision["collision"] is not None else ()))

    begin_run(args.out)

    def loop_done(run: Any) -> None:  # the time-series PNGs are drawn while the clearances, the scene
        if plot_worker is not None:  # and the page are computed here
            plot_worker.submit(run, args.out)

    # track and validate
    start = time.perf_counter()
    # q0=None: start from the configuration near home that matches the first waypoint
    result = track(robot, reference, q0=None, dt=dt, solver=args.solver, **check_gains(args, dt, "--dt"),
                   **collision, loop_done=loop_done)  # fmt: skip
    elapsed = time.perf_counter() - start
    print(f"tracked: {len(result.t)} ticks of {dt * 1e3:g} ms in {elapsed:.2f} s")
    summary = result.summary()
    if plot_worker is not None:  # the clearance plot and the time series: drawn and saved there while
        plot_worker.submit(result, args.out)  # the scene, the page and the time series are made here

    # show (the scene is part of the report folder's manifest)
    if args.serve:
        return _serve(args, result, robot, reference, summary, collision["obstacles"])
    from planner.viz import show_tracking  # Meshcat's imports (0.13 s) here, while the worker draws

    scene = show_tracking(result, robot, reference=reference, fps=args.fps, obstacles=collision["obstacles"])
    scene_path = scene.save_html(Path(args.out) / "scene.html")
    files = write_report(result, args.out, scene=scene, extra_files={"scene": scene_path},
                         plot_worker=plot_worker)  # fmt: skip
    _print_result(summary, files)
    return 0 if summary["passed"] else 1


def _print_result(summary: dict[str, Any], files: dict[str, Path]) -> None:
    from planner.validation.report import format_summary

    print(format_summary(summary))
    print("wrote:")
    for name in sorted(files):
        print(f"  {files[name]}")


def _serve(args: argparse.Namespace, result: Any, robot: Any, reference: Any, summary: dict[str, Any],
           obstacles: Any = None) -> int:  # fmt: skip
    """Write the report, then keep a live scene up until Ctrl-C.

    From the server's start to its stop, SIGINT only sets a flag (:func:`serve_until_interrupted`), so
    a Ctrl-C at any moment, even during the "serving" print or the shutdown, ends the wait, stops the
    server and exits 0.
    """
    from planner.validation.report import write_report
    from planner.viz import show_tracking

    stop = threading.Event()
    with _sigint_sets(stop):
        scene = show_tracking(result, robot, reference=reference, fps=args.fps, serve=True,
                              obstacles=obstacles)  # fmt: skip
        with scene:
            scene_path = scene.save_html(Path(args.out) / "scene.html")
            files = write_report(result, args.out, scene=scene, extra_files={"scene": scene_path})
            _print_result(summary, files)
            serve_until_interrupted(scene, stop, open_browser=args.open)
    return 0 if summary["passed"] else 1


@contextlib.contextmanager
def _sigint_sets(stop: threading.Event) -> Iterator[None]:
    """While the block runs, SIGINT sets ``stop`` instead of raising KeyboardInterrupt."""
    previous = signal.signal(signal.SIGINT, lambda signum, frame: stop.set())
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def serve_until_interrupted(
    scene: Any, stop: threading.Event, *, open_browser: bool = False, announce: Any = None
) -> None:
    """Announce the live scene's URL and wait until ``stop`` is set (by SIGINT, see ``_sigint_sets``).

    ``announce`` prints the "serving" line (a test passes one that raises SIGINT right after it)."""
    if open_browser:
        scene.open()
    (announce or print)(f"serving the live scene at {scene.url}; press Ctrl-C to stop", flush=True)
    while not stop.wait(0.2):
        pass
    print()
