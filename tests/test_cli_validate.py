"""``python -m planner validate``: end to end on a small file, exit codes, bad input, progress bar."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from planner import cli
from planner.cli import validate

SMALL = """\
version: 1
robot: ur5
frame: home_tool
waypoints:
  - time: 0.0
    rpy_deg: [0, 0, 0]
  - time: 0.3
    rpy_deg: [5, 0, 0]
  - time: 0.6
    rpy_deg: [0, 5, 5]
"""


@pytest.fixture
def small(tmp_path):
    path = tmp_path / "small.yaml"
    path.write_text(SMALL)
    return path


def run(capsys, *args):
    code = cli.main(["validate", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def test_small_file_end_to_end(capsys, small, tmp_path):
    out_dir = tmp_path / "report"
    code, out, err = run(capsys, small, "--robot", "ur5", "--out", out_dir)
    assert code == 0, out + err
    assert "tracking validation: robot ur5, frame tool0, solver box, position hold, 601 ticks" in out
    assert "result: PASSED" in out
    for name in ("report.json", "timeseries.npz", "orientation_error.png", "angular_velocity.png",
                 "joint_positions.png", "joint_velocities.png", "joint_accelerations.png",
                 "report.html"):  # fmt: skip
        assert (out_dir / name).is_file(), name
        assert str(out_dir / name) in out
    assert json.loads((out_dir / "report.json").read_text())["passed"] is True
    assert err == ""  # not a terminal: no progress bar


def test_positions_relative_to_the_home_tool_pose_are_followed(capsys, tmp_path):
    path = tmp_path / "pose.yaml"
    text = SMALL
    pairs = (("[0, 0, 0]", "[0, 0, 0]"), ("[5, 0, 0]", "[0.02, 0, 0]"), ("[0, 5, 5]", "[0, 0.02, 0]"))
    for rpy, position in pairs:
        text = text.replace(f"rpy_deg: {rpy}", f"rpy_deg: {rpy}\n    position: {position}")
    path.write_text(text)
    code, out, _ = run(capsys, path, "--out", tmp_path, "--no-plots", "--json")
    summary = json.loads(out)
    assert code == 0 and summary["position_mode"] == "follow"
    assert summary["initial_position_error"] < 1e-9  # the first waypoint is the home tool pose


def test_failing_validation_exits_1(capsys, small, tmp_path):
    code, out, _ = run(capsys, small, "--out", tmp_path, "--tol-orientation-max", "1e-12", "--no-plots")
    assert code == 1
    assert "result: FAILED" in out and "orientation error max" in out
    assert not (tmp_path / "orientation_error.png").exists()


def test_json_output_and_options(capsys, small, tmp_path):
    options = ["--rate", "500", "--latency", "1", "--noise", "1e-6", "--solver", "daqp", "--position", "free"]
    code, out, _ = run(capsys, small, "--out", tmp_path, "--no-plots", "--json", *options)
    assert code == 0
    summary = json.loads(out)
    assert summary["dt"] == pytest.approx(0.002) and summary["ticks"] == 301
    assert summary["solver"] == "daqp" and summary["position_mode"] == "free"


def test_as_a_subprocess(small, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "planner", "validate", str(small), "--out", str(tmp_path),
                           "--no-plots", "--tol-position-max", "1e-12"],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    assert "position error max" in proc.stdout


def test_progress_bar_on_a_terminal(capsys, small, tmp_path, monkeypatch):
    monkeypatch.setattr(validate, "PROGRESS_MIN_TICKS", 10)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    code, _, err = run(capsys, small, "--out", tmp_path, "--no-plots")
    assert code == 0 and "tracking" in err and "tick" in err
    code, _, err = run(capsys, small, "--out", tmp_path, "--no-plots", "--quiet")
    assert code == 0 and err == ""


@pytest.mark.parametrize(
    "args, match",
    [
        (["missing.yaml"], "cannot read waypoint file 'missing.yaml'"),
        (["{small}", "--q0", "1,2,x"], "--q0 must be numbers separated by commas"),
        (["{small}", "--q0", "0,0,0"], r"q0 must have shape (6,) for robot 'ur5', got (3,)"),
        (["{small}", "--q0=-7,-1.2,1.6,-1.97,-1.57,0"],
         "q0[0] (joint 'shoulder_pan_joint') = -7 rad is outside"),
        (["{small}", "--q0", "0,-1.2,4,-1.97,-1.57,0"],
         "q0[2] (joint 'elbow_joint') = 4 rad is outside its limits [-3.14159, 3.14159] rad"),
        (["{small}", "--solver", "cplex"], "unknown or uninstalled QP solver 'cplex'; installed qpsolvers"),
        (["{small}", "--robot", "kuka"], "unknown robot 'kuka'; known robots: panda, talos_arm, ur10"),
        (["{small}", "--rate", "0"], "--rate must be finite and positive [Hz], got 0.0"),
        (["{small}", "--dt", "-1"], "dt must be finite and positive [s], got -1.0"),
        (["{small}", "--latency", "-2"], "latency must be a whole number of ticks >= 0"),
        (["{small}", "--tol-orientation-max", "-1"],
         "--tol-orientation-max must be finite and >= 0 [rad], got -1.0"),
    ],
)
def test_bad_input_exits_2_with_a_clear_message(capsys, small, tmp_path, args, match):
    args = [a.replace("{small}", str(small)) for a in args]
    code, _, err = run(capsys, *args, "--out", tmp_path, "--no-plots")
    assert code == 2
    assert err.startswith("error: ") and match in err, err


def test_bad_waypoint_file_names_the_waypoint(capsys, tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(SMALL.replace("rpy_deg: [5, 0, 0]", "rpy_deg: [5, 0]"))
    code, _, err = run(capsys, path, "--out", tmp_path)
    assert code == 2 and "waypoint 1" in err


def test_scene_option_writes_the_meshcat_replay(capsys, small, tmp_path):
    code, out, _ = run(capsys, small, "--out", tmp_path, "--no-plots", "--scene")
    assert code == 0
    html = (tmp_path / "scene.html").read_text()
    assert str(tmp_path / "scene.html") in out
    assert "<html" in html.lower() and len(html) > 100_000  # the robot's meshes are inlined


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--rate", "inf"], r"--rate must be finite and positive \[Hz\], got inf"),
        (["--out", "FILE"], r"--out .*not-a-folder exists and is not a folder"),
    ],
)
def test_bad_options_exit_2_before_tracking(capsys, small, tmp_path, extra, match):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("x")
    extra = [str(blocker) if e == "FILE" else e for e in extra]
    args = [small, "--no-plots", *extra] if "--out" in extra else [small, "--out", tmp_path / "o", *extra]
    code, _, err = run(capsys, *args)
    assert code == 2
    assert re.search(match, err), err
    assert not (tmp_path / "o" / "report.json").exists()
