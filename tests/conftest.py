"""Shared test fixtures: seeded random generators, and the loaded robots (loaded once per session)."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator; every test that draws random numbers uses it (no global state)."""
    return np.random.default_rng(20221203)


@pytest.fixture(scope="session")
def ur5():
    import robots

    return robots.load("ur5")


ARM_JOINTS = (  # name, axis, origin of the joint in its parent link [m]
    ("j1", "0 0 1", "0 0 0.10"),
    ("j2", "0 1 0", "0 0.10 0.05"),
    ("j3", "0 1 0", "0 -0.08 0.40"),
    ("j4", "0 1 0", "0 0 0.35"),
    ("j5", "0 0 1", "0 0.09 0.05"),
    ("j6", "0 1 0", "0 0 0.09"),
)


def arm_urdf_text(velocity: float = 2.0) -> str:
    """A small UR-like 6-dof arm (boxes, no meshes) with a fixed flange frame 'flange'."""
    def link(name: str) -> str:
        return (f'<link name="{name}"><visual><geometry><box size="0.05 0.05 0.05"/></geometry></visual>'
                f'<collision><geometry><box size="0.05 0.05 0.05"/></geometry></collision>'
                f'<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" '
                f'iyz="0"/></inertial></link>')  # fmt: skip
    parts = ['<?xml version="1.0"?>', '<robot name="testarm">', link("base_link")]
    parent = "base_link"
    for i, (name, axis, origin) in enumerate(ARM_JOINTS, start=1):
        parts.append(link(f"link{i}"))
        parts.append(f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="link{i}"/>'
                     f'<origin xyz="{origin}" rpy="0 0 0"/><axis xyz="{axis}"/>'
                     f'<limit lower="-3.0" upper="3.0" velocity="{velocity}" effort="10"/>'
                     "</joint>")  # fmt: skip
        parent = f"link{i}"
    parts.append('<link name="flange"/>')
    parts.append('<joint name="flange_joint" type="fixed"><parent link="link6"/><child link="flange"/>'
                 '<origin xyz="0 0.08 0" rpy="-1.5708 0 0"/></joint>')  # fmt: skip
    parts.append("</robot>")
    return "\n".join(parts)


@pytest.fixture
def arm_urdf(tmp_path):
    """Path of :func:`arm_urdf_text` written into the test's folder."""
    path = tmp_path / "testarm.urdf"
    path.write_text(arm_urdf_text())
    return path
