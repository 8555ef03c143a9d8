"""Time-optimal retiming of a reference under joint and task-space limits (TOPP-RA), certified by
tracking. Needs Pinocchio and ``toppra`` (the ``[retime]`` extra); see :func:`retime`."""

try:
    import toppra  # noqa: F401
except ImportError as exc:  # pragma: no cover - depends on the installation
    raise ImportError(
        "planner.retiming needs the toppra package: pip install 'orientation-planner[retime]'"
    ) from exc

from planner.retiming.reference import RetimedReference
from planner.retiming.retime import retime
from planner.retiming.usage import LimitUsage

__all__ = ["LimitUsage", "RetimedReference", "retime"]
