"""The visual model read without parsing its display meshes (``robots.visuals``) and example-robot-data's
loader steps (``robots.model._example_robot``) against the full parse, field by field: for every
registered robot, the model, the collision model (with its SRDF pairs) and the visual model are those
of ``example_robot_data.load`` / ``pinocchio.buildModelsFromUrdf``, but the visual objects hold a
one-triangle placeholder; a URDF the copy cannot stand in for gets the full parse (and its errors)."""

from __future__ import annotations

import os
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import robots
from robots import model as M
from robots import visuals

# two triangles: told apart from the one-triangle placeholder by its vertex count
STL = (
    "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
    "facet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\n"
    "endsolid t\n"
)
PLY = (  # two triangles too
    "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
    "element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n"
    "3 0 1 2\n3 1 3 2\n"
)


def _placeholders(gm) -> int:
    """How many objects of ``gm`` hold the one-triangle placeholder instead of a parsed mesh."""
    return sum(getattr(g.geometry, "num_vertices", None) == 3 for g in gm.geometryObjects)


def _same_geometry(ours, full, *, visual: bool) -> None:
    assert ours.ngeoms == full.ngeoms
    for a, b in zip(ours.geometryObjects, full.geometryObjects, strict=True):
        assert (a.name, a.parentJoint, a.parentFrame) == (b.name, b.parentJoint, b.parentFrame)
        assert a.placement.isApprox(b.placement, 0.0), a.name
        assert a.meshPath == b.meshPath, a.name
        assert np.array_equal(a.meshScale, b.meshScale) and np.array_equal(a.meshColor, b.meshColor), a.name
        assert (a.meshTexturePath, a.overrideMaterial) == (b.meshTexturePath, b.overrideMaterial), a.name
        if not visual or isinstance(b.geometry, pin.coal.ShapeBase):  # primitives are kept
            assert type(a.geometry) is type(b.geometry), a.name
        elif os.path.splitext(b.meshPath)[1].lower() in visuals.DISPLAY_FORMATS:
            assert a.geometry.num_vertices == 3, a.name  # the placeholder, not the parsed mesh


def _same_model(ours, full) -> None:
    assert list(ours.names) == list(full.names) and ours.nq == full.nq
    for i in range(ours.njoints):
        assert ours.jointPlacements[i].isApprox(full.jointPlacements[i], 0.0)
    for name in ("lowerPositionLimit", "upperPositionLimit", "velocityLimit", "effortLimit", "armature",
                 "rotorInertia", "rotorGearRatio"):  # fmt: skip
        assert np.array_equal(getattr(ours, name), getattr(full, name)), name
    assert [f.name for f in ours.frames] == [f.name for f in full.frames]
    ref = {e.key(): np.array(e.data()) for e in full.referenceConfigurations}
    assert {e.key(): np.array(e.data()).tolist() for e in ours.referenceConfigurations} == {
        k: v.tolist() for k, v in ref.items()
    }


@pytest.mark.parametrize("name", robots.available())
def test_every_registered_robot_reads_as_the_full_parse(name):
    import example_robot_data

    spec = robots._REGISTRY[name]
    ours = M.load_registered(spec)
    if spec.urdf:  # as load_registered finds it: example-robot-data's model path, packages two above
        from example_robot_data.robots_loader import getModelPath

        root = Path(getModelPath(spec.urdf.split("/", 1)[0]))
        dirs = [str(root.parent.parent)]
        model, collision, visual = pin.buildModelsFromUrdf(str(root / spec.urdf), package_dirs=dirs)
    else:
        loaded = example_robot_data.load(spec.loader_name)
        model, collision, visual = loaded.model, loaded.collision_model, loaded.visual_model
        assert ours.source == os.path.normpath(loaded.urdf)
    _same_model(ours.model, model)
    _same_geometry(ours.collision, collision, visual=False)
    pairs = [(p.first, p.second) for p in collision.collisionPairs]
    assert [(p.first, p.second) for p in ours.collision.collisionPairs] == pairs
    _same_geometry(ours.visual, visual, visual=True)
    assert _placeholders(ours.visual) > 0


def _urdf(tmp_path, meshes: dict[str, str], *, extra: str = "") -> str:
    """A two-link arm whose visuals are ``meshes`` (link -> filename attribute), plus a box visual."""
    links = "".join(
        f'<link name="{link}"><visual><origin xyz="0.1 0.2 0.3" rpy="0.1 0.2 0.3"/><geometry>'
        f'<mesh filename="{fn}" scale="2 3 4"/></geometry><material name="m{link}"><color rgba="0.1 0.2 0.3 '
        f'0.5"/></material></visual><visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual></link>'
        for link, fn in meshes.items()
    )
    text = (f'<robot name="two">{links}{extra}<joint name="j1" type="revolute"><parent link="a"/>'
            f'<child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" effort="1"/>'
            f"</joint></robot>")  # fmt: skip
    path = tmp_path / "two.urdf"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("form", ["package", "model", "relative", "absolute", "file"])
def test_a_user_urdf_with_each_kind_of_mesh_path_reads_as_the_full_parse(tmp_path, form):
    pkg = tmp_path / "pkgs" / "mypkg" / "meshes"
    pkg.mkdir(parents=True)
    for n in ("a.stl", "b.stl"):
        (pkg / n).write_text(STL)
    ref = {
        "package": "package://mypkg/meshes/{}",
        "model": "model://mypkg/meshes/{}",
        "relative": "mypkg/meshes/{}",
        "absolute": str(pkg) + "/{}",
        "file": "file://" + str(pkg) + "/{}",
    }
    path = _urdf(tmp_path, {"a": ref[form].format("a.stl"), "b": ref[form].format("b.stl")})
    dirs = [str(tmp_path / "elsewhere"), str(tmp_path / "pkgs")]
    model = pin.buildModelFromUrdf(path)
    full = pin.buildGeomFromUrdf(model, path, pin.VISUAL, package_dirs=dirs)
    light = visuals.visual_model(model, path, dirs)
    _same_geometry(light, full, visual=True)
    assert _placeholders(light) == 2 and _placeholders(full) == 0


def test_the_mesh_paths_resolve_as_pinocchio_resolves_them(tmp_path, monkeypatch):
    (tmp_path / "one" / "p").mkdir(parents=True)
    (tmp_path / "two" / "p").mkdir(parents=True)
    (tmp_path / "two" / "p" / "m.stl").write_text(STL)
    (tmp_path / "one" / "p" / "n.stl").write_text(STL)
    dirs = [str(tmp_path / "one"), str(tmp_path / "two")]
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    assert visuals.resolve_mesh_path("package://p/m.stl", dirs) == str(tmp_path / "two" / "p" / "m.stl")
    assert visuals.resolve_mesh_path("package://p/n.stl", dirs) == str(tmp_path / "one" / "p" / "n.stl")
    assert visuals.resolve_mesh_path("p/m.stl", dirs) == str(tmp_path / "two" / "p" / "m.stl")
    assert visuals.resolve_mesh_path("package://p/none.stl", dirs) == ""
    assert visuals.resolve_mesh_path("http://p/m.stl", dirs) == ""
    assert visuals.resolve_mesh_path("/abs/m.stl", dirs) == "/abs/m.stl"
    assert visuals.resolve_mesh_path("file:///abs/m.stl", dirs) == "/abs/m.stl"
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "two"))  # searched after the given folders
    assert visuals.resolve_mesh_path("package://p/m.stl", []) == str(tmp_path / "two" / "p" / "m.stl")


def test_a_urdf_the_copy_cannot_stand_in_for_gets_the_full_parse_and_its_errors(tmp_path):
    (tmp_path / "m.ply").write_text(PLY)
    (tmp_path / "a.stl").write_text(STL)
    path = _urdf(tmp_path, {"a": "a.stl", "b": "m.ply"})  # a format Meshcat draws only from triangles
    model = pin.buildModelFromUrdf(path)
    assert visuals._light(pin, model, path, [str(tmp_path)]) is None
    light = visuals.visual_model(model, path, [str(tmp_path)])
    full = pin.buildGeomFromUrdf(model, path, pin.VISUAL, package_dirs=[str(tmp_path)])
    _same_geometry(light, full, visual=False)  # the full parse: parsed meshes everywhere
    assert _placeholders(light) == 0
    missing = _urdf(tmp_path, {"a": "a.stl", "b": "gone.stl"})
    with pytest.raises(ValueError, match=r"gone\.stl") as full_error:
        pin.buildGeomFromUrdf(model, missing, pin.VISUAL, package_dirs=[str(tmp_path)])
    with pytest.raises(ValueError, match=r"gone\.stl") as ours:
        visuals.visual_model(model, missing, [str(tmp_path)])
    assert str(ours.value) == str(full_error.value)


def _without_ids(value):
    """A lowered meshcat object with its uuids (fresh per object) replaced by one marker."""
    if isinstance(value, dict):
        return {k: _without_ids(v) for k, v in value.items() if k != "uuid"}
    if isinstance(value, list):
        return [_without_ids(v) for v in value]
    if isinstance(value, str) and re.fullmatch(r"[0-9a-f-]{36}", value):
        return "<uuid>"
    return value


def test_the_scene_draws_the_same_robot_from_both_visual_models(ur5):
    from planner.viz.scene import RobotScene

    dirs = [str(Path(ur5.source).parents[4])]  # <share>/example-robot-data/robots/ur_description/urdf/..
    full = pin.buildGeomFromUrdf(ur5.model, ur5.source, pin.VISUAL, package_dirs=dirs)
    assert full.geometryObjects[0].geometry.num_vertices > 3  # the parsed mesh
    ours, theirs = RobotScene(ur5).recorder, RobotScene(replace(ur5, visual_model=full)).recorder
    links = [f"/meshcat/robot/visuals/{g.name}" for g in full.geometryObjects]
    assert links and set(links) <= set(ours.paths())
    for path in links:
        assert ours.object_type(path) == "_meshfile_object"
        a, b = _without_ids(ours._node(path).object), _without_ids(theirs._node(path).object)
        assert a == b, path
        assert len(str(a)) > 10_000  # the mesh file itself is in the scene
        np.testing.assert_array_equal(ours.transform(path), theirs.transform(path))


@pytest.mark.parametrize("why", ["an unchecked release", "a loader with its own __init__"])
def test_a_loader_whose_steps_are_not_the_checked_ones_is_run_as_it_is(monkeypatch, why):
    import example_robot_data
    from example_robot_data import robots_loader

    called = []
    real = example_robot_data.load
    monkeypatch.setattr(example_robot_data, "load", lambda name: called.append(name) or real(name))
    if why == "an unchecked release":
        monkeypatch.setattr(M, "_example_robot_data_version", lambda: "6.0.0")
    else:
        base = robots_loader.ROBOTS["ur5"]

        def init(self, verbose=False):
            base.__init__(self, verbose)

        monkeypatch.setitem(robots_loader.ROBOTS, "ur5", type("CustomUR5", (base,), {"__init__": init}))
    _, visual, _, _ = M._example_robot("ur5")
    assert called == ["ur5"]
    assert _placeholders(visual) == 0 and visual.ngeoms > 0  # the loader's own, parsed visual meshes


def test_a_copy_pinocchio_refuses_falls_back_to_the_full_parse(tmp_path, monkeypatch):
    (tmp_path / "a.stl").write_text(STL)
    (tmp_path / "b.stl").write_text(STL)
    path = _urdf(tmp_path, {"a": "a.stl", "b": "b.stl"})
    model = pin.buildModelFromUrdf(path)

    def refuse(*args, **kwargs):
        raise ValueError("cannot parse the copy")

    monkeypatch.setattr(pin, "buildGeomFromUrdfString", refuse)
    assert visuals._light(pin, model, path, [str(tmp_path)]) is None
    gm = visuals.visual_model(model, path, [str(tmp_path)])
    assert gm.ngeoms == 4 and _placeholders(gm) == 0
