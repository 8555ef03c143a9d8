"""planner.viz without a browser: the Meshcat commands sent (node names, transforms at a given time),
the self-contained HTML export, the live server on 127.0.0.1, and the caller's model left alone."""

from __future__ import annotations

import os
import re
import socket
import urllib.request
from html.parser import HTMLParser
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

import planner.viz as viz
from planner.errors import InputError
from planner.trajectories.samples import OrientationSample


def _swing(robot, duration=2.0, dt=1e-3):
    """A smooth joint motion from home: (t, q)."""
    t = np.arange(round(duration / dt) + 1) * dt
    q = robot.q_home + 0.4 * np.sin(np.outer(t, np.arange(1, robot.nq + 1)) / duration)
    return t, q


def _fk(robot, q):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.tool_frame_id]


class _Reference:
    """A stand-in reference: constant-rate rotation about z from the tool's home attitude."""

    def __init__(self, rotation0, times):
        self.rotation0 = rotation0
        self.times = np.asarray(times, dtype=float)

    def sample(self, t):
        t = np.asarray(t, dtype=float)
        rot = Rotation.from_rotvec(np.multiply.outer(t, [0.0, 0.0, 0.5])).as_matrix() @ self.rotation0
        zero = np.zeros((*t.shape, 3))
        return OrientationSample(t, rot, zero, zero, zero, zero)


@pytest.fixture(scope="module")
def tracked(ur5):
    """A fake tracking result (the fields planner.viz reads) and its reference."""
    t, q = _swing(ur5)
    poses = [_fk(ur5, qi) for qi in q]
    reference = _Reference(poses[0].rotation, times=[0.0, 0.7, 1.4, 2.0])
    result = SimpleNamespace(
        t=t,
        q=q,
        rotation=np.array([p.rotation for p in poses]),
        position=np.array([p.translation for p in poses]),
        reference_rotation=reference.sample(t).rotation,
        reference_position=np.tile(poses[0].translation, (len(t), 1)),
        robot_name=ur5.name,
    )
    return result, reference


@pytest.fixture(scope="module")
def scene(ur5, tracked):
    result, reference = tracked
    return viz.show_tracking(result, ur5, reference=reference, fps=30.0)


def test_scene_holds_the_robot_the_triads_the_waypoints_and_the_path(scene, ur5):
    paths = scene.recorder.paths()
    links = [f"/meshcat/robot/visuals/{g.name}" for g in ur5.visual_model.geometryObjects]
    waypoints = [f"/meshcat/waypoints/{i}" for i in range(4)]
    assert set(links + waypoints + ["/meshcat/tool", "/meshcat/reference", "/meshcat/paths/tool"]) <= set(
        paths
    )
    # a reference that holds its position draws no second path
    assert "/meshcat/paths/reference" not in paths
    assert all(scene.recorder.object_type(p) == "_meshfile_object" for p in links)
    assert scene.recorder.object_type("/meshcat/tool") == "LineSegments"
    assert scene.recorder.object_type("/meshcat/paths/tool") == "Line"
    assert scene.recorder.properties("/meshcat/robot/visuals") == {"visible": True}


def test_waypoint_triads_sit_at_the_waypoint_attitudes_and_the_tool_start(scene, tracked):
    result, reference = tracked
    expected = reference.sample(reference.times).rotation
    for i, rotation in enumerate(expected):
        m = scene.recorder.transform(f"/meshcat/waypoints/{i}")
        np.testing.assert_allclose(m[:3, :3], rotation, atol=1e-12)
        np.testing.assert_allclose(m[:3, 3], result.position[0], atol=1e-12)


@pytest.mark.parametrize("time", [0.0, 0.5, 1.0, 1.3, 2.0])
def test_animation_at_frame_times_matches_kinematics_and_reference(scene, ur5, tracked, time):
    result, _ = tracked
    i = int(np.argmin(np.abs(result.t - time)))
    tool = _fk(ur5, result.q[i])
    at = scene.recorder.transform
    np.testing.assert_allclose(at("/meshcat/tool", time)[:3, :3], tool.rotation, atol=1e-6)
    np.testing.assert_allclose(at("/meshcat/tool", time)[:3, 3], tool.translation, atol=1e-6)
    np.testing.assert_allclose(
        at("/meshcat/reference", time)[:3, :3], result.reference_rotation[i], atol=1e-6
    )
    # every robot link is keyed where Pinocchio places its geometry
    data, gdata = ur5.model.createData(), ur5.visual_model.createData()
    pin.forwardKinematics(ur5.model, data, result.q[i])
    pin.updateGeometryPlacements(ur5.model, data, ur5.visual_model, gdata)
    for gid, g in enumerate(ur5.visual_model.geometryObjects):
        m = at(f"/meshcat/robot/visuals/{g.name}", time)
        np.testing.assert_allclose(m, gdata.oMg[gid].homogeneous, atol=1e-6)


def test_animation_between_frames_interpolates_the_neighbouring_keys(scene, ur5, tracked):
    result, _ = tracked
    times, _ = scene.recorder.animation_tracks("/meshcat/tool")["position"]
    a, b = times[30], times[31]
    mid = scene.recorder.transform("/meshcat/tool", 0.5 * (a + b))[:3, 3]
    pa = scene.recorder.transform("/meshcat/tool", a)[:3, 3]
    pb = scene.recorder.transform("/meshcat/tool", b)[:3, 3]
    assert np.linalg.norm(pb - pa) > 1e-4  # the tool moves between these frames
    np.testing.assert_allclose(mid, 0.5 * (pa + pb), atol=1e-9)
    i = int(np.argmin(np.abs(result.t - 0.5 * (a + b))))
    # joint speeds below 1.2 rad/s: half a frame off the true motion by millimetres at most
    assert np.linalg.norm(mid - _fk(ur5, result.q[i]).translation) < 5e-3


@pytest.mark.parametrize(("fps", "expected"), [(30.0, 61), (10.0, 21), (1000.0, 2001)])
def test_replay_is_downsampled_to_the_frame_rate(ur5, fps, expected):
    t, q = _swing(ur5)
    scene = viz.RobotScene(ur5)
    frames = scene.animate(t, q, fps=fps)
    assert len(frames) == expected
    assert frames[0] == 0 and frames[-1] == len(t) - 1
    times, _ = scene.recorder.animation_tracks("/meshcat/tool")["quaternion"]
    np.testing.assert_allclose(times, t[frames] - t[0], atol=1e-12)
    np.testing.assert_allclose(np.diff(times), 1.0 / fps, atol=1e-3 + 1e-9)
    assert scene.recorder.animation_duration() == pytest.approx(t[-1])


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.urls: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.urls += [v for k, v in attrs if k in ("src", "href") and v]


def test_static_html_is_self_contained(scene):
    html = scene.static_html()
    parser = _Links()
    parser.feed(html)
    assert parser.urls == []  # no <script src>, <link href>, <img src>
    fetched = re.findall(r'fetch\("([^"]{0,40})', html)
    assert len(fetched) >= len(scene.recorder.paths())
    assert all(f.startswith("data:") for f in fetched)
    # the only URLs in the page are XML namespace names inside the viewer script, never fetched
    urls = set(re.findall(r"https?://[^\s\"'<>)]+", html))
    assert all(u.startswith("http://www.w3.org/") for u in urls), urls
    assert "handle_command_bytearray" in html and "new MeshCat.Viewer" in html


def test_save_html_writes_the_page(scene, tmp_path):
    out = scene.save_html(tmp_path / "sub" / "scene.html")
    assert out.read_text(encoding="utf-8") == scene.static_html()
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask  # readable as any written file, not 0600
    assert list(out.parent.iterdir()) == [out]  # no temporary file left behind


def test_the_callers_models_are_not_touched(ur5):
    before = (dir(ur5.model), ur5.model.nframes, [f.name for f in ur5.model.frames], dir(ur5.visual_model))
    placements = [g.placement.homogeneous.copy() for g in ur5.visual_model.geometryObjects]
    scene = viz.RobotScene(ur5)
    t, q = _swing(ur5, duration=0.2)
    scene.animate(t, q)
    assert scene.visualizer.model is not ur5.model
    assert scene.visualizer.visual_model is not ur5.visual_model
    after = (dir(ur5.model), ur5.model.nframes, [f.name for f in ur5.model.frames], dir(ur5.visual_model))
    assert before == after
    for p, g in zip(placements, ur5.visual_model.geometryObjects, strict=True):
        np.testing.assert_array_equal(p, g.placement.homogeneous)


def test_reference_path_drawn_when_the_reference_moves(ur5, tracked):
    result, _ = tracked
    moving = SimpleNamespace(**{**vars(result), "reference_position": result.position + 0.01})
    scene = viz.show_tracking(moving, ur5, fps=5.0)
    assert "/meshcat/paths/reference" in scene.recorder.paths()
    assert not any(p.startswith("/meshcat/waypoints") for p in scene.recorder.paths())
    np.testing.assert_allclose(
        scene.recorder.transform("/meshcat/reference", 1.0)[:3, 3], moving.reference_position[1000], atol=1e-9
    )


def test_camera_looks_at_the_target_through_a_shifted_scene(ur5):
    scene = viz.RobotScene(ur5, camera_target=[0.3, 0.1, 0.2], camera_offset=[0.5, 0.7, 0.4])
    for root in ("/meshcat", "/Grid", "/Axes"):
        np.testing.assert_allclose(scene.recorder.transform(root), _translation([-0.3, -0.1, -0.2]))
    camera = scene.recorder.properties("/Cameras/default/rotated/<object>")
    assert camera == {"position": [0.5, 0.4, -0.7]}  # meshcat's y-up camera frame: (x, z, -y)
    # default: half-way between the base and the tool at home
    default = viz.RobotScene(ur5)
    np.testing.assert_allclose(default.camera_target, 0.5 * _fk(ur5, ur5.q_home).translation)
    with pytest.raises(InputError, match="camera_offset must be 3 finite numbers"):
        viz.RobotScene(ur5, camera_offset=[1.0, np.inf, 0.0])


def _translation(p):
    out = np.eye(4)
    out[:3, 3] = p
    return out


def test_add_waypoints_replaces_earlier_ones(ur5):
    scene = viz.RobotScene(ur5)
    rot = Rotation.from_rotvec([[0, 0, 0], [0.3, 0, 0], [0, 0.3, 0]]).as_matrix()
    scene.add_waypoints(rot, [[0.1, 0.2, 0.3], [0.2, 0.2, 0.3], [0.3, 0.2, 0.3]])
    scene.add_waypoints(rot[:2], [0.4, 0.0, 0.5])
    wps = [p for p in scene.recorder.paths() if p.startswith("/meshcat/waypoints/")]
    assert wps == ["/meshcat/waypoints/0", "/meshcat/waypoints/1"]
    np.testing.assert_allclose(scene.recorder.transform(wps[1])[:3, :3], rot[1])
    np.testing.assert_allclose(scene.recorder.transform(wps[1])[:3, 3], [0.4, 0.0, 0.5])


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda s, t, q: s.animate(t, q[:, :3]), r"q of shape \(N, 6\)"),
        (lambda s, t, q: s.animate(t[::-1], q), "strictly increasing"),
        (lambda s, t, q: s.animate(t, np.where(q > 1.0, np.nan, q)), "finite"),
        (lambda s, t, q: s.animate(t, q, fps=0.0), "fps must be positive"),
        (lambda s, t, q: s.add_waypoints(np.eye(3), [0, 0, 0]), r"shape \(n, 3, 3\)"),
        (lambda s, t, q: s.add_waypoints(np.stack([np.eye(3)] * 2), np.zeros((3, 3))), "expected 2"),
        (lambda s, t, q: s.add_path("elbow", np.zeros((4, 3))), "'tool' or 'reference'"),
        (lambda s, t, q: s.set_triad("elbow", np.eye(3), np.zeros(3)), "'tool' or 'reference'"),
        (lambda s, t, q: s.recorder.transform("/meshcat/nothing"), "no node '/meshcat/nothing'.*tool"),
        (lambda s, t, q: s.display(q[0] + 100.0), "outside its limits"),
    ],
)
def test_bad_input_is_named(ur5, call, match):
    scene = viz.RobotScene(ur5)
    scene.display(ur5.q_home)
    t, q = _swing(ur5, duration=0.1)
    with pytest.raises(InputError, match=match):
        call(scene, t, q)


def test_result_of_another_robot_is_refused(ur5, tracked):
    result, _ = tracked
    other = SimpleNamespace(**{**vars(result), "robot_name": "panda"})
    with pytest.raises(InputError, match="for robot 'panda', but robot 'ur5'"):
        viz.show_tracking(other, ur5)


def test_live_server_listens_on_loopback_and_opens_no_browser(ur5, monkeypatch, capsys):
    import webbrowser

    def refuse(*args, **kwargs):
        raise AssertionError("a browser was opened without being asked")

    monkeypatch.setattr(webbrowser, "open", refuse)
    with viz.RobotScene(ur5, serve=True) as scene:
        scene.display(ur5.q_home)
        url = scene.url
        assert url is not None and url.startswith("http://127.0.0.1:")
        assert url in capsys.readouterr().out
        with urllib.request.urlopen(url, timeout=10) as page:  # the viewer page, from loopback
            assert page.status == 200 and b"meshcat" in page.read().lower()
        port = int(url.split(":")[2].split("/")[0])
        listening = _listening_addresses(port)
        if listening is not None:
            assert listening == {"127.0.0.1"}
        proc = scene.recorder.live.server_proc
    assert proc.poll() is not None  # closed with the scene
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", port), timeout=1).close()


def _listening_addresses(port: int) -> set[str] | None:
    """Local IPv4 addresses listening on ``port`` (from /proc/net/tcp), None where unreadable."""
    try:
        lines = open("/proc/net/tcp").read().splitlines()[1:]
    except OSError:
        return None
    out = set()
    for line in lines:
        local, state = line.split()[1], line.split()[3]
        addr, p = local.split(":")
        if int(p, 16) == port and state == "0A":  # LISTEN
            out.add(socket.inet_ntoa(bytes.fromhex(addr)[::-1]))
    return out


def test_waypoint_triads_sit_at_the_positions_of_a_pose_reference(ur5):
    import planner

    home = _fk(ur5, ur5.q_home)
    times = [0.0, 0.5, 1.0]
    rotations = home.rotation @ Rotation.from_rotvec([[0, 0, 0], [0.2, 0, 0], [0, 0.2, 0]]).as_matrix()
    positions = home.translation + np.array([[0, 0, 0], [0, 0, 0.05], [0.05, 0, 0.05]])
    reference = planner.PoseTrajectory.from_waypoints(times, rotations, positions)
    rot, pos = viz.waypoint_frames(reference, start_position=[9.0, 9.0, 9.0])
    np.testing.assert_allclose(rot, rotations, atol=1e-12)
    np.testing.assert_allclose(pos, positions, atol=1e-12)  # the reference's, not the start position
    scene = viz.RobotScene(ur5)
    scene.add_waypoints(rot, pos)
    np.testing.assert_allclose(scene.recorder.transform("/meshcat/waypoints/2")[:3, 3], positions[2])
    # a reference without waypoint times draws none
    assert viz.waypoint_frames(SimpleNamespace(sample=reference.sample)) is None


def test_a_one_tick_run_can_be_shown(ur5, tracked):
    """track(..., duration=0) gives one tick: the scene has the robot and triads, and no path line."""
    result, reference = tracked
    one = SimpleNamespace(**{k: (v[:1] if isinstance(v, np.ndarray) else v) for k, v in vars(result).items()})
    scene = viz.show_tracking(one, ur5, reference=reference)
    assert "/meshcat/tool" in scene.recorder.paths()
    assert not any(p.startswith("/meshcat/paths/tool") for p in scene.recorder.paths())


def test_live_server_dies_with_a_killed_parent(tmp_path):
    """SIGKILL runs no atexit handler: the Meshcat server must notice its parent is gone and stop."""
    import signal
    import subprocess
    import sys
    import time

    script = (
        "import robots, planner.viz as v, time\n"
        "s = v.RobotScene(robots.load('ur5'), serve=True)\n"
        "print('URL', s.url, flush=True)\n"
        "time.sleep(60)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        line = ""
        while not line.startswith("URL "):  # the scene prints its own URL line first
            line = proc.stdout.readline()
            assert line, "the script ended before printing the URL"
        url = line.split()[1]
        port = int(url.split(":")[2].split("/")[0])
        socket.create_connection(("127.0.0.1", port), timeout=2).close()  # the server is up
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
        except OSError:
            return  # stopped
        time.sleep(0.2)
    pytest.fail(f"the Meshcat server on port {port} outlived its killed parent")
