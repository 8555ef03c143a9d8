"""``python -m planner sweep SPEC.yaml --out DIR``: a validation sweep over a grid of options.

Runs every trajectory of the spec with every combination of its grid (robots, control periods,
solvers, latencies, noise, seeds, ...), on a local process pool (default, ``--workers N``) or a Dask
cluster (``--engine dask --scheduler tcp://HOST:PORT``), and writes ``results.parquet`` (one row per
run) and ``summary.html`` to ``--out``. A folder that already holds a table is resumed: runs already in
it are skipped. ``--keep worst:N`` also writes full reports (plots, scene) for the N worst runs.
Ctrl-C (or SIGTERM) stops it keeping every finished run. Exit code 0 when every run passed, 1 when
some did not, 2 for bad input, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path
from typing import Any

DEFAULT_OUT = "sweep-out"


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="track many trajectories over a grid of options; results table and summary",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("spec", type=Path, help="sweep spec file (YAML or JSON)")
    p.add_argument("--out", type=Path, default=Path(DEFAULT_OUT), help="output folder (resumed if present)")
    p.add_argument("--engine", choices=("local", "dask", "serial"), default=None,
                   help="where runs execute (default local; dask with --scheduler)")  # fmt: skip
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address, tcp://HOST:PORT")
    p.add_argument("--chunk", type=int, default=None, help="runs per Dask task (default 4)")
    p.add_argument("--keep", default=None, help="worst:N writes full reports for the N worst runs")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


_FLAGS = ("out", "workers", "keep", "chunk")


def _terminate(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    from planner.errors import InputError
    from planner.sweep import run_sweep

    if args.engine == "dask" and args.scheduler is None:
        raise InputError("--engine dask needs --scheduler tcp://HOST:PORT", item="--scheduler")
    if args.chunk is not None and args.engine != "dask":
        raise InputError(f"--chunk is for --engine dask, not {args.engine or 'local'!r}", item="--chunk")
    previous = signal.signal(signal.SIGTERM, _terminate)  # a batch system's stop keeps the rows, as Ctrl-C
    try:
        result = run_sweep(args.spec, args.out, engine=args.engine, workers=args.workers,
                           scheduler=args.scheduler, chunk=args.chunk, keep=args.keep,
                           progress=not args.quiet)  # fmt: skip
    except InputError as exc:  # name the flag, not the keyword of planner.sweep ("out ..." -> "--out ...")
        if exc.item in _FLAGS and str(exc).startswith(f"{exc.item} "):
            raise InputError(f"--{exc}", item=f"--{exc.item}") from None
        raise
    except KeyboardInterrupt:
        print(f"interrupted: the finished runs are in {args.out}; run the same command to resume",
              file=sys.stderr)  # fmt: skip
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(f"{result.runs} runs ({result.skipped} already in the table, {result.ran} run now): "
          f"{result.passed} of {result.rows} passed ({100 * result.pass_rate:.1f} %), "
          f"{result.errors} with an error, {result.elapsed:.3g} s")  # fmt: skip
    print(f"wrote:\n  {result.table}\n  {result.summary}")
    for folder in result.kept:
        print(f"  {folder}")
    return 0 if result.passed == result.rows else 1
