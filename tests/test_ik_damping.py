"""The QP's regularization terms are in the Hessian exactly as documented (``P += lambda I`` with
``lambda = damping + lm_damping (|e_o|^2 + |e_p|^2) + ...``): each term's share is isolated by
building the same tick twice with only that gain changed, so a dropped term cannot hide under a
tracking tolerance."""

from __future__ import annotations

from types import SimpleNamespace as NS

import numpy as np
import pinocchio as pin
import pytest

from planner.ik import DifferentialIK


def _tick(ur5, angle):
    """A tick at home whose reference is ``angle`` [rad] away from the tool attitude (about x)."""
    ik = DifferentialIK(ur5, position="free")
    R, _ = ik.tool_pose(ur5.q_home)
    R_ref = R @ pin.exp3(np.array([angle, 0.0, 0.0]))
    return NS(rotation=R_ref, angular_velocity=np.zeros(3))


def _hessian(ur5, sample, **gains):
    ik = DifferentialIK(ur5, position="free", **gains)
    return ik.build(ur5.q_home, np.zeros(ur5.model.nv), sample, 0.001).P


@pytest.mark.parametrize("damping", [1e-8, 1e-4, 0.3])
def test_constant_damping_adds_exactly_damping_times_identity(ur5, damping):
    sample = _tick(ur5, 0.0)
    P0 = _hessian(ur5, sample, damping=0.0, lm_damping=0.0)
    P1 = _hessian(ur5, sample, damping=damping, lm_damping=0.0)
    np.testing.assert_allclose(P1 - P0, damping * np.eye(ur5.model.nv), rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("angle", [1e-3, 0.05, 0.4])
def test_levenberg_marquardt_damping_scales_with_the_squared_error(ur5, angle):
    sample = _tick(ur5, angle)
    lm = 0.02
    P0 = _hessian(ur5, sample, lm_damping=0.0)
    P1 = _hessian(ur5, sample, lm_damping=lm)
    np.testing.assert_allclose(P1 - P0, lm * angle**2 * np.eye(ur5.model.nv), rtol=1e-7, atol=1e-16)


def test_singularity_damping_is_zero_far_from_a_singularity(ur5):
    sample = _tick(ur5, 0.1)
    P0 = _hessian(ur5, sample, singularity_damping=0.0)
    P1 = _hessian(ur5, sample, singularity_damping=0.5)  # home: manipulability 0.1 > threshold 0.01
    np.testing.assert_array_equal(P1, P0)
