"""The background compile of the demo: on an empty numba cache it announces the IK and collision groups
once and leaves every kernel of both cached; on the then-warm cache it starts nothing and says nothing."""

from __future__ import annotations

import os
import signal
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


FIRST_USERS = """
import robots
from planner.collision.limit import CollisionLimit
from planner.ik import DifferentialIK
robot = robots.load("ur5")
for _ in range(2):
    DifferentialIK(robot)
    CollisionLimit(robot, self_collision=True)
"""


def test_first_users_announce_their_group_once_on_a_cold_cache(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    env["PYTHONPATH"] = str(Path(planner.__file__).parent.parent)
    proc = subprocess.run([sys.executable, "-c", FIRST_USERS], env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    err = proc.stderr
    assert err.count("compiling IK kernels, once per machine: ~6 s (2 of 2 not cached yet") == 1
    assert err.count("compiling collision kernels, once per machine: ~4 s (4 of 4 not cached yet") == 1


CANCEL = """
from planner.cli import precompile
job = precompile.start(("collision",))
worker = job.processes[0]
try:
    with job:
        raise KeyError("planning failed")
except KeyError:
    pass
print(worker.returncode, len(job.processes))
"""


def test_an_error_while_planning_stops_the_worker(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    env["PYTHONPATH"] = str(Path(planner.__file__).parent.parent)
    proc = subprocess.run([sys.executable, "-c", CANCEL], env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [str(-signal.SIGTERM), "0"]  # stopped, not waited for
