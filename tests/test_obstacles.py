"""Obstacle files: every shape, the waypoint-file hook, and bad input naming the obstacle and the line."""

from __future__ import annotations

import json

import numpy as np
import pytest

import planner
from planner.io.obstacles import ObstacleFileError, load_obstacles, parse_obstacles

SCENE = """\
obstacles:
  - name: table
    box: [1.2, 1.2, 0.05]
    position: [0, 0, -0.025]
    ignore: [shoulder_link]
  - name: ball
    sphere: 0.05
    position: [0.4, 0.3, 0.4]
  - name: post
    cylinder: [0.04, 0.6]
    position: [-0.4, 0.3, 0.3]
    rpy_deg: [90, 0, 0]
  - name: bar
    capsule: [0.03, 0.5]
    position: [0.4, -0.4, 0.5]
    quaternion: [0, 0, 0, 1]
  - name: wall
    plane: [-2, 0, 0, -1.8]
"""


def test_every_shape_parses():
    obs = parse_obstacles(SCENE, source="scene.yaml")
    assert [o.name for o in obs] == ["table", "ball", "post", "bar", "wall"]
    assert obs[0].size == (1.2, 1.2, 0.05) and obs[0].ignore == ("shoulder_link",)
    np.testing.assert_allclose(obs[2].rotation @ [0, 0, 1], [0, -1, 0], atol=1e-12)
    assert obs[4].size == pytest.approx((-1, 0, 0, -0.9))  # normalized


def test_json_bare_list_and_files(tmp_path):
    items = [{"name": "ball", "sphere": 0.1, "position": [1, 0, 0]}]
    assert parse_obstacles(json.dumps(items), format="json")[0].size == (0.1,)
    path = tmp_path / "scene.yaml"
    path.write_text(SCENE)
    assert len(load_obstacles(path)) == 5


def test_mesh_path_is_relative_to_the_file(tmp_path):
    import shutil

    import robots

    stl = robots.load("ur5").collision_model.geometryObjects[4].meshPath
    shutil.copy(stl, tmp_path / "part.stl")
    (tmp_path / "s.yaml").write_text(
        "- name: part\n  mesh: part.stl\n  scale: [1, 1, 1]\n  position: [1, 0, 0]\n"
    )
    (o,) = load_obstacles(tmp_path / "s.yaml")
    assert o.shape == "mesh" and o.mesh == str(tmp_path / "part.stl")
    _, _, half = o.bounding_box()
    assert np.all(half > 0.01)


def test_waypoint_file_with_obstacles():
    text = "waypoints:\n  - {time: 0, rpy_deg: [180, 0, 0]}\n  - {time: 1, rpy_deg: [180, 0, 90]}\n" + SCENE
    w = planner.parse_waypoints(text, source="plan.yaml")
    assert [o.name for o in w.obstacles] == ["table", "ball", "post", "bar", "wall"]
    assert planner.parse_waypoints(text.split("obstacles:")[0]).obstacles == ()


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            "- name: t\n  box: [1, -1, 1]\n  position: [0, 0, 0]\n",
            r"^scene.yaml, line 2, obstacle 't': box: sizes must be > 0 \[m\], got \[1.0, -1.0, 1.0\]$",
        ),
        (
            "- name: t\n  box: [1, .nan, 1]\n  position: [0, 0, 0]\n",
            r"line 2, obstacle 't': box: expected a finite",
        ),
        (
            "- name: t\n  sphere: 0\n  position: [0, 0, 0]\n",
            r"line 2, obstacle 't': sphere: expected a number > 0",
        ),
        (
            "- name: t\n  cone: 1\n  position: [0, 0, 0]\n",
            r"line 2, obstacle 't': cone: unknown obstacle key",
        ),
        ("- name: t\n  position: [0, 0, 0]\n", r"line 1, obstacle 't': no shape: give exactly one of box"),
        (
            "- name: t\n  sphere: 1\n  box: [1, 1, 1]\n  position: [0, 0, 0]\n",
            r"line 3, obstacle 't': box: two shapes",
        ),
        (
            "- name: t\n  box: [1, 1, 1]\n  position: [0, 0, 0]\n"
            "  matrix: [[1, 0, 0], [0, 1, 0], [0, 0, 2]]\n",
            r"line 4, obstacle 't': matrix: not orthonormal",
        ),
        (
            "- name: t\n  box: [1, 1, 1]\n  position: [0, 0, 0]\n  quaternion: [0, 0, 0, 2]\n",
            r"line 4, obstacle 't': quaternion: not a unit quaternion",
        ),
        ("- name: t\n  box: [1, 1, 1]\n", r"line 1, obstacle 't': missing position"),
        (
            "- name: t\n  plane: [0, 0, 1, 0]\n  position: [0, 0, 0]\n",
            r"obstacle 't': position: a plane takes no pose",
        ),
        (
            "- name: t\n  sphere: 1\n  position: [0, 0, 0]\n- name: t\n  sphere: 1\n  position: [0, 0, 0]\n",
            r"line 4, obstacle 1: name: duplicate obstacle name 't'",
        ),
        (
            "- sphere: 1\n  position: [0, 0, 0]\n",
            r"obstacle 0: name: every obstacle needs a non-empty text name",
        ),
        (
            "- name: t\n  sphere: 1\n  position: [0, 0, 0]\n  ignore: shoulder_link\n",
            r"obstacle 't': ignore: expected a list of link names",
        ),
        ("- name: t\n  mesh: nope.stl\n  position: [0, 0, 0]\n", r"obstacle 't': mesh: no such mesh file"),
        ("obstacles: [\n", r"^scene.yaml, line 2: invalid YAML"),
        ("things: []\n", r"expected an 'obstacles' list"),
        ("obstacles: 3\n", r"scene.yaml, line 1: expected a list of obstacles, got int"),
    ],
)
def test_bad_files_name_the_obstacle_and_line(text, match):
    with pytest.raises(ObstacleFileError, match=match):
        parse_obstacles(text, source="scene.yaml")


def test_an_unreadable_mesh_file_is_named_with_its_line(tmp_path):
    # it used to pass the parser and fail later with coal's multi-line C++ message, no line or obstacle
    (tmp_path / "part.stl").write_text("this is not a mesh\n")
    scene = tmp_path / "scene.yaml"
    scene.write_text("obstacles:\n  - name: part\n    mesh: part.stl\n    position: [0.5, 0, 0]\n")
    match = r"scene.yaml, line 3, obstacle 'part': mesh: cannot read mesh file '.*part.stl' \(not a mesh"
    with pytest.raises(ObstacleFileError, match=match):
        load_obstacles(scene)


def test_bad_obstacle_in_a_waypoint_file_is_an_input_error():
    text = (
        "waypoints:\n  - {time: 0, rpy_deg: [180, 0, 0]}\n  - {time: 1, rpy_deg: [180, 0, 90]}\n"
        "obstacles:\n  - name: t\n    sphere: -1\n    position: [0, 0, 0]\n"
    )
    with pytest.raises(
        planner.InputError, match=r"plan.yaml, line 6, obstacle 't': sphere: expected a number > 0"
    ):
        planner.parse_waypoints(text, source="plan.yaml")
