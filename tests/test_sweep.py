"""Sweeps end to end: rows against single track runs, engines agree, lost workers, resume, bad input."""

from __future__ import annotations

import json
import os
import signal
import socket
import time

import numpy as np
import pytest

import planner
from planner.errors import InputError
from planner.sweep import expand, load_sweep_spec, run_one
from planner.sweep.engines import DaskEngine, LocalEngine, SerialEngine
from planner.sweep.run import SUMMARY_FIELDS, TIMING_FIELDS

pq = pytest.importorskip("pyarrow.parquet")

WAYPOINTS = """\
version: 1
frame: home_tool
waypoints:
  - {time: 0.0, rpy_deg: [0, 0, 0]}
  - {time: 0.6, rpy_deg: [10, 5, 0]}
"""
SPEC = """\
description: test sweep
trajectories: ["paths/*.yaml"]
random: {count: 2, seed: 7, max_angle_deg: 12, duration: 0.5, waypoints: 3}
robots: [ur5]
dt: [0.004, 0.002]
solver: [osqp]
latency: [0]
noise: [0.0, 1.0e-4]
seeds: [3]
"""


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    (root / "paths").mkdir()
    (root / "paths" / "good.yaml").write_text(WAYPOINTS)
    (root / "paths" / "bad.yaml").write_text(WAYPOINTS.replace("[10, 5, 0]", "[10, 5]"))
    (root / "spec.yaml").write_text(SPEC)
    return root / "spec.yaml"


@pytest.fixture(scope="module")
def serial(spec_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    result = planner.sweep(spec_file, out, engine="serial", progress=False, keep="worst:1")
    return result, rows_by_hash(result.table)


def rows_by_hash(path):
    return {r["hash"]: r for r in pq.read_table(path).to_pylist()}


def same_apart_from_timings(a, b):
    assert a.keys() == b.keys()
    for h in a:
        for key in a[h]:
            if key not in TIMING_FIELDS:
                assert a[h][key] == b[h][key], (key, a[h][key], b[h][key])


def test_rows_match_single_track_runs(serial, spec_file):
    result, rows = serial
    spec = load_sweep_spec(spec_file)
    assert result.runs == result.ran == result.rows == spec.run_count == 16
    import robots

    ur5 = robots.load("ur5")
    checked = 0
    for config in expand(spec):
        row = rows[config.hash]
        if config.trajectory == "paths/bad.yaml":
            with pytest.raises(InputError) as info:
                planner.load_waypoints(config.trajectory_path)
            assert row["error_type"] == "WaypointFileError" and row["error"] == str(info.value)
            assert row["passed"] is False and row["orientation_error_max"] is None
            continue
        if config.noise == 0.0 and config.dt == 0.002:
            continue  # the other three corners of each trajectory are enough
        if config.random is not None:
            waypoints = planner.sweep.random_waypoints(config.random)
        else:
            waypoints = planner.load_waypoints(config.trajectory_path)
        reference = planner.reference_for_robot(waypoints, ur5)
        truth = planner.track(ur5, reference, dt=config.dt, solver=config.solver, latency=config.latency,
                              noise_std=config.noise, seed=config.seed).summary()  # fmt: skip
        assert row["error"] is None
        for key in SUMMARY_FIELDS:
            if key not in TIMING_FIELDS:
                assert row[key] == truth.get(key), key  # collision fields: None without a scene
        assert row["passed"] == truth["passed"] and row["reasons"] == truth["reasons"]
        assert (row["robot"], row["dt"], row["noise"], row["seed"]) == ("ur5", config.dt, config.noise, 3)
        checked += 1
    assert checked == 9
    assert rows[next(iter(rows))]["wall_time"] > 0


def test_summary_page_and_kept_report(serial):
    result, rows = serial
    page = result.summary.read_text()
    assert f"{result.rows} runs, {result.passed} passed" in page
    assert "WaypointFileError: 4" in page and "<svg" in page
    assert len(result.kept) == 1
    kept = result.kept[0]
    for name in ("report.json", "orientation_error.png", "scene.html", "timeseries.npz"):
        assert (kept / name).is_file(), name
    report = json.loads((kept / "report.json").read_text())
    row = next(r for h, r in rows.items() if kept.name.endswith(h[:12]))
    assert report["orientation_error_max"] == row["orientation_error_max"]
    assert f"{kept.relative_to(result.out)}/report.json" in page


def test_dask_gives_the_same_table_even_when_a_worker_is_lost(serial, spec_file, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        result = planner.sweep(spec_file, tmp_path / "dask", client=client, progress=False)
        same_apart_from_timings(rows_by_hash(result.table), serial[1])
        # a worker lost mid-sweep: Dask runs its task elsewhere; every finished row stays. Runs of
        # 2 s at 1 kHz (a few tenths of a second each) keep a run in flight after the first row, so
        # the loss always hits one (the short runs above can all be done before a worker is closed).
        slow = spec_file.parent / "slow.yaml"
        slow.write_text("random: {count: 6, seed: 3, max_angle_deg: 12, duration: 2.0, waypoints: 3}\n"
                        "robots: [ur5]\ndt: [0.001]\nsolver: [box]\nlatency: [0]\nnoise: [0.0]\n"
                        "seeds: [0]\n")  # fmt: skip
        configs = list(expand(load_sweep_spec(slow)))
        rows, lost = [], None
        for row in DaskEngine(client=client, chunk=1).run(configs):
            rows.append(row)
            if lost is None:
                deadline = time.monotonic() + 30.0  # between two tasks a worker executes nothing
                while not (busy := [n for n, w in cluster.workers.items() if w.state.executing]):
                    assert time.monotonic() < deadline, "no worker had a run in flight"
                    time.sleep(0.001)
                lost = busy[0]
                worker = cluster.workers[lost]
                cluster.sync(worker.close, executor_wait=False)
        assert len(client.nthreads()) == 1
    assert lost is not None and len(rows) == len(configs) == 6
    truth = {r["hash"]: r for r in SerialEngine().run(configs)}
    same_apart_from_timings({r["hash"]: r for r in rows}, truth)


def test_local_pool_same_rows_and_a_killed_worker_loses_nothing(serial, spec_file, tmp_path):
    engine = LocalEngine(workers=2)
    rows, killed, first = [], None, set()
    for row in engine.run(expand(load_sweep_spec(spec_file))):
        rows.append(row)
        if killed is None:
            first = {w.process.pid for w in engine._pool}
            busy = [w for w in engine._pool if w.config is not None]
            killed = busy[0].process.pid
            os.kill(killed, signal.SIGKILL)  # a run in flight: retried on a new worker
    engine.close()
    pids = {int(r["worker"].rsplit(":", 1)[1]) for r in rows}
    # the killed worker may have finished runs before it died (its rows stay); the run it had in flight
    # is retried, so a replacement worker (a pid not in the first pool) appears among the rows
    assert pids - first, "a replacement worker ran the killed worker's run"
    assert len(first) == 2
    same_apart_from_timings({r["hash"]: r for r in rows}, serial[1])


def test_resume_skips_finished_runs_and_appends(spec_file, tmp_path, monkeypatch):
    import planner.sweep.engines as engines

    calls = {"n": 0}

    def interrupted(config, **kw):
        calls["n"] += 1
        if calls["n"] == 6:
            raise KeyboardInterrupt
        return run_one(config, **kw)

    monkeypatch.setattr(engines, "run_one", interrupted)
    out = tmp_path / "resume"
    with pytest.raises(KeyboardInterrupt):
        planner.sweep(spec_file, out, engine="serial", progress=False)
    assert pq.read_table(out / "results.parquet").num_rows == 5  # the finished runs, flushed on Ctrl-C
    monkeypatch.setattr(engines, "run_one", run_one)
    result = planner.sweep(spec_file, out, engine="serial", progress=False, batch_size=3)
    assert (result.skipped, result.ran, result.rows) == (5, 11, 16)
    assert pq.ParquetFile(result.table).metadata.num_row_groups == 1  # parts of 3 rows merged into one
    hashes = pq.read_table(result.table, columns=["hash"]).column("hash").to_pylist()
    assert sorted(hashes) == sorted(c.hash for c in expand(load_sweep_spec(spec_file)))
    again = planner.sweep(spec_file, out, engine="serial", progress=False)
    assert (again.skipped, again.ran, again.rows) == (16, 0, 16)
    assert not list((out / ".parts").iterdir())


def test_a_run_over_its_time_limit_is_a_row(tmp_path):
    (tmp_path / "s.yaml").write_text(SPEC.replace("trajectories", "#") + "time_limit: 1.0e-6\n")
    result = planner.sweep(tmp_path / "s.yaml", tmp_path / "out", engine="serial", progress=False)
    rows = pq.read_table(result.table).to_pylist()
    assert len(rows) == 8 and result.errors == 8
    assert {r["error_type"] for r in rows} == {"RunTimeLimit"}
    assert "exceeded its time limit of 1e-06 s" in rows[0]["error"]


def test_local_pool_kills_a_run_stuck_past_its_limit(tmp_path):
    # a run stuck in one call: the parse of a waypoint file of 6,000 waypoints (about 2 s; the limit is
    # checked between ticks, not inside a call) is past its limit when the pool next looks (0.5 s)
    (tmp_path / "paths").mkdir()
    lines = [f"  - {{time: {0.01 * i:.2f}, rpy_deg: [{i % 7}, {i % 5}, 0]}}\n" for i in range(6000)]
    (tmp_path / "paths" / "long.yaml").write_text("waypoints:\n" + "".join(lines))
    spec = SPEC.replace("random: {count: 2, seed: 7, max_angle_deg: 12, duration: 0.5, waypoints: 3}\n", "")
    spec = spec.replace("[0.004, 0.002]", "[0.004]").replace("[0.0, 1.0e-4]", "[0.0]")
    (tmp_path / "s.yaml").write_text(spec + "time_limit: 1.0e-6\n")
    configs = list(expand(load_sweep_spec(tmp_path / "s.yaml")))
    assert len(configs) == 1 and configs[0].trajectory_path is not None
    engine = LocalEngine(workers=1, kill_grace=0.0)
    rows = list(engine.run(configs))
    engine.close()
    assert [r["error_type"] for r in rows] == ["RunTimeLimit"]
    assert "its worker killed" in rows[0]["error"] and rows[0]["worker"] is None


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_scheduler_that_does_not_answer_is_named_within_seconds(spec_file, tmp_path):
    address = f"tcp://127.0.0.1:{_free_port()}"
    tic = time.monotonic()
    with pytest.raises(InputError, match=rf"cannot reach the Dask scheduler at {address}: no answer within"):
        planner.sweep(spec_file, tmp_path / "x", scheduler=address, progress=False)
    assert time.monotonic() - tic < 10.0
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"engine": "spark"}, r"unknown engine 'spark'; known: local, dask, serial"),
        ({"workers": 0}, r"workers must be a whole number >= 1, got 0"),
        ({"engine": "dask"}, r"the dask engine needs a client= or a scheduler address"),
        ({"engine": "serial", "scheduler": "tcp://h:1"}, r"client=, scheduler= and chunk= are for the dask"),
        ({"keep": "best:3"}, r"keep must be 'worst:N'"),
        ({"scheduler": "tcp://h:1", "chunk": 0}, r"chunk must be a whole number >= 1 \(runs per Dask"),
    ],
)
def test_bad_options_are_refused_before_any_run(spec_file, tmp_path, options, match):
    with pytest.raises(InputError, match=match):
        planner.sweep(spec_file, tmp_path / "x", progress=False, **options)
    assert not (tmp_path / "x").exists()


def test_retime_and_obstacles_options_reach_the_run(spec_file, tmp_path):
    """``retime: true`` tracks the time-optimal reference (shorter than the file's); an obstacles file
    tracks with the collision limit and its clearance lands in the row."""
    scene = spec_file.parent / "scene.yaml"
    scene.write_text("obstacles:\n  - {name: ball, sphere: 0.05, position: [0.9, 0.9, 0.9]}\n")
    spec = spec_file.parent / "with-options.yaml"
    spec.write_text(SPEC + "retime: [false, true]\nobstacles: [null, scene.yaml]\n")
    configs = [c for c in expand(load_sweep_spec(spec)) if c.trajectory.endswith("good.yaml")]
    rows = {(c.retime, c.obstacles is not None): run_one(c) for c in configs[:4]}
    assert set(rows) == {(False, False), (True, False), (False, True), (True, True)}
    for key, row in rows.items():
        assert row["error"] is None, (key, row["error"])
    assert rows[(True, False)]["duration"] < rows[(False, False)]["duration"]
    assert rows[(False, True)]["collision_free"] is True and rows[(False, True)]["min_clearance"] > 0.1
    assert rows[(False, False)]["collision_free"] is None  # no collision check asked for


def test_dict_spec_and_callable_module(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = {"random": {"count": 1, "seed": 0, "max_angle_deg": 5, "duration": 0.3}, "robots": ["ur5"],
            "dt": [0.004], "solver": ["osqp"], "latency": [1], "noise": [0.0], "seeds": [0]}  # fmt: skip
    result = planner.sweep(spec, "out", engine="serial", progress=False)
    assert result.rows == 1 and result.passed + (result.rows - result.passed) == 1
    assert planner.run_sweep is planner.sweep.run_sweep
    assert np.isfinite(pq.read_table(result.table).column("orientation_error_max")[0].as_py())


def test_worst_runs_come_errors_first_then_failures_then_by_ratio(serial):
    from planner.sweep.summary import badness, summarize

    result, rows = serial
    stats = summarize(result.table, worst=len(rows))
    keys = [badness(r) for r in stats.worst]
    assert keys == sorted(keys, reverse=True) and len(keys) == len(rows)
    assert [r["error_type"] for r in stats.worst[:4]] == ["WaypointFileError"] * 4
    assert all(r["error"] is None for r in stats.worst[4:])
    failed = [r for r in stats.worst[4:] if not r["passed"]]
    assert stats.worst[4:4 + len(failed)] == failed  # failures before passes
    assert stats.runs == 16 and stats.errors == 4 and stats.error_types == {"WaypointFileError": 4}
    assert sum(n for n, _ in stats.by_rate.values()) == 16 and int(stats.error_hist.sum()) == 12


def test_table_merges_parts_of_an_older_schema_with_nulls(tmp_path):
    import pyarrow as pa

    from planner.sweep.table import SCHEMA, ResultTable

    old = pa.schema([f for f in SCHEMA if f.name != "cpu_time"])
    (tmp_path / ".parts").mkdir()
    row = {f.name: None for f in old} | {"hash": "a" * 64, "passed": True, "reasons": []}
    pq.write_table(pa.Table.from_pylist([row], schema=old), tmp_path / ".parts" / "part-0-0-000000.parquet")
    table = ResultTable(tmp_path)
    assert table.done_hashes() == {"a" * 64}
    table.append({f.name: None for f in SCHEMA} | {"hash": "b" * 64, "passed": False, "reasons": ["x"],
                                                   "cpu_time": 0.5})  # fmt: skip
    merged = pq.read_table(table.close())
    assert merged.schema.equals(SCHEMA)
    assert merged.column("hash").to_pylist() == ["a" * 64, "b" * 64]
    assert merged.column("cpu_time").to_pylist() == [None, 0.5]


def test_a_script_calling_sweep_without_a_main_guard_is_told_why(tmp_path):
    # local workers re-import the main script; without the guard every worker died with
    # multiprocessing's generic bootstrapping error and each row read only "WorkerLost"
    import subprocess
    import sys

    script = tmp_path / "unguarded.py"
    script.write_text(
        "import planner\n"
        "spec = {'random': {'count': 1, 'seed': 3, 'max_angle_deg': 10, 'duration': 0.2},\n"
        "        'robots': ['ur5'], 'dt': [0.004], 'solver': ['box'], 'latency': [0], 'noise': [0.0],\n"
        "        'seeds': [0]}\n"
        "planner.sweep(spec, 'out', workers=1, progress=False)\n"
    )
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert "PlannerError: planner.sweep was called while a sweep worker imported the main script: call it " \
           'under `if __name__ == "__main__":`' in proc.stderr, proc.stderr[-2000:]
