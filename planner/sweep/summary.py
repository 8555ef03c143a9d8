"""The summary page of a sweep: ``DIR/summary.html``, from the table, streamed.

:func:`summarize` reads the table one record batch at a time and keeps only counts, fixed-bin
histograms and the ``worst`` rows (a heap), so its memory does not grow with the number of runs.
:func:`write_summary` writes one self-contained HTML page: the pass rate by robot and control rate,
the distributions of the attitude error and of the joint limit usage (inline SVG bars, no plotting
library), the errors by type, and the worst runs with a link to their full report when one was kept.

A run's badness (:func:`badness`) ranks the worst: runs with an error first, then failed runs, then by
the largest of ``orientation_error_max / tolerance``, ``orientation_error_rms / tolerance``,
``position_error_max / tolerance`` (unless the position is free) and the joint velocity and
acceleration limit usage.
"""

from __future__ import annotations

import heapq
import html
import json
import math
import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner.io.files import atomic_write
from planner.sweep.table import iter_rows

__all__ = ["SweepStats", "badness", "summarize", "write_summary"]

_COLUMNS = ["hash", "trajectory", "robot", "dt", "solver", "latency", "noise", "seed", "position",
            "passed", "error", "error_type", "reasons", "orientation_error_max", "orientation_error_rms",
            "position_error_max", "velocity_limit_usage", "acceleration_limit_usage",
            "tolerances"]  # fmt: skip
ERROR_BINS = np.arange(-10.0, 1.01, 0.5)  # log10 of the attitude error max [rad]
USAGE_BINS = np.linspace(0.0, 1.2, 13)  # limit usage (1.0: at the limit)


def badness(row: dict[str, Any]) -> tuple[int, int, float]:
    """Sort key of a row, larger is worse: (has an error, failed, worst error/usage ratio)."""
    from planner.validation.result import Tolerances

    if row.get("error") is not None:
        return (1, 1, math.inf)
    tol = Tolerances(**json.loads(row.get("tolerances") or "{}"))
    ratios = [
        (row.get("orientation_error_max") or 0.0) / max(tol.orientation_error_max, 1e-300),
        (row.get("orientation_error_rms") or 0.0) / max(tol.orientation_error_rms, 1e-300),
        row.get("velocity_limit_usage") or 0.0,
        row.get("acceleration_limit_usage") or 0.0,
    ]
    if row.get("position") != "free":
        ratios.append((row.get("position_error_max") or 0.0) / max(tol.position_error_max, 1e-300))
    return (0, int(not row.get("passed")), float(max(ratios)))


@dataclass
class SweepStats:
    """Counts of a table: ``runs``, ``passed``, ``errors``; pass counts by (robot, dt); histograms."""

    runs: int = 0
    passed: int = 0
    errors: int = 0
    by_rate: dict[tuple[str, float], list[int]] = field(default_factory=dict)
    error_types: Counter = field(default_factory=Counter)
    error_hist: np.ndarray = field(default_factory=lambda: np.zeros(len(ERROR_BINS) - 1, int))
    velocity_hist: np.ndarray = field(default_factory=lambda: np.zeros(len(USAGE_BINS) - 1, int))
    acceleration_hist: np.ndarray = field(default_factory=lambda: np.zeros(len(USAGE_BINS) - 1, int))
    worst: list[dict[str, Any]] = field(default_factory=list)

    @property
    def pass_rate(self) -> float:
        return self.passed / self.runs if self.runs else 0.0


def _bin(hist: np.ndarray, bins: np.ndarray, x: float | None) -> None:
    if x is not None and math.isfinite(x):
        hist[int(np.clip(np.searchsorted(bins, x, side="right") - 1, 0, len(hist) - 1))] += 1


def summarize(table: str | os.PathLike[str], worst: int = 20) -> SweepStats:
    """Stream the table into a :class:`SweepStats` with its ``worst`` rows, worst first."""
    stats = SweepStats()
    heap: list[tuple[tuple, int, dict]] = []
    for i, row in enumerate(iter_rows(table, columns=_COLUMNS)):
        stats.runs += 1
        stats.passed += bool(row["passed"])
        counts = stats.by_rate.setdefault((row["robot"], row["dt"]), [0, 0])
        counts[0] += 1
        counts[1] += bool(row["passed"])
        if row["error"] is not None:
            stats.errors += 1
            stats.error_types[row["error_type"]] += 1
        else:
            err = row["orientation_error_max"]
            _bin(stats.error_hist, ERROR_BINS, math.log10(err) if err and err > 0 else -10.0)
            _bin(stats.velocity_hist, USAGE_BINS, row["velocity_limit_usage"])
            _bin(stats.acceleration_hist, USAGE_BINS, row["acceleration_limit_usage"])
        item = (badness(row), -i, row)
        if len(heap) < worst:
            heapq.heappush(heap, item)
        elif worst:
            heapq.heappushpop(heap, item)
    stats.worst = [r for _, _, r in sorted(heap, key=lambda x: (x[0], x[1]), reverse=True)]
    return stats


def _svg_bars(hist: np.ndarray, labels: list[str], title: str) -> str:
    w, h, pad = 560, 160, 28
    peak = max(int(hist.max()), 1)
    bw = (w - 2 * pad) / len(hist)
    bars = []
    for k, count in enumerate(hist):
        bh = (h - 2 * pad) * count / peak
        x, y = pad + k * bw, h - pad - bh
        bars.append(f'<rect x="{x:.1f}" y="{y:.1f}" width="{bw - 2:.1f}" height="{bh:.1f}" fill="#4878a8">'
                    f"<title>{html.escape(labels[k])}: {count}</title></rect>")  # fmt: skip
    ticks = [f'<text x="{pad + k * bw:.1f}" y="{h - 8}" font-size="9">{html.escape(labels[k])}</text>'
             for k in range(0, len(hist), max(1, len(hist) // 6))]  # fmt: skip
    return (f'<figure><figcaption>{html.escape(title)} (peak {peak} runs)</figcaption>'
            f'<svg width="{w}" height="{h}" xmlns="http://www.w3.org/2000/svg">{"".join(bars)}'
            f'{"".join(ticks)}</svg></figure>')  # fmt: skip


def _fmt(x: Any) -> str:
    return f"{x:.3g}" if isinstance(x, float) else html.escape(str(x))


def write_summary(stats: SweepStats, out_dir: str | os.PathLike[str],
                  reports: dict[str, Path] | None = None, *, title: str = "sweep") -> Path:  # fmt: skip
    """Write ``out_dir/summary.html``; ``reports`` maps a run's hash to its kept report folder."""
    out = Path(out_dir)
    reports = reports or {}
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
             "<style>body{font-family:sans-serif;margin:2em}td,th{padding:2px 8px;border-bottom:1px solid "
             "#ddd;font-size:13px}.fail{color:#b00}</style></head><body>",
             f"<h1>{html.escape(title)}</h1><p>{stats.runs} runs, {stats.passed} passed "
             f"({100 * stats.pass_rate:.1f} %), {stats.errors} with an error.</p>",
             "<h2>Pass rate by robot and control rate</h2><table><tr><th>robot</th><th>dt [s]</th>"
             "<th>rate [Hz]</th><th>runs</th><th>passed</th><th>pass rate</th></tr>"]  # fmt: skip
    for (robot, dt), (n, ok) in sorted(stats.by_rate.items()):
        parts.append(f"<tr><td>{html.escape(robot)}</td><td>{dt:g}</td><td>{1 / dt:g}</td><td>{n}</td>"
                     f"<td>{ok}</td><td>{100 * ok / n:.1f} %</td></tr>")  # fmt: skip
    parts.append("</table><h2>Distributions</h2>")
    parts.append(_svg_bars(stats.error_hist, [f"1e{b:g}" for b in ERROR_BINS[:-1]],
                           "attitude error max [rad], log bins"))  # fmt: skip
    usage = [f"{b:.1f}" for b in USAGE_BINS[:-1]]
    parts.append(_svg_bars(stats.velocity_hist, usage, "peak joint velocity / limit"))
    parts.append(_svg_bars(stats.acceleration_hist, usage, "peak joint acceleration / limit"))
    if stats.error_types:
        parts.append("<h2>Errors</h2><ul>" + "".join(
            f"<li>{html.escape(str(k))}: {v}</li>" for k, v in stats.error_types.most_common()) + "</ul>")
    parts.append("<h2>Worst runs</h2><table><tr><th>#</th><th>trajectory</th><th>robot</th><th>dt</th>"
                 "<th>solver</th><th>latency</th><th>noise</th><th>seed</th><th>passed</th>"
                 "<th>attitude error max [rad]</th><th>reasons</th><th>report</th></tr>")  # fmt: skip
    for k, row in enumerate(stats.worst):
        link = ""
        if row["hash"] in reports:
            rel = os.path.relpath(reports[row["hash"]], out)
            rel = html.escape(rel)
            link = f"<a href='{rel}/report.json'>report</a> <a href='{rel}/scene.html'>scene</a>"
        cells = [k + 1, row["trajectory"], row["robot"], row["dt"], row["solver"], row["latency"],
                 row["noise"], row["seed"], row["passed"], row["orientation_error_max"]]  # fmt: skip
        reasons = "; ".join(row["reasons"] or [])
        cls = "" if row["passed"] else " class='fail'"
        parts.append(f"<tr{cls}>" + "".join(f"<td>{_fmt(c)}</td>" for c in cells)
                     + f"<td>{html.escape(reasons)}</td><td>{link}</td></tr>")  # fmt: skip
    parts.append("</table></body></html>\n")
    return atomic_write(out / "summary.html", "".join(parts))
