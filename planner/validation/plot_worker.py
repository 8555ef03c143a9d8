"""The report's PNG plots drawn in a child process, while the parent writes the scene and the page.

The PNGs (matplotlib: about 1.3 s for the demo's six figures, and 0.35 s to import matplotlib) need only
the run. A :class:`PlotWorker` starts a fresh interpreter as soon as it is created (``python -m
planner.validation.plot_worker``: spawned, never forked, so no numba or BLAS thread state is copied);
the child imports matplotlib and the report module on the other core while the parent tracks, then
waits. :meth:`PlotWorker.submit` hands it the run (pickled through its stdin by a thread, so the
parent never blocks on the pipe) and the folder; :meth:`PlotWorker.wait` returns the PNGs' paths. The
child draws them with :func:`planner.validation.report.write_plots`, so the files are the same bytes
as when drawn in the parent (tested).

A child that fails (an exception, a signal, a PNG missing after it exits) is a
:class:`~planner.errors.PlannerError` carrying the child's message, never a silently missing file.
Leaving the ``with`` block without :meth:`~PlotWorker.wait` (an error in the parent) stops the child.
"""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

from planner.errors import PlannerError

__all__ = ["PlotWorker"]


class PlotWorker:
    """A child process that writes the report's PNG plots of one run (see the module docstring)."""

    def __init__(self) -> None:
        root = str(Path(__file__).resolve().parents[2])  # the folder holding this `planner` package
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
        try:
            self._proc: subprocess.Popen[bytes] | None = subprocess.Popen(
                [sys.executable, "-m", "planner.validation.plot_worker"],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
            )  # fmt: skip
        except OSError as exc:
            raise PlannerError(f"cannot start the plot worker ({sys.executable}): {exc}") from None
        self._feeder: threading.Thread | None = None
        #: the PNG paths the child writes (known at :meth:`submit`), for ``begin_run(keep=...)``
        self.paths: tuple[Path, ...] = ()

    @property
    def submitted(self) -> bool:
        """Whether the worker has been given its run."""
        return self._feeder is not None

    def submit(self, result: Any, out_dir: str | os.PathLike[str], tolerances: Any = None) -> None:
        """Hand the child the :class:`~planner.validation.result.TrackingResult`, the folder for the
        PNGs and the :class:`~planner.validation.result.Tolerances` (None: the defaults)."""
        from planner.validation.report import plot_names

        if self._proc is None or self.submitted:
            raise PlannerError("this plot worker was already given its run (one run per worker)")
        out = Path(out_dir)
        self.paths = tuple(out / f"{name}.png" for name in plot_names(result))
        job = pickle.dumps({"result": result, "out": str(out), "tolerances": tolerances}, protocol=5)
        stdin, self._proc.stdin = self._proc.stdin, None  # ours to close; communicate() must not flush it

        def feed() -> None:
            try:
                if stdin is not None:
                    stdin.write(job)
                    stdin.close()
            except OSError:  # the child died before reading: wait() reports why
                pass

        self._feeder = threading.Thread(target=feed, name="plot-worker-feed", daemon=True)
        self._feeder.start()

    def wait(self) -> dict[str, Path]:
        """Wait for the child; returns ``{name: path}`` of the PNGs it wrote (in the order of
        :func:`~planner.validation.report.write_plots`).

        Raises:
            PlannerError: the child failed, or a PNG it reported is missing.
        """
        if self._proc is None or self._feeder is None:
            raise PlannerError("the plot worker has no run to wait for (call submit first)")
        proc, self._proc = self._proc, None
        out, err_bytes = proc.communicate()
        self._feeder.join()
        err = err_bytes.decode(errors="replace")
        if err:
            sys.stderr.write(err)  # the child's warnings, or its traceback
        if proc.returncode != 0:
            last = err.strip().splitlines()[-1] if err.strip() else "no message"
            raise PlannerError(f"the plot worker failed (exit code {proc.returncode}): {last}")
        try:
            paths = {str(k): Path(v) for k, v in json.loads(out).items()}
        except (ValueError, AttributeError) as exc:
            raise PlannerError(f"the plot worker answered {out[:200]!r}, not its file list: {exc}") from None
        missing = [str(p) for p in self.paths if p not in paths.values() or not p.is_file()]
        if missing:
            raise PlannerError(f"the plot worker did not write {', '.join(missing)}")
        return paths

    def close(self) -> None:
        """Stop the child if it is still running (idempotent)."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.kill()
        proc.communicate()

    def __enter__(self) -> PlotWorker:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _main() -> int:
    """The child: import the plotting code at once, then read one job from stdin and draw it."""
    from planner.validation.report import write_plots

    data = sys.stdin.buffer.read()
    if not data:  # the parent went away before submitting
        return 0
    job = pickle.loads(data)  # our own parent's pipe: trusted
    paths = write_plots(job["result"], job["out"], job["tolerances"])
    sys.stdout.write(json.dumps({name: str(p) for name, p in paths.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(_main())
