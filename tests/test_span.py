"""The shared time span: every trajectory reports its times the same way, read-only."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planner.trajectories.baselines import RPYTrajectory, SlerpTrajectory
from planner.trajectories.orientation import AngleAxisTrajectory, OrientationSpline
from planner.trajectories.position import PositionSpline

R = Rotation.from_euler("xyz", [[0, 0, 0], [0.3, 0.1, 0.2], [0.1, 0.4, -0.2]]).as_matrix()

MAKERS = {
    "OrientationSpline": lambda: OrientationSpline([0.5, 1.5, 3.0], R, extrapolate="hold"),
    "AngleAxisTrajectory": lambda: AngleAxisTrajectory(R[0], R[1], 2.5, start_time=0.5),
    "SlerpTrajectory": lambda: SlerpTrajectory(R[0], R[1], 2.5, start_time=0.5),
    "RPYTrajectory": lambda: RPYTrajectory(R[0], R[1], 2.5, start_time=0.5),
    "PositionSpline": lambda: PositionSpline([0.5, 1.5, 3.0], np.zeros((3, 3))),
}


@pytest.mark.parametrize("name", sorted(MAKERS))
def test_span_accessors(name):
    traj = MAKERS[name]()
    t = traj.times
    assert t[0] == traj.start_time == 0.5
    assert traj.end_time == pytest.approx(3.0)
    assert traj.duration == pytest.approx(2.5)
    with pytest.raises(ValueError, match="read-only"):
        t[0] = 0.0
    assert traj.start_time == 0.5  # the trajectory's own times are untouched
    assert traj.extrapolate == ("hold" if name == "OrientationSpline" else None)
