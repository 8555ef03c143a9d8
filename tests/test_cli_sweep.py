"""``python -m planner sweep``: exit codes, printed totals, resume, bad input, the local pool from -m."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from planner.cli import main

pytest.importorskip("pyarrow")

REPO = Path(__file__).resolve().parents[1]
SPEC = """\
trajectories: [good.yaml]
random: {count: 1, seed: 2, max_angle_deg: 8, duration: 2.0}
robots: [ur5]
dt: [0.004]
solver: [osqp]
latency: [0, 1]
noise: [0.0]
seeds: [0]
"""
GOOD = ("frame: home_tool\nwaypoints:\n  - {time: 0, rpy_deg: [0, 0, 0]}\n"
        "  - {time: 0.8, rpy_deg: [8, 0, 0]}\n")


@pytest.fixture
def spec(tmp_path):
    (tmp_path / "good.yaml").write_text(GOOD)
    (tmp_path / "spec.yaml").write_text(SPEC)
    return tmp_path / "spec.yaml"


def test_sweep_prints_totals_and_resumes(spec, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["sweep", str(spec), "--out", str(out), "--engine", "serial", "--quiet", "--keep", "worst:1"])
    text = capsys.readouterr().out
    assert code == 0, text
    assert text.startswith("4 runs (0 already in the table, 4 run now): 4 of 4 passed (100.0 %), "
                           "0 with an error")
    assert f"{out / 'results.parquet'}" in text and f"{out / 'summary.html'}" in text
    assert str(out / "worst" / "001-") in text
    code = main(["sweep", str(spec), "--out", str(out), "--engine", "serial", "--quiet"])
    assert code == 0
    assert capsys.readouterr().out.startswith("4 runs (4 already in the table, 0 run now): 4 of 4 passed")


def test_a_failing_run_gives_exit_code_1(spec, tmp_path, capsys):
    (tmp_path / "good.yaml").write_text(GOOD.replace("0.8", "0.05"))  # too fast for the arm's limits
    code = main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--engine", "serial", "--quiet"])
    assert code == 1
    assert "2 of 4 passed (50.0 %)" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--engine", "dask"], "--engine dask needs --scheduler tcp://HOST:PORT"),
        (["--workers", "0"], "error: --workers must be a whole number >= 1, got 0"),  # named 'workers'
        (["--keep", "worst"], "error: --keep must be 'worst:N'"),
        (["--chunk", "0"], "error: --chunk is for --engine dask, not 'local'"),  # said 'client=, scheduler='
        (["--engine", "serial", "--chunk", "2"], "error: --chunk is for --engine dask, not 'serial'"),
    ],
)
def test_bad_options_exit_2_naming_them(spec, tmp_path, capsys, extra, match):
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--quiet", *extra]) == 2
    assert match in capsys.readouterr().err


def test_an_out_that_is_a_file_names_the_flag(spec, tmp_path, capsys):
    (tmp_path / "taken").write_text("x")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "taken"), "--quiet"]) == 2
    assert f"error: --out {tmp_path / 'taken'} exists and is not a folder" in capsys.readouterr().err


def test_bad_spec_exits_2_with_its_line(tmp_path, capsys):
    (tmp_path / "s.yaml").write_text(SPEC.replace("robots: [ur5]", "robots: [r2d2]"))
    assert main(["sweep", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "s.yaml, line 3: robots: unknown robot 'r2d2'; known robots: panda, talos_arm, ur10" in err


def test_module_command_runs_the_local_pool_with_a_progress_bar(spec, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run([sys.executable, "-m", "planner", "sweep", str(spec), "--out", "out",
                           "--workers", "1"], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "4 of 4 passed" in proc.stdout
    assert "4/4" in proc.stderr and "pass 100.0 %" in proc.stderr  # tqdm on stderr, with the pass rate
    assert (tmp_path / "out" / "results.parquet").is_file()


def test_sigterm_keeps_the_finished_runs_and_resume_completes(spec, tmp_path):
    (tmp_path / "spec.yaml").write_text(SPEC.replace("count: 1,", "count: 60,"))
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    argv = [sys.executable, "-m", "planner", "sweep", str(spec), "--out", "out", "--engine", "serial"]
    proc = subprocess.Popen(argv, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not list((tmp_path / "out" / ".parts").glob("part-*.parquet")):  # rows are being written
            assert time.monotonic() < deadline and proc.poll() is None, proc.communicate()
            time.sleep(0.1)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert "interrupted: the finished runs are in out; run the same command to resume" in err
    import pyarrow.parquet as pq

    kept = pq.read_table(tmp_path / "out" / "results.parquet").num_rows
    assert 1 <= kept < 122
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--engine", "serial", "--quiet"]) == 0


def test_readme_spec_example_validates(tmp_path):
    from planner.sweep import parse_sweep_spec

    section = (REPO / "README.md").read_text().split("<!-- section: sweeps -->", 1)[1]
    text = section.split("```yaml\n", 1)[1].split("```", 1)[0]
    (tmp_path / "paths").mkdir()
    (tmp_path / "paths" / "a.yaml").write_text(GOOD)
    spec = parse_sweep_spec(text, base_dir=tmp_path)
    assert spec.run_count == (1 + 20) * 2 * 2 * 2 * 2
    assert spec.tolerances == (("orientation_error_max", 0.01),) and spec.time_limit == 120
    commands = section.split("```bash\n", 1)[1].split("```", 1)[0]
    assert "--keep worst:5" in commands and "--engine dask --scheduler tcp://HOST:8786" in commands
