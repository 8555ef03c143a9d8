"""Hostile waypoint files: caps in linear time, one reading of each scalar, regular files only, lines."""

from __future__ import annotations

import os
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.errors import InputError
from planner.io import safeload
from planner.io.safeload import MAX_DEPTH, MAX_FILE_BYTES, MAX_NODES, FileFormatError, load_json, load_yaml
from planner.io.waypoints import WaypointFileError, load_waypoints, parse_waypoints

SEED = settings(
    derandomize=True, max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)

GOOD = """\
waypoints:
  - time: 0
    rotvec: [0, 0, 0]
  - time: 1
    rotvec: [0, 0, 0.5]
"""


def laughs(levels: int, width: int = 9) -> str:
    lines = ["a0: &a0 [" + ", ".join(["x"] * width) + "]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return "\n".join(lines) + "\n"


class CountingLoader(safeload._Loader):
    """The loader, counting the nodes it composes (the work done), to show it is linear in the file."""

    composed = 0

    def compose_node(self, parent, index):
        CountingLoader.composed += 1
        return super().compose_node(parent, index)


@pytest.mark.parametrize("levels", [3, 5, 7, 9])
def test_alias_bomb_is_refused_with_the_line_after_linear_work(monkeypatch, levels):
    text = laughs(levels)
    expanded = sum(9**i for i in range(1, levels + 1))
    monkeypatch.setattr(safeload, "_Loader", CountingLoader)
    CountingLoader.composed = 0
    if expanded <= MAX_NODES:
        data, _ = load_yaml(text)
        assert len(data) == levels
    else:
        with pytest.raises(FileFormatError, match=rf"line (\d+): more than {MAX_NODES} nodes") as info:
            load_yaml(text, "bomb.yaml")
        line = info.value.line
        assert line is not None and 9 ** (line + 1) > MAX_NODES  # the first line whose expansion is too big
    # composed nodes are bounded by the events in the file, not by its expansion
    assert CountingLoader.composed <= 11 * levels + 2


@pytest.mark.parametrize(
    "text, match",
    [
        ("a: &a [*a]\n", r"line 1: alias \*a inside its own anchor \(a cycle\)"),
        ("a: &a {b: [1, {c: *a}]}\n", r"line 1: alias \*a inside its own anchor"),
        ("x: 1\nb: *nothing\n", r"line 2: invalid YAML: found undefined alias"),
        ("a: " + "[" * 3000 + "]" * 3000 + "\n", r"line 1: (nesting|invalid YAML: exceeded maximum nesting)"),
        ("a: &d " + "[" * 20 + "]" * 20 + "\nb: " + "[" * 14 + "*d" + "]" * 14 + "\n",
         r"line 2: nesting deeper than 32"),
    ],
)  # fmt: skip
def test_cycles_and_depth_are_refused_with_the_line(text, match):
    with pytest.raises(FileFormatError, match=match):
        load_yaml(text, "f.yaml")


def test_the_caps_leave_real_files_alone():
    def depth(x):
        return 1 + max(map(depth, x), default=0) if isinstance(x, list) else 0

    deepest = "[" * (MAX_DEPTH - 1) + "1" + "]" * (MAX_DEPTH - 1)
    assert depth(load_yaml(f"w: {deepest}\n")[0]["w"]) == MAX_DEPTH - 1
    assert depth(load_json(f'{{"w": {deepest}}}')["w"]) == MAX_DEPTH - 1
    for text in (f"w: [{deepest}]\n", f'{{"w": [{deepest}]}}'):
        with pytest.raises(FileFormatError, match="nesting deeper than 32 levels"):
            load_yaml(text) if text.startswith("w") else load_json(text)


AMBIGUOUS = ["010", "-007", "1:30", "190:20:30", "0x1f", "0b11", "0o7", "1_000", "1_0.5", "yes", "No", "ON",
             "off", "y", "n", "="]  # fmt: skip


@pytest.mark.parametrize("value", AMBIGUOUS)
def test_yaml_1_1_readings_are_refused_as_ambiguous(value):
    text = GOOD.replace("time: 1\n", f"time: {value}\n")
    with pytest.raises(
        WaypointFileError, match=rf"f.yaml, line 4: ambiguous plain value '{re.escape(value)}'"
    ):
        parse_waypoints(text, source="f.yaml")
    quoted = GOOD.replace("time: 1\n", f"time: '{value}'\n")  # quoted: text, refused as not a number
    with pytest.raises(WaypointFileError, match=r"line 4, waypoint 1: time: expected a number"):
        parse_waypoints(quoted, source="f.yaml")


@given(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300))
@SEED
def test_plain_decimal_numbers_read_as_in_yaml_1_2(x):
    """Every number Python writes (repr: 1e-05, 1.5, 3e+20) reads back as itself, and integers too."""
    data, _ = load_yaml(f"a: {x!r}\nb: {int(x) % 10**18}\n")
    assert data["a"] == x and data["b"] == int(x) % 10**18


TAGS = [
    "!!float abc",
    "!!float 1",
    "!!int 3",
    "!!binary aGk=",
    "!!str 1",
    "!custom 1",
    "!!python/object/apply:os.system ['true']",
    "!!timestamp 2020-01-01",
]


@pytest.mark.parametrize("tag", TAGS)
def test_explicit_tags_are_refused(tag):
    with pytest.raises(WaypointFileError, match=r"f.yaml, line 4: explicit tag .* is not allowed"):
        parse_waypoints(GOOD.replace("time: 1\n", f"time: {tag}\n"), source="f.yaml")


@given(st.integers(min_value=19, max_value=6000))
@settings(derandomize=True, max_examples=20, deadline=None)
def test_long_integers_are_refused_in_both_formats(digits):
    big = "9" * digits
    with pytest.raises(WaypointFileError, match=rf"line 4: integer of {digits} digits, more than the 18"):
        parse_waypoints(GOOD.replace("time: 1\n", f"time: {big}\n"), source="f.yaml")
    with pytest.raises(WaypointFileError, match=rf"line 1: integer of {digits} digits"):
        parse_waypoints('{"waypoints": [' + big + "]}", format="json", source="f.json")


CONTROL = [chr(c) for c in [*range(0, 9), 11, 12, *range(14, 32), 127, 0x85, 0x2028, 0xFEFF]]


@given(st.sampled_from(CONTROL), st.integers(0, len(GOOD) - 1))
@SEED
def test_control_characters_are_refused_with_their_line(char, at):
    text = GOOD[:at] + char + GOOD[at:]
    line = GOOD.count("\n", 0, at) + 1
    for fmt in ("yaml", "json"):
        with pytest.raises(WaypointFileError, match=rf"f, line {line}: control character U\+{ord(char):04X}"):
            parse_waypoints(text, format=fmt, source="f")


def test_bytes_that_are_not_utf8_are_refused_with_the_line(tmp_path):
    path = tmp_path / "w.yaml"
    path.write_bytes(GOOD.encode().replace(b"rotvec: [0, 0, 0.5]", b"rotvec: [0, 0, \xff]"))
    with pytest.raises(WaypointFileError, match=r"w.yaml, line 5: not UTF-8 text \(byte 0xff"):
        load_waypoints(path)
    path.write_bytes(b"\xef\xbb\xbf" + GOOD.encode())  # a BOM is fine
    assert len(load_waypoints(path)) == 2


def test_only_regular_files_of_bounded_size_are_read(tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # opening it for reading would block without O_NONBLOCK
    big = tmp_path / "big.yaml"
    with open(big, "wb") as fh:
        fh.truncate(MAX_FILE_BYTES + 1)
    cases = [
        ("/dev/zero", r"/dev/zero: is a device, FIFO or socket; expected a regular file"),
        (fifo, r"fifo.yaml: is a device, FIFO or socket"),
        (tmp_path, r": is a folder; expected a regular file"),
        (big, rf"big.yaml: is {MAX_FILE_BYTES + 1} bytes, more than the {MAX_FILE_BYTES} allowed"),
    ]
    for path, match in cases:
        with pytest.raises(WaypointFileError, match=match):
            load_waypoints(path)
    loop = tmp_path / "loop.yaml"
    loop.symlink_to(loop)
    with pytest.raises(InputError, match=r"cannot read waypoint file .*loop\.yaml"):
        load_waypoints(loop)


@pytest.mark.parametrize(
    "text, match",
    [
        ('{"waypoints": ' + "[" * 5000 + "]" * 5000 + "}", r"f.json, line 1: nesting deeper than 32 levels"),
        ('{\n"waypoints": [NaN, 1]}', r"f.json, line 2: NaN is not a JSON number"),
        ('{"waypoints": [-Infinity]}', r"line 1: -Infinity is not a JSON number"),
        ('{"a": 1,\n "a": 2}', r"f.json, line 1: duplicate key 'a'"),
        ('{"waypoints": [1,\n 2,]}', r"f.json, line 2: invalid JSON"),
        ('["[" "]"', r"invalid JSON"),
    ],
)
def test_json_rules(text, match):
    with pytest.raises(WaypointFileError, match=match):
        parse_waypoints(text, format="json", source="f.json")


def test_json_strings_with_brackets_do_not_count_as_nesting():
    assert load_json('{"description": "' + "[" * 100 + '\\"' + "{" * 100 + '"}')["description"].startswith(
        "["
    )


W1 = "line 5, waypoint 1"
AFTER_PARSING = [
    (
        ("time: 1\n", "time: 1.0e-10\n"),
        r"line 4, waypoint 1: time: the segment from waypoint 0 lasts 1e-10 s",
    ),
    (("time: 1\n", "time: 2e15\n"), r"line 4, waypoint 1: time: 2000000000000000 s is beyond the supported"),
    (("time: 1\n", "time: 1e13\n"), r"line 4, waypoint 1: time: the segment .* lasts 1e\+13 s"),
    (("[0, 0, 0.5]", "[1e308, 1e308, 1e308]"), rf"{W1}: rotvec: rotation angle \|rotvec\| = "),
    (("rotvec: [0, 0, 0.5]", "rpy_deg: [1e9, 0, 0]"), rf"{W1}: rpy_deg: angle 1e\+09 deg beyond"),
    (("rotvec: [0, 0, 0.5]", "quaternion: [1e308, 1e308, 1e308, 1e308]"), rf"{W1}: quaternion: not a unit"),
]


@pytest.mark.parametrize("edit, match", AFTER_PARSING)
def test_errors_after_parsing_name_file_line_and_waypoint(edit, match):
    text = GOOD.replace(*edit)
    with pytest.raises(WaypointFileError, match=rf"plan.yaml, {match}") as info:
        parse_waypoints(text, source="plan.yaml")
    assert info.value.index == 1 and info.value.source == "plan.yaml"
    data = parse_waypoints(GOOD).to_dict()  # the JSON file names the waypoint too
    json_text = __import__("json").dumps(data).replace('"time": 1.0', '"time": 1e-10')
    with pytest.raises(WaypointFileError, match=r"plan.json, waypoint 1: time: the segment"):
        parse_waypoints(json_text, format="json", source="plan.json")


@given(
    st.lists(
        st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda q: np.linalg.norm(q) > 0.1), min_size=2, max_size=6
    )
)
@SEED
def test_mocap_quaternions_rounded_to_4_decimals_load_in_the_api_and_the_files(quats):
    """Rounding each component of a unit quaternion to 4 decimals moves its norm by at most 1e-4: both
    the API (from_quaternions) and the files accept it, with the same tolerance."""
    from planner.checks import UNIT_QUATERNION_TOLERANCE
    from planner.io.waypoints import UNIT_TOLERANCE
    from planner.trajectories.orientation import OrientationSpline

    q = np.array(quats, dtype=float)
    q = np.round(q / np.linalg.norm(q, axis=1, keepdims=True), 4)
    times = np.arange(len(q), dtype=float)
    OrientationSpline.from_quaternions(times, q)
    lines = ["waypoints:"] + [f"  - time: {t:g}\n    quaternion: [{', '.join(f'{x:.4f}' for x in qi)}]"
                              for t, qi in zip(times, q, strict=True)]  # fmt: skip
    assert len(parse_waypoints("\n".join(lines) + "\n")) == len(q)
    assert UNIT_TOLERANCE == UNIT_QUATERNION_TOLERANCE == 1e-3


def test_errors_of_the_planned_trajectory_come_back_with_file_line_and_waypoint():
    text = """\
max_angular_velocity: 1e300
max_angular_acceleration: 1e300
waypoints:
  - rotvec: [0, 0, 0]
  - rotvec: [0, 0, 0]
  - rotvec: [0, 0, 0.1]
"""
    waypoints = parse_waypoints(text, source="u.yaml")  # valid as a file: the limits are > 0
    with pytest.raises(InputError, match=r"max_angular_acceleration = 1e\+300 gives a duration of .* s for "
                                         r"a rotation of 0.1 rad \(segment 1, waypoints 1 to 2\), outside"):
        waypoints.to_trajectory()
    # a dwell outside the supported segment range is refused with its line, before any planning
    with pytest.raises(WaypointFileError, match=r"u.yaml, line 3: dwell: expected a duration within the "
                                                r"supported \[1e-09, 1e\+12\] s, got 1e-12"):
        parse_waypoints(text.replace("waypoints:", "dwell: 1e-12\nwaypoints:"), source="u.yaml")
