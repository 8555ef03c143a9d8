"""Compile kernel groups in a background process while a command plans (cold cache only).

On an empty numba cache a first ``python -m planner demo`` compiles three independent groups of kernels
(spline, IK, collision; about 4.4, 5.7 and 4.4 s of CPU on the project's 2-core machine, measured with
numba's compile events). :func:`start` launches one fresh process for the named groups that are not
cached (``python -m planner.cli.precompile GROUP ...``), which runs each group's kernels once on a tiny
problem of the same types (so the same one signature per kernel) and leaves them in the cache, while
the command goes on (and compiles the other groups itself); :meth:`Precompile.wait` blocks, before the
first tick, until the worker is done, so the tracking loads those kernels from the cache. A warm cache
starts nothing.

The demo hands only the collision group to the background: the worker pays the imports (~1.5 s of
CPU) and the machine is shared, so a worker compiling the IK too kept the main process waiting
(measured on the project's machine under a load of ~2: IK and collision in the worker 23.6 s wall,
the collision group alone 19.0 s, nothing in the background 21.4 s).

A worker that fails costs nothing but its time: the command then compiles what is missing itself
(numba's cache files are written to a temporary name and renamed, so two processes compiling the same
kernel leave one valid entry). Each group started is announced once, on stderr, by
:func:`planner._numba_cache.announce`.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass, field
from typing import Any

__all__ = ["GROUPS", "Precompile", "start"]

GROUPS = ("ik", "collision")


def _kernels(group: str) -> tuple[str, tuple[Any, ...], float]:
    """(label, dispatchers, compile seconds) of a group, as announced by its first user."""
    if group == "ik":
        from planner.ik import _kernels as K

        return "IK", K.IK_KERNELS, K.IK_COMPILE_SECONDS
    from planner.collision import limit

    return "collision", limit.COLLISION_KERNELS, limit.COLLISION_COMPILE_SECONDS


@dataclass
class Precompile:
    """The background compile processes of one command (empty when the cache was warm)."""

    processes: list[subprocess.Popen[bytes]] = field(default_factory=list)

    def wait(self) -> None:
        """Block until every worker has exited (their exit status is not needed: see the module)."""
        for p in self.processes:
            p.wait()
        self.processes.clear()

    def cancel(self) -> None:
        """Stop the workers still running (a command that fails before it tracks leaves none behind;
        a kernel cut short is simply compiled again by the next run)."""
        for p in self.processes:
            p.terminate()
            p.wait()
        self.processes.clear()

    def __enter__(self) -> Precompile:
        return self

    def __exit__(self, *exc: object) -> None:
        """On an error inside the block, :meth:`cancel`; otherwise :meth:`wait`."""
        if exc[0] is not None:
            self.cancel()
        else:
            self.wait()


def start(groups: tuple[str, ...] = GROUPS) -> Precompile:
    """Start one background compile process for the groups whose kernels are not all cached.

    One process for all of them, not one each: every worker pays the imports (numpy, numba, Pinocchio,
    the package: ~1.5 s of CPU), and the main process compiles the spline kernels on the other core."""
    from planner import _numba_cache

    job = Precompile()
    pending = []
    for group in groups:
        label, kernels, seconds = _kernels(group)
        if not all(_numba_cache.is_cached(k) for k in kernels):
            _numba_cache.announce(label, kernels, seconds)
            pending.append(group)
    if not pending:
        return job
    env = dict(os.environ)  # the worker imports this very package, wherever it was imported from
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p)
    command = [sys.executable, "-m", "planner.cli.precompile", *pending]
    job.processes.append(
        subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    )
    return job


class _Hold:
    """A constant attitude (and position) reference: the tool at home, zero rates, over 3 ms."""

    def __init__(self, rotation: Any, position: Any) -> None:
        import numpy as np

        self.times = np.array([0.0, 0.003])
        self._sample = {"rotation": rotation, "position": position}
        for name in ("angular_velocity", "angular_acceleration", "linear_velocity", "linear_acceleration"):
            self._sample[name] = np.zeros(3)

    def sample(self, t: float) -> Any:
        from types import SimpleNamespace

        return SimpleNamespace(**self._sample)


def _warm_ik() -> None:
    """A few ticks of the demo's IK (the start solved statically, then the OSQP loop) on the UR5."""
    import pinocchio as pin

    import robots
    from planner.validation.tracking import track

    robot = robots.load("ur5")
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_home)
    tool = data.oMf[robot.model.getFrameId(robot.tool_frame)]
    hold = _Hold(tool.rotation.copy(), tool.translation.copy())
    no_polish = {"polish": False}  # the demo's collision path never polishes
    track(robot, hold, q0=None, dt=1e-3, solver="osqp", solver_options=no_polish)


def _warm_collision() -> None:
    """The demo's collision limit (self-collision and the table) at the home posture."""
    import numpy as np
    import pinocchio as pin

    import robots
    from planner.cli.demo import DEMO_TABLE, demo_waypoints_path
    from planner.collision.limit import CollisionLimit
    from planner.io.obstacles import load_obstacles

    robot = robots.load("ur5")
    table = load_obstacles(demo_waypoints_path().with_name(DEMO_TABLE))
    limit = CollisionLimit(robot, table, self_collision=True)
    q = np.array(robot.q_home, dtype=float)
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q)
    limit.constraint(robot.model, data, q, np.zeros(robot.model.nv), 1e-3)


def main(argv: list[str]) -> int:
    for group in argv:
        {"ik": _warm_ik, "collision": _warm_collision}[group]()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
