"""Validate a waypoint file offline (python -m planner validate) and read the report it writes."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from planner.cli import main as planner_cli

# A waypoint file as a user writes it: attitudes relative to the tool at home, times allocated from
# angular limits, and a tool position that moves 10 cm up and back.
WAYPOINTS = """\
# orientation-planner waypoints
version: 1
robot: ur5
frame: home_tool
max_angular_velocity: 0.8       # [rad/s]
max_angular_acceleration: 2.0   # [rad/s^2]
max_linear_velocity: 0.2        # [m/s]
max_linear_acceleration: 0.5    # [m/s^2]
waypoints:
  - {rpy_deg: [0, 0, 0],    position: [0, 0, 0]}
  - {rpy_deg: [20, -15, 0], position: [0, 0, -0.1]}
  - {rpy_deg: [0, 25, 30],  position: [0, 0, -0.1]}
  - {rpy_deg: [0, 0, 0],    position: [0, 0, 0]}
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("examples-out"), help="folder for the report")
    parser.add_argument("--waypoints", type=Path, default=None, help="your own waypoint file")
    parser.add_argument("--no-viz", action="store_true", help="no plots, only report.json and the series")
    args = parser.parse_args(argv)

    # --- set up: the waypoint file (written here unless you pass your own)
    report_dir = args.out / "validate"
    path = args.waypoints
    if path is None:
        args.out.mkdir(parents=True, exist_ok=True)
        path = args.out / "waypoints.yaml"
        path.write_text(WAYPOINTS)

    # --- plan and track: exactly what `python -m planner validate FILE --robot ur5 --out DIR` does
    cli = ["validate", str(path), "--robot", "ur5", "--out", str(report_dir), "--quiet"]
    code = planner_cli(cli + (["--no-plots"] if args.no_viz else []))
    print(f"exit code {code} ({'passed' if code == 0 else 'failed' if code == 1 else 'bad input'})")
    if code == 2:
        return 2

    # --- show: read the report back, as a CI job or a notebook would
    report = json.loads((report_dir / "report.json").read_text())
    print(f"\nreport.json: passed={report['passed']}, "
          f"orientation error max {report['orientation_error_max']:.2e} rad "
          f"(tolerance {report['tolerances']['orientation_error_max']:g}), "
          f"position error max {report['position_error_max'] * 1e3:.3f} mm")  # fmt: skip
    series = np.load(report_dir / "timeseries.npz")
    t, error, v = series["t"], series["orientation_error"], series["v"]
    print(f"timeseries.npz: {len(t)} ticks; worst attitude error at t = {t[int(np.argmax(error))]:.3f} s, "
          f"joint speeds peak at {np.abs(v).max():.3f} rad/s")  # fmt: skip
    print("files:", ", ".join(sorted(p.name for p in report_dir.iterdir())))
    return code


if __name__ == "__main__":
    sys.exit(main())
