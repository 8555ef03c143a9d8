"""Solver settings are checked by value where the IK is built, for every backend, not only in track()."""

from __future__ import annotations

import pytest

from planner.errors import InputError
from planner.ik import DifferentialIK


@pytest.mark.parametrize("solver", ["box", "osqp", "daqp", "quadprog"])
@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"rho": 0}, r"solver_options\['rho'\] must be a number > 0, got 0"),
        ({"sigma": -1}, r"solver_options\['sigma'\] must be a number > 0, got -1"),
        ({"max_iter": -5}, r"solver_options\['max_iter'\] must be a whole number >= 1, got -5"),
        ({"max_iter": 2.5}, r"solver_options\['max_iter'\] must be a whole number >= 1, got 2.5"),
        ({"eps_abs": "tight"}, r"solver_options\['eps_abs'\] must be a finite number"),
        ({"alpha": 2.0}, r"solver_options\['alpha'\] must be a number > 0 and < 2, got 2.0"),
        ("fast", r"solver_options must be a dict of solver settings, got str"),
    ],
)
def test_bad_setting_values_are_refused_naming_the_setting(ur5, solver, options, match):
    with pytest.raises(InputError, match=match):
        DifferentialIK(ur5, solver=solver, solver_options=options)


def test_the_options_are_copied_not_aliased(ur5):
    options = {"eps_abs": 1e-9}
    ik = DifferentialIK(ur5, solver="osqp", solver_options=options)
    options["eps_abs"] = 1.0
    assert ik.solver_options["eps_abs"] == 1e-9
