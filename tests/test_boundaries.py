"""Input types at the API's boundary: complex, masked, text and datetime refused (not truncated, unmasked
or parsed); track's arguments checked before any work; message digits that show an excess."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planner
from planner.checks import as_float_array, as_rotations, check_sample_times, check_times, distinct_digits
from planner.errors import InputError
from planner.ik import DifferentialIK
from planner.trajectories import so3
from planner.trajectories.orientation import OrientationSpline
from planner.validation.tracking import sample_reference, track

SEED = settings(derandomize=True, max_examples=50, deadline=None)

REFUSED = [
    (lambda a: a.astype(complex) + 1e-3j, "complex numbers"),
    (lambda a: a.astype(complex), "complex numbers"),  # even with zero imaginary parts
    (lambda a: np.ma.masked_array(a, mask=np.zeros(a.shape, bool)), "a masked array"),
    (lambda a: a.astype(str), "text"),
    (lambda a: a.astype(str).tolist(), "text"),
    (lambda a: a.astype("datetime64[s]"), "datetime64 values"),
    (lambda a: a.astype("timedelta64[ms]"), "timedelta64 values"),
    (lambda a: [complex(x) for x in a.ravel()], "complex numbers"),
    (lambda a: [np.datetime64(int(x), "s") for x in a.ravel()], "datetime64 values"),
    (lambda a: np.array([*a.ravel().tolist(), "1"], dtype=object), "text"),
]


@given(st.integers(0, len(REFUSED) - 1), st.lists(st.integers(0, 100), min_size=2, max_size=6, unique=True))
@SEED
def test_non_real_inputs_are_refused_everywhere(which, values):
    make, why = REFUSED[which]
    a = np.sort(np.array(values, dtype=float))
    bad = make(a)
    with pytest.raises(InputError, match=f"times: expected real numbers, got {why}"):
        check_times(bad)
    with pytest.raises(InputError, match=f"got {why}"):
        check_sample_times(bad, 0.0, 100.0)
    with pytest.raises(InputError, match=f"got {why}"):
        as_float_array(bad, "x")
    spline = OrientationSpline([0.0, 100.0], np.stack([np.eye(3)] * 2))
    with pytest.raises(InputError, match=f"t: expected real numbers, got {why}"):
        spline.sample(bad)


def test_real_inputs_still_work():
    assert as_float_array([1, 2.5, np.float32(3)], "x").dtype == float
    assert as_float_array(np.arange(3, dtype=np.int16), "x").tolist() == [0.0, 1.0, 2.0]
    from fractions import Fraction

    assert as_float_array([Fraction(1, 2)], "x").tolist() == [0.5]


@pytest.mark.parametrize("bad", ["abc", [1, 2, "3"], [1j, 0, 0], np.ma.masked_array([1.0, 2, 3], [0, 1, 0])])
def test_so3_helpers_refuse_non_real_input(bad):
    for fn, name in ((so3.hat, "v"), (so3.exp, "phi")):
        with pytest.raises(InputError, match=f"{name}: expected real numbers, got"):
            fn(bad)
    with pytest.raises(InputError, match="rotations: expected real rotation matrices"):
        as_rotations(np.stack([np.eye(3)] * 2).astype(complex))


def test_huge_python_ints_are_refused_as_times():
    spline = OrientationSpline([0.0, 1.0], np.stack([np.eye(3)] * 2))
    with pytest.raises(InputError, match="time t: an integer of 1329 bits overflows a float"):
        spline.sample(10**400)
    with pytest.raises(InputError, match="int too large to convert to float"):
        spline.sample([0.5, 10**400])


@given(st.floats(-1e6, 1e6, allow_nan=False), st.integers(1, 10**6))
@SEED
def test_message_digits_tell_a_value_from_its_bound(bound, ulps):
    value = bound
    for _ in range(ulps % 50 + 1):
        value = np.nextafter(value, np.inf)
    shown_value, shown_bound = distinct_digits(value, bound)
    assert shown_value != shown_bound
    assert float(shown_value) > float(shown_bound) or float(shown_value) == value


def test_joint_limit_messages_show_the_excess(ur5):
    q = np.array(ur5.q_home, dtype=float)
    q[0] = np.nextafter(ur5.position_upper[0], np.inf) + 1e-9
    with pytest.raises(InputError, match=r"is outside its limits") as info:
        ur5.check_configuration(q)
    shown = re.search(r"= ([\d.]+) rad is outside its limits \[-[\d.]+, ([\d.]+)\]", str(info.value))
    assert shown is not None and float(shown.group(1)) > float(shown.group(2)), str(info.value)


# ------------------------------------------------------------------------------------------ track()


@pytest.fixture(scope="module")
def spline(ur5):
    R0, _ = DifferentialIK(ur5).tool_pose(ur5.q_home)
    return OrientationSpline([0.0, 0.05], np.array([R0, pin.exp3(np.array([0.02, 0.0, 0.0])) @ R0]))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"seed": np.random.default_rng(1)}, r"seed must be None or a whole number >= 0 .* \(Generator\)"),
        ({"seed": -1}, r"seed must be None or a whole number >= 0"),
        ({"seed": 1.5}, r"seed must be None or a whole number"),
        ({"seed": True}, r"seed must be None or a whole number"),
        ({"gains": "x"}, r"gains must be an IKGains or None, got 'x' \(str\)"),
        ({"noise_std": "x"}, r"noise_std must be finite and >= 0 \[rad\], got 'x' \(str\)"),
        ({"noise_std": 1j}, r"noise_std must be finite and >= 0 \[rad\], got 1j \(complex\)"),
        ({"noise_std": 10**400}, r"noise_std must be .* too large for a float"),
        ({"orientation_gain": "fast"}, r"orientation_gain must be a finite number, got 'fast'"),
        ({"dt": "1ms"}, r"dt must be finite and positive \[s\], got '1ms'"),
        ({"duration": "x"}, r"duration must be a finite duration >= 0 \[s\], got 'x'"),
        ({"latency": True}, r"latency must be a whole number of ticks >= 0"),
        ({"solver_options": [("rho", 1)]}, r"solver_options must be a dict of solver settings, got list"),
    ],
)
def test_track_refuses_bad_arguments_before_any_work(ur5, spline, kwargs, match, tmp_path):
    with pytest.raises(InputError, match=match):
        track(ur5, spline, **{"dt": 0.01, **kwargs})


@pytest.mark.parametrize("solver", ["osqp", "daqp", "quadprog"])
@pytest.mark.parametrize(
    "options, match",
    [
        ({"rho": 0}, r"solver_options\['rho'\] must be a number > 0, got 0"),
        ({"sigma": -1}, r"solver_options\['sigma'\] must be a number > 0, got -1"),
        ({"max_iter": -5}, r"solver_options\['max_iter'\] must be a whole number >= 1, got -5"),
        ({"iter_limit": 2.5}, r"solver_options\['iter_limit'\] must be a whole number >= 1"),
        ({"eps_abs": "tight"}, r"solver_options\['eps_abs'\] must be a finite number, got 'tight'"),
        ({"time_limit": float("nan")}, r"solver_options\['time_limit'\] must be a finite number"),
        ({"alpha": 2.0}, r"solver_options\['alpha'\] must be a number > 0 and < 2"),
        ({1: 2}, r"solver_options keys must be setting names"),
    ],
)
def test_bad_solver_settings_are_refused_for_every_backend(ur5, spline, solver, options, match):
    with pytest.raises(InputError, match=match):
        track(ur5, spline, dt=0.01, solver=solver, solver_options=options)


def test_numpy_integer_seeds_are_accepted_and_saved_as_ints(ur5, spline, tmp_path):
    result = track(ur5, spline, dt=0.01, noise_std=1e-6, seed=np.int64(3))
    assert result.options["seed"] == 3 and type(result.options["seed"]) is int
    planner.write_report(result, tmp_path, plots=False)


class Horizon:
    def __init__(self, spline, **attrs):
        self.spline = spline
        self.__dict__.update(attrs)

    def sample(self, t):
        return self.spline.sample(t)


@pytest.mark.parametrize(
    "attrs, match",
    [
        (
            {"start_time": "abc", "end_time": 0.05},
            r"reference start_time must be a finite time \[s\], got 'abc'",
        ),
        ({"start_time": 0.0, "end_time": [1]}, r"reference end_time must be a finite time"),
        ({"duration": "long"}, r"reference duration must be a finite duration"),
        ({"times": ["0", "0.05"]}, r"reference times: expected real numbers, got text"),
    ],
)
def test_reference_horizons_must_be_numbers(ur5, spline, attrs, match):
    with pytest.raises(InputError, match=match):
        track(ur5, Horizon(spline, **attrs), dt=0.01)


class Samples:
    """A reference sampled one time at a time whose field goes wrong from ``t_bad`` on."""

    duration = 0.05

    def __init__(self, spline, field, bad, t_bad):
        self.spline, self.field, self.bad, self.t_bad = spline, field, bad, t_bad

    def sample(self, t):
        if np.ndim(t):
            raise TypeError("scalar times only")
        s = self.spline.sample(float(t))
        out = type("S", (), {})()
        out.rotation, out.angular_velocity = s.rotation, s.angular_velocity
        if t >= self.t_bad:
            setattr(out, self.field, self.bad)
        return out


@given(
    st.sampled_from(["rotation", "angular_velocity"]),
    st.integers(1, 5),
    st.sampled_from(["shape", "complex"]),
)
@settings(derandomize=True, max_examples=12, deadline=None)
def test_a_reference_going_wrong_part_way_is_named_at_its_sample(ur5, spline, field, k, kind):
    times = np.arange(6) * 0.01
    good = getattr(spline.sample(0.0), field)
    bad = np.zeros(4) if kind == "shape" else good.astype(complex)
    ref = Samples(spline, field, bad, times[k])
    shape_match = (
        rf"reference field '{field}' must have shape .* got \(4,\) at t = {times[k]:.6g} s \(sample {k}\)"
    )
    match = (
        shape_match if kind == "shape" else rf"reference field '{field}': expected real numbers, got complex"
    )
    with pytest.raises(InputError, match=match):
        sample_reference(ref, times)


def test_the_namespace_exports_only_the_api():
    names = dir(planner)
    for private in ("Any", "annotations", "importlib"):
        assert private not in names and private not in planner.__all__
        with pytest.raises(AttributeError):
            getattr(planner, private)
    assert set(planner.__all__) <= set(names)
    for name in planner.__all__:
        assert getattr(planner, name) is not None
