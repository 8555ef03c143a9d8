"""Two orientations: the note's angle-axis trajectory against slerp and roll-pitch-yaw interpolation."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

import planner
from planner.trajectories.baselines import path_angle


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("examples-out"), help="folder for the plot")
    parser.add_argument("--duration", type=float, default=2.0, help="duration of each motion [s]")
    parser.add_argument("--no-viz", action="store_true", help="print the figures only, no plot")
    args = parser.parse_args(argv)

    # --- set up: two pairs of tool attitudes (tool to world), one far from gimbal lock, one next to it
    rpy = lambda *deg: Rotation.from_euler("xyz", deg, degrees=True)  # noqa: E731  R = Rz Ry Rx
    near_pole = rpy(0, 88, 0)  # pitch 88 deg: 2 deg from roll-pitch-yaw's gimbal lock
    cases = {
        "general": (rpy(180, 0, 0), rpy(150, 30, 90)),
        # 20 deg about the world y axis, over the pole: RPY sees roll and yaw flip by 180 deg
        "near gimbal lock": (near_pole, Rotation.from_euler("y", 20, degrees=True) * near_pole),
    }

    # --- plan: the same rest-to-rest cubic time scaling for all three
    plans = {}
    for case, (r0, rf) in cases.items():
        r0, rf = r0.as_matrix(), rf.as_matrix()
        plans[case] = {
            "angle-axis": planner.AngleAxisTrajectory(r0, rf, args.duration),
            "slerp": planner.SlerpTrajectory(r0, rf, args.duration),
            "rpy": planner.RPYTrajectory(r0, rf, args.duration),
        }
    try:  # at gimbal lock itself the angles are undefined: a clear error, not a wild path
        planner.RPYTrajectory(rpy(0, 90, 0).as_matrix(), rpy(0, 60, 0).as_matrix(), args.duration)
    except planner.SingularityError as exc:
        print(f"RPY at pitch 90 deg: {type(exc).__name__}: {exc}")

    # --- show: path length and peak rates, then the plot
    t = np.linspace(0.0, args.duration, 2001)
    print(f"\n{'case':<17} {'method':<11} {'turn [deg]':>10} {'path [deg]':>10} {'max|w| [rad/s]':>14} "
          f"{'max|dw| [rad/s^2]':>17}")  # fmt: skip
    samples = {}
    for case, trajs in plans.items():
        for name, traj in trajs.items():
            s = traj.sample(t)
            samples[case, name] = s
            turn = np.degrees(Rotation.from_matrix(s.rotation[0].T @ s.rotation[-1]).magnitude())
            print(f"{case:<17} {name:<11} {turn:>10.2f} {np.degrees(path_angle(traj)):>10.2f} "
                  f"{np.linalg.norm(s.angular_velocity, axis=1).max():>14.3f} "
                  f"{np.linalg.norm(s.angular_acceleration, axis=1).max():>17.3f}")  # fmt: skip
        gap = np.abs(samples[case, "angle-axis"].rotation - samples[case, "slerp"].rotation).max()
        print(f"{case:<17} angle-axis and slerp trace the same path: max |R_aa - R_slerp| = {gap:.1e}")
    if args.no_viz:
        return 0

    from matplotlib.figure import Figure
    from scipy.integrate import cumulative_trapezoid

    fig = Figure(figsize=(11, 8), layout="constrained")
    axs = fig.subplots(3, len(plans), sharex=True, squeeze=False)
    for col, case in enumerate(plans):
        for name in plans[case]:
            s = samples[case, name]
            speed = np.linalg.norm(s.angular_velocity, axis=1)
            travelled = np.degrees(cumulative_trapezoid(speed, t, initial=0.0))
            style = {"ls": "--"} if name == "slerp" else {}
            axs[0, col].plot(t, travelled, label=name, **style)
            axs[1, col].plot(t, np.linalg.norm(s.angular_velocity, axis=1), label=name, **style)
            axs[2, col].plot(t, np.linalg.norm(s.angular_acceleration, axis=1), label=name, **style)
        axs[0, col].set_title(case)
        axs[0, col].set_ylabel("path travelled, integral of |w| [deg]")
        axs[1, col].set_ylabel("|angular velocity| [rad/s]")
        axs[2, col].set_ylabel("|angular acceleration| [rad/s^2]")
        axs[2, col].set_xlabel("t [s]")
        axs[0, col].legend()
        for ax in axs[:, col]:
            ax.grid(True, alpha=0.3)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "two_orientations.png"
    fig.savefig(path, dpi=90)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
