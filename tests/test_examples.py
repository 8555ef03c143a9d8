"""Every example script runs, bounded, with its headless options; the examples README lists them all."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py"))
SECTIONS = ("set up", "plan", "track", "show")

# script -> (extra arguments, files it must write into --out, lines it must print)
RUNS = {
    "01_two_orientations.py": (
        [],
        ["two_orientations.png"],
        [r"SingularityError", r"near gimbal lock\s+rpy"],
    ),
    "02_spline_linear_vs_exact.py": ([], ["spline_linear_vs_exact.png"], [r"jump \|w\| linear"]),
    "03_track_ur5.py": (["--no-serve"], ["scene.html"], [r"result: PASSED"]),
    "04_validate_waypoint_file.py": (["--no-viz"], ["validate/report.json"], [r"exit code 0 \(passed\)"]),
    "05_time_allocation.py": ([], ["time_allocation.png"], [r"measured here: max \|w\| = [\d.]+ <= "]),
    "06_retime.py": (
        [],
        ["retime_before_after.png", "retime_limit_usage.png"],
        [
            r"retimed: 6 s -> [\d.]+ s",
            r"tracked time-optimal: passed True",
            r"tracked jerk-limited: passed True",
        ],
    ),
    "07_export_urdf.py": (
        ["--no-viz"],
        ["export/joint_trajectory.csv", "export/trajectory.mcap", "export/program.script"],
        [r"tracked 3001 ticks: passed True", r"q read back exactly: True", r"376 servoj points"],
    ),
}


def test_every_example_has_a_smoke_run():
    assert SCRIPTS == sorted(RUNS)


@pytest.mark.parametrize("script", SCRIPTS)
def test_example_runs_headless(script, tmp_path):
    extra, files, patterns = RUNS[script]
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / script), "--out", str(tmp_path), *extra],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in files:
        assert (tmp_path / name).stat().st_size > 0, name
    for pattern in patterns:
        assert re.search(pattern, proc.stdout), (pattern, proc.stdout)


@pytest.mark.parametrize("script", SCRIPTS)
def test_example_has_a_one_line_docstring_and_ordered_sections(script):
    source = (EXAMPLES / script).read_text()
    doc = ast.get_docstring(ast.parse(source))
    assert doc is not None and "\n" not in doc.strip(), script
    found = [s for s in SECTIONS if re.search(rf"^\s*# --- {s}\b", source, flags=re.M)]
    positions = [re.search(rf"^\s*# --- {s}\b", source, flags=re.M).start() for s in found]
    assert {"set up", "plan", "show"} <= set(found), found
    assert positions == sorted(positions), found


def test_examples_readme_lists_every_script_with_its_command():
    text = (EXAMPLES / "README.md").read_text()
    for script in SCRIPTS:
        assert f"`python3 examples/{script}" in text, script
    listed = set(re.findall(r"\[`(\d\d_\w+\.py)`\]", text))
    assert listed == set(SCRIPTS)
