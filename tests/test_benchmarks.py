"""The benchmarks' own scripts keep up with the code they time: the cold-start benchmark replays the
demo step by step (``bench_cold_start.DEMO_STAGES``), so an API the demo stops using must not leave it
broken. Run on the warm cache (a few seconds: one demo)."""

from __future__ import annotations

import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def test_the_demo_stages_replay_runs_and_times_every_stage():
    sys.path.insert(0, str(BENCHMARKS))
    try:
        import bench_cold_start
    finally:
        sys.path.remove(str(BENCHMARKS))
    stages = bench_cold_start.demo_stages(None)
    names = [name for name, _, _ in stages]
    assert names[0] == "start the PNG worker" and names[-1].startswith("background workers")
    assert any(name.startswith("track") for name in names)
    assert any(name.startswith("report") for name in names)
    assert all(wall >= 0.0 and cpu >= 0.0 for _, wall, cpu in stages)
