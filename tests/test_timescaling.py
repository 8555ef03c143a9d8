"""Time scalings: end conditions, peaks against dense sampling, and the closed-form minimum duration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.errors import InputError, LimitError
from planner.trajectories.timescaling import CUBIC, LINEAR, QUINTIC, get_time_scaling

TAU = np.linspace(0.0, 1.0, 200_001)


@pytest.mark.parametrize("scaling", [CUBIC, QUINTIC, LINEAR], ids=lambda s: s.name)
def test_ends_and_peaks(scaling):
    s, ds, dds = scaling.evaluate(TAU)
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.0, abs=1e-15)
    assert np.all(np.diff(s) >= 0.0), "monotone"
    assert np.abs(ds).max() == pytest.approx(scaling.peak_velocity, rel=1e-9)
    assert np.abs(dds).max() == pytest.approx(scaling.peak_acceleration, rel=1e-6, abs=1e-12)


@pytest.mark.parametrize("scaling", [CUBIC, QUINTIC], ids=lambda s: s.name)
def test_rest_to_rest(scaling):
    _, ds, dds = scaling.evaluate(np.array([0.0, 1.0]))
    np.testing.assert_allclose(ds, 0.0, atol=1e-15)
    if scaling is QUINTIC:
        np.testing.assert_allclose(dds, 0.0, atol=1e-12)


@pytest.mark.parametrize("scaling", [CUBIC, QUINTIC], ids=lambda s: s.name)
def test_derivatives_match_finite_differences(scaling):
    tau = np.linspace(0.05, 0.95, 37)
    h = 1e-6
    s_p, ds_p, _ = scaling.evaluate(tau + h)
    s_m, ds_m, _ = scaling.evaluate(tau - h)
    _, ds, dds = scaling.evaluate(tau)
    np.testing.assert_allclose((s_p - s_m) / (2 * h), ds, atol=1e-8)
    np.testing.assert_allclose((ds_p - ds_m) / (2 * h), dds, atol=1e-6)


@pytest.mark.parametrize("scaling", [CUBIC, QUINTIC], ids=lambda s: s.name)
@pytest.mark.parametrize(("angle", "w", "a"), [(1.0, 1.0, 1.0), (0.2, 2.0, 50.0), (3.1, 0.5, 0.2)])
def test_min_duration_meets_the_binding_limit(scaling, angle, w, a):
    T = scaling.min_duration(angle, w, a)
    _, ds, dds = scaling.evaluate(TAU)
    peak_w = angle * np.abs(ds).max() / T
    peak_a = angle * np.abs(dds).max() / T**2
    assert peak_w <= w * (1 + 1e-9) and peak_a <= a * (1 + 1e-6)
    # and the binding one is met with equality: no needless slack
    assert max(peak_w / w, peak_a / a) == pytest.approx(1.0, rel=1e-6)


def test_min_duration_zero_angle_is_zero():
    assert CUBIC.min_duration(0.0, 1.0, 1.0) == 0.0


def test_min_duration_velocity_only():
    assert CUBIC.min_duration(2.0, 1.0) == pytest.approx(3.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"angle": 1.0, "max_velocity": 0.0}, "max_velocity must be finite and > 0, got 0.0"),
        ({"angle": 1.0, "max_velocity": -1.0}, "max_velocity"),
        ({"angle": 1.0, "max_velocity": math.nan}, "max_velocity"),
        ({"angle": 1.0, "max_velocity": 1.0, "max_acceleration": 0.0}, "max_acceleration"),
        ({"angle": -1.0, "max_velocity": 1.0}, "angle must be finite and >= 0"),
        ({"angle": math.inf, "max_velocity": 1.0}, "angle"),
    ],
)
def test_min_duration_bad_input(kwargs, match):
    with pytest.raises(LimitError, match=match):
        CUBIC.min_duration(**kwargs)


def test_lookup_by_name():
    assert get_time_scaling("Quintic") is QUINTIC
    assert get_time_scaling(CUBIC) is CUBIC
    with pytest.raises(InputError, match=r"unknown time scaling 'septic'; known: cubic, linear, quintic"):
        get_time_scaling("septic")
