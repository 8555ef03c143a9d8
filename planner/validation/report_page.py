"""``report.html``: one self-contained page for a tracking run, a person's view of the report.

The page holds, with no network access needed (every script and mesh inline):

- the verdict, the reasons and the summary table (the rows of :func:`planner.format_summary`);
- interactive time-series plots (plotly, its script inline): attitude and position error against
  their tolerances (log scale), angular velocity reference vs achieved and its error, joint positions,
  velocities and accelerations as fractions of their limits (``+-1`` is the limit; hovering shows the
  value in rad, rad/s, rad/s^2), and the manipulability against its bound; intervals outside a
  tolerance or beyond a limit shaded red;
- the Meshcat replay of the run (the :class:`planner.viz.RobotScene` given as ``scene``: its
  commands and Meshcat's viewer script inline);
- one time cursor (a slider with a play button): moving it seeks the robot's replay to that time and
  moves the vertical marker through every plot; clicking a plot moves the cursor there.

Page size: each curve is decimated for display (:func:`planner.validation.decimate.decimate`, at most
``max_points`` points, default 1,200: each bucket's minimum and maximum kept) and stored as float32;
plotly's script is 4.8 MB and the UR5's meshes about 10 MB, so a 6 s run makes a page of about 16 MB.
The files beside it (``timeseries.npz``) keep every tick. The page embeds :func:`figure_dict`: the
figure as plain dicts, 0.01 s, where building it through plotly's validated objects takes 0.14-0.38 s
(the tests build it that way too and compare the JSON value for value; :func:`build_figure` hands
the dicts to plotly for users who want a ``Figure``). This module and :mod:`report` are the only
ones importing the plotting libraries (plotly here, matplotlib there).
"""

from __future__ import annotations

import html
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from planner.io.files import atomic_write
from planner.validation.decimate import decimate, intervals
from planner.validation.result import Tolerances, TrackingResult

__all__ = ["PAGE_MAX_POINTS", "build_figure", "figure_dict", "figure_text", "page_html", "write_report_page"]

PAGE_MAX_POINTS = 1200
_AXIS_COLORS = ("#d62728", "#2ca02c", "#1f77b4")
_JOINT_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")


def _f32(a: Any) -> np.ndarray:
    return np.asarray(a, dtype=np.float32)


def _panels(result: TrackingResult) -> list[tuple[str, str]]:
    rows = [("attitude error [rad]", "log")]
    if result.position_tracked:
        rows.append(("position error [m]", "log"))
    rows += [("angular velocity, world [rad/s]", "linear"), ("angular velocity error [rad/s]", "linear"),
             ("joint position / range (+-1: limit)", "linear"), ("joint velocity / limit", "linear"),
             ("joint acceleration / limit", "linear"), ("manipulability", "linear")]  # fmt: skip
    return rows


def build_figure(result: TrackingResult, tolerances: Tolerances | None = None, *,
                 max_points: int = PAGE_MAX_POINTS) -> Any:  # fmt: skip
    """The page's figure as a plotly ``Figure``: :func:`figure_dict` handed to ``go.Figure``, which
    validates every property (one column of panels sharing the time axis, see the module doc).

    ``layout.shapes[0]`` is the time cursor (named ``"cursor"``, at ``t[0]``)."""
    import base64

    import plotly.graph_objects as go

    spec = figure_dict(result, tolerances, max_points=max_points)
    for trace in spec["data"]:  # the typed-array specs back to float32 arrays, as a user reads them
        for key, value in trace.items():
            if isinstance(value, dict) and value.keys() == {"dtype", "bdata"}:
                trace[key] = np.frombuffer(base64.b64decode(value["bdata"]), dtype=np.float32)
    return go.Figure(spec)


# --- the figure as plain JSON-ready dicts ---
#
# Built through plotly's validated objects (make_subplots, add_trace, ...) the figure takes 0.14 s,
# 0.38 s for the first one in a process (validators and the template loaded). figure_dict writes the
# same figure (tested against that build: the same JSON, value for value) as dicts: the subplot grid
# of ``make_subplots(rows=n, cols=1, shared_xaxes=True, vertical_spacing=0.04, subplot_titles=...)``
# with plotly's own arithmetic, the ``plotly_white`` template read from plotly's package data, arrays
# as plotly.js typed arrays.

_SPACING = 0.04


def _typed(a: Any) -> dict[str, str]:
    """A float32 array as plotly.js's typed-array spec (what plotly's ``to_json`` writes)."""
    import base64

    raw = np.ascontiguousarray(a, dtype=np.float32)
    return {"dtype": "f4", "bdata": base64.b64encode(raw.tobytes()).decode("ascii")}


def _ref(row: int) -> str:
    return "" if row == 1 else str(row)


class _Spec:
    """Collects the traces and shapes of :func:`figure_dict` (a line, a bound, the shaded intervals)."""

    def __init__(self) -> None:
        self.data: list[dict[str, Any]] = []
        self.shapes: list[dict[str, Any]] = []

    def line(self, row: int, t: np.ndarray, y: np.ndarray, max_points: int, **kw: Any) -> None:
        idx = decimate(y, max_points)
        custom = kw.pop("custom", None)
        trace = {"mode": "lines", **kw, "x": _typed(t[idx]), "y": _typed(y[idx])}
        if custom is not None:
            trace["customdata"] = _typed(custom[idx])
        self.data.append({**trace, "type": "scatter", "xaxis": f"x{_ref(row)}", "yaxis": f"y{_ref(row)}"})

    def bound(self, row: int, t: np.ndarray, y: float, name: str, first: bool) -> None:
        self.data.append({"x": [float(t[0]), float(t[-1])], "y": [y, y], "mode": "lines", "name": name,
                          "line": {"color": "red", "dash": "dash", "width": 1}, "legendgroup": name,
                          "showlegend": first, "hoverinfo": "skip", "type": "scatter",
                          "xaxis": f"x{_ref(row)}", "yaxis": f"y{_ref(row)}"})  # fmt: skip

    def shade(self, row: int, t: np.ndarray, mask: np.ndarray) -> None:
        for a, b in intervals(t, mask):
            self.shapes.append({"fillcolor": "red", "line": {"width": 0}, "opacity": 0.15, "type": "rect",
                                "x0": a, "x1": max(b, a + 1e-9), "xref": f"x{_ref(row)}", "y0": 0, "y1": 1,
                                "yref": f"y{_ref(row)} domain"})  # fmt: skip


def _grid(titles: list[str]) -> dict[str, Any]:
    """The axes and title annotations of plotly's ``make_subplots`` for one column of ``len(titles)``
    rows sharing the x axis (start cell top-left), with its arithmetic, so the floats are the same."""
    n = len(titles)
    heights = [(1.0 - _SPACING * (n - 1)) / n] * n
    grid_y = [sum(heights[:k]) + k * _SPACING for k in range(n)[::-1]]  # row_dir -1: top row first
    layout: dict[str, Any] = {}
    annotations = []
    for r in range(n):
        y_s, y_e = grid_y[r], grid_y[r] + heights[-1 - r]
        y_s, y_e = (min(max(v, 0.0), 1.0) for v in (y_s, y_e))  # plotly clamps within 0.01
        k = _ref(r + 1)
        layout[f"xaxis{k}"] = {"anchor": f"y{k}", "domain": [0.0, 1.0]}
        layout[f"yaxis{k}"] = {"anchor": f"x{k}", "domain": [y_s, y_e]}
        if r < n - 1:
            layout[f"xaxis{k}"]["matches"] = f"x{n}"
        annotations.append({"font": {"size": 16}, "showarrow": False, "text": titles[r], "x": 0.5,
                            "xanchor": "center", "xref": "paper", "y": y_e, "yanchor": "bottom",
                            "yref": "paper"})  # fmt: skip
    layout["annotations"] = annotations
    return layout


def _template() -> dict[str, Any]:
    from importlib import resources

    text = (resources.files("plotly") / "package_data" / "templates" / "plotly_white.json").read_text()
    return dict(json.loads(text))


def figure_dict(result: TrackingResult, tolerances: Tolerances | None = None, *,
                max_points: int = PAGE_MAX_POINTS) -> dict[str, Any]:  # fmt: skip
    """The page's figure as a JSON-ready dict (``{"data": [...], "layout": {...}}``, arrays as plotly.js
    typed arrays), built without plotly's validation: what the page embeds. ``layout.shapes[0]`` is
    the time cursor (named ``"cursor"``, at ``t[0]``)."""
    tol = tolerances or Tolerances()
    panels = _panels(result)
    spec = _Spec()
    t = result.t
    spec.shapes.append({"line": {"color": "black", "width": 1.5}, "name": "cursor", "type": "line",
                        "x0": float(t[0]), "x1": float(t[0]), "xref": "x", "y0": 0, "y1": 1,
                        "yref": "paper"})  # fmt: skip
    settled = t >= t[0] + tol.settle_time - 1e-12
    row = 1
    errors = [(result.orientation_error, tol.orientation_error_max, "attitude error")]
    if result.position_tracked:
        errors.append((result.position_error, tol.position_error_max, "position error"))
    for err, bound, name in errors:
        spec.line(row, t, np.maximum(err, 1e-16), max_points, name=name, line={"width": 1.2})
        spec.bound(row, t, bound, "tolerance", first=row == 1)
        spec.shade(row, t, settled & (err > bound))
        row += 1
    for i, axis in enumerate("xyz"):
        style = {"width": 1.2, "color": _AXIS_COLORS[i]}
        spec.line(row, t, result.angular_velocity[:, i], max_points, name=f"omega_{axis}", line=style)
        spec.line(row, t, result.reference_angular_velocity[:, i], max_points, name=f"omega_{axis} ref",
                  line={**style, "dash": "dot"})  # fmt: skip
    spec.line(row + 1, t, result.angular_velocity_error, max_points, name="|omega - omega_ref|",
              line={"width": 1.2, "color": "#9467bd"})  # fmt: skip
    _joint_spec(spec, row + 2, result, tol, max_points)
    last = row + 5
    spec.line(last, t, result.manipulability, max_points, name="manipulability",
              line={"width": 1.2, "color": "#2ca02c"})  # fmt: skip
    spec.bound(last, t, tol.min_manipulability, "lower bound", first=True)
    spec.shade(last, t, result.manipulability < tol.min_manipulability)
    layout = _grid([p[0] for p in panels])
    for r, (_, scale) in enumerate(panels, start=1):
        layout[f"yaxis{_ref(r)}"].update(type=scale, exponentformat="e" if scale == "log" else "none")
        layout[f"xaxis{_ref(r)}"]["showticklabels"] = True
    layout[f"xaxis{_ref(len(panels))}"]["title"] = {"text": "t [s]"}
    layout.update(shapes=spec.shapes, template=_template(), height=260 * len(panels),
                  margin={"l": 60, "r": 20, "t": 40, "b": 40}, hovermode="x",
                  legend={"orientation": "h", "y": 1.01, "yanchor": "bottom"})  # fmt: skip
    return {"data": spec.data, "layout": layout}


def _finite_or_none(value: Any) -> Any:
    """Non-finite floats as None (JSON null), recursively, as plotly's encoder writes them."""
    if isinstance(value, float):
        return value if np.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite_or_none(v) for v in value]
    return value


def figure_text(spec: dict[str, Any]) -> str:
    """:func:`figure_dict`'s figure as JSON the way plotly's ``to_json`` writes it: no whitespace,
    non-finite numbers as null, and ``<``, ``>``, ``/`` escaped, so that no string of the figure (a
    joint name, a robot name) can close the page's ``<script>``."""
    text = json.dumps(_finite_or_none(spec), separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("/", "\\u002f")


def _joint_spec(spec: _Spec, row: int, result: TrackingResult, tol: Tolerances, max_points: int) -> None:
    """The three joint panels (position, velocity, acceleration as fractions of their limits, hover in
    rad, rad/s, rad/s^2) from ``row`` on, the limits at +-1 and the intervals beyond them shaded."""
    t, names = result.t, result.joint_names
    lo, hi = result.position_lower, result.position_upper
    span = np.where(np.isfinite(hi - lo), hi - lo, np.inf)
    accel = result.joint_acceleration()
    scaled = ((2.0 * (result.q - lo) / span - 1.0, result.q, "rad"),
              (result.v / result.velocity_limit, result.v, "rad/s"),
              (accel / result.acceleration_limit, accel, "rad/s^2"))  # fmt: skip
    slack = 1.0 + max(tol.limit_tolerance, 1e-9)
    for k, (frac, raw, unit) in enumerate(scaled):
        for j, name in enumerate(names):
            spec.line(row + k, t, frac[:, j], max_points, custom=raw[:, j], name=name, legendgroup=name,
                      showlegend=k == 0, line={"width": 1.2, "color": _JOINT_COLORS[j % len(_JOINT_COLORS)]},
                      hovertemplate=f"{name}: %{{customdata:.5g}} {unit}<extra></extra>")  # fmt: skip
        for b in (-1.0, 1.0):
            spec.bound(row + k, t, b, "limit", first=k == 0 and b < 0)
        spec.shade(row + k, t, np.any(np.abs(frac) > slack, axis=1))


_STYLE = """
body { font-family: system-ui, sans-serif; margin: 0; color: #222; }
header { padding: 10px 16px; border-bottom: 1px solid #ddd; }
h1 { font-size: 20px; margin: 0 0 4px 0; }
.passed { color: #1a7f37; font-weight: bold; } .failed { color: #c62828; font-weight: bold; }
#summary { display: flex; gap: 24px; padding: 8px 16px; flex-wrap: wrap; }
table { border-collapse: collapse; font-size: 13px; }
td, th { padding: 2px 10px; border-bottom: 1px solid #eee; text-align: left; }
#cursor-bar { position: sticky; top: 0; z-index: 10; background: #fafafa; padding: 6px 16px;
              border-bottom: 1px solid #ddd; display: flex; gap: 12px; align-items: center; }
#cursor { flex: 1; }
#main { display: flex; gap: 8px; padding: 8px; align-items: flex-start; }
#robot-pane { position: sticky; top: 48px; width: 42%; height: 520px; flex: none; border: 1px solid #ddd;
              overflow: hidden; }
#plots { flex: 1; min-width: 0; }
.note { font-size: 12px; color: #666; padding: 0 16px 12px 16px; }
"""

_CURSOR_JS = """
(function () {
  const t0 = __T0__, t1 = __T1__;
  const slider = document.getElementById("cursor"), label = document.getElementById("cursor-time");
  const plots = document.getElementById("plots"), play = document.getElementById("play");
  function seekRobot(t) {
    if (typeof viewer === "undefined" || viewer.animator.actions.length === 0) return false;
    viewer.animator.play(); viewer.animator.pause();
    viewer.animator.seek(t - t0); viewer.set_dirty();
    return true;
  }
  function setTime(t) {
    t = Math.min(t1, Math.max(t0, t));
    slider.value = t; label.textContent = t.toFixed(3);
    const shapes = plots.layout.shapes;
    const k = shapes.findIndex(s => s.name === "cursor");
    const update = {}; update[`shapes[${k}].x0`] = t; update[`shapes[${k}].x1`] = t;
    Plotly.relayout(plots, update);
    seekRobot(t);
  }
  window.reportCursor = { setTime: setTime, t0: t0, t1: t1 };
  slider.addEventListener("input", () => setTime(parseFloat(slider.value)));
  plots.on("plotly_click", ev => { if (ev.points.length) setTime(ev.points[0].x); });
  let playing = null;
  play.addEventListener("click", () => {
    if (playing !== null) {
      cancelAnimationFrame(playing); playing = null; play.textContent = "play"; return;
    }
    play.textContent = "pause";
    let last = performance.now();
    if (parseFloat(slider.value) >= t1) setTime(t0);
    const step = now => {
      const t = parseFloat(slider.value) + (now - last) / 1000; last = now;
      setTime(t);
      if (t >= t1) { playing = null; play.textContent = "play"; return; }
      playing = requestAnimationFrame(step);
    };
    playing = requestAnimationFrame(step);
  });
  // the replay's commands load asynchronously: once the animation is there, hold it at the cursor
  const wait = setInterval(() => { if (seekRobot(parseFloat(slider.value))) clearInterval(wait); }, 100);
})();
"""


def _summary_html(summary: dict[str, Any]) -> str:
    from planner.validation.report import summary_rows

    cell = "<td>{}</td>"
    rows = "".join("<tr>" + "".join(cell.format(html.escape(x)) for x in row) + "</tr>"
                   for row in summary_rows(summary))  # fmt: skip
    reasons = "".join(f"<li>{html.escape(r)}</li>" for r in summary.get("reasons", []))
    table = f"<table><tr><th>quantity</th><th>value</th><th>tolerance</th></tr>{rows}</table>"
    return table + (f"<div><b>reasons</b><ul id='reasons'>{reasons}</ul></div>" if reasons else "")


def page_html(result: TrackingResult, tolerances: Tolerances | None = None, *, scene: Any = None,
              max_points: int = PAGE_MAX_POINTS) -> str:  # fmt: skip
    """The page as one HTML string (see the module docstring); ``scene``: a RobotScene, or None."""
    from plotly.offline import get_plotlyjs

    summary = result.summary(tolerances)
    figure = figure_text(figure_dict(result, tolerances, max_points=max_points))
    t0, t1 = float(result.t[0]), float(result.t[-1])
    verdict = "PASSED" if summary["passed"] else "FAILED"
    title = f"tracking report: robot {result.robot_name}, frame {result.tool_frame}"
    step = max(result.dt, (t1 - t0) / 2000.0) if t1 > t0 else 1.0
    if scene is not None:
        robot_js = (scene.recorder.viewer_js() + "\n</script><script>\n"
                    'var viewer = new MeshCat.Viewer(document.getElementById("robot-pane"));\n'
                    'const pane = document.getElementById("robot-pane");\n'
                    "const fit = () => viewer.set_3d_pane_size(pane.clientWidth, pane.clientHeight);\n"
                    'window.addEventListener("resize", fit); requestAnimationFrame(fit); fit();\n'
                    + scene.recorder.commands_js())  # fmt: skip
        robot_note = "the robot replay (Meshcat: drag to orbit, scroll to zoom)"
    else:
        robot_js = 'document.getElementById("robot-pane").textContent = "no robot scene in this report";'
        robot_note = "no robot scene (write_report(..., scene=RobotScene) adds it; the CLI does)"
    note = (f"Plots: each curve drawn with at most {max_points} points (every bucket of consecutive ticks "
            f"by its minimum and maximum, so peaks stay); the run has {len(result)} ticks of "
            f"{result.dt:g} s, all of them in timeseries.npz. Left: {robot_note}. Red bands: outside a "
            "tolerance or beyond a limit. Click a plot or move the slider to set the time.")  # fmt: skip
    cursor_js = _CURSOR_JS.replace("__T0__", repr(t0)).replace("__T1__", repr(t1))
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{html.escape(title)}</title><style>{_STYLE}</style></head>
<body>
<header><h1>{html.escape(title)}</h1>
<div>solver {html.escape(result.solver)}, position {html.escape(result.position_mode)}, {len(result)} ticks of
{result.dt:g} s, {result.duration:.3g} s: <span id="verdict" class="{verdict.lower()}">{verdict}</span></div>
</header>
<section id="summary">{_summary_html(summary)}</section>
<div id="cursor-bar"><button id="play">play</button><span>t = <span id="cursor-time">{t0:.3f}</span> s</span>
<input type="range" id="cursor" min="{t0!r}" max="{t1!r}" step="{step!r}" value="{t0!r}"></div>
<div id="main"><div id="robot-pane"></div><div id="plots"></div></div>
<p class="note">{html.escape(note)}</p>
<script>{get_plotlyjs()}</script>
<script>
const figure = {figure};
Plotly.newPlot("plots", figure.data, figure.layout, {{responsive: true, displaylogo: false}});
</script>
<script>
{robot_js}
</script>
<script>{cursor_js}</script>
</body></html>
"""


def write_report_page(result: TrackingResult, path: str | os.PathLike[str],
                      tolerances: Tolerances | None = None, *, scene: Any = None,
                      max_points: int = PAGE_MAX_POINTS) -> Path:  # fmt: skip
    """Write :func:`page_html` to ``path`` (atomically) and return the path."""
    return atomic_write(path, page_html(result, tolerances, scene=scene, max_points=max_points))

