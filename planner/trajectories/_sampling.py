"""Threads and buffers shared by the compiled splines: caller-owned ``out=`` buffers, the split of a
large batch over threads, and the two halves of a long spline's build (:func:`build_in_halves`,
:func:`run_both`).

The evaluation kernels (:func:`planner._kernels.eval_spline`, :func:`~planner._kernels.eval_position`)
release the GIL and write rows ``lo .. lo + m - 1`` of full-size outputs, so a batch is cut into
contiguous chunks of times, each evaluated by one thread into the same output arrays (no copies, no
second compiled signature). Every array reaching a kernel is C-contiguous float64: the one signature
each kernel is compiled for.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from planner.errors import InputError

__all__ = [
    "CHUNKS_PER_WORKER", "MIN_CHUNK", "PARALLEL_BUILD_MIN", "build_in_halves", "check_out", "default_workers",
    "run_both", "run_chunked",
]  # fmt: skip

MIN_CHUNK = 50_000
#: a batch on several threads is cut into up to this many chunks per thread (see run_chunked)
CHUNKS_PER_WORKER = 4
"""Fewest samples per thread: below it a thread's start-up (~0.1 ms) outweighs the work it saves."""


def available_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - platforms without affinity masks
        return os.cpu_count() or 1


def default_workers(m: int) -> int:
    """Threads for ``m`` samples: one per available CPU, at least :data:`MIN_CHUNK` samples each."""
    return max(1, min(available_cpus(), m // MIN_CHUNK))


def check_workers(workers: Any, m: int) -> int:
    """``workers`` (None: :func:`default_workers`; else an int >= 1) as a thread count for ``m`` samples."""
    if workers is None:
        return default_workers(m)
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise InputError(f"workers must be None or an int >= 1, got {workers!r}", item="workers")
    return int(max(1, min(int(workers), m)))


def check_out(out: Any, m: int, names: Sequence[str], shapes: Sequence[tuple[int, ...]]) -> list[np.ndarray]:
    """Validate caller-owned output buffers: a tuple of writable, C-contiguous float64 arrays of the
    given shapes (``m`` samples). Returns them as a list; raises InputError naming the bad one."""
    if not isinstance(out, (tuple, list)) or len(out) != len(names):
        raise InputError(
            f"out must be a tuple of {len(names)} arrays ({', '.join(names)}), got {type(out).__name__}"
            + (f" of length {len(out)}" if isinstance(out, (tuple, list)) else ""),
            item="out",
        )
    arrays = []
    for name, shape, a in zip(names, shapes, out, strict=True):
        item = f"out {name}"
        if not isinstance(a, np.ndarray):
            raise InputError(f"{item}: expected a numpy array, got {type(a).__name__}", item=item)
        if a.shape != shape:
            raise InputError(f"{item}: expected shape {shape} for {m} times, got {a.shape}", item=item)
        if a.dtype != np.float64:
            raise InputError(f"{item}: expected dtype float64, got {a.dtype}", item=item)
        if not a.flags.c_contiguous:
            raise InputError(f"{item}: expected a C-contiguous array (np.empty{shape})", item=item)
        if not a.flags.writeable:
            raise InputError(f"{item}: the array is read-only", item=item)
        arrays.append(a)
    for i in range(len(arrays)):
        for k in range(i):
            if np.shares_memory(arrays[i], arrays[k]):
                raise InputError(f"out {names[i]} overlaps out {names[k]}", item=f"out {names[i]}")
    return arrays


PARALLEL_BUILD_MIN = 20_000
"""Fewest waypoints for which a spline build runs the two halves of its passes on two threads (by
default, where two CPUs are available): below it, starting a thread costs more than the half pass it
takes over."""


def build_in_halves(n: int, workers: Any = None) -> bool:
    """Whether a build through ``n`` waypoints runs its passes' two halves on two threads: ``workers``
    None: where ``n >= PARALLEL_BUILD_MIN`` and two CPUs are available; an int: where it is at least 2
    (any ``n`` from 4; more than two threads are never used). The halves are the same operations either
    way, so the result is the same bits."""
    if workers is None:
        return n >= PARALLEL_BUILD_MIN and available_cpus() >= 2
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise InputError(f"workers must be None or an int >= 1, got {workers!r}", item="workers")
    return int(workers) >= 2 and n >= 4


def run_both(first: Callable[[], Any], second: Callable[[], Any]) -> tuple[Any, Any]:
    """``(first(), second())``, ``first`` on a new thread while the calling thread runs ``second`` (both
    must release the GIL to overlap: compiled ``nogil`` kernels); an exception of either is raised
    here, after both ended."""
    out: list[Any] = [None]
    errors: list[BaseException] = []

    def run() -> None:
        try:
            out[0] = first()
        except BaseException as e:  # re-raised in the caller below
            errors.append(e)

    th = threading.Thread(target=run, daemon=True)
    th.start()
    try:
        other = second()
    finally:
        th.join()
    if errors:
        raise errors[0]
    return out[0], other


def run_chunked(
    kernel: Callable[..., None], tq: np.ndarray, head: tuple, outs: Sequence[Any], workers: int
) -> None:
    """``kernel(tq[lo:hi], *head, lo, *outs)`` over contiguous chunks on ``workers`` threads (the
    calling thread is one of them; ``outs``: the output arrays and any trailing arguments). The kernel
    must release the GIL (``nogil=True``).

    The batch is cut into up to :data:`CHUNKS_PER_WORKER` chunks per thread (each at least
    :data:`MIN_CHUNK` / 2 samples), which the threads take in turn as they finish: where another
    process holds one core for a while, the thread on the free core takes more of the batch, instead of
    the slower one setting the wall time of an even split. Each sample is computed alone, so the
    result is the same bits however the chunks fall."""
    m = tq.shape[0]
    if workers <= 1 or m < 2:
        kernel(tq, *head, 0, *outs)
        return
    chunks = max(workers, min(CHUNKS_PER_WORKER * workers, m // (MIN_CHUNK // 2)))
    bounds = [m * k // chunks for k in range(chunks + 1)]
    order = iter(range(chunks))  # next() on it is atomic under the GIL: each chunk goes to one thread
    errors: list[BaseException] = []

    def part() -> None:
        try:
            for k in order:
                lo, hi = bounds[k], bounds[k + 1]
                kernel(tq[lo:hi], *head, lo, *outs)
        except BaseException as e:  # re-raised in the caller below
            errors.append(e)

    threads = [threading.Thread(target=part, daemon=True) for _ in range(1, workers)]
    for th in threads:
        th.start()
    part()
    for th in threads:
        th.join()
    if errors:
        raise errors[0]
