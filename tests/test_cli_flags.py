"""Command-line boundaries: every flag and combination checked before the run, --version, help texts,
the program's name, gains and settle time from the command line, --json alone on stdout (even with C
output), and Ctrl-C at any moment of demo --serve (deterministic: SIGINT raised at set points)."""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading

import pytest

from planner.cli import build_parser, main
from planner.cli import demo as demo_cli
from planner.validation import tracking

SMALL = """\
robot: ur5
frame: home_tool
waypoints:
  - time: 0.0
    rpy_deg: [0, 0, 0]
  - time: 0.06
    rpy_deg: [0.1, 0, 0]
"""


@pytest.fixture
def small(tmp_path):
    path = tmp_path / "small.yaml"
    path.write_text(SMALL)
    return path


@pytest.fixture
def no_tracking(monkeypatch):
    """Fail the test if a run starts: the flags must be refused before any tracking."""

    def refuse(*args, **kwargs):
        raise AssertionError("track() ran before the flags were checked")

    monkeypatch.setattr(tracking, "track", refuse)


def test_version_and_program_name(capsys, monkeypatch):
    from planner import __version__

    with pytest.raises(SystemExit) as info:
        main(["--version"], prog="orientation-planner")
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"orientation-planner {__version__}"
    monkeypatch.setattr(sys, "argv", ["/usr/local/bin/orientation-planner", "--help"])
    assert build_parser().prog == "orientation-planner"
    monkeypatch.setattr(sys, "argv", ["/x/planner/__main__.py"])
    assert build_parser().prog == "python -m planner"


def test_python_dash_m_names_itself(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    out = subprocess.run([sys.executable, "-m", "planner", "validate", "--help"], capture_output=True,
                         text=True, env=env, cwd=tmp_path, timeout=120)  # fmt: skip
    assert out.returncode == 0 and out.stdout.startswith("usage: python -m planner validate")


@pytest.mark.parametrize("command", ["demo", "validate"])
def test_help_states_each_default_once_without_markup(command):
    parser = build_parser("prog")
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices[command]
    text = sub.format_help()
    assert "``" not in text and ":func:" not in text and ":mod:" not in text
    formatter = sub._get_formatter()
    for action in sub._actions:
        if action.help:
            helped = formatter._expand_help(action) if action.help else ""
            assert helped.count("default") <= 1, helped


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--dt=1e-300"], r"--dt 1e-300 s over the 0.06 s run makes 6e\+298 ticks, more than the 10000000"),
        (["--rate=1e12"], r"--rate 1e-12 s over the 0.06 s run makes .* ticks, more than"),
        (["--latency=61"], r"--latency 61 ticks is not smaller than the run's 61 ticks"),
        (["--seed=-1"], r"--seed must be a whole number >= 0, got -1"),
        (["--noise=nan"], r"--noise must be finite and >= 0 \[rad\], got nan"),
        (["--settle-time=0.06"], r"--settle-time 0.06 s is not shorter than the 0.06 s run"),
        (["--tol-position-max=inf"], r"--tol-position-max must be finite and >= 0 \[m\], got inf"),
        (["--min-manipulability=-1"], r"--min-manipulability must be finite and >= 0 \[no unit\], got -1"),
        (["--rate=20"], r"--rate gives dt = 0.05 s, and with --orientation-gain 50 1/s, gain \* dt = 2.5 "
                        r"> 1 .* pass --orientation-gain 20 or lower"),
        (["--rate=20", "--orientation-gain=20"], r"--position-gain 50 1/s, gain \* dt = 2.5"),
        (["--orientation-gain=-1"], r"--orientation-gain must be finite and positive \[1/s\], got -1"),
        (["--q0=0,0,0"], r"--q0 must have shape \(6,\) for robot 'ur5'"),
        (["--position=follow"], r"error: --position follow needs waypoint positions; .* has none"),
    ],
)  # fmt: skip
def test_validate_flags_are_checked_before_the_run(capsys, small, tmp_path, no_tracking, argv, match):
    code = main(["validate", str(small), "--out", str(tmp_path / "o"), "--no-plots", *argv])
    err = capsys.readouterr().err
    assert code == 2 and re.search(match, err), err
    assert not (tmp_path / "o").exists()


def out_cases(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "nowhere")
    return [
        (dangling, r"--out .*dangling is a dangling symbolic link"),
        (blocker, r"--out .*a-file exists and is not a folder"),
        (blocker / "sub" / "deeper", r"--out .*: .*a-file is a file, not a folder"),
        (dangling / "sub", r"--out .*: .*dangling is a dangling symbolic link"),
    ]


@pytest.mark.parametrize("command", ["validate", "demo"])
def test_out_folders_that_cannot_be_written_are_refused_before_the_run(capsys, small, tmp_path, no_tracking,
                                                                       command):  # fmt: skip
    for out, match in out_cases(tmp_path):
        head = ["validate", str(small)] if command == "validate" else ["demo", "--waypoints", str(small)]
        assert main([*head, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert re.search(match, err), err


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into any folder")
def test_an_unwritable_out_is_refused(capsys, small, tmp_path, no_tracking):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    assert main(["validate", str(small), "--out", str(locked / "o")]) == 2
    assert "is not writable" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, match",
    [
        (
            ["--fps=1e9"],
            r"--fps 1e\+09 over the 0.06 s run makes 6e\+07 replay frames, more than the 1000000",
        ),
        (["--fps=0"], r"--fps must be finite and positive \[1/s\], got 0.0"),
        (["--dt=1e-12"], r"--dt 1e-12 s over the 0.06 s run makes .* ticks, more than"),
        (["--dt=0.05"], r"--dt gives dt = 0.05 s, and with --orientation-gain 50 1/s"),
        (["--open"], r"--open needs --serve"),
    ],
)
def test_demo_flags_are_checked_before_the_run(capsys, small, tmp_path, no_tracking, argv, match):
    code = main(["demo", "--waypoints", str(small), "--out", str(tmp_path / "o"), *argv])
    err = capsys.readouterr().err
    assert code == 2 and re.search(match, err), err


SLOW = """\
robot: ur5
frame: home_tool
waypoints:
  - {time: 0.0, rpy_deg: [0, 0, 0]}
  - {time: 2.0, rpy_deg: [10, 0, 0]}
  - {time: 4.0, rpy_deg: [10, 10, 0]}
"""


@pytest.mark.parametrize("rate", [20, 10])
def test_rates_below_50_hz_are_reachable_with_lower_gains(capsys, tmp_path, rate):
    path = tmp_path / "slow.yaml"
    path.write_text(SLOW)
    argv = ["validate", str(path), "--out", str(tmp_path / "o"), "--no-plots", "--json", f"--rate={rate}",
            f"--orientation-gain={rate}", f"--position-gain={rate}"]  # fmt: skip
    code = main(argv)
    summary = json.loads(capsys.readouterr().out)
    assert code == 0, summary["reasons"]
    assert summary["dt"] == pytest.approx(1.0 / rate)
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["passed"] and report["tolerances"]["settle_time"] == 0.0


def test_settle_time_from_the_command_line_reaches_the_verdict(capsys, small, tmp_path):
    assert (
        main(["validate", str(small), "--out", str(tmp_path), "--no-plots", "--json", "--settle-time=0.01"])
        == 0
    )
    assert json.loads(capsys.readouterr().out)["tolerances"]["settle_time"] == 0.01


def test_json_stdout_stays_clean_when_c_code_prints(capfd, small, tmp_path, monkeypatch):
    real_track = tracking.track
    libc = ctypes.CDLL(None)

    def chatty(*args, **kwargs):
        print("python chatter")
        os.write(1, b"fd chatter\n")
        libc.printf(b"C chatter, buffered\n")  # no flush: libc keeps it until the redirection ends
        return real_track(*args, **kwargs)

    monkeypatch.setattr(tracking, "track", chatty)
    code = main(["validate", str(small), "--out", str(tmp_path), "--no-plots", "--json"])
    out, err = capfd.readouterr()
    assert code == 0
    assert out.startswith("{"), (out[:300], err[-300:])
    assert json.loads(out)["passed"] is True  # stdout is the JSON and nothing else
    for line in ("python chatter", "fd chatter", "C chatter, buffered"):
        assert line in err and line not in out


def test_a_wrong_q0_is_blamed_on_the_start(capsys, small, tmp_path):
    q0 = "--q0=0.3,-1.5708,1.5708,-1.5708,-1.5708,0"
    code = main(["validate", str(small), "--out", str(tmp_path), "--no-plots", q0])
    out = capsys.readouterr().out
    assert code == 1
    assert "the run started off the reference by" in out and "the given q0" in out
    assert "the reference asks for more" not in out


# ----------------------------------------------------------------------------- Ctrl-C of demo --serve


class FakeScene:
    url = "http://127.0.0.1:1/static/"

    def __init__(self):
        self.opened = 0

    def open(self):
        self.opened += 1


@pytest.mark.parametrize("moment", ["before", "during", "after"])
def test_sigint_at_any_moment_of_serving_ends_the_wait(moment):
    """SIGINT raised in-process at a set moment: before the "serving" line, inside its print, right
    after it. Each returns normally (no KeyboardInterrupt), so the server is stopped by the caller."""
    stop = threading.Event()
    scene = FakeScene()
    lines = []

    def announce(text, **kwargs):
        if moment == "during":
            signal.raise_signal(signal.SIGINT)
        lines.append(text)
        if moment == "after":
            signal.raise_signal(signal.SIGINT)

    before = signal.getsignal(signal.SIGINT)  # the default handler, or SIG_IGN under a background shell
    with demo_cli._sigint_sets(stop):
        if moment == "before":
            signal.raise_signal(signal.SIGINT)
        demo_cli.serve_until_interrupted(scene, stop, open_browser=True, announce=announce)
    assert stop.is_set() and scene.opened == 1 and lines[0].startswith("serving the live scene at")
    assert signal.getsignal(signal.SIGINT) is before  # restored, whatever it was


@pytest.mark.parametrize("marker", ["wrote:", "serving the live scene"])
def test_demo_serve_exits_0_and_stops_its_server_on_sigint_at_a_set_point(
    capsys, small, tmp_path, monkeypatch, marker
):
    """The whole demo --serve in process, SIGINT raised the moment a given line is printed."""
    real_print = print
    urls = []

    def print_and_interrupt(*args, **kwargs):
        real_print(*args, **kwargs)
        text = " ".join(map(str, args))
        found = re.search(r"(http://127\.0\.0\.1:\d+)/static/", text)
        if found:
            urls.append(found.group(1))
        if text.startswith(marker):
            signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(demo_cli, "print", print_and_interrupt, raising=False)
    expired = threading.Event()  # a watchdog: fail, not hang, if the set point is never reached

    def expire():
        expired.set()
        os.kill(os.getpid(), signal.SIGINT)

    watchdog = threading.Timer(120.0, expire)
    watchdog.start()
    try:
        code = main(["demo", "--waypoints", str(small), "--out", str(tmp_path), "--serve"])
    finally:
        watchdog.cancel()
    assert not expired.is_set(), f"SIGINT at {marker!r} was never raised"
    assert code == 0, capsys.readouterr()
    assert (tmp_path / "scene.html").is_file() and (tmp_path / "report.json").is_file()
    assert urls, "the serving line was not printed"
    port = int(urls[-1].rsplit(":", 1)[1])
    with pytest.raises(OSError):  # the server is gone
        socket.create_connection(("127.0.0.1", port), timeout=1).close()


def test_the_parser_is_built_without_the_solver_stack():
    """Every command's parser reads its defaults from light modules (planner.ik.settings,
    planner.collision.settings): building it imports no numba, scipy, Pinocchio, Meshcat or matplotlib,
    so a command's work starts at once (the demo loads its robot first and tells the plot worker)."""
    import subprocess
    import sys

    code = ("import sys; from planner.cli import build_parser; build_parser(); "
            "print(sorted(m for m in ('numba', 'scipy', 'pinocchio', 'meshcat', 'matplotlib', 'coal') "
            "if m in sys.modules))")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
