"""The retiming report: summary figures, the limit-usage plot, the usage of a reference as timed and
the stretch factor that makes it feasible."""

from __future__ import annotations

import json

import numpy as np
import pytest

import planner
from planner.retiming.report import plot_limit_usage, retiming_summary, write_retiming_report
from planner.retiming.retime import limit_usage_of, stretch_factor
from planner.trajectories.orientation import OrientationSpline


@pytest.fixture(scope="module")
def demo(ur5):
    return planner.reference_for_robot(planner.load_waypoints("planner/data/ur5_demo.yaml"), ur5)


@pytest.fixture(scope="module")
def retimed(ur5, demo):
    return planner.retime(ur5, demo, max_angular_velocity=1.2)


def test_summary_states_before_after_and_where_each_limit_binds(retimed):
    s = retiming_summary(retimed)
    assert s["original_duration"] == 6.0 and s["duration"] == pytest.approx(retimed.duration)
    assert s["speedup"] == pytest.approx(6.0 / retimed.duration)
    assert set(s["binding_limits"]) == {"joint_acceleration", "angular_velocity"}
    peak = s["peaks"]["angular_velocity"]
    dense = retimed.sample(np.linspace(retimed.start_time, retimed.end_time, 4001))
    w = np.linalg.norm(dense.angular_velocity, axis=1) / 1.2
    assert peak["usage"] == pytest.approx(w.max(), abs=2e-3)
    assert retimed.sample(peak["time"]).angular_velocity @ retimed.sample(peak["time"]).angular_velocity == (
        pytest.approx(1.44, rel=5e-3))
    assert s["peaks"]["joint_acceleration"]["joint"] == "wrist_1_joint"
    json.dumps(s)  # JSON-ready


def test_usage_plot_and_report_files(retimed, tmp_path):
    fig = plot_limit_usage(retimed)
    usage_axes, speed_axes = fig.axes
    assert {line.get_label() for line in usage_axes.lines} >= {"joint acceleration", "angular velocity"}
    assert speed_axes.lines[1].get_ydata().max() > 2.0  # the path runs faster than the original
    paths = write_retiming_report(retimed, tmp_path)
    assert paths["limit_usage"].read_bytes()[:4] == b"\x89PNG"
    assert json.loads(paths["retiming"].read_text())["binding"] in ("joint_acceleration", "angular_velocity")


def test_usage_of_a_timed_reference_and_its_stretch(ur5, demo):
    usage = limit_usage_of(ur5, demo)
    tracked = planner.track(ur5, demo).summary()  # independent: the tracked joint velocities
    peak_v = float(usage.usage["joint_velocity"].max())
    assert peak_v == pytest.approx(tracked["velocity_limit_usage"], rel=0.01)
    assert float(usage.usage["joint_acceleration"].max()) == pytest.approx(
        tracked["acceleration_limit_usage"], rel=0.03)
    assert stretch_factor(usage) == 1.0  # the 6 s demo is slow
    R = demo.sample(np.array([0.0, 1.5])).rotation
    fast = OrientationSpline([0.0, 0.3], R)
    f = stretch_factor(limit_usage_of(ur5, fast))
    assert f > 1.0
    stretched = OrientationSpline([0.0, 0.3 * f], R)
    peak = max(float(u.max()) for u in limit_usage_of(ur5, stretched).usage.values())
    assert peak == pytest.approx(1.0, abs=1e-3)
    assert planner.track(ur5, stretched).summary()["passed"]
