"""The report's PNG plots drawn in a child process, while the parent writes the scene and the page.

The PNGs (matplotlib: about 0.7-0.9 s for the demo's six plots on prepared figures, 0.9-1.1 s on new
ones, and 0.4 s to import matplotlib) need only the run. A :class:`PlotWorker` starts a fresh
interpreter as soon as it is created (``python -m
planner.validation.plot_worker``: spawned, never forked, so no numba or BLAS thread state is copied);
the child imports matplotlib and the report module on the other core while the parent tracks, and
draws a made-up run to memory (:func:`~planner.validation.report.prepare_plots`), so that the real plots
find their figures, axes and ticks made (a quarter of their drawing time): first the plots whose axes
do not depend on the robot, then, once :meth:`PlotWorker.prepare` has told it the run's shape (the
demo does as soon as the robot is loaded), the joint plots; it stops as soon as a real job comes.
:meth:`PlotWorker.submit` hands it the run and the plots wanted (pickled through its stdin by a
thread, so the parent never blocks on the pipe): the demo hands it the time-series plots as soon as the
loop ends, and the clearance plot as soon as the clearances are known (the parent saves the time series
and writes the page meanwhile: the drawing here is the longer part of the work after the loop).
:meth:`PlotWorker.wait` returns the files' paths. The child draws the plots with
:func:`planner.validation.report.write_plots`, so the files are the same bytes as when drawn in the
parent (tested).

A child that fails (an exception, a signal, a PNG missing after it exits) is a
:class:`~planner.errors.PlannerError` carrying the child's message, never a silently missing file.
Leaving the ``with`` block without :meth:`~PlotWorker.wait` (an error in the parent) stops the child.
"""

from __future__ import annotations

import contextlib
import json
import numbers
import os
import pickle
import queue
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

from planner.errors import InputError, PlannerError

__all__ = ["PlotWorker"]


class PlotWorker:
    """A child process that writes the report's PNG plots of one run (see the module docstring)."""

    def __init__(self) -> None:
        env = dict(os.environ)
        root = _package_root()
        if root is not None:  # the child imports this very `planner`, also from a source checkout
            env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
        try:
            self._proc: subprocess.Popen[bytes] | None = subprocess.Popen(
                [sys.executable, "-m", "planner.validation.plot_worker"],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
            )  # fmt: skip
        except OSError as exc:
            raise PlannerError(f"cannot start the plot worker ({sys.executable}): {exc}") from None
        self._jobs: queue.Queue[bytes | None] = queue.Queue()
        self._feeder: threading.Thread | None = None
        self._ended = False
        #: the paths of the PNGs the child was asked for so far (for ``begin_run(keep=...)``)
        self.paths: tuple[Path, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        """The names of the plots the child was asked for so far."""
        return tuple(p.stem for p in self.paths)

    def prepare(self, joints: int, position_tracked: bool = True) -> None:
        """Tell the child the shape of the run to come (``joints`` joints, the position tracked or free),
        so that it makes the figures for it while it waits (see the module docstring); only a hint:
        a run of another shape is drawn as well, on figures made then."""
        if isinstance(joints, bool) or not isinstance(joints, numbers.Integral) or joints < 1:
            raise InputError(f"joints must be a positive whole number, got {joints!r}", item="joints")
        self._send({"prepare": (int(joints), bool(position_tracked))})

    def submit(self, result: Any, out_dir: str | os.PathLike[str], tolerances: Any = None,
               names: Any = None) -> None:  # fmt: skip
        """Ask the child for the plots ``names`` (default: every plot of
        :func:`~planner.validation.report.plot_names` not asked for yet) of the
        :class:`~planner.validation.result.TrackingResult` into ``out_dir``, with the
        :class:`~planner.validation.result.Tolerances` (None: the defaults). May be called again for
        other plots (the clearance plot once the clearances are known)."""
        from planner.validation.report import plot_names

        if self._proc is None or self._ended:
            raise PlannerError("this plot worker was already waited for or closed")
        out = Path(out_dir)
        wanted = [n for n in (plot_names(result) if names is None else names) if n not in self.names]
        if not wanted:
            return
        self.paths += tuple(out / f"{name}.png" for name in wanted)
        self._send({"result": result, "out": str(out), "tolerances": tolerances, "names": wanted})

    def _send(self, job: dict[str, Any]) -> None:
        """Queue a job for the child (pickled here; written by the feeder thread)."""
        if self._proc is None or self._ended:
            raise PlannerError("this plot worker was already waited for or closed")
        self._jobs.put(pickle.dumps(job, protocol=5))
        if self._feeder is None:
            stdin, self._proc.stdin = self._proc.stdin, None  # ours to close; communicate() must not
            self._feeder = threading.Thread(target=self._feed, args=(stdin,), name="plot-worker-feed",
                                            daemon=True)  # fmt: skip
            self._feeder.start()

    def end(self) -> None:
        """No more plots will be asked for: the child writes its answer and exits when it has drawn
        them (called by :meth:`wait`, and by ``write_report`` once it has asked for the last plots)."""
        if self._feeder is not None and not self._ended:
            self._ended = True
            self._jobs.put(None)

    def _feed(self, stdin: Any) -> None:
        """Write the queued jobs to the child's stdin (a thread: a full pipe never blocks the parent),
        then close it at the end mark."""
        try:
            while (job := self._jobs.get()) is not None:
                stdin.write(job)
                stdin.flush()
        except OSError:  # the child died: wait() reports why
            pass
        finally:
            with contextlib.suppress(OSError):
                stdin.close()

    def wait(self) -> dict[str, Path]:
        """Wait for the child; returns ``{name: path}`` of the files it wrote, in the order asked.

        Raises:
            PlannerError: the child failed, or a file asked for is missing.
        """
        if self._proc is None or self._feeder is None or not self.paths:
            raise PlannerError("the plot worker has no run to wait for (call submit first)")
        self.end()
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
            written = {str(k): Path(v) for k, v in json.loads(out).items()}
        except (ValueError, AttributeError) as exc:
            raise PlannerError(f"the plot worker answered {out[:200]!r}, not its file list: {exc}") from None
        missing = [str(p) for p in self.paths if written.get(p.stem) != p or not p.is_file()]
        if missing:
            raise PlannerError(f"the plot worker did not write {', '.join(missing)}")
        return {p.stem: p for p in self.paths}

    def close(self) -> None:
        """Stop the child if it is still running (idempotent)."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.kill()
        self._ended = True
        self._jobs.put(None)
        proc.communicate()

    def __enter__(self) -> PlotWorker:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _package_root() -> str | None:
    """The folder holding this ``planner`` package, unless it is a site-packages folder (an installed
    package is found there anyway, and putting site-packages ahead of the standard library on the
    child's path could shadow it)."""
    import site

    root = str(Path(__file__).resolve().parents[2])
    sites = {str(Path(p).resolve()) for p in [*site.getsitepackages(), site.getusersitepackages()]}
    return None if root in sites else root


def _read_jobs(jobs: queue.Queue[Any]) -> None:
    """Unpickle the parent's jobs from stdin into ``jobs`` (a thread: the drawing thread can then see
    that a job is waiting); then None at the parent's end mark (or if it went away), or the exception
    that stopped the reading."""
    try:
        while True:
            jobs.put(pickle.load(sys.stdin.buffer))  # our own parent's pipe: trusted
    except EOFError:
        jobs.put(None)
    except BaseException as exc:  # raised again by the drawing thread: the child fails with it
        jobs.put(exc)


def _main() -> int:
    """The child: import the plotting code and make the figures that do not depend on the robot (a
    made-up run drawn to memory, which also pays matplotlib's one-time costs: fonts, the Agg backend,
    the PNG encoder), then draw the jobs as they come: a ``prepare`` job makes the rest for the
    robot's shape, a real one writes its files. A preparation stops as soon as a real job is waiting."""
    jobs: queue.Queue[Any] = queue.Queue()  # read from the start: a hint sent meanwhile is seen below
    threading.Thread(target=_read_jobs, args=(jobs,), name="plot-worker-read", daemon=True).start()
    from planner.validation.report import FigurePool, prepare_plots, write_plots

    def waiting() -> bool:
        return not jobs.empty()

    pool = FigurePool()
    prepare_plots(pool, None, stop=waiting)  # the position tracked: the usual run (only a guess)
    written: dict[str, str] = {}
    while (job := jobs.get()) is not None:
        if isinstance(job, BaseException):
            raise job
        if "prepare" in job:  # a hint: if it fails, the plots are drawn all the same, on new figures
            try:
                joints, tracked = job["prepare"]
                prepare_plots(pool, joints, tracked, stop=waiting)
            except Exception as exc:
                sys.stderr.write(f"planner: the plot worker could not prepare its figures: {exc!r}\n")
                pool = FigurePool()
            continue
        paths = write_plots(job["result"], job["out"], job["tolerances"], names=job["names"], pool=pool)
        written.update({name: str(p) for name, p in paths.items()})
    sys.stdout.write(json.dumps(written))
    return 0


def _exit_code() -> int:
    """:func:`_main`'s exit code; an exception's traceback goes to stderr (its last line is the
    parent's message) and gives 1 (130 for SIGINT, a ``SystemExit``'s own code)."""
    import traceback

    try:
        return _main()
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1
    except KeyboardInterrupt:
        return 130
    except BaseException:
        traceback.print_exc()
        return 1


if __name__ == "__main__":
    code = _exit_code()
    sys.stdout.flush()
    sys.stderr.flush()
    # every PNG is written and renamed into place: skip the interpreter's teardown (0.1-0.3 s with
    # numpy, scipy and matplotlib loaded), which the parent would wait for. On an error too: the
    # reader thread may be waiting in a read of stdin, whose lock the teardown would then abort on.
    os._exit(code)
