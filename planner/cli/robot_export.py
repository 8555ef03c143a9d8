"""Command-line options shared by the commands: which robot (a name or a URDF) and the exports.

``--urdf PATH [--package-dir DIR ...] [--srdf PATH] --tool-frame F --tool-offset x,y,z,rx,ry,rz``
pick the robot (see :func:`robots.load`; the offset in metres and a rotation vector in radians);
``--export csv,rosbag,urscript [--force-export]`` writes the exports of the run into ``--out``
(see :mod:`planner.io.exports`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

__all__ = ["add_export_options", "add_robot_options", "export_from_args", "robot_from_args"]


def add_robot_options(p: argparse.ArgumentParser) -> None:
    """``--urdf``, ``--package-dir``, ``--srdf``, ``--tool-frame``, ``--tool-offset``."""
    p.add_argument("--urdf", type=Path, default=None, help="the robot from a URDF file instead of --robot")
    p.add_argument("--package-dir", type=Path, action="append", default=None,
                   help="folder where the URDF's package:// meshes are found (repeatable)")  # fmt: skip
    p.add_argument("--srdf", type=Path, default=None, help="SRDF of the URDF (its 'home' state is the home)")
    p.add_argument("--tool-frame", default=None, help="the tracked frame (default: the robot's tool frame)")
    p.add_argument("--tool-offset", default=None,
                   help="tool pose in the tool frame: x,y,z [m],rx,ry,rz [rad, rotation vector]; write "
                        "--tool-offset=-0.1,... when it starts with a minus")  # fmt: skip


def add_export_options(p: argparse.ArgumentParser) -> None:
    """``--export`` and ``--force-export``."""
    p.add_argument("--export", default=None,
                   help="also write these into --out: csv, rosbag, urscript (comma-separated)")  # fmt: skip
    p.add_argument("--force-export", action="store_true",
                   help="export even a run that did not pass its validation (the files say so)")  # fmt: skip


def _floats(text: str, item: str, count: int) -> list[float]:
    from planner.errors import InputError

    try:
        values = [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        values = []
    if len(values) != count:
        raise InputError(f"{item} must be {count} numbers separated by commas, got {text!r}", item=item)
    return values


def robot_from_args(args: argparse.Namespace, default_name: str) -> Any:
    """The robot the options ask for: ``--urdf`` (with its options) or ``--robot``/``default_name``."""
    import robots
    from planner.errors import InputError

    offset = None if args.tool_offset is None else _floats(args.tool_offset, "--tool-offset", 6)
    if args.urdf is None:
        for flag, value in (("--package-dir", args.package_dir), ("--srdf", args.srdf)):
            if value is not None:
                raise InputError(f"{flag} needs --urdf", item=flag)
        return robots.load(default_name, tool_frame=args.tool_frame, tool_offset=offset)
    if args.robot is not None:
        raise InputError("give either --robot or --urdf, not both", item="--urdf")
    return robots.load(args.urdf, package_dirs=args.package_dir, srdf=args.srdf, tool_frame=args.tool_frame,
                       tool_offset=offset)  # fmt: skip


def check_export_args(args: argparse.Namespace) -> None:
    """Refuse an unknown ``--export`` format (or ``--force-export`` alone) before any work is done."""
    from planner.errors import InputError
    from planner.io.exports import parse_formats

    if args.export is not None:
        parse_formats(args.export)
    elif args.force_export:
        raise InputError("--force-export needs --export", item="--force-export")


def export_from_args(args: argparse.Namespace, result: Any, tolerances: Any) -> dict[str, Path]:
    """Write the ``--export`` files into ``--out``; a refused export is said on stderr (returns {})."""
    from planner.io.exports import ExportRefusedError

    if args.export is None:
        return {}
    try:
        return result.export(args.out, args.export, tolerances=tolerances, force=args.force_export)
    except ExportRefusedError as exc:
        print(f"exports not written: {exc}", file=sys.stderr)
        return {}
