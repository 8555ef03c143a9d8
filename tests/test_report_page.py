"""report.html without a browser: self-contained, the figure's traces decimated but true to the run,
the cursor and the failing bands in place; the optional libraries are imported only where used."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
from _plotly_reference import reference_figure

import planner
from planner.validation.decimate import decimate
from planner.validation.report_page import build_figure, figure_dict, figure_text, page_html


@pytest.fixture(scope="module")
def run(ur5):
    R0, _ = planner.DifferentialIK(ur5).tool_pose(ur5.q_home)
    rotations = np.array([R0, pin.exp3(np.array([0.2, -0.1, 0.2])) @ R0, R0])
    return planner.track(ur5, planner.OrientationSpline([0.0, 1.5, 3.0], rotations))


def test_page_is_self_contained_and_says_how_it_decimates(run):
    page = page_html(run)
    markup = re.sub(r"<script>.*?</script>", "", page, flags=re.S)  # the page's own tags, scripts aside
    assert "<script" not in markup and "<link" not in markup and "http" not in markup
    assert page.count("<script>") == 4  # plotly, the figure, the robot, the cursor: all inline
    assert "Plotly.newPlot" in page and 'id="cursor"' in page
    assert "at most 1200 points" in page and f"{len(run)} ticks" in page
    assert "no robot scene" in page  # none given: said, not hidden
    assert '<span id="verdict" class="passed">PASSED</span>' in page


def test_traces_are_decimated_and_true_to_the_run(run):
    fig = build_figure(run, max_points=500)
    assert fig.layout.shapes[0].name == "cursor" and fig.layout.shapes[0].x0 == run.t[0]
    by_name = {tr.name: tr for tr in fig.data}
    for tr in fig.data:
        assert len(tr.x) <= 502
    att = by_name["attitude error"]
    idx = decimate(np.maximum(run.orientation_error, 1e-16), 500)
    np.testing.assert_array_equal(att.x, run.t[idx].astype(np.float32))
    np.testing.assert_array_equal(att.y, np.maximum(run.orientation_error, 1e-16)[idx].astype(np.float32))
    # joint velocity as a fraction of its limit, with the raw value on hover
    j = 3
    name = run.joint_names[j]
    frac = next(tr for tr in fig.data if tr.name == name and "rad/s<" in (tr.hovertemplate or ""))
    raw = np.asarray(frac.customdata, dtype=float)
    y = np.asarray(frac.y, dtype=float)
    np.testing.assert_allclose(y, raw / run.velocity_limit[j], rtol=1e-6, atol=1e-7)


def test_failing_bands_mark_the_ticks_beyond_the_tolerance(run):
    bound = float(np.median(run.orientation_error))
    fig = build_figure(run, planner.Tolerances(orientation_error_max=bound))
    bands = [s for s in fig.layout.shapes[1:] if s.type == "rect"]
    over = run.t[run.orientation_error > bound]
    assert bands
    assert min(b.x0 for b in bands) == pytest.approx(over.min())
    assert max(b.x1 for b in bands) == pytest.approx(over.max(), abs=1e-8)
    assert not [s for s in build_figure(run).layout.shapes[1:] if s.type == "rect"]


def test_a_one_tick_run_still_makes_a_page(run):
    one = dataclasses.replace(run, **{f.name: getattr(run, f.name)[:1] for f in dataclasses.fields(run)
                                      if isinstance(getattr(run, f.name), np.ndarray)
                                      and f.name not in ("position_lower", "position_upper", "velocity_limit",
                                                         "acceleration_limit")})  # fmt: skip
    assert 'step="1.0"' in page_html(one)


def test_import_planner_loads_neither_plotly_nor_rosbags():
    code = ("import sys, planner, planner.io.exports, planner.validation.report, planner.validation.result;"
            "print(sorted(m for m in ('plotly', 'rosbags') if m in sys.modules))")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("position", ["hold", "free"])
def test_the_page_figure_is_plotlys_figure_value_for_value(ur5, run, position):
    """figure_dict (plain dicts, what the page embeds) against the figure built through plotly's
    validated objects (make_subplots, add_trace, add_vrect: tests/_plotly_reference.py):
    the same JSON, with and without the position panel and with failing bands in three panels."""
    one = run if position == "hold" else planner.track(ur5, _spline(ur5), position="free", duration=1.0)
    assert one.position_tracked == (position == "hold")
    tight = planner.Tolerances(orientation_error_max=float(np.median(one.orientation_error)),
                               min_manipulability=float(np.median(one.manipulability)))  # fmt: skip
    for tol, points in ((None, 1200), (tight, 300)):
        ours = json.loads(figure_text(figure_dict(one, tol, max_points=points)))
        assert ours == json.loads(reference_figure(one, tol, max_points=points).to_json())
        assert ours == json.loads(build_figure(one, tol, max_points=points).to_json())  # plotly accepts it
    assert sum(s["type"] == "rect" for s in ours["layout"]["shapes"]) >= 2


def test_figure_text_cannot_close_the_script():
    text = figure_text({"data": [{"name": "</script><b>", "x": [1.0, float("inf")]}], "layout": {}})
    assert "</" not in text and "<" not in text
    assert json.loads(text) == {"data": [{"name": "</script><b>", "x": [1.0, None]}], "layout": {}}


def _spline(ur5):
    R0, _ = planner.DifferentialIK(ur5).tool_pose(ur5.q_home)
    rotations = np.array([R0, pin.exp3(np.array([0.2, -0.1, 0.2])) @ R0, R0])
    return planner.OrientationSpline([0.0, 1.5, 3.0], rotations)
