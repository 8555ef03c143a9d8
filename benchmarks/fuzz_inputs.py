"""Fuzz the boundaries: generated waypoint files and command-line argument vectors, seeded.

Every case must end in a result or a :class:`~planner.errors.PlannerError` (the CLI: exit code 0, 1 or
2, or argparse's own exit 2 for a usage error, 0 for --help/--version); anything else is a finding,
printed with the input that caused it: a raw exception, a refusal that took more than 5 s, or a case
still running after 60 s (stopped: a hang). Accepted runs that take longer than 5 s (real tracking and
report writing, on a loaded machine) are listed apart.

    python benchmarks/fuzz_inputs.py --files 3000 --argv 1000 --seed 0

A small seeded slice of it runs in the test suite (tests/test_fuzz.py).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import random
import signal
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

HANG_SECONDS = 5.0  # a refusal (or a raw error) later than this is a finding
DEADLINE_SECONDS = 60.0  # a case still running after this is stopped and is a finding (a hang)

VALID_YAML = [
    """\
version: 1
method: exact
frame: world
waypoints:
  - time: 0.0
    rpy_deg: [180, 0, 0]
  - time: 1.0
    quaternion: [1, 0, 0, 0]
  - time: 2.5
    rotvec: [3.0, 0.1, 0.2]
""",
    """\
frame: home_tool
robot: ur5
start_velocity: natural
end_velocity: [0, 0, 0]
waypoints:
  - time: 0
    rpy_deg: [0, 0, 0]
    position: [0, 0, 0]
  - time: 0.5
    matrix: [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    position: [0.01, 0, 0.02]
""",
    """\
max_angular_velocity: 1.0
max_angular_acceleration: 2.0
dwell: 0.25
waypoints:
  - rotvec: [0, 0, 0]
  - quaternion_wxyz: [0.7071, 0.7071, 0, 0]
  - rpy: [0.1, 0.2, 0.3]
""",
]

TOKENS = [
    "010", "1:30", "0x1f", "0b11", "0o7", "1_000", "yes", "no", "on", "off", "y", "~", "null", ".nan",
    ".inf", "-.inf", "1e400", "-1e400", "9" * 400, "9" * 5000, "1e-300", "-0", "1e15", "1e16", "2e12",
    "1e-10", "!!float abc", "!!int 3", "!!binary aGk=", "!!python/object:os.system", "!!set {a}",
    "'text'", '"0.5"', "[]", "{}", "[1, 2]", "[1, 2, 3, 4, 5]", "[[1, 2, 3]]", "2020-01-01",
    "2020-01-01T00:00:00Z", "&a x", "*a", "*undefined", "<<: {a: 1}", "?", "-", ":", "|", ">", "#",
    "%YAML 1.1", "---", "...", "\t", "\x00", "\x07", "\x85", "\u2028", "\ufeff", "é", "1e308", "-1e308",
    "1.7976931348623157e308", "5e-324", "3.141592653589793", "1000000", "1e6", "1e7", "exact", "linear",
    "world", "home_tool", "natural", "[0, 0, 0]", "[1e300, 1e300, 1e300]", "[0, 0, 1e6]",
]  # fmt: skip

JSON_VALUES: list[Any] = [
    None, True, False, 0, -1, 1e308, -1e308, 1e-320, 10**30, "x", "", [], {}, [1, 2, 3], [[1]],
    [0, 0, 0, 0], [1e300, 1e300, 1e300], {"a": 1}, "natural", "exact", 1e15, 2e15, 0.5, 1e-10,
]  # fmt: skip


@dataclass
class Stats:
    """What a fuzz run did: case counts by outcome, the slowest case, and the findings."""

    cases: int = 0
    ok: int = 0
    refused: int = 0
    slow_runs: list[str] = field(default_factory=list)  # accepted, but over HANG_SECONDS (real work)
    slowest: float = 0.0
    slowest_case: str = ""
    findings: list[str] = field(default_factory=list)
    kinds: dict[str, int] = field(default_factory=dict)


class _Hang(BaseException):
    pass


@contextlib.contextmanager
def _deadline(seconds: float) -> Iterator[None]:
    def fire(signum: int, frame: Any) -> None:
        raise _Hang()

    previous = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _run_case(stats: Stats, label: str, call: Callable[[], Any], accept: Callable[[Any], bool]) -> None:
    """Run one case under the deadline; record a raw exception, a hang or an unexpected result."""
    from planner.errors import PlannerError

    stats.cases += 1
    start = time.perf_counter()
    refused = False
    try:
        with _deadline(DEADLINE_SECONDS):
            out = call()
        if accept(out):
            stats.ok += 1
        else:
            stats.findings.append(f"{label}: unexpected result {out!r}")
        refused = out == 2  # the CLI's exit code for bad input
        if isinstance(out, int):
            stats.kinds[f"exit {out}"] = stats.kinds.get(f"exit {out}", 0) + 1
    except PlannerError as exc:
        stats.refused += 1
        refused = True
        kind = type(exc).__name__
        stats.kinds[kind] = stats.kinds.get(kind, 0) + 1
    except _Hang:
        stats.findings.append(f"{label}: no answer within {DEADLINE_SECONDS:g} s")
    except SystemExit as exc:  # argparse: usage error (2), --help/--version (0)
        refused = True
        if exc.code in (0, 2):
            stats.refused += 1
        else:
            stats.findings.append(f"{label}: SystemExit {exc.code}")
    except Exception:
        stats.findings.append(f"{label}: raw exception\n{traceback.format_exc(limit=4)}")
    elapsed = time.perf_counter() - start
    if elapsed > HANG_SECONDS:
        if refused:
            stats.findings.append(f"{label}: refused only after {elapsed:.1f} s")
        else:
            stats.slow_runs.append(f"{elapsed:.1f} s: {label[:160]}")
    if elapsed > stats.slowest:
        stats.slowest, stats.slowest_case = elapsed, label


# ------------------------------------------------------------------------------------------ files


def mutate_yaml(rng: random.Random) -> str:
    """A valid document with a few random edits: tokens replaced or inserted, lines dropped, repeated
    or cut, nesting and aliases grown."""
    lines = rng.choice(VALID_YAML).splitlines()
    for _ in range(rng.randint(1, 4)):
        op = rng.random()
        i = rng.randrange(len(lines))
        if op < 0.45:  # replace a value
            head, sep, _tail = lines[i].partition(": ")
            lines[i] = f"{head}: {rng.choice(TOKENS)}" if sep else f"{lines[i]} {rng.choice(TOKENS)}"
        elif op < 0.6:
            del lines[i]
            if not lines:
                lines = ["waypoints:"]
        elif op < 0.7:
            lines.insert(i, lines[i])
        elif op < 0.8:
            cut = rng.randrange(len(lines[i]) + 1)
            lines[i] = lines[i][:cut] + rng.choice(TOKENS) + lines[i][cut:]
        elif op < 0.9:
            lines.append(f"x{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9 if i else ["1"] * 9) + "]")
        else:
            depth = rng.choice([5, 40, 2000])
            lines.append("deep: " + "[" * depth + "]" * depth)
    return "\n".join(lines) + rng.choice(["\n", "", "\n\n"])


def mutate_json(rng: random.Random) -> str:
    """A valid document's JSON with a value replaced, or its text cut or spliced."""
    from planner.io.waypoints import parse_waypoints

    data = parse_waypoints(rng.choice(VALID_YAML)).to_dict()
    node: Any = data
    path: list[Any] = []
    while isinstance(node, (dict, list)) and node and rng.random() < 0.7:
        key = rng.choice(list(node)) if isinstance(node, dict) else rng.randrange(len(node))
        path.append(key)
        node = node[key]
    if path:
        parent = data
        for key in path[:-1]:
            parent = parent[key]
        parent[path[-1]] = rng.choice(JSON_VALUES)
    text = json.dumps(data)
    op = rng.random()
    if op < 0.15:
        text = text[: rng.randrange(len(text))]
    elif op < 0.3:
        i = rng.randrange(len(text))
        text = (
            text[:i]
            + rng.choice(["NaN", "Infinity", "9" * 500, "[" * 3000, '"\x00"', "\x01", "}", ","])
            + text[i:]
        )
    elif op < 0.35:
        text = text.replace('"time"', '"time": 1, "time"', 1)
    return text


def random_bytes(rng: random.Random) -> bytes:
    """Raw bytes: invalid UTF-8, NUL, a BOM, or a valid document with a stray byte."""
    base = rng.choice(VALID_YAML).encode()
    i = rng.randrange(len(base))
    junk = rng.choice(
        [b"\xff", b"\xfe\xff", b"\x00", b"\xc3", b"\xef\xbb\xbf", bytes(rng.randrange(256) for _ in range(8))]
    )
    return base[:i] + junk + base[i:]


def special_paths(folder: Path) -> list[Path]:
    """Paths that are not ordinary files: a device, a FIFO, a folder, a symlink loop, a huge file."""
    from planner.io.safeload import MAX_FILE_BYTES

    fifo = folder / "fifo.yaml"
    if not fifo.exists():
        os.mkfifo(fifo)
    loop = folder / "loop.yaml"
    if not loop.is_symlink():
        loop.symlink_to(loop)
    big = folder / "big.yaml"
    with open(big, "wb") as fh:
        fh.truncate(MAX_FILE_BYTES + 1)
    dangling = folder / "dangling.yaml"
    if not dangling.is_symlink():
        dangling.symlink_to(folder / "nowhere")
    return [Path("/dev/zero"), Path("/dev/null"), fifo, folder, loop, big, dangling, folder / "missing.json"]


def fuzz_files(n: int, seed: int, folder: Path) -> Stats:
    """``n`` generated files (YAML, JSON, raw bytes and special paths), each loaded and, when it loads,
    planned (the errors found after parsing count too)."""
    from planner.io.waypoints import load_waypoints

    rng = random.Random(seed)
    stats = Stats()
    specials = special_paths(folder)

    def load_and_plan(path: Path) -> Any:
        w = load_waypoints(path)
        if w.frame == "home_tool":
            return w.to_trajectory(base_rotation=[[1, 0, 0], [0, 1, 0], [0, 0, 1]],
                                   base_position=[0, 0, 0] if w.has_position else None)  # fmt: skip
        return w.to_trajectory()

    for k in range(n):
        r = rng.random()
        if r < 0.5:
            path, data = folder / f"case{k % 7}.yaml", mutate_yaml(rng).encode("utf-8", "surrogatepass")
        elif r < 0.85:
            path, data = folder / f"case{k % 7}.json", mutate_json(rng).encode("utf-8", "surrogatepass")
        elif r < 0.97:
            path, data = folder / f"case{k % 7}.yaml", random_bytes(rng)
        else:
            path, data = rng.choice(specials), None
        if data is not None:
            path.write_bytes(data)
        label = f"file case {k} ({path.name}): {data[:300]!r}" if data is not None else f"path {path}"
        _run_case(stats, label, lambda path=path: load_and_plan(path), lambda out: out is not None)
    return stats


# ------------------------------------------------------------------------------------ argument vectors

SMALL = """\
robot: ur5
frame: home_tool
waypoints:
  - time: 0.0
    rpy_deg: [0, 0, 0]
  - time: 0.06
    rpy_deg: [0.1, 0, 0]
"""

NUMBERS = ["0", "-1", "1", "0.5", "1e-300", "1e300", "nan", "inf", "-inf", "abc", "", "0.001", "0.002",
           "0.01", "0.05", "1e-9", "5", "-0", "1" + "0" * 400, "3", "100", "20", "49", "51"]  # fmt: skip
FLAGS = {
    "--dt": NUMBERS, "--rate": NUMBERS, "--latency": NUMBERS, "--noise": NUMBERS, "--seed": NUMBERS,
    "--q0": ["0,0,0", "1,2,x", "-7,-1.2,1.6,-1.97,-1.57,0", "0,-1.2,1.6,-1.97,-1.57,0", "nan,0,0,0,0,0", ""],
    "--solver": ["osqp", "daqp", "quadprog", "cplex", ""], "--robot": ["ur5", "ur3", "panda", ""],
    "--position": ["auto", "hold", "follow", "free", "x"], "--tol-orientation-rms": NUMBERS,
    "--tol-orientation-max": NUMBERS, "--tol-position-max": NUMBERS, "--min-manipulability": NUMBERS,
    "--settle-time": NUMBERS, "--orientation-gain": NUMBERS, "--position-gain": NUMBERS,
}  # fmt: skip
SWITCHES = ["--json", "--quiet", "--scene", "--help", "--version", "--bogus"]


def out_paths(folder: Path) -> list[Path]:
    """``--out`` values: fresh, a file, under a file, a dangling symlink, an existing report folder."""
    blocker = folder / "a-file"
    blocker.write_text("x")
    dangling = folder / "dangling-out"
    if not dangling.is_symlink():
        dangling.symlink_to(folder / "nowhere-out")
    return [folder / "out", blocker, blocker / "sub", dangling, folder / "out" / "nested"]


def make_argv(rng: random.Random, small: Path, outs: list[Path]) -> list[str]:
    argv = ["validate", str(small)] if rng.random() < 0.97 else ["demo", "--waypoints", str(small)]
    argv += ["--out", str(rng.choice(outs))]
    for _ in range(rng.randint(0, 4)):
        flag = rng.choice(list(FLAGS))
        if argv[0] == "demo" and flag not in (
            "--dt",
            "--solver",
            "--robot",
            "--orientation-gain",
            "--position-gain",
        ):
            flag = rng.choice(["--dt", "--fps"])
        value = rng.choice(FLAGS.get(flag, NUMBERS))
        argv.append(f"{flag}={value}")
    if rng.random() < 0.05:
        argv.append(rng.choice(SWITCHES))
    if argv[0] == "validate" and rng.random() < 0.99:
        argv.append("--no-plots")  # the plots cost seconds under load; a few runs keep them
    if argv[0] == "demo" and not any(a.startswith("--dt") for a in argv):
        argv.append("--dt=0.002")
    return argv


def fuzz_argv(n: int, seed: int, folder: Path) -> Stats:
    """``n`` generated argument vectors for ``validate`` (and a few for ``demo``), run in process."""
    from planner.cli import main

    rng = random.Random(seed)
    stats = Stats()
    small = folder / "small.yaml"
    small.write_text(SMALL)
    outs = out_paths(folder)
    for k in range(n):
        argv = make_argv(rng, small, outs)
        sink = io.StringIO()
        with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
            _run_case(
                stats, f"argv {k}: {argv}", lambda argv=argv: main(argv), lambda code: code in (0, 1, 2)
            )
    return stats


# ----------------------------------------------------------------------------------------------- main


def report(name: str, stats: Stats, seconds: float) -> str:
    return (f"{name}: {stats.cases} cases in {seconds:.1f} s: {stats.ok} accepted, {stats.refused} refused "
            f"with a PlannerError or usage error, {len(stats.findings)} findings (raw exceptions or hangs); "
            f"slowest {stats.slowest:.2f} s ({stats.slowest_case[:80]})")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--files", type=int, default=3000, help="generated waypoint files")
    parser.add_argument("--argv", type=int, default=1000, help="generated argument vectors")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")
    findings = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name, run, n in (("files", fuzz_files, args.files), ("argv", fuzz_argv, args.argv)):
            folder = Path(tmp) / name
            folder.mkdir()
            start = time.perf_counter()
            stats = run(n, args.seed, folder)
            print(report(name, stats, time.perf_counter() - start))
            print(f"  refusals by type: {dict(sorted(stats.kinds.items()))}")
            for slow in stats.slow_runs[:5]:
                print(f"  accepted run over {HANG_SECONDS:g} s (tracking and writing the report): {slow}")
            for finding in stats.findings[:20]:
                print("  FINDING", finding)
            findings += len(stats.findings)
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
