"""Benchmark: sweep engines against the serial loop of the same runs, in the same process.

Runs are random UR5 attitude paths (3 attitudes within 15 degrees of home, rest to rest) tracked at
1 kHz with OSQP, each a different trajectory (so each run also plans its reference).

- floor: ``run_one`` called in a plain loop in this process (the bare cost of the runs; no engine).
- local: :class:`LocalEngine` with 1 and 2 worker processes; Dask: a ``LocalCluster`` of 1 and 2
  single-threaded worker processes. Every engine is warmed first (its workers started, imports done,
  the robot loaded, one run each), as the serial floor is, then timed over the same runs, best of
  ``--repeats``.
- overhead: ``(time per run with 1 worker) / (floor time per run) - 1``, on 2 s runs (goal <= 5 %);
  beside it the engine's own share, ``1 - (the runs' wall time inside the worker) / (elapsed time)``,
  which a shared machine disturbs less (both sides of it are measured in the same repeat). Dask is
  shown with its default of 4 runs per task and with 1 (its per-task cost unshared). With 2 workers,
  the runs' CPU seconds per elapsed second show how much of the 2 cores the sweep actually got.
- throughput: runs/s with 2 workers over the serial floor's runs/s (goal >= 1.8x on 2 cores).
- scale: a full ``planner.sweep`` of ``--scale-runs`` 1 s runs on the local pool: rows in the table
  and the driver's resident memory (VmRSS, sampled every 0.1 s) at the end of a 10x smaller sweep and
  of the full one (goal: same table size as runs, memory not growing with them).
- reproducible: the tables of the serial, local and Dask sweeps of the same spec, compared apart from
  the timing columns.

Wall times (the engines' gain is parallel wall time); the machine may be shared: the load average is
printed beside the figures. Run: ``python benchmarks/bench_sweep.py`` (a few minutes);
``--runs 8 --scale-runs 100`` for a quick look.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import threading
import time
from pathlib import Path

import pyarrow.parquet as pq

import planner
from planner.sweep import SweepSpec, expand, run_one
from planner.sweep.engines import DaskEngine, LocalEngine
from planner.sweep.run import TIMING_FIELDS


def spec(runs: int, duration: float, seed: int = 0) -> SweepSpec:
    return SweepSpec.from_dict({
        "random": {"count": runs, "seed": seed, "max_angle_deg": 15, "duration": duration, "waypoints": 3},
        "robots": ["ur5"], "dt": [0.001], "solver": ["osqp"], "latency": [0], "noise": [0.0], "seeds": [0],
    })  # fmt: skip


def timed(engine, configs, repeats: int) -> tuple[float, float, float, float]:
    """Best of ``repeats`` (by elapsed time), per run [s]: elapsed, the runs' own wall time and CPU
    time (inside the worker), and the driver's CPU time."""
    best = (float("inf"), 0.0, 0.0, 0.0)
    for _ in range(repeats):
        tic, cpu = time.perf_counter(), time.process_time()
        rows = list(engine.run(configs))
        n = len(configs)
        elapsed, driver = (time.perf_counter() - tic) / n, (time.process_time() - cpu) / n
        assert len(rows) == n and all(r["error"] is None for r in rows), rows[0]["error"]
        inside = sum(r["wall_time"] for r in rows) / n
        best = min(best, (elapsed, inside, sum(r["cpu_time"] for r in rows) / n, driver))
    return best


class _Serial:
    def run(self, configs):
        for c in configs:
            yield run_one(c)


def rss_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def sweep_memory(s: SweepSpec, out: Path, workers: int) -> tuple[float, int, float, list[float]]:
    """(peak driver RSS [MB], rows in the table, elapsed [s], RSS [MB] at 25, 50, 75 and 100 % of the
    elapsed time) of a full planner.sweep."""
    peak, stop = [rss_mb()], threading.Event()

    def sample():
        while not stop.wait(0.1):
            peak.append(rss_mb())

    t = threading.Thread(target=sample, daemon=True)
    t.start()
    tic = time.perf_counter()
    result = planner.sweep(s, out, workers=workers, progress=False)
    elapsed = time.perf_counter() - tic
    stop.set()
    t.join()
    quarters = [peak[min(len(peak) - 1, int(f * (len(peak) - 1)))] for f in (0.25, 0.5, 0.75, 1.0)]
    return max(peak), pq.read_table(result.table, columns=["hash"]).num_rows, elapsed, quarters


def same(a: Path, b: Path) -> bool:
    ra = sorted(pq.read_table(a).drop(list(TIMING_FIELDS)).to_pylist(), key=lambda r: r["hash"])
    rb = sorted(pq.read_table(b).drop(list(TIMING_FIELDS)).to_pylist(), key=lambda r: r["hash"])
    return ra == rb


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=24, help="runs of 2 s per throughput measurement")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of each timing; the best is shown")
    ap.add_argument("--scale-runs", type=int, default=1000, help="runs of 1 s of the scale sweep")
    ap.add_argument("--scale-only", action="store_true", help="only the scale and reproducibility parts")
    args = ap.parse_args()

    print(f"load average before: {os.getloadavg()[0]:.2f} (2 cores; figures under that load)")
    if not args.scale_only:
        throughput(args)
    scale_and_reproducibility(args)
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")


def throughput(args: argparse.Namespace) -> None:
    from dask.distributed import Client, LocalCluster

    warm = list(expand(spec(2, 2.0, seed=99)))
    configs = list(expand(spec(args.runs, 2.0)))
    serial = _Serial()
    timed(serial, warm, 1)
    floor, _, floor_cpu, _ = timed(serial, configs, args.repeats)
    print(f"floor (run_one in a loop, this process): {1e3 * floor:.1f} ms per 2 s, 1 kHz run, "
          f"{1e3 * floor_cpu:.1f} ms CPU (best of {args.repeats} x {args.runs} runs)")  # fmt: skip
    results = {}
    for workers in (1, 2):
        engine = LocalEngine(workers)
        timed(engine, warm[:workers], 1)
        results[("local", workers)] = timed(engine, configs, args.repeats)
        engine.close()
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:  # fmt: skip
            client.run(run_one, warm[0])  # every worker imports, loads the robot, runs once
            results[("dask", workers)] = timed(DaskEngine(client=client), configs, args.repeats)
            if workers == 1:
                unshared = DaskEngine(client=client, chunk=1)
                results[("dask chunk 1", 1)] = timed(unshared, configs, args.repeats)
    for name in ("local", "dask", "dask chunk 1"):
        one, inside, _, driver = results[(name, 1)]
        print(f"{name}: 1 worker {1e3 * one:.1f} ms/run, {100 * (one / floor - 1):+.1f} % of the floor "
              f"(goal <= +5 %); engine's own share {100 * (1 - inside / one):.1f} % of the elapsed time "
              f"(runs took {1e3 * inside:.1f} ms inside the worker); driver CPU {1e3 * driver:.2f} ms/run")
        if (name, 2) in results:
            two, _, cpu, _ = results[(name, 2)]
            print(f"{name}: 2 workers {1e3 * two:.1f} ms/run, throughput {floor / two:.2f}x serial (goal "
                  f">= 1.8x); the runs got {cpu / two:.2f} CPU-seconds per second (2.0 = both cores)")
    print(f"load average after throughput: {os.getloadavg()[0]:.2f}")


def scale_and_reproducibility(args: argparse.Namespace) -> None:
    from dask.distributed import Client, LocalCluster

    with tempfile.TemporaryDirectory() as tmp:
        small = sweep_memory(spec(args.scale_runs // 10, 1.0, seed=1), Path(tmp) / "small", 2)
        big = sweep_memory(spec(args.scale_runs, 1.0, seed=2), Path(tmp) / "big", 2)
        print(f"scale: {args.scale_runs // 10} runs -> {small[1]} rows, driver peak RSS {small[0]:.0f} MB, "
              f"{small[2]:.1f} s; {args.scale_runs} runs -> {big[1]} rows, driver peak RSS {big[0]:.0f} MB "
              f"({big[0] - small[0]:+.1f} MB), {big[2]:.1f} s")  # fmt: skip
        print(f"scale: driver RSS during the {args.scale_runs}-run sweep at 25/50/75/100 % of its time: "
              + " / ".join(f"{x:.0f}" for x in big[3]) + " MB")
        s = spec(6, 0.5, seed=3)
        planner.sweep(s, Path(tmp) / "serial", engine="serial", progress=False)
        planner.sweep(s, Path(tmp) / "local", workers=2, progress=False)
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:  # fmt: skip
            planner.sweep(s, Path(tmp) / "dask", client=client, progress=False)
        ref = Path(tmp) / "serial" / "results.parquet"
        local, dask = (same(ref, Path(tmp) / name / "results.parquet") for name in ("local", "dask"))
        print(f"reproducible: serial == local: {local}, serial == dask: {dask} "
              f"(all columns but {', '.join(TIMING_FIELDS)})")


if __name__ == "__main__":
    main()
