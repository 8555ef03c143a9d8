"""The project's PEP 517 build backend: setuptools', plus the numba kernels compiled at an editable install.

``python3 -m pip install -e .`` (the README's first command) builds the editable wheel with setuptools,
then runs ``python -m planner.cli.precompile --all`` on the source tree: every kernel group (spline, IK,
collision) compiles once, in two parallel processes, into numba's cache next to the sources
(``planner/**/__pycache__``), so that the first ``python -m planner demo`` after the install finds the
kernels compiled instead of compiling them (about 20 s of CPU on the project's 2-core machine).

Why this works, and where it does not:

- An editable install runs the very files the cache was compiled from; numba's cache is keyed by each
  source file's path, modification time and size, by numba's version and by the CPU. A non-editable
  install (``pip install .``, a wheel) copies the files elsewhere, so nothing is compiled for it: its
  first run compiles in the background as usual (:mod:`planner.cli.precompile`).
- The compile runs in pip's isolated build environment, which gets numpy, scipy, numba and PyYAML (the
  kernel modules' only imports; :data:`KERNEL_REQUIRES`), unpinned: an exact pin of what the target
  holds could be missing from the index and fail the whole install. numba's cache is keyed by numba's
  version, so where the target environment already has another numba than the build environment got,
  the step is skipped (it would compile for nothing) and says so; the first run compiles. A target
  without numba yet gets the release pip resolves for both, normally the same one.
- A failed or interrupted compile never fails the install: it is reported on stderr (``pip -v``
  shows it) and the first run compiles what is missing.
- ``PLANNER_PRECOMPILE=0`` in the environment, or ``--config-settings precompile=0``, skips it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import time
from typing import Any

from setuptools import build_meta as _setuptools
from setuptools.build_meta import *  # noqa: F403  (the rest of the PEP 517 interface, unchanged)

#: what the kernel modules import (``planner/_kernels.py``, ``planner/ik/_kernels.py``,
#: ``planner/collision/distance.py``) plus what the spline warm-up reads (the demo's waypoint file)
KERNEL_REQUIRES = ("numpy>=1.24", "scipy>=1.10", "numba>=0.59", "pyyaml>=6.0")
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _wanted(config_settings: dict[str, Any] | None) -> bool:
    setting = (config_settings or {}).get("precompile", os.environ.get("PLANNER_PRECOMPILE", "1"))
    return str(setting).strip().lower() not in ("0", "false", "no", "off")


def _installed_numba() -> str | None:
    """The numba version installed in the target environment, if any (pip runs this backend with the
    target's interpreter, its site-packages hidden from ``sys.path``: they are read here by path)."""
    from importlib import metadata

    paths = [p for p in dict.fromkeys((sysconfig.get_path("purelib"), sysconfig.get_path("platlib"))) if p]
    try:
        for dist in metadata.distributions(path=paths):
            if (dist.metadata["Name"] or "").lower() == "numba":
                return str(dist.version)
    except Exception:  # an unreadable site-packages: as if numba were not there
        return None
    return None


def _build_numba() -> str | None:
    """The numba version of the build environment (this process's ``sys.path``), if any."""
    from importlib import metadata

    try:
        return metadata.version("numba")
    except metadata.PackageNotFoundError:
        return None


def get_requires_for_build_editable(config_settings: dict[str, Any] | None = None) -> list[str]:
    requires = list(_setuptools.get_requires_for_build_editable(config_settings))
    return requires + list(KERNEL_REQUIRES) if _wanted(config_settings) else requires


def build_editable(
    wheel_directory: str, config_settings: dict[str, Any] | None = None, metadata_directory: str | None = None
) -> str:
    name = _setuptools.build_editable(wheel_directory, config_settings, metadata_directory)
    if _wanted(config_settings):
        compile_kernels()
    return name


def compile_kernels() -> bool:
    """Run ``python -m planner.cli.precompile --all`` on the source tree; True when every kernel
    compiled. Skipped (False) when the target environment holds another numba than this one. Never
    raises: the install goes on either way."""
    target, here = _installed_numba(), _build_numba()
    if target is not None and here is not None and target != here:
        print(f"planner: kernels not compiled at install: numba {target} is installed, the build "
              f"environment has {here}, and numba's cache is per version; the first run compiles them",
              file=sys.stderr)  # fmt: skip
        return False
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (ROOT, env.get("PYTHONPATH", "")) if p)
    start = time.perf_counter()
    try:
        done = subprocess.run(
            [sys.executable, "-m", "planner.cli.precompile", "--all"],
            cwd=ROOT, env=env, capture_output=True, text=True, timeout=1800,
        )  # fmt: skip
    except (OSError, subprocess.SubprocessError) as exc:
        print(
            f"planner: kernels not compiled at install ({exc}); the first run compiles them", file=sys.stderr
        )
        return False
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        tail = "\n".join((done.stderr or "").strip().splitlines()[-5:])
        print(f"planner: kernels not compiled at install (exit {done.returncode}); the first run compiles "
              f"them\n{tail}", file=sys.stderr)  # fmt: skip
        return False
    print(f"planner: numba kernels compiled at install in {seconds:.1f} s", file=sys.stderr)
    return True
