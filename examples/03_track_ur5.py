"""Track an attitude spline on the UR5 with the QP IK and open the Meshcat scene (or write the HTML)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

import planner
import robots


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("examples-out"), help="folder for scene.html")
    parser.add_argument("--no-serve", action="store_true", help="write scene.html instead of serving")
    parser.add_argument("--open", action="store_true", help="open the live scene in a web browser")
    parser.add_argument("--solver", default="osqp", help="QP solver (any installed qpsolvers backend)")
    args = parser.parse_args(argv)

    # --- set up: the UR5 at its home posture, and its tool pose there
    robot = robots.load("ur5")
    home_rotation, home_position = planner.DifferentialIK(robot).tool_pose(robot.q_home)

    # --- plan: tilt the tool about its own axes and come back, 4 s, C2 on SO(3)
    tilts = Rotation.from_euler("xyz", [[0, 0, 0], [30, 0, 0], [0, 30, 30], [0, 0, 0]], degrees=True)
    reference = planner.OrientationSpline([0.0, 1.2, 2.6, 4.0], home_rotation @ tilts.as_matrix())

    # --- track: 1 kHz closed loop from home; the tool position is held where it starts
    result = planner.track(robot, reference, q0=robot.q_home, solver=args.solver)
    print(planner.format_summary(result.summary()))
    drift = np.linalg.norm(result.position - home_position, axis=1).max()
    print(f"tool position held within {drift * 1e3:.3f} mm")

    # --- show: the robot replay, the waypoint triads, the reference and achieved tool frames
    scene = planner.show_tracking(result, robot, reference=reference, serve=not args.no_serve)
    if args.no_serve:
        print(f"wrote {scene.save_html(args.out / 'scene.html')} (open it in any browser, offline)")
        return 0
    with scene:
        if args.open:
            scene.open()
        try:
            input(f"live scene at {scene.url}: press Enter (or Ctrl-C) to stop\n")
        except (EOFError, KeyboardInterrupt):
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
