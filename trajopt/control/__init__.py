"""Tracking controllers and the closed loop (thesis section 4.4 and 5.3, and stronger trackers).

One interface for all (:class:`Controller`: ``reset(reference)``, ``command(pose, t)`` ->
wheel speeds, ``finished``), fed a :class:`Reference` built from a :class:`trajopt.Trajectory`, a
:class:`trajopt.Path` at constant speed, or points.

Examples
--------
>>> from hwio import SimRobot
>>> from trajopt import thesis_spline
>>> from trajopt.control import KanayamaTracker, Reference, run_closed_loop
>>> ref = Reference.from_path(thesis_spline([[0, 0], [0.5, 0], [0.5, 0.5]]).path(), speed=0.05)
>>> res = run_closed_loop(SimRobot(start=(0, 0, 0)), KanayamaTracker(), ref)
>>> res.finished
True
"""

from trajopt.control.base import ControlError, Controller, InvalidPoseError, saturate
from trajopt.control.loop import DEFAULT_PERIOD_S, ClosedLoopResult, run_closed_loop
from trajopt.control.pose import PoseSource, PozyxPose, TruePose
from trajopt.control.reference import Reference
from trajopt.control.robot import Robot
from trajopt.control.thesis import PointFollower, SegmentFollower
from trajopt.control.trackers import KanayamaTracker, PurePursuit

__all__ = [
    "ClosedLoopResult",
    "ControlError",
    "Controller",
    "DEFAULT_PERIOD_S",
    "InvalidPoseError",
    "KanayamaTracker",
    "PointFollower",
    "PoseSource",
    "PozyxPose",
    "PurePursuit",
    "Reference",
    "Robot",
    "SegmentFollower",
    "TruePose",
    "run_closed_loop",
    "saturate",
]
