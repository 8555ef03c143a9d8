"""Waypoint spline, method="linear" (the note) vs "exact": the angular velocity jump at the waypoints."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

import planner


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("examples-out"), help="folder for the plot")
    parser.add_argument("--no-viz", action="store_true", help="print the figures only, no plot")
    args = parser.parse_args(argv)

    # --- set up: five tool attitudes, 40 to 70 degrees apart, unevenly spaced in time
    times = np.array([0.0, 1.0, 1.6, 3.2, 4.0])
    rotations = Rotation.from_euler(
        "xyz", [[180, 0, 0], [150, 30, 40], [200, -20, 90], [170, 40, 10], [180, 0, 60]], degrees=True
    ).as_matrix()

    # --- plan: the same waypoints, both methods, rest to rest
    splines = {m: planner.OrientationSpline(times, rotations, method=m) for m in ("linear", "exact")}

    # --- show: the jump of the true angular velocity and acceleration across each interior waypoint
    def jump(spline, field, eps=1e-6):
        """One-sided limits across each interior waypoint, extrapolated: 2 d(eps) - d(2 eps) cancels the
        smooth change (the rate times 2 eps) and keeps a true discontinuity."""
        d = [
            getattr(spline.sample(times[1:-1] + h), field) - getattr(spline.sample(times[1:-1] - h), field)
            for h in (eps, 2 * eps)
        ]
        return np.linalg.norm(2 * d[0] - d[1], axis=1)

    print(f"{'waypoint':>8} {'t [s]':>6} {'jump |w| linear':>16} {'jump |w| exact':>15} "
          f"{'jump |dw| linear':>17} {'jump |dw| exact':>16}")  # fmt: skip
    jumps = {
        name: (jump(spline, "angular_velocity"), jump(spline, "angular_acceleration"))
        for name, spline in splines.items()
    }
    for k in range(1, len(times) - 1):
        (wl, al), (we, ae) = jumps["linear"], jumps["exact"]
        print(f"{k:>8} {times[k]:>6.2f} {wl[k - 1]:>12.2e} rad/s {we[k - 1]:>11.2e} rad/s "
              f"{al[k - 1]:>11.2e} rad/s^2 {ae[k - 1]:>10.2e} rad/s^2")  # fmt: skip
    print(f"exact: {splines['exact'].iterations} Newton steps, residual {splines['exact'].residual:.1e}")
    if args.no_viz:
        return 0

    from matplotlib.figure import Figure

    t = np.linspace(times[0], times[-1], 4001)
    fig = Figure(figsize=(10, 8), layout="constrained")
    axs = fig.subplots(4, 1, sharex=True)
    colors = ("tab:red", "tab:green", "tab:blue")
    for name, spline in splines.items():
        s = spline.sample(t)
        style = {"ls": "--", "lw": 1.2} if name == "linear" else {"lw": 1.6}
        for i, c in enumerate(colors):
            axs[0].plot(t, s.angular_velocity[:, i], color=c, label=f"w_{'xyz'[i]} {name}", **style)
            axs[2].plot(t, s.angular_acceleration[:, i], color=c, **style)
        axs[1].plot(t, np.linalg.norm(s.angular_velocity, axis=1), label=name, **style)
        axs[3].plot(t, np.linalg.norm(s.angular_acceleration, axis=1), label=name, **style)
    axs[0].set_ylabel("w (world) [rad/s]")
    axs[1].set_ylabel("|w| [rad/s]")
    axs[2].set_ylabel("dw/dt (world) [rad/s^2]")
    axs[3].set_ylabel("|dw/dt| [rad/s^2]")
    axs[0].legend(ncol=2, fontsize=8)
    axs[1].legend()
    axs[0].set_title("linear (dashed): the true angular velocity jumps at the waypoints; exact: continuous")
    axs[-1].set_xlabel("t [s]")
    for ax in axs:
        for tk in times:
            ax.axvline(tk, color="0.6", lw=0.7, ls=":")
        ax.grid(True, alpha=0.3)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "spline_linear_vs_exact.png"
    fig.savefig(path, dpi=90)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
