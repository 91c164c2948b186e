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
import math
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
    gate_m : float or None
        Hold the last position instead of a fix farther than this from the median of the last 5
        (:class:`localize.MedianGate`, thesis Figure 4.1); None takes every fix.
    """

    name = "pozyx"

    def __init__(self, bias: tuple[float, float] = (0.0, 0.0), gate_m: float | None = None
                 ) -> None:
        self.bias = (float(bias[0]), float(bias[1]))
        self.gate_m = gate_m

    def reset(self, robot: Robot, pose0: ArrayLike) -> None:
        from localize import MedianGate

        _true_pose(robot)
        self._xy = np.asarray(pose0, dtype=float)[:2].copy()
        self._gate = None if self.gate_m is None else MedianGate(window=5, threshold=self.gate_m)

    def pose(self, robot: Robot) -> Array:
        fix = robot.read_uwb()
        if fix is not None and (self._gate is None or self._gate((fix.x, fix.y))):
            self._xy = np.array([fix.x - self.bias[0], fix.y - self.bias[1]])
        return np.array([self._xy[0], self._xy[1], _true_pose(robot)[2]])


class EkfPose(PoseSource):
    """Odometry (step counts) fused with UWB fixes by :class:`localize.Ekf`.

    As shipped (the defaults) the filter trusts its model: the thesis's mean error of eq. 3.8-3.9
    is subtracted from each fix, R is eq. 3.10, the odometry is taken as exact up to ``sigma_o``
    and no fix is gated. :meth:`robust` makes the variant for a robot whose Pozyx and wheels are
    not the model's kind (benchmark ``mismatch``).

    Parameters
    ----------
    config : localize.EkfConfig, optional
        Filter tuning; by default the thesis noise model with the mean error of eq. 3.8-3.9
        subtracted from each fix and the exact arc motion model.
    sigma0 : float
        Standard deviation of the initial pose (m and rad alike).
    calibrate_s : float
        Stand still at the known start pose this long before driving and calibrate the fixes
        against it (:func:`localize.calibrate_uwb`): the mean error becomes a filter state with
        the calibration's uncertainty, and R the measured noise. 0: no calibration.
    """

    name = "ekf"

    def __init__(self, config: Any = None, sigma0: float = 0.01, *, calibrate_s: float = 0.0
                 ) -> None:
        self.config = config
        self.sigma0 = float(sigma0)
        if not (math.isfinite(calibrate_s) and calibrate_s >= 0):
            raise ControlError(f"calibrate_s must be a finite number >= 0, got {calibrate_s!r}")
        self.calibrate_s = float(calibrate_s)
        self.calibration: Any = None
        """The :class:`localize.UwbCalibration` of the last reset (None without one)."""

    @classmethod
    def robust(cls, calibrate_s: float = 20.0, bias_sigma0: float = 0.1) -> EkfPose:
        """The filter for a Pozyx of unknown bias and noise on wheels of unknown diameters.

        The mean error of the fixes is a state, calibrated at the start when ``calibrate_s`` > 0
        and otherwise starting from the thesis value with the prior ``bias_sigma0`` (so the
        covariance covers it); the odometry's heading error from unequal wheels is a state too,
        which lets the filter trust the wheels more (``sigma_o`` 0.005 m/s instead of 0.01); a
        chi-square gate at 0.999 drops outliers. Measured in ``python -m benchmarks mismatch``.
        """
        from localize.ekf import THESIS_UWB_BIAS, EkfConfig

        config = EkfConfig(sigma_o=0.005, uwb_bias=THESIS_UWB_BIAS, estimate_bias=True,
                           bias_sigma0=bias_sigma0, estimate_wheel_ratio=True,
                           gate_probability=0.999, model="arc")
        return cls(config, calibrate_s=calibrate_s)

    def reset(self, robot: Robot, pose0: ArrayLike) -> None:
        import dataclasses

        import localize
        from localize.ekf import THESIS_UWB_BIAS, EkfConfig
        from localize.odometry import Odometry, WheelGeometry

        config = self.config
        if config is None:
            config = EkfConfig(uwb_bias=THESIS_UWB_BIAS, model="arc")
        config = dataclasses.replace(config, track_width=robot.track_width_m)
        if self.calibrate_s > 0:
            cal = self.calibration = _calibrate(robot, pose0, self.calibrate_s)
            config = dataclasses.replace(
                config, uwb_bias=cal.bias, estimate_bias=True, uwb_R=cal.noise_cov.tolist(),
                bias_sigma0=math.sqrt(float(np.linalg.eigvalsh(cal.bias_cov)[-1])),
            )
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


def _calibrate(robot: Robot, pose0: ArrayLike, seconds: float) -> Any:
    """Stand still at the known ``pose0`` for ``seconds`` and calibrate the fixes against it."""
    import localize

    robot.stop()
    fixes = []
    end = robot.time() + seconds
    while robot.time() < end:
        robot.sleep(0.05)
        fix = robot.read_uwb()
        if fix is not None:
            fixes.append((fix.x, fix.y))
    truth = np.tile(np.asarray(pose0, dtype=float)[:2], (len(fixes), 1))
    return localize.calibrate_uwb(np.array(fixes).reshape(-1, 2), truth)
