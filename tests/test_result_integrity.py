"""A verdict never passes unchecked errors; a saved result is checked before it is read; a report folder
holds one run (manifest with checksums, stale files gone, interrupted writes leave no report)."""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import zipfile

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.errors import InputError
from planner.ik import DifferentialIK
from planner.trajectories.orientation import OrientationSpline
from planner.validation import report as report_module
from planner.validation.report import OUTPUT_NAMES, write_report
from planner.validation.result import _ARRAYS, Tolerances, TrackingResult
from planner.validation.tracking import track


@pytest.fixture(scope="module")
def result(ur5):
    R0, _ = DifferentialIK(ur5).tool_pose(ur5.q_home)
    spline = OrientationSpline([0.0, 0.2], np.array([R0, pin.exp3(np.array([0.05, 0.0, 0.05])) @ R0]))
    return track(ur5, spline, dt=0.002)


def with_array(result, name, index, value):
    a = np.array(getattr(result, name))
    a.reshape(a.shape[0], -1)[index] = value
    return dataclasses.replace(result, **{name: a})


# ------------------------------------------------------------------------------------------ verdict


def test_the_fixture_run_passes(result):
    assert result.summary()["passed"], result.summary()["reasons"]


@pytest.mark.parametrize("factor", [1.0, 1.5, 100.0])
def test_a_settle_time_at_or_past_the_end_fails_with_a_reason(result, factor):
    s = result.summary(Tolerances(settle_time=factor * result.duration))
    assert not s["passed"]
    assert any("at or past the end of the run" in r for r in s["reasons"]), s["reasons"]
    assert s["orientation_error_max"] == pytest.approx(float(result.orientation_error.max()))


def test_a_settle_time_inside_the_run_still_checks_the_rest(result):
    assert result.summary(Tolerances(settle_time=0.5 * result.duration))["passed"]


NAMES = [n for n in _ARRAYS if n not in ("fallback",)]


@given(st.sampled_from(NAMES), st.integers(0, 10**6), st.sampled_from([np.nan, np.inf, -np.inf]))
@settings(derandomize=True, max_examples=40, deadline=None)
def test_nan_or_inf_anywhere_fails_with_a_reason_naming_the_array(result, name, at, value):
    a = getattr(result, name)
    rows = a.reshape(a.shape[0], -1).shape[0]
    bad = with_array(result, name, at % rows, value)
    s = bad.summary()
    if (name, value) in (("position_lower", -np.inf), ("position_upper", np.inf)):
        # a joint without that limit (continuous): allowed, and not a reason
        assert not any(r.startswith(f"{name} is not finite") for r in s["reasons"]), s["reasons"]
        return
    assert not s["passed"]
    assert any(r.startswith(f"{name} is not finite (1 of {rows} rows") for r in s["reasons"]), s["reasons"]


def test_an_off_reference_start_is_named_as_the_cause(ur5):
    R0, _ = DifferentialIK(ur5).tool_pose(ur5.q_home)
    spline = OrientationSpline([0.0, 0.3], np.array([R0, R0]))
    q0 = np.array(ur5.q_home) + np.array([0.3, 0, 0, 0, 0, 0])
    s = track(ur5, spline, q0=q0, dt=0.002).summary()
    assert not s["passed"]
    assert any("the run started off the reference by" in r and "the given q0" in r for r in s["reasons"])
    assert not any("the reference asks for more" in r for r in s["reasons"]), s["reasons"]


# -------------------------------------------------------------------------------------- saved results


def rewrite(src, dst, edit):
    """Copy the archive ``src`` to ``dst`` with ``edit(name, bytes) -> bytes | None`` applied per member."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            data = edit(info.filename, zin.read(info))
            if data is not None:
                zout.writestr(info.filename, data)


def npy(array) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=True)
    return buf.getvalue()


def test_a_saved_result_round_trips(result, tmp_path):
    back = TrackingResult.load(result.save(tmp_path))
    assert np.array_equal(back.q, result.q) and back.joint_names == result.joint_names


def huge_header(data: bytes) -> bytes:
    """The member with its header claiming 10**12 rows (8 TB); the data left as it was."""
    src = io.BytesIO(data)
    np.lib.format.read_magic(src)
    np.lib.format.read_array_header_1_0(src)
    out = io.BytesIO()
    np.lib.format.write_array_header_1_0(out, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
    return out.getvalue() + data[src.tell() :]


@pytest.mark.parametrize(
    "edit, match",
    [
        (
            lambda n, d: huge_header(d) if n == "t.npy" else d,
            r"t: its header claims shape \(1000000000000,\) of float64 \(8000000000000 bytes\) but",
        ),
        (lambda n, d: npy(np.zeros(3, dtype=np.int64)) if n == "t.npy" else d, r"t must be float of shape"),
        (lambda n, d: npy(np.zeros((2, 2))) if n == "q.npy" else d, r"q dimension|q must be float of shape"),
        (lambda n, d: npy(np.array([object()], dtype=object)) if n == "v.npy" else d, r"v: object arrays"),
        (lambda n, d: None if n == "solve_time.npy" else d, r"missing solve_time"),
        (
            lambda n, d: npy(np.array("[" * 5000 + "]" * 5000)) if n == "meta_json.npy" else d,
            r"nesting deeper than 32 levels",
        ),
        (
            lambda n, d: npy(np.array(json.dumps({"robot_name": 3}))) if n == "meta_json.npy" else d,
            r"meta_json must hold exactly",
        ),
        (lambda n, d: npy(np.zeros(5)) if n == "meta_json.npy" else d, r"meta_json must be one text"),
    ],
)
def test_crafted_archives_are_refused_before_reading(result, tmp_path, edit, match):
    good = result.save(tmp_path / "good")
    bad = tmp_path / "bad.npz"
    rewrite(good, bad, edit)
    with pytest.raises(InputError, match=match):
        TrackingResult.load(bad)


def test_wrong_meta_types_are_refused(result, tmp_path):
    good = result.save(tmp_path / "good")
    with zipfile.ZipFile(good) as z:
        meta = json.loads(str(np.load(io.BytesIO(z.read("meta_json.npy")))))
    cases = [
        ("dt", "fast", "dt has the wrong type"),
        ("dt", -1.0, "dt must be finite and > 0"),
        ("joint_names", ["a"], "1 joint names for 6 joints"),
        ("notes", [1], "notes must be a list of text"),
    ]
    for key, value, match in cases:  # fmt: skip
        text = json.dumps({**meta, key: value})
        rewrite(
            good,
            tmp_path / "bad.npz",
            lambda n, d, text=text: npy(np.array(text)) if n == "meta_json.npy" else d,
        )
        with pytest.raises(InputError, match=match):
            TrackingResult.load(tmp_path / "bad.npz")


# ------------------------------------------------------------------------------------- report folder


def sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_report_json_lists_this_runs_files_with_checksums_and_ends_with_a_newline(result, tmp_path):
    paths = write_report(result, tmp_path, plots=False)
    text = paths["report"].read_text()
    assert text.endswith("}\n")
    files = json.loads(text)["files"]
    assert set(files) == {"timeseries"}
    for name, entry in files.items():
        path = tmp_path / entry["path"]
        assert path == paths[name] and entry["sha256"] == sha(path) and entry["bytes"] == path.stat().st_size


def test_outputs_of_an_earlier_run_are_removed(result, tmp_path):
    write_report(result, tmp_path)  # with plots
    (tmp_path / "scene.html").write_text("old scene")
    (tmp_path / ".report.json.abcd1234.tmp").write_text("{")  # left by a kill -9 mid-write
    (tmp_path / "notes.txt").write_text("the user's own file")
    write_report(result, tmp_path, plots=False)
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == ["notes.txt", "report.json", "timeseries.npz"]
    assert all(name in OUTPUT_NAMES or name == "report.json" for name in left if name != "notes.txt")


@pytest.mark.parametrize("stage", ["save", "plot"])
@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_an_interrupted_write_leaves_no_report_beside_old_files(result, tmp_path, monkeypatch, stage, error):
    write_report(result, tmp_path)

    def fail(*args, **kwargs):
        raise error("interrupted")

    if stage == "save":
        monkeypatch.setattr(TrackingResult, "save", fail)
    else:
        monkeypatch.setitem(report_module._PLOTS, "joint_velocities", fail)
    with pytest.raises(error):
        write_report(result, tmp_path)
    assert not (tmp_path / "report.json").exists()
    assert not list(tmp_path.glob(".*.tmp"))
    # the old run's files went first: none is left to be mistaken for this run's
    assert not (tmp_path / "joint_velocities.png").exists()
    assert (tmp_path / "timeseries.npz").exists() == (stage == "plot")


KILLED_MID_WRITE = """
import os, signal, sys
from planner.io import files
from planner.validation import report
from planner.validation.result import TrackingResult

result = TrackingResult.load(sys.argv[1])
real = files.atomic_write

def dying(path, write, **kwargs):
    if str(path).endswith("joint_positions.png"):
        def half(fh):
            fh.write(b"half a png")
            fh.flush()
            os.kill(os.getpid(), signal.SIGKILL)
        return real(path, half, binary=True)
    return real(path, write, **kwargs)

report.atomic_write = dying
report.write_report(result, sys.argv[2])
"""


def test_a_run_killed_mid_write_leaves_no_report_and_the_next_run_cleans_up(result, tmp_path):
    import subprocess
    import sys

    series = result.save(tmp_path / "series")
    out = tmp_path / "report"
    write_report(result, out)
    env = {**__import__("os").environ, "MPLBACKEND": "Agg"}
    child = subprocess.run([sys.executable, "-c", KILLED_MID_WRITE, str(series), str(out)], env=env,
                           capture_output=True, timeout=300)  # fmt: skip
    assert child.returncode == -9, child.stderr
    assert not (out / "report.json").exists()  # no report beside the half-written run
    assert list(out.glob(".joint_positions.png.*.tmp"))  # what kill -9 leaves behind
    paths = write_report(result, out)
    assert not list(out.glob(".*.tmp"))
    listed = {entry["path"] for entry in json.loads(paths["report"].read_text())["files"].values()}
    assert listed == {p.name for p in out.iterdir()} - {"report.json"}
