"""Collision-aware tracking end to end: a reference that would drive the forearm into a table is tracked
without penetration and the verdict names the pair and time; a free-space run gives the same figures
as without the limit; the clearances agree with coal on the meshes; a start in collision is a failing
reason, not a QP failure; the verdict survives save/load."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from planner.collision.clearance import clearances, mesh_scene
from planner.collision.geometry import Obstacle
from planner.collision.limit import CollisionLimit
from planner.errors import InputError
from planner.ik import DifferentialIK
from planner.trajectories.orientation import OrientationSpline
from planner.validation.result import TrackingResult
from planner.validation.tracking import track

# a table under the UR5's forearm (x from 0.2 to 0.45 m, top at z = 0.15 m): the tool's swing below
# drives the forearm through it
TABLE = Obstacle.box("table", [0.25, 1.0, 0.1], [0.325, 0.1, 0.1])


@pytest.fixture(scope="module")
def swing(ur5):
    """Tool pitched +-0.9 rad about the world y axis and back, 4.5 s (orientation only: the arm is
    redundant, so it can hold the attitude and still avoid the table)."""
    R_home, _ = DifferentialIK(ur5).tool_pose(ur5.q_home)
    rots = [pin.exp3(np.array(w)) @ R_home for w in ([0, 0, 0], [0, 0.9, 0], [0, -0.9, 0], [0, 0, 0])]
    return OrientationSpline([0.0, 1.5, 3.0, 4.5], np.array(rots))


@pytest.fixture(scope="module")
def free_run(ur5, swing):
    return track(ur5, swing, position="free")


@pytest.fixture(scope="module")
def guarded_run(ur5, swing):
    return track(ur5, swing, position="free", obstacles=[TABLE], self_collision=True)


def test_without_the_limit_the_forearm_enters_the_table(ur5, free_run):
    """The scenario is real: the same reference without the limit penetrates, and the clearances say
    which pair and when."""
    c = clearances(ur5, CollisionLimit(ur5, [TABLE], self_collision=True), free_run.t, free_run.q)
    assert c.min_clearance < -0.02
    assert not c.collision_free
    reasons = c.reasons()
    assert reasons[0].startswith("collision: forearm_link_0-table in contact or penetrating")
    assert " at t = " in reasons[0]


def test_with_the_limit_no_penetration_and_the_attitude_held(guarded_run, free_run):
    s = guarded_run.summary()
    assert s["collision_free"] and s["min_clearance"] > 0.0
    assert s["closest_pair"] == "forearm_link_0-table"
    assert guarded_run.t[0] <= s["closest_time"] <= guarded_run.t[-1]
    assert guarded_run.clearance.lower_bound.min() >= guarded_run.clearance.safety_distance - 1e-4
    assert s["passed"], s["reasons"]  # redundancy used: the attitude is still within tolerance
    assert s["orientation_error_max"] < 1e-3
    assert not np.allclose(guarded_run.q, free_run.q)  # the arm did deviate


def test_free_space_run_gives_the_same_figures(ur5, swing):
    """Self-collision only, and nothing close: no row is ever active, so the run is the same to the bit."""
    plain = track(ur5, swing, position="hold", duration=1.0)
    guarded = track(ur5, swing, position="hold", duration=1.0, self_collision=True)
    np.testing.assert_array_equal(plain.q, guarded.q)
    a, b = plain.summary(), guarded.summary()
    for key in ("orientation_error_max", "orientation_error_rms", "position_error_max", "passed"):
        assert a[key] == b[key]
    assert b["collision_free"] and b["min_clearance"] > guarded.clearance.safety_distance


def test_clearances_agree_with_coal_on_the_meshes(ur5, guarded_run):
    """Brute force on every 10th tick: no pair's mesh distance is below the verdict's minimum for it, the
    exact pairs' minima are attained, and the capsule bound is never above the mesh distance."""
    lim = CollisionLimit(ur5, [TABLE], self_collision=True)
    c = guarded_run.clearance
    gm, index = mesh_scene(ur5, lim)
    gd, data = pin.GeometryData(gm), ur5.model.createData()
    for k in range(0, len(guarded_run), 10):
        pin.updateGeometryPlacements(ur5.model, data, gm, gd, guarded_run.q[k])
        mesh = np.array([pin.computeDistance(gm, gd, i).min_distance for i in index])
        assert np.all(mesh >= c.pair_lower - 1e-9)
        assert np.all(lim.body_distances(guarded_run.q[k]) <= mesh + 1e-6)
    for p in np.flatnonzero(c.certified):
        k = int(np.argmin(np.abs(guarded_run.t - c.pair_time[p])))
        pin.updateGeometryPlacements(ur5.model, data, gm, gd, guarded_run.q[k])
        assert pin.computeDistance(gm, gd, index[p]).min_distance == pytest.approx(c.pair_min[p], abs=1e-12)
    assert 0.0 <= c.approximation_error < 0.1


def test_start_in_collision_is_a_reason_not_a_qp_failure(ur5, swing):
    inside = Obstacle("block", "sphere", (0.08,), None, DifferentialIK(ur5).tool_pose(ur5.q_home)[1])
    res = track(ur5, swing, q0=ur5.q_home, duration=0.05, obstacles=[inside])
    s = res.summary()
    assert s["fallbacks"] == 0
    assert not s["collision_free"] and not s["passed"]
    assert any("(the start configuration)" in r and "-block" in r for r in s["reasons"])


def test_clearance_survives_save_and_load(guarded_run, tmp_path):
    guarded_run.save(tmp_path)
    back = TrackingResult.load(tmp_path)
    assert back.summary()["pair_clearances"] == guarded_run.summary()["pair_clearances"]
    np.testing.assert_array_equal(back.clearance.lower_bound, guarded_run.clearance.lower_bound)


def test_collision_settings_need_something_to_avoid(ur5, swing):
    with pytest.raises(InputError, match=r"collision= settings need obstacles= or self_collision=True"):
        track(ur5, swing, duration=0.01, collision={"safety_distance": 0.01})
    with pytest.raises(InputError, match=r"unknown collision setting 'margin'; known: safety_distance"):
        track(ur5, swing, duration=0.01, self_collision=True, collision={"margin": 0.01})
    with pytest.raises(InputError, match=r"collision must be a CollisionSettings or a dict, got int"):
        track(ur5, swing, duration=0.01, self_collision=True, collision=3)


def test_readme_collision_example_prints_what_the_readme_says(capsys, monkeypatch, tmp_path):
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = text.split("<!-- section: collision -->")[1].split("<!-- /section: collision -->")[0]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    expected = re.search(r"```text\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README collision", "exec"), {})
    assert capsys.readouterr().out == expected


def test_scene_draws_the_obstacles_and_marks_the_closest_pair(ur5, guarded_run):
    from planner.viz import show_tracking

    scene = show_tracking(guarded_run, ur5, obstacles=[TABLE])
    paths = scene.recorder.paths()
    assert "/meshcat/obstacles/table" in paths
    a, b, _ = guarded_run.clearance.closest
    assert f"/meshcat/collision/closest/{a}-{b}/segment" in paths
    p = scene.recorder.transform(f"/meshcat/collision/closest/{a}-{b}/b")[:3, 3]
    np.testing.assert_allclose(p, guarded_run.clearance.closest_points[1])


def test_validate_with_an_obstacle_file_and_margins(capsys, tmp_path):
    from planner import cli

    plan = tmp_path / "plan.yaml"
    plan.write_text("robot: ur5\nframe: home_tool\nwaypoints:\n  - {time: 0, rpy_deg: [0, 0, 0]}\n"
                    "  - {time: 0.3, rpy_deg: [5, 0, 0]}\n")  # fmt: skip
    scene = tmp_path / "scene.yaml"
    scene.write_text("obstacles:\n  - {name: table, box: [1.6, 1.6, 0.05], position: [0, 0, -0.025], "
                     "ignore: [shoulder_link]}\n")  # fmt: skip
    out = tmp_path / "out"
    code = cli.main(["validate", str(plan), "--out", str(out), "--obstacles", str(scene), "--safety-distance",
                     "0.05", "--influence-distance", "0.2"])  # fmt: skip
    text = capsys.readouterr().out
    report = __import__("json").loads((out / "report.json").read_text())
    assert code == 1  # the upper arm is within 5 cm of the table at home: the stricter margin fails
    assert report["safety_distance"] == 0.05 and "upper_arm_link_0-table" in report["pair_clearances"]
    assert any(r.startswith("safety distance violated: upper_arm_link_0-table") for r in report["reasons"])
    assert "min clearance (meshes)" in text and (out / "clearance.png").is_file()
    code = cli.main(["validate", str(plan), "--out", str(out), "--obstacles", str(tmp_path / "nope.yaml")])
    assert code == 2
    assert "cannot read obstacle file" in capsys.readouterr().err


def test_scene_draws_every_shape(ur5):
    from planner.io.obstacles import parse_obstacles
    from planner.viz import RobotScene

    stl = ur5.collision_model.geometryObjects[4].meshPath
    obs = parse_obstacles(
        "- {name: box, box: [1, 1, 0.1], position: [0, 0, -0.05]}\n"
        "- {name: ball, sphere: 0.05, position: [0.4, 0.3, 0.4]}\n"
        "- {name: post, cylinder: [0.04, 0.6], position: [-0.4, 0.3, 0.3]}\n"
        "- {name: bar, capsule: [0.03, 0.5], position: [0.4, -0.4, 0.5]}\n"
        "- {name: wall, plane: [-1, 0, 0, -0.9]}\n"
        f"- {{name: part, mesh: {stl}, position: [1, 0, 0]}}\n"
    )
    scene = RobotScene(ur5)
    scene.add_obstacles(obs)
    paths = set(scene.recorder.paths())
    for node in ("box", "ball", "post/body", "bar/body", "bar/a", "bar/b", "wall", "part"):
        assert f"/meshcat/obstacles/{node}" in paths
    np.testing.assert_allclose(scene.recorder.transform("/meshcat/obstacles/wall")[:3, 3], [0.905, 0, 0])
    np.testing.assert_allclose(scene.recorder.transform("/meshcat/obstacles/bar")[:3, 3], [0.4, -0.4, 0.5])
    # the capsule's end caps are placed in its own frame
    np.testing.assert_allclose(scene.recorder.transform("/meshcat/obstacles/bar/b")[:3, 3], [0, 0, 0.25])


def test_the_one_call_collision_loop_gives_the_general_loop_s_run(ur5, swing, monkeypatch):
    """The loop's one-call collision tick (the box solve, the rows and their check compiled; the general
    tick only where the rows bind) gives the run of the general loop: the same commands, errors,
    fallbacks and relaxed ticks. On this swing the damper binds, so both paths are taken."""
    import planner.validation.tracking as T

    seen = {"fused": 0, "general": 0}
    plain_loop, general_tick = T._Run._loop_plain, T._Run._general_tick

    def counting_loop(self, clock, progress, limit=None):
        seen["fused"] += limit is not None
        return plain_loop(self, clock, progress, limit)

    def counting_tick(self, *args, **kwargs):
        seen["general"] += 1
        return general_tick(self, *args, **kwargs)

    monkeypatch.setattr(T._Run, "_loop_plain", counting_loop)
    monkeypatch.setattr(T._Run, "_general_tick", counting_tick)
    kw = {"position": "free", "obstacles": [TABLE], "self_collision": True, "duration": 2.0}
    fused = track(ur5, swing, **kw)
    assert seen["fused"] == 1 and 0 < seen["general"] < len(fused.t)  # binding ticks: the general tick
    monkeypatch.setattr(T, "_fused_collision", lambda ik: None)
    general = track(ur5, swing, **kw)
    for name in ("q", "v", "orientation_error", "fallback", "angular_velocity"):
        np.testing.assert_array_equal(getattr(fused, name), getattr(general, name), err_msg=name)
    assert fused.clearance.relaxed_ticks == general.clearance.relaxed_ticks
    np.testing.assert_array_equal(fused.clearance.pair_min, general.clearance.pair_min)


def test_only_a_lone_collision_limit_takes_the_one_call_loop(ur5):
    """A subclass (it may change the rows), a second general limit or an arm whose chain is not compiled
    keep the general loop."""
    from planner.ik import LinearLimit
    from planner.validation.tracking import _fused_collision

    limit = CollisionLimit(ur5, [TABLE], self_collision=True)
    assert _fused_collision(DifferentialIK(ur5, limits=[limit])) is limit

    class Shifted(CollisionLimit):
        pass

    assert _fused_collision(DifferentialIK(ur5, limits=[Shifted(ur5, [TABLE])])) is None
    wall = LinearLimit(np.zeros((1, ur5.nv)), [1.0], name="wall")
    assert _fused_collision(DifferentialIK(ur5, limits=[limit, wall])) is None
    limit.kinematics.compiled = False
    assert _fused_collision(DifferentialIK(ur5, limits=[limit])) is None
