"""Value checks of the QP solver settings (``solver_options``), the same for every backend.

Names are each backend's to check (:mod:`planner.ik.backends` lists OSQP's and DAQP's); here the values:
bools, text or finite numbers, and the known settings in range.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planner.checks import check_real
from planner.errors import InputError

__all__ = ["check_solver_options"]


# value rules of the QP settings that any backend may take (OSQP, DAQP, qpsolvers' keywords), by name:
# (kind, lower bound, lower bound included); other names get the generic rule (a bool, text or a finite
# number) and the backend's own name check
_SETTING_RULES: dict[str, tuple[str, float, bool]] = {
    **{k: ("real", 0.0, False) for k in ("rho", "sigma", "pivot_tol", "rho_soft", "delta")},
    **{k: ("real", 0.0, True) for k in ("eps_abs", "eps_rel", "eps_prim_inf", "eps_dual_inf", "time_limit",
                                         "primal_tol", "dual_tol", "zero_tol", "progress_tol", "eps",
                                         "abstol", "reltol", "feastol", "tol")},
    **{k: ("int", 1.0, True) for k in ("max_iter", "maxiter", "iter_limit", "cycle_tol",
                                       "polish_refine_iter")},
    **{k: ("int", 0.0, True) for k in ("scaling", "check_termination", "adaptive_rho_interval")},
    "alpha": ("real", 0.0, False),
}  # fmt: skip


def check_solver_options(options: Any) -> dict[str, Any]:
    """``solver_options`` checked by value for every backend: a dict of text keys whose values are bools,
    text or finite numbers, with the known settings in range (``rho``, ``sigma`` > 0, ``max_iter`` a
    whole number >= 1, tolerances >= 0, ``alpha`` in (0, 2)). Names are the backend's to check."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise InputError(
            f"solver_options must be a dict of solver settings, got {type(options).__name__}",
            item="solver_options",
        )
    for key, value in options.items():
        item = f"solver_options[{key!r}]"
        if not isinstance(key, str):
            raise InputError(f"solver_options keys must be setting names (text), got {key!r}", item=item)
        if key not in _SETTING_RULES and isinstance(value, (bool, np.bool_, str)):
            continue
        x = check_real(
            value, item, "a finite number" if key in _SETTING_RULES else "a bool, text or a finite number"
        )
        kind, low, closed = _SETTING_RULES.get(key, ("real", -math.inf, True))
        ok = (x >= low if closed else x > low) and (kind != "int" or x == int(x))
        if key == "alpha":
            ok = ok and x < 2.0
        if not ok:
            want = "a whole number" if kind == "int" else "a number"
            bound = f"{'>=' if closed else '>'} {low:g}" + (" and < 2" if key == "alpha" else "")
            raise InputError(f"{item} must be {want} {bound}, got {value!r}", item=item)
    return dict(options)
