"""Where the controller's pose comes from in a closed loop.

* :class:`TruePose`: the simulator's exact pose (an upper bound on what feedback can do).
* :class:`PozyxPose`: the thesis simulation (section 3.3): the latest UWB fix for ``x, y`` and the
  simulator's exact heading, since the simulated Pozyx gives no heading; optionally the known mean
  error of the fixes is subtracted.

Any object with ``reset(robot, pose0)`` and ``pose(robot)`` is a pose source: the EKF's,
:class:`localize.EkfPose` (wheel odometry fused with the UWB fixes, section 4.1.1: what a real
robot can do), lives with the filter in :mod:`localize`, which trajopt does not import.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.control.base import ControlError
from trajopt.control.robot import Robot

Array = NDArray[np.float64]


class PoseSource(Protocol):
    """Turns what a robot reports into the pose fed to a controller (a structural type: any
    class with these methods is one)."""

    name: str

    def reset(self, robot: Robot, pose0: ArrayLike) -> None:
        """Start from the known initial pose ``pose0 = [x, y, theta]``."""

    def pose(self, robot: Robot) -> Array:
        """The pose estimate now; called once per control period."""


def _true_pose(robot: Robot) -> Array:
    pose = robot.true_pose
    if pose is None:
        raise ControlError(
            f"{type(robot).__name__} has no true_pose: this pose source needs a simulated robot"
        )
    return np.asarray(pose, dtype=float)


class TruePose(PoseSource):
    """The simulator's exact pose."""

    name = "true"

    def reset(self, robot: Robot, pose0: ArrayLike) -> None:
        _true_pose(robot)

    def pose(self, robot: Robot) -> Array:
        return _true_pose(robot)


class PozyxPose(PoseSource):
    """Thesis simulation: latest UWB fix for position (held between fixes), exact heading.

    Parameters
    ----------
    bias : (float, float)
        Mean error subtracted from each fix, m; ``(0, 0)`` feeds the raw fixes as the thesis did.
    """

    name = "pozyx"

    def __init__(self, bias: tuple[float, float] = (0.0, 0.0)) -> None:
        self.bias = (float(bias[0]), float(bias[1]))

    def reset(self, robot: Robot, pose0: ArrayLike) -> None:
        _true_pose(robot)
        self._xy = np.asarray(pose0, dtype=float)[:2].copy()

    def pose(self, robot: Robot) -> Array:
        fix = robot.read_uwb()
        if fix is not None:
            self._xy = np.array([fix.x - self.bias[0], fix.y - self.bias[1]])
        return np.array([self._xy[0], self._xy[1], _true_pose(robot)[2]])
