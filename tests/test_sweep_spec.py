"""Sweep specs: validation errors name the key and line; the grid, hashes and random paths."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.errors import InputError
from planner.sweep import SweepSpecError, expand, load_sweep_spec, parse_sweep_spec, random_waypoints
from planner.sweep.spec import SweepSpec

BASE = {"random": {"count": 2, "seed": 7, "max_angle_deg": 20, "duration": 1.0}, "robots": ["ur5"],
        "dt": [0.004], "solver": ["osqp"], "latency": [0], "noise": [0.0], "seeds": [0]}  # fmt: skip


def spec_of(**changes):
    data = {**BASE, **changes}
    return SweepSpec.from_dict({k: v for k, v in data.items() if v is not None})


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"rates": [1]}, r"rates: unknown key; allowed: version, description, trajectories"),
        ({"dt": []}, r"dt: empty list: the grid would have no runs"),
        ({"dt": 0.001}, r"dt: expected a list \(one value is \[0.001\]\)"),
        ({"dt": [0.0]}, r"dt: expected a number > 0, got 0.0"),
        ({"robots": ["ur6"]}, r"robots: unknown robot 'ur6'; known robots: panda, .*ur10, .*ur5\b"),
        ({"solver": ["gurobi"]}, r"solver: unknown or uninstalled QP solver 'gurobi'; installed: box, .*"),
        ({"latency": [1.5]}, r"latency: expected a whole number, got 1.5"),
        ({"seeds": [True]}, r"seeds: expected a whole number, got True"),
        ({"noise": [-1e-3]}, r"noise: expected a number >= 0, got -0.001"),
        ({"dt": [0.001, 0.001]}, r"dt: repeated value"),
        ({"position": ["float"]}, r"position: expected one of auto, hold, follow, free; got 'float'"),
        ({"retime": ["yes"]}, r"retime: expected true or false, got 'yes'"),
        ({"obstacles": ["none.yaml"]}, r"obstacles: no scene file 'none.yaml'"),
        ({"tolerances": {"orientation": 1}}, r"tolerances.orientation: unknown tolerance; allowed: "),
        ({"tolerances": {"orientation_error_max": -1}}, r"tolerances.orientation_error_max: expected a num"),
        ({"time_limit": 0}, r"time_limit: expected a number > 0"),
        ({"random": {"count": 2, "seed": 1}}, r"random: missing 'max_angle_deg'"),
        ({"random": {**BASE["random"], "angle": 3}}, r"random.angle: unknown key; allowed: count, seed"),
        ({"random": {**BASE["random"], "max_angle_deg": 200}}, r"random.max_angle_deg: expected at most 180"),
        ({"random": {**BASE["random"], "count": 0}}, r"no trajectories: random count is 0"),
        ({"random": None}, r"no trajectories: give 'trajectories' \(files or globs\) or 'random'"),
        ({"trajectories": ["nowhere/*.yaml"]}, r"trajectories: 'nowhere/\*.yaml' matches no file"),
        ({"solver": None}, r"missing the grid key 'solver'"),
        ({"version": 2}, r"version: unsupported version 2; supported: 1"),
    ],
)
def test_bad_specs_name_the_key(changes, match):
    with pytest.raises(SweepSpecError, match=match) as info:
        spec_of(**changes)
    assert isinstance(info.value, InputError)


def test_the_compiled_box_solver_is_a_sweep_solver():
    # 'box' is the default of track and validate; the spec used to refuse it as an uninstalled backend
    assert spec_of(solver=["box", "osqp"]).solver == ("box", "osqp")


def test_yaml_errors_name_the_file_line(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("random: {count: 1, seed: 0, max_angle_deg: 10, duration: 1}\nrobots: [ur5]\n"
                    "dt: [1e-3]\nsolver: [osqp]\nlatency: [0]\nnoise: [0]\nseeds: [0]\ncolour: [red]\n")
    with pytest.raises(SweepSpecError, match=r"s.yaml, line 8: colour: unknown key") as info:
        load_sweep_spec(path)
    assert info.value.line == 8 and info.value.item == "colour"
    with pytest.raises(SweepSpecError, match=r"line 2: duplicate key 'a' \(first at line 1\)"):
        parse_sweep_spec("a: 1\na: 2\n")
    with pytest.raises(SweepSpecError, match=r"<string>, line 2: invalid YAML: did not find expected"):
        parse_sweep_spec("dt: [0.001\n")
    with pytest.raises(InputError, match=r"cannot read sweep spec"):
        load_sweep_spec(tmp_path / "missing.yaml")


def test_globs_resolve_relative_to_the_spec(tmp_path):
    (tmp_path / "paths").mkdir()
    for name in ("b.yaml", "a.yaml"):
        (tmp_path / "paths" / name).write_text("not checked here")
    (tmp_path / "s.json").write_text('{"trajectories": ["paths/*.yaml", "paths/a.yaml"], "robots": ["ur5"], '
                                     '"dt": [0.001], "solver": ["osqp"], "latency": [0], "noise": [0], '
                                     '"seeds": [0, 1]}')
    spec = load_sweep_spec(tmp_path / "s.json")
    assert [name for name, _ in spec.trajectories] == ["paths/a.yaml", "paths/b.yaml"]  # sorted, no repeat
    assert spec.run_count == 4


def test_grid_is_the_product_in_a_fixed_order_with_distinct_hashes():
    spec = spec_of(dt=[0.001, 0.004], latency=[0, 2], noise=[0.0, 1e-4], seeds=[0, 1, 2])
    configs = list(expand(spec))
    assert len(configs) == spec.run_count == 2 * 2 * 2 * 2 * 3
    assert [c.index for c in configs] == list(range(len(configs)))
    assert len({c.hash for c in configs}) == len(configs)
    combos = {(c.trajectory, c.dt, c.latency, c.noise, c.seed) for c in configs}
    assert len(combos) == len(configs)
    assert [c.hash for c in expand(spec)] == [c.hash for c in configs]  # stable


def test_hash_follows_the_file_content_not_the_time_limit(tmp_path):
    path = tmp_path / "a.yaml"
    path.write_text("one")
    data = {**BASE, "trajectories": [str(path)], "random": None}
    data = {k: v for k, v in data.items() if v is not None}
    first = next(expand(SweepSpec.from_dict(data)))
    assert next(expand(SweepSpec.from_dict({**data, "time_limit": 5}))).hash == first.hash
    path.write_text("two")
    assert next(expand(SweepSpec.from_dict(data))).hash != first.hash


@settings(max_examples=25, derandomize=True, deadline=None)
@given(seed=st.integers(0, 2**31), index=st.integers(0, 1000), angle=st.floats(1.0, 180.0),
       n=st.integers(2, 8))  # fmt: skip
def test_random_paths_stay_within_the_angle_and_are_reproducible(seed, index, angle, n):
    params = (seed, index, angle, 2.0, n)
    a, b = random_waypoints(params), random_waypoints(params)
    np.testing.assert_array_equal(a.rotations, b.rotations)
    assert len(a) == n and a.frame == "home_tool"
    np.testing.assert_allclose(a.rotations[0], np.eye(3), atol=0)
    cos = np.clip((np.trace(a.rotations, axis1=1, axis2=2) - 1) / 2, -1, 1)
    assert np.all(np.degrees(np.arccos(cos)) <= angle + 1e-6)
    np.testing.assert_allclose(a.times, np.linspace(0, 2.0, n))
    other = random_waypoints((seed, index + 1, angle, 2.0, n))
    assert not np.allclose(other.rotations[1:], a.rotations[1:])
