"""What a retiming did: the duration before and after, which limit binds where, and the usage plot.

- :func:`retiming_summary`: a JSON-ready dict (durations, speed-up, the binding limit, each limit's
  peak usage with its time on the retimed and the original reference and its joint);
- :func:`plot_limit_usage`: each limit's usage along the retimed reference (1 = at the limit), and the
  path speed ``sdot`` along the original time (1 = the original pace), shaded by the binding limit;
- :func:`write_retiming_report`: ``retiming.json`` and ``limit_usage.png``, each written atomically.

matplotlib (Agg backend) is imported only inside the plotting function.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from planner.io.files import atomic_write
from planner.retiming.reference import RetimedReference

__all__ = ["format_retiming", "plot_limit_usage", "retiming_summary", "write_retiming_report"]

_COLORS = {
    "joint_velocity": "tab:blue",
    "joint_acceleration": "tab:orange",
    "joint_jerk": "tab:brown",
    "angular_velocity": "tab:green",
    "angular_acceleration": "tab:red",
    "angular_jerk": "tab:pink",
    "linear_velocity": "tab:purple",
    "linear_acceleration": "tab:olive",
}


def retiming_summary(retimed: RetimedReference) -> dict[str, Any]:
    """Durations [s] before and after, speed-up, binding limit, and each limit's peak usage and where."""
    peaks = {}
    for name in retimed.usage.usage:
        u, t, s, joint = retimed.usage.peak(name)
        peaks[name] = {"usage": u, "time": t, "original_time": s, "joint": joint}
    return {
        "original_duration": retimed.original_duration,
        "duration": retimed.duration,
        "speedup": retimed.speedup,
        "binding": retimed.usage.binding,
        "binding_limits": list(retimed.usage.binding_limits),
        "law": "jerk-limited" if retimed.jerk_window > 0 else "TOPP-RA",
        "jerk_window": retimed.jerk_window,
        "slowdown": retimed.slowdown,
        "grid_points": int(retimed.joint_path.s.shape[0]),
        "peaks": peaks,
    }


def format_retiming(retimed: RetimedReference) -> str:
    """The terminal lines: durations before and after, then each limit's peak usage and where."""
    head = (
        f"retimed: {retimed.original_duration:.4g} s -> {retimed.duration:.4g} s "
        f"({retimed.speedup:.3g}x), {'jerk-limited' if retimed.jerk_window > 0 else 'TOPP-RA'}, "
        f"binding: {', '.join(retimed.usage.binding_limits) or retimed.usage.binding}"
    )
    return "\n".join([head, *(f"  {line}" for line in retimed.usage.describe())])


def plot_limit_usage(retimed: RetimedReference) -> Any:
    """A matplotlib ``Figure``: the usage of each limit over the retimed time, and the path speed
    along the original time with the binding limit shaded."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    usage = retimed.usage
    fig = Figure(figsize=(8, 6), layout="constrained")
    ax_u, ax_s = fig.subplots(2, 1)
    for name, u in usage.usage.items():
        ax_u.plot(usage.t, u, lw=1.0, color=_COLORS.get(name), label=name.replace("_", " "))
    ax_u.axhline(1.0, color="k", lw=0.8, ls="--")
    ax_u.set_ylim(0.0, 1.1)
    ax_u.set_xlabel("t [s] (retimed)")
    ax_u.set_ylabel("usage (value / limit)")
    ax_u.set_title(
        f"retimed {retimed.original_duration:.3g} s -> {retimed.duration:.3g} s, binding {usage.binding}"
    )
    ax_u.legend(fontsize=7, ncol=2, loc="lower right")
    _, sdot, _ = retimed.path_parameter(usage.t)
    ax_s.plot(usage.s, np.ones_like(usage.s), color="0.5", lw=1.0, ls="--", label="before (original pace)")
    ax_s.plot(usage.s, sdot, color="k", lw=1.2, label="after: path speed ds/dt")
    binding = usage.binding_along()
    top = float(max(1.0, np.max(sdot))) * 1.1
    for name in dict.fromkeys(binding):
        mask = (binding == name) & (np.max(np.stack(list(usage.usage.values())), axis=0) >= 0.97)
        ax_s.fill_between(usage.s, 0, top, where=mask, color=_COLORS.get(name), alpha=0.25, lw=0,
                          label=f"{name.replace('_', ' ')} binds")  # fmt: skip
    ax_s.set_ylim(0.0, top)
    ax_s.set_xlabel("s [s] (time on the original reference)")
    ax_s.set_ylabel("ds/dt")
    ax_s.legend(fontsize=7, loc="upper right")
    for ax in (ax_u, ax_s):
        ax.grid(True, alpha=0.3)
    return fig


def write_retiming_report(
    retimed: RetimedReference, out_dir: str | os.PathLike[str], *, plots: bool = True
) -> dict[str, Path]:
    """Write ``retiming.json`` (and ``limit_usage.png``) into ``out_dir``; returns ``{name: path}``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"retiming": out / "retiming.json"}
    summary = retiming_summary(retimed)
    atomic_write(paths["retiming"], lambda fh: json.dump(summary, fh, indent=2))
    if plots:
        fig = plot_limit_usage(retimed)
        paths["limit_usage"] = out / "limit_usage.png"
        atomic_write(paths["limit_usage"], lambda fh: fig.savefig(fh, format="png", dpi=100), binary=True)
    return paths
