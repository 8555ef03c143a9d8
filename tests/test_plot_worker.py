"""The PNG plots drawn by a child process: the same bytes as drawn in this process, the same report
folder, and every failure of the child an error here, never a missing file."""

from __future__ import annotations

import dataclasses
import hashlib
import json

import numpy as np
import pinocchio as pin
import pytest

import planner
from planner.errors import InputError, PlannerError
from planner.validation.plot_worker import PlotWorker
from planner.validation.report import begin_run, plot_names, write_plots, write_report
from planner.validation.result import TrackingResult

TABLE = planner.Obstacle.box("table", [1.6, 1.6, 0.05], [0.0, 0.0, -0.025])


@pytest.fixture(scope="module")
def run(ur5):
    """A short collision-aware run (so it has the clearance plot too)."""
    R0, _ = planner.DifferentialIK(ur5).tool_pose(ur5.q_home)
    spline = planner.OrientationSpline([0.0, 0.3], np.array([R0, pin.exp3(np.array([0.2, 0.0, 0.1])) @ R0]))
    return planner.track(ur5, spline, obstacles=[TABLE], self_collision=True)


@pytest.mark.parametrize("hint", [None, (6, True), (7, False)], ids=["no hint", "its shape", "another shape"])
def test_the_childs_pngs_are_the_bytes_drawn_here(run, tmp_path, hint):
    """Asked as the demo asks: the shape of the run (a hint: right, wrong or none), the time-series plots
    of the run before its clearances, then the rest."""
    here = write_plots(run, tmp_path / "here")
    with PlotWorker() as worker:
        if hint is not None:
            worker.prepare(*hint)
        worker.submit(dataclasses.replace(run, clearance=None), tmp_path / "child")
        assert worker.names == tuple(n for n in plot_names(run) if n != "clearance")
        worker.submit(run, tmp_path / "child")
        assert worker.names == tuple(plot_names(run))
        child = worker.wait()
    assert list(child) == list(here) == plot_names(run)
    for name in here:
        assert child[name].read_bytes() == here[name].read_bytes(), name


def test_write_report_with_a_worker_writes_the_same_folder(run, tmp_path):
    """The worker draws the PNGs while the parent saves the time series: the same files, named in the
    same order."""
    scenes = {}
    for d in ("plain", "worker"):  # a file written into the folder before, as the demo's scene
        (tmp_path / d).mkdir()
        scenes[d] = tmp_path / d / "scene.html"
        scenes[d].write_text("<html>scene</html>\n" * 1000)
    plain = write_report(run, tmp_path / "plain", extra_files={"scene": scenes["plain"]})
    with PlotWorker() as worker:
        worker.prepare(run.v.shape[1])
        worker.submit(dataclasses.replace(run, clearance=None), tmp_path / "worker")  # as the demo
        fast = write_report(run, tmp_path / "worker", plot_worker=worker,
                            extra_files={"scene": scenes["worker"]})  # fmt: skip
        assert "timeseries" not in worker.names
    assert list(fast) == list(plain)
    saved = TrackingResult.load(fast["timeseries"])
    assert saved.clearance is not None and saved.summary() == run.summary()  # the final result's
    for name in ("q", "v", "orientation_error"):
        np.testing.assert_array_equal(getattr(saved, name), getattr(run, name))
    manifest = [json.loads((tmp_path / d / "report.json").read_text())["files"] for d in ("plain", "worker")]
    assert list(manifest[0]) == list(manifest[1])
    for name in [*plot_names(run), "scene"]:
        assert manifest[0][name] == manifest[1][name]  # path, size and SHA-256
    for entry in manifest[1].values():  # hashed here while the child drew, or after it: the files' own
        data = (tmp_path / "worker" / entry["path"]).read_bytes()
        assert entry["bytes"] == len(data) and entry["sha256"] == hashlib.sha256(data).hexdigest()
    assert sorted(p.name for p in (tmp_path / "worker").iterdir()) == sorted(
        p.name for p in (tmp_path / "plain").iterdir()
    )


def test_a_failing_child_is_an_error_with_its_message(run, tmp_path):
    with PlotWorker() as worker:
        worker.submit(run, tmp_path, names=["no_such_plot"])
        with pytest.raises(PlannerError, match=r"plot worker failed \(exit code 1\): .*unknown plot\(s\) "
                                               r"no_such_plot for this run; its plots: orientation_error"):
            worker.wait()  # fmt: skip


def test_a_hint_the_child_cannot_use_costs_nothing_but_a_message(run, tmp_path, capfd):
    """The shape hint only prepares figures: if preparing fails, the plots are drawn all the same."""
    here = write_plots(run, tmp_path / "here", names=["joint_positions"])
    with PlotWorker() as worker:
        worker._send({"prepare": ("six", True)})  # past prepare()'s checks: fails in the child
        worker.submit(run, tmp_path / "child", names=["joint_positions"])
        child = worker.wait()
    assert child["joint_positions"].read_bytes() == here["joint_positions"].read_bytes()
    assert "the plot worker could not prepare its figures" in capfd.readouterr().err


@pytest.mark.parametrize("joints", [0, -3, True, 2.5, "6", None])
def test_a_bad_hint_is_refused_here(joints):
    with PlotWorker() as worker, pytest.raises(InputError, match=r"joints must be a positive whole number"):
        worker.prepare(joints)


def test_a_child_failing_while_its_input_is_open_exits_with_its_message(run, tmp_path):
    """The child fails while the parent has not closed its stdin yet (its reader thread waits in a
    read): it still exits with code 1 and its error, not with the interpreter's abort at shutdown."""
    import time

    with PlotWorker() as worker:
        worker.submit(run, tmp_path, names=["no_such_plot"])
        proc = worker._proc
        deadline = time.monotonic() + 60.0
        while proc is not None and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)  # the child fails and exits on its own, its stdin still open
        with pytest.raises(PlannerError, match=r"plot worker failed \(exit code 1\): .*unknown plot\(s\)"):
            worker.wait()


def test_a_killed_child_is_an_error_not_a_missing_file(run, tmp_path):
    with PlotWorker() as worker:
        worker._proc.kill()  # type: ignore[union-attr]
        worker.submit(run, tmp_path)
        with pytest.raises(PlannerError, match=r"plot worker failed \(exit code -9\)"):
            worker.wait()
    assert not list(tmp_path.glob("*.png"))


def test_a_child_that_writes_nothing_is_an_error(run, tmp_path, monkeypatch):
    """The child's answer is checked against the files asked for: a PNG it did not write is named."""
    with PlotWorker() as worker:
        worker.submit(run, tmp_path, names=["orientation_error"])
        worker.paths += (tmp_path / "angular_velocity.png",)  # asked for, as the parent believes
        with pytest.raises(PlannerError, match=r"did not write .*angular_velocity\.png"):
            worker.wait()


def test_leaving_the_block_stops_the_child_and_wait_needs_a_run(run, tmp_path):
    with PlotWorker() as worker:
        proc = worker._proc
        with pytest.raises(PlannerError, match=r"no run to wait for \(call submit first\)"):
            worker.wait()
    assert proc is not None and proc.returncode is not None
    with pytest.raises(PlannerError, match=r"already waited for or closed"):
        worker.submit(run, tmp_path)


def test_begin_run_keeps_the_files_and_temporaries_another_process_writes(tmp_path):
    (tmp_path / "orientation_error.png").write_bytes(b"old")
    writing = tmp_path / ".orientation_error.png.abcd1234.tmp"
    stale = tmp_path / ".joint_positions.png.abcd1234.tmp"
    writing.write_bytes(b"")
    stale.write_bytes(b"")
    begin_run(tmp_path, keep=[tmp_path / "orientation_error.png"])
    assert writing.exists() and (tmp_path / "orientation_error.png").exists()
    assert not stale.exists()
    begin_run(tmp_path)
    assert not writing.exists() and not (tmp_path / "orientation_error.png").exists()


@pytest.fixture
def started(monkeypatch) -> list[PlotWorker]:
    """Every PlotWorker the code under test creates, in order (the real class, recorded)."""
    import planner.validation.plot_worker as pw

    created: list[PlotWorker] = []

    class Recording(pw.PlotWorker):
        def __init__(self) -> None:
            super().__init__()
            created.append(self)

    monkeypatch.setattr(pw, "PlotWorker", Recording)
    return created


def test_the_demo_prestarts_its_worker_and_stops_it_on_bad_input(tmp_path, capsys, started):
    """``prestart``: the worker of a headless demo is started before the parser is built, and stopped
    (its process ended) when the command fails on a bad flag; ``--serve`` and ``--help`` start none."""
    from planner.cli import main

    assert main(["demo", "--fps", "-1", "--out", str(tmp_path)]) == 2
    assert "--fps must be finite and positive" in capsys.readouterr().err
    assert len(started) == 1 and started[0]._proc is None  # closed: its process was waited for
    with pytest.raises(SystemExit):
        main(["demo", "--help"])
    assert main(["demo", "--serve", "--open", "--fps", "-1"]) == 2
    assert len(started) == 1


def test_a_very_long_demo_draws_its_pngs_here(tmp_path, monkeypatch, started):
    """Above WORKER_MAX_TICKS the run is not copied to a second process: the worker is stopped before
    the loop and the PNGs are drawn in this one (the same files)."""
    import planner.cli.demo as demo
    from planner.cli import main

    monkeypatch.setattr(demo, "WORKER_MAX_TICKS", 1000)
    assert main(["demo", "--out", str(tmp_path), "--dt", "0.004"]) == 0  # 1501 ticks
    assert len(started) == 1 and started[0]._proc is None and not started[0].paths
    written = {p.name for p in tmp_path.iterdir()}
    assert {"orientation_error.png", "clearance.png"} <= written


def test_validate_draws_with_a_worker_the_files_drawn_here(tmp_path, capsys, started):
    """``validate`` prestarts a worker too: its PNGs are the bytes drawn here from the saved run, its
    report names the same files as without one, and the old report's files are gone."""
    from planner.cli import main
    from planner.cli.demo import demo_waypoints_path

    out = tmp_path / "out"
    out.mkdir()
    (out / "report.json").write_text('{"files": {"stale": {"path": "stale.txt"}}}')
    (out / "stale.txt").write_text("old")
    assert main(["validate", str(demo_waypoints_path()), "--out", str(out)]) == 0
    assert len(started) == 1 and started[0]._proc is None  # waited for
    assert "timeseries" not in started[0].names  # saved by the parent while the worker drew
    assert not (out / "stale.txt").exists()
    here = write_plots(TrackingResult.load(out), tmp_path / "here")
    for name, path in here.items():
        assert (out / path.name).read_bytes() == path.read_bytes(), name
    files = json.loads((out / "report.json").read_text())["files"]
    assert set(files) == {"timeseries", "page", *plot_names(TrackingResult.load(out))}


def test_validate_starts_no_worker_without_plots_or_for_help(tmp_path, started):
    from planner.cli import main
    from planner.cli.demo import demo_waypoints_path

    assert main(["validate", str(demo_waypoints_path()), "--out", str(tmp_path), "--no-plots"]) == 0
    assert main(["validate", str(demo_waypoints_path()), "--out", str(tmp_path / "b"), "--no-plot"]) == 0
    assert [w._proc for w in started] == [None]  # the abbreviated flag's worker: stopped at once
    with pytest.raises(SystemExit):
        main(["validate", "--help"])
    assert len(started) == 1
    assert main(["validate", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "c")]) == 2
    assert len(started) == 2 and started[1]._proc is None  # stopped on the error


def test_the_child_draws_without_loading_the_solver_stack(run, tmp_path):
    """The child imports the report module and unpickles a collision-aware run, as it does for a job,
    without importing scipy, numba, Pinocchio or coal (0.8 s of CPU it would spend for nothing)."""
    import pickle
    import subprocess
    import sys

    (tmp_path / "run.pkl").write_bytes(pickle.dumps(run, protocol=5))
    script = (
        "import pickle, sys\nimport planner.validation.plot_worker, planner.validation.report\n"
        f"run = pickle.loads(open({str(tmp_path / 'run.pkl')!r}, 'rb').read())\n"
        "assert run.clearance is not None\n"
        "print(sorted(m for m in ('scipy', 'numba', 'pinocchio', 'coal', 'yaml') if m in sys.modules))\n"
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"
