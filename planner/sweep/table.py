"""The results table of a sweep: ``DIR/results.parquet``, one row per run, streamed in batches.

Rows reach the disk in batches (every ``batch_size`` rows or ``flush_seconds``, whichever comes
first): each batch is written atomically as a small Parquet part in ``DIR/.parts/``, so the driver holds
at most one batch and a crash of the driver loses at most the rows of one unflushed batch (never a
half-written file). :meth:`ResultTable.close` (also on Ctrl-C) merges the parts into
``results.parquet`` by streaming record batches (memory bounded by one row group), atomically.

Resume: :meth:`ResultTable.done_hashes` reads the ``hash`` column of the table and of any parts left by
an interrupted sweep; the sweep skips those runs and appends the others. Pyarrow is the ``[sweep]``
extra, imported only here.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from planner.errors import InputError

__all__ = ["SCHEMA", "TABLE_NAME", "ResultTable", "iter_rows"]

TABLE_NAME = "results.parquet"
ROW_GROUP = 4096  # rows per row group of the merged table (the most the merge holds at once)
_PARTS = ".parts"

_f64, _i64, _str, _bool = pa.float64(), pa.int64(), pa.string(), pa.bool_()
#: the row schema: the inputs, the verdict, the summary fields, the timings
SCHEMA = pa.schema([
    ("hash", _str), ("index", _i64), ("trajectory", _str), ("trajectory_hash", _str), ("robot", _str),
    ("dt", _f64), ("solver", _str), ("latency", _i64), ("noise", _f64), ("seed", _i64),
    ("position", _str), ("retime", _bool), ("obstacles", _str), ("tolerances", _str), ("time_limit", _f64),
    ("passed", _bool), ("reasons", pa.list_(_str)), ("error", _str), ("error_type", _str),
    ("ticks", _i64), ("duration", _f64), ("orientation_error_rms", _f64), ("orientation_error_max", _f64),
    ("position_error_max", _f64), ("angular_velocity_error_max", _f64),
    ("initial_orientation_error", _f64), ("initial_position_error", _f64),
    ("joint_position_limits_ok", _bool), ("joint_velocity_limits_ok", _bool),
    ("joint_acceleration_limits_ok", _bool), ("velocity_limit_usage", _f64),
    ("acceleration_limit_usage", _f64), ("position_limit_margin_min", _f64), ("min_manipulability", _f64),
    ("solve_time_median", _f64), ("solve_time_p99", _f64), ("fallbacks", _i64), ("position_mode", _str),
    ("tool_frame", _str), ("final_joint_speed_max", _f64), ("stops_within_position_limits", _bool),
    ("min_clearance", _f64), ("collision_free", _bool), ("summary_extra", _str), ("wall_time", _f64),
    ("cpu_time", _f64),
    ("worker", _str),
])  # fmt: skip


class ResultTable:
    """Append rows to ``out_dir/results.parquet`` in batches; resume by hash (see the module docstring).

    Args:
        out_dir: the sweep's output folder (created).
        batch_size: rows per part file.
        flush_seconds: longest time [s] a finished row waits in memory.
    """

    def __init__(self, out_dir: str | os.PathLike[str], *, batch_size: int = 64,
                 flush_seconds: float = 2.0) -> None:  # fmt: skip
        self.out = Path(out_dir)
        try:
            (self.out / _PARTS).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create the sweep folder {self.out}: {exc.strerror}",
                             item="out") from None
        self.path = self.out / TABLE_NAME
        self.batch_size, self.flush_seconds = int(batch_size), float(flush_seconds)
        self._rows: list[dict[str, Any]] = []
        self._last_flush = time.monotonic()
        self._tag = f"{time.time_ns()}-{os.getpid()}"
        self._count = itertools.count()
        self.written = 0

    def _parts(self) -> list[Path]:
        return sorted((self.out / _PARTS).glob("part-*.parquet"))

    def done_hashes(self) -> set[str]:
        """Hashes of the rows already on disk (the table and leftover parts)."""
        done: set[str] = set()
        for path in [self.path, *self._parts()] if self.path.exists() else self._parts():
            done.update(pq.read_table(path, columns=["hash"]).column("hash").to_pylist())
        return done

    def append(self, row: dict[str, Any]) -> None:
        """Buffer one row; writes a part when the batch is full or old enough."""
        self._rows.append(row)
        if len(self._rows) >= self.batch_size or time.monotonic() - self._last_flush > self.flush_seconds:
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows as one part file (atomically)."""
        self._last_flush = time.monotonic()
        if not self._rows:
            return
        table = pa.Table.from_pylist(self._rows, schema=SCHEMA)
        final = self.out / _PARTS / f"part-{self._tag}-{next(self._count):06d}.parquet"
        tmp = final.with_name("." + final.name + ".tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, final)
        self.written += len(self._rows)
        self._rows = []

    def close(self) -> Path:
        """Flush, then merge the parts into ``results.parquet`` (streamed, atomic); returns its path."""
        self.flush()
        parts = self._parts()
        if not parts and self.path.exists():
            return self.path
        sources = ([self.path] if self.path.exists() else []) + parts
        tmp = self.out / f".{TABLE_NAME}.tmp"
        with pq.ParquetWriter(tmp, SCHEMA) as writer:
            group: list[pa.RecordBatch] = []  # parts are small: gather them into row groups of ROW_GROUP
            for source in sources:
                for batch in pq.ParquetFile(source).iter_batches(batch_size=ROW_GROUP):
                    group.append(_conform(batch))
                    if sum(b.num_rows for b in group) >= ROW_GROUP:
                        writer.write_table(pa.Table.from_batches(group))
                        group = []
            if group:
                writer.write_table(pa.Table.from_batches(group))
        os.replace(tmp, self.path)
        for part in parts:
            with contextlib.suppress(FileNotFoundError):
                part.unlink()
        return self.path


def _conform(batch: pa.RecordBatch) -> pa.RecordBatch:
    """A batch in :data:`SCHEMA` (columns a table of an older schema lacks become nulls)."""
    if batch.schema.equals(SCHEMA):
        return batch
    cols = [batch.column(f.name).cast(f.type) if f.name in batch.schema.names
            else pa.nulls(batch.num_rows, f.type) for f in SCHEMA]  # fmt: skip
    return pa.RecordBatch.from_arrays(cols, schema=SCHEMA)


def iter_rows(path: str | os.PathLike[str], columns: list[str] | None = None,
              batch_size: int = 1024) -> Iterator[dict[str, Any]]:  # fmt: skip
    """The rows of a table as dicts, streamed ``batch_size`` at a time."""
    for batch in pq.ParquetFile(path).iter_batches(batch_size=batch_size, columns=columns):
        yield from batch.to_pylist()
