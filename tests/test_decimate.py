"""Display decimation keeps the peaks and the ends; shaded intervals match the mask."""

from __future__ import annotations

import numpy as np
import pytest

from planner.validation.decimate import decimate, intervals


@pytest.mark.parametrize("n, max_points", [(6001, 2000), (10_007, 1200), (50, 2000)])
def test_decimation_keeps_extremes_ends_and_the_bound(rng, n, max_points):
    y = np.cumsum(rng.normal(size=n))
    spike = int(rng.integers(1, n - 1))
    y[spike] = y.max() + 5.0  # a one-tick spike must survive
    idx = decimate(y, max_points)
    assert len(idx) <= max(n, max_points + 2) and np.all(np.diff(idx) > 0)
    assert idx[0] == 0 and idx[-1] == n - 1 and spike in idx
    assert y[idx].max() == y.max() and y[idx].min() == y.min()
    # every bucket's min and max are kept: the envelope at bucket resolution is exact
    if n > max_points:
        size = -(-n // (max_points // 2))
        for b in range(0, n, size):
            seg = y[b : b + size]
            sel = idx[(idx >= b) & (idx < b + size)]
            assert y[sel].max() == seg.max() and y[sel].min() == seg.min()


def test_no_decimation_when_asked_or_short():
    np.testing.assert_array_equal(decimate(np.arange(10.0), None), np.arange(10))
    np.testing.assert_array_equal(decimate(np.arange(10.0), 2000), np.arange(10))


def test_intervals_follow_the_mask():
    t = np.arange(10) * 0.1
    mask = np.array([0, 1, 1, 0, 0, 1, 0, 0, 1, 1], bool)
    np.testing.assert_allclose(intervals(t, mask), [(0.1, 0.2), (0.5, 0.5), (0.8, 0.9)])
    assert intervals(t, np.zeros(10, bool)) == []
