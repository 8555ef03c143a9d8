"""Atomic file writes for every file the library produces (reports, time series, scenes, waypoints).

A file is written to a temporary file in the same folder, flushed to disk and renamed into place, so a
reader never sees a half-written report and a crash leaves the previous version intact. The result
gets the permissions an ordinary ``open(path, "w")`` would give (``0o666`` less the umask), not the
``0o600`` of the temporary file.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from planner.errors import InputError

__all__ = ["atomic_write"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(
    path: str | os.PathLike[str], write: Callable[[Any], None] | str | bytes, *, binary: bool = False
) -> Path:
    """Write ``path`` atomically and return it as a ``Path``.

    Args:
        path: the destination; its folder is created if missing.

    Raises:
        InputError: the folder cannot be created or written (e.g. a file stands where a folder is
            needed), naming the path.
        write: the content (``str`` or ``bytes``), or a callable that writes to the open file object.
        binary: open the file in binary mode (implied by ``bytes`` content).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.is_dir():
            raise IsADirectoryError(errno.EISDIR, "is a folder", str(path))
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise InputError(
            f"cannot write {path}: {exc.strerror or exc} ({exc.filename or path.parent})", item=str(path)
        ) from None
    binary = binary or isinstance(write, bytes)
    try:
        mode, encoding = ("wb", None) if binary else ("w", "utf-8")
        fh: Any
        with os.fdopen(fd, mode, encoding=encoding) as fh:
            if isinstance(write, (str, bytes)):
                fh.write(write)
            else:
                write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path
