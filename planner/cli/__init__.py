"""The command line: ``python -m planner <command> ...``.

Each command lives in its own module of this package (:mod:`planner.cli.demo`, ...) and exposes
``register(subparsers)``, which adds its parser and sets ``func(args) -> int`` (the exit code). A
command module may also define ``prestart(argv)``, a context manager entered with the raw arguments
before the parser is built (the commands' registration imports the solver, about 0.8 s): what it
yields is ``args.prestarted`` (the demo starts its PNG worker process there, so that the worker's
imports run on the other core meanwhile); it is left when the command returns or fails.
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import importlib
import os
import sys
import threading
from collections.abc import Sequence
from typing import NoReturn

# command modules, in the order the help lists them
COMMANDS = ("demo", "validate", "plan", "sweep")


def prog_name(argv0: str | None = None) -> str:
    """The name the command line was invoked by: ``python -m planner`` for ``__main__.py``, else the
    script's own name (``orientation-planner`` for the console script)."""
    name = os.path.basename(sys.argv[0] if argv0 is None else argv0)
    return "python -m planner" if name in ("__main__.py", "-c", "") else name


def build_parser(prog: str | None = None) -> argparse.ArgumentParser:
    """The top-level parser with every command registered."""
    from planner import __version__

    parser = argparse.ArgumentParser(
        prog=prog or prog_name(),
        description="Plan end-effector attitude trajectories, track them on an arm model and "
        "validate the tracking offline.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        importlib.import_module(f"planner.cli.{name}").register(sub)
    return parser


def _prestart(argv: list[str]) -> contextlib.AbstractContextManager[object]:
    """The ``prestart(argv)`` of the command named first in ``argv``, if it has one (else a no-op)."""
    if argv and argv[0] in COMMANDS:
        hook = getattr(importlib.import_module(f"planner.cli.{argv[0]}"), "prestart", None)
        if hook is not None:
            return hook(argv[1:])
    return contextlib.nullcontext()


def main(argv: Sequence[str] | None = None, *, prog: str | None = None) -> int:
    """Run the command line; returns the exit code (0 success, 1 validation failed, 2 bad input)."""
    from planner.errors import PlannerError

    raw = list(sys.argv[1:] if argv is None else argv)
    try:
        with _prestart(raw) as prestarted:
            parser = build_parser(prog)
            args = parser.parse_args(raw)
            args.prestarted = prestarted
            return int(args.func(args))
    except PlannerError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`... | head`): stop quietly, as Unix tools do
        with contextlib.suppress(OSError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())  # no second error when Python flushes stdout at exit
        return 141  # 128 + SIGPIPE


def exit_now(code: int) -> NoReturn:
    """End the process with ``code`` once a command has returned, without the interpreter's teardown.

    When :func:`main` returns, the command's work is done: its files are written and closed (atomically)
    and its child processes stopped. What the interpreter still does then is free every module and
    every Pinocchio and coal model, mesh and BVH, 0.3-0.6 s of a warm ~3.5 s demo, for nothing. Here
    the exit handlers run (``atexit``: a server stopped, workers reaped), both streams are flushed and
    the process ends at once (``os._exit``). Where a thread that is not a daemon still runs (it may
    hold work in progress) the normal exit is taken instead, which waits for it."""
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a reader gone, or a stream already closed
            stream.flush()
    others = [t for t in threading.enumerate() if t is not threading.main_thread() and not t.daemon]
    if others:
        sys.exit(code)
    os._exit(code)


def console() -> NoReturn:
    """The ``orientation-planner`` console script: :func:`main`, then :func:`exit_now`."""
    exit_now(main())

