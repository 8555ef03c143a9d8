"""Robot definitions: which model, which tool frame, the home posture and the joint limits.

Every registered model comes from the installed ``example-robot-data`` package (URDF and meshes on
disk, loaded through ``example-robot-data-loaders`` or by the URDF's path; no network). A user's own
URDF goes through the same path: ``robots.load("arm.urdf", package_dirs=[...], srdf=...,
tool_frame=..., tool_offset=...)``. Joint position and velocity limits are read from the URDF. URDFs
carry no acceleration limits, so each definition states the acceleration limits it uses and where
they come from (:attr:`RobotSpec.acceleration_limit_source`); without any, the default is
:data:`DEFAULT_ACCELERATION_TIME`: ``a_max = v_max / 0.5 s`` per joint. Without a stated home
posture (``home=``, the SRDF's ``home`` or the definition's), one is computed
(:func:`robots.home.compute_home`: the least singular of seeded candidates well inside the limits).
The example-robot-data arms that cannot be used, and why, are in :data:`UNSUPPORTED`.

>>> import robots
>>> ur5 = robots.load("ur5")
>>> ur5.tool_frame, ur5.model.nv
('tool0', 6)
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.checks import distinct_digits
from planner.errors import InputError, LimitError

__all__ = ["DEFAULT_ACCELERATION_TIME", "UNSUPPORTED", "Robot", "RobotSpec", "available", "load",
           "register"]  # fmt: skip

#: [s] default acceleration limit of a joint whose definition states none: a_max = v_max / this
DEFAULT_ACCELERATION_TIME = 0.5
#: lowest sigma_min of the tool Jacobian accepted for a home posture (a stated or SRDF one)
HOME_SIGMA_MIN = 1e-3


@dataclass(frozen=True)
class RobotSpec:
    """How to build one robot of the registry.

    Attributes:
        name: registry key, e.g. ``"ur5"``.
        loader_name: the name given to ``example_robot_data.load`` (empty when ``urdf`` is given).
        tool_frame: the Pinocchio frame tracked by the IK (the flange when a ``tool_offset`` is added).
        home: home posture [rad], one value per kept joint (after locking ``locked_joints``), or
            None to compute one (:func:`robots.home.compute_home`).
        acceleration_limit: joint acceleration limits [rad/s^2], one per kept joint, or None for
            the default ``v_max / DEFAULT_ACCELERATION_TIME``.
        acceleration_limit_source: where ``acceleration_limit`` comes from.
        urdf: a URDF path relative to example-robot-data's ``robots`` folder, loaded directly (for
            models whose loader is wrong, see :data:`UNSUPPORTED`); empty to use ``loader_name``.
        locked_joints: joints removed from the model (fixed at ``locked_values``), e.g. gripper fingers.
        locked_values: their fixed positions [m or rad].
        description: one line for listings.
    """

    name: str
    loader_name: str
    tool_frame: str
    home: tuple[float, ...] | None
    acceleration_limit: tuple[float, ...] | None
    acceleration_limit_source: str
    locked_joints: tuple[str, ...] = ()
    locked_values: tuple[float, ...] = ()
    description: str = ""
    urdf: str = ""


@dataclass(frozen=True, eq=False)
class Robot:
    """A loaded robot: the Pinocchio models plus everything the IK needs to know about the arm.

    Attributes:
        name: registry key.
        model: ``pinocchio.Model`` (fixed base; finger joints locked where the spec says).
        visual_model: ``pinocchio.GeometryModel`` for display. Its mesh objects name their files
            (``meshPath``, ``meshScale``, ``meshColor``), which the viewers draw from; the triangles are
            not parsed (a one-triangle placeholder, :mod:`robots.visuals`: 0.5 s of the UR5's load).
        collision_model: ``pinocchio.GeometryModel`` for collision checks, meshes parsed.
        tool_frame: name of the tracked frame; ``tool_frame_id`` its index in ``model.frames``.
        q_home: home posture [rad], ``(nq,)``, non-singular and inside the limits.
        position_lower, position_upper: joint position limits [rad] from the URDF, ``(nq,)``.
        velocity_limit: joint speed limits [rad/s] from the URDF, ``(nv,)``.
        acceleration_limit: joint acceleration limits [rad/s^2], ``(nv,)``; see ``spec``.
        joint_names: names of the ``nv`` one-dof joints, in velocity order.
        source: where the model files were read from (the URDF path).
        spec: the :class:`RobotSpec` it was built from.
        flange_frame: the frame the tool offset is given from (``tool_frame`` itself without one).
        tool_offset: the tool frame's pose in the flange frame, ``(4, 4)`` homogeneous [m]
            (identity without an offset).
        home_source: where ``q_home`` comes from (the definition, the caller, the SRDF or computed).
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
    flange_frame: str = ""
    tool_offset: np.ndarray = field(default_factory=lambda: np.eye(4))
    home_source: str = "the robot definition"

    def __post_init__(self) -> None:
        # the limits and the home posture are shared by every user of this object: hand them out
        # read-only so no caller can change them for the others by writing into the arrays
        for name in ("q_home", "position_lower", "position_upper", "velocity_limit", "acceleration_limit",
                     "tool_offset"):  # fmt: skip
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
_DEFAULT_ACC_SOURCE = (
    f"not in the URDF; default of this project: each joint's velocity limit / {DEFAULT_ACCELERATION_TIME} s "
    "(full speed in half a second), pass acceleration_limit= to robots.load to use your controller's"
)

_REGISTRY: dict[str, RobotSpec] = {}


def register(spec: RobotSpec) -> None:
    """Add (or replace) a robot definition in the registry."""
    _REGISTRY[spec.name] = spec


_UR_HOME = (0.0, -1.2, 1.6, -1.97, -1.57, 0.0)
_UR5_ACC = (6.0, 6.0, 6.0, 8.0, 8.0, 8.0)
_UR10_ACC = (4.0, 4.0, 6.0, 8.0, 8.0, 8.0)


def _ur(name: str, loader: str, acc: tuple[float, ...], what: str, urdf: str = "") -> RobotSpec:
    return RobotSpec(name=name, loader_name=loader, tool_frame="tool0", home=_UR_HOME,
                     acceleration_limit=acc, acceleration_limit_source=_UR_ACC_SOURCE,
                     description=f"Universal Robots {what}, 6 dof, from example-robot-data",
                     urdf=urdf)  # fmt: skip


register(_ur("ur5", "ur5", _UR5_ACC, "UR5 (CB3)"))
register(_ur("ur10", "ur10", _UR10_ACC, "UR10 (CB3)"))
register(_ur("ur5_limited", "ur5_limited", _UR5_ACC, "UR5 (CB3), joints limited to +-pi"))
register(_ur("ur10_limited", "ur10_limited", _UR10_ACC, "UR10 (CB3), joints limited to +-pi"))
# example-robot-data 5.0's loader registry maps "ur3" to the UR5 loader: read the UR3 URDFs directly
register(_ur("ur3", "", _UR5_ACC, "UR3 (CB3)", urdf="ur_description/urdf/ur3_robot.urdf"))
register(_ur("ur3_limited", "", _UR5_ACC, "UR3 (CB3), joints limited to +-pi",
             urdf="ur_description/urdf/ur3_joint_limited_robot.urdf"))  # fmt: skip
register(_ur("ur3_gripper", "ur3_gripper", _UR5_ACC, "UR3 (CB3), joints limited to +-pi, gripper meshes on "
             "tool0 (tracked frame tool0: pass tool_offset= for the gripper's TCP)"))  # fmt: skip
register(_ur("ur5_gripper", "ur5_gripper", _UR5_ACC, "UR5 (CB3), joints limited to +-pi, gripper meshes on "
             "tool0 (tracked frame tool0: pass tool_offset= for the gripper's TCP)"))  # fmt: skip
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
register(
    RobotSpec(
        name="xarm7", loader_name="xarm7", tool_frame="link_eef", home=None, acceleration_limit=None,
        acceleration_limit_source=_DEFAULT_ACC_SOURCE,
        description="UFactory xArm7, 7 dof, from example-robot-data (home computed: its SRDF home is "
                    "the singular straight-up posture)",
    )
)  # fmt: skip
register(
    RobotSpec(
        name="z1", loader_name="z1", tool_frame="link06", home=None, acceleration_limit=None,
        acceleration_limit_source=_DEFAULT_ACC_SOURCE, locked_joints=("jointGripper",),
        locked_values=(0.0,),
        description="Unitree Z1, 6 dof (gripper locked closed), from example-robot-data (home computed)",
    )
)  # fmt: skip
register(
    RobotSpec(
        name="talos_arm", loader_name="talos_arm", tool_frame="gripper_left_base_link", home=None,
        acceleration_limit=None, acceleration_limit_source=_DEFAULT_ACC_SOURCE,
        locked_joints=("gripper_left_joint",), locked_values=(0.0,),
        description="PAL TALOS left arm, 6 dof (gripper locked), from example-robot-data (home computed)",
    )
)  # fmt: skip

#: example-robot-data serial arms that do not load by name, and why
UNSUPPORTED: dict[str, str] = {
    "kinova": "continuous (unbounded) joints have two configuration coordinates (nq 9 != nv 6); "
    "only one-dof revolute/prismatic joints are supported",
    "bravo7_no_ee": "continuous joints (nq 9 != nv 6) and joints without a velocity limit (inf)",
    "bravo7_gripper": "continuous joints (nq 11 != nv 8) and joints without a velocity limit (inf)",
    "so100": "5 arm joints: cannot turn the tool about three axes while holding its position (6 needed)",
    "so101": "5 arm joints: cannot turn the tool about three axes while holding its position (6 needed)",
    "panda_collision": "the same Panda as 'panda' with collision capsules",
    "asr_twodof": "2 joints: a planar arm cannot hold a 3-D attitude",
    "finger_edu": "3 joints: cannot hold a 3-D attitude and a position",
    "double_pendulum": "2 joints and no velocity limits in the URDF",
}


def available() -> list[str]:
    """Names of the registered robots, sorted."""
    return sorted(_REGISTRY)


def load(
    name: str | os.PathLike[str],
    *,
    acceleration_limit: Any = None,
    tool_frame: str | None = None,
    tool_offset: Any = None,
    package_dirs: Any = None,
    srdf: str | os.PathLike[str] | None = None,
    home: Any = None,
) -> Robot:
    """Load a registered robot by name, or an arm from its URDF file.

    Args:
        name: registry key, one of :func:`available` (case-insensitive), or the path of a URDF file
            (a fixed-base serial arm of one-dof joints).
        acceleration_limit: joint acceleration limits [rad/s^2], a scalar or one value per joint;
            each must be finite and positive. Default: the definition's, for a URDF
            ``v_max / DEFAULT_ACCELERATION_TIME`` (stated in ``acceleration_limit_source``).
        tool_frame: the tracked frame (must exist in the model); for a URDF default its last frame.
        tool_offset: the tool's pose in ``tool_frame`` (a gripper's TCP from the flange): a
            ``pinocchio.SE3``, a ``(4, 4)`` matrix, or ``(x, y, z, rx, ry, rz)`` [m, rad] with the
            rotation as a rotation vector (axis times angle, UR's convention). A frame
            ``<tool_frame>_tcp`` is added and tracked; ``flange_frame`` keeps the original name.
        package_dirs: folders where the URDF's ``package://`` meshes are found (URDF only).
        srdf: an SRDF file of the URDF: its ``home`` group state is used as the home posture.
        home: the home posture [rad], one per joint; checked against the limits and singularity.
            Default: the definition's, else the SRDF's ``home``, else computed.

    Raises:
        InputError: unknown robot (lists the known ones), missing file, unknown frame (lists the
            frames), joints that are not one-dof, a missing velocity limit, a bad offset, or bad
            acceleration limits (names the joint).
        SingularityError: a given home posture at a singularity.
    """
    from robots.model import build_robot, load_registered, load_urdf

    key = str(name).lower()
    if key in _REGISTRY:
        spec = _REGISTRY[key]
        if package_dirs is not None or srdf is not None:
            item = "package_dirs" if package_dirs is not None else "srdf"
            raise InputError(f"package_dirs and srdf apply to a URDF path, not to the registered robot "
                             f"'{key}'", item=item)
        models = load_registered(spec)
    elif str(name).lower().endswith(".urdf") or os.path.isfile(str(name)):
        models, spec = load_urdf(name, package_dirs=package_dirs, srdf=srdf, tool_frame=tool_frame)
    elif str(name).lower() in UNSUPPORTED:  # an example-robot-data arm this library cannot drive: say why
        raise InputError(f"robot '{name}' is not supported: {UNSUPPORTED[str(name).lower()]}; "
                         f"supported robots: {', '.join(available())} (or give a URDF file path)",
                         item="robot")  # fmt: skip
    else:
        raise InputError(
            f"unknown robot '{name}'; known robots: {', '.join(available())} (or give a URDF file path)",
            item="robot",
        )
    return build_robot(spec, models, acceleration_limit=acceleration_limit, tool_frame=tool_frame,
                       tool_offset=tool_offset, home=home)  # fmt: skip
