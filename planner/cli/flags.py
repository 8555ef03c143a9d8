"""Flag checks shared by the commands, run before any work: each bad flag (or combination of flags) is
an :class:`~planner.errors.InputError` naming the flag, expected vs. got (exit code 2).

Also the help formatter (defaults shown once, no reStructuredText markup) and the redirection that keeps
``--json`` output alone on stdout.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from planner.errors import InputError

__all__ = [
    "MAX_REPLAY_FRAMES",
    "HelpFormatter",
    "add_gain_flags",
    "check_gains",
    "check_number",
    "check_out_folder",
    "check_replay",
    "check_ticks",
    "plain",
    "stdout_to_stderr",
]

MAX_REPLAY_FRAMES = 1_000_000
"""Most frames of a Meshcat replay (``duration * fps + 1``): a million frames of a six-joint arm's
transforms is already some hundreds of MB in the scene."""


def plain(doc: str) -> str:
    """Docstring text for a terminal: reStructuredText roles and literals (``x``, :func:`y`) unmarked."""
    text = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", doc)
    return text.replace("``", "")


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the description's paragraphs and adds ``(default: X)`` once, only where the help does not
    already state the default and there is one worth stating."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or default in (None, False, argparse.SUPPRESS)
            or action.option_strings == []
            or isinstance(action, (argparse._HelpAction, argparse._VersionAction))
        ):
            return text
        return f"{text} (default: %(default)s)"


def check_number(
    value: Any, flag: str, unit: str, *, positive: bool = False, minimum: float | None = None
) -> float:
    """A finite number (``> 0`` with ``positive``, ``>= minimum`` with ``minimum``), else an InputError."""
    ok = isinstance(value, (int, float)) and math.isfinite(value)
    ok = ok and (not positive or value > 0) and (minimum is None or value >= minimum)
    if not ok:
        want = "finite and positive" if positive else "finite"
        if minimum is not None:
            want = f"finite and >= {minimum:g}"
        raise InputError(f"{flag} must be {want} [{unit}], got {value}", item=flag)
    return float(value)


def check_out_folder(out: Path, flag: str = "--out") -> None:
    """Refuse an output folder that cannot be created or written, before any work is done: a file or a
    dangling symlink in its place, a file among its parents, or no write permission."""
    if out.is_symlink() and not out.exists():
        raise InputError(f"{flag} {out} is a dangling symbolic link (to {os.readlink(out)})", item=flag)
    if out.exists() and not out.is_dir():
        raise InputError(f"{flag} {out} exists and is not a folder", item=flag)
    existing = out
    while not existing.exists():
        if existing.is_symlink():
            raise InputError(f"{flag} {out}: {existing} is a dangling symbolic link", item=flag)
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        raise InputError(f"{flag} {out}: {existing} is a file, not a folder", item=flag)
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InputError(f"{flag} {out}: {existing} is not writable", item=flag)


def check_ticks(t0: float, t1: float, dt: float, latency: int, flag: str = "--dt") -> int:
    """The run's tick count for ``dt`` over ``[t0, t1]``, refused when it overflows or exceeds
    :data:`planner.validation.tracking.MAX_TICKS`, and ``--latency`` checked against it."""
    from planner.validation.tracking import MAX_TICKS

    ticks = (t1 - t0) / dt + 1.0
    if not ticks <= MAX_TICKS:
        raise InputError(
            f"{flag} {dt:g} s over the {t1 - t0:g} s run makes {ticks:.3g} ticks, more than the "
            f"{MAX_TICKS} allowed; use a larger {flag}",
            item=flag,
        )
    n = math.floor((t1 - t0) / dt + 1e-9) + 1
    if latency >= n:
        raise InputError(
            f"--latency {latency} ticks is not smaller than the run's {n} ticks (no command would ever "
            "arrive)",
            item="--latency",
        )
    return n


def check_replay(duration: float, fps: float) -> None:
    """Refuse an ``--fps`` whose replay grid (``duration * fps + 1`` frames) exceeds
    :data:`MAX_REPLAY_FRAMES`."""
    frames = duration * fps + 1.0
    if not frames <= MAX_REPLAY_FRAMES:
        raise InputError(
            f"--fps {fps:g} over the {duration:g} s run makes {frames:.3g} replay frames, more than the "
            f"{MAX_REPLAY_FRAMES} allowed",
            item="--fps",
        )


def add_gain_flags(parser: argparse.ArgumentParser) -> None:
    """``--orientation-gain`` and ``--position-gain`` [1/s] (the IK's feedback gains)."""
    from planner.ik.settings import IKGains

    g = IKGains()
    parser.add_argument("--orientation-gain", type=float, default=None, metavar="K",
                        help=f"attitude feedback gain [1/s] (default {g.orientation_gain:g}); gain * dt "
                             "must be <= 1, so lower it for rates below the gain in Hz")  # fmt: skip
    parser.add_argument("--position-gain", type=float, default=None, metavar="K",
                        help=f"position feedback gain [1/s] (default {g.position_gain:g}); same "
                             "rule")  # fmt: skip


def check_gains(args: argparse.Namespace, dt: float, rate_flag: str) -> dict[str, Any]:
    """The gain overrides of the gain flags, checked (finite, > 0, ``gain * dt <= 1``) with the flags'
    names; returns the ``track`` keywords."""
    from planner.ik.settings import IKGains

    defaults = IKGains()
    out: dict[str, Any] = {}
    for name in ("orientation_gain", "position_gain"):
        flag = "--" + name.replace("_", "-")
        value = getattr(args, name, None)
        gain = defaults.__dict__[name] if value is None else check_number(value, flag, "1/s", positive=True)
        if gain * dt > 1.0:
            raise InputError(
                f"{rate_flag} gives dt = {dt:g} s, and with {flag} {gain:g} 1/s, gain * dt = {gain * dt:.3g} "
                "> 1 "
                f"(the discrete feedback would overshoot): pass {flag} {1.0 / dt:.6g} or lower, or a "
                f"control rate >= {gain:g} Hz",
                item=flag,
            )
        if value is not None:
            out[name] = gain
    return out


def _flush_c_streams() -> None:
    with contextlib.suppress(OSError, AttributeError, TypeError):
        import ctypes

        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def stdout_to_stderr(enabled: bool = True) -> Iterator[None]:
    """Route everything written to file descriptor 1 (Python's ``print`` and C code's ``printf`` alike,
    e.g. a QP solver's banner) to file descriptor 2, and ``sys.stdout`` to ``sys.stderr``, while the
    block runs; restore both after (C's buffered output is flushed to fd 2 first)."""
    if not enabled:
        yield
        return
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no fd 1 (e.g. closed): nothing to protect
        yield
        return
    try:
        os.dup2(2, 1)
        with contextlib.redirect_stdout(sys.stderr):  # also when sys.stdout is not fd 1 (captured)
            yield
    finally:
        with contextlib.suppress(ValueError, OSError):
            sys.stdout.flush()
        _flush_c_streams()  # C code's buffered printf output goes to fd 2 too, not out after the restore
        os.dup2(saved, 1)
        os.close(saved)


#: runs longer than this many ticks draw their PNGs in the command's own process (a plot worker gets a
#: pickled copy of the run: about 0.4 KB per tick)
WORKER_MAX_TICKS = 1_000_000


@contextlib.contextmanager
def plot_worker_unless(argv: list[str], flags: set[str]) -> Iterator[Any]:
    """A command's ``prestart``: start the PNG worker (:class:`~planner.validation.plot_worker.PlotWorker`)
    before the parser is built, so that it imports matplotlib on the other core while the command
    works, unless one of ``flags`` (or ``-h`` / ``--help``) is in the raw arguments; yields it, or
    None, and stops it when the command ends, also on an error."""
    if ({"-h", "--help"} | flags) & set(argv):
        yield None
        return
    from planner.validation.plot_worker import PlotWorker

    with PlotWorker() as worker:
        yield worker
