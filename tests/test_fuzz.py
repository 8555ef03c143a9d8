"""A small seeded slice of benchmarks/fuzz_inputs.py: generated waypoint files and argument vectors end
in a result or a PlannerError (exit code 0/1/2), never a raw exception or a hang."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

FUZZ = Path(__file__).resolve().parents[1] / "benchmarks" / "fuzz_inputs.py"


@pytest.fixture(scope="module")
def fuzz():
    spec = importlib.util.spec_from_file_location("fuzz_inputs", FUZZ)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("seed", [0, 1])
def test_generated_files_never_escape_as_raw_errors(fuzz, tmp_path, seed):
    stats = fuzz.fuzz_files(150, seed, tmp_path)
    assert stats.cases == 150 and not stats.findings, "\n".join(stats.findings)
    assert stats.ok > 0 and stats.refused > 0  # the generator reaches both sides of the boundary


def test_generated_argument_vectors_never_escape_as_raw_errors(fuzz, tmp_path):
    stats = fuzz.fuzz_argv(25, 0, tmp_path)
    assert stats.cases == 25 and not stats.findings, "\n".join(stats.findings)
    assert stats.kinds.get("exit 2", 0) > 0
