"""Your arm from a URDF with a gripper offset: track, validate, export CSV, rosbag2 (MCAP) and URScript."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

import planner
import robots


def default_urdf() -> tuple[Path, Path]:
    """example-robot-data's UR5 URDF and the folder its package:// meshes resolve from."""
    from example_robot_data.robots_loader import getModelPath

    root = Path(getModelPath("ur_description"))
    return root / "ur_description" / "urdf" / "ur5_robot.urdf", root.parent.parent


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("examples-out"), help="output folder")
    parser.add_argument("--urdf", type=Path, default=None, help="your URDF (default: the UR5's, by path)")
    parser.add_argument("--package-dir", type=Path, default=None, help="where its package:// meshes are")
    parser.add_argument("--tool-frame", default="tool0", help="the flange frame the offset is given from")
    parser.add_argument("--no-viz", action="store_true", help="no plots and no report page")
    args = parser.parse_args(argv)
    out = args.out / "export"

    # --- set up: the arm from its URDF, a gripper TCP 12 cm out of the flange, turned 10 deg about y
    urdf, package = (args.urdf, args.package_dir) if args.urdf else default_urdf()
    robot = robots.load(urdf, package_dirs=package, tool_frame=args.tool_frame,
                        tool_offset=[0.0, 0.0, 0.12, 0.0, np.radians(10.0), 0.0])  # fmt: skip
    print(f"robot {robot.name} from {robot.source}: {robot.nv} joints, tracking {robot.tool_frame}")
    print(f"  home ({robot.home_source}): {np.round(robot.q_home, 3)}")
    print(f"  acceleration limits: {robot.acceleration_limit_source}")

    # --- plan: three TCP attitudes around the home one, 1.5 s apart, the TCP position held
    ik = planner.DifferentialIK(robot)
    R0, _ = ik.tool_pose(robot.q_home)
    turns = ([0, 0, 0], [0.25, -0.15, 0.0], [0.0, 0.2, 0.25])
    spline = planner.OrientationSpline([0.0, 1.5, 3.0], np.array([pin.exp3(np.array(w)) @ R0 for w in turns]))

    # --- track and validate
    result = planner.track(robot, spline)
    summary = result.summary()
    print(f"tracked {len(result)} ticks: passed {summary['passed']}, attitude error max "
          f"{summary['orientation_error_max']:.2e} rad")  # fmt: skip
    if not args.no_viz:
        from planner.viz import show_tracking

        planner.write_report(result, out, scene=show_tracking(result, robot, reference=spline))

    # --- show: the exports (a failed run would be refused unless force=True), read back
    files = result.export(out)
    for fmt, path in files.items():
        print(f"  {fmt:8s} {path} ({path.stat().st_size / 1e3:.0f} kB)")
    table = np.loadtxt(files["csv"], delimiter=",", comments="#", skiprows=4)
    print(f"joint_trajectory.csv: {table.shape[0]} rows, q read back exactly: "
          f"{np.array_equal(table[:, 1 : 1 + robot.nq], result.q)}")  # fmt: skip
    if "urscript" in files:
        lines = files["urscript"].read_text().splitlines()
        print(f"program.script: {sum(x.lstrip().startswith('servoj') for x in lines)} servoj points; "
              f"{lines[1]}")  # fmt: skip
    return 0 if summary["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
