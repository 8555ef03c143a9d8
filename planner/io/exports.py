"""Exports of a validated tracking run: CSV, a ROS 2 bag (MCAP) and a URScript program.

:func:`export` writes, into one folder, each file atomically:

- ``joint_trajectory.csv`` (``"csv"``): one row per tick, ``t`` [s], then ``q`` [rad], ``v`` [rad/s] and
  ``a`` [rad/s^2] of every joint, under ``#`` comment lines carrying the run and its verdict. ``q[k]``
  is the joint position at ``t[k]``, ``v[k]`` the velocity applied over ``[t[k], t[k] + dt]`` (so
  ``q[k+1] = q[k] + v[k] dt``) and ``a[k] = (v[k] - v[k-1]) / dt`` (``v[-1] = 0``, the rest before the
  run). Numbers are written with 17 significant digits: they read back bit for bit.
- ``trajectory.mcap`` (``"rosbag"``): a rosbag2 in MCAP storage written with the ``rosbags`` package
  (no ROS install; ``pip install orientation-planner[export]``), one file that ``ros2 bag play``,
  Foxglove and ``rosbags.rosbag2.Reader`` open. Topics: ``/joint_trajectory``
  (``trajectory_msgs/msg/JointTrajectory``, one message with every tick as a point:
  ``time_from_start`` = ``t[k] - t[0]``, positions, velocities, accelerations as in the CSV);
  ``/tool_pose`` and ``/reference_pose`` (``geometry_msgs/msg/PoseStamped``, one per tick: the
  achieved and the reference tool pose in the world/base frame, quaternion ``(x, y, z, w)``);
  ``/validation_summary`` (``std_msgs/msg/String``, the summary as JSON). Message stamps are
  ``start_time_ns + (t[k] - t[0])`` [ns].
- ``program.script`` (``"urscript"``, UR robots only): a URScript program that moves to the first
  point with ``movej`` and then streams ``servoj(q, t=period, lookahead_time, gain)`` through the run's
  positions sampled every ``period`` (default 0.008 s, the CB3 controller's 125 Hz; 0.002 s for an
  e-Series), in the controller's joint order (base, shoulder, elbow, wrist 1, 2, 3) and in radians,
  under a header comment carrying the validation summary.

A run that did not pass is refused (:class:`ExportRefusedError`, with the reasons) unless
``force=True``; a forced export says ``NOT PASSED`` in every file's header.

``rosbags`` is imported only by :func:`write_rosbag`, so the rest works without it.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from planner.errors import InputError, PlannerError
from planner.io.files import atomic_write

__all__ = ["FILE_NAMES", "FORMATS", "UR_JOINTS", "ExportRefusedError", "export", "parse_formats", "write_csv",
           "write_rosbag", "write_urscript"]  # fmt: skip

#: export format -> file name in the output folder
FILE_NAMES = {"csv": "joint_trajectory.csv", "rosbag": "trajectory.mcap", "urscript": "program.script"}
FORMATS = tuple(FILE_NAMES)
#: the joint order of UR controllers (and of the UR URDFs of example-robot-data)
UR_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
             "wrist_3_joint")  # fmt: skip


class ExportRefusedError(PlannerError):
    """The run did not pass its validation and ``force`` was not given (``reasons`` says why)."""

    def __init__(self, message: str, *, reasons: Sequence[str] = ()) -> None:
        super().__init__(message)
        self.reasons = tuple(reasons)


def _verdict(summary: dict[str, Any]) -> str:
    if summary.get("passed"):
        return "PASSED"
    return "NOT PASSED, exported with force: " + "; ".join(summary.get("reasons", []))


def _header(result: Any, summary: dict[str, Any]) -> list[str]:
    return [
        f"orientation-planner export: robot {result.robot_name}, tool frame {result.tool_frame}, "
        f"{len(result)} ticks of {result.dt:g} s, solver {result.solver}, position {result.position_mode}",
        f"validation: {_verdict(summary)}",
    ]


def _summary_lines(summary: dict[str, Any]) -> list[str]:
    """``key: value`` lines of the summary's figures (the tolerances and reasons on their own lines)."""
    lines = []
    for key, value in summary.items():
        if key in ("reasons", "tolerances"):
            continue
        lines.append(f"  {key}: {value:.6g}" if isinstance(value, float) else f"  {key}: {value}")
    for key, value in summary.get("tolerances", {}).items():
        lines.append(f"  tolerance {key}: {value:g}")
    lines.extend(f"  reason: {r}" for r in summary.get("reasons", []))
    return lines


def write_csv(result: Any, path: str | os.PathLike[str], summary: dict[str, Any]) -> Path:
    """Write ``joint_trajectory.csv`` (see the module docstring for the columns and their meaning)."""
    names = result.joint_names
    cols = ["t [s]", *(f"q_{n} [rad]" for n in names), *(f"v_{n} [rad/s]" for n in names),
            *(f"a_{n} [rad/s^2]" for n in names)]  # fmt: skip
    table = np.column_stack([result.t, result.q, result.v, result.joint_acceleration()])
    comments = [*_header(result, summary),
                "q[k]: joint position at t[k] [rad]; v[k]: velocity applied over [t[k], t[k] + dt] [rad/s]; "
                "a[k] = (v[k] - v[k-1]) / dt [rad/s^2], v[-1] = 0"]  # fmt: skip

    def write(fh: Any) -> None:
        for line in comments:
            fh.write(f"# {line}\n")
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, table, delimiter=",", fmt="%.17g")

    return atomic_write(path, write)


def _ur_order(result: Any) -> np.ndarray:
    """Column indices putting the result's joints in the UR controller's order."""
    names = list(result.joint_names)
    missing = [j for j in UR_JOINTS if j not in names]
    if missing or len(names) != len(UR_JOINTS):
        raise InputError(f"URScript export is for UR robots (joints {', '.join(UR_JOINTS)}); robot "
                         f"'{result.robot_name}' has joints {', '.join(names)}", item="urscript")  # fmt: skip
    return np.array([names.index(j) for j in UR_JOINTS])


def _servo_indices(n: int, dt: float, period: float) -> np.ndarray:
    step = period / dt
    if not (math.isfinite(period) and period > 0) or abs(step - round(step)) > 1e-6 or round(step) < 1:
        raise InputError(f"urscript_period must be a positive whole multiple of the run's dt {dt:g} s, got "
                         f"{period!r} s", item="urscript_period")  # fmt: skip
    idx = np.arange(0, n, round(step))
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def write_urscript(
    result: Any,
    path: str | os.PathLike[str],
    summary: dict[str, Any],
    *,
    period: float = 0.008,
    lookahead_time: float = 0.1,
    gain: float = 300.0,
) -> Path:
    """Write ``program.script``: ``movej`` to the start, then ``servoj`` every ``period`` [s].

    Args:
        period: servo period [s], a whole multiple of the run's ``dt`` (0.008: CB3, 125 Hz; 0.002:
            e-Series, 500 Hz); the run's positions are taken every ``period / dt`` ticks, and the last
            one (reached one servo step after the previous point, so the end is exact in position and
            early by less than ``period``).
        lookahead_time: ``servoj``'s look-ahead [s] (0.03 to 0.2), smoothing the path.
        gain: ``servoj``'s proportional gain (100 to 2000).
    """
    for name, value, lo, hi in (("lookahead_time", lookahead_time, 0.03, 0.2), ("gain", gain, 100.0, 2000.0)):
        if not (isinstance(value, (int, float)) and lo <= value <= hi):
            raise InputError(f"servoj {name} must be in [{lo:g}, {hi:g}] (URScript manual), got {value!r}",
                             item=name)  # fmt: skip
    order = _ur_order(result)
    idx = _servo_indices(len(result), result.dt, period)
    q = np.asarray(result.q)[idx][:, order]
    fmt = lambda row: "[" + ", ".join(f"{x:.10f}" for x in row) + "]"  # noqa: E731
    lines = [f"# {line}" for line in _header(result, summary)]
    lines += ["# joint order: base, shoulder, elbow, wrist 1, wrist 2, wrist 3 [rad]",
              f"# {len(idx)} servoj points every {period:g} s (every {round(period / result.dt)} ticks "
              f"of the run), lookahead_time {lookahead_time:g} s, gain {gain:g}",
              "# validation summary:", *(f"#{line}" for line in _summary_lines(summary)),
              "def orientation_planner_trajectory():",
              f"  movej({fmt(q[0])}, a=0.5, v=0.3)"]  # fmt: skip
    servo = f"t={period:g}, lookahead_time={lookahead_time:g}, gain={gain:g}"
    lines += [f"  servoj({fmt(row)}, {servo})" for row in q]
    lines += ["  stopj(2.0)", "end", "orientation_planner_trajectory()", ""]
    return atomic_write(path, "\n".join(lines))


def _pose_msg(ts: Any, stamp_ns: int, frame: str, quat_xyzw: np.ndarray, position: np.ndarray) -> Any:
    m = ts.types
    x, y, z, w = (float(v) for v in quat_xyzw)
    header = m["std_msgs/msg/Header"](stamp=m["builtin_interfaces/msg/Time"](
        sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id=frame)  # fmt: skip
    point = m["geometry_msgs/msg/Point"](*(float(p) for p in position))
    quat = m["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)
    pose = m["geometry_msgs/msg/Pose"](position=point, orientation=quat)
    return m["geometry_msgs/msg/PoseStamped"](header=header, pose=pose)


def _trajectory_msg(ts: Any, result: Any, start_ns: int, frame: str) -> Any:
    m = ts.types
    rel = np.asarray(result.t) - result.t[0]
    acc = result.joint_acceleration()
    points = []
    for k in range(len(result)):
        ns = round(rel[k] * 1e9)
        points.append(m["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=np.array(result.q[k], dtype=np.float64),
            velocities=np.array(result.v[k], dtype=np.float64),
            accelerations=np.array(acc[k], dtype=np.float64), effort=np.zeros(0, dtype=np.float64),
            time_from_start=m["builtin_interfaces/msg/Duration"](sec=ns // 10**9, nanosec=ns % 10**9),
        ))  # fmt: skip
    header = m["std_msgs/msg/Header"](stamp=m["builtin_interfaces/msg/Time"](
        sec=start_ns // 10**9, nanosec=start_ns % 10**9), frame_id=frame)  # fmt: skip
    return m["trajectory_msgs/msg/JointTrajectory"](header=header, joint_names=list(result.joint_names),
                                                    points=points)  # fmt: skip


def write_rosbag(result: Any, path: str | os.PathLike[str], summary: dict[str, Any], *,
                 start_time_ns: int = 0, frame_id: str = "world") -> Path:  # fmt: skip
    """Write ``trajectory.mcap``, a rosbag2 in MCAP storage (topics in the module docstring).

    Args:
        start_time_ns: stamp of the run's first tick [ns since the epoch].
        frame_id: the frame of the poses and of the trajectory header (the robot's base / world).
    """
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise InputError("the rosbag export needs the rosbags package: pip install "
                         "'orientation-planner[export]'", item="rosbag") from None  # fmt: skip
    from scipy.spatial.transform import Rotation

    ts = get_typestore(Stores.ROS2_HUMBLE)
    quats = {"/tool_pose": Rotation.from_matrix(result.rotation).as_quat(),
             "/reference_pose": Rotation.from_matrix(result.reference_rotation).as_quat()}  # fmt: skip
    positions = {"/tool_pose": result.position, "/reference_pose": result.reference_position}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
    bag = tmp / path.stem  # the MCAP storage names its file after the bag folder
    try:
        rel_ns = np.rint((np.asarray(result.t) - result.t[0]) * 1e9).astype(np.int64) + int(start_time_ns)
        with Writer(bag, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
            topics = {"/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
                      "/tool_pose": "geometry_msgs/msg/PoseStamped",
                      "/reference_pose": "geometry_msgs/msg/PoseStamped",
                      "/validation_summary": "std_msgs/msg/String"}  # fmt: skip
            conn = {t: writer.add_connection(t, mt, typestore=ts) for t, mt in topics.items()}

            def put(topic: str, stamp: int, msg: Any) -> None:
                writer.write(conn[topic], int(stamp), ts.serialize_cdr(msg, topics[topic]))

            put("/validation_summary", rel_ns[0], ts.types["std_msgs/msg/String"](data=json.dumps(summary)))
            put("/joint_trajectory", rel_ns[0], _trajectory_msg(ts, result, int(rel_ns[0]), frame_id))
            for k in range(len(result)):
                for topic in ("/tool_pose", "/reference_pose"):
                    msg = _pose_msg(ts, int(rel_ns[k]), frame_id, quats[topic][k], positions[topic][k])
                    put(topic, rel_ns[k], msg)
        os.replace(bag / f"{bag.name}.mcap", path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return path


def parse_formats(formats: str | Sequence[str]) -> list[str]:
    """The export formats asked for (a list or a comma-separated string), checked, duplicates dropped."""
    given = formats.split(",") if isinstance(formats, str) else list(formats)
    if not given or any(not isinstance(f, str) or not f.strip() for f in given):
        raise InputError(f"export formats must be non-empty names, got {formats!r}; formats: "
                         f"{', '.join(FORMATS)}", item="export")  # fmt: skip
    items = [f.strip().lower() for f in given]
    bad = [f for f in items if f not in FILE_NAMES]
    if bad:
        raise InputError(f"unknown export format {', '.join(bad)}; formats: {', '.join(FORMATS)}",
                         item="export")  # fmt: skip
    return list(dict.fromkeys(items))


def _check_start_time_ns(value: Any, span: float) -> None:
    """A bag's first stamp: a whole number of nanoseconds >= 0 whose last stamp fits an int64."""
    top = 2**63 - 1 - math.ceil(span * 1e9)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= int(value) <= top:
        raise InputError(f"start_time_ns must be a whole number of nanoseconds in [0, {top}], got {value!r}",
                         item="start_time_ns")  # fmt: skip


def export(
    result: Any,
    out_dir: str | os.PathLike[str],
    formats: str | Sequence[str] | None = None,
    *,
    tolerances: Any = None,
    force: bool = False,
    urscript_period: float = 0.008,
    start_time_ns: int = 0,
) -> dict[str, Path]:
    """Write the exports of ``result`` into ``out_dir``; returns ``{format: path}``.

    Args:
        result: a :class:`planner.TrackingResult`.
        formats: any of ``"csv"``, ``"rosbag"``, ``"urscript"`` (a list or a comma-separated string);
            None: all that apply (``urscript`` only for a UR robot).
        tolerances: the :class:`planner.Tolerances` the run is judged by (default ones).
        force: export a run that did not pass (the files say so).
        urscript_period: servo period of the URScript program [s] (see :func:`write_urscript`).
        start_time_ns: stamp of the first tick in the bag [ns].

    Raises:
        ExportRefusedError: the run did not pass and ``force`` is False (nothing is written).
        InputError: an unknown format, a URScript for a robot that is not a UR, a bad period, a bad
            ``start_time_ns`` (nothing is written).
    """
    if not isinstance(force, (bool, np.bool_)):  # force="no" is truthy: it exported a failed run
        raise InputError(f"force must be True or False, got {force!r}", item="force")
    asked = parse_formats(FORMATS if formats is None else formats)
    summary = result.summary(tolerances)
    if not summary["passed"] and not force:
        raise ExportRefusedError("refusing to export a run that did not pass its validation ("
                                 + "; ".join(summary["reasons"]) + "); pass force=True (--force-export) "
                                 "to export it anyway", reasons=summary["reasons"])  # fmt: skip
    if formats is None and not set(result.joint_names) >= set(UR_JOINTS):
        asked.remove("urscript")
    if "rosbag" in asked:  # check before writing anything
        _check_start_time_ns(start_time_ns, float(result.t[-1] - result.t[0]))
    if "urscript" in asked:
        _ur_order(result)
        _servo_indices(len(result), result.dt, urscript_period)
    out = Path(out_dir)
    paths: dict[str, Path] = {}
    for fmt in asked:
        path = out / FILE_NAMES[fmt]
        if fmt == "csv":
            paths[fmt] = write_csv(result, path, summary)
        elif fmt == "rosbag":
            paths[fmt] = write_rosbag(result, path, summary, start_time_ns=start_time_ns)
        else:
            paths[fmt] = write_urscript(result, path, summary, period=urscript_period)
    return paths
