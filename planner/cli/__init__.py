"""The command line: ``python -m planner <command> ...``.

Each command lives in its own module of this package (:mod:`planner.cli.demo`, ...) and exposes
``register(subparsers)``, which adds its parser and sets ``func(args) -> int`` (the exit code).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

# command modules, in the order the help lists them
COMMANDS = ("demo", "validate", "sweep")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every command registered."""
    parser = argparse.ArgumentParser(
        prog="python -m planner",
        description="Plan end-effector attitude trajectories, track them on an arm model and "
        "validate the tracking offline.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        importlib.import_module(f"planner.cli.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 success, 1 validation failed, 2 bad input)."""
    from planner.errors import PlannerError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except PlannerError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
