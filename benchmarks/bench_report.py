"""Time of the PNG plots of the demo run (6,001 ticks): before (commit 1a8039e) vs now, with the floor.

- before: the four plots of ``planner/validation/report.py`` at commit 1a8039e (read from git and run
  in this process): every point drawn, constrained layout, a new figure each;
- now: :func:`planner.validation.report.write_plots` (five plots, the joint-acceleration one added):
  decimated curves (at most 2,000 points), fixed layout, one reused figure;
- floor: the same five figures' axes, labels and titles with no curve, saved (the cost of axes, text
  and PNG encoding that any plot of these panels pays).

Each is the best of ``--repeat`` runs in CPU time of this process (``time.process_time``, less
sensitive to other jobs than wall time), PNG into memory at 100 dpi.
Run: ``python benchmarks/bench_report.py``.
"""

from __future__ import annotations

import argparse
import io
import subprocess
import time
import types
from pathlib import Path

import numpy as np

import planner
import robots
from planner.cli.demo import demo_waypoints_path
from planner.validation import report

REPO = Path(__file__).resolve().parents[1]
BEFORE = "1a8039e"


def _old_report() -> types.ModuleType:
    src = subprocess.run(["git", "-C", str(REPO), "show", f"{BEFORE}:planner/validation/report.py"],
                         check=True, capture_output=True, text=True).stdout  # fmt: skip
    mod = types.ModuleType("old_report")
    exec(compile(src, "old_report.py", "exec"), mod.__dict__)
    return mod


def _save(fig) -> None:
    fig.savefig(io.BytesIO(), format="png", dpi=100)


def _floor(result) -> None:
    """The five figures of ``write_plots`` with their axes, labels and titles but no curve."""
    empty = planner.TrackingResult(**{**{f: getattr(result, f) for f in result.__dataclass_fields__},
                                      "t": result.t[:2], **{n: getattr(result, n)[:2] for n in (
                                          "q", "v", "rotation", "position", "reference_rotation",
                                          "reference_position", "reference_angular_velocity",
                                          "angular_velocity", "orientation_error", "position_error",
                                          "angular_velocity_error", "manipulability", "solve_time",
                                          "fallback")}})  # fmt: skip
    fig = None
    for make in report._PLOTS.values():
        fig = make(empty, fig=fig)
        _save(fig)


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.process_time()
        fn()
        times.append(time.process_time() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    robot = robots.load("ur5")
    reference = planner.reference_for_robot(planner.load_waypoints(demo_waypoints_path()), robot)
    result = planner.track(robot, reference)
    old = _old_report()
    out = Path(__import__("tempfile").mkdtemp(prefix="bench-report-"))

    def before() -> None:
        for make in old._PLOTS.values():
            _save(make(result))

    timings = {
        "before (4 plots, 1a8039e)": best(before, args.repeat),
        "now (5 plots)": best(lambda: report.write_plots(result, out), args.repeat),
        "floor (5 empty figures)": best(lambda: _floor(result), args.repeat),
    }
    print(f"PNG plots of the demo run ({len(result)} ticks), best of {args.repeat}:")
    for name, t in timings.items():
        print(f"  {name:28s} {t:6.2f} s")
    b, n, f = timings.values()
    print(f"  before / now: {b / n:.2f}x; now / floor: {n / f:.2f}x; per plot: before {b / 4:.2f} s, "
          f"now {n / 5:.2f} s")
    drawn = len(report.decimate(np.asarray(result.q[:, 0])))
    print(f"  points drawn per curve: before {len(result)}, now {drawn}")


if __name__ == "__main__":
    main()
