"""The closed loop of section 5.3: a controller drives a robot, fed by a pose source."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt._checks import positive
from trajopt.control.base import Controller
from trajopt.control.pose import PoseSource, TruePose
from trajopt.control.reference import Reference
from trajopt.control.robot import Robot

Array = NDArray[np.float64]
logger = logging.getLogger(__name__)

#: Control period of the loop, s. The thesis gives none; 0.04 s is SimTwo's default script period
#: (assumed), which keeps the thesis point follower's K_prop = 30 stable.
DEFAULT_PERIOD_S = 0.04


@dataclass(frozen=True)
class ClosedLoopResult:
    """What one closed-loop run recorded, one row per control period.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Times from the start, s.
    true_pose : ndarray, shape (n, 3) or None
        The robot's true pose (simulated robots only).
    estimate : ndarray, shape (n, 3)
        The pose fed to the controller.
    wheels : ndarray, shape (n, 2)
        Commanded left and right wheel speeds, m/s.
    finished : bool
        The controller reported the reference driven before the time limit.
    duration_s : float
        Time until the controller finished (or the limit), s.
    """

    t: Array
    true_pose: Array | None
    estimate: Array
    wheels: Array
    finished: bool
    duration_s: float

    @property
    def driven(self) -> Array:
        """Positions driven: the true ones where known, else the estimates; shape (n, 2)."""
        return (self.true_pose if self.true_pose is not None else self.estimate)[:, :2].copy()


def run_closed_loop(
    robot: Robot,
    controller: Controller,
    reference: Reference,
    pose_source: PoseSource | None = None,
    pose0: ArrayLike | None = None,
    period_s: float = DEFAULT_PERIOD_S,
    time_limit_s: float | None = None,
) -> ClosedLoopResult:
    """Drive ``robot`` along ``reference`` with ``controller`` until it finishes.

    Each period: read the pose from ``pose_source``, log the true pose (if the robot has one), ask
    the controller for wheel speeds, send them, and let ``period_s`` pass (:meth:`Robot.sleep`).
    The robot is stopped at the end.

    Parameters
    ----------
    robot : Robot
        Real or simulated (:class:`hwio.Robot` fits the protocol); :class:`hwio.SimRobot` also
        exposes its true pose.
    controller : Controller
    reference : Reference
    pose_source : PoseSource, optional
        :class:`TruePose` by default.
    pose0 : array_like, optional
        The known start pose handed to the pose source; by default the reference's start with its
        heading.
    period_s : float
        Control period, s.
    time_limit_s : float, optional
        Give up after this long; twice the reference duration plus 60 s by default.

    Returns
    -------
    ClosedLoopResult

    Examples
    --------
    >>> from hwio import SimRobot
    >>> from trajopt.control import KanayamaTracker
    >>> ref = Reference.from_points([[0, 0], [0.2, 0]], speed=0.05)
    >>> res = run_closed_loop(SimRobot(start=(0, 0, 0)), KanayamaTracker(), ref)
    >>> res.finished, round(float(res.driven[-1, 0]), 2)
    (True, 0.2)
    """
    period_s = positive(period_s, "period_s")
    limit = 2.0 * reference.duration + 60.0 if time_limit_s is None else time_limit_s
    limit = positive(limit, "time_limit_s")
    source = pose_source if pose_source is not None else TruePose()
    start = reference.state(0.0)[:3] if pose0 is None else np.asarray(pose0, dtype=float)
    controller.reset(reference)
    source.reset(robot, start)
    has_truth = robot.true_pose is not None
    t0 = robot.time()
    rows_t: list[float] = []
    rows_true: list[Array] = []
    rows_est: list[Array] = []
    rows_cmd: list[tuple[float, float]] = []
    t = 0.0
    try:
        while t <= limit:
            estimate = source.pose(robot)
            command = controller.command(estimate, t)
            rows_t.append(t)
            rows_est.append(estimate)
            rows_cmd.append(command)
            if has_truth:
                rows_true.append(np.asarray(robot.true_pose, dtype=float))
            if controller.finished:
                break
            robot.set_wheel_speeds(*command)
            robot.sleep(period_s)
            t = robot.time() - t0
    finally:  # an error in the estimator or controller must not leave the wheels turning
        robot.stop()
    if not controller.finished:
        logger.warning("%s did not finish within %.1f s", controller.name, limit)
    return ClosedLoopResult(
        t=np.array(rows_t),
        true_pose=np.array(rows_true) if has_truth else None,
        estimate=np.array(rows_est),
        wheels=np.array(rows_cmd),
        finished=controller.finished,
        duration_s=float(t),
    )
