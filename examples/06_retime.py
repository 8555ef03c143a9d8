"""Retiming: the UR5 demo path as fast as the joints (and a tool speed limit) allow, tracked to certify it."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import planner
import robots
from planner.retiming.report import format_retiming, plot_limit_usage


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("examples-out"), help="folder for the plots")
    parser.add_argument("--max-speed", type=float, default=1.2, help="tool angular speed limit [rad/s]")
    parser.add_argument("--max-jerk", type=float, default=150.0, help="jerk bound [rad/s^3]")
    parser.add_argument("--no-viz", action="store_true", help="print the figures only, no plots")
    args = parser.parse_args(argv)

    # --- set up: the UR5 and the built-in demo path (five tool attitudes, 6 s, rest to rest)
    ur5 = robots.load("ur5")
    waypoints = planner.load_waypoints(Path(planner.__file__).parent / "data" / "ur5_demo.yaml")
    reference = planner.reference_for_robot(waypoints, ur5)

    # --- plan: time-optimal under the joint limits and the tool speed limit, then jerk-limited
    fast = planner.retime(ur5, reference, max_angular_velocity=args.max_speed)
    smooth = planner.retime(ur5, reference, max_angular_velocity=args.max_speed, max_jerk=args.max_jerk)
    print(format_retiming(fast))
    print(f"jerk-limited ({args.max_jerk:g} rad/s^3): {smooth.duration:.3f} s, "
          f"{smooth.duration / fast.duration:.3f} x the time-optimal law")  # fmt: skip

    # --- track: the same QP IK follows each retimed reference; the verdict certifies it
    for name, ref in (("time-optimal", fast), ("jerk-limited", smooth)):
        s = planner.track(ur5, ref).summary()
        print(f"tracked {name}: passed {s['passed']}, peak joint velocity / limit "
              f"{s['velocity_limit_usage']:.3f}, acceleration / limit "
              f"{s['acceleration_limit_usage']:.3f}")  # fmt: skip
    if args.no_viz:
        return 0

    # --- show: the tool speed before and after, and which limit binds where
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 4), layout="constrained")
    ax = fig.subplots()
    for name, ref, style in (("before (6 s)", reference, ":"), ("time-optimal", fast, "-"),
                             ("jerk-limited", smooth, "--")):  # fmt: skip
        t = np.linspace(ref.start_time, ref.end_time, 2001)
        ax.plot(t, np.linalg.norm(ref.sample(t).angular_velocity, axis=1), style, label=name)
    ax.axhline(args.max_speed, color="tab:red", lw=0.8, label="tool speed limit")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|w| [rad/s]")
    ax.set_title("the same attitude path, retimed")
    ax.legend()
    ax.grid(True, alpha=0.3)
    args.out.mkdir(parents=True, exist_ok=True)
    for fig_, name in ((fig, "retime_before_after.png"), (plot_limit_usage(fast), "retime_limit_usage.png")):
        fig_.savefig(args.out / name, dpi=90)
        print(f"wrote {args.out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
