"""Where a sweep's runs execute: in this process, in a local process pool, or on a Dask cluster.

Each engine maps :func:`~planner.sweep.run.run_one` over the configs and yields the rows as runs finish
(completion order), keeping only a bounded number of runs in flight, so the driver's memory does not
grow with the number of runs.

- :class:`SerialEngine`: in this process, one after the other (debugging, and the benchmarks' floor).
- :class:`LocalEngine` (the default): ``workers`` processes (default: every core), forked from a
  ``forkserver`` that imported the library once (``spawn`` where there is none), fed one run at a
  time through a pipe. A worker that dies (a crash, the OOM killer)
  costs only its run, which is retried once on a fresh worker and else becomes a row with the error
  ``WorkerLost``; a run that overruns its time limit by the grace margin (a run stuck inside one call,
  beyond the reach of the cooperative check in :func:`run_one`) has its worker killed and becomes a
  ``RunTimeLimit`` row. Workers ignore Ctrl-C; the driver stops them.
- :class:`DaskEngine`: ``client.submit(run_many, configs)`` (``chunk`` runs per task, default 4) on a
  ``dask.distributed`` cluster (the ``[dask]`` extra, imported only here). Dask re-runs the tasks of a
  lost worker elsewhere; a task that keeps killing workers (``KilledWorker``) becomes rows with that
  error. Time limits are the cooperative ones of :func:`run_one`.
"""

from __future__ import annotations

import asyncio
import collections
import itertools
import multiprocessing as mp
import os
import signal
import time
from collections.abc import Iterable, Iterator
from multiprocessing.connection import Connection, wait
from typing import Any

from planner.errors import InputError
from planner.sweep.grid import RunConfig
from planner.sweep.run import SUMMARY_FIELDS, inputs_of, run_one

__all__ = ["ENGINES", "DaskEngine", "LocalEngine", "SerialEngine", "make_engine"]

ENGINES = ("local", "dask", "serial")
#: extra time a run may take beyond its limit before the local engine kills its worker [s]
KILL_GRACE = 5.0
#: runs per Dask task: Dask's own cost per task (a few ms between scheduler and worker) is shared by
#: these runs; a lost worker's tasks are re-run whole by Dask
DASK_CHUNK = 4


def error_row(config: RunConfig, error_type: str, message: str) -> dict[str, Any]:
    """The row of a run that produced none itself (its worker was lost or killed)."""
    out = inputs_of(config)
    out.update(dict.fromkeys(SUMMARY_FIELDS))
    out.update(passed=False, reasons=[f"{error_type}: {message}"], error=message, error_type=error_type,
               summary_extra="{}", wall_time=None, cpu_time=None, worker=None)  # fmt: skip
    return out


class SerialEngine:
    """Runs in this process, one after the other."""

    workers = 1

    def run(self, configs: Iterable[RunConfig]) -> Iterator[dict[str, Any]]:
        for config in configs:
            yield run_one(config)

    def close(self) -> None:
        pass


# ----------------------------------------------------------------------------------- local processes


def _worker_main(conn: Connection) -> None:
    """A worker process: receive a config, send back its row, until told to stop (None)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver decides what Ctrl-C stops
    while True:
        try:
            config = conn.recv()
        except EOFError:  # the driver is gone
            return
        if config is None:
            return
        conn.send(run_one(config))


class _Worker:
    def __init__(self, ctx: Any) -> None:
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_main, args=(child,), daemon=True)
        self.process.start()
        child.close()
        self.config: RunConfig | None = None
        self.started = 0.0

    def submit(self, config: RunConfig) -> None:
        self.config, self.started = config, time.monotonic()
        self.conn.send(config)

    def stop(self, *, kill: bool = False) -> None:
        if not kill and self.process.is_alive():
            try:
                self.conn.send(None)
            except OSError:
                kill = True
            self.process.join(2.0)
        if self.process.is_alive():
            self.process.kill()
        self.process.join()
        self.conn.close()


#: modules the fork server imports once, so that each worker forked from it starts with them loaded
PRELOAD = ["planner.sweep.run", "planner.validation.tracking", "planner.io.waypoints", "robots"]


def _context() -> Any:
    """``forkserver`` where there is one (workers fork from a clean server that imported
    :data:`PRELOAD` once: a worker starts in milliseconds), else ``spawn``."""
    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    return ctx


class LocalEngine:
    """A pool of ``workers`` local processes (default: every core) fed one run at a time.

    Args:
        workers: processes (default ``os.cpu_count()``).
        kill_grace: a run still going ``kill_grace`` [s] (or 20 % of its limit, if more) after its time
            limit has its worker killed.
    """

    def __init__(self, workers: int | None = None, *, kill_grace: float = KILL_GRACE) -> None:
        if workers is None:
            workers = os.cpu_count() or 1
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InputError(f"workers must be a whole number >= 1, got {workers!r}", item="workers")
        self.workers = workers
        self.kill_grace = float(kill_grace)
        self._ctx = _context()
        self._pool: list[_Worker] = []

    def run(self, configs: Iterable[RunConfig]) -> Iterator[dict[str, Any]]:
        """Rows as runs finish; the workers stay up for the next call until :meth:`close`, unless the
        caller stops early (Ctrl-C, an error, a generator closed): then they are killed at once."""
        pending: collections.deque[RunConfig] = collections.deque()
        retried: set[str] = set()
        try:
            yield from self._loop(iter(configs), pending, retried)
        except BaseException:
            self.close(kill=True)
            raise

    def _next(self, source: Iterator[RunConfig], pending: collections.deque) -> RunConfig | None:
        if pending:
            return pending.popleft()
        return next(source, None)

    def _loop(self, source: Iterator[RunConfig], pending: collections.deque,
              retried: set[str]) -> Iterator[dict[str, Any]]:  # fmt: skip
        idle = [w for w in self._pool if w.config is None]  # workers left up by an earlier call
        exhausted = False
        while True:
            while not exhausted and (idle or len(self._pool) < self.workers):
                config = self._next(source, pending)
                if config is None:
                    exhausted = True
                    break
                worker = idle.pop() if idle else self._spawn()
                worker.submit(config)
            busy = [w for w in self._pool if w.config is not None]
            if not busy:
                return
            ready = wait([w.conn for w in busy] + [w.process.sentinel for w in busy], timeout=0.5)
            for worker in busy:
                row = self._collect(worker, ready, pending, retried)
                if row is not None:
                    yield row
                if worker in self._pool and worker.config is None:
                    idle.append(worker)
            exhausted = exhausted and not pending

    def _spawn(self) -> _Worker:
        worker = _Worker(self._ctx)
        self._pool.append(worker)
        return worker

    def _collect(self, worker: _Worker, ready: list, pending: collections.deque,
                 retried: set[str]) -> dict[str, Any] | None:  # fmt: skip
        config = worker.config
        if config is None:  # an idle worker: nothing to collect
            return None
        if worker.conn in ready:
            try:
                row = worker.conn.recv()
            except (EOFError, OSError):
                row = None
            if row is not None:
                worker.config = None
                return row
        elapsed = time.monotonic() - worker.started
        died = worker.process.sentinel in ready or not worker.process.is_alive()
        overrun = elapsed > config.time_limit + max(self.kill_grace, 0.2 * config.time_limit)
        if not (died or overrun):
            return None
        code = worker.process.exitcode
        self._pool.remove(worker)
        worker.stop(kill=True)
        if overrun and not died:
            return error_row(config, "RunTimeLimit", f"run exceeded its time limit of {config.time_limit:g} "
                             f"s (stopped after {elapsed:.3g} s, its worker killed)")  # fmt: skip
        if config.hash not in retried:
            retried.add(config.hash)
            pending.appendleft(config)
            return None
        return error_row(config, "WorkerLost", f"the worker process died twice running this run "
                         f"(exit code {code})")  # fmt: skip

    def close(self, *, kill: bool = False) -> None:
        for worker in self._pool:
            worker.stop(kill=kill or worker.config is not None)
        self._pool = []


# ------------------------------------------------------------------------------------------------ dask


class DaskEngine:
    """Runs on a ``dask.distributed`` cluster: a given ``client``, or one connected to ``scheduler``.

    Args:
        client: a ``dask.distributed.Client`` (left open), or None.
        scheduler: the scheduler's address (``tcp://HOST:PORT``) when no client is given.
        connect_timeout: how long to wait for the scheduler to answer [s].

    Raises:
        InputError: neither or both given, dask missing, or a scheduler that does not answer (named).
    """

    def __init__(self, client: Any = None, scheduler: str | None = None, *, chunk: int = DASK_CHUNK,
                 connect_timeout: float = 5.0) -> None:  # fmt: skip
        if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
            raise InputError(f"chunk must be a whole number >= 1 (runs per Dask task), got {chunk!r}",
                             item="chunk")  # fmt: skip
        self.chunk = chunk
        if (client is None) == (scheduler is None):
            raise InputError("the dask engine needs a client= or a scheduler address (tcp://HOST:PORT), "
                             "exactly one of them", item="scheduler")  # fmt: skip
        try:
            from dask import distributed
        except ImportError as exc:
            raise InputError(f"the dask engine needs dask[distributed] (pip install 'orientation-planner"
                             f"[dask]'): {exc}", item="engine") from None  # fmt: skip
        self._distributed = distributed
        self._own = client is None
        if client is None:
            try:
                client = distributed.Client(scheduler, timeout=connect_timeout, set_as_default=False)
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError(f"cannot reach the Dask scheduler at {scheduler}: no answer within "
                                 f"{connect_timeout:g} s ({type(exc).__name__}: {exc})",
                                 item="scheduler") from None  # fmt: skip
        self.client = client
        self.workers = max(1, sum(client.nthreads().values()))

    def run(self, configs: Iterable[RunConfig]) -> Iterator[dict[str, Any]]:
        """Rows as tasks finish: ``chunk`` runs per task, two tasks per worker thread in flight."""
        window = 2 * max(1, sum(self.client.nthreads().values()))
        chunks = _chunks(iter(configs), self.chunk)
        running: dict[Any, list[RunConfig]] = {}
        done = self._distributed.as_completed()
        try:
            for chunk in chunks:
                self._submit(chunk, running, done)
                if len(running) >= window:
                    break
            for future in done:
                yield from self._rows(future, running.pop(future))
                nxt = next(chunks, None)
                if nxt is not None:
                    self._submit(nxt, running, done)
        finally:
            for future in running:
                future.cancel()

    def _submit(self, chunk: list[RunConfig], running: dict, done: Any) -> None:
        key = f"run_many-{chunk[0].hash[:16]}-{chunk[0].index}-{len(chunk)}"
        future = self.client.submit(run_many, chunk, pure=False, key=key)
        running[future] = chunk
        done.add(future)

    def _rows(self, future: Any, chunk: list[RunConfig]) -> list[dict[str, Any]]:
        try:
            rows = future.result()
        except (Exception, asyncio.CancelledError) as exc:  # KilledWorker, a cancelled task: its rows say so
            rows = [error_row(config, type(exc).__name__, str(exc) or repr(exc)) for config in chunk]
        future.release()
        return rows

    def close(self) -> None:
        if self._own:
            self.client.close()


def run_many(configs: list[RunConfig]) -> list[dict[str, Any]]:
    """:func:`run_one` over a few configs (one Dask task, to spread the per-task cost)."""
    return [run_one(config) for config in configs]


def _chunks(source: Iterator[RunConfig], size: int) -> Iterator[list[RunConfig]]:
    while chunk := list(itertools.islice(source, size)):
        yield chunk


def make_engine(engine: str | None = None, *, workers: int | None = None, client: Any = None,
                scheduler: str | None = None, chunk: int | None = None) -> Any:  # fmt: skip
    """The engine for the given options (``client``/``scheduler`` imply ``"dask"``)."""
    if engine is None:
        engine = "dask" if client is not None or scheduler is not None else "local"
    if engine not in ENGINES:
        raise InputError(f"unknown engine {engine!r}; known: {', '.join(ENGINES)}", item="engine")
    if engine == "dask":
        if workers is not None:
            raise InputError("workers= is for the local engine; a Dask cluster has its own workers",
                             item="workers")  # fmt: skip
        return DaskEngine(client=client, scheduler=scheduler, chunk=DASK_CHUNK if chunk is None else chunk)
    if client is not None or scheduler is not None or chunk is not None:
        raise InputError(f"client=, scheduler= and chunk= are for the dask engine, not {engine!r}",
                         item="engine")  # fmt: skip
    return SerialEngine() if engine == "serial" else LocalEngine(workers)
