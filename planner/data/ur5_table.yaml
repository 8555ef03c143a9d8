# The demo's environment: a table under the UR5 (top at z = 0, where the base stands).
# The base link is fixed to the world and never paired with obstacles; the shoulder only turns about
# the vertical, so its distance to the table cannot change: it is left out too.
obstacles:
  - name: table
    box: [1.6, 1.6, 0.05]         # full sizes [m]
    position: [0.0, 0.0, -0.025]  # centre [m], world
    ignore: [shoulder_link]
