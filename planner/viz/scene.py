"""Meshcat scenes: the robot, the attitude waypoints, the reference and achieved tool frames, a replay.

The only module of the library that imports Meshcat. A :class:`RobotScene` draws a robot from
:func:`robots.load` with Pinocchio's ``MeshcatVisualizer`` and adds

- a triad at every orientation waypoint (``/meshcat/waypoints/<i>``), at the waypoint positions when
  the reference has them, else at the tool start position;
- the reference attitude as a moving triad (``/meshcat/reference``, the longer one) and the achieved
  tool frame (``/meshcat/tool``);
- the tool path as a line (``/meshcat/paths/tool``, and ``/meshcat/paths/reference`` for the
  reference positions);
- a replay of a tracking result as a Meshcat animation (robot links, both triads), downsampled to
  ``fps`` frames per second.

Every Meshcat command goes through a :class:`SceneRecorder`, an in-process stand-in for Meshcat's
server: it keeps the scene tree exactly as the server would, so :meth:`RobotScene.static_html` needs no
server, and a test can read the node names and the transform of any node at any animation time without
a browser. With ``serve=True`` the commands are also forwarded to Meshcat's own server, started as a
subprocess that listens on 127.0.0.1 only; its URL is printed, and nothing opens a browser unless
:meth:`RobotScene.open` is called.

>>> import robots, planner.viz
>>> scene = planner.viz.RobotScene(robots.load("ur5"))
>>> scene.display(scene.robot.q_home)
>>> html = scene.static_html()  # a self-contained page, about 10 MB for the UR5
"""

from __future__ import annotations

import atexit
import base64
import contextlib
import io
import os
import subprocess
import sys
import threading
import time
import warnings
import webbrowser
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import umsgpack
from scipy.spatial.transform import Rotation

with warnings.catch_warnings():  # meshcat 0.3.2 imports pyzmq's deprecated zmq.eventloop.ioloop
    warnings.filterwarnings("ignore", category=DeprecationWarning, module=r"meshcat\.")
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation
    from pinocchio.visualize import MeshcatVisualizer

from planner.errors import InputError, PlannerError
from planner.io.files import atomic_write

__all__ = [
    "NODE_PATHS",
    "RobotScene",
    "SceneRecorder",
    "show_tracking",
    "waypoint_frames",
]

#: Meshcat paths of the nodes this module draws (the robot links live under ``robot/visuals``).
NODE_PATHS = {
    "robot": "/meshcat/robot/visuals",
    "waypoints": "/meshcat/waypoints",
    "reference": "/meshcat/reference",
    "tool": "/meshcat/tool",
    "tool_path": "/meshcat/paths/tool",
    "reference_path": "/meshcat/paths/reference",
    "obstacles": "/meshcat/obstacles",
    "closest": "/meshcat/collision/closest",
}
_OBSTACLE_COLOR = 0x8E9AAF
_CLOSEST_COLOR = 0xE74C3C

_REFERENCE_TRIAD = 0.15  # [m] axis length of the moving reference triad
_TOOL_TRIAD = 0.10  # [m] axis length of the achieved tool triad
_WAYPOINT_TRIAD = 0.08  # [m] axis length of the waypoint triads
_TOOL_PATH_COLOR = 0xE67E22
_REFERENCE_PATH_COLOR = 0x2E86C1

# The page Meshcat's server returns for ``get_scene`` (meshcat 0.3.2, servers/zmqserver.py), filled
# with the viewer's script and the drawing commands, so the file opens offline from ``file://``.
_PAGE = """<!DOCTYPE html>
<html>
    <head> <meta charset=utf-8> <title>{title}</title> </head>
    <body>
        <div id="meshcat-pane">
        </div>
        <script>
            {mainminjs}
        </script>
        <script>
            var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
            {commands}
        </script>
         <style>
            body {{margin: 0; }}
            #meshcat-pane {{
                width: 100vw;
                height: 100vh;
                overflow: hidden;
            }}
        </style>
        <script id="embedded-json"></script>
    </body>
</html>
"""


def _js_command(packed: bytes) -> str:
    """One drawing command as the script line Meshcat's static page uses (a ``data:`` URL fetch)."""
    return (
        '\nfetch("data:application/octet-binary;base64,{}")\n'
        "    .then(res => res.arrayBuffer())\n"
        "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n"
    ).format(base64.b64encode(packed).decode("ascii"))


@dataclass(eq=False)
class _Node:
    """One node of the recorded scene tree (as Meshcat's server keeps it)."""

    object: dict | None = None
    object_packed: bytes | None = None
    transform: np.ndarray | None = None
    transform_packed: bytes | None = None
    properties: list[tuple[str, Any, bytes]] = field(default_factory=list)
    animation: dict | None = None
    animation_packed: bytes | None = None


class SceneRecorder:
    """A Meshcat *window* that keeps the scene in this process, with an optional live server behind it.

    ``meshcat.Visualizer(window=SceneRecorder())`` sends every command here. The recorder lowers it,
    stores it in a scene tree with the same rules as Meshcat's server (a new object clears the node's
    properties; ``delete`` drops the subtree) and, when ``live`` is given, forwards it to that window.

    Attributes:
        commands: every lowered command in the order sent (dicts with ``type`` and ``path``).
        live: the forwarding window (a ``meshcat.visualizer.ViewerWindow``) or None.
    """

    def __init__(self, live: Any = None) -> None:
        self.commands: list[dict] = []
        self.live = live
        self._nodes: dict[str, _Node] = {}

    # --- the window protocol used by meshcat.Visualizer ---
    @property
    def web_url(self) -> str | None:
        """URL of the live server, or None when there is none."""
        return None if self.live is None else self.live.web_url

    def send(self, command: Any) -> None:
        data = command.lower()
        packed = umsgpack.packb(data)
        self.commands.append(data)
        self._store(data, packed)
        if self.live is not None:
            self.live.send(command)

    def get_scene(self) -> str:
        return self.html()

    def open(self) -> None:
        if self.live is None:
            raise PlannerError("this scene has no live server to open (create it with serve=True)")
        webbrowser.open(self.live.web_url, new=2)

    def get_image(self) -> Any:
        if self.live is None:
            raise PlannerError("capturing an image needs a live server and a connected browser")
        return self.live.get_image()

    def close(self) -> None:
        """Stop the live server, if any."""
        proc = getattr(self.live, "server_proc", None)
        if proc is not None:
            _stop_process(proc)
        self.live = None

    # --- the scene tree ---
    def _store(self, data: dict, packed: bytes) -> None:
        kind, path = data["type"], data.get("path", "")
        path = "/" + "/".join(p for p in path.split("/") if p)
        if kind == "delete":
            if path == "/":
                self._nodes.clear()
            else:
                for key in [k for k in self._nodes if k == path or k.startswith(path + "/")]:
                    del self._nodes[key]
            return
        node = self._nodes.setdefault(path, _Node())
        if kind == "set_object":
            node.object, node.object_packed, node.properties = data["object"], packed, []
        elif kind == "set_transform":
            node.transform = np.asarray(data["matrix"], dtype=float).reshape(4, 4).T
            node.transform_packed = packed
        elif kind == "set_property":
            node.properties.append((data["property"], data["value"], packed))
        elif kind == "set_animation":
            node.animation, node.animation_packed = data, packed

    def paths(self) -> list[str]:
        """Paths of the nodes that hold an object, sorted (``/meshcat/robot/visuals/base_link_0``...)."""
        return sorted(p for p, n in self._nodes.items() if n.object is not None)

    def object_type(self, path: str) -> str:
        """The three.js type of the object at ``path`` (``"LineSegments"``, ``"_meshfile_object"``...)."""
        return str(self._node(path).object["object"]["type"])  # type: ignore[index]

    def properties(self, path: str) -> dict[str, Any]:
        """The last value of every property set on ``path`` (e.g. ``{"visible": True}``)."""
        return {name: value for name, value, _ in self._node(path).properties}

    def _node(self, path: str) -> _Node:
        if path not in self._nodes:
            raise InputError(
                f"the scene has no node '{path}'; nodes with objects: {', '.join(self.paths())}",
                item="path",
            )
        return self._nodes[path]

    @property
    def animation(self) -> dict | None:
        """The last ``set_animation`` command (lowered), or None."""
        root = self._nodes.get("/")
        return None if root is None else root.animation

    def transform(self, path: str, time: float | None = None) -> np.ndarray:
        """World transform ``(4, 4)`` of the node at ``path`` itself (not composed with its parents).

        Args:
            path: node path, e.g. ``"/meshcat/tool"``.
            time: animation time [s]; None gives the static transform. Between animation keys the
                position is interpolated linearly and the quaternion by slerp, and the ends are held,
                as the page's three.js animation mixer does.
        """
        node = self._node(path)
        static = np.eye(4) if node.transform is None else node.transform.copy()
        if time is None:
            return static
        track = self.animation_tracks(path)
        if not track:
            return static
        out = static
        if "position" in track:
            times, values = track["position"]
            out[:3, 3] = [np.interp(time, times, values[:, k]) for k in range(3)]
        if "quaternion" in track:
            times, values = track["quaternion"]
            out[:3, :3] = _slerp_keys(times, values, time).as_matrix()
        return out

    def animation_tracks(self, path: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Keyframes animating ``path``: property name -> (times [s], values ``(k, d)``)."""
        anim = self.animation
        if anim is None:
            return {}
        out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for entry in anim["animations"]:
            if entry["path"] != path:
                continue
            fps = float(entry["clip"]["fps"])
            for track in entry["clip"]["tracks"]:
                times = np.array([k["time"] for k in track["keys"]], dtype=float) / fps
                values = np.array([k["value"] for k in track["keys"]], dtype=float)
                out[track["name"].lstrip(".")] = (times, values)
        return out

    def animation_duration(self) -> float:
        """Length of the recorded animation [s] (0 without one)."""
        anim = self.animation
        if anim is None:
            return 0.0
        end = 0.0
        for entry in anim["animations"]:
            fps = float(entry["clip"]["fps"])
            for track in entry["clip"]["tracks"]:
                if track["keys"]:
                    end = max(end, float(track["keys"][-1]["time"]) / fps)
        return end

    def _walk(self) -> Iterator[_Node]:
        # parents before children, as the server's tree walk does
        for path in sorted(self._nodes, key=lambda p: (p.count("/") if p != "/" else 0, p)):
            yield self._nodes[path]

    def commands_js(self) -> str:
        """Every drawing command as script lines for a ``viewer`` variable (parents first)."""
        lines = []
        for node in self._walk():
            if node.object_packed is not None:
                lines.append(_js_command(node.object_packed))
            lines.extend(_js_command(packed) for _, _, packed in node.properties)
            if node.transform_packed is not None:
                lines.append(_js_command(node.transform_packed))
            if node.animation_packed is not None:
                lines.append(_js_command(node.animation_packed))
        return "".join(lines)

    @staticmethod
    def viewer_js() -> str:
        """Meshcat's viewer script (``MeshCat.Viewer``), to inline in a page."""
        return (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text("utf-8")

    def html(self, title: str = "MeshCat") -> str:
        """The self-contained page: Meshcat's viewer script inline and every command as ``data:``."""
        return _PAGE.format(title=title, mainminjs=self.viewer_js(), commands=self.commands_js())


def _slerp_keys(times: np.ndarray, quats_xyzw: np.ndarray, t: float) -> Rotation:
    """Quaternion keyframes evaluated at ``t`` by slerp between neighbours (ends held)."""
    if t <= times[0] or len(times) == 1:
        return Rotation.from_quat(quats_xyzw[0])
    if t >= times[-1]:
        return Rotation.from_quat(quats_xyzw[-1])
    i = int(np.searchsorted(times, t, side="right")) - 1
    r0, r1 = Rotation.from_quat(quats_xyzw[i]), Rotation.from_quat(quats_xyzw[i + 1])
    tau = (t - times[i]) / (times[i + 1] - times[i])
    return r0 * Rotation.from_rotvec(tau * (r0.inv() * r1).as_rotvec())


def _vector3(value: Any, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be 3 finite numbers [m], got {value!r}", item=name)
    return arr


def _homogeneous(rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = position
    return out


def _start_local_server() -> tuple[subprocess.Popen, str, str]:
    """Start Meshcat's server in a subprocess listening on 127.0.0.1 only; returns (proc, zmq, web)."""
    proc = subprocess.Popen(
        [sys.executable, "-u", "-c", "import planner.viz.scene as v; v._serve_local()"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    atexit.register(_stop_process, proc)  # never leave a server behind, even on an uncaught error
    urls: dict[str, str] = {}
    stdout = proc.stdout
    while stdout is not None and len(urls) < 2:
        line = stdout.readline().decode("utf-8").strip()
        if not line and proc.poll() is not None:
            raise PlannerError(f"the Meshcat server exited early with code {proc.returncode}")
        key, _, value = line.partition("=")
        if key in ("zmq_url", "web_url"):
            urls[key] = value
    return proc, urls["zmq_url"], urls["web_url"]


def _stop_process(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _serve_local() -> None:  # pragma: no cover - runs in the server subprocess
    """Run Meshcat's ZMQ/websocket bridge with its web server bound to 127.0.0.1 (not every interface)."""
    import tornado.web
    from meshcat.servers import zmqserver

    class _LocalApplication(tornado.web.Application):
        def listen(self, port: int, address: str | None = None, **kwargs: Any) -> Any:
            return super().listen(port, address or "127.0.0.1", **kwargs)

    class _LocalBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self) -> tornado.web.Application:
            return _LocalApplication(
                [
                    (
                        r"/static/(.*)",
                        zmqserver.StaticFileHandlerNoCache,
                        {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML},
                    ),
                    (r"/", zmqserver.WebSocketHandler, {"bridge": self}),
                ]
            )

    # die with the parent: a parent killed by a signal runs no atexit handler to stop this server
    parent = os.getppid()

    def _watch_parent() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(0)

    threading.Thread(target=_watch_parent, daemon=True).start()
    bridge = _LocalBridge(host="127.0.0.1")
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}")
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()


class RobotScene:
    """A Meshcat scene of one robot with its tool frames, built without a browser.

    Args:
        robot: a :class:`robots.Robot`. Its models are copied: nothing is written onto them.
        serve: also start Meshcat's own server (127.0.0.1) and forward the scene to it; the URL is
            printed and available as :attr:`url`. No browser is opened (see :meth:`open`).
        camera_target: the world point [m] the camera looks at and orbits; default half-way between
            the robot base and its tool at home. Meshcat 0.3.2's camera always looks at the scene
            origin, so the scene (``/meshcat``, ``/Grid``, ``/Axes``) is shifted by
            ``-camera_target`` (the root transform of :data:`NODE_PATHS` nodes); every node keeps
            its world pose relative to the others.
        camera_offset: camera position relative to ``camera_target`` in the world frame [m] (z up).

    Attributes:
        recorder: the :class:`SceneRecorder` holding every command and the scene tree.
        visualizer: the Pinocchio ``MeshcatVisualizer`` drawing the robot (on model copies).
    """

    def __init__(
        self,
        robot: Any,
        *,
        serve: bool = False,
        camera_target: Any = None,
        camera_offset: Any = (0.5, 0.7, 0.35),
    ) -> None:
        self.robot = robot
        live = None
        if serve:
            from meshcat.visualizer import ViewerWindow

            proc, zmq_url, web_url = _start_local_server()
            with contextlib.redirect_stdout(io.StringIO()):  # we print the URL ourselves
                live = ViewerWindow(zmq_url=zmq_url, start_server=False, server_args=[])
            live.server_proc = proc
            live.web_url = web_url
        self.recorder = SceneRecorder(live=live)
        self._drawn: set[str] = set()
        self._viewer = meshcat.Visualizer(window=self.recorder)
        self.visualizer = MeshcatVisualizer(
            robot.model.copy(), None, robot.visual_model.copy(), copy_models=False
        )
        self.visualizer.initViewer(viewer=self._viewer)
        self.visualizer.loadViewerModel(rootNodeName="robot")
        self._tool_id = self.visualizer.model.getFrameId(robot.tool_frame)
        if camera_target is None:
            camera_target = 0.5 * self.tool_pose(robot.q_home)[1]
        self.camera_target = _vector3(camera_target, "camera_target")
        cam = _vector3(camera_offset, "camera_offset")
        shift = _homogeneous(np.eye(3), -self.camera_target)
        for root in ("/meshcat", "/Grid", "/Axes"):
            self._viewer[root].set_transform(shift)
        # meshcat's camera lives in a y-up frame: world (x, y, z) -> (x, z, -y)
        self._viewer["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(cam[0]), float(cam[2]), float(-cam[1])]
        )
        if serve:
            print(f"Meshcat scene: {self.url}", flush=True)

    # --- what a user calls ---
    @property
    def url(self) -> str | None:
        """The live scene's URL (``http://127.0.0.1:<port>/static/``), or None without ``serve``."""
        return self.recorder.web_url

    def open(self) -> None:
        """Open the live scene in the system's web browser (only when asked)."""
        self.recorder.open()

    def close(self) -> None:
        """Stop the live server, if any."""
        self.recorder.close()

    def __enter__(self) -> RobotScene:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def tool_pose(self, q: Any) -> tuple[np.ndarray, np.ndarray]:
        """Tool rotation ``(3, 3)`` (tool to world) and position ``(3,)`` [m] at configuration ``q``."""
        model, data = self.visualizer.model, self.visualizer.data
        pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
        placement = data.oMf[self._tool_id]
        return placement.rotation.copy(), placement.translation.copy()

    def display(self, q: Any) -> None:
        """Place the robot at configuration ``q`` [rad] and both triads at its tool frame."""
        q = self.robot.check_configuration(q)
        self.visualizer.display(q)
        rotation, position = self.tool_pose(q)
        self.set_triad("tool", rotation, position)
        self.set_triad("reference", rotation, position)

    def set_triad(self, name: str, rotation: Any, position: Any) -> None:
        """Draw (or move) the ``"tool"`` or ``"reference"`` triad at a pose (tool-to-world, [m])."""
        if name not in ("tool", "reference"):
            raise InputError(f"triad name must be 'tool' or 'reference', got '{name}'", item="name")
        node = self._viewer[NODE_PATHS[name]]
        if name not in self._drawn:
            node.set_object(mg.triad(_TOOL_TRIAD if name == "tool" else _REFERENCE_TRIAD))
            self._drawn.add(name)
        node.set_transform(_homogeneous(np.asarray(rotation, float), np.asarray(position, float)))

    def add_waypoints(self, rotations: Any, positions: Any) -> None:
        """A triad at every waypoint: ``rotations`` ``(n, 3, 3)``, ``positions`` ``(n, 3)`` or ``(3,)`` [m].

        Replaces earlier waypoint triads. A single position is used for every waypoint (an
        orientation-only reference shown at the tool start position).
        """
        rotations = np.asarray(rotations, dtype=float)
        if rotations.ndim != 3 or rotations.shape[1:] != (3, 3):
            raise InputError(
                f"waypoint rotations must have shape (n, 3, 3), got {rotations.shape}", item="rotations"
            )
        positions = np.asarray(positions, dtype=float)
        if positions.shape == (3,):
            positions = np.broadcast_to(positions, (len(rotations), 3))
        if positions.shape != (len(rotations), 3):
            raise InputError(
                f"expected {len(rotations)} waypoint positions of shape (3,), got shape {positions.shape}",
                item="positions",
            )
        self._viewer[NODE_PATHS["waypoints"]].delete()
        for i, (rotation, position) in enumerate(zip(rotations, positions, strict=True)):
            node = self._viewer[f"{NODE_PATHS['waypoints']}/{i}"]
            node.set_object(mg.triad(_WAYPOINT_TRIAD))
            node.set_transform(_homogeneous(rotation, position))

    def add_obstacles(self, obstacles: Any) -> None:
        """Draw :class:`~planner.collision.Obstacle` objects under ``/meshcat/obstacles/<name>`` (a plane as
        a 4 m square slab 1 cm thick on its boundary; replaces earlier obstacles)."""
        self._viewer[NODE_PATHS["obstacles"]].delete()
        material = mg.MeshLambertMaterial(color=_OBSTACLE_COLOR, opacity=0.6, transparent=True)
        for o in obstacles:
            node = self._viewer[f"{NODE_PATHS['obstacles']}/{o.name}"]
            T = _homogeneous(np.asarray(o.rotation), np.asarray(o.position))
            # Meshcat's cylinders are along their y axis: turn y into z
            y_to_z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
            if o.shape == "box":
                node.set_object(mg.Box(list(o.size)), material)
            elif o.shape == "sphere":
                node.set_object(mg.Sphere(o.size[0]), material)
            elif o.shape in ("cylinder", "capsule"):
                r, length = o.size
                node["body"].set_object(mg.Cylinder(length, r), material)
                node["body"].set_transform(y_to_z)
                if o.shape == "capsule":
                    for end, z in (("a", -length / 2), ("b", length / 2)):
                        node[end].set_object(mg.Sphere(r), material)
                        node[end].set_transform(_homogeneous(np.eye(3), np.array([0.0, 0.0, z])))
            elif o.shape == "plane":
                n, off = np.array(o.size[:3]), o.size[3]
                R = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), n).matrix()
                T = _homogeneous(R, n * (off - 0.005))
                node.set_object(mg.Box([4.0, 4.0, 0.01]), material)
            else:
                mesh = str(o.mesh)
                kinds = {".obj": mg.ObjMeshGeometry, ".dae": mg.DaeMeshGeometry}
                kind = kinds.get(Path(mesh).suffix.lower(), mg.StlMeshGeometry)
                geom = kind.from_file(mesh)
                node.set_object(geom, material)
                T = T @ np.diag([*o.scale, 1.0])
            node.set_transform(T)

    def mark_closest(self, name: str, point_a: Any, point_b: Any) -> None:
        """Mark a pair's closest points (world, [m]): a red segment between them and a dot on each, under
        ``/meshcat/collision/closest/<name>``."""
        a, b = _vector3(point_a, "point_a"), _vector3(point_b, "point_b")
        self._viewer[NODE_PATHS["closest"]].delete()
        node = self._viewer[f"{NODE_PATHS['closest']}/{name}"]
        pts = np.ascontiguousarray(np.stack([a, b]).T.astype(np.float32))
        line = mg.Line(mg.PointsGeometry(pts), mg.LineBasicMaterial(color=_CLOSEST_COLOR))
        node["segment"].set_object(line)
        for key, p in (("a", a), ("b", b)):
            node[key].set_object(mg.Sphere(0.008), mg.MeshLambertMaterial(color=_CLOSEST_COLOR))
            node[key].set_transform(_homogeneous(np.eye(3), p))

    def add_path(self, name: str, points: Any) -> None:
        """Draw ``"tool"`` or ``"reference"`` path through ``points`` ``(m, 3)`` [m] as a line."""
        if name not in ("tool", "reference"):
            raise InputError(f"path name must be 'tool' or 'reference', got '{name}'", item="name")
        pts = np.asarray(points, dtype=np.float32)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
            raise InputError(f"path points must have shape (m >= 2, 3), got {pts.shape}", item="points")
        color = _TOOL_PATH_COLOR if name == "tool" else _REFERENCE_PATH_COLOR
        self._viewer[NODE_PATHS[f"{name}_path"]].set_object(
            mg.Line(mg.PointsGeometry(np.ascontiguousarray(pts.T)), mg.LineBasicMaterial(color=color))
        )

    def animate(
        self,
        t: Any,
        q: Any,
        *,
        reference_rotation: Any = None,
        reference_position: Any = None,
        fps: float = 30.0,
        play: bool = True,
        repetitions: int = 1,
    ) -> np.ndarray:
        """Replay a joint trajectory as a Meshcat animation of the links and both triads.

        Args:
            t: sample times [s], ``(N,)``, increasing.
            q: configurations [rad], ``(N, nq)``.
            reference_rotation: reference attitude ``(N, 3, 3)`` for the reference triad (None: the
                reference triad follows the tool).
            reference_position: reference position ``(N, 3)`` [m] (None: the achieved tool position).
            fps: frame rate of the replay [1/s]; the samples nearest to ``k / fps`` are kept (and the
                last one), so a 1 kHz run of 10 s gives about 300 frames, not 10000.
            play: start playing when the page opens.
            repetitions: how many times the page plays it.

        Returns:
            The indices of the samples used as frames.
        """
        t = np.asarray(t, dtype=float)
        q = np.asarray(q, dtype=float)
        nq = self.visualizer.model.nq
        if t.ndim != 1 or len(t) < 1 or q.shape != (len(t), nq):
            raise InputError(
                f"expected t of shape (N,) and q of shape (N, {nq}), got {t.shape} and {q.shape}", item="q"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
            raise InputError("t and q must be finite to animate", item="q")
        if np.any(np.diff(t) <= 0):
            raise InputError("t must be strictly increasing to animate", item="t")
        if not np.isfinite(fps) or fps <= 0:
            raise InputError(f"fps must be positive, got {fps}", item="fps")
        frames = frame_indices(t, fps)
        model, data = self.visualizer.model, self.visualizer.data
        gmodel, gdata = self.visualizer.visual_model, self.visualizer.visual_data
        anim = Animation(default_framerate=fps)
        paths = [f"{NODE_PATHS['robot']}/{g.name}" for g in gmodel.geometryObjects]
        paths += [NODE_PATHS["tool"], NODE_PATHS["reference"]]
        rotations = np.empty((len(frames), len(paths), 3, 3))
        positions = np.empty((len(frames), len(paths), 3))
        for row, i in enumerate(frames):
            pin.forwardKinematics(model, data, q[i])
            pin.updateFramePlacements(model, data)
            pin.updateGeometryPlacements(model, data, gmodel, gdata)
            tool = data.oMf[self._tool_id]
            poses = [(m.rotation, m.translation) for m in gdata.oMg] + [(tool.rotation, tool.translation)]
            r_ref = tool.rotation if reference_rotation is None else np.asarray(reference_rotation[i])
            p_ref = tool.translation if reference_position is None else np.asarray(reference_position[i])
            for col, (r, p) in enumerate([*poses, (r_ref, p_ref)]):
                rotations[row, col], positions[row, col] = r, p
        # one scipy call for every key's quaternion (a call per key cost 0.15 ms, 0.25 s for the demo)
        quats = Rotation.from_matrix(rotations.reshape(-1, 3, 3)).as_quat().reshape(*positions.shape[:2], 4)
        for row, i in enumerate(frames):
            frame = float((t[i] - t[0]) * fps)  # key time = frame / fps = t[i] - t[0]
            with anim.at_frame(self._viewer, frame) as f:
                for col, path in enumerate(paths):
                    node = f[path]
                    node.set_property("position", "vector3", positions[row, col].tolist())
                    node.set_property("quaternion", "quaternion", quats[row, col].tolist())
        self.display(q[0])
        if reference_rotation is not None or reference_position is not None:
            r0 = self.tool_pose(q[0])
            self.set_triad(
                "reference",
                r0[0] if reference_rotation is None else reference_rotation[0],
                r0[1] if reference_position is None else reference_position[0],
            )
        self._viewer.set_animation(anim, play=play, repetitions=repetitions)
        return frames

    def static_html(self) -> str:
        """The scene (with its animation) as one self-contained HTML page that opens offline."""
        return self.recorder.html(title=f"orientation-planner: {self.robot.name}")

    def save_html(self, path: Any) -> Path:
        """Write :meth:`static_html` to ``path`` (atomically) and return the path."""
        return atomic_write(path, self.static_html())


def frame_indices(t: np.ndarray, fps: float) -> np.ndarray:
    """Indices of the samples nearest to ``t[0] + k / fps`` (k = 0, 1, ...), plus the last sample."""
    t = np.asarray(t, dtype=float)
    grid = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * fps)) + 1) / fps
    idx = np.clip(np.searchsorted(t, grid), 0, len(t) - 1)
    prev = np.clip(idx - 1, 0, len(t) - 1)
    idx = np.where(np.abs(t[prev] - grid) <= np.abs(t[idx] - grid), prev, idx)
    return np.unique(np.append(idx, len(t) - 1))


def waypoint_frames(reference: Any, start_position: Any = None) -> tuple[np.ndarray, np.ndarray] | None:
    """Waypoint rotations ``(n, 3, 3)`` and positions ``(n, 3)`` of a reference trajectory.

    The waypoint times are ``reference.times`` (or those of its ``orientation`` part); the poses are
    sampled there. A reference without positions gets ``start_position`` at every waypoint. Returns
    None when the reference has no waypoint times.
    """
    times = getattr(reference, "times", None)
    if times is None:
        times = getattr(getattr(reference, "orientation", None), "times", None)
    if times is None:
        return None
    sample = reference.sample(np.asarray(times, dtype=float))
    rotations = np.asarray(sample.rotation, dtype=float)
    position = getattr(sample, "position", None)
    if position is None:
        if start_position is None:
            return None
        position = np.broadcast_to(np.asarray(start_position, dtype=float), (len(rotations), 3))
    return rotations, np.asarray(position, dtype=float)


def show_tracking(
    result: Any,
    robot: Any,
    *,
    reference: Any = None,
    fps: float = 30.0,
    serve: bool = False,
    play: bool = True,
    obstacles: Any = None,
) -> RobotScene:
    """The scene of a tracking run: robot replay, both triads, the waypoints and the tool path.

    Args:
        result: a tracking result with ``t (N,)``, ``q (N, nq)``, ``position (N, 3)`` and
            ``reference_rotation (N, 3, 3)`` (``reference_position (N, 3)`` used when present).
        robot: the robot that was tracked (``result.robot_name`` must match when present).
        reference: the reference trajectory, for the waypoint triads (its ``times``); None draws none.
        fps: replay frame rate [1/s].
        serve: also serve the scene live (see :class:`RobotScene`).
        play: start the replay when the page opens.
        obstacles: :class:`~planner.collision.Obstacle` objects to draw; the closest pair of a run with
            clearances is marked at its closest approach.
    """
    name = getattr(result, "robot_name", None)
    if name is not None and name != robot.name:
        raise InputError(
            f"the tracking result is for robot '{name}', but robot '{robot.name}' was given", item="robot"
        )
    scene = RobotScene(robot, serve=serve)
    position = np.asarray(result.position, dtype=float)
    reference_position = getattr(result, "reference_position", None)
    if reference is not None:
        frames = waypoint_frames(reference, start_position=position[0])
        if frames is not None:
            scene.add_waypoints(*frames)
    if obstacles:
        scene.add_obstacles(obstacles)
    clearance = getattr(result, "clearance", None)
    if clearance is not None and clearance.closest_points is not None:
        a, b, _ = clearance.closest
        scene.mark_closest(f"{a}-{b}", *clearance.closest_points)
    if len(position) >= 2:  # a one-tick run has no path to draw
        scene.add_path("tool", position)
    if reference_position is not None and len(reference_position) >= 2:
        reference_position = np.asarray(reference_position, dtype=float)
        if np.ptp(reference_position, axis=0).max() > 1e-6:
            scene.add_path("reference", reference_position)
    scene.animate(
        result.t,
        result.q,
        reference_rotation=result.reference_rotation,
        reference_position=reference_position,
        fps=fps,
        play=play,
    )
    return scene
