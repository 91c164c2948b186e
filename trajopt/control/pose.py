"""Where the controller's pose comes from in a closed loop.

* :class:`TruePose`: the simulator's exact pose (an upper bound on what feedback can do).
* :class:`PozyxPose`: the thesis simulation (section 3.3): the latest UWB fix for ``x, y`` and the
  simulator's exact heading, since the simulated Pozyx gives no heading; optionally the known mean
  error of the fixes is subtracted.
* :class:`EkfPose`: wheel odometry fused with the UWB fixes by :class:`localize.Ekf` (section
  4.1.1), the known mean error subtracted: what a real robot can do.
"""

from __future__ import annotations

import abc
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.control.base import ControlError

if TYPE_CHECKING:
    from hwio.robot import Robot

Array = NDArray[np.float64]


class PoseSource(abc.ABC):
    """Turns what a robot reports into the pose fed to a controller."""

    name = "pose"

    @abc.abstractmethod
    def reset(self, robot: Robot, pose0: ArrayLike) -> None:
        """Start from the known initial pose ``pose0 = [x, y, theta]``."""

    @abc.abstractmethod
    def pose(self, robot: Robot) -> Array:
        """The pose estimate now; called once per control period."""


def _true_pose(robot: Any) -> Array:
    pose = getattr(robot, "true_pose", None)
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


class EkfPose(PoseSource):
    """Odometry (step counts) fused with UWB fixes by :class:`localize.Ekf`.

    Parameters
    ----------
    config : localize.EkfConfig, optional
        Filter tuning; by default the thesis noise model with the mean error of eq. 3.8-3.9
        subtracted from each fix and the exact arc motion model.
    sigma0 : float
        Standard deviation of the initial pose (m and rad alike).
    """

    name = "ekf"

    def __init__(self, config: Any = None, sigma0: float = 0.01) -> None:
        self.config = config
        self.sigma0 = float(sigma0)

    def reset(self, robot: Robot, pose0: ArrayLike) -> None:
        import localize
        from localize.ekf import THESIS_UWB_BIAS, EkfConfig
        from localize.odometry import Odometry, WheelGeometry

        config = self.config
        if config is None:
            config = EkfConfig(track_width=robot.track_width_m, uwb_bias=THESIS_UWB_BIAS,
                               model="arc")
        geometry = WheelGeometry(robot.track_width_m, robot.wheel_diameter_m, robot.steps_per_rev)
        self._odometry = Odometry(pose0, geometry, model="arc")
        odo = robot.read_odometry()
        self._odometry.update(odo.t_s, odo.left_steps, odo.right_steps)
        self._t = odo.t_s
        self.ekf = localize.Ekf(pose0, np.eye(3) * self.sigma0**2, config)

    def pose(self, robot: Robot) -> Array:
        odo = robot.read_odometry()
        if odo.t_s > self._t:  # the wheel speeds of the interval drive the prediction
            vw = self._odometry.update(odo.t_s, odo.left_steps, odo.right_steps)
            if vw is not None:
                self.ekf.predict(vw, dt=odo.t_s - self._t)
            self._t = odo.t_s
        fix = robot.read_uwb()
        if fix is not None:
            self.ekf.update([fix.x, fix.y])
        return self.ekf.x[:3]
