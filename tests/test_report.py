"""The validation report: files written atomically, plots as PNG, the terminal table."""

from __future__ import annotations

import dataclasses
import json

import matplotlib
import numpy as np
import pinocchio as pin
import pytest

from planner.ik import DifferentialIK
from planner.trajectories.orientation import OrientationSpline
from planner.validation.report import format_summary, write_report
from planner.validation.result import Tolerances, TrackingResult
from planner.validation.tracking import track

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def result(ur5):
    R0, _ = DifferentialIK(ur5).tool_pose(ur5.q_home)
    spline = OrientationSpline([0.0, 0.4], np.array([R0, pin.exp3(np.array([0.1, 0.0, 0.1])) @ R0]))
    return track(ur5, spline)


def test_the_backend_is_agg():
    from planner.validation.report import _figure

    _figure()  # matplotlib is set up at the first figure, not when the module is imported
    assert matplotlib.get_backend().lower() == "agg"


def test_write_report_writes_every_file(result, tmp_path):
    paths = write_report(result, tmp_path / "out")
    names = {"report", "timeseries", "orientation_error", "angular_velocity", "joint_positions",
             "joint_velocities", "joint_accelerations", "page"}  # fmt: skip
    assert set(paths) == names
    assert paths["report"].name == "report.json" and paths["timeseries"].name == "timeseries.npz"
    assert paths["page"].name == "report.html"
    for name in names - {"report", "timeseries", "page"}:
        assert paths[name].suffix == ".png"
        assert paths[name].read_bytes()[:8] == PNG_MAGIC
        assert paths[name].stat().st_size > 10_000  # a real plot, not an empty canvas
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == sorted(p.name for p in paths.values())


def test_report_json_is_the_summary(result, tmp_path):
    tol = Tolerances(orientation_error_max=1e-12)
    paths = write_report(result, tmp_path, tol, plots=False, page=False)
    assert set(paths) == {"report", "timeseries"}
    summary = json.loads(paths["report"].read_text())
    files = summary.pop("files")
    assert summary == json.loads(json.dumps(result.summary(tol)))
    assert set(files) == set(paths) - {"report"}
    assert summary["passed"] is False and summary["tolerances"]["orientation_error_max"] == 1e-12
    back = TrackingResult.load(tmp_path)
    np.testing.assert_array_equal(back.q, result.q)


def test_rewriting_replaces_the_files_and_leaves_no_temporaries(result, tmp_path):
    (tmp_path / "report.json").write_text("stale")
    write_report(result, tmp_path, plots=False, page=False)
    write_report(result, tmp_path, plots=False, page=False)
    assert json.loads((tmp_path / "report.json").read_text())["ticks"] == len(result)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_format_summary_passed(result):
    text = format_summary(result.summary())
    assert text.splitlines()[0].startswith("tracking validation: robot ur5, frame tool0, solver box")
    assert "orientation error max" in text and "<= 0.005 rad" in text
    assert "joint acceleration limits   ok" in text
    assert text.splitlines()[-1] == "result: PASSED"


def test_format_summary_failed_lists_the_reasons(result):
    summary = result.summary(Tolerances(orientation_error_rms=1e-12))
    lines = format_summary(summary).splitlines()
    i = lines.index("result: FAILED")
    assert lines[i + 1].startswith("  - orientation error RMS")


def test_format_summary_says_when_the_position_is_free(ur5):
    R0, _ = DifferentialIK(ur5).tool_pose(ur5.q_home)
    spline = OrientationSpline([0.0, 0.2], np.array([R0, pin.exp3(np.array([0.0, 0.1, 0.0])) @ R0]))
    text = format_summary(track(ur5, spline, position="free").summary())
    assert "position free" in text and "not checked (position free)" in text


def test_every_png_panel_has_axis_labels_and_the_limits_a_legend(result):
    from planner.validation.report import _PLOTS

    for name, make in _PLOTS.items():
        fig = make(result)
        axes = [ax for ax in fig.axes if ax.get_visible()]
        assert axes, name
        for ax in axes:
            assert ax.get_ylabel(), (name, ax.get_title())
        assert any(ax.get_xlabel() == "t [s]" for ax in axes), name
        labels = [t.get_text() for leg in [*fig.legends, *(ax.get_legend() for ax in axes)] if leg
                  for t in leg.get_texts()]  # fmt: skip
        if name.startswith("joint_"):
            assert "limits" in labels, name
        elif name == "orientation_error":
            assert any(lab.startswith("tolerance") for lab in labels)


@pytest.mark.parametrize("joints", [1, 5, 6, 7])
def test_the_time_axis_is_under_the_lowest_panel_of_every_column(joints):
    """Panels of a column share their time axis: its tick labels and "t [s]" appear once, under the
    lowest visible panel of each column, also when an odd joint count ends column 2 a row higher."""
    from planner.validation.report import _PLOTS, FigurePool, _template_run

    pool = FigurePool()
    for other, position_tracked in ((joints + 1, True), (joints, False), (joints, True)):  # reused axes
        run = _template_run(other, position_tracked)
        for name, make in _PLOTS.items():
            fig = make(run, fig=pool)
            visible = [ax for ax in fig.axes if ax.get_visible()]
            for ax in visible:
                box = ax.get_position()
                below = [o for o in visible if o is not ax and abs(o.get_position().x0 - box.x0) < 1e-9
                         and o.get_position().y0 < box.y0]  # fmt: skip
                shown = ax.xaxis.get_tick_params(which="major")["labelbottom"]
                assert shown == (not below), (name, other, ax.get_title(), ax.get_ylabel())
                assert ax.get_xlabel() == ("" if below else "t [s]"), (name, other, ax.get_ylabel())


def test_failing_interval_is_shaded_where_the_error_exceeds_the_tolerance(result):
    from matplotlib.patches import Rectangle  # axvspan draws a Rectangle (matplotlib >= 3.9)

    from planner.validation.report import plot_orientation_error

    bound = float(np.median(result.orientation_error))
    fig = plot_orientation_error(result, Tolerances(orientation_error_max=bound))
    ax = fig.axes[0]
    spans = [p for p in ax.patches if isinstance(p, Rectangle)]
    assert spans and any(lab.get_text() == "outside tolerance" for lab in ax.get_legend().get_texts())
    over = result.t[result.orientation_error > bound]
    lo = min(p.get_x() for p in spans)
    hi = max(p.get_x() + p.get_width() for p in spans)
    assert lo == pytest.approx(over.min()) and hi == pytest.approx(over.max(), abs=1e-8)
    clean = plot_orientation_error(result)  # within the default tolerance: nothing shaded
    assert not [p for p in clean.axes[0].patches if isinstance(p, Rectangle)]


def test_one_figure_per_axes_grid_is_made_and_reused(result, tmp_path, monkeypatch):
    """The five plots have three grids (the joint plots share one): three figures, none made again
    for a second run drawn with the same pool."""
    import planner.validation.report as report

    made = []
    original = report._figure  # every figure of the module is made there (matplotlib imported lazily)

    def counting(*args, **kwargs):
        made.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(report, "_figure", counting)
    pool = report.FigurePool()
    paths = report.write_plots(result, tmp_path, pool=pool)
    assert len(paths) == 5 and len(made) == 3
    report.write_plots(result, tmp_path / "again", pool=pool)
    assert len(made) == 3


def _png(fig) -> bytes:
    import io

    from planner.validation.report import _PNG

    buf = io.BytesIO()
    fig.savefig(buf, format="png", **_PNG)
    return buf.getvalue()


def _other_run(result, seed: int, scale: float):
    """``result`` with other curves (seeded): other ranges, so other ticks and limits on a reused figure."""
    rng = np.random.default_rng(seed)
    n, nv = result.v.shape
    walk = np.cumsum(rng.normal(size=(n, nv)), axis=0) * scale / np.sqrt(n)
    error = result.orientation_error * 10.0 ** rng.uniform(-3, 3)
    error[: rng.integers(1, n // 4)] = 0.0  # exact zeros (a run that starts on the reference): 1e-16
    return dataclasses.replace(
        result, q=result.q + walk, v=result.v * (1.0 + scale) + walk, orientation_error=error,
        position_error=np.abs(walk[:, 0]) * 1e-3,
        angular_velocity=result.angular_velocity * (1.0 + scale),
        manipulability=result.manipulability * (1.0 + 0.5 * scale),
    )  # fmt: skip


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_reused_figure_draws_the_image_of_a_new_one(result, seed):
    """Drawn after other runs on the same pool (a prepared one, then a real one), each plot is the
    image of the same plot on a new figure, byte for byte."""
    from planner.validation.report import _PLOTS, FigurePool, prepare_plots

    pool = FigurePool()
    prepare_plots(pool, result.v.shape[1], result.position_tracked)
    for make in _PLOTS.values():
        make(_other_run(result, seed + 10, 3.0), fig=pool)
    run = _other_run(result, seed, 0.5)
    for name, make in _PLOTS.items():
        assert _png(make(run, fig=pool)) == _png(make(run)), name


def test_prepare_plots_draws_one_plot_per_grid_and_stops_when_asked():
    from planner.validation.report import FigurePool, prepare_plots

    pool = FigurePool()
    assert prepare_plots(pool, 7, False) == 3
    assert sorted(pool._figures) == [(2, 1), (4, 1), (4, 2)]
    assert prepare_plots(pool, 7, False) == 0  # every grid made already
    early = FigurePool()
    assert prepare_plots(early, None) == 2 and sorted(early._figures) == [(3, 1), (4, 1)]  # robot unknown
    assert prepare_plots(early, 6) == 1 and early.has(3, 2)  # then only its joint grid
    asked: list[int] = []

    def second_time() -> bool:  # a real job arrives after the first plot
        asked.append(1)
        return len(asked) > 1

    assert prepare_plots(FigurePool(), 6, True, stop=second_time) == 1


def test_a_reused_joint_grid_shows_only_the_current_plot(result):
    from planner.validation.report import plot_joint_accelerations, plot_joint_positions

    fig = plot_joint_positions(result)
    again = plot_joint_accelerations(result, fig=fig)
    assert again is fig and len(fig.legends) == 1
    acc = result.joint_acceleration()
    for j, ax in enumerate(fig.axes[: result.v.shape[1]]):
        assert len(ax.lines) == 3 and ax.get_ylabel() == "a [rad/s^2]"  # the curve and its two limits
        ymin, ymax = ax.get_ylim()
        assert ymin <= acc[:, j].min() and ymax >= acc[:, j].max()
        assert result.acceleration_limit[j] <= ymax <= 1.11 * result.acceleration_limit[j]  # not q's range
