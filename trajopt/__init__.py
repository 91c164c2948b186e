"""Route to trajectory for the thesis robot.

A coverage route (waypoints in metres, e.g. ``grid.to_world(result.path)``) becomes something a
differential drive can follow:

- :func:`thesis_spline`: the thesis cubic spline with eq. 4.22 headings, sampled as in section 4.3;
- :class:`Trajectory`: a callable of time (pose, v, w, accelerations, wheel speeds), any builder's
  output and any controller's input;
- :func:`time_parametrize`: the fastest drive along a path within wheel speed and acceleration
  limits, with optional stops or slow zones at the waypoints (:class:`Dwell`);
- :func:`optimal_trajectory`: the minimum-time unicycle trajectory (CasADi, IPOPT) within a
  tolerance of every waypoint and inside the free cells;
- :func:`smooth_route` / :class:`CorridorSmoother`: QP corridor smoothing with OSQP (problem built
  once, updated per solve), and :func:`smooth_path_cvxpy`, the same QP in cvxpy;
- :func:`trajopt.plotting.plot_trajectory`: the trajectory over the grid, coloured by speed.
- robot geometry and assumed drive limits (:data:`TRACK_WIDTH_M`, :class:`Limits`).

``trajopt.control`` holds the tracking controllers.

Examples
--------
>>> import numpy as np, trajopt
>>> sp = trajopt.thesis_spline([[0.67, 0.67], [1.34, 0.67], [1.34, 1.34]])
>>> len(sp.samples)
20
"""

import logging

from trajopt.corridor import cells_of, in_boxes, on_free_cells, segment_boxes
from trajopt.errors import (
    InfeasibleError,
    InvalidLimitsError,
    InvalidTimeError,
    InvalidWaypointsError,
    TrajoptError,
)
from trajopt.optimal import OptimalResult, integrate_controls, optimal_trajectory
from trajopt.path import Path, wrap_angle
from trajopt.qp import (
    CorridorProblem,
    CorridorSmoother,
    QpSolution,
    SmoothedRoute,
    corridor_points,
    smooth_path,
    smooth_path_cvxpy,
    smooth_route,
)
from trajopt.robot_model import (
    ROBOT_LENGTH_M,
    ROBOT_WIDTH_M,
    STEPS_PER_REV,
    THESIS_SPEED_MPS,
    TRACK_WIDTH_M,
    WHEEL_ACCEL_MAX_MPS2,
    WHEEL_DIAMETER_M,
    WHEEL_SPEED_MAX_MPS,
    Limits,
    body_velocity,
    wheel_speeds,
)
from trajopt.spline import THESIS_SPACING_M, ThesisSpline, thesis_headings, thesis_spline
from trajopt.timing import Dwell, time_parametrize
from trajopt.trajectory import Drift, Spin, Trajectory, TrajectoryPoint

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = [
    "CorridorProblem",
    "CorridorSmoother",
    "Drift",
    "Dwell",
    "InfeasibleError",
    "InvalidLimitsError",
    "InvalidTimeError",
    "InvalidWaypointsError",
    "Limits",
    "OptimalResult",
    "Path",
    "QpSolution",
    "ROBOT_LENGTH_M",
    "ROBOT_WIDTH_M",
    "STEPS_PER_REV",
    "SmoothedRoute",
    "Spin",
    "THESIS_SPACING_M",
    "THESIS_SPEED_MPS",
    "TRACK_WIDTH_M",
    "ThesisSpline",
    "Trajectory",
    "TrajectoryPoint",
    "TrajoptError",
    "WHEEL_ACCEL_MAX_MPS2",
    "WHEEL_DIAMETER_M",
    "WHEEL_SPEED_MAX_MPS",
    "body_velocity",
    "time_parametrize",
    "cells_of",
    "corridor_points",
    "in_boxes",
    "integrate_controls",
    "on_free_cells",
    "optimal_trajectory",
    "segment_boxes",
    "smooth_path",
    "smooth_path_cvxpy",
    "smooth_route",
    "thesis_headings",
    "thesis_spline",
    "wheel_speeds",
    "wrap_angle",
]
