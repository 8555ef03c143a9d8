"""Compile the kernel groups in background processes while a command imports, loads and plans.

On an empty numba cache a first ``python -m planner demo`` compiles three independent groups of kernels
(spline, IK, collision). :func:`start` launches, at the command's very start, background processes
(``python -m planner.cli.precompile GROUP ...``), one per entry of ``workers`` (the demo's:
:data:`DEMO_WORKERS`, one per core), each of which imports only numpy, numba and the kernel modules of
its groups (not Pinocchio, not the package's ``ik``/``collision`` ``__init__``), calls every kernel
once on tiny inputs of exactly the types the demo passes (one signature per kernel), leaves the
compiled code in the cache and reports each group done on its stdout. The command goes on, and
:meth:`Precompile.wait` blocks only right before a group's first use (the spline before planning, the
IK and collision before the first tick), so the command then loads those kernels from the cache.

The warm-up inputs live in this one module, next to the kernel lists they cover
(:data:`planner._kernels.SPLINE_KERNELS`, :data:`planner.ik._kernels.IK_KERNELS`,
:data:`planner.collision.distance.COLLISION_KERNELS`); the spline group is warmed through the real
constructors (the demo's waypoint file, then a batch and a scalar sample), so it follows the spline
kernels' signatures wherever they change. ``tests/test_precompile.py`` checks that the demo then
compiles nothing itself.

A worker that fails or is killed costs nothing but its time: its stdout closes, the wait returns and
the command compiles what is missing itself (numba writes its cache files to a temporary name and
renames them, so two processes compiling the same kernel leave one valid entry). A warm cache starts
nothing. Each group pending is announced once, on stderr, by :func:`planner._numba_cache.announce`.
"""

from __future__ import annotations

import os
import subprocess
import sys
import types
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

__all__ = ["DEMO_WORKERS", "GROUPS", "Precompile", "start"]

GROUPS = ("spline", "ik", "collision")
#: the demo's background processes and the groups each compiles, in order: two, for the two cores;
#: the spline group, needed first (planning), alone in one
DEMO_WORKERS: tuple[tuple[str, ...], ...] = (("spline",), ("ik", "collision"))
_DONE = "done "  # the worker's line after each group


def group_kernels(group: str) -> tuple[str, tuple[Any, ...], float]:
    """(label, dispatchers, compile seconds) of a group, as announced by its first user."""
    if group == "spline":
        from planner import _kernels

        return "spline", _kernels.SPLINE_KERNELS, _kernels.SPLINE_COMPILE_SECONDS
    if group == "ik":
        from planner.ik import _kernels as K

        return "IK", K.IK_KERNELS, K.IK_COMPILE_SECONDS
    from planner.collision import distance

    return "collision", distance.COLLISION_KERNELS, distance.COLLISION_COMPILE_SECONDS


def _cached(group: str) -> bool:
    from planner import _numba_cache

    return all(_numba_cache.is_cached(k) for k in group_kernels(group)[1])


@dataclass
class Precompile:
    """The background compile processes of one command (empty when the cache was warm).

    ``owner`` maps each group to the process compiling it; ``done`` holds the groups known compiled
    (or given up on: a worker that exited)."""

    processes: list[subprocess.Popen[str]] = field(default_factory=list)
    owner: dict[str, subprocess.Popen[str]] = field(default_factory=dict)
    done: set[str] = field(default_factory=set)

    def wait(self, *groups: str) -> None:
        """Block until the named groups (all when none named) are compiled or their worker exited."""
        for group in groups or tuple(self.owner):
            p = self.owner.get(group)
            while p is not None and group not in self.done:
                line = p.stdout.readline() if p.stdout is not None else ""
                if not line:  # the worker exited (finished, failed or killed): nothing more to wait for
                    self.done.update(g for g, q in self.owner.items() if q is p)
                    p.wait()
                    break
                if line.startswith(_DONE):
                    self.done.add(line[len(_DONE) :].strip())
        if not groups:
            for p in self.processes:
                p.wait()
                if p.stdout is not None:
                    p.stdout.close()
            self.processes.clear()

    def cancel(self) -> None:
        """Stop the workers still running (a command that fails before it tracks leaves none behind;
        a kernel cut short is simply compiled again by the next run)."""
        for p in self.processes:
            p.terminate()
            p.wait()
            if p.stdout is not None:
                p.stdout.close()
        self.processes.clear()
        self.done.update(self.owner)

    def __enter__(self) -> Precompile:
        return self

    def __exit__(self, *exc: object) -> None:
        """On an error inside the block, :meth:`cancel`; otherwise :meth:`wait` for every group."""
        if exc[0] is not None:
            self.cancel()
        else:
            self.wait()


def start(workers: tuple[tuple[str, ...], ...] = DEMO_WORKERS) -> Precompile:
    """Start one background compile process per entry of ``workers`` for the groups not yet cached.

    The spline group's cache is looked at first (its module is light): when it is cold, the cache is
    taken as empty and every worker starts at once, before this process imports the IK and collision
    modules (Pinocchio) to announce them; each worker skips a group it finds cached. When the spline
    group is cached, only the uncached groups get a worker (one for all of them)."""
    from planner import _numba_cache

    job = Precompile()
    groups = [g for w in workers for g in w]
    cold = "spline" in groups and not _cached("spline")
    if cold:
        plan = [tuple(w) for w in workers]
    else:
        plan = [tuple(g for g in groups if not _cached(g))]
    for wanted in plan:
        if wanted:
            p = _spawn(wanted)
            job.processes.append(p)
            job.owner.update(dict.fromkeys(wanted, p))
    for group in job.owner:
        label, kernels, seconds = group_kernels(group)
        _numba_cache.announce(label, kernels, seconds)
    return job


def _spawn(groups: tuple[str, ...]) -> subprocess.Popen[str]:
    env = dict(os.environ)  # the worker imports this very package, wherever it was imported from
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p)
    command = [sys.executable, "-m", "planner.cli.precompile", *groups]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env, text=True)


# ------------------------------------------------------------------------------------- the worker side


def _bare_package(name: str) -> None:
    """Make ``import name.module`` skip ``name/__init__.py`` (which imports Pinocchio): the worker
    needs only the kernel modules. The modules keep their real names (numba's cache is keyed by file)."""
    if name in sys.modules:
        return
    import planner

    pkg = types.ModuleType(name)
    pkg.__path__ = [os.path.join(os.path.dirname(planner.__file__), *name.split(".")[1:])]
    sys.modules[name] = pkg


def _warm_spline() -> None:
    """The demo's plan on the demo's own waypoint file, then a batch and a scalar sample (as tracking
    samples the reference): the exact spline kernels with the demo's types, through the constructors."""
    import numpy as np

    from planner.cli.demo import demo_waypoints_path
    from planner.io.waypoints import load_waypoints

    waypoints = load_waypoints(demo_waypoints_path())
    base = np.zeros(3) if waypoints.has_position else None
    reference = waypoints.to_trajectory(base_rotation=np.eye(3), base_position=base)
    t0, t1 = float(reference.times[0]), float(reference.times[-1])
    reference.sample(np.linspace(t0, t1, 7))
    reference.sample(0.5 * (t0 + t1))


def _warm_ik() -> None:
    """:func:`planner.ik._kernels.tick` and ``tick_ok`` with the types of ``planner.ik.solver`` (a
    6-joint arm, a 2-tick buffer, Pinocchio's outputs copied to C-contiguous float64)."""
    import numpy as np

    _bare_package("planner.ik")
    from planner.ik import _kernels as K

    nq = nv = 6
    lay = K.layout(2, nq, nv)
    buf = np.zeros(int(lay[K.O_END]))
    lims = buf[lay[K.O_LIMS] : lay[K.O_LIMS] + 4 * nv].reshape(4, nv)
    lims[0], lims[1], lims[2], lims[3] = -1.0, 1.0, 1.0, 1.0
    buf[lay[K.O_RREF] : lay[K.O_RREF] + 9] = np.eye(3).ravel()
    buf[lay[K.O_PAR] + K.P_MODE] = K.MODE_BOX
    buf[lay[K.O_PAR] + K.P_DT] = 1e-3
    J, T, drift, q = np.zeros((6, nv)), np.eye(4), np.zeros(6), np.zeros(nq)
    K.tick(buf, lay, 0, J, T, drift, q)
    K.tick_ok(q, np.zeros(nv), np.eye(3), np.zeros(3), np.zeros(3), np.zeros(3), lims.copy(), True)


def _warm_collision() -> None:
    """The capsule kinematics, the pair distances and the damper rows with the types of
    :class:`planner.collision.limit.CollisionLimit` (``J`` Fortran-ordered: Pinocchio's ``data.J``)."""
    import numpy as np

    _bare_package("planner.collision")
    from planner.collision import distance as D

    nj, m, P = 3, 2, 2
    Rj, pj = np.zeros((nj, 3, 3)), np.zeros((nj, 3))
    R0 = np.tile(np.eye(3), (nj, 1, 1))
    D._forward(np.array([0, 0, 1]), R0, np.zeros((nj, 3)), np.eye(3), np.arange(nj) - 1, np.zeros(2), Rj,
               pj, np.zeros((3, 3)))  # fmt: skip
    A, B = np.zeros((m, 3)), np.ones((m, 3))
    D._ends(Rj, pj, np.array([1, 2]), np.zeros((m, 3)), np.ones((m, 3)), A, B)
    pairs = np.array([[0, 1], [0, -1]])
    kind, R, p, prm = np.zeros(1, dtype=np.int64), np.eye(3)[None].copy(), np.zeros((1, 3)), np.ones((1, 4))
    d, pa, pb, n = np.zeros(P), np.zeros((P, 3)), np.zeros((P, 3)), np.zeros((P, 3))
    D._pair_distances(A, B, np.full(m, 0.1), pairs, kind, R, p, prm, d, pa, pb, n)
    J = np.asfortranarray(np.zeros((6, 2)))
    D.damper_rows(J, np.ones((m, 2)), pairs, d, pa, pb, n, 0.1, 0.005, 0.3, np.zeros((P, 2)), np.zeros(P))


_WARM: dict[str, Callable[[], None]] = {"spline": _warm_spline, "ik": _warm_ik, "collision": _warm_collision}


def main(argv: list[str]) -> int:
    _bare_package("planner.ik")
    _bare_package("planner.collision")
    for group in argv:
        if not _cached(group):
            _WARM[group]()
        print(_DONE + group, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
