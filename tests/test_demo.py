"""``python -m planner demo`` end to end in a temporary folder: exit codes, printed summary, files."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from planner.cli import main
from planner.cli.demo import demo_waypoints_path
from planner.io.waypoints import load_waypoints

REPO = Path(__file__).resolve().parents[1]
EXPECTED_FILES = {
    "report.json",
    "timeseries.npz",
    "scene.html",
    "orientation_error.png",
    "angular_velocity.png",
    "joint_positions.png",
    "clearance.png",  # the demo stands on a table and checks self-collision
    "joint_velocities.png",
    "joint_accelerations.png",
    "report.html",
}


@pytest.fixture(scope="module")
def readme_run(tmp_path_factory):
    """The README's main job, verbatim (``python -m planner demo``), in an empty working directory."""
    cwd = tmp_path_factory.mktemp("demo")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, "-m", "planner", "demo"],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    return proc, cwd / "planner-out"


def test_demo_passes_and_writes_the_report_and_the_scene(readme_run):
    proc, out = readme_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert {p.name for p in out.iterdir()} == EXPECTED_FILES
    report = json.loads((out / "report.json").read_text())
    assert report["passed"] is True
    assert report["robot"] == "ur5"
    assert report["collision_free"] is True and report["min_clearance"] > report["safety_distance"]
    assert "upper_arm_link_0-table" in report["pair_clearances"]
    # the summary table is printed, with the figures of report.json
    assert "orientation error RMS" in proc.stdout
    assert "result: PASSED" in proc.stdout
    assert f"{report['ticks']} ticks" in proc.stdout
    html = (out / "scene.html").read_text(encoding="utf-8")
    assert html.count("handle_command_bytearray(new Uint8Array") > 20
    assert "wrote:" in proc.stdout and "planner-out/scene.html" in proc.stdout


def test_demo_spline_goes_through_the_built_in_attitudes(readme_run):
    import numpy as np

    _, out = readme_run
    waypoints = load_waypoints(demo_waypoints_path())
    assert waypoints.frame == "home_tool" and waypoints.robot == "ur5"
    assert 4 <= len(waypoints) <= 8
    series = np.load(out / "timeseries.npz")
    t, ref = series["t"], series["reference_rotation"]
    r0 = ref[0]
    for time, rel in zip(waypoints.times, waypoints.rotations, strict=True):
        k = int(np.argmin(np.abs(t - time)))
        np.testing.assert_allclose(ref[k], r0 @ rel, atol=1e-9)  # R = R_home R_i, R_home = R(0)
    # "a handful of attitudes tens of degrees apart"
    rel = np.einsum("nji,njk->nik", waypoints.rotations[:-1], waypoints.rotations[1:])
    angles = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert np.all((angles >= 10) & (angles <= 90)), angles


def test_demo_waypoint_file_is_package_data():
    assert demo_waypoints_path().is_file()
    text = (REPO / "pyproject.toml").read_text()
    assert re.search(r'planner = \[[^\]]*"data/\*"', text)


def test_readme_lists_what_the_demo_writes():
    text = (REPO / "README.md").read_text()
    section = text.split("<!-- section: visualization -->")[1].split("<!-- /section: visualization -->")[0]
    listed = set(re.findall(r"`planner-out/([\w.]+)`", section))
    collision = text.split("<!-- section: collision -->")[1].split("<!-- /section: collision -->")[0]
    listed |= set(re.findall(r"`planner-out/([\w.]+)`", collision))  # the clearance plot is described there
    assert listed == EXPECTED_FILES


UNREACHABLE = """\
version: 1
frame: home_tool
waypoints:
  - {time: 0.0, rpy_deg: [0, 0, 0], position: [0, 0, 0]}
  - {time: 0.5, rpy_deg: [0, 0, 10], position: [0, 0, 1.5]}
"""


def test_demo_exits_1_when_validation_fails(tmp_path, capsys):
    path = tmp_path / "far.yaml"
    path.write_text(UNREACHABLE)
    code = main(["demo", "--waypoints", str(path), "--robot", "ur5", "--out", str(tmp_path / "out")])
    out = capsys.readouterr().out
    assert code == 1
    assert "result: FAILED" in out
    assert json.loads((tmp_path / "out" / "report.json").read_text())["passed"] is False
    assert (tmp_path / "out" / "scene.html").is_file()


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--open"], "--open needs --serve"),
        (["--robot", "r2d2"], "unknown robot 'r2d2'; known robots: panda, talos_arm, ur10"),
        (["--waypoints", "no-such-file.yaml"], "cannot read waypoint file"),
        (["--fps", "0"], r"--fps must be finite and positive \[1/s\], got 0\.0"),
        (["--fps", "nan"], r"--fps must be finite and positive"),
    ],
)
def test_demo_bad_input_exits_2_naming_it(tmp_path, capsys, argv, match):
    code = main(["demo", "--out", str(tmp_path), *argv])
    assert code == 2
    assert re.search(match, capsys.readouterr().err)
    assert not (tmp_path / "report.json").exists()


def test_demo_serve_keeps_a_live_scene_until_ctrl_c(tmp_path):
    import signal
    import threading
    import urllib.request

    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "planner", "demo", "--serve", "--out", str(tmp_path)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    watchdog = threading.Timer(90.0, proc.kill)  # the loop below reads until a line or EOF
    watchdog.start()
    try:
        url = None
        lines = []
        for line in proc.stdout:  # bounded: the demo prints this line within seconds, then waits
            lines.append(line)
            found = re.search(r"serving the live scene at (http://127\.0\.0\.1:\d+/static/)", line)
            if found:
                url = found.group(1)
                break
        assert url is not None, "".join(lines)
        with urllib.request.urlopen(url, timeout=10) as page:
            assert page.status == 200
        assert (tmp_path / "scene.html").is_file()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0
    finally:
        watchdog.cancel()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    port = int(url.split(":")[2].split("/")[0])
    import socket

    with pytest.raises(OSError):  # the Meshcat server stopped with the demo
        socket.create_connection(("127.0.0.1", port), timeout=1).close()


WORLD_FRAME = """\
robot: ur5
frame: world
waypoints:
  - time: 0.0
    rpy_deg: [180, 0, 0]
  - time: 1.0
    rpy_deg: [170, 10, 20]
"""


def test_demo_with_a_world_frame_file_starts_on_the_reference(tmp_path, capsys):
    """A world-frame file need not start at the home tool attitude: the start is solved to match it."""
    path = tmp_path / "world.yaml"
    path.write_text(WORLD_FRAME)
    code = main(["demo", "--waypoints", str(path), "--out", str(tmp_path / "out")])
    assert code == 0, capsys.readouterr().out
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["initial_orientation_error"] < 1e-6
