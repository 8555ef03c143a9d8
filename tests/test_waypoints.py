"""Waypoint files: every orientation form, round trips, and errors that name the waypoint and line."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from planner.errors import InputError
from planner.io.waypoints import (
    UNIT_TOLERANCE,
    WaypointFileError,
    WaypointSet,
    load_waypoints,
    parse_waypoints,
)

TIMED = textwrap.dedent(
    """\
    # a timed file
    method: exact
    frame: world
    robot: ur5
    end_velocity: natural
    waypoints:
      - time: 0.0
        rpy_deg: [180, 0, 0]
        position: [0.4, 0.1, 0.3]
      - time: 2.0
        quaternion: [1, 0, 0, 0]
        position: [0.4, 0.1, 0.4]
      - time: 3.5
        rotvec: [0, 0, 1e-3]
        position: [0.4, 0.2, 0.4]
    """
)
# line numbers in TIMED: waypoint 0 at 7, waypoint 1 at 10 (quaternion at 11), waypoint 2 at 13

UNTIMED = textwrap.dedent(
    """\
    max_angular_velocity: 1.0
    max_angular_acceleration: 2.0
    waypoints:
      - rotvec: [0, 0, 0]
      - matrix: [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    """
)

unit_quaternions = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
    lambda q: np.linalg.norm(q) > 0.1
)


def _one(form: str, value) -> np.ndarray:
    data = {"waypoints": [{"time": 0.0, "rotvec": [0, 0, 0]}, {"time": 1.0, form: value}]}
    return WaypointSet.from_dict(data).rotations[1]


def _forms(rot: Rotation) -> dict[str, list]:
    """One rotation in every orientation form of the file format."""
    quat = rot.as_quat()
    return {
        "quaternion": list(quat),
        "quaternion_wxyz": [quat[3], *quat[:3]],
        "rpy": list(rot.as_euler("xyz")),
        "rpy_deg": list(rot.as_euler("xyz", degrees=True)),
        "matrix": rot.as_matrix().tolist(),
        "rotvec": list(rot.as_rotvec()),
    }


@pytest.mark.filterwarnings("ignore:Gimbal lock detected")  # scipy's as_euler at the simple examples
@settings(max_examples=40, deadline=None, derandomize=True)
@given(q=unit_quaternions)
def test_every_orientation_form_gives_the_same_rotation(q):
    rot = Rotation.from_quat(np.asarray(q) / np.linalg.norm(q))
    expected = rot.as_matrix()
    for form, value in _forms(rot).items():
        np.testing.assert_allclose(_one(form, value), expected, atol=1e-12, err_msg=form)


def test_a_file_of_mixed_forms_converts_each_waypoint_as_it_would_alone(rng):
    """The waypoints convert in one scipy call per form: every row is bit for bit the one-waypoint
    conversion, in the file's order, whatever the forms' interleaving."""
    rots = Rotation.random(60, random_state=int(rng.integers(1 << 31)))
    items = []
    for i, rot in enumerate(rots):
        forms = _forms(rot)
        form = sorted(forms)[int(rng.integers(len(forms)))]
        items.append({"time": float(i), form: forms[form]})
    together = WaypointSet.from_dict({"waypoints": items}).rotations
    for i, item in enumerate(items):
        alone = WaypointSet.from_dict({"waypoints": [item, {"time": 1e3, "rotvec": [0, 0, 0]}]}).rotations[0]
        np.testing.assert_array_equal(together[i], alone, err_msg=f"waypoint {i}: {sorted(item)}")
        np.testing.assert_allclose(together[i], rots[i].as_matrix(), atol=1e-12)


def test_rpy_convention_is_extrinsic_xyz():
    roll, pitch, yaw = 0.3, -0.4, 1.1
    rx = Rotation.from_rotvec([roll, 0, 0]).as_matrix()
    ry = Rotation.from_rotvec([0, pitch, 0]).as_matrix()
    rz = Rotation.from_rotvec([0, 0, yaw]).as_matrix()
    np.testing.assert_allclose(_one("rpy", [roll, pitch, yaw]), rz @ ry @ rx, atol=1e-15)


def test_timed_file_fields_and_lines():
    w = parse_waypoints(TIMED)
    assert len(w) == 3 and w.has_times and w.has_position
    np.testing.assert_array_equal(w.times, [0.0, 2.0, 3.5])
    np.testing.assert_array_equal(w.positions[2], [0.4, 0.2, 0.4])
    assert (w.method, w.frame, w.robot, w.end_velocity, w.start_velocity) == (
        "exact",
        "world",
        "ur5",
        "natural",
        None,
    )
    assert w.lines == (7, 10, 13)
    # 1e-3 without a dot is a number (YAML 1.2), not text
    np.testing.assert_allclose(Rotation.from_matrix(w.rotations[2]).as_rotvec(), [0, 0, 1e-3], atol=1e-15)
    with pytest.raises(ValueError):
        w.rotations[0, 0, 0] = 2.0  # read-only


def test_untimed_file_keeps_limits():
    w = parse_waypoints(UNTIMED)
    assert not w.has_times and not w.has_position
    assert (w.max_angular_velocity, w.max_angular_acceleration) == (1.0, 2.0)


@pytest.mark.parametrize("fmt", ["yaml", "json"])
def test_round_trip(tmp_path, rng, fmt):
    rots = Rotation.random(6, random_state=rng).as_matrix()
    w = WaypointSet(
        rotations=rots,
        times=np.cumsum(rng.uniform(0.1, 2.0, 6)),
        positions=rng.normal(size=(6, 3)),
        method="linear",
        frame="home_tool",
        robot="ur5",
        start_velocity=rng.normal(size=3),
        end_velocity="natural",
        end_linear_velocity=rng.normal(size=3),
        description="round trip",
    )
    path = w.save(tmp_path / f"w.{fmt}")
    if fmt == "json":
        json.loads(path.read_text())  # really JSON
    back = load_waypoints(path)
    np.testing.assert_allclose(back.rotations, rots, atol=1e-15)
    np.testing.assert_array_equal(back.times, w.times)
    np.testing.assert_array_equal(back.positions, w.positions)
    np.testing.assert_array_equal(back.start_velocity, w.start_velocity)
    np.testing.assert_array_equal(back.end_linear_velocity, w.end_linear_velocity)
    assert (back.method, back.frame, back.robot, back.end_velocity, back.description) == (
        "linear",
        "home_tool",
        "ur5",
        "natural",
        "round trip",
    )
    a, b = back.to_dict(), w.to_dict()
    qa = [wp.pop("quaternion") for wp in a["waypoints"]]
    qb = [wp.pop("quaternion") for wp in b["waypoints"]]
    assert a == b
    np.testing.assert_allclose(qa, qb, atol=1e-15)  # matrix -> quaternion again: last-digit rounding


def test_untimed_round_trip():
    w = parse_waypoints(UNTIMED)
    back = parse_waypoints(w.dumps("json"), format="json")
    assert back.max_angular_velocity == 1.0 and back.dwell == w.dwell and not back.has_times
    np.testing.assert_allclose(back.rotations, w.rotations, atol=1e-15)


def test_matrix_within_tolerance_is_made_orthonormal():
    r = Rotation.from_rotvec([0.2, 0.3, -0.1]).as_matrix()
    rounded = np.round(r, 5)  # printed digits
    out = _one("matrix", rounded.tolist())
    np.testing.assert_allclose(out.T @ out, np.eye(3), atol=1e-14)
    np.testing.assert_allclose(out, r, atol=1e-5)


def _edit(old: str, new: str) -> str:
    assert old in TIMED
    return TIMED.replace(old, new, 1)


# (file text, regex the message must match); lines refer to TIMED's layout
YAML_ERRORS = [
    (
        _edit("    quaternion: [1, 0, 0, 0]\n", "    quaternion: [1, 0, 0, 0.1]\n"),
        r"line 11, waypoint 1: quaternion: not a unit quaternion: norm 1\.00499, allowed 1 \+- 0\.001",
    ),
    (
        _edit("    quaternion: [1, 0, 0, 0]\n", "    quaternion: [0, 0, 0, 0]\n"),
        r"line 11, waypoint 1: .*zero quaternion",
    ),
    (
        _edit("    quaternion: [1, 0, 0, 0]\n", "    quaternion: [1, 0, 0]\n"),
        r"line 11, waypoint 1: .*expected 4 numbers, got 3",
    ),
    (
        _edit("    quaternion: [1, 0, 0, 0]\n", "    quaternion: [.nan, 0, 0, 1]\n"),
        r"line 11, waypoint 1: .*finite",
    ),
    (
        _edit("    quaternion: [1, 0, 0, 0]\n", "    quaternion: [1, 0, 0, 0]\n    rpy: [0, 0, 0]\n"),
        r"line 12, waypoint 1: rpy: two orientations \(quaternion and rpy\)",
    ),
    (
        _edit("    quaternion: [1, 0, 0, 0]\n", ""),
        r"line 10, waypoint 1: missing orientation: give exactly one of quaternion",
    ),
    (
        _edit("    quaternion: [1, 0, 0, 0]\n", "    quat: [1, 0, 0, 0]\n"),
        r"line 11, waypoint 1: quat: unknown waypoint key; allowed: time, quaternion, quaternion_wxyz",
    ),
    (_edit("method: exact\n", "methd: exact\n"), r"line 2: methd: unknown top-level key; allowed: version"),
    (
        _edit("method: exact\n", "method: cubic\n"),
        r"line 2: method: expected one of exact, linear; got 'cubic'",
    ),
    (_edit("frame: world\n", "frame: base\n"), r"line 3: frame: expected one of world, home_tool"),
    (
        _edit("  - time: 3.5\n", "  - time: 1.5\n"),
        r"line 13, waypoint 2: time: times must be strictly increasing: 1\.5 s after 2 s",
    ),
    (
        _edit("  - time: 3.5\n    rotvec", "  - rotvec"),
        r"line 13, waypoint 2: has no time but waypoint 0 has one",
    ),
    (
        _edit("    position: [0.4, 0.1, 0.4]\n", ""),
        r"line 10, waypoint 1: has no position but waypoint 0 has one",
    ),
    (
        _edit("    position: [0.4, 0.1, 0.4]\n", "    position: [0.4, 0.1]\n"),
        r"line 12, waypoint 1: position: expected 3 numbers, got 2",
    ),
    (
        _edit("    position: [0.4, 0.1, 0.4]\n", "    position: [0.4, .inf, 0.4]\n"),
        r"line 12, waypoint 1: position: .*finite",
    ),
    (
        _edit("  - time: 2.0\n", "  - time: 2.0\n    time: 2.5\n"),
        r"line 11, waypoint 1: duplicate key 'time' \(first at line 10\)",
    ),
    (_edit("  - time: 2.0\n", "  - time: two\n"), r"line 10, waypoint 1: time: expected a number, got 'two'"),
    (
        _edit("    rpy_deg: [180, 0, 0]\n", "    matrix: [[1, 0, 0], [0, 1, 0], [0, 0, -1]]\n"),
        r"line 8, waypoint 0: matrix: det = -1: a reflection",
    ),
    (
        _edit("    rpy_deg: [180, 0, 0]\n", "    matrix: [[1, 0, 0], [0, 1.1, 0], [0, 0, 1]]\n"),
        r"line 8, waypoint 0: matrix: not orthonormal: max\|R\^T R - I\| = 0\.21",
    ),
    (
        _edit("end_velocity: natural\n", "end_velocity: [1, 2]\n"),
        r"line 5: end_velocity: expected 3 numbers, got 2",
    ),
    (
        _edit("end_velocity: natural\n", "end_velocity: stop\n"),
        r"line 5: end_velocity: expected a list of 3 numbers or 'natural'",
    ),
    (
        _edit("end_velocity: natural\n", "max_angular_velocity: 1.0\n"),
        r"line 5: max_angular_velocity: the waypoints have times, so limits are not used",
    ),
    (
        _edit("waypoints:\n", "version: 2\nwaypoints:\n"),
        r"line 6: version: unsupported version 2; supported: 1",
    ),
    (
        "waypoints:\n  - time: 0\n    rotvec: [0, 0, 0]\n",
        r"plan.yaml, line 1: waypoints: need at least 2 waypoints, got 1",
    ),
    ("waypoints: [\n", r"line \d+: invalid YAML"),
    ("- 1\n- 2\n", r"expected a mapping with a 'waypoints' list, got list"),
    ("method: exact\n", r"missing the 'waypoints' list"),
    (
        UNTIMED.replace("max_angular_velocity: 1.0\n", ""),
        r"waypoints without times need max_angular_velocity",
    ),
    (
        UNTIMED.replace("max_angular_velocity: 1.0\n", "max_angular_velocity: -1.0\n"),
        r"line 1: max_angular_velocity: expected a number > 0, got -1\.0",
    ),
    (
        UNTIMED.replace("waypoints:\n", "max_linear_velocity: 1.0\nwaypoints:\n"),
        r"line 3: max_linear_velocity: linear limits need waypoint positions",
    ),
    (
        UNTIMED.replace("waypoints:\n", "start_linear_velocity: [0, 0, 0]\nwaypoints:\n"),
        r"line 3: start_linear_velocity: linear end conditions need waypoint positions",
    ),
    (
        UNTIMED.replace(
            "  - rotvec: [0, 0, 0]\n", "  - rotvec: [0, 0, 0]\n    position: [0, 0, 0]\n"
        ).replace("      - matrix", "      - matrix"),
        r"waypoint 1: has no position but waypoint 0 has one",
    ),
]


@pytest.mark.parametrize(("text", "match"), YAML_ERRORS)
def test_yaml_errors_name_waypoint_and_line(text, match):
    with pytest.raises(WaypointFileError, match=match) as info:
        parse_waypoints(text, source="plan.yaml")
    assert str(info.value).startswith("plan.yaml")
    assert isinstance(info.value, InputError)


def test_error_attributes_carry_index_and_line():
    with pytest.raises(WaypointFileError) as info:
        parse_waypoints(_edit("    quaternion: [1, 0, 0, 0]\n", "    quaternion: [2, 0, 0, 0]\n"))
    e = info.value
    assert (e.index, e.line, e.item, e.source) == (1, 11, "waypoint 1", "<string>")


def _json(edit) -> str:
    data = yaml.safe_load(TIMED)
    data["waypoints"][2]["rotvec"] = [0, 0, 1e-3]  # YAML 1.1 (safe_load) reads 1e-3 as text
    edit(data)
    return json.dumps(data)


JSON_ERRORS = [
    (
        lambda d: d["waypoints"][2].update(quaternion=[0, 0, 0, 1]),
        r"waypoint 2: quaternion: two orientations",
    ),
    (
        lambda d: d["waypoints"][1].update(quaternion=[0.5, 0, 0, 0.5]),
        r"waypoint 1: quaternion: not a unit quaternion",
    ),
    (lambda d: d["waypoints"][0].pop("time"), r"waypoint 0: has no time but waypoint 1 has one"),
    (lambda d: d["waypoints"][1].update(time=True), r"waypoint 1: time: expected a number, got True"),
]


@pytest.mark.parametrize(("edit", "match"), JSON_ERRORS)
def test_json_errors_name_the_waypoint(edit, match):
    with pytest.raises(WaypointFileError, match=match) as info:
        parse_waypoints(_json(edit), format="json", source="plan.json")
    assert info.value.line is None and "line" not in str(info.value)


def test_json_syntax_error_names_line():
    with pytest.raises(WaypointFileError, match=r"plan.json, line 2: invalid JSON"):
        parse_waypoints('{"waypoints":\n ]', format="json", source="plan.json")


def test_file_errors(tmp_path):
    with pytest.raises(InputError, match="cannot read waypoint file"):
        load_waypoints(tmp_path / "missing.yaml")
    (tmp_path / "empty.yaml").write_text("")
    with pytest.raises(WaypointFileError, match="empty file"):
        load_waypoints(tmp_path / "empty.yaml")
    with pytest.raises(InputError, match="unknown format 'toml'"):
        parse_waypoints(TIMED, format="toml")


def test_unit_tolerance_is_the_stated_one():
    ok = [1.0 + 0.9 * UNIT_TOLERANCE, 0, 0, 0]
    np.testing.assert_allclose(_one("quaternion", ok), np.diag([1.0, -1.0, -1.0]), atol=1e-15)
    with pytest.raises(WaypointFileError, match="not a unit quaternion"):
        _one("quaternion", [1.0 + 1.1 * UNIT_TOLERANCE, 0, 0, 0])


# ------------------------------------------------------------------------------------ to_trajectory


def test_timed_file_to_pose_trajectory():
    from planner.trajectories.pose import PoseTrajectory

    w = parse_waypoints(TIMED)
    traj = w.to_trajectory()
    assert isinstance(traj, PoseTrajectory) and traj.has_position
    s = traj.sample(w.times)
    np.testing.assert_allclose(s.rotation, w.rotations, atol=1e-12)
    np.testing.assert_allclose(s.position, w.positions, atol=1e-12)
    np.testing.assert_allclose(s.linear_velocity[[0, -1]], 0.0, atol=1e-12)  # rest (default)
    # end_velocity: natural -> zero angular acceleration at the end
    np.testing.assert_allclose(s.angular_acceleration[-1], 0.0, atol=1e-8)


def test_untimed_file_allocates_times_within_limits():
    from planner.trajectories.orientation import OrientationSpline

    w = parse_waypoints(UNTIMED)
    traj = w.to_trajectory(start_time=1.0)
    assert isinstance(traj, OrientationSpline) and traj.times[0] == 1.0
    s = traj.sample(np.linspace(traj.times[0], traj.times[-1], 2001))
    speed = np.linalg.norm(s.angular_velocity, axis=1).max()
    acc = np.linalg.norm(s.angular_acceleration, axis=1).max()
    assert max(speed / 1.0, acc / 2.0) == pytest.approx(1.0, abs=0.01)
    assert speed <= 1.0 + 1e-5 and acc <= 2.0 + 1e-5


def test_home_tool_frame_composes_with_the_base_pose(rng):
    text = TIMED.replace("frame: world", "frame: home_tool").replace(
        "end_velocity: natural", "end_velocity: [0.1, 0.2, 0.3]"
    )
    w = parse_waypoints(text)
    rb = Rotation.random(random_state=rng).as_matrix()
    pb = np.array([0.3, -0.2, 0.5])
    traj = w.to_trajectory(rb, pb)
    s = traj.sample(w.times)
    np.testing.assert_allclose(s.rotation, rb @ w.rotations, atol=1e-12)  # T_world_i = T_home T_i
    np.testing.assert_allclose(s.position, w.positions @ rb.T + pb, atol=1e-12)
    np.testing.assert_allclose(s.angular_velocity[-1], rb @ [0.1, 0.2, 0.3], atol=1e-9)
    with pytest.raises(InputError, match=r"frame is 'home_tool': pass base_rotation"):
        w.to_trajectory()
    with pytest.raises(InputError, match=r"frame is 'home_tool' with positions: pass base_position"):
        w.to_trajectory(rb)
    with pytest.raises(InputError, match=r"base_rotation: not a rotation matrix"):
        w.to_trajectory(2 * rb, pb)
    with pytest.raises(
        InputError, match=r"frame is 'world', so base_rotation/base_position must not be given"
    ):
        parse_waypoints(TIMED).to_trajectory(rb, pb)


def test_readme_references_example_output(capsys):
    """The README's example in the 'references' section prints what the README says."""
    import pathlib
    import re

    readme = (pathlib.Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme.split("<!-- section: references -->")[1].split("<!-- /section: references -->")[0]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    expected = re.search(r"```text\n(.*?)```", section, re.S).group(1)
    exec(compile(code, "README.md", "exec"), {})
    assert capsys.readouterr().out == expected


def test_json_duplicate_keys_are_refused_like_yaml():
    text = '{"waypoints": [{"time": 0, "rpy_deg": [0, 0, 0]}, {"time": 1, "time": 2, "rpy_deg": [0, 0, 0]}]}'
    with pytest.raises(WaypointFileError, match=r"plan\.json, line 1: duplicate key 'time' in a JSON object"):
        parse_waypoints(text, format="json", source="plan.json")


TETRA_STL = """solid t
facet normal 0 0 -1
outer loop
vertex 0 0 0
vertex 1 0 0
vertex 0 1 0
endloop
endfacet
facet normal 0 -1 0
outer loop
vertex 0 0 0
vertex 0 0 1
vertex 1 0 0
endloop
endfacet
endsolid t
"""


@pytest.mark.parametrize("fmt", ["yaml", "json"])
def test_save_keeps_the_obstacles(tmp_path, rng, fmt):
    # save (and so `python -m planner plan`) used to drop the file's obstacles: the retimed file then
    # validated without its environment
    (tmp_path / "part.stl").write_text(TETRA_STL)
    rpy = rng.uniform(-90, 90, 3).round(3).tolist()
    text = textwrap.dedent(f"""\
        waypoints:
          - {{time: 0, rpy_deg: [180, 0, 0]}}
          - {{time: 1.5, rpy_deg: [180, 0, 90]}}
        obstacles:
          - {{name: table, box: [1.6, 1.6, 0.05], position: [0, 0, -0.025], rpy_deg: {rpy},
             ignore: [base_link]}}
          - {{name: ball, sphere: 0.05, position: [0.4, 0.3, 0.4]}}
          - {{name: wall, plane: [-1, 0, 0, -0.9]}}
          - {{name: part, mesh: part.stl, scale: [0.001, 0.002, 0.003], position: [0.5, -0.3, 0]}}
        """)
    (tmp_path / "in.yaml").write_text(text)
    w = load_waypoints(tmp_path / "in.yaml")
    back = load_waypoints(w.save(tmp_path / "sub" / f"out.{fmt}"))  # another folder: the mesh still found
    assert [o.name for o in back.obstacles] == ["table", "ball", "wall", "part"]
    for a, b in zip(w.obstacles, back.obstacles, strict=True):
        assert (a.shape, a.size, a.ignore, tuple(a.scale)) == (b.shape, b.size, b.ignore, tuple(b.scale))
        np.testing.assert_allclose(b.rotation, a.rotation, atol=1e-15)
        np.testing.assert_array_equal(b.position, a.position)
    assert back.obstacles[3].mesh == str(tmp_path / "part.stl")
    truth = Rotation.from_euler("xyz", rpy, degrees=True).as_matrix()
    np.testing.assert_allclose(back.obstacles[0].rotation, truth, atol=1e-15)
