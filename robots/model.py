"""Building a :class:`robots.Robot` from a registered definition or a user's URDF: one path for both.

Steps: read the models (example-robot-data's loader steps, or a URDF through Pinocchio's parser; the
visual model's display meshes referenced by file, not parsed: :mod:`robots.visuals`), lock the
definition's joints, add the tool-offset frame, check the frame and the joints, settle the
acceleration limits and the home posture. Every model is built fresh here, so frames added to it
touch no caller's model.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from planner.errors import InputError, LimitError, SingularityError
from robots import (
    _DEFAULT_ACC_SOURCE,
    DEFAULT_ACCELERATION_TIME,
    HOME_SIGMA_MIN,
    Robot,
    RobotSpec,
)
from robots.home import compute_home, sigma_min

__all__ = ["build_robot", "load_registered", "load_urdf", "parse_tool_offset"]


@dataclass(frozen=True)
class Models:
    """The Pinocchio models of one robot, where they were read from, and the SRDF home if any."""

    model: Any
    visual: Any
    collision: Any
    source: str
    srdf_home: np.ndarray | None = None


def read_urdf(path: str, package_dirs: list[str]) -> tuple[Any, Any, Any]:
    """``(model, collision, visual)`` of a URDF, as ``pinocchio.buildModelsFromUrdf`` reads them, the
    visual model's display meshes referenced by file instead of parsed (:mod:`robots.visuals`)."""
    import pinocchio as pin

    from robots.visuals import visual_model

    model = pin.buildModelFromUrdf(path)
    collision = pin.buildGeomFromUrdf(model, path, pin.COLLISION, package_dirs=package_dirs)
    return model, collision, visual_model(model, path, package_dirs)


def load_registered(spec: RobotSpec) -> Models:
    """Read a registered robot's models from the installed example-robot-data."""
    if spec.urdf:
        from example_robot_data.robots_loader import getModelPath

        root = Path(getModelPath(spec.urdf.split("/", 1)[0]))
        path = root / spec.urdf
        model, collision, visual = read_urdf(str(path), [str(root.parent.parent)])
        return Models(model, visual, collision, os.path.normpath(str(path)))
    model, visual, collision, urdf = _example_robot(spec.loader_name)
    return Models(model, visual, collision, os.path.normpath(str(urdf)) if urdf else "")


#: the example-robot-data releases whose ``RobotLoader`` steps :func:`_example_robot` repeats (checked
#: against the loader by ``tests/test_visuals.py``); any other release's loader is run as it is
_ERD_STEPS_CHECKED = ("4.", "5.")


def _example_robot_data_version() -> str:
    from importlib import metadata

    try:
        return metadata.version("example-robot-data")
    except metadata.PackageNotFoundError:
        return ""


def _example_robot(name: str) -> tuple[Any, Any, Any, str]:
    """``(model, visual, collision, urdf path)`` of example-robot-data's robot ``name``.

    The steps of its ``RobotLoader`` (example-robot-data 4.x-5.x, :data:`_ERD_STEPS_CHECKED`): the URDF
    with the package folder two levels above its model path; with an SRDF, its rotor parameters where the
    loader has them, its reference configurations, then every collision pair but those the SRDF
    disables. The visual meshes are referenced, not parsed (:func:`read_urdf`: 0.5 s of the UR5's
    0.55 s load). A loader that does more (its own ``__init__``, an SDF file, a free-flyer base) is
    run as it is. ``tests/test_visuals.py`` compares both ways for every registered robot."""
    import example_robot_data
    import pinocchio as pin
    from example_robot_data import robots_loader
    from example_robot_data.utils import RobotLoader, getModelPath, readParamsFromSrdf

    cls = robots_loader.ROBOTS.get(name)
    checked = _example_robot_data_version().startswith(_ERD_STEPS_CHECKED)
    if (not checked or cls is None or cls.__init__ is not RobotLoader.__init__ or not cls.urdf_filename
            or cls.sdf_filename or cls.free_flyer):  # fmt: skip
        loaded = example_robot_data.load(name)  # unknown names raise its own error
        return loaded.model, loaded.visual_model, loaded.collision_model, getattr(loaded, "urdf", "") or ""
    df_path = os.path.join(cls.path, cls.urdf_subpath, cls.urdf_filename)
    model_path = cls.model_path or getModelPath(df_path)
    urdf = os.path.join(model_path, df_path)
    model, collision, visual = read_urdf(urdf, [os.path.join(model_path, "../..")])
    if cls.srdf_filename:
        srdf = os.path.join(model_path, cls.path, cls.srdf_subpath, cls.srdf_filename)
        readParamsFromSrdf(model, srdf, False, cls.has_rotor_parameters, cls.ref_posture)
        collision.addAllCollisionPairs()
        pin.removeCollisionPairs(model, collision, srdf, False)
    return model, visual, collision, os.path.join(getModelPath(cls.path), df_path)


def load_urdf(
    path: str | os.PathLike[str], *, package_dirs: Any, srdf: Any, tool_frame: str | None
) -> tuple[Models, RobotSpec]:
    """Read a user's URDF (fixed base) and optional SRDF; the spec states the defaults used."""
    urdf = Path(path)
    if not urdf.is_file():
        raise InputError(f"URDF file not found: {urdf}", item="urdf")
    dirs = [str(d) for d in ([package_dirs] if isinstance(package_dirs, (str, os.PathLike))
                             else (package_dirs or []))]  # fmt: skip
    for d in dirs:
        if not Path(d).is_dir():
            raise InputError(f"package_dirs: {d} is not a folder", item="package_dirs")
    parser_said: list[str] = []
    try:
        with _native_stderr(parser_said):
            model, collision, visual = read_urdf(str(urdf), dirs or [str(urdf.parent)])
    except (ValueError, RuntimeError, OSError) as exc:
        reason = f"{exc}{_parser_details(parser_said)}"
        raise InputError(f"cannot read the URDF {urdf}: {reason}", item="urdf") from None
    if parser_said:  # a model that loads: the parser's warnings still reach the user, once
        print(parser_said[0], end="", file=sys.stderr, flush=True)
    srdf_home = _srdf_home(model, srdf) if srdf is not None else None
    frame = tool_frame or model.frames[len(model.frames) - 1].name
    spec = RobotSpec(name=model.name or urdf.stem, loader_name="", tool_frame=frame, home=None,
                     acceleration_limit=None, acceleration_limit_source=_DEFAULT_ACC_SOURCE,
                     description=f"from {urdf}")  # fmt: skip
    return Models(model, visual, collision, os.path.normpath(str(urdf.resolve())), srdf_home), spec


@contextlib.contextmanager
def _native_stderr(said: list[str]) -> Iterator[None]:
    """Catch what native code (urdfdom's parser) writes to file descriptor 2 while the block runs, so
    that its ``Error: ...`` lines become part of the one message the caller raises instead of raw lines
    on the terminal; the text (if any) is appended to ``said``."""
    sys.stderr.flush()
    with tempfile.TemporaryFile() as sink:
        saved = os.dup(2)
        try:
            os.dup2(sink.fileno(), 2)
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            text = sink.read().decode("utf-8", "replace")
            if text.strip():
                said.append(text)


def _parser_details(said: list[str]) -> str:
    """The parser's own error lines, without its source locations ("at line 607 in .../joint.cpp")."""
    lines = [ln.strip() for text in said for ln in text.splitlines()]
    kept = [re.sub(r"^Error:\s*", "", ln) for ln in lines if ln and not re.match(r"at line \d+ in ", ln)]
    return "".join(f"; {ln}" for ln in kept)


def _srdf_home(model: Any, srdf: Any) -> np.ndarray | None:
    import pinocchio as pin

    path = Path(srdf)
    if not path.is_file():
        raise InputError(f"SRDF file not found: {path}", item="srdf")
    try:
        pin.loadReferenceConfigurations(model, str(path), False)
    except (ValueError, RuntimeError) as exc:
        raise InputError(f"cannot read the SRDF {path}: {exc}", item="srdf") from None
    for entry in model.referenceConfigurations:
        if entry.key() == "home":
            return np.array(entry.data(), dtype=float)
    return None


def parse_tool_offset(value: Any) -> np.ndarray:
    """A tool offset as a ``(4, 4)`` homogeneous matrix [m]: from a ``pinocchio.SE3``, a ``(4, 4)``
    matrix, or ``(x, y, z, rx, ry, rz)`` [m, rad] (rotation vector: axis times angle).

    Raises:
        InputError: anything else, a non-finite entry, or a matrix whose rotation block is not a
            rotation (``max|R^T R - I| > 1e-6`` or ``det R <= 0``) or whose last row is not 0 0 0 1.
    """
    import pinocchio as pin

    if hasattr(value, "homogeneous"):
        return np.array(value.homogeneous, dtype=float)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"tool_offset must be an SE3, a 4x4 matrix or (x, y, z, rx, ry, rz) [m, rad], got "
                         f"{value!r:.80}", item="tool_offset") from None  # fmt: skip
    if arr.shape not in ((6,), (4, 4)):
        raise InputError(f"tool_offset must be (x, y, z, rx, ry, rz) [m, rad] or a 4x4 matrix, got shape "
                         f"{arr.shape}", item="tool_offset")  # fmt: skip
    if not np.all(np.isfinite(arr)):
        raise InputError(f"tool_offset must be finite, got {arr.tolist()}", item="tool_offset")
    if arr.shape == (6,):
        out = np.eye(4)
        out[:3, :3] = pin.exp3(arr[3:])
        out[:3, 3] = arr[:3]
        return out
    rot = arr[:3, :3]
    err = float(np.abs(rot.T @ rot - np.eye(3)).max())
    if err > 1e-6 or np.linalg.det(rot) <= 0 or not np.allclose(arr[3], [0, 0, 0, 1]):
        raise InputError(f"tool_offset is not a rigid transform: max|R^T R - I| = {err:.3g} (allowed 1e-6), "
                         f"det R = {np.linalg.det(rot):.3g}, last row {arr[3].tolist()}",
                         item="tool_offset")  # fmt: skip
    return arr.copy()


def _lock(spec: RobotSpec, m: Models) -> Models:
    import pinocchio as pin

    if not spec.locked_joints:
        return m
    q_ref = pin.neutral(m.model)
    ids = []
    for jname, value in zip(spec.locked_joints, spec.locked_values, strict=True):
        jid = m.model.getJointId(jname)
        ids.append(jid)
        q_ref[m.model.joints[jid].idx_q] = value
    model, (visual, collision) = pin.buildReducedModel(m.model, [m.visual, m.collision], ids, q_ref)
    return replace(m, model=model, visual=visual, collision=collision)


def _add_tcp(model: Any, flange: str, offset: np.ndarray) -> str:
    import pinocchio as pin

    name = f"{flange}_tcp"
    fid = model.getFrameId(flange)
    parent = model.frames[fid]
    placement = parent.placement * pin.SE3(offset[:3, :3].copy(), offset[:3, 3].copy())
    model.addFrame(pin.Frame(name, parent.parentJoint, fid, placement, pin.FrameType.OP_FRAME))
    return name


def _check_joints(key: str, model: Any) -> tuple[str, ...]:
    names: tuple[str, ...] = tuple(str(n) for n in list(model.names)[1:])
    if len(names) != model.nv or model.nq != model.nv:
        kinds = sorted({model.joints[i].shortname() for i in range(1, model.njoints)})
        raise InputError(f"robot '{key}': only fixed-base arms of one-dof joints are supported (nq "
                         f"{model.nq}, nv {model.nv}, joints {', '.join(kinds)})", item="robot")  # fmt: skip
    for i, v in enumerate(model.velocityLimit):
        if not (np.isfinite(v) and v > 0):
            raise InputError(f"robot '{key}': joint '{names[i]}' has no usable velocity limit in its URDF "
                             f"(got {v}); set <limit velocity=...> [rad/s]",
                             item=f"joint '{names[i]}'")  # fmt: skip
    return names


def _acceleration(key: str, spec: RobotSpec, value: Any, velocity: np.ndarray,
                  names: tuple[str, ...]) -> tuple[np.ndarray, RobotSpec]:  # fmt: skip
    nv = len(names)
    if value is None:
        given = spec.acceleration_limit
        acc = np.asarray(velocity / DEFAULT_ACCELERATION_TIME if given is None else given, dtype=float)
    else:
        acc = np.asarray(value, dtype=float)
    acc = np.broadcast_to(acc, (nv,)).copy() if acc.ndim == 0 else acc
    if acc.shape != (nv,):
        raise InputError(f"acceleration_limit must be a scalar or have {nv} values for robot '{key}', "
                         f"got shape {acc.shape}", item="acceleration_limit")  # fmt: skip
    for i, a in enumerate(acc):
        if not np.isfinite(a) or a <= 0.0:
            raise LimitError(f"acceleration_limit of joint '{names[i]}' must be finite and positive, got {a}",
                             item=f"joint '{names[i]}'", value=float(a))  # fmt: skip
    if value is not None:
        source = "given by the caller to robots.load"
    elif spec.acceleration_limit is None:
        source = _DEFAULT_ACC_SOURCE
    else:
        source = spec.acceleration_limit_source
    spec = replace(spec, acceleration_limit=tuple(float(a) for a in acc), acceleration_limit_source=source)
    return acc, spec


def _home(robot: Robot, given: Any, srdf_home: np.ndarray | None) -> tuple[np.ndarray, str]:
    model, fid = robot.model, robot.tool_frame_id
    if given is None and srdf_home is None and robot.spec.home is None:
        q, _ = compute_home(model, fid, robot.position_lower, robot.position_upper)
        return q, "computed (robots.home.compute_home: least singular of seeded candidates)"
    if given is not None:
        q, source = robot.check_configuration(given, name="home"), "given by the caller to robots.load"
    elif srdf_home is not None:
        q, source = robot.check_configuration(srdf_home, name="SRDF home"), "the SRDF's 'home' group state"
    else:
        q, source = robot.check_configuration(robot.spec.home, name="home posture"), "the robot definition"
    s = sigma_min(model, model.createData(), q, fid)
    if s < HOME_SIGMA_MIN:
        raise SingularityError(f"home posture of robot '{robot.name}' ({source}) is singular: smallest "
                               f"singular value of the tool Jacobian {s:.3g} < {HOME_SIGMA_MIN:g}",
                               item="home")  # fmt: skip
    return q, source


def build_robot(spec: RobotSpec, models: Models, *, acceleration_limit: Any, tool_frame: str | None,
                tool_offset: Any, home: Any) -> Robot:  # fmt: skip
    """The :class:`Robot` of ``spec`` on ``models`` with the caller's overrides (see :func:`robots.load`)."""
    m = _lock(spec, models)
    model, key = m.model, spec.name
    frame = tool_frame or spec.tool_frame
    if not model.existFrame(frame):
        frames = ", ".join(f.name for f in model.frames)
        raise InputError(f"robot '{key}' has no frame '{frame}'; its frames are: {frames}", item="tool_frame")
    offset = np.eye(4) if tool_offset is None else parse_tool_offset(tool_offset)
    tracked = frame if tool_offset is None else _add_tcp(model, frame, offset)
    names = _check_joints(key, model)
    velocity = np.array(model.velocityLimit, dtype=float)
    acc, spec = _acceleration(key, spec, acceleration_limit, velocity, names)
    if frame != spec.tool_frame:
        spec = replace(spec, tool_frame=frame)
    lower = np.array(model.lowerPositionLimit, dtype=float)
    upper = np.array(model.upperPositionLimit, dtype=float)
    robot = Robot(name=key, model=model, visual_model=m.visual, collision_model=m.collision,
                  tool_frame=tracked, tool_frame_id=int(model.getFrameId(tracked)),
                  q_home=0.5 * (lower + upper), position_lower=lower, position_upper=upper,
                  velocity_limit=velocity, acceleration_limit=acc, joint_names=names, source=m.source,
                  spec=spec, flange_frame=frame, tool_offset=offset)  # fmt: skip
    q_home, home_source = _home(robot, home, m.srdf_home)
    if spec.home is None:
        spec = replace(spec, home=tuple(float(x) for x in q_home))
    return replace(robot, q_home=q_home, spec=spec, home_source=home_source)
