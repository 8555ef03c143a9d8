"""The background compile of the demo: on an empty numba cache it announces the IK and collision groups
once and leaves every kernel of both cached; on the then-warm cache it starts nothing and says nothing."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import planner

SCRIPT = """
import sys
from planner import _numba_cache
from planner.cli import precompile
from planner.collision import limit
from planner.ik import _kernels as K
job = precompile.start()
started = len(job.processes)
job.wait()
kernels = K.IK_KERNELS + limit.COLLISION_KERNELS
print(started, sum(_numba_cache.is_cached(k) for k in kernels), len(kernels))
"""


def _run(cache: Path) -> tuple[list[int], str]:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    env["PYTHONPATH"] = str(Path(planner.__file__).parent.parent)
    proc = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, check=True)
    return [int(x) for x in proc.stdout.split()], proc.stderr


def test_cold_cache_compiles_both_groups_in_the_background_then_nothing(tmp_path):
    (started, cached, total), err = _run(tmp_path)
    assert (started, cached) == (1, total)  # one worker for both groups
    assert "compiling IK kernels, once per machine" in err
    assert "compiling collision kernels, once per machine" in err
    (started, cached, total), err = _run(tmp_path)
    assert (started, cached) == (0, total)
    assert "compiling" not in err
