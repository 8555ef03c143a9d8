"""Visualisation: Meshcat scenes of the robot, the reference, the waypoints and a run.

Only this package imports Meshcat. :mod:`planner.viz.scene` holds the scene recorder and the robot
scene.
"""

from __future__ import annotations

from planner.viz.scene import NODE_PATHS, RobotScene, SceneRecorder, show_tracking, waypoint_frames

__all__ = ["NODE_PATHS", "RobotScene", "SceneRecorder", "show_tracking", "waypoint_frames"]
