"""Mutation testing of one part of the package with mutmut, in bounded time.

    python tools/mutation.py verdict            # planner/validation/result.py against its tests
    python tools/mutation.py files sampling ik  # several targets, one after the other
    python tools/mutation.py verdict --workers 2 --keep /tmp/mut

Each target names the module to mutate and the tests that guard it. The repository's tracked files
are copied to a scratch folder (``--keep`` to choose it), ``[tool.mutmut]`` of the copy's
``pyproject.toml`` is set to the target, and ``mutmut run`` runs there, so the work tree is never
touched and each target runs only its own tests. Printed per target: the counts by outcome and every
surviving mutant's name (``mutmut show NAME`` in the scratch folder shows its diff). Exit code 0
when no mutant survived, 1 otherwise.

mutmut does not mutate decorated functions: the numba kernels (``@njit``) are outside its reach.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: target -> (modules to mutate, tests that run against each mutant)
TARGETS: dict[str, tuple[list[str], list[str]]] = {
    "verdict": (
        ["planner/validation/result.py"],
        ["tests/test_verdict.py", "tests/test_result_integrity.py", "tests/test_report.py"],
    ),
    "files": (["planner/io/files.py"], ["tests/test_files_atomic.py", "tests/test_files.py"]),
    "sampling": (
        ["planner/trajectories/orientation.py"],
        ["tests/test_sampling_segments.py", "tests/test_orientation.py"],
    ),
    "ik": (
        ["planner/ik/solver.py", "planner/ik/tasks.py", "planner/ik/limits.py"],
        ["tests/test_ik.py", "tests/test_ik_damping.py", "tests/test_ik_tasks.py", "tests/test_ik_limits.py"],
    ),
}


def _config(modules: list[str], tests: list[str]) -> str:
    q = ", ".join
    return (
        "[tool.mutmut]\n"
        'source_paths = ["planner"]\n'
        f"only_mutate = [{q(repr(m).replace(chr(39), chr(34)) for m in modules)}]\n"
        'also_copy = ["robots", "README.md", "examples"]\n'
        'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q"]\n'
        f"pytest_add_cli_args_test_selection = [{q(repr(t).replace(chr(39), chr(34)) for t in tests)}]\n"
    )


def _copy_repo(dest: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout.split()  # fmt: skip
    for name in files:
        src = ROOT / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def run_target(name: str, scratch: Path, workers: int) -> int:
    modules, tests = TARGETS[name]
    work = scratch / name
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    _copy_repo(work)
    py = work / "pyproject.toml"
    text = re.sub(r"\n\[tool\.mutmut\]\n.*?(?=\n\[|\Z)", "\n", py.read_text(), flags=re.S)
    py.write_text(text.rstrip("\n") + "\n\n" + _config(modules, tests))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    print(f"== {name}: mutating {', '.join(modules)} against {', '.join(tests)} (in {work})", flush=True)
    subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", str(workers)], cwd=work,
                   env=env, stdout=subprocess.DEVNULL, check=False)  # fmt: skip
    out = subprocess.run([sys.executable, "-m", "mutmut", "results", "--all", "true"], cwd=work, env=env,
                         capture_output=True, text=True, check=False).stdout  # fmt: skip
    counts: dict[str, int] = {}
    survivors = []
    for line in out.splitlines():
        if ":" not in line:
            continue
        mutant, status = (x.strip() for x in line.rsplit(":", 1))
        counts[status] = counts.get(status, 0) + 1
        if status == "survived":
            survivors.append(mutant)
    total = sum(counts.values())
    killed = counts.get("killed", 0)
    print(f"{name}: {total} mutants: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())))
    if total:
        print(f"{name}: score {killed / total:.1%} killed")
    for s in survivors:
        print(f"  survived: {s}")
    return 1 if survivors else 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("targets", nargs="+", choices=sorted(TARGETS))
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="mutants run at once")
    p.add_argument("--keep", type=Path, default=None, help="scratch folder (default: a temporary one)")
    args = p.parse_args()
    scratch = args.keep or Path(tempfile.mkdtemp(prefix="planner-mutation-"))
    status = 0
    for name in args.targets:
        status |= run_target(name, scratch, args.workers)
    return status


if __name__ == "__main__":
    sys.exit(main())
