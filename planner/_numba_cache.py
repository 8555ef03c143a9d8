"""Where numba keeps the compiled kernels, and the one notice a cold cache gives.

Every kernel module of the package (``planner._kernels``, ``planner.ik._kernels``,
``planner.collision.distance``) compiles with
``cache=True``. numba writes the compiled code next to the source (``__pycache__``) and, when that is
read-only (a system install, a container image), in the user-wide cache (``~/.cache/numba`` or
``$XDG_CACHE_HOME/numba``). Where neither is writable numba gives up at import ("no locator
available"): :func:`configure` then points ``NUMBA_CACHE_DIR`` at a per-user folder in the temporary
directory, so the cache works wherever the package is installed. An explicit ``NUMBA_CACHE_DIR`` always
wins.

:func:`announce` tells the user, once per process and on stderr, that kernels are about to compile
("compiling spline kernels, once per machine: ~N s"): the first user of a group of kernels (a spline
constructor, :class:`~planner.ik.DifferentialIK`, the collision limit, or
:func:`planner.cli.precompile.start` for the groups it hands to background workers) calls it with the
group and its measured compile time. A warm cache prints nothing.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterable
from typing import Any

__all__ = ["announce", "cache_dir", "configure", "is_cached"]

_checked: set[str] = set()  # labels whose cache state this process has looked at


def _writable(path: str) -> bool:
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def _user_wide() -> str:
    from numba.misc.appdirs import AppDirs

    return str(AppDirs(appname="numba", appauthor=False).user_cache_dir)


def configure(package_dir: str) -> str | None:
    """Make numba's cache usable for the kernels under ``package_dir``; returns the folder chosen here
    (None when numba's own choice works: an explicit NUMBA_CACHE_DIR, the source tree or the user-wide
    cache). Must run before the ``cache=True`` kernels are defined."""
    import numba

    config: Any = numba.config
    if config.CACHE_DIR:
        return None
    if _writable(os.path.join(package_dir, "__pycache__")) or _writable(_user_wide()):
        return None
    uid = os.getuid() if hasattr(os, "getuid") else os.getpid()
    folder = os.path.join(tempfile.gettempdir(), f"planner-numba-cache-{uid}")
    if not _writable(folder):
        return None  # nothing writable at all: numba reports it at the first kernel definition
    config.CACHE_DIR = folder
    os.environ["NUMBA_CACHE_DIR"] = folder  # subprocesses (a sweep's workers) find the same cache
    return folder


def is_cached(dispatcher: Any) -> bool:
    """True when numba's cache holds compiled code of ``dispatcher`` for its current source."""
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # an uncached dispatcher, or numba internals that moved: report "not cached"
        return False


def cache_dir(dispatcher: Any) -> str:
    """The folder numba caches ``dispatcher`` in ("?" when it cannot tell)."""
    try:
        return str(dispatcher._cache._cache_path)
    except Exception:
        return "?"


def announce(label: str, dispatchers: Iterable[Any], seconds: float) -> int:
    """Call before the first use of ``dispatchers``: prints, if some are not cached, that they compile
    now (``seconds``: the measured compile time of all of them, scaled to the uncached share). Looks
    only once per process and label (later calls return 0 at once). Returns the number printed about.
    Under ``NUMBA_DISABLE_JIT`` nothing compiles, so nothing is said."""
    if label in _checked:
        return 0
    _checked.add(label)
    import numba

    config: Any = numba.config
    if config.DISABLE_JIT:
        return 0
    kernels = list(dispatchers)
    pending = [d for d in kernels if not is_cached(d)]
    if pending:
        share = seconds * len(pending) / max(1, len(kernels))
        print(
            f"planner: compiling {label} kernels, once per machine: ~{max(share, 1.0):.0f} s "
            f"({len(pending)} of {len(kernels)} not cached yet; cache: {cache_dir(pending[0])})",
            file=sys.stderr,
            flush=True,
        )
    return len(pending)
