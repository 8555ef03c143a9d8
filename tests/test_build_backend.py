"""The build backend's install-time compile (``tools/build_backend.py``): it leaves every kernel group
cached without Pinocchio, Meshcat or matplotlib importable (pip's build environment has only
``KERNEL_REQUIRES``), it never fails the install, it skips the compile where the target holds
another numba (the cache is per version), and it can be switched off."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import planner
from planner.cli import precompile

ROOT = Path(planner.__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))
import build_backend  # noqa: E402

# what pip's build environment does not have: importing any of them fails there
BLOCKED = ("pinocchio", "coal", "meshcat", "matplotlib", "qpsolvers", "example_robot_data", "plotly")


def test_the_install_compile_caches_every_group_with_only_the_kernel_requirements(tmp_path, monkeypatch):
    blocked = tmp_path / "blocked"
    for name in BLOCKED:
        (blocked / name).mkdir(parents=True)
        (blocked / name / "__init__.py").write_text(f"raise ImportError('{name} is not in the build env')\n")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("PYTHONPATH", str(blocked))
    assert build_backend.compile_kernels() is True
    check = (
        "from planner import _numba_cache\nfrom planner.cli import precompile\n"
        "print([sum(map(_numba_cache.is_cached, precompile.group_kernels(g)[1])) for g in precompile.GROUPS])"
    )
    monkeypatch.delenv("PYTHONPATH")
    proc = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str([len(precompile.group_kernels(g)[1]) for g in precompile.GROUPS])
    check = [sys.executable, "-m", "planner.cli.precompile", "--check"]  # what .ci/run asks after the install
    assert subprocess.run(check, capture_output=True, cwd=ROOT).returncode == 0
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "empty"))
    empty = subprocess.run(check, capture_output=True, text=True, cwd=ROOT)
    assert empty.returncode == 1
    assert "not compiled: spline, ik, collision.kinematics, collision.distances, sampling\n" in empty.stderr


def test_the_install_workers_compile_every_part_once():
    install = [q for w in precompile.INSTALL_WORKERS for q in w]
    assert sorted(install) == sorted(q for g in precompile.GROUPS for q in precompile.PARTS[g])
    assert len(precompile.INSTALL_WORKERS) == 2  # the project's two cores


def test_a_failed_compile_never_fails_the_install(monkeypatch, capsys):
    def broken(*args, **kwargs):
        raise OSError("no such interpreter")

    monkeypatch.setattr(build_backend.subprocess, "run", broken)
    assert build_backend.compile_kernels() is False
    assert "kernels not compiled at install (no such interpreter)" in capsys.readouterr().err

    def failing(*args, **kwargs):
        return subprocess.CompletedProcess(
            args, 1, "", "Traceback ...\nModuleNotFoundError: No module named 'numba'\n"
        )

    monkeypatch.setattr(build_backend.subprocess, "run", failing)
    assert build_backend.compile_kernels() is False
    err = capsys.readouterr().err
    assert "(exit 1)" in err and "No module named 'numba'" in err


def test_another_numba_in_the_target_skips_the_compile_and_says_why(monkeypatch, capsys):
    ran = []
    monkeypatch.setattr(build_backend.subprocess, "run", lambda *a, **k: ran.append(a))
    monkeypatch.setattr(build_backend, "_installed_numba", lambda: "0.60.0")
    monkeypatch.setattr(build_backend, "_build_numba", lambda: "0.68.1")
    assert build_backend.compile_kernels() is False and not ran
    assert "numba 0.60.0 is installed, the build environment has 0.68.1" in capsys.readouterr().err


def test_the_requirements_are_unpinned_and_the_versions_read_from_this_environment():
    import numba

    # an exact pin of the target's version could be missing from the index and fail the install
    assert all(">=" in r and "==" not in r for r in build_backend.KERNEL_REQUIRES)
    assert build_backend._installed_numba() == numba.__version__ == build_backend._build_numba()


@pytest.mark.parametrize(
    ("settings", "env", "wanted"),
    [(None, None, True), ({"precompile": "0"}, None, False), ({"precompile": "false"}, "1", False),
     (None, "0", False), (None, "off", False), ({"precompile": "1"}, "0", True), (None, "yes", True)],
)  # fmt: skip
def test_the_compile_can_be_switched_off(monkeypatch, settings, env, wanted):
    if env is None:
        monkeypatch.delenv("PLANNER_PRECOMPILE", raising=False)
    else:
        monkeypatch.setenv("PLANNER_PRECOMPILE", env)
    assert build_backend._wanted(settings) is wanted
