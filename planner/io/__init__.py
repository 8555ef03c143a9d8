"""Input and output files: waypoint files (:mod:`.waypoints`) and the atomic writer (:mod:`.files`)."""
