"""The peers a benchmark compares against, checked before it starts: they come with the ``[bench]``
extra (``pip install -e ".[bench]"``), so a missing one is named with that command, not met half-way
through the run as an ``ImportError``."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path


def require(*modules: str) -> None:
    """Exit (status 2) naming the ``modules`` that are not installed, and the command that installs them."""
    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        script = Path(sys.argv[0]).name or "the benchmark"
        sys.stderr.write(f"{script}: needs {', '.join(missing)} (not installed here), from the [bench] "
                         f"extra: pip install -e \".[bench]\"\n")  # fmt: skip
        raise SystemExit(2)
