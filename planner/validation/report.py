"""The validation report of a tracking run: JSON summary, time series, PNG plots, a terminal table.

:func:`write_report` writes, into one folder, each file atomically (a temporary file renamed into
place, so a reader never sees half a file):

- ``report.json``: :meth:`TrackingResult.summary` (figures, verdict, reasons, tolerances used);
- ``timeseries.npz``: every time series of the run (:meth:`TrackingResult.save`; read back with
  :meth:`TrackingResult.load`);
- ``orientation_error.png``: attitude error angle [rad] (and position error [m]) against the
  tolerance, and the manipulability against its bound;
- ``angular_velocity.png``: reference vs achieved tool angular velocity, world frame [rad/s], and the
  error;
- ``joint_positions.png``, ``joint_velocities.png``, ``joint_accelerations.png``: each joint against
  its limits [rad], [rad/s], [rad/s^2];
- ``clearance.png`` (runs with collision avoidance): the clearance over time, each pair's minimum;
- ``report.html``: one self-contained page with the summary, interactive plots and the robot replay
  under one time cursor (:mod:`planner.validation.report_page`).

Every PNG panel has axis labels and a legend (limit and tolerance lines included); the intervals
outside a tolerance or beyond a limit are shaded red. Curves are decimated for display
(:mod:`planner.validation.decimate`: at most 2,000 points each, every bucket's minimum and maximum
kept) and the five plots are drawn with a fixed layout on reused figures, one per axes grid
(:class:`FigurePool`; :func:`prepare_plots` makes them before the run is known).

The folder holds one run: ``report.json`` is written last, with a ``files`` manifest (path, size,
SHA-256) of this run's files; the previous run's report, its listed files, the known output names and
stale temporary files are removed before the new files are written, so an interrupted run (an error,
SIGINT, ``kill -9``) leaves no ``report.json`` at all rather than a new one beside old files.

This is the only module that imports matplotlib, with the non-interactive Agg backend (no window
ever opens), at the first figure it draws. :mod:`planner.validation.plot_worker` draws the PNGs in a
child process while the parent writes the page (``write_report(..., plot_worker=...)``).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.errors import InputError
from planner.io.files import atomic_write
from planner.validation.decimate import MAX_POINTS, decimate, intervals
from planner.validation.result import Tolerances, TrackingResult

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["OUTPUT_NAMES", "FigurePool", "begin_run", "finish_run", "format_summary", "plot_angular_velocity",
           "plot_clearance", "plot_joint_accelerations", "plot_joint_positions", "plot_joint_velocities",
           "plot_orientation_error", "prepare_plots", "summary_rows", "write_plots",
           "write_report"]  # fmt: skip

_AXES = ("x", "y", "z")
_LIMIT = {"color": "tab:red", "lw": 0.9, "ls": "--"}
_FAIL = {"color": "tab:red", "alpha": 0.15, "lw": 0}
# the PNGs' resolution, and zlib level 1 instead of Pillow's 6: the same pixels, 15% more bytes, and 0.2 s
# less for the demo's six figures (a quarter of their save time, measured)
_PNG: dict[str, Any] = {"dpi": 100, "pil_kwargs": {"compress_level": 1}}
_MARGINS = {"left": 0.09, "right": 0.985, "bottom": 0.07, "top": 0.92, "hspace": 0.55, "wspace": 0.28}
_HSPACE_ONE_COLUMN = 0.3  # no panel titles and one time axis under the column: less room between panels


def _figure(**kw: Any) -> Figure:
    """A new matplotlib ``Figure`` (Agg backend); matplotlib is imported at the first one (0.35 s), not
    with this module, so a run whose PNGs are drawn elsewhere (:mod:`plot_worker`) never loads it."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return Figure(**kw)


_GRID = "_planner_grid"  # attribute of a figure made here: the (rows, cols) of its axes grid


class FigurePool:
    """Figures kept for reuse, one per axes grid: pass it as ``fig=`` to the time-series plots (and to
    :func:`write_plots` as ``pool=``) to draw each plot on the figure last used for its grid.

    A figure drawn before keeps its axes and their tick objects, so the next plot on it saves their
    creation (a quarter of a plot's drawing time, measured on the demo's five plots). The result is the
    same image as on a new figure (tested). Not for concurrent use: one pool per thread.
    """

    def __init__(self) -> None:
        self._figures: dict[tuple[int, int], Figure] = {}

    def has(self, rows: int, cols: int) -> bool:
        """Whether the pool holds a figure for a ``rows x cols`` grid."""
        return (rows, cols) in self._figures

    def canvas(self, rows: int, cols: int, size: tuple[float, float]) -> tuple[Figure, Any]:
        """The pool's figure for a ``rows x cols`` grid (made at the first request) and its axes,
        emptied."""
        fig, axs = _canvas(self._figures.get((rows, cols)), rows, cols, size)
        self._figures[(rows, cols)] = fig
        return fig, axs


def _canvas(fig: Figure | FigurePool | None, rows: int, cols: int,
            size: tuple[float, float]) -> tuple[Figure, Any]:  # fmt: skip
    """``rows x cols`` axes on ``fig``: one figure is reused for every plot. A figure that already has
    this grid keeps its axes, emptied (their tick objects, a fifth of the drawing time, are kept); a
    :class:`FigurePool` gives its figure for this grid."""
    if isinstance(fig, FigurePool):
        return fig.canvas(rows, cols, size)
    if fig is not None and getattr(fig, _GRID, None) == (rows, cols):
        axs = np.array(fig.axes).ravel()
        for ax in axs:
            for artist in [*ax.lines, *ax.patches, *ax.collections]:
                artist.remove()
            ax.set_prop_cycle(None)
            if ax.get_yscale() != "linear":  # as a new axes: the plot sets its scale after its curves
                ax.set_yscale("linear")
            ax.relim()
            ax.set_visible(True)
        for legend in list(fig.legends):
            legend.remove()
        fig.set_size_inches(*size)
        return fig, axs
    if fig is None:
        fig = _figure(figsize=size)
    else:
        fig.clear()
        fig.set_size_inches(*size)
    axs = fig.subplots(rows, cols, sharex=True, squeeze=False).ravel()
    # a fixed layout: the constrained solver cost 0.3 s per figure
    fig.subplots_adjust(**{**_MARGINS, **({"hspace": _HSPACE_ONE_COLUMN} if cols == 1 else {})})
    setattr(fig, _GRID, (rows, cols))
    return fig, axs


def _curve(ax: Any, t: np.ndarray, y: np.ndarray, max_points: int | None, *args: Any, **kw: Any) -> None:
    idx = decimate(y, max_points)
    ax.plot(t[idx], y[idx], *args, **kw)


def _shade(ax: Any, t: np.ndarray, mask: np.ndarray, label: str = "outside tolerance") -> None:
    for k, (a, b) in enumerate(intervals(t, mask)):
        ax.axvspan(a, max(b, a + 1e-9), **_FAIL, label=label if k == 0 else None)


def _finish(ax: Any, ylabel: str, bottom: bool) -> None:
    """The panel's y label and grid; the time axis (its tick labels and "t [s]") only on the lowest
    visible panel of each column (``bottom``): the panels of a column share it."""
    ax.set_ylabel(ylabel)
    ax.set_xlabel("t [s]" if bottom else "")
    ax.xaxis.set_tick_params(labelbottom=bottom)
    ax.grid(True, alpha=0.3)


def _after_settle(result: TrackingResult, tol: Tolerances) -> np.ndarray:
    return result.t >= result.t[0] + tol.settle_time - 1e-12


def plot_orientation_error(
    result: TrackingResult,
    tolerances: Tolerances | None = None,
    *,
    fig: Figure | FigurePool | None = None,
    max_points: int | None = MAX_POINTS,
) -> Figure:
    """Attitude error [rad] (and position error [m] when tracked) against the tolerance, and the
    manipulability against its lower bound; intervals outside a tolerance shaded red."""
    tol = tolerances or Tolerances()
    rows, cols = _grid("orientation_error", result.v.shape[1], result.position_tracked)
    fig, axs = _canvas(fig, rows, cols, (8, 2.3 * rows + 0.7))
    t, settled = result.t, _after_settle(result, tol)
    panels = [(result.orientation_error, tol.orientation_error_max, "orientation error [rad]", "tab:blue")]
    if result.position_tracked:
        panels.append((result.position_error, tol.position_error_max,
                       f"position error [m] ({result.position_mode})", "tab:orange"))  # fmt: skip
    for ax, (err, bound, label, color) in zip(axs, panels, strict=False):
        # log scale: an error of 1e-8 and a tolerance of 1e-3 both show (zeros drawn at 1e-16)
        _curve(ax, t, np.maximum(err, 1e-16), max_points, lw=1.0, color=color, label=label.split(" [")[0])
        ax.axhline(bound, **_LIMIT, label=f"tolerance {bound:.3g}")
        _shade(ax, t, settled & (err > bound))
        ax.set_yscale("log")
        _finish(ax, label, bottom=False)
        ax.legend(loc="upper right", fontsize=8)
    ax = axs[-1]
    _curve(ax, t, result.manipulability, max_points, lw=1.0, color="tab:green", label="manipulability")
    ax.axhline(tol.min_manipulability, **_LIMIT, label=f"lower bound {tol.min_manipulability:.3g}")
    _shade(ax, t, result.manipulability < tol.min_manipulability, "below the bound")
    _finish(ax, "manipulability", bottom=True)
    ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(f"{result.robot_name} {result.tool_frame}: tracking error ({result.solver})")
    return fig


def plot_angular_velocity(
    result: TrackingResult,
    tolerances: Tolerances | None = None,
    *,
    fig: Figure | FigurePool | None = None,
    max_points: int | None = MAX_POINTS,
) -> Figure:
    """Reference (dashed) vs achieved tool angular velocity, world frame [rad/s], per axis, and the
    error ``|omega - omega_ref|`` [rad/s]."""
    fig, axs = _canvas(fig, *_grid("angular_velocity", result.v.shape[1], result.position_tracked), (8, 8))
    t = result.t
    for i, ax in enumerate(axs[:3]):
        _curve(ax, t, result.angular_velocity[:, i], max_points, lw=1.2, label="achieved")
        _curve(ax, t, result.reference_angular_velocity[:, i], max_points, "--", lw=1.0, label="reference")
        _finish(ax, f"omega_{_AXES[i]} [rad/s]", bottom=False)
        ax.legend(loc="upper right", fontsize=8)
    _curve(axs[3], t, result.angular_velocity_error, max_points, lw=1.0, color="tab:purple", label="error")
    axs[3].ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
    _finish(axs[3], "|omega - omega_ref| [rad/s]", bottom=True)
    axs[3].legend(loc="upper right", fontsize=8)
    fig.suptitle("tool angular velocity, world frame")
    return fig


def _plot_joints(result: TrackingResult, values: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 ylabel: str, title: str, fig: Figure | FigurePool | None, max_points: int | None,
                 rel: float) -> Figure:  # fmt: skip
    """One panel per joint: ``values[:, j]`` over time, its limits as red dashed lines (in the legend),
    the ticks beyond a limit (relative slack ``rel``) shaded."""
    n = values.shape[1]
    rows, cols = _grid("joints", n, result.position_tracked)
    fig, axs = _canvas(fig, rows, cols, (10, 2.2 * rows + 0.8))
    for ax in axs[n:]:
        ax.set_visible(False)
    t = result.t
    for j in range(n):
        ax = axs[j]
        _curve(ax, t, values[:, j], max_points, lw=1.2, label=result.joint_names[j])
        for k, bound in enumerate((lower[j], upper[j])):
            if np.isfinite(bound):
                ax.axhline(bound, **_LIMIT, label="limits" if k == 0 else None)
        slack_lo = rel * max(1.0, abs(lower[j]))
        slack_hi = rel * max(1.0, abs(upper[j]))
        beyond = (values[:, j] < lower[j] - slack_lo) | (values[:, j] > upper[j] + slack_hi)
        _shade(ax, t, beyond, "beyond limit")
        ax.set_title(result.joint_names[j], fontsize=9, y=1.0)  # a given y skips the costly auto placement
        _finish(ax, ylabel, bottom=j + cols >= n)  # an odd count: column 2 ends one row higher
    # one legend for the figure (the panel titles name the joints): limit lines and shaded intervals
    handles, labels = axs[0].get_legend_handles_labels()
    for ax in axs[1:n]:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels and lab in ("limits", "beyond limit"):
                handles.append(h)
                labels.append(lab)
    keep = [(h, lab) for h, lab in zip(handles, labels, strict=True) if lab in ("limits", "beyond limit")]
    fig.legend([h for h, _ in keep], [lab for _, lab in keep], loc="upper right", fontsize=8, ncol=2)
    fig.suptitle(title)
    return fig


def plot_joint_positions(
    result: TrackingResult,
    tolerances: Tolerances | None = None,
    *,
    fig: Figure | FigurePool | None = None,
    max_points: int | None = MAX_POINTS,
) -> Figure:
    """Each joint position [rad] over time, with its lower and upper limits as red lines."""
    rel = (tolerances or Tolerances()).limit_tolerance
    return _plot_joints(result, result.q, result.position_lower, result.position_upper, "q [rad]",
                        "joint positions against limits", fig, max_points, rel)  # fmt: skip


def plot_joint_velocities(
    result: TrackingResult,
    tolerances: Tolerances | None = None,
    *,
    fig: Figure | FigurePool | None = None,
    max_points: int | None = MAX_POINTS,
) -> Figure:
    """Each joint velocity [rad/s] over time, with its limits as red lines."""
    rel = (tolerances or Tolerances()).limit_tolerance
    return _plot_joints(result, result.v, -result.velocity_limit, result.velocity_limit, "v [rad/s]",
                        "joint velocities against limits", fig, max_points, rel)  # fmt: skip


def plot_joint_accelerations(
    result: TrackingResult,
    tolerances: Tolerances | None = None,
    *,
    fig: Figure | FigurePool | None = None,
    max_points: int | None = MAX_POINTS,
) -> Figure:
    """Each joint acceleration ``(v_k - v_{k-1}) / dt`` [rad/s^2] over time, with its limits."""
    rel = max((tolerances or Tolerances()).limit_tolerance, 1e-9)
    return _plot_joints(result, result.joint_acceleration(), -result.acceleration_limit,
                        result.acceleration_limit, "a [rad/s^2]", "joint accelerations against limits",
                        fig, max_points, rel)  # fmt: skip


def plot_clearance(result: TrackingResult) -> Figure:
    """Clearance [m] over time: the capsule lower bound (every tick, all pairs), each pair's mesh
    minimum at its time, and the safety distance; a run without collision avoidance has no such plot."""
    c = result.clearance
    if c is None:
        raise ValueError("this run has no clearances (track it with obstacles= or self_collision=True)")
    fig = _figure(figsize=(8, 3.4))
    ax = fig.subplots()
    fig.subplots_adjust(left=0.09, right=0.985, bottom=0.14, top=0.9)  # fixed, as the other plots
    _curve(ax, c.t, c.lower_bound, MAX_POINTS, lw=1.0, label="capsule bound (closest pair)")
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


_PLOTS = {
    "orientation_error": plot_orientation_error,
    "angular_velocity": plot_angular_velocity,
    "joint_positions": plot_joint_positions,
    "joint_velocities": plot_joint_velocities,
    "joint_accelerations": plot_joint_accelerations,
}


def plot_names(result: TrackingResult) -> list[str]:
    """The names of the PNG plots :func:`write_plots` writes for ``result`` (``<name>.png``)."""
    return [*_PLOTS, *(["clearance"] if result.clearance is not None else [])]


def write_plots(
    result: TrackingResult,
    out_dir: str | os.PathLike[str],
    tolerances: Tolerances | None = None,
    *,
    max_points: int | None = MAX_POINTS,
    names: Sequence[str] | None = None,
    pool: FigurePool | None = None,
) -> dict[str, Path]:
    """Write the PNG plots (``<name>.png`` for each of :func:`plot_names`, or only ``names``; the
    time-series plots on the figures of ``pool``, one per axes grid, a new pool if None)."""
    wanted = plot_names(result) if names is None else list(names)
    unknown = [n for n in wanted if n not in plot_names(result)]
    if unknown:
        raise InputError(f"unknown plot(s) {', '.join(unknown)} for this run; its plots: "
                         f"{', '.join(plot_names(result))}", item="names")  # fmt: skip
    figures = FigurePool() if pool is None else pool
    paths: dict[str, Path] = {}
    for name, make in _PLOTS.items():
        if name not in wanted:
            continue
        fig = make(result, tolerances, fig=figures, max_points=max_points)

        def write_png(fh: Any, fig: Figure = fig) -> None:
            fig.savefig(fh, format="png", **_PNG)

        paths[name] = atomic_write(Path(out_dir) / f"{name}.png", write_png, binary=True)
    if "clearance" in wanted:  # collision-aware runs
        clearance = plot_clearance(result)
        paths["clearance"] = atomic_write(Path(out_dir) / "clearance.png",
                                          lambda fh: clearance.savefig(fh, format="png", **_PNG),
                                          binary=True)  # fmt: skip
    return paths


def prepare_plots(pool: FigurePool, joints: int | None, position_tracked: bool = True,
                  stop: Callable[[], bool] | None = None) -> int:  # fmt: skip
    """Draw a made-up run's time-series plots into ``pool`` (to memory, no file), so that a run of
    ``joints`` joints (with the position tracked, or free) is then drawn on figures whose axes and
    ticks exist: what :mod:`~planner.validation.plot_worker` does while the parent tracks.

    One plot per axes grid not in the pool yet (the joint plots share theirs; ``joints=None``: the
    robot is not known yet, only the grids that do not depend on it); ``stop()`` is asked before each
    and ends the preparation when it returns True (a real job has come). Returns the plots drawn."""
    import io

    run = _template_run(joints or 1, position_tracked)
    drawn = 0
    for name, make in _PLOTS.items():
        grid = _grid(name, joints or 0, position_tracked)
        if pool.has(*grid) or (joints is None and name.startswith("joint")):
            continue
        if stop is not None and stop():
            break
        make(run, None, fig=pool).savefig(io.BytesIO(), format="png", **_PNG)
        drawn += 1
    return drawn


def _grid(name: str, joints: int, position_tracked: bool) -> tuple[int, int]:
    """The axes grid ``(rows, cols)`` of the time-series plot ``name`` (the three joint plots: any other
    name), for a run of ``joints`` joints."""
    if name == "orientation_error":
        return (3 if position_tracked else 2), 1
    if name == "angular_velocity":
        return 4, 1
    return (joints + 1) // 2, 2


def _template_run(joints: int, position_tracked: bool) -> TrackingResult:
    """A short made-up run (smooth curves, unit limits) of ``joints`` joints for :func:`prepare_plots`."""
    n, nj = 200, int(joints)
    t = np.linspace(0.0, 1.0, n)
    wave = np.sin(2.0 * np.pi * t[:, None] * (1.0 + np.arange(max(nj, 3))[None, :] / 4.0))
    q = 0.5 * wave[:, :nj]
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    small = 1e-6 * (1.5 + wave[:, 0])
    ones = np.ones(nj)
    return TrackingResult(
        t=t, q=q, v=q, rotation=eye, position=np.zeros((n, 3)), reference_rotation=eye,
        reference_position=np.zeros((n, 3)), reference_angular_velocity=wave[:, :3],
        angular_velocity=wave[:, :3], orientation_error=small, position_error=small,
        angular_velocity_error=small, manipulability=0.1 + 0.01 * wave[:, 0], solve_time=np.zeros(n),
        fallback=np.zeros(n, dtype=bool), position_lower=-ones, position_upper=ones, velocity_limit=ones,
        acceleration_limit=ones, robot_name="robot", tool_frame="tool", solver="box",
        position_mode="hold" if position_tracked else "free", dt=float(t[1] - t[0]),
        joint_names=tuple(f"joint {j + 1}" for j in range(nj)), initial_orientation_error=0.0,
        initial_position_error=0.0,
    )  # fmt: skip


def write_report(
    result: TrackingResult,
    out_dir: str | os.PathLike[str],
    tolerances: Tolerances | None = None,
    *,
    plots: bool = True,
    page: bool | None = None,
    scene: Any = None,
    extra_files: Mapping[str, str | os.PathLike[str]] | None = None,
    plot_worker: Any = None,
) -> dict[str, Path]:
    """Write the report files into ``out_dir`` (created if needed); returns ``{name: path}``.

    Names: ``"report"`` (report.json), ``"timeseries"`` (timeseries.npz), with ``plots`` one per
    PNG plot (``"orientation_error"``, ``"angular_velocity"``, ``"joint_positions"``,
    ``"joint_velocities"``, ``"joint_accelerations"``, each ``<name>.png``), and with ``page``
    (default: as ``plots``) ``"page"`` (report.html,
    :func:`planner.validation.report_page.write_report_page`: the summary, the interactive plots and,
    given ``scene`` (a :class:`planner.viz.RobotScene` with the run's replay), the robot, under one
    time cursor).

    The folder describes one run (see :func:`begin_run`): ``report.json`` is written last and lists in
    ``files`` every file of this run (``extra_files``, e.g. a scene written into the folder before,
    included) with its size and SHA-256; outputs of an earlier run that this one did not write, and
    temporary files left by an interrupted write, are removed first.

    ``plot_worker``: a :class:`planner.validation.plot_worker.PlotWorker` started earlier: the PNGs
    are drawn by that child process (the same files) while this one writes ``timeseries.npz`` and the
    page (of the work after the loop, the child's drawing is the longer part). It may have been given
    some plots already (after :func:`begin_run`, e.g. the time-series plots when the loop ended,
    so that it draws while the clearances and the scene are computed): it is asked for the others here,
    and its PNGs are kept by this function's :func:`begin_run`.
    """
    out = Path(out_dir)
    summary = result.summary(tolerances)
    worker = plot_worker if plots else None
    if worker is not None:  # the plots not asked for yet (all of them, or the clearance plot)
        worker.submit(result, out, tolerances)
        worker.end()  # the last ones: the child exits once they are drawn
    kept = [Path(p) for p in (extra_files or {}).values()] + list(worker.paths if worker else ())
    begin_run(out, keep=kept)
    paths: dict[str, Path] = {"timeseries": result.save(out)}  # with a worker: while the child draws
    if plots and worker is None:
        paths.update(write_plots(result, out, tolerances))
    page_path = None
    if plots if page is None else page:
        from planner.validation.report_page import write_report_page

        page_path = write_report_page(result, out / "report.html", tolerances, scene=scene)
    digests = None
    if worker is not None:
        # this process's files are hashed while the child still draws (the scene and the page: ~25 MB)
        own = [paths["timeseries"], page_path, *(Path(p) for p in (extra_files or {}).values())]
        digests = {p.resolve(): file_digest(p) for p in own if p is not None}
        done = worker.wait()  # (the same order of names as without a worker)
        paths = {**paths, **done}
    if page_path is not None:
        paths["page"] = page_path
    paths.update({name: Path(p) for name, p in (extra_files or {}).items()})
    paths["report"] = finish_run(out, summary, paths, digests=digests)
    return {"report": paths.pop("report"), **paths}


def begin_run(out_dir: str | os.PathLike[str], *, keep: Sequence[Path] = ()) -> None:
    """Prepare ``out_dir`` for a new run's report: create it; remove its ``report.json`` first (so an
    interrupted run leaves no report beside a mix of files), then the files the old manifest listed and
    the known output names (except ``keep``), and temporary files of interrupted atomic writes (except
    those of ``keep``'s files, which another process may be writing)."""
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
    writing = tuple(f".{p.name}." for p in keep if p.parent.resolve() == out.resolve())
    for tmp in out.glob(".*.tmp"):  # (a kept file's may be being written by another process)
        if _TEMP.fullmatch(tmp.name) and tmp.is_file() and not tmp.name.startswith(writing):
            tmp.unlink(missing_ok=True)


def file_digest(path: str | os.PathLike[str]) -> tuple[int, str]:
    """``(size in bytes, SHA-256 hex digest)`` of a file."""
    data = Path(path).read_bytes()
    return len(data), hashlib.sha256(data).hexdigest()


def finish_run(
    out_dir: str | os.PathLike[str], summary: Mapping[str, Any], paths: Mapping[str, Path], *,
    digests: Mapping[Path, tuple[int, str]] | None = None,
) -> Path:
    """Write ``report.json`` (``summary`` plus the ``files`` manifest of ``paths``), ending with a newline.

    ``digests``: :func:`file_digest` of some of the files, already taken (keyed by resolved path), e.g.
    while a child process was still writing the others."""
    out = Path(out_dir)
    files = {}
    for name, path in paths.items():
        known = None if digests is None else digests.get(Path(path).resolve())
        size, sha = known if known is not None else file_digest(path)
        rel = os.path.relpath(path, out)
        files[name] = {"path": rel, "bytes": size, "sha256": sha}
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


OUTPUT_NAMES = ("timeseries.npz", *(f"{name}.png" for name in _PLOTS), "clearance.png", "report.html",
                "scene.html", "retiming.json", "limit_usage.png")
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


def summary_rows(summary: dict[str, Any]) -> list[tuple[str, str, str]]:
    """The rows ``(quantity, value, tolerance)`` of a summary's table (terminal and report page)."""
    tol = summary.get("tolerances", {})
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
    return rows


def format_summary(summary: dict[str, Any]) -> str:
    """A plain-text table of a summary (from :meth:`TrackingResult.summary`) for the terminal."""
    head = (
        f"tracking validation: robot {summary.get('robot', '?')}, frame {summary.get('tool_frame', '?')}, "
        f"solver {summary.get('solver', '?')}, position {summary.get('position_mode', '?')}, "
        f"{summary.get('ticks', 0)} ticks of {_fmt(summary.get('dt', 0.0), 's')}"
    )
    lines = [head]
    rows = summary_rows(summary)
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
