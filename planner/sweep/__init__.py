"""Validation sweeps: thousands of tracking runs over a grid of options, on this machine or on Dask.

``planner.sweep(spec, out, ...)`` (this module is callable: it runs :func:`run_sweep`) and
``python -m planner sweep SPEC.yaml --out DIR``. The parts, one concept per module:

- :mod:`~planner.sweep.spec`: the spec file, validated (:func:`load_sweep_spec`);
- :mod:`~planner.sweep.grid`: the product of the grid, content hashes, random attitude paths;
- :mod:`~planner.sweep.run`: :func:`run_one`, one run to one row (every option is wired there);
- :mod:`~planner.sweep.engines`: serial, local process pool (default), Dask (the ``[dask]`` extra);
- :mod:`~planner.sweep.table`: ``results.parquet``, streamed in batches, resumed by hash (pyarrow, the
  ``[sweep]`` extra);
- :mod:`~planner.sweep.summary`: ``summary.html``;
- :mod:`~planner.sweep.driver`: :func:`run_sweep`, tying them together.
"""

from __future__ import annotations

import sys
import types
from typing import Any

from planner.sweep.driver import SweepResult, run_sweep
from planner.sweep.grid import RunConfig, expand, random_waypoints
from planner.sweep.run import run_one
from planner.sweep.spec import SweepSpec, SweepSpecError, load_sweep_spec, parse_sweep_spec

__all__ = ["RunConfig", "SweepResult", "SweepSpec", "SweepSpecError", "expand", "load_sweep_spec",
           "parse_sweep_spec", "random_waypoints", "run_one", "run_sweep"]  # fmt: skip


class _CallableModule(types.ModuleType):
    """``planner.sweep`` is both this package and the function :func:`run_sweep`."""

    def __call__(self, spec: Any, out: Any = "sweep-out", **options: Any) -> SweepResult:
        return run_sweep(spec, out, **options)


sys.modules[__name__].__class__ = _CallableModule
