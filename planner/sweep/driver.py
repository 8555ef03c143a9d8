"""The driver of a sweep: :func:`run_sweep` (``planner.sweep(spec, ...)``).

It validates everything before the first run (the spec, the engine and its scheduler, the options the
library must have), skips the runs already in the table (same hash), feeds the others to the engine,
streams the rows to the table, shows a progress bar (runs, pass rate so far, expected remaining time;
tqdm on stderr), and at the end writes the summary page and, with ``keep``, the full reports of the
worst runs (re-run on the driver: a run is deterministic given its inputs).
"""

from __future__ import annotations

import os
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from planner.errors import InputError, PlannerError
from planner.sweep.grid import RunConfig, expand
from planner.sweep.spec import SweepSpec, load_sweep_spec

__all__ = ["SweepResult", "parse_keep", "run_sweep"]


@dataclass(frozen=True)
class SweepResult:
    """What a sweep did and where it wrote it.

    Attributes:
        out: the output folder; table: ``results.parquet``; summary: ``summary.html``.
        runs: runs in the grid; skipped: already in the table; ran: run now.
        rows, passed, errors: over the whole table (earlier sweeps included).
        elapsed: wall time of this call [s].
        kept: the folders of the worst runs' full reports, worst first.
    """

    out: Path
    table: Path
    summary: Path
    runs: int
    skipped: int
    ran: int
    rows: int
    passed: int
    errors: int
    elapsed: float
    kept: tuple[Path, ...] = ()

    @property
    def pass_rate(self) -> float:
        """Passed rows / rows of the table."""
        return self.passed / self.rows if self.rows else 0.0


def parse_keep(keep: Any) -> int:
    """``None`` -> 0, ``N`` or ``"worst:N"`` -> N (full reports for the N worst runs)."""
    if keep is None:
        return 0
    if isinstance(keep, str):
        m = re.fullmatch(r"worst:(\d+)", keep.strip())
        if not m:
            raise InputError(f"keep must be 'worst:N' (N a whole number), got {keep!r}", item="keep")
        return int(m.group(1))
    if isinstance(keep, bool) or not isinstance(keep, int) or keep < 0:
        raise InputError(f"keep must be a whole number >= 0 or 'worst:N', got {keep!r}", item="keep")
    return keep


def _as_spec(spec: Any) -> SweepSpec:
    if isinstance(spec, SweepSpec):
        return spec
    if isinstance(spec, (str, os.PathLike)):
        return load_sweep_spec(Path(spec))
    if isinstance(spec, dict):
        return SweepSpec.from_dict(spec, base_dir=Path.cwd())
    raise InputError(f"spec must be a SweepSpec, a spec file or a dict, got {type(spec).__name__}",
                     item="spec")


class _Progress:
    """tqdm bar on stderr: runs done, pass rate so far, ETA (tqdm's own)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.bar = None
        self.done = self.passed = 0
        if enabled and total:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="run", file=sys.stderr, desc="sweep", smoothing=0.1)

    def update(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.passed += bool(row["passed"])
        if self.bar is not None:
            self.bar.set_postfix_str(f"pass {100 * self.passed / self.done:.1f} %", refresh=False)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _refuse_in_worker_bootstrap() -> None:
    """Local workers start by ``forkserver``/``spawn``, which re-import the caller's main script: a
    script calling :func:`run_sweep` at top level would call it again in every worker, which then died
    with multiprocessing's generic bootstrapping error and every row read ``WorkerLost``."""
    import multiprocessing as mp

    if getattr(mp.current_process(), "_inheriting", False):  # multiprocessing's own test, spawn.py
        raise PlannerError("planner.sweep was called while a sweep worker imported the main script: call "
                           "it under `if __name__ == \"__main__\":` (local workers re-import the script)")


def run_sweep(
    spec: Any,
    out: str | os.PathLike[str] = "sweep-out",
    *,
    engine: str | None = None,
    workers: int | None = None,
    client: Any = None,
    scheduler: str | None = None,
    chunk: int | None = None,
    keep: Any = None,
    progress: bool = True,
    batch_size: int = 64,
) -> SweepResult:
    """Run every point of a sweep spec and write ``out/results.parquet`` and ``out/summary.html``.

    Args:
        spec: a :class:`~planner.sweep.spec.SweepSpec`, a spec file (YAML/JSON), or a dict (paths
            relative to the current folder).
        out: the output folder; a table already there is resumed (runs with the same hash skipped).
        engine: ``"local"`` (default; a process pool), ``"dask"`` (implied by ``client``/``scheduler``)
            or ``"serial"`` (this process).
        workers: local processes (default: every core).
        client: a ``dask.distributed.Client``; scheduler: or its address ``tcp://HOST:PORT``.
        chunk: runs per Dask task (default 4).
        keep: ``"worst:N"`` or N: full reports (plots, time series, scene) for the N worst runs in
            ``out/worst/``.
        progress: show the progress bar on stderr.
        batch_size: rows per batch written to the table.

    Raises:
        InputError: a bad spec (:class:`~planner.sweep.spec.SweepSpecError`), engine, scheduler, keep
            or out folder, or an option this version of the library lacks (retime, obstacles).
        PlannerError: called while a local worker re-imports the caller's main script (the call is
            not under ``if __name__ == "__main__":``).
    """
    _refuse_in_worker_bootstrap()
    try:
        from planner.sweep.summary import summarize, write_summary
        from planner.sweep.table import ResultTable
    except ImportError as exc:
        raise InputError(f"sweeps write a Parquet table and need pyarrow (pip install "
                         f"'orientation-planner[sweep]'): {exc}", item="pyarrow") from None  # fmt: skip
    from planner.sweep.engines import make_engine

    tic = time.perf_counter()
    spec = _as_spec(spec)
    n_keep = parse_keep(keep)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"out {out} exists and is not a folder", item="out")
    runner = make_engine(engine, workers=workers, client=client, scheduler=scheduler, chunk=chunk)
    try:
        table = ResultTable(out, batch_size=batch_size)
        done = table.done_hashes()
        todo = sum(1 for c in expand(spec) if c.hash not in done)
        bar = _Progress(todo, progress)
        ran = 0
        try:
            for row in runner.run(c for c in expand(spec) if c.hash not in done):
                table.append(row)
                bar.update(row)
                ran += 1
        finally:
            bar.close()
            table.close()
    finally:
        runner.close()
    stats = summarize(table.path, worst=max(n_keep, 20))
    reports = _keep_worst(spec, stats.worst, n_keep, out)
    summary = write_summary(stats, out, reports, title=spec.description or f"sweep {spec.source}")
    return SweepResult(out=out, table=table.path, summary=summary, runs=spec.run_count,
                       skipped=spec.run_count - todo, ran=ran, rows=stats.runs, passed=stats.passed,
                       errors=stats.errors, elapsed=time.perf_counter() - tic,
                       kept=tuple(reports.values()))  # fmt: skip


def _keep_worst(spec: SweepSpec, worst: list[dict[str, Any]], n: int, out: Path) -> dict[str, Path]:
    """Re-run the ``n`` worst runs that ran (no error) with their full report in ``out/worst/``."""
    from planner.sweep.run import run_one

    wanted = [row["hash"] for row in worst if row["error"] is None][:n]
    if not wanted:
        return {}
    configs: dict[str, RunConfig] = {c.hash: c for c in expand(spec) if c.hash in set(wanted)}
    reports: dict[str, Path] = {}
    for rank, h in enumerate(wanted, start=1):
        if h not in configs:  # a row of an earlier spec, no longer in this grid
            continue
        folder = out / "worst" / f"{rank:03d}-{h[:12]}"
        row = run_one(configs[h], report_dir=folder)
        if row["error"] is None:
            reports[h] = folder
    return reports
