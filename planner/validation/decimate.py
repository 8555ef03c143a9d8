"""Decimation of long time series for display (PNG plots and the report page), peaks kept.

A curve of ``N`` samples is cut into ``max_points // 2`` buckets of consecutive samples; each bucket is
drawn by its minimum and its maximum, in time order (the "min-max" decimation of plotting tools), plus
the first and last samples. A spike of one tick survives, the envelope is exact at bucket
resolution, and a run of 6,001 ticks becomes at most about 2,000 points per curve. Runs of
``max_points`` samples or fewer are returned whole. Display only: the files keep every tick.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MAX_POINTS", "decimate", "intervals"]

#: default number of displayed points per curve
MAX_POINTS = 2000


def decimate(y: np.ndarray, max_points: int | None = MAX_POINTS) -> np.ndarray:
    """Indices (sorted, unique) of the samples of ``y`` ``(N,)`` to draw; all when ``N <= max_points``.

    ``max_points=None`` keeps every sample.
    """
    y = np.asarray(y, dtype=float)
    n = len(y)
    if max_points is None or n <= max_points:
        return np.arange(n)
    buckets = max(1, max_points // 2)
    size = -(-n // buckets)  # ceil
    pad = buckets * size - n
    yy = np.concatenate([y, np.full(pad, np.nan)]).reshape(buckets, size)
    finite = np.isfinite(yy)
    lo = np.argmin(np.where(finite, yy, np.inf), axis=1)
    hi = np.argmax(np.where(finite, yy, -np.inf), axis=1)
    base = np.arange(buckets) * size
    idx = np.concatenate([base + lo, base + hi, [0, n - 1]])
    return np.unique(idx[idx < n])


def intervals(t: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """Time intervals ``[(t_start, t_end), ...]`` [s] over which ``mask`` ``(N,)`` holds (for shading)."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return []
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True)]
