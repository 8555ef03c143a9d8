"""The visual ``GeometryModel`` of a URDF for display, without parsing the visual meshes.

A visual model is for display: Pinocchio's viewers (Meshcat, Gepetto, Panda3D) draw a mesh object from
its file (``meshPath``, scaled by ``meshScale``, coloured by ``meshColor``, placed by ``placement`` on
``parentJoint``), never from the triangles Pinocchio parsed into it. Parsing them is most of a robot's
load: the UR5's seven Collada visuals take 0.5 s (assimp), its collision STLs 0.03 s.

:func:`visual_model` builds the same ``GeometryModel`` through Pinocchio's own URDF parser
(``buildGeomFromUrdfString``: names, parents, placements, scales, materials) from a copy of the URDF in
which every visual mesh file Pinocchio's viewers draw from the file (``.dae``, ``.obj``, ``.stl``)
points at a one-triangle STL; each object then gets back its own mesh file's path, resolved as Pinocchio
resolves it (``package://`` and ``model://`` against the package folders then ``ROS_PACKAGE_PATH``,
``file://``, a relative path against the same folders, an absolute path as is). Primitives (boxes,
cylinders, spheres) are left as they are. Its objects' ``geometry`` is that one triangle: for anything
else than display, parse the meshes with ``pinocchio.buildGeomFromUrdf(model, urdf, pin.VISUAL, ...)``.

Where the copy cannot stand in for the original (a mesh in another format, a mesh file not found, a
URDF that ``xml.etree`` cannot read, a copy Pinocchio refuses, or an object count that differs), the
full parse is used, so that
the result and Pinocchio's errors are those of ``pinocchio.buildGeomFromUrdf``. ``tests/test_visuals.py``
checks every registered robot and the test URDFs against the full parse, field by field.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

__all__ = ["DISPLAY_FORMATS", "PLACEHOLDER", "resolve_mesh_path", "visual_model"]

#: the mesh formats Pinocchio's Meshcat viewer draws from the file (``hasMeshFileInfo``)
DISPLAY_FORMATS = (".dae", ".obj", ".stl")
#: the one-triangle mesh the visual meshes are parsed as
PLACEHOLDER = Path(__file__).with_name("data") / "placeholder.stl"


def resolve_mesh_path(filename: str, package_dirs: list[str]) -> str:
    """The file a URDF mesh ``filename`` names, as Pinocchio's ``retrieveResourcePath`` finds it
    ("" when not found): ``package://`` / ``model://`` paths and relative paths in the first of
    ``package_dirs`` (then ``ROS_PACKAGE_PATH``) where they exist, ``file://`` paths and absolute paths
    as they are."""
    dirs = [*package_dirs, *filter(None, os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep))]
    scheme, sep, rest = filename.partition("://")
    if sep:
        if scheme == "file":
            return rest
        if scheme not in ("package", "model"):
            return ""
        relative = rest
    elif os.path.isabs(filename):
        return filename
    else:
        relative = filename
    for d in dirs:
        candidate = os.path.join(d, relative)
        if os.path.exists(candidate):
            return candidate
    return ""


def visual_model(model: Any, urdf_path: str | os.PathLike[str], package_dirs: list[str]) -> Any:
    """The URDF's visual ``GeometryModel`` on ``model``, its display meshes referenced by file and not
    parsed (see the module docstring); the full parse where the copy cannot stand in."""
    import pinocchio as pin

    path = str(urdf_path)
    light = _light(pin, model, path, package_dirs)
    if light is not None:
        return light
    return pin.buildGeomFromUrdf(model, path, pin.VISUAL, package_dirs=package_dirs)


def _light(pin: Any, model: Any, path: str, package_dirs: list[str]) -> Any:
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return None
    meshes: dict[tuple[str, int], str] = {}  # (link, index among its visuals) -> the resolved mesh file
    for link in root.iter("link"):
        for i, visual in enumerate(link.findall("visual")):
            mesh = visual.find("geometry/mesh")
            if mesh is None:
                continue
            filename = mesh.get("filename", "")
            resolved = resolve_mesh_path(filename, package_dirs)
            if Path(filename).suffix.lower() not in DISPLAY_FORMATS or not os.path.isfile(resolved):
                return None
            meshes[(link.get("name", ""), i)] = resolved
            mesh.set("filename", str(PLACEHOLDER))
    if not meshes:
        return None  # nothing to save
    text = ET.tostring(root, encoding="unicode")
    try:
        gm = pin.buildGeomFromUrdfString(model, text, pin.VISUAL, package_dirs=package_dirs)
    except (ValueError, RuntimeError):  # the rewritten text where the original may parse: the full parse says
        return None
    # the link of each object is its parent frame's name; its index among the link's visuals follows
    # the URDF's order, as Pinocchio's parser reads them
    seen: dict[str, int] = {}
    placed = 0
    placeholder = PLACEHOLDER.resolve()
    for obj in gm.geometryObjects:
        link = model.frames[obj.parentFrame].name
        i = seen.get(link, 0)
        seen[link] = i + 1
        if (link, i) in meshes:
            if Path(obj.meshPath).resolve() != placeholder:
                return None  # not the object taken for this mesh: let the full parse decide
            obj.meshPath = meshes[(link, i)]
            placed += 1
    if placed != len(meshes):
        return None
    return gm
