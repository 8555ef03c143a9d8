"""``python -m planner plan`` (retimed waypoint times written back) and ``validate --retime``."""

from __future__ import annotations

import json

import numpy as np
import pytest

import planner
import robots
from planner import cli
from planner.retiming.retime import limit_usage_of

DEMO = "planner/data/ur5_demo.yaml"


def run(capsys, *args):
    code = cli.main([*map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def ur5_robot():
    return robots.load("ur5")


def test_plan_writes_times_the_spline_through_which_holds_every_limit(capsys, tmp_path, ur5_robot):
    out = tmp_path / "retimed.yaml"
    code, text, err = run(capsys, "plan", DEMO, "--out", out, "--report", tmp_path / "rep")
    assert code == 0, text + err
    assert "retimed: 6 s -> 2.027 s" in text and "binding: joint_acceleration" in text
    assert "joint_acceleration: peak usage 1.00" in text and "(joint 'wrist_1_joint')" in text
    assert (tmp_path / "rep" / "retiming.json").is_file() and (tmp_path / "rep" / "limit_usage.png").is_file()
    before, after = planner.load_waypoints(DEMO), planner.load_waypoints(out)
    assert np.allclose(after.rotations, before.rotations, atol=1e-12)
    assert after.times[0] == 0.0 and 2.027 < after.times[-1] < before.times[-1]
    reference = planner.reference_for_robot(after, ur5_robot)
    usage = limit_usage_of(ur5_robot, reference)
    assert max(float(u.max()) for u in usage.usage.values()) == pytest.approx(1.0, abs=0.01)
    summary = planner.track(ur5_robot, reference).summary()
    assert summary["passed"] and summary["acceleration_limit_usage"] >= 0.97


def test_plan_exact_times_are_the_passing_times(capsys, tmp_path, ur5_robot):
    out = tmp_path / "exact.json"
    code, text, _ = run(capsys, "plan", DEMO, "--out", out, "--exact-times", "--json")
    assert code == 0
    summary = json.loads(text)
    assert summary["stretch"] == 1.0 and summary["binding"] == "joint_acceleration"
    assert summary["original_duration"] == 6.0 and summary["duration"] == pytest.approx(2.027, abs=1e-3)
    times = planner.load_waypoints(out).times
    assert times[-1] == pytest.approx(summary["duration"], rel=1e-9)
    retimed = planner.retime(ur5_robot, planner.reference_for_robot(planner.load_waypoints(DEMO), ur5_robot))
    assert np.allclose(times, retimed.times - retimed.start_time, atol=1e-9)


def test_plan_refuses_bad_limits_and_folders(capsys, tmp_path):
    code, _, err = run(capsys, "plan", DEMO, "--max-angular-velocity", "0", "--out", tmp_path / "x.yaml")
    assert code == 2 and "max_angular_velocity must be finite and positive, got 0.0" in err
    code, _, err = run(capsys, "plan", DEMO, "--out", tmp_path)
    assert code == 2 and "is a folder" in err


def test_plan_refuses_a_report_folder_that_is_a_file_before_the_work(capsys, tmp_path):
    # `--report FILE` used to end in a raw FileExistsError traceback (exit 1) after the retiming
    taken = tmp_path / "taken.json"
    taken.write_text("{}")
    code, _, err = run(capsys, "plan", DEMO, "--out", tmp_path / "x.yaml", "--report", taken)
    assert code == 2 and err.startswith(f"error: --report {taken} exists and is not a folder"), err
    assert "Traceback" not in err and not (tmp_path / "x.yaml").exists()


def test_validate_retime_reports_before_and_after(capsys, tmp_path):
    code, text, err = run(capsys, "validate", DEMO, "--retime", "--out", tmp_path / "v", "--json")
    assert code == 0, text + err
    summary = json.loads(text)
    assert summary["passed"] and summary["retiming"]["original_duration"] == 6.0
    assert summary["retiming"]["duration"] == pytest.approx(2.027, abs=1e-3)
    assert summary["acceleration_limit_usage"] >= 0.97
    for name in ("report.json", "retiming.json", "limit_usage.png"):
        assert (tmp_path / "v" / name).is_file(), name


POSE_FILE = """version: 1
robot: ur5
frame: home_tool
max_angular_velocity: 1.0
max_angular_acceleration: 2.0
max_linear_velocity: 0.25
max_linear_acceleration: 1.0
waypoints:
  - {rpy_deg: [0, 0, 0], position: [0, 0, 0]}
  - {rpy_deg: [20, 0, 0], position: [0.05, 0.0, 0.05]}
  - {rpy_deg: [0, 20, 10], position: [0.1, 0.05, 0.0]}
  - {rpy_deg: [0, 0, 0], position: [0, 0, 0]}
"""


def test_plan_never_writes_a_file_slower_than_its_own_timing_at_the_limits(capsys, tmp_path, ur5_robot):
    # an untimed file timed by allocate_times from its tool limits: the spline through the optimal law's
    # passing times, stretched to the limits, took 3.205 s against the input's own 3.203 s
    src, out = tmp_path / "pose.yaml", tmp_path / "pose.retimed.yaml"
    src.write_text(POSE_FILE)
    code, text, err = run(capsys, "plan", src, "--out", out, "--json")
    assert code == 0, text + err
    summary = json.loads(text)
    before = planner.reference_for_robot(planner.load_waypoints(src), ur5_robot)
    after = planner.reference_for_robot(planner.load_waypoints(out), ur5_robot)
    limits = {k: v for k, v in vars(planner.load_waypoints(src)).items() if k.startswith("max_")}
    own = limit_usage_of(ur5_robot, before, **limits).usage
    peak_v = max(float(u.max()) for n, u in own.items() if "velocity" in n)
    peak_a = max(float(u.max()) for n, u in own.items() if "accel" in n)
    at_limits = before.duration * max(peak_v, peak_a**0.5)  # its own timing scaled to the limits
    assert after.duration <= at_limits * (1 + 1e-9)
    assert summary["file_duration"] == pytest.approx(after.duration)
    assert summary["written_times"] in ("own times scaled", "optimal passing times")
    usage = limit_usage_of(ur5_robot, after, **limits)
    assert max(float(u.max()) for u in usage.usage.values()) <= 1.0 + 2e-3
