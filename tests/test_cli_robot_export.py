"""``validate --urdf ... --tool-frame ... --tool-offset ... --export ... --force-export``: a user URDF
written here and one of example-robot-data's by path go through validate and export."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

import planner
import robots
from planner import cli

SMALL = """\
version: 1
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


def _csv_q(path, nq):
    return np.loadtxt(path, delimiter=",", comments="#", skiprows=4)[:, 1 : 1 + nq]


def test_user_urdf_with_tool_offset_through_validate_and_export(capsys, arm_urdf, tmp_path):
    out, slow = tmp_path / "out", tmp_path / "slow.yaml"  # the small arm's default 4 rad/s^2 needs 2 s
    slow.write_text(SMALL.replace("time: 0.3", "time: 1.0").replace("time: 0.6", "time: 2.0"))
    code, text, err = run(capsys, slow, "--urdf", arm_urdf, "--tool-frame", "flange",
                          "--tool-offset=0,0,0.12,0,0.2,0", "--export", "csv,rosbag", "--out", out,
                          "--no-plots")  # fmt: skip
    assert code == 0, text + err
    assert "robot testarm, frame flange_tcp" in text and "result: PASSED" in text
    result = planner.TrackingResult.load(out)
    np.testing.assert_array_equal(_csv_q(out / "joint_trajectory.csv", 6), result.q)
    assert (out / "trajectory.mcap").is_file() and not (out / "program.script").exists()
    # independent truth: the tracked frame is the flange composed with the offset (Pinocchio)
    robot = robots.load(arm_urdf, tool_frame="flange")
    data = robot.model.createData()
    offset = pin.SE3(pin.exp3(np.array([0.0, 0.2, 0.0])), np.array([0.0, 0.0, 0.12]))
    for k in (0, len(result) // 2, len(result) - 1):
        pin.framesForwardKinematics(robot.model, data, result.q[k])
        tcp = data.oMf[robot.tool_frame_id] * offset
        np.testing.assert_allclose(tcp.rotation, result.rotation[k], atol=1e-12)
        np.testing.assert_allclose(tcp.translation, result.position[k], atol=1e-12)


def test_example_robot_data_urdf_by_path_exports_urscript(capsys, small, tmp_path):
    from example_robot_data.robots_loader import getModelPath

    root = getModelPath("ur_description")
    urdf = f"{root}/ur_description/urdf/ur10_robot.urdf"
    out = tmp_path / "ur10"
    code, text, err = run(capsys, small, "--urdf", urdf, "--package-dir", f"{root}/../..", "--tool-frame",
                          "tool0", "--export", "csv,urscript", "--out", out, "--no-plots")  # fmt: skip
    assert code == 0, text + err
    result = planner.TrackingResult.load(out)
    assert result.robot_name == "ur10" and "robot ur10, frame tool0" in text
    script = (out / "program.script").read_text()
    assert "# validation: PASSED" in script
    first = [float(x) for x in script.split("servoj([", 1)[1].split("]", 1)[0].split(",")]
    np.testing.assert_allclose(first, result.q[0], atol=5.1e-11)
    np.testing.assert_array_equal(_csv_q(out / "joint_trajectory.csv", 6), result.q)


def test_failed_run_refuses_the_export_unless_forced(capsys, small, tmp_path):
    args = [small, "--robot", "ur5", "--tol-orientation-max", "1e-15", "--no-plots", "--export", "csv"]
    code, _, err = run(capsys, *args, "--out", tmp_path / "a")
    assert code == 1
    assert "exports not written: refusing to export a run that did not pass" in err
    assert not (tmp_path / "a" / "joint_trajectory.csv").exists()
    code, text, _ = run(capsys, *args, "--force-export", "--out", tmp_path / "b")
    assert code == 1 and str(tmp_path / "b" / "joint_trajectory.csv") in text
    assert "NOT PASSED, exported with force" in (tmp_path / "b" / "joint_trajectory.csv").read_text()


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--export", "csv,pdf"], r"error: unknown export format pdf; formats: csv, rosbag, urscript"),
        (["--force-export"], r"error: --force-export needs --export"),
        (["--tool-offset", "1,2,3"], r"error: --tool-offset must be 6 numbers separated by commas, got '1,2"),
        (["--srdf", "x.srdf"], r"error: --srdf needs --urdf"),
        (["--urdf", "nothere.urdf"], r"error: URDF file not found: nothere.urdf"),
        (["--robot", "ur5", "--urdf", "x.urdf"], r"error: give either --robot or --urdf, not both"),
        (["--tool-frame", "nope"], r"error: robot 'ur5' has no frame 'nope'; its frames are: universe"),
    ],
)
def test_bad_robot_and_export_options_exit_2(capsys, small, tmp_path, extra, match):
    code, _, err = run(capsys, small, "--out", tmp_path / "bad", *extra)
    assert code == 2
    assert re.search(match, err), err
