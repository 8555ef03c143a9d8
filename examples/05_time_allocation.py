"""Time allocation: waypoint times chosen from a maximum angular speed and acceleration, then checked."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

import planner
from planner.trajectories.timing import allocate_times, two_orientation_times


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("examples-out"), help="folder for the plot")
    parser.add_argument("--max-speed", type=float, default=1.0, help="max angular speed [rad/s]")
    parser.add_argument(
        "--max-acceleration", type=float, default=2.0, help="max angular acceleration [rad/s^2]"
    )
    parser.add_argument("--no-viz", action="store_true", help="print the figures only, no plot")
    args = parser.parse_args(argv)
    w_max, a_max = args.max_speed, args.max_acceleration

    # --- set up: tool attitudes with no times, 15 to 106 degrees apart
    rotations = Rotation.from_euler(
        "xyz", [[180, 0, 0], [180, 0, 90], [150, 30, 90], [160, 20, 100], [180, 0, 0]], degrees=True
    ).as_matrix()

    # --- plan: the closed form for one pair, then a whole spline (per segment, measured and scaled)
    for name in ("cubic", "quintic"):
        pair = two_orientation_times(rotations[0], rotations[1], w_max, a_max, time_scaling=name)
        print(f"two orientations, {name:>7}: T = {pair.duration:.3f} s, peaks "
              f"{pair.peak_angular_velocity:.3f} rad/s, {pair.peak_angular_acceleration:.3f} rad/s^2 "
              f"(binding: {pair.binding})")  # fmt: skip
    alloc = allocate_times(rotations, w_max, a_max)
    spline = planner.OrientationSpline(alloc.times, rotations)

    # --- show: the times, and the peaks measured here on a dense grid against the limits
    angles = np.degrees(
        Rotation.from_matrix(np.einsum("nji,njk->nik", rotations[:-1], rotations[1:])).magnitude()
    )
    print("\nspline:  segment angle [deg]  duration [s]")
    for j, (angle, h) in enumerate(zip(angles, np.diff(alloc.times), strict=True)):
        print(f"  {j:>5}  {angle:>17.1f}  {h:>12.3f}")
    t = np.linspace(alloc.times[0], alloc.times[-1], 20001)
    s = spline.sample(t)
    speed = np.linalg.norm(s.angular_velocity, axis=1)
    accel = np.linalg.norm(s.angular_acceleration, axis=1)
    print(f"total {alloc.duration:.3f} s; binding {alloc.binding} at {alloc.binding_ratio:.4f} of its limit")
    cmp = lambda peak, limit: "<=" if peak <= limit * (1 + 1e-9) else "> LIMIT"  # noqa: E731
    print(f"measured here: max |w| = {speed.max():.4f} {cmp(speed.max(), w_max)} {w_max} rad/s, "
          f"max |dw| = {accel.max():.4f} {cmp(accel.max(), a_max)} {a_max} rad/s^2")  # fmt: skip
    if args.no_viz:
        return 0

    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 5.5), layout="constrained")
    axs = fig.subplots(2, 1, sharex=True)
    for ax, values, limit, label in ((axs[0], speed, w_max, "|w| [rad/s]"),
                                     (axs[1], accel, a_max, "|dw/dt| [rad/s^2]")):  # fmt: skip
        ax.plot(t, values)
        ax.axhline(limit, color="tab:red", ls="--", lw=1.0, label="limit")
        for tk in alloc.times:
            ax.axvline(tk, color="0.6", lw=0.7, ls=":")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right")
    axs[0].set_title("waypoint times allocated from the limits (dotted: waypoints)")
    axs[1].set_xlabel("t [s]")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "time_allocation.png"
    fig.savefig(path, dpi=90)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
