"""The mission's robot adapter: the :class:`hwio.Robot` and its EKF pose, observations in,
wheel commands out, and the pace of a simulation.

The mission uses only the robot interface: the forward range sensor, the collision flag and the
real-time flag are :class:`hwio.Robot` capabilities with declared defaults, so a robot without a
range sensor is known as one (and said so at start), never silently unguarded.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

import hwio
from localize import EkfPose
from radscan.core import Command, Observation

log = logging.getLogger(__name__)

Array = NDArray[np.float64]


class RobotIO:
    """``robot`` with its pose estimate ``source``; safe to stop from any thread.

    Parameters
    ----------
    robot : hwio.Robot
    source : localize.EkfPose
        Already reset to the robot's start pose (or restored from a checkpoint).
    estop : threading.Event
        Once set, every command sent is (0, 0).
    speedup : float or None
        How much faster than real time a simulated robot runs (None: as fast as it computes).
    """

    def __init__(self, robot: hwio.Robot, source: EkfPose, estop: threading.Event,
                 speedup: float | None) -> None:
        self.robot, self.source = robot, source
        self.has_range = robot.forward_range() is not None
        self.command: Command = (0.0, 0.0)
        self._estop = estop
        self._speedup = speedup
        self._lock = threading.Lock()
        self._wall0, self._sim0 = time.perf_counter(), robot.time()

    def capabilities(self) -> dict[str, Any]:
        """What the report says of the robot."""
        return {"kind": type(self.robot).__name__, "range_sensor": self.has_range,
                "real_time": self.robot.real_time}

    def time(self) -> float:
        return self.robot.time()

    def pose(self) -> Array:
        """The EKF pose now (fuses the odometry and UWB since the last call)."""
        return self.source.pose(self.robot)

    def observe(self, t: float, pose: Array, paused: bool) -> Observation:
        """The rest of this control period's observation at robot time ``t`` (the pose read
        first, at ``t``)."""
        robot = self.robot
        odo = robot.read_odometry()
        return Observation(t=t, pose=pose, steps=(odo.left_steps, odo.right_steps),
                           range_m=robot.forward_range() if self.has_range else None,
                           collided=robot.take_collision(), paused=paused)

    def read_counter(self) -> hwio.GeigerReading | None:
        """The counter's newest reading."""
        return self.robot.read_geiger()

    def send(self, command: Command) -> None:
        with self._lock:
            if self._estop.is_set():
                command = (0.0, 0.0)
            self.robot.set_wheel_speeds(*command)
        self.command = command

    def stop(self) -> None:
        with self._lock:
            self.robot.stop()
        self.command = (0.0, 0.0)

    def wait(self, period_s: float, paused: bool) -> None:
        """Let one control period pass; a simulation keeps to its speed-up in wall time."""
        robot = self.robot
        robot.sleep(period_s)
        if robot.real_time:
            return
        if self._speedup is None:
            if paused:  # a paused simulation waits in real time, not flat out
                time.sleep(period_s)
            return
        ahead = (robot.time() - self._sim0) / self._speedup - (time.perf_counter() - self._wall0)
        if ahead > 0:
            time.sleep(ahead)
