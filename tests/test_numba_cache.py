"""The compiled kernels' cache: it works from a read-only copy of the package (a system install, a
container), falling back to the user-wide cache or, where that is read-only too, to a per-user folder
in the temporary directory; a cold cache says so once on stderr, a warm one says nothing."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import pytest

import planner
from planner import _numba_cache

SCRIPT = """
import sys
import numpy as np
import planner
from planner import _kernels
from planner.trajectories.position import PositionSpline
assert planner.__file__.startswith(sys.argv[1]), planner.__file__
PositionSpline([0.0, 1.0], np.zeros((2, 3))).sample(0.5)
stats = _kernels.eval_position_one.stats  # the scalar sample's kernel
print(sum(stats.cache_hits.values()), sum(stats.cache_misses.values()), stats.cache_path)
"""


def _set_read_only(path: Path, on: bool) -> None:
    """Read-only for everyone, root included: the immutable flag as root (root ignores modes)."""
    if os.geteuid() == 0:
        subprocess.run(["chattr", "-R", "+i" if on else "-i", str(path)], check=True, capture_output=True)
    else:
        for p in [path, *path.rglob("*")]:
            p.chmod((0o555 if p.is_dir() else 0o444) if on else 0o755)


@pytest.fixture
def read_only_tree(tmp_path):
    """A copy of the package without compiled caches, its folder made read-only; a read-only folder."""
    if os.geteuid() == 0 and shutil.which("chattr") is None:
        pytest.skip("running as root without chattr: no way to make a folder read-only for root")
    root = tmp_path / "site"
    shutil.copytree(
        Path(planner.__file__).parent, root / "planner", ignore=shutil.ignore_patterns("__pycache__")
    )
    locked = tmp_path / "locked-cache"
    locked.mkdir()
    # the package folder only: its parent (site-packages, say) may well be writable
    _set_read_only(root / "planner", True)
    _set_read_only(locked, True)
    try:
        yield root, locked
    finally:
        _set_read_only(root / "planner", False)
        _set_read_only(locked, False)


def _run(root: Path, xdg: Path, tmpdir: Path) -> tuple[int, int, str, str]:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(PYTHONPATH=str(root), XDG_CACHE_HOME=str(xdg), TMPDIR=str(tmpdir))
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(root)], env=env, capture_output=True, text=True, cwd=tmpdir
    )
    assert proc.returncode == 0, proc.stderr
    hits, misses, path = proc.stdout.split()
    return int(hits), int(misses), path, proc.stderr


@pytest.mark.parametrize("user_cache", ["writable", "read-only"])
def test_cache_works_from_a_read_only_package(read_only_tree, tmp_path, user_cache):
    root, locked = read_only_tree
    xdg = tmp_path / "xdg" if user_cache == "writable" else locked
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    hits, misses, path, err = _run(root, xdg, tmpdir)
    assert (hits, misses) == (0, 1) and "compiling position spline kernels, once per machine" in err
    expected = xdg / "numba" if user_cache == "writable" else tmpdir / f"planner-numba-cache-{os.getuid()}"
    assert Path(path).is_relative_to(expected), path
    hits, misses, path2, err = _run(root, xdg, tmpdir)
    assert (hits, misses) == (1, 0) and path2 == path  # loaded, not compiled
    assert "compiling" not in err
    assert not list(root.rglob("__pycache__"))


def test_configure_leaves_a_writable_tree_and_an_explicit_dir_alone(tmp_path, monkeypatch):
    assert _numba_cache.configure(str(tmp_path)) is None  # the source tree is writable
    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "mine"))
    monkeypatch.setattr(_numba_cache, "_writable", lambda path: False)
    assert _numba_cache.configure(str(tmp_path)) is None
    assert numba.config.CACHE_DIR == str(tmp_path / "mine")


def test_announce_looks_once_per_label(capsys):
    @numba.njit(cache=False)
    def never_cached(x):  # pragma: no cover - not called
        return x

    assert _numba_cache.announce("test-group", [never_cached], 4.0) == 1
    assert (
        "compiling test-group kernels, once per machine: ~4 s (1 of 1 not cached yet"
        in capsys.readouterr().err
    )
    assert _numba_cache.announce("test-group", [never_cached], 4.0) == 0
    assert capsys.readouterr().err == ""


def test_no_compile_notice_where_nothing_compiles(capsys, monkeypatch):
    """Under NUMBA_DISABLE_JIT the kernels run as Python: no notice, though nothing is cached."""

    def plain(x):  # pragma: no cover - not called
        return x

    monkeypatch.setattr(numba.config, "DISABLE_JIT", 1)
    assert _numba_cache.announce("test-no-jit", [plain], 4.0) == 0
    assert capsys.readouterr().err == ""
