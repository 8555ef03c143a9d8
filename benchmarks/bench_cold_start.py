"""The first ``python -m planner demo`` on an empty numba cache: its stages and its wall time, against
the same demo compiling in its own process (the peer: numba's default, no background workers) and the
warm demo (the floor: the same work with every kernel cached, nothing to compile).

Every run is a fresh process; a cold run gets a new empty ``NUMBA_CACHE_DIR``. The whole-command rows
also time what the editable install does (``tools/build_backend.py``: ``python -m planner.cli.precompile
--all`` on an empty cache, the install's added time) and the first demo after it: what a user of the
README's first command waits for. A cold run is what a non-editable install, a numba upgrade or a new
``NUMBA_CACHE_DIR`` gets. The stage table follows
``planner.cli.demo.run`` step by step (the background workers start first, as in the demo; the main
process waits for a group only right before its first use) and prints each stage's wall and CPU
time, the workers' CPU time as its own row (read when they have exited). The whole-command rows time
``python -m planner demo`` itself (``--runs`` times each, the median and every run printed), with the
load average before each run: the machine is shared, and the wall time of a cold run depends on the
second core being free.

Run: ``python benchmarks/bench_cold_start.py`` (about a minute and a half; ``--runs 1`` for a quick
look, ``--no-peer`` to skip the in-process compile runs). ``bench_orientation.py --cold-start-only``
prints the same demo rows.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time

# the stages of planner.cli.demo.run (the default demo: self-collision and the table on), timed one by
# one; argv[2] == "peer": no background workers (every kernel compiles in this process, where used)
DEMO_STAGES = textwrap.dedent(
    """
    import resource, time, sys
    from pathlib import Path
    def now():
        return time.perf_counter(), time.process_time()
    T = [("start", now())]
    from planner.validation.plot_worker import PlotWorker
    plot_worker = PlotWorker()  # as the demo's prestart: a child imports matplotlib meanwhile
    T.append(("start the PNG worker", now()))
    from planner.cli import build_parser, precompile
    if sys.argv[2] == "peer":
        precompile.start = lambda *a, **k: precompile.Precompile()
    args = build_parser().parse_args(["demo", "--out", sys.argv[1]])
    background = precompile.start(precompile.DEMO_WORKERS)  # as the demo, before the heavy imports
    workers = list(background.processes)
    T.append(("start background compile", now()))
    import robots
    from planner.cli.demo import DEMO_TABLE, demo_waypoints_path
    from planner.io.waypoints import load_waypoints
    T.append(("imports (the robot's)", now()))
    waypoints = load_waypoints(demo_waypoints_path())
    robot = robots.load(waypoints.robot or "ur5")
    plot_worker.prepare(robot.nv, position_tracked=True)  # as the demo: the worker makes its figures
    T.append(("load waypoints + robot", now()))
    from planner.cli.validate import collision_options
    from planner.io.obstacles import load_obstacles
    from planner.validation.report import begin_run, format_summary, write_report
    from planner.validation.tracking import reference_for_robot, track
    T.append(("imports (planning, tracking)", now()))
    background.wait("spline")
    T.append(("wait for the spline group", now()))
    reference = reference_for_robot(waypoints, robot)
    T.append(("plan (spline build)", now()))
    table = load_obstacles(demo_waypoints_path().with_name(DEMO_TABLE))
    collision = collision_options(args, waypoints.obstacles or table)
    background.wait("ik", "collision")
    background.wait()
    T.append(("wait for the IK + collision", now()))
    out = Path(sys.argv[1])
    begin_run(out)
    result = track(robot, reference, q0=None, dt=0.001, solver="box", **collision,
                   loop_done=lambda run: plot_worker.submit(run, out))
    T.append(("track (IK loop + clearances)", now()))
    summary = result.summary()
    plot_worker.submit(result, out)  # the clearance plot: the worker's (the npz: this process's)
    from planner.viz import show_tracking
    scene = show_tracking(result, robot, reference=reference, fps=30.0, obstacles=collision["obstacles"])
    scene_path = scene.save_html(out / "scene.html")
    T.append(("summary + scene", now()))
    write_report(result, out, scene=scene, extra_files={"scene": scene_path}, plot_worker=plot_worker)
    format_summary(summary)
    T.append(("report (report.html, the npz; the worker's PNGs)", now()))
    for (_, (wa, ca)), (name, (wb, cb)) in zip(T, T[1:]):
        print(f"{name}={wb - wa}={cb - ca}")
    for p in workers:  # reaped only at exit by the demo; here now, to read their CPU time
        p.wait()
    plot_worker.close()
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(f"background workers + PNG worker (CPU)=0={c.ru_utime + c.ru_stime}")
    """
)

PEER = textwrap.dedent(
    """
    import runpy, sys
    from planner.cli import precompile
    precompile.start = lambda *a, **k: precompile.Precompile()
    sys.argv = ["planner", "demo", "--out", sys.argv[1]]
    runpy.run_module("planner", run_name="__main__")
    """
)


def fresh(argv: list[str], cache: str | None) -> tuple[subprocess.CompletedProcess, float, float]:
    """Run ``python *argv`` in a fresh process: (the process, wall [s], CPU of it and its children [s])."""
    env = dict(os.environ)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = cache
    c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, *argv], env=env, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return proc, wall, (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)


def demo_stages(cache: str | None, mode: str = "ours") -> list[tuple[str, float, float]]:
    """(stage, wall [s], CPU [s]) of the demo's stages in a fresh process."""
    with tempfile.TemporaryDirectory() as out:
        proc, _, _ = fresh(["-c", DEMO_STAGES, out, mode], cache)
    lines = proc.stdout.strip().splitlines()
    return [(a, float(b), float(c)) for a, b, c in (line.split("=") for line in lines)]


def demo_wall(cache: str | None, peer: bool = False) -> tuple[float, float, str]:
    """Wall and CPU time [s] of a whole ``python -m planner demo`` (workers included), and its notices."""
    with tempfile.TemporaryDirectory() as out:
        argv = ["-c", PEER, out] if peer else ["-m", "planner", "demo", "--out", out]
        proc, wall, cpu = fresh(argv, cache)
    note = "; ".join(line.split(", once")[0].removeprefix("planner: ") for line in proc.stderr.splitlines()
                     if "compiling" in line)  # fmt: skip
    return wall, cpu, note


def print_stages(no_cold: bool = False, peer: bool = True) -> None:
    """The stage table: cold with workers, cold compiling in-process (peer), warm (floor)."""
    with tempfile.TemporaryDirectory() as cache:
        runs = []
        if not no_cold:
            runs.append(("cold, workers (ours)", demo_stages(cache)))
            if peer:
                with tempfile.TemporaryDirectory() as cache2:
                    runs.append(("cold, in-process (peer)", demo_stages(cache2, "peer")))
        runs.append(("warm (floor)", demo_stages(cache if not no_cold else None)))
    print(f"| {'stage, wall / CPU [s]':46s} | " + " | ".join(f"{label:>24s}" for label, _ in runs) + " |")
    print(f"| {'-' * 46} | " + " | ".join("-" * 24 for _ in runs) + " |")
    for i, (name, _, _) in enumerate(runs[0][1]):
        cells = [f"{r[i][1]:11.2f} / {r[i][2]:10.2f}" for _, r in runs]
        print(f"| {name:46s} | " + " | ".join(cells) + " |")
    totals = [f"{sum(x[1] for x in r):11.2f} / {sum(x[2] for x in r):10.2f}" for _, r in runs]
    print(f"| {'total':46s} | " + " | ".join(totals) + " |")


def print_whole(runs: int = 3, no_cold: bool = False, peer: bool = True) -> None:
    """The whole command, ``runs`` times each way (cold with workers then warm on that cache, cold
    in-process): every run with the load average before it, the medians and the ratios."""
    rows: dict[str, list[float]] = {}

    def run(label: str, cache: str | None, is_peer: bool = False) -> None:
        load = os.getloadavg()[0]
        wall, cpu, note = demo_wall(cache, peer=is_peer)
        rows.setdefault(label, []).append(wall)
        print(f"whole `python -m planner demo`, {label}: {wall:.2f} s wall, {cpu:.2f} s CPU "
              f"(load {load:.1f} before){'; ' + note if note else ''}", flush=True)  # fmt: skip

    for _ in range(runs):
        with tempfile.TemporaryDirectory() as cache:
            if not no_cold:
                run("cold, workers (ours)", cache)
            run("warm (floor)", cache if not no_cold else None)
        if not no_cold:  # what `pip install -e .` does (tools/build_backend.py), then the first demo
            with tempfile.TemporaryDirectory() as cache:
                load = os.getloadavg()[0]
                _, wall, cpu = fresh(["-m", "planner.cli.precompile", "--all"], cache)
                rows.setdefault("install's compile", []).append(wall)
                print(f"the editable install's compile (`planner.cli.precompile --all`, empty cache): "
                      f"{wall:.2f} s wall, {cpu:.2f} s CPU (load {load:.1f} before)", flush=True)  # fmt: skip
                run("first after the install", cache)
        if peer and not no_cold:
            with tempfile.TemporaryDirectory() as cache:
                run("cold, in-process (peer)", cache, is_peer=True)
    med = {label: statistics.median(w) for label, w in rows.items()}
    warm = med["warm (floor)"]
    parts = [f"{label} {m:.2f} s" + ("" if label == "install's compile" else f" ({m / warm:.2f}x the floor)")
             for label, m in med.items()]  # fmt: skip
    line = "median wall: " + "; ".join(parts)
    if "cold, in-process (peer)" in med and "cold, workers (ours)" in med:
        line += f"; peer / ours {med['cold, in-process (peer)'] / med['cold, workers (ours)']:.2f}x"
    print(line)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="whole-command runs of each kind (median kept)")
    ap.add_argument("--no-peer", action="store_true", help="skip the in-process compile (peer) runs")
    ap.add_argument("--no-cold", action="store_true", help="warm runs only")
    args = ap.parse_args(argv)
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.1f} (the machine is shared: wall times depend on it)")  # fmt: skip
    print()
    print("python -m planner demo, stages in fresh processes:")
    print_stages(args.no_cold, not args.no_peer)
    print()
    print_whole(args.runs, args.no_cold, not args.no_peer)
    return 0


if __name__ == "__main__":
    sys.exit(main())
