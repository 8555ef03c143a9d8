# orientation-planner: the built-in demo of `python -m planner demo`.
# Five UR5 tool attitudes, given relative to the tool frame at the robot's home posture (frame
# home_tool: R_world = R_home R_i, rotations about the tool's own axes), 25 to 46 degrees apart.
# No positions: the tracker holds the tool where it starts and follows the attitude.
version: 1
description: UR5 tool attitudes around the home pose, tens of degrees apart
robot: ur5
frame: home_tool
method: exact
waypoints:
  - time: 0.0
    rpy_deg: [0, 0, 0]
  - time: 1.5
    rpy_deg: [25, 0, 0]
  - time: 3.0
    rpy_deg: [0, 25, 15]
  - time: 4.5
    rpy_deg: [-15, -5, -20]
  - time: 6.0
    rpy_deg: [0, 0, 0]
