"""Robot definitions: which model, which tool frame, the home posture and the joint limits.

Every model comes from the installed ``example-robot-data`` package (URDF and meshes on disk, loaded
through ``example-robot-data-loaders``; no network). Joint position and velocity limits are read from
the URDF. URDFs carry no acceleration limits, so each definition states the acceleration limits it uses
and where they come from (:attr:`RobotSpec.acceleration_limit_source`).

>>> import robots
>>> ur5 = robots.load("ur5")
>>> ur5.tool_frame, ur5.model.nv
('tool0', 6)
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from planner.checks import distinct_digits
from planner.errors import InputError, LimitError

__all__ = ["Robot", "RobotSpec", "available", "load", "register"]


@dataclass(frozen=True)
class RobotSpec:
    """How to build one robot of the registry.

    Attributes:
        name: registry key, e.g. ``"ur5"``.
        loader_name: the name given to ``example_robot_data.load``.
        tool_frame: the Pinocchio frame tracked by the IK.
        home: home posture [rad], one value per kept joint (after locking ``locked_joints``).
        acceleration_limit: joint acceleration limits [rad/s^2], one per kept joint.
        acceleration_limit_source: where ``acceleration_limit`` comes from.
        locked_joints: joints removed from the model (fixed at ``locked_values``), e.g. gripper fingers.
        locked_values: their fixed positions [m or rad].
        description: one line for listings.
    """

    name: str
    loader_name: str
    tool_frame: str
    home: tuple[float, ...]
    acceleration_limit: tuple[float, ...]
    acceleration_limit_source: str
    locked_joints: tuple[str, ...] = ()
    locked_values: tuple[float, ...] = ()
    description: str = ""


@dataclass(frozen=True, eq=False)
class Robot:
    """A loaded robot: the Pinocchio models plus everything the IK needs to know about the arm.

    Attributes:
        name: registry key.
        model: ``pinocchio.Model`` (fixed base; finger joints locked where the spec says).
        visual_model, collision_model: ``pinocchio.GeometryModel`` for display and collision checks.
        tool_frame: name of the tracked frame; ``tool_frame_id`` its index in ``model.frames``.
        q_home: home posture [rad], ``(nq,)``, non-singular and inside the limits.
        position_lower, position_upper: joint position limits [rad] from the URDF, ``(nq,)``.
        velocity_limit: joint speed limits [rad/s] from the URDF, ``(nv,)``.
        acceleration_limit: joint acceleration limits [rad/s^2], ``(nv,)``; see ``spec``.
        joint_names: names of the ``nv`` one-dof joints, in velocity order.
        source: where the model files were read from (the URDF path).
        spec: the :class:`RobotSpec` it was built from.
    """

    name: str
    model: Any
    visual_model: Any
    collision_model: Any
    tool_frame: str
    tool_frame_id: int
    q_home: np.ndarray
    position_lower: np.ndarray
    position_upper: np.ndarray
    velocity_limit: np.ndarray
    acceleration_limit: np.ndarray
    joint_names: tuple[str, ...]
    source: str
    spec: RobotSpec = field(repr=False)

    def __post_init__(self) -> None:
        # the limits and the home posture are shared by every user of this object: hand them out
        # read-only so no caller can change them for the others by writing into the arrays
        for name in ("q_home", "position_lower", "position_upper", "velocity_limit", "acceleration_limit"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def acceleration_limit_source(self) -> str:
        """Where :attr:`acceleration_limit` comes from (URDFs carry none)."""
        return self.spec.acceleration_limit_source

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names of every frame of the model (any of them can be tracked)."""
        return tuple(f.name for f in self.model.frames)

    @property
    def nq(self) -> int:
        """Size of the configuration vector."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Size of the velocity vector."""
        return int(self.model.nv)

    def check_configuration(self, q: Any, *, name: str = "q") -> np.ndarray:
        """Return ``q`` as a float array after checking its size, finiteness and joint limits.

        Raises:
            InputError: not numbers, wrong size or a non-finite entry (names the joint).
            LimitError: a joint outside its position limits (names the joint and its bounds).
        """
        try:
            arr = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            raise InputError(
                f"{name} must be {self.nq} joint positions [rad] for robot '{self.name}', got "
                f"{type(q).__name__} {q!r:.80}",
                item=name,
            ) from None
        if arr.shape != (self.nq,):
            raise InputError(
                f"{name} must have shape ({self.nq},) for robot '{self.name}', got {arr.shape}",
                item=name,
            )
        bad = ~np.isfinite(arr)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(
                f"{name}[{i}] (joint '{self.joint_names[i]}') is {arr[i]}, expected a finite number",
                item=f"joint '{self.joint_names[i]}'",
            )
        tol = 1e-9
        out = (arr < self.position_lower - tol) | (arr > self.position_upper + tol)
        if out.any():
            i = int(np.flatnonzero(out)[0])
            shown = distinct_digits(arr[i], self.position_lower[i], self.position_upper[i])
            raise LimitError(
                f"{name}[{i}] (joint '{self.joint_names[i]}') = {shown[0]} rad is outside its "
                f"limits [{shown[1]}, {shown[2]}] rad",
                item=f"joint '{self.joint_names[i]}'",
                value=float(arr[i]),
                lower=float(self.position_lower[i]),
                upper=float(self.position_upper[i]),
            )
        return arr


_UR_ACC_SOURCE = (
    "not in the URDF; a conservative bound chosen by this project (the URScript default joint "
    "acceleration is 1.4 rad/s^2), pass acceleration_limit= to robots.load to use your controller's"
)

_REGISTRY: dict[str, RobotSpec] = {}


def register(spec: RobotSpec) -> None:
    """Add (or replace) a robot definition in the registry."""
    _REGISTRY[spec.name] = spec


register(
    RobotSpec(
        name="ur5",
        loader_name="ur5",
        tool_frame="tool0",
        home=(0.0, -1.2, 1.6, -1.97, -1.57, 0.0),
        acceleration_limit=(6.0, 6.0, 6.0, 8.0, 8.0, 8.0),
        acceleration_limit_source=_UR_ACC_SOURCE,
        description="Universal Robots UR5 (CB3), 6 dof, from example-robot-data",
    )
)
register(
    RobotSpec(
        name="ur10",
        loader_name="ur10",
        tool_frame="tool0",
        home=(0.0, -1.2, 1.6, -1.97, -1.57, 0.0),
        acceleration_limit=(4.0, 4.0, 6.0, 8.0, 8.0, 8.0),
        acceleration_limit_source=_UR_ACC_SOURCE,
        description="Universal Robots UR10 (CB3), 6 dof, from example-robot-data",
    )
)
register(
    RobotSpec(
        name="panda",
        loader_name="panda",
        tool_frame="panda_hand_tcp",
        home=(0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398),
        acceleration_limit=(15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),
        acceleration_limit_source=(
            "Franka Emika's published joint acceleration limits (ddq_max, robot and interface "
            "specifications)"
        ),
        locked_joints=("panda_finger_joint1", "panda_finger_joint2"),
        locked_values=(0.04, 0.04),
        description="Franka Emika Panda, 7 dof (fingers locked open), from example-robot-data",
    )
)


def available() -> list[str]:
    """Names of the registered robots, sorted."""
    return sorted(_REGISTRY)


def load(name: str, *, acceleration_limit: Any = None, tool_frame: str | None = None) -> Robot:
    """Load a registered robot.

    Args:
        name: registry key, one of :func:`available` (case-insensitive).
        acceleration_limit: override of the joint acceleration limits [rad/s^2], a scalar or one value
            per joint; each must be finite and positive.
        tool_frame: override of the tracked frame (must exist in the model).

    Raises:
        InputError: unknown robot (lists the known ones), unknown frame (lists the frames), or bad
            acceleration limits (names the joint).
    """
    key = str(name).lower()
    if key not in _REGISTRY:
        raise InputError(
            f"unknown robot '{name}'; known robots: {', '.join(available())}", item="robot"
        )
    spec = _REGISTRY[key]

    import example_robot_data
    import pinocchio as pin

    loaded = example_robot_data.load(spec.loader_name)
    model, visual, collision = loaded.model, loaded.visual_model, loaded.collision_model
    if spec.locked_joints:
        q_ref = pin.neutral(model)
        ids = []
        for jname, value in zip(spec.locked_joints, spec.locked_values, strict=True):
            jid = model.getJointId(jname)
            ids.append(jid)
            q_ref[model.joints[jid].idx_q] = value
        model, (visual, collision) = pin.buildReducedModel(model, [visual, collision], ids, q_ref)

    frame = tool_frame or spec.tool_frame
    if not model.existFrame(frame):
        names = ", ".join(f.name for f in model.frames)
        raise InputError(
            f"robot '{key}' has no frame '{frame}'; its frames are: {names}", item="tool_frame"
        )
    nv = model.nv
    joint_names = tuple(model.names[1:])
    if len(joint_names) != nv or model.nq != nv:
        raise InputError(f"robot '{key}': only arms of one-dof joints are supported", item="robot")

    acc = np.asarray(
        spec.acceleration_limit if acceleration_limit is None else acceleration_limit, dtype=float
    )
    acc = np.broadcast_to(acc, (nv,)).copy() if acc.ndim == 0 else acc
    if acc.shape != (nv,):
        raise InputError(
            f"acceleration_limit must be a scalar or have {nv} values for robot '{key}', "
            f"got shape {acc.shape}",
            item="acceleration_limit",
        )
    for i, a in enumerate(acc):
        if not np.isfinite(a) or a <= 0.0:
            raise LimitError(
                f"acceleration_limit of joint '{joint_names[i]}' must be finite and positive, got {a}",
                item=f"joint '{joint_names[i]}'",
                value=float(a),
            )

    if acceleration_limit is not None:
        spec = replace(spec, acceleration_limit=tuple(float(a) for a in acc),
                       acceleration_limit_source="given by the caller to robots.load")  # fmt: skip
    if frame != spec.tool_frame:
        spec = replace(spec, tool_frame=frame)
    q_home = np.array(spec.home, dtype=float)
    urdf = getattr(loaded, "urdf", "") or ""
    robot = Robot(
        name=key,
        model=model,
        visual_model=visual,
        collision_model=collision,
        tool_frame=frame,
        tool_frame_id=int(model.getFrameId(frame)),
        q_home=q_home,
        position_lower=np.array(model.lowerPositionLimit, dtype=float),
        position_upper=np.array(model.upperPositionLimit, dtype=float),
        velocity_limit=np.array(model.velocityLimit, dtype=float),
        acceleration_limit=acc,
        joint_names=joint_names,
        source=os.path.normpath(str(urdf)) if urdf else "",
        spec=spec,
    )
    robot.check_configuration(q_home, name="home posture")
    return robot
