"""The background compile of the demo: on an empty numba cache two workers leave every kernel of the
three groups cached and the demo itself compiles nothing (the same printed results as a warm run); each
group is announced once; a warm cache starts nothing and says nothing; a worker that dies costs only
its time; ``--help`` and bad flags start no worker."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import planner
from planner.cli import main, precompile

# the demo in this process, counting numba's compile events here and the workers started
DEMO = """
from numba.core import event
from planner.cli import precompile
compiled, spawned = [], []
class Listener(event.Listener):
    def on_start(self, ev):
        compiled.append(ev.data["dispatcher"].py_func.__name__)
    def on_end(self, ev):
        pass
event.register("numba:compile", Listener())
spawn = precompile._spawn
precompile._spawn = lambda groups: spawned.append(groups) or spawn(groups)
from planner.cli import main
code = main(["demo", "--out", "out"])  # what python -m planner runs, then exit_now(code)
print("RESULT", code, len(spawned), len(compiled), ",".join(sorted(set(compiled))))
"""


def _env(cache: Path) -> dict[str, str]:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    env["PYTHONPATH"] = str(Path(planner.__file__).parent.parent)
    return env


def _demo(cache: Path, cwd: Path) -> tuple[list[str], str, str]:
    proc = subprocess.run([sys.executable, "-c", DEMO], env=_env(cache), cwd=cwd, capture_output=True,
                          text=True)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    return lines[:-1], lines[-1], proc.stderr


def test_cold_demo_compiles_nothing_itself_and_prints_what_a_warm_one_prints(tmp_path):
    cache = tmp_path / "cache"
    cold_out, cold, cold_err = _demo(cache, tmp_path)
    assert cold == "RESULT 0 2 0 "  # exit 0, two workers, no compile event in the demo's process
    for label in ("spline", "IK", "collision"):
        assert cold_err.count(f"compiling {label} kernels, once per machine") == 1, cold_err
    warm_out, warm, warm_err = _demo(cache, tmp_path)
    assert warm == "RESULT 0 0 0 " and "compiling" not in warm_err
    def results(lines: list[str]) -> list[str]:  # all but the measured times
        return [line for line in lines if not line.startswith("tracked:") and "solve time" not in line]

    same = results(cold_out)
    assert same == results(warm_out)
    assert len(same) > 10 and any("orientation error RMS" in line for line in same)


DEAD_WORKERS = """
import time
from planner.cli import precompile
job = precompile.start()
for p in job.processes:
    p.kill()
t0 = time.perf_counter()
job.wait("spline")
job.wait("ik", "collision")
job.wait()
waited = time.perf_counter() - t0
print(sorted(job.done), len(job.processes), waited < 5.0)
"""


def test_a_killed_worker_ends_the_wait_and_leaves_the_compile_to_the_command(tmp_path):
    proc = subprocess.run([sys.executable, "-c", DEAD_WORKERS], env=_env(tmp_path), capture_output=True,
                          text=True)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    # every part of the demo's workers given up on, no process left, no wait for a compile that will
    # not come
    parts = sorted(q for w in precompile.DEMO_WORKERS for q in w)
    assert proc.stdout.split("]")[0] + "]" == str(parts)
    assert proc.stdout.split("]")[1].split() == ["0", "True"]


HUNG_WORKER = """
import os, signal, time
from planner.cli import precompile
job = precompile.start((("ik",),))
job.timeout = 0.5
worker = job.processes[0]
os.kill(worker.pid, signal.SIGSTOP)  # a worker that never reports
t0 = time.perf_counter()
job.wait("ik")
print(sorted(job.done), worker.returncode, time.perf_counter() - t0 < 5.0)
"""


def test_a_silent_worker_is_given_up_on_after_the_timeout(tmp_path):
    proc = subprocess.run([sys.executable, "-c", HUNG_WORKER], env=_env(tmp_path), capture_output=True,
                          text=True)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["['ik']", str(-signal.SIGKILL), "True"]  # stopped, not waited on


def test_lines_that_come_together_are_each_seen_at_once():
    """Two parts reported in one write (both were cached): the second is not left waiting in a buffer
    until the worker's next line (which here never comes)."""
    import time

    script = "print('done a'); print('done b', flush=True); import time; time.sleep(60)"
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, bufsize=0)
    job = precompile.Precompile(processes=[p], owner={"a": p, "b": p}, timeout=30.0)
    t0 = time.perf_counter()
    try:
        job.wait("a")
        job.wait("b")
        assert time.perf_counter() - t0 < 10.0 and job.done == {"a", "b"} and p.poll() is None
    finally:
        job.cancel()
    assert p.returncode == -signal.SIGTERM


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
    from planner.collision import distance
    from planner.ik import _kernels as K

    proc = subprocess.run([sys.executable, "-c", FIRST_USERS], env=_env(tmp_path), capture_output=True,
                          text=True)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    err = proc.stderr
    ik, coll = round(K.IK_COMPILE_SECONDS), round(distance.COLLISION_COMPILE_SECONDS)
    assert err.count(f"compiling IK kernels, once per machine: ~{ik} s (2 of 2 not cached yet") == 1
    n = len(distance.COLLISION_KERNELS)
    assert err.count(f"compiling collision kernels, once per machine: ~{coll} s ({n} of {n} not cached") == 1


CANCEL = """
from planner.cli import precompile
job = precompile.start((("collision",),))
worker = job.processes[0]
try:
    with job:
        raise KeyError("planning failed")
except KeyError:
    pass
print(worker.returncode, len(job.processes))
"""


def test_an_error_while_planning_stops_the_worker(tmp_path):
    proc = subprocess.run([sys.executable, "-c", CANCEL], env=_env(tmp_path), capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [str(-signal.SIGTERM), "0"]  # stopped, not waited for


@pytest.mark.parametrize("argv", [["--fps", "0"], ["--open"], ["--dt", "-1"]])
def test_bad_flags_start_no_worker(tmp_path, capsys, monkeypatch, argv):
    def refuse(*args, **kwargs):
        raise RuntimeError("a compile worker was started")

    monkeypatch.setattr(precompile, "start", refuse)
    assert main(["demo", "--out", str(tmp_path / "out"), *argv]) == 2
    assert re.search(r"--(fps|open|dt)", capsys.readouterr().err)


def test_help_starts_no_worker(monkeypatch, capsys):
    def refuse(*args, **kwargs):
        raise RuntimeError("a compile worker was started")

    monkeypatch.setattr(precompile, "start", refuse)
    with pytest.raises(SystemExit) as exc:
        main(["demo", "--help"])
    assert exc.value.code == 0 and "usage:" in capsys.readouterr().out


def test_the_worker_warms_exactly_the_listed_kernels(tmp_path):
    """A worker per group on an empty cache leaves all of that group's kernels cached and no others."""
    script = (
        "from planner import _numba_cache\nfrom planner.cli import precompile\n"
        "for g in precompile.GROUPS:\n"
        "    job = precompile.start(((g,),))\n"
        "    job.wait()\n"
        "    print(g, [sum(map(_numba_cache.is_cached, precompile.group_kernels(h)[1])) for h in "
        "precompile.GROUPS])\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], env=_env(tmp_path), capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    n = [len(precompile.group_kernels(g)[1]) for g in precompile.GROUPS]
    assert precompile.GROUPS == ("spline", "ik", "collision", "sampling")
    # after each group: it and the ones before it cached, no other
    expected = [f"{g} {n[: i + 1] + [0] * (len(n) - i - 1)}" for i, g in enumerate(precompile.GROUPS)]
    assert proc.stdout.splitlines() == expected
