"""Exports read back and compared with the result point by point: CSV (numpy), the rosbag2/MCAP file
(rosbags' own reader), the URScript program (parsed); the refusal of a failed run; bad requests."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pinocchio as pin
import pytest

import planner
import robots
from planner.errors import InputError
from planner.io.exports import UR_JOINTS, ExportRefusedError, export


@pytest.fixture(scope="module")
def run(ur5):
    ik = planner.DifferentialIK(ur5)
    R0, _ = ik.tool_pose(ur5.q_home)
    rotations = np.array([pin.exp3(np.array(w)) @ R0 for w in ([0, 0, 0], [0.2, -0.1, 0.1], [0, 0.2, 0.2])])
    return planner.track(ur5, planner.OrientationSpline([0.0, 0.6, 1.2], rotations))


@pytest.fixture(scope="module")
def files(run, tmp_path_factory):
    out = tmp_path_factory.mktemp("exports")
    return run.export(out)


def test_default_export_writes_the_three_files_for_a_ur(files):
    assert {k: p.name for k, p in files.items()} == {
        "csv": "joint_trajectory.csv", "rosbag": "trajectory.mcap", "urscript": "program.script"}  # fmt: skip


def test_csv_reads_back_bit_for_bit(run, files):
    text = files["csv"].read_text()
    head = next(line for line in text.splitlines() if not line.startswith("#")).split(",")
    assert head[0] == "t [s]"
    assert head[1:7] == [f"q_{n} [rad]" for n in run.joint_names]
    assert head[7:13] == [f"v_{n} [rad/s]" for n in run.joint_names]
    assert head[13:] == [f"a_{n} [rad/s^2]" for n in run.joint_names]
    assert "# validation: PASSED" in text
    table = np.loadtxt(files["csv"], delimiter=",", comments="#", skiprows=1 + text.count("\n#") + 1)
    assert table.shape == (len(run), 19)
    np.testing.assert_array_equal(table[:, 0], run.t)
    np.testing.assert_array_equal(table[:, 1:7], run.q)
    np.testing.assert_array_equal(table[:, 7:13], run.v)
    # independent truth for the accelerations: differences of the velocities read back
    expected = np.diff(table[:, 7:13], axis=0) / run.dt
    np.testing.assert_allclose(table[1:, 13:], expected, rtol=1e-12, atol=1e-9)


def _bag(path):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    out: dict[str, list] = {}
    with Reader(path) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, stamp, raw in reader.messages():
            out.setdefault(conn.topic, []).append((stamp, ts.deserialize_cdr(raw, conn.msgtype)))
    return types, out


def test_rosbag_reads_back_point_by_point(run, files):
    from scipy.spatial.transform import Rotation

    types, msgs = _bag(files["rosbag"])
    assert types == {"/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
                     "/tool_pose": "geometry_msgs/msg/PoseStamped",
                     "/reference_pose": "geometry_msgs/msg/PoseStamped",
                     "/validation_summary": "std_msgs/msg/String"}  # fmt: skip
    [(_, traj)] = msgs["/joint_trajectory"]
    assert list(traj.joint_names) == list(run.joint_names) and len(traj.points) == len(run)
    acc = run.joint_acceleration()
    for k, point in enumerate(traj.points):
        np.testing.assert_array_equal(point.positions, run.q[k])
        np.testing.assert_array_equal(point.velocities, run.v[k])
        np.testing.assert_array_equal(point.accelerations, acc[k])
        ns = point.time_from_start.sec * 10**9 + point.time_from_start.nanosec
        assert abs(ns * 1e-9 - (run.t[k] - run.t[0])) < 1e-9
    for topic, rot, pos in (("/tool_pose", run.rotation, run.position),
                            ("/reference_pose", run.reference_rotation, run.reference_position)):  # fmt: skip
        poses = msgs[topic]
        assert len(poses) == len(run)
        for k, (stamp, msg) in enumerate(poses):
            assert abs(stamp * 1e-9 - (run.t[k] - run.t[0])) < 1e-9
            o, p = msg.pose.orientation, msg.pose.position
            R = Rotation.from_quat([o.x, o.y, o.z, o.w]).as_matrix()
            np.testing.assert_allclose(R, rot[k], atol=1e-12)
            np.testing.assert_array_equal([p.x, p.y, p.z], pos[k])
    [(_, summary)] = msgs["/validation_summary"]
    assert json.loads(summary.data) == json.loads(json.dumps(run.summary()))


def _servo_rows(text: str) -> np.ndarray:
    rows = re.findall(r"^  servoj\(\[([^\]]*)\], t=([0-9.]+),", text, flags=re.M)
    return np.array([[float(x) for x in r[0].split(",")] for r in rows]), {r[1] for r in rows}


def test_urscript_streams_the_positions_in_ur_order(run, files):
    text = files["urscript"].read_text()
    rows, periods = _servo_rows(text)
    idx = np.unique(np.append(np.arange(0, len(run), 8), len(run) - 1))
    assert periods == {"0.008"}
    np.testing.assert_allclose(rows, run.q[idx], atol=5.1e-11)  # 10 decimals [rad]
    assert re.search(r"^  movej\(\[0\.0000000000, -1\.2000000000", text, flags=re.M)
    assert "# validation: PASSED" in text and "#  orientation_error_max: " in text
    assert text.rstrip().endswith("orientation_planner_trajectory()")


def test_urscript_reorders_joints_given_in_another_order(run, tmp_path):
    perm = np.array([5, 3, 1, 0, 2, 4])
    shuffled = dataclasses.replace(run, joint_names=tuple(run.joint_names[i] for i in perm), q=run.q[:, perm])
    path = export(shuffled, tmp_path, ["urscript"], urscript_period=0.002)["urscript"]
    rows, periods = _servo_rows(path.read_text())
    assert periods == {"0.002"}
    np.testing.assert_allclose(rows[:, :], run.q[::2][: len(rows)], atol=5.1e-11)
    assert list(UR_JOINTS) == list(run.joint_names)


def test_failed_run_is_refused_unless_forced(run, tmp_path):
    strict = planner.Tolerances(orientation_error_max=1e-15)
    with pytest.raises(ExportRefusedError, match=r"refusing to export a run that did not pass its validation "
                       r"\(orientation error max .*\(--force-export\)") as info:  # fmt: skip
        run.export(tmp_path / "refused", tolerances=strict)
    assert info.value.reasons and not (tmp_path / "refused").exists()
    forced = run.export(tmp_path / "forced", tolerances=strict, force=True)
    for fmt in ("csv", "urscript"):
        assert "validation: NOT PASSED, exported with force: orientation error max" in forced[fmt].read_text()
    _, msgs = _bag(forced["rosbag"])
    assert json.loads(msgs["/validation_summary"][0][1].data)["passed"] is False


def test_urscript_is_for_ur_robots_only(run, tmp_path):
    panda = robots.load("panda")
    renamed = dataclasses.replace(run, robot_name="panda", joint_names=panda.joint_names[:6])
    match = r"URScript export is for UR robots \(joints shoulder_pan_joint, .*\); robot 'panda' has joints"
    with pytest.raises(InputError, match=match):
        export(renamed, tmp_path, "urscript")
    assert set(export(renamed, tmp_path / "auto")) == {"csv", "rosbag"}  # default: what applies


@pytest.mark.parametrize(
    "formats, options, match",
    [
        ("csv,zip", {}, r"unknown export format zip; formats: csv, rosbag, urscript"),
        ([], {}, r"export formats must be non-empty names, got \[\]"),
        ("csv,,rosbag", {}, r"export formats must be non-empty names, got 'csv,,rosbag'"),  # was '\(none\)'
        (["csv", 1], {}, r"export formats must be non-empty names, got \['csv', 1\]"),  # was AttributeError
        ("rosbag", {"start_time_ns": -1}, r"start_time_ns must be a whole number of nanoseconds in \[0, "),
        ("csv,rosbag", {"start_time_ns": 1.5}, r"start_time_ns .* got 1.5"),  # was truncated silently
        ("csv,rosbag", {"start_time_ns": 2**63 - 1}, r"start_time_ns .* got 9223372036854775807"),
        ("csv", {"force": "no"}, r"force must be True or False, got 'no'"),  # was truthy: forced
        ("urscript", {"urscript_period": 0.0025},
         r"urscript_period must be a positive whole multiple of the run's dt 0.001 s, got 0.0025"),
    ],
)
def test_bad_export_requests(run, tmp_path, formats, options, match):
    with pytest.raises(InputError, match=match):
        export(run, tmp_path / "bad", formats, **options)
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("options, match", [({"gain": 50}, r"servoj gain must be in \[100, 2000\]"),
                                            ({"lookahead_time": 0.5}, r"servoj lookahead_time must be in")])
def test_bad_servoj_settings(run, tmp_path, options, match):
    from planner.io.exports import write_urscript

    with pytest.raises(InputError, match=match):
        write_urscript(run, tmp_path / "p.script", run.summary(), **options)


def test_readme_example_runs_and_prints_its_output(tmp_path, monkeypatch, capsys):
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme.split("<!-- section: exports -->")[1].split("<!-- /section: exports -->")[0]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    expected = re.search(r"```text\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README exports", "exec"), {})
    assert capsys.readouterr().out == expected
    assert (tmp_path / "export-out" / "program.script").is_file()
