"""The README's front door: its short tour runs as written, and its commands are the ones CI runs."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()


def _block_after(heading: str) -> str:
    section = README.split(heading, 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_tour_runs_and_passes(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    exec(compile(_block_after("## A short tour"), "README tour", "exec"), {})
    out = capsys.readouterr().out
    assert out.startswith("passed: True | max attitude error [rad]:")
    assert float(out.split(":")[-1]) < 1e-3
    for name in ("report.json", "timeseries.npz", "orientation_error.png", "scene.html"):
        assert (tmp_path / "tour-report" / name).is_file(), name


def test_ci_runs_the_readme_commands_verbatim():
    blocks = re.findall(r"```bash\n(.*?)```", README, re.S)
    main_job, tests = blocks[0].strip(), blocks[1].strip()
    ci = (REPO / ".ci" / "run").read_text()
    assert tests in ci.splitlines()
    assert main_job.split("&& ")[-1] in ci.splitlines()  # CI installs first, then runs the main job


def test_layout_table_is_one_table_naming_every_subpackage():
    # a blank line inside the table used to cut it after `planner/retiming/`: the rows below it
    # (collision, validation, io, viz, cli, sweep, ...) rendered as loose text, not as the table
    layout = README.split("## Layout", 1)[1].lstrip("\n")
    table = layout.split("\n\n", 1)[0].splitlines()
    assert all(line.startswith("|") for line in table), table
    rows = "\n".join(table)
    for init in sorted((REPO / "planner").glob("*/__init__.py")):
        assert f"`planner/{init.parent.name}/`" in rows, init.parent.name
    for folder in ("robots/", "tests/", "benchmarks/", "examples/"):
        assert f"`{folder}`" in rows, folder
