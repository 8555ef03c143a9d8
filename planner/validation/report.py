"""The validation report of a tracking run: JSON summary, time series, PNG plots, a terminal table.

:func:`write_report` writes, into one folder, each file atomically (a temporary file renamed into
place, so a reader never sees half a file):

- ``report.json``: :meth:`TrackingResult.summary` (figures, verdict, reasons, tolerances used);
- ``timeseries.npz``: every time series of the run (:meth:`TrackingResult.save`; read back with
  :meth:`TrackingResult.load`);
- ``orientation_error.png``: attitude error angle [rad] (and position error [m]) over time;
- ``angular_velocity.png``: reference vs achieved tool angular velocity, world frame [rad/s];
- ``joint_positions.png``: each joint against its position limits [rad];
- ``joint_velocities.png``: each joint velocity against its limits [rad/s];
- ``clearance.png`` (runs with collision avoidance): the clearance over time, each pair's minimum.

The folder holds one run: ``report.json`` is written last, with a ``files`` manifest (path, size,
SHA-256) of this run's files; the previous run's report, its listed files, the known output names and
stale temporary files are removed before the new files are written, so an interrupted run (an error,
SIGINT, ``kill -9``) leaves no ``report.json`` at all rather than a new one beside old files.

This is the only module that imports matplotlib, with the non-interactive Agg backend (no window
ever opens).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
from matplotlib.figure import Figure

from planner.errors import InputError
from planner.io.files import atomic_write
from planner.validation.result import Tolerances, TrackingResult

__all__ = [
    "OUTPUT_NAMES",
    "begin_run",
    "finish_run",
    "format_summary",
    "plot_angular_velocity",
    "plot_clearance",
    "plot_joint_positions",
    "plot_joint_velocities",
    "plot_orientation_error",
    "write_report",
]

_AXES = ("x", "y", "z")


def plot_orientation_error(result: TrackingResult) -> Figure:
    """Attitude error angle [rad] over time, with the position error [m] below when it is tracked."""
    rows = 2 if result.position_tracked else 1
    fig = Figure(figsize=(8, 2.6 * rows + 0.6), layout="constrained")
    axs = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    axs[0].plot(result.t, result.orientation_error, lw=1.0)
    axs[0].set_ylabel("orientation error [rad]")
    axs[0].set_title(f"{result.robot_name} {result.tool_frame}: tracking error ({result.solver})")
    if rows == 2:
        axs[1].plot(result.t, result.position_error, lw=1.0, color="tab:orange")
        axs[1].set_ylabel(f"position error [m] ({result.position_mode})")
    for ax in axs:
        ax.grid(True, alpha=0.3)
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
    axs[-1].set_xlabel("t [s]")
    return fig


def plot_angular_velocity(result: TrackingResult) -> Figure:
    """Reference (dashed) vs achieved tool angular velocity, world frame [rad/s], per axis."""
    fig = Figure(figsize=(8, 6), layout="constrained")
    axs = fig.subplots(3, 1, sharex=True)
    for i, ax in enumerate(axs):
        ax.plot(result.t, result.angular_velocity[:, i], lw=1.2, label="achieved")
        ax.plot(result.t, result.reference_angular_velocity[:, i], "--", lw=1.0, label="reference")
        ax.set_ylabel(f"omega_{_AXES[i]} [rad/s]")
        ax.grid(True, alpha=0.3)
    axs[0].legend(loc="upper right")
    axs[0].set_title("tool angular velocity, world frame")
    axs[-1].set_xlabel("t [s]")
    return fig


def plot_clearance(result: TrackingResult) -> Figure:
    """Clearance [m] over time: the capsule lower bound (every tick, all pairs), each pair's mesh
    minimum at its time, and the safety distance; a run without collision avoidance has no such plot."""
    c = result.clearance
    if c is None:
        raise ValueError("this run has no clearances (track it with obstacles= or self_collision=True)")
    fig = Figure(figsize=(8, 3.4), layout="constrained")
    ax = fig.subplots()
    ax.plot(c.t, c.lower_bound, lw=1.0, label="capsule bound (closest pair)")
    ax.scatter(c.pair_time, c.pair_min, s=14, color="tab:red", zorder=3, label="pair minimum (meshes)")
    k = int(c.pair_min.argmin()) if c.pair_min.size else None
    if k is not None:
        a, b = c.pair_names[k]
        ax.annotate(f"{a}-{b}\n{c.pair_min[k]:.3g} m", (c.pair_time[k], c.pair_min[k]), fontsize=8,
                    xytext=(6, 6), textcoords="offset points")  # fmt: skip
    ax.axhline(c.safety_distance, color="k", ls="--", lw=0.8,
               label=f"safety distance {c.safety_distance:g} m")
    ax.axhline(0.0, color="tab:red", lw=0.6)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("clearance [m]")
    ax.set_title(f"{result.robot_name}: clearance, {len(c.pair_names)} pairs")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return fig


def _joint_grid(n: int) -> tuple[Figure, Any]:
    cols = 2
    rows = (n + cols - 1) // cols
    fig = Figure(figsize=(10, 2.0 * rows + 0.6), layout="constrained")
    axs = fig.subplots(rows, cols, sharex=True, squeeze=False).ravel()
    for ax in axs[n:]:
        ax.set_visible(False)
    return fig, axs


def _plot_joints(result: TrackingResult, values, lower, upper, ylabel: str, title: str) -> Figure:
    """One panel per joint: ``values[:, j]`` over time with its bounds as red dashed lines."""
    n = values.shape[1]
    fig, axs = _joint_grid(n)
    for j in range(n):
        ax = axs[j]
        ax.plot(result.t, values[:, j], lw=1.2)
        for bound in (lower[j], upper[j]):
            ax.axhline(bound, color="tab:red", lw=0.8, ls="--")
        ax.set_title(result.joint_names[j], fontsize=9)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    return fig


def plot_joint_positions(result: TrackingResult) -> Figure:
    """Each joint position [rad] over time, with its lower and upper limits as red lines."""
    return _plot_joints(
        result, result.q, result.position_lower, result.position_upper, "q [rad]",
        "joint positions against limits",
    )  # fmt: skip


def plot_joint_velocities(result: TrackingResult) -> Figure:
    """Each joint velocity [rad/s] over time, with its limits as red lines."""
    return _plot_joints(
        result, result.v, -result.velocity_limit, result.velocity_limit, "v [rad/s]",
        "joint velocities against limits",
    )  # fmt: skip


_PLOTS = {
    "orientation_error": plot_orientation_error,
    "angular_velocity": plot_angular_velocity,
    "joint_positions": plot_joint_positions,
    "joint_velocities": plot_joint_velocities,
}


def write_report(
    result: TrackingResult,
    out_dir: str | os.PathLike[str],
    tolerances: Tolerances | None = None,
    *,
    plots: bool = True,
    extra_files: Mapping[str, str | os.PathLike[str]] | None = None,
) -> dict[str, Path]:
    """Write the report files into ``out_dir`` (created if needed); returns ``{name: path}``.

    Names: ``"report"`` (report.json), ``"timeseries"`` (timeseries.npz) and, with ``plots``, one per
    plot (``"orientation_error"``, ``"angular_velocity"``, ``"joint_positions"``,
    ``"joint_velocities"``, each ``<name>.png``).

    The folder describes one run (see :func:`begin_run`): ``report.json`` is written last and lists in
    ``files`` every file of this run (``extra_files``, e.g. a scene written into the folder before,
    included) with its size and SHA-256; outputs of an earlier run that this one did not write, and
    temporary files left by an interrupted write, are removed first.
    """
    out = Path(out_dir)
    summary = result.summary(tolerances)
    begin_run(out, keep=[Path(p) for p in (extra_files or {}).values()])
    paths: dict[str, Path] = {}
    paths["timeseries"] = result.save(out)
    if plots:
        for name, make in _PLOTS.items():
            fig = make(result)
            path = out / f"{name}.png"

            def write_png(fh: Any, fig: Figure = fig) -> None:
                fig.savefig(fh, format="png", dpi=100)

            atomic_write(path, write_png, binary=True)
            paths[name] = path
        if result.clearance is not None:  # collision-aware runs
            fig = plot_clearance(result)
            paths["clearance"] = out / "clearance.png"
            atomic_write(paths["clearance"], lambda fh: fig.savefig(fh, format="png", dpi=100), binary=True)
    paths.update({name: Path(p) for name, p in (extra_files or {}).items()})
    paths["report"] = finish_run(out, summary, paths)
    return {"report": paths.pop("report"), **paths}


def begin_run(out_dir: str | os.PathLike[str], *, keep: Sequence[Path] = ()) -> None:
    """Prepare ``out_dir`` for a new run's report: create it; remove its ``report.json`` first (so an
    interrupted run leaves no report beside a mix of files), then the files the old manifest listed and
    the known output names (except ``keep``), and temporary files of interrupted atomic writes."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the report folder {out}: {exc.strerror}", item=str(out)) from None
    report = out / "report.json"
    old = _manifest_names(report)
    kept = {p.resolve() for p in keep}
    for name in ("report.json", *old, *OUTPUT_NAMES):
        path = out / name
        if path.resolve() not in kept and (path.is_file() or path.is_symlink()):
            path.unlink(missing_ok=True)
    for tmp in out.glob(".*.tmp"):
        if _TEMP.fullmatch(tmp.name) and tmp.is_file():
            tmp.unlink(missing_ok=True)


def finish_run(
    out_dir: str | os.PathLike[str], summary: Mapping[str, Any], paths: Mapping[str, Path]
) -> Path:
    """Write ``report.json`` (``summary`` plus the ``files`` manifest of ``paths``), ending with a newline."""
    out = Path(out_dir)
    files = {}
    for name, path in paths.items():
        data = Path(path).read_bytes()
        rel = os.path.relpath(path, out)
        files[name] = {"path": rel, "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    report = {**summary, "files": files}
    return atomic_write(out / "report.json", json.dumps(report, indent=2, sort_keys=False) + "\n")


def _manifest_names(report: Path) -> list[str]:
    """Relative paths listed in an existing report's manifest (none when unreadable), inside the folder."""
    try:
        files = json.loads(report.read_text(encoding="utf-8")).get("files", {})
        names = [str(entry["path"]) for entry in files.values()]
    except (OSError, ValueError, AttributeError, TypeError, KeyError):
        return []
    return [n for n in names if not os.path.isabs(n) and ".." not in Path(n).parts]


OUTPUT_NAMES = ("timeseries.npz", *(f"{name}.png" for name in _PLOTS), "clearance.png", "scene.html",
                "retiming.json", "limit_usage.png")
"""The files a report folder may hold from a run (removed at the start of the next one)."""

_TEMP = re.compile(r"\..+\.[A-Za-z0-9_]{8}\.tmp")  # atomic_write's temporary names


def _fmt(value: Any, unit: str = "") -> str:
    if isinstance(value, bool):
        return "ok" if value else "VIOLATED"
    if isinstance(value, float):
        return f"{value:.3g}{(' ' + unit) if unit else ''}"
    return f"{value}{(' ' + unit) if unit else ''}"


_ROWS = (
    ("orientation_error_rms", "orientation error RMS", "rad", "orientation_error_rms"),
    ("orientation_error_max", "orientation error max", "rad", "orientation_error_max"),
    ("position_error_max", "position error max", "m", "position_error_max"),
    ("angular_velocity_error_max", "angular velocity error max", "rad/s", None),
    ("initial_orientation_error", "initial orientation error", "rad", None),
    ("initial_position_error", "initial position error", "m", None),
    ("joint_position_limits_ok", "joint position limits", "", None),
    ("joint_velocity_limits_ok", "joint velocity limits", "", None),
    ("joint_acceleration_limits_ok", "joint acceleration limits", "", None),
    ("velocity_limit_usage", "peak velocity / limit", "", None),
    ("acceleration_limit_usage", "peak acceleration / limit", "", None),
    ("min_manipulability", "min manipulability", "", "min_manipulability"),
    ("solve_time_median", "solve time median", "s", None),
    ("solve_time_p99", "solve time p99", "s", None),
    ("fallbacks", "QP fallbacks", "", "max_fallbacks"),
    ("min_clearance", "min clearance (meshes)", "m", None),
    ("collision_free", "collision free", "", None),
)


def format_summary(summary: dict[str, Any]) -> str:
    """A plain-text table of a summary (from :meth:`TrackingResult.summary`) for the terminal."""
    tol = summary.get("tolerances", {})
    head = (
        f"tracking validation: robot {summary.get('robot', '?')}, frame {summary.get('tool_frame', '?')}, "
        f"solver {summary.get('solver', '?')}, position {summary.get('position_mode', '?')}, "
        f"{summary.get('ticks', 0)} ticks of {_fmt(summary.get('dt', 0.0), 's')}"
    )
    lines = [head]
    rows = []
    for key, label, unit, tol_key in _ROWS:
        if key not in summary:
            continue
        bound = ""
        if key == "position_error_max" and summary.get("position_mode") == "free":
            bound = "not checked (position free)"
        elif tol_key is not None and tol_key in tol:
            op = ">=" if key == "min_manipulability" else "<="
            bound = f"{op} {_fmt(tol[tol_key], unit)}"
        rows.append((label, _fmt(summary[key], unit), bound))
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    lines.append(f"  {'quantity'.ljust(w0)}  {'value'.ljust(w1)}  tolerance")
    lines.append(f"  {'-' * w0}  {'-' * w1}  ---------")
    for label, value, bound in rows:
        lines.append(f"  {label.ljust(w0)}  {value.ljust(w1)}  {bound}".rstrip())
    verdict = "PASSED" if summary.get("passed") else "FAILED"
    lines.append(f"result: {verdict}")
    for reason in summary.get("reasons", []):
        lines.append(f"  - {reason}")
    return "\n".join(lines)
