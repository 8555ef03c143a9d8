"""``python -m planner`` ends without the interpreter's teardown (planner.cli.exit_now): nothing a
command leaves to the exit is lost - the exit handlers run, buffered output is flushed, the exit code
is kept - and a running non-daemon thread is waited for (the normal exit)."""

from __future__ import annotations

import subprocess
import sys
import textwrap


def _run(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=60)  # fmt: skip


def test_exit_handlers_run_output_is_flushed_and_the_code_kept(tmp_path):
    marker = tmp_path / "handler-ran"
    proc = _run(f"""
        import atexit, sys
        from pathlib import Path
        from planner.cli import exit_now
        atexit.register(lambda: Path({str(marker)!r}).write_text("yes"))
        sys.stdout.write("x" * 100000)  # more than one buffer, the tail still buffered
        sys.stderr.write("last words")
        exit_now(3)
        print("never reached")
    """)
    assert proc.returncode == 3, proc.stderr
    assert proc.stdout == "x" * 100000 and proc.stderr == "last words"
    assert marker.read_text() == "yes"


def test_a_running_non_daemon_thread_is_waited_for(tmp_path):
    done = tmp_path / "thread-done"
    proc = _run(f"""
        import threading, time
        from pathlib import Path
        from planner.cli import exit_now
        def work():
            time.sleep(0.5)
            Path({str(done)!r}).write_text("done")
        threading.Thread(target=work).start()
        exit_now(1)
    """)
    assert proc.returncode == 1, proc.stderr
    assert done.read_text() == "done"


def test_the_command_line_exit_codes_through_python_m_planner(tmp_path):
    bad = subprocess.run([sys.executable, "-m", "planner", "validate", str(tmp_path / "missing.yaml")],
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr.startswith("error: cannot read waypoint file") and "missing.yaml" in bad.stderr
    help_ = subprocess.run([sys.executable, "-m", "planner", "--help"], capture_output=True, text=True,
                           timeout=120)  # fmt: skip
    assert help_.returncode == 0 and help_.stdout.startswith("usage: python -m planner")
