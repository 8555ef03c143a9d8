"""Compile the kernel groups in background processes while a command imports, loads and plans.

On an empty numba cache a first ``python -m planner demo`` compiles three independent groups of kernels
(spline, IK, collision; about 5.1, 4.5 and 2.9 s of CPU on the project's 2-core machine, numba's
compile events); the install (:func:`compile_all`) also a fourth, the scalar ``sample(t)`` and position
spline kernels the demo does not call (3.8 s). :func:`start` launches, at the command's very start
(after its flags are checked), background processes ``python -m planner.cli.precompile PART ...``, one
per entry of ``workers`` (the demo's: :data:`DEMO_WORKERS`, two for the two cores, the groups split
into :data:`PARTS` so that both end about together). Each imports only numpy, numba and the kernel
modules of its parts (not Pinocchio, not the package's ``ik``/``collision`` ``__init__``), calls every
kernel once on tiny inputs of exactly the types the demo passes (one signature per kernel), leaves the
compiled code in the cache and reports each part done on its stdout. The command goes on;
:meth:`Precompile.wait` blocks only right before a group's first use (the spline before planning, the
IK and collision before the first tick), and the command then loads those kernels from the cache: it
compiles nothing itself (``tests/test_precompile.py`` counts numba's compile events in the demo's
process).

The warm-up inputs live in this one module, next to the kernel lists they cover
(:data:`planner._kernels.SPLINE_KERNELS`, :data:`planner.ik._kernels.IK_KERNELS`,
:data:`planner.collision.distance.COLLISION_KERNELS`, :data:`planner._kernels.SCALAR_KERNELS`,
:data:`~planner._kernels.POSITION_KERNELS`); the spline group is warmed through the real constructors
(the demo's waypoint file, then a batch sample), so it follows the spline kernels' signatures wherever
they change.

A worker that fails or is killed costs nothing but its time: its stdout closes, the wait returns and
the command compiles what is missing itself (numba writes its cache files to a temporary name and
renames them, so two processes compiling the same kernel leave one valid entry). A warm cache starts
nothing. Each group pending is announced once, on stderr, by :func:`planner._numba_cache.announce`.
The machine is shared: the background only pays off when the second core is free (measured in
``benchmarks/bench_cold_start.py`` against the same demo compiling in its own process).
"""

from __future__ import annotations

import atexit
import os
import select
import subprocess
import sys
import types
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

__all__ = ["DEMO_WORKERS", "GROUPS", "INSTALL_WORKERS", "Precompile", "start"]

GROUPS = ("spline", "ik", "collision", "sampling")
#: the parts a worker compiles one at a time (``group.part``): the collision group in two, so that the
#: two workers' loads balance
PARTS = {
    "spline": ("spline",),
    "ik": ("ik",),
    "collision": ("collision.kinematics", "collision.distances"),
    "sampling": ("sampling",),
}
#: the demo's background processes and the parts each compiles, in order: two, for the two cores. The
#: spline kernels, needed first (planning), lead one; the rest is split so that both end together
#: (compile CPU measured on the project's machine: spline 5.1 s, IK 4.5 s, the collision kinematics
#: and rows 0.9 s; the pair distances, the verdict's whole-run pass and the loop's one-call collision
#: tick about 4 s (6.8 s wall on 2026-12-21, against 4.0 s before the two, at that day's slower pace);
#: each worker also pays ~0.8 s of imports and numba setup)
DEMO_WORKERS: tuple[tuple[str, ...], ...] = (
    ("spline", "collision.kinematics"),
    ("ik", "collision.distances"),
)
#: the install's (:func:`compile_all`): every group, the demo's and the sampling kernels it does not
#: call, balanced on two workers (one part at a time, 2026-12-21: spline 9.2 s, sampling 3.6 s, then
#: about 1 s more with eval_position_one; IK 6.6 s, collision kinematics 2.1 s, distances 4.9 s, each
#: with ~1 s of worker start-up)
INSTALL_WORKERS: tuple[tuple[str, ...], ...] = (
    ("spline", "sampling"),
    ("ik", "collision.kinematics", "collision.distances"),
)
_DONE = "done "  # the worker's line after each part
#: the longest silence [s] of a worker (one part's compile takes ~5 s of CPU) before it is given up on
WAIT_TIMEOUT = 120.0


def group_kernels(group: str) -> tuple[str, tuple[Any, ...], float]:
    """(label, dispatchers, compile seconds) of a group, as announced by its first user."""
    if group == "spline":
        from planner import _kernels

        return "spline", _kernels.SPLINE_KERNELS, _kernels.SPLINE_COMPILE_SECONDS
    if group == "ik":
        from planner.ik import _kernels as K

        return "IK", K.IK_KERNELS, K.IK_COMPILE_SECONDS
    if group == "sampling":
        from planner import _kernels

        seconds = _kernels.SCALAR_COMPILE_SECONDS + _kernels.POSITION_COMPILE_SECONDS
        return "scalar and position sample", _kernels.SCALAR_KERNELS + _kernels.POSITION_KERNELS, seconds
    from planner.collision import distance

    return "collision", distance.COLLISION_KERNELS, distance.COLLISION_COMPILE_SECONDS


def part_kernels(part: str) -> tuple[Any, ...]:
    """The dispatchers of one part (a whole group, or ``collision.kinematics`` / ``.distances``)."""
    if part.startswith("collision."):
        from planner.collision import distance as D

        kinematics = (D._forward, D._ends, D.damper_rows)
        return (
            kinematics
            if part == "collision.kinematics"
            else (D._pair_distances, D._run_distances, D._tick_rows)
        )
    return group_kernels(part)[1]


def _cached(part: str) -> bool:
    from planner import _numba_cache

    return all(_numba_cache.is_cached(k) for k in part_kernels(part))


@dataclass
class Precompile:
    """The background compile processes of one command (empty when the cache was warm).

    ``owner`` maps each part (:data:`PARTS`) to the process compiling it; ``done`` holds the parts
    known compiled (or given up on: a worker that exited, or one silent for ``timeout`` seconds, which
    is then stopped: a hung worker never hangs the command)."""

    processes: list[subprocess.Popen[bytes]] = field(default_factory=list)
    owner: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)
    done: set[str] = field(default_factory=set)
    timeout: float = WAIT_TIMEOUT
    _pending: dict[int, bytes] = field(default_factory=dict)

    def wait(self, *groups: str) -> None:
        """Block until the named groups (all when none named) are compiled or their workers exited.

        A worker that reported all its parts is not waited for while it exits (a few tenths of a
        second of interpreter shutdown): it is reaped at this process's exit."""
        parts = [q for g in groups for q in PARTS.get(g, (g,))] if groups else list(self.owner)
        for part in parts:
            p = self.owner.get(part)
            while p is not None and part not in self.done:
                line = self._next_line(p)
                if not line:  # the worker exited (finished, failed or killed): nothing more to wait for
                    self.done.update(g for g, q in self.owner.items() if q is p)
                    p.wait()
                    break
                if line.startswith(_DONE):
                    self.done.add(line[len(_DONE) :].strip())
        if not groups:
            for p in self.processes:
                if p.stdout is not None:
                    p.stdout.close()
                if p.poll() is None:  # done with its parts, still exiting: reaped when this process ends
                    atexit.register(p.wait)
            self.processes.clear()

    def _next_line(self, p: subprocess.Popen[bytes]) -> str:
        """The worker's next line, or "" once it exited or stayed silent for ``timeout`` [s] (then it
        is stopped). Reads the raw pipe (lines kept in ``_pending``), so that no line waits in a
        buffer that ``select`` cannot see."""
        if p.stdout is None:
            return ""
        fd = p.stdout.fileno()
        while b"\n" not in self._pending.get(fd, b""):
            try:
                ready, _, _ = select.select([fd], [], [], self.timeout)
            except (OSError, ValueError):  # no select on this pipe (a platform without it): just read
                ready = [fd]
            if not ready:
                p.kill()
                return ""
            chunk = os.read(fd, 4096)
            if not chunk:
                return ""
            self._pending[fd] = self._pending.get(fd, b"") + chunk
        line, _, rest = self._pending[fd].partition(b"\n")
        self._pending[fd] = rest
        return line.decode() + "\n"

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
    """Start one background compile process per entry of ``workers`` (groups or their parts,
    :data:`PARTS`) for the parts not yet cached.

    The spline kernels' cache is looked at first (their module is light): when it is cold, the cache
    is taken as empty and every worker starts at once, before this process imports the IK and collision
    modules (Pinocchio) to announce them; each worker skips a part it finds cached. When the spline
    kernels are cached, only the uncached parts get a worker (one for all of them)."""
    from planner import _numba_cache

    job = Precompile()
    workers = tuple(tuple(q for g in w for q in PARTS.get(g, (g,))) for w in workers)  # groups: parts
    parts = [q for w in workers for q in w]
    cold = "spline" in parts and not _cached("spline")
    if cold:
        plan = [tuple(w) for w in workers]
    else:
        plan = [tuple(q for q in parts if not _cached(q))]
    for wanted in plan:
        if wanted:
            p = _spawn(wanted)
            job.processes.append(p)
            job.owner.update(dict.fromkeys(wanted, p))
    for group in dict.fromkeys(q.split(".")[0] for q in job.owner):
        label, kernels, seconds = group_kernels(group)
        _numba_cache.announce(label, kernels, seconds)
    return job


def _spawn(groups: tuple[str, ...]) -> subprocess.Popen[bytes]:
    env = dict(os.environ)  # the worker imports this very package, wherever it was imported from
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p)
    command = [sys.executable, "-m", "planner.cli.precompile", *groups]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env, bufsize=0)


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
    """The demo's plan on the demo's own waypoint file, then a batch sample (as tracking samples the
    reference), then a two-attitude trajectory: the exact spline kernels with the demo's types,
    through the constructors."""
    import numpy as np

    from planner.cli.demo import demo_waypoints_path
    from planner.io.waypoints import load_waypoints
    from planner.trajectories.orientation import AngleAxisTrajectory

    waypoints = load_waypoints(demo_waypoints_path())
    base = np.zeros(3) if waypoints.has_position else None
    reference = waypoints.to_trajectory(base_rotation=np.eye(3), base_position=base)
    t0, t1 = float(reference.times[0]), float(reference.times[-1])
    reference.sample(np.linspace(t0, t1, 7))
    # the group's last kernel: the projection of single rotations (planner.checks.as_rotation), which
    # the spline constructor does inside planner._kernels.segments instead
    AngleAxisTrajectory(np.eye(3), np.eye(3), 1.0)


def _warm_sampling() -> None:
    """The sampling kernels the demo does not call, each for its one signature:
    :func:`planner._kernels.eval_one` and :func:`~planner._kernels.eval_position_one` (the scalar
    ``sample(t)``) and :func:`~planner._kernels.eval_position` (a
    :class:`~planner.trajectories.PositionSpline`'s batch). The
    demo does not compile them: the install does (:data:`INSTALL_WORKERS`)."""
    from planner import _kernels

    _kernels.entry_point(_kernels.eval_one, _kernels.EVAL_ONE_SIGNATURE)
    _kernels.entry_point(_kernels.eval_position_one, _kernels.EVAL_ONE_SIGNATURE)
    _kernels.entry_point(_kernels.eval_position, _kernels.EVAL_POSITION_SIGNATURE)


def _warm_ik() -> None:
    """:func:`planner.ik._kernels.tick` and ``tick_ok`` with the types of ``planner.ik.solver`` (a
    6-joint arm, a 2-tick buffer, Pinocchio's outputs copied to C-contiguous float64)."""
    import numpy as np

    from planner.ik import _kernels as K  # planner.ik bare: see main()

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


def _collision_inputs() -> dict[str, Any]:
    """Tiny inputs of the collision kernels with the types of
    :class:`planner.collision.limit.CollisionLimit` (``J`` Fortran-ordered: Pinocchio's ``data.J``)."""
    import numpy as np

    nj, m, P = 3, 2, 2
    return {
        "parents": np.array([0, 0, 1]), "R0": np.tile(np.eye(3), (nj, 1, 1)), "p0": np.zeros((nj, 3)),
        "axes": np.eye(3), "idx": np.arange(nj) - 1, "q": np.zeros(2), "Rj": np.zeros((nj, 3, 3)),
        "pj": np.zeros((nj, 3)), "E": np.zeros((3, 3)), "A": np.zeros((m, 3)), "B": np.ones((m, 3)),
        "pairs": np.array([[0, 1], [0, -1]]), "kind": np.zeros(1, dtype=np.int64),
        "R": np.eye(3)[None].copy(), "p": np.zeros((1, 3)), "prm": np.ones((1, 4)), "d": np.zeros(P),
        "pa": np.zeros((P, 3)), "pb": np.zeros((P, 3)), "n": np.zeros((P, 3)),
        "J": np.asfortranarray(np.zeros((6, 2))),
    }  # fmt: skip


def _warm_kinematics() -> None:
    """The capsule kinematics and the damper rows."""
    import numpy as np

    from planner.collision import distance as D

    x = _collision_inputs()
    D._forward(x["parents"], x["R0"], x["p0"], x["axes"], x["idx"], x["q"], x["Rj"], x["pj"], x["E"])
    D._ends(x["Rj"], x["pj"], np.array([1, 2]), np.zeros((2, 3)), np.ones((2, 3)), x["A"], x["B"])
    D.damper_rows(x["J"], np.ones((2, 2)), x["pairs"], x["d"], x["pa"], x["pb"], x["n"], 0.1, 0.005, 0.3,
                  np.zeros((2, 2)), np.zeros(2))  # fmt: skip


def _warm_distances() -> None:
    """The pair distances (capsule-capsule and capsule-obstacle), and the whole run's of the verdict."""
    import numpy as np

    from planner.collision import distance as D

    x = _collision_inputs()
    D._pair_distances(x["A"], x["B"], np.full(2, 0.1), x["pairs"], x["kind"], x["R"], x["p"], x["prm"],
                      x["d"], x["pa"], x["pb"], x["n"])  # fmt: skip
    D._run_distances(x["parents"], x["R0"], x["p0"], x["axes"], x["idx"], np.zeros((2, 2)), x["Rj"], x["pj"],
                     x["E"], np.array([1, 2]), np.zeros((2, 3)), np.ones((2, 3)), x["A"], x["B"],
                     np.full(2, 0.1), x["pairs"], x["kind"], x["R"], x["p"], x["prm"], x["d"], x["pa"],
                     x["pb"], x["n"], np.array([0, 1]), np.zeros((2, 2)))  # fmt: skip
    D._tick_rows(x["parents"], x["R0"], x["p0"], x["axes"], x["idx"], x["q"], x["Rj"], x["pj"], x["E"],
                 np.array([1, 2]), np.zeros((2, 3)), np.ones((2, 3)), x["A"], x["B"], np.full(2, 0.1),
                 x["pairs"], x["kind"], x["R"], x["p"], x["prm"], x["d"], x["pa"], x["pb"], x["n"], x["J"],
                 np.ones((2, 2)), 0.1, 0.005, 0.3, np.zeros((2, 2)), np.zeros(2), np.zeros(2))  # fmt: skip


_WARM: dict[str, Callable[[], None]] = {
    "spline": _warm_spline,
    "ik": _warm_ik,
    "collision.kinematics": _warm_kinematics,
    "collision.distances": _warm_distances,
    "sampling": _warm_sampling,
}


def compile_all(timeout: float = 600.0) -> list[str]:
    """Compile every kernel group now, in :data:`INSTALL_WORKERS` parallel processes, and wait for them
    (``timeout``: the longest silence [s] of a worker); returns the parts still not cached (empty when
    all compiled). This process imports only the kernel modules, like a worker: it is what the editable
    install's build step runs (``tools/build_backend.py``), where Pinocchio is not installed."""
    _bare_package("planner.ik")
    _bare_package("planner.collision")
    job = start(INSTALL_WORKERS)
    job.timeout = timeout
    job.wait()
    for p in job.owner.values():
        p.wait()
    return _missing()


def _missing() -> list[str]:
    """The parts (:data:`PARTS`) whose kernels are not all cached."""
    return [q for parts in PARTS.values() for q in parts if not _cached(q)]


def main(argv: list[str]) -> int:
    """The worker: compile the named parts in order (those not cached yet), reporting each done.
    ``--all``: every part, in parallel workers (:func:`compile_all`); exit code 1 if some part is
    still not cached afterwards. ``--check``: compile nothing, exit code 1 if some part is not cached."""
    _bare_package("planner.ik")
    _bare_package("planner.collision")
    if argv in (["--all"], ["--check"]):
        missing = compile_all() if argv == ["--all"] else _missing()
        if missing:
            print(f"planner: kernels not compiled: {', '.join(missing)}", file=sys.stderr)
        return 1 if missing else 0
    for part in argv:
        if not _cached(part):
            _WARM[part]()
        print(_DONE + part, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
