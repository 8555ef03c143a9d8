"""The validation report: files written atomically, plots as PNG, the terminal table."""

from __future__ import annotations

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
    assert summary == json.loads(json.dumps(result.summary(tol)))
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
    assert text.splitlines()[0].startswith("tracking validation: robot ur5, frame tool0, solver osqp")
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
