"""The page's figure built the slow, validated way (plotly's ``make_subplots``, ``add_trace``,
``add_vrect``): the reference :func:`planner.validation.report_page.figure_dict` must equal, value for
value, in ``tests/test_report_page.py``. Kept here, not in the package: the page uses the dicts."""

from __future__ import annotations

from typing import Any

import numpy as np

from planner.validation.decimate import decimate, intervals
from planner.validation.report_page import _AXIS_COLORS, _JOINT_COLORS, _panels
from planner.validation.result import Tolerances, TrackingResult


def _f32(a: Any) -> np.ndarray:
    return np.asarray(a, dtype=np.float32)


def _line(fig: Any, row: int, t: np.ndarray, y: np.ndarray, max_points: int, **kw: Any) -> None:
    import plotly.graph_objects as go

    idx = decimate(y, max_points)
    custom = kw.pop("custom", None)
    if custom is not None:
        kw["customdata"] = _f32(custom[idx])
    fig.add_trace(go.Scatter(x=_f32(t[idx]), y=_f32(y[idx]), mode="lines", **kw), row=row, col=1)


def _bound(fig: Any, row: int, t: np.ndarray, y: float, name: str, first: bool) -> None:
    import plotly.graph_objects as go

    fig.add_trace(go.Scatter(x=[float(t[0]), float(t[-1])], y=[y, y], mode="lines", name=name,
                             line={"color": "red", "dash": "dash", "width": 1}, legendgroup=name,
                             showlegend=first, hoverinfo="skip"), row=row, col=1)  # fmt: skip


def _shade(fig: Any, row: int, t: np.ndarray, mask: np.ndarray) -> None:
    for a, b in intervals(t, mask):
        fig.add_vrect(x0=a, x1=max(b, a + 1e-9), fillcolor="red", opacity=0.15, line_width=0, row=row, col=1)


def _joint_rows(fig: Any, row: int, result: TrackingResult, tol: Tolerances, max_points: int) -> None:
    t, names = result.t, result.joint_names
    lo, hi = result.position_lower, result.position_upper
    span = np.where(np.isfinite(hi - lo), hi - lo, np.inf)
    scaled = (
        (2.0 * (result.q - lo) / span - 1.0, result.q, "rad"),
        (result.v / result.velocity_limit, result.v, "rad/s"),
        (result.joint_acceleration() / result.acceleration_limit, result.joint_acceleration(), "rad/s^2"),
    )
    slack = 1.0 + max(tol.limit_tolerance, 1e-9)
    for k, (frac, raw, unit) in enumerate(scaled):
        for j, name in enumerate(names):
            _line(fig, row + k, t, frac[:, j], max_points, custom=raw[:, j], name=name, legendgroup=name,
                  showlegend=k == 0, line={"width": 1.2, "color": _JOINT_COLORS[j % len(_JOINT_COLORS)]},
                  hovertemplate=f"{name}: %{{customdata:.5g}} {unit}<extra></extra>")  # fmt: skip
        for b in (-1.0, 1.0):
            _bound(fig, row + k, t, b, "limit", first=k == 0 and b < 0)
        _shade(fig, row + k, t, np.any(np.abs(frac) > slack, axis=1))


def reference_figure(result: TrackingResult, tolerances: Tolerances | None = None, *, max_points: int) -> Any:
    """The page's figure through plotly's validated objects."""
    from plotly.subplots import make_subplots

    tol = tolerances or Tolerances()
    panels = _panels(result)
    fig = make_subplots(rows=len(panels), cols=1, shared_xaxes=True, vertical_spacing=0.04,
                        subplot_titles=[p[0] for p in panels])  # fmt: skip
    t = result.t
    fig.add_shape(type="line", name="cursor", x0=float(t[0]), x1=float(t[0]), xref="x", y0=0, y1=1,
                  yref="paper", line={"color": "black", "width": 1.5})  # fmt: skip
    settled = t >= t[0] + tol.settle_time - 1e-12
    row = 1
    errors = [(result.orientation_error, tol.orientation_error_max, "attitude error")]
    if result.position_tracked:
        errors.append((result.position_error, tol.position_error_max, "position error"))
    for err, bound, name in errors:
        _line(fig, row, t, np.maximum(err, 1e-16), max_points, name=name, line={"width": 1.2})
        _bound(fig, row, t, bound, "tolerance", first=row == 1)
        _shade(fig, row, t, settled & (err > bound))
        row += 1
    for i, axis in enumerate("xyz"):
        style = {"width": 1.2, "color": _AXIS_COLORS[i]}
        _line(fig, row, t, result.angular_velocity[:, i], max_points, name=f"omega_{axis}", line=style)
        _line(fig, row, t, result.reference_angular_velocity[:, i], max_points, name=f"omega_{axis} ref",
              line={**style, "dash": "dot"})  # fmt: skip
    _line(fig, row + 1, t, result.angular_velocity_error, max_points, name="|omega - omega_ref|",
          line={"width": 1.2, "color": "#9467bd"})  # fmt: skip
    _joint_rows(fig, row + 2, result, tol, max_points)
    last = row + 5
    _line(fig, last, t, result.manipulability, max_points, name="manipulability",
          line={"width": 1.2, "color": "#2ca02c"})  # fmt: skip
    _bound(fig, last, t, tol.min_manipulability, "lower bound", first=True)
    _shade(fig, last, t, result.manipulability < tol.min_manipulability)
    for r, (_, scale) in enumerate(panels, start=1):
        fig.update_yaxes(type=scale, row=r, col=1, exponentformat="e" if scale == "log" else "none")
        fig.update_xaxes(title_text="t [s]" if r == len(panels) else None, row=r, col=1, showticklabels=True)
    fig.update_layout(height=260 * len(panels), margin={"l": 60, "r": 20, "t": 40, "b": 40},
                      hovermode="x", template="plotly_white", legend={"orientation": "h", "y": 1.01,
                                                                      "yanchor": "bottom"})  # fmt: skip
    return fig
