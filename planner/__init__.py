"""orientation-planner: end-effector attitude trajectories on SO(3) with exact rates, QP
differential IK on Pinocchio, and offline tracking validation.

Public names are imported lazily, so ``import planner`` stays light: the trajectory code needs only
numpy/scipy, and Pinocchio, Meshcat and matplotlib load only when the names that need them are used.
"""

from planner import _lazy

__version__ = "0.1.0"

# public name -> module that defines it (each module owns one concept)
_LAZY: dict[str, str] = {
    "errors": "planner.errors",
    "PlannerError": "planner.errors",
    "InputError": "planner.errors",
    "LimitError": "planner.errors",
    "SingularityError": "planner.errors",
    "ConvergenceError": "planner.errors",
    "QPSolveError": "planner.errors",
    "OrientationSample": "planner.trajectories.samples",
    "PoseSample": "planner.trajectories.samples",
    "so3": "planner.trajectories.so3",
    "OrientationSpline": "planner.trajectories.orientation",
    "AngleAxisTrajectory": "planner.trajectories.orientation",
    "WaypointSet": "planner.io.waypoints",
    "WaypointFileError": "planner.io.waypoints",
    "FileFormatError": "planner.io.safeload",
    "load_waypoints": "planner.io.waypoints",
    "parse_waypoints": "planner.io.waypoints",
    "PositionSample": "planner.trajectories.samples",
    "PositionSpline": "planner.trajectories.position",
    "PoseTrajectory": "planner.trajectories.pose",
    "SlerpTrajectory": "planner.trajectories.baselines",
    "RPYTrajectory": "planner.trajectories.baselines",
    "TimeAllocation": "planner.trajectories.timing",
    "allocate_times": "planner.trajectories.timing",
    "two_orientation_times": "planner.trajectories.timing",
    "spline_from_limits": "planner.trajectories.timing",
    "pose_from_limits": "planner.trajectories.timing",
    "ik": "planner.ik",
    "DifferentialIK": "planner.ik",
    "IKGains": "planner.ik",
    "OrientationTask": "planner.ik",
    "PositionTask": "planner.ik",
    "PostureTask": "planner.ik",
    "FrameTask": "planner.ik",
    "ConfigurationLimit": "planner.ik",
    "VelocityLimit": "planner.ik",
    "AccelerationLimit": "planner.ik",
    "LinearLimit": "planner.ik",
    "tracking": "planner.validation.tracking",
    "track": "planner.validation.tracking",
    "reference_for_robot": "planner.validation.tracking",
    "TrackingResult": "planner.validation.result",
    "Tolerances": "planner.validation.result",
    "report": "planner.validation.report",
    "write_report": "planner.validation.report",
    "format_summary": "planner.validation.report",
    "retiming": "planner.retiming",
    "retime": "planner.retiming",
    "RetimedReference": "planner.retiming",
    "LimitUsage": "planner.retiming",
    "collision": "planner.collision",
    "Obstacle": "planner.collision.geometry",
    "CollisionLimit": "planner.collision.limit",
    "CollisionSettings": "planner.collision.limit",
    "Clearances": "planner.collision.clearance",
    "clearances": "planner.collision.clearance",
    "ObstacleFileError": "planner.io.obstacles",
    "load_obstacles": "planner.io.obstacles",
    "parse_obstacles": "planner.io.obstacles",
    "write_report_page": "planner.validation.report_page",
    "PlotWorker": "planner.validation.plot_worker",
    "exports": "planner.io.exports",
    "ExportRefusedError": "planner.io.exports",
    "viz": "planner.viz",
    "RobotScene": "planner.viz",
    "show_tracking": "planner.viz",
    "sweep": "planner.sweep",
    "run_sweep": "planner.sweep.driver",
    "SweepResult": "planner.sweep.driver",
    "SweepSpec": "planner.sweep.spec",
    "SweepSpecError": "planner.sweep.spec",
    "load_sweep_spec": "planner.sweep.spec",
}

__all__ = sorted(_LAZY)


# the public API only in dir() (the lazily loaded names and __version__)
__getattr__, __dir__ = _lazy.attach(__name__, _LAZY, globals(), extra=("__version__",))
