"""The EKF as a pose source of a closed loop: wheel odometry fused with UWB fixes (Figure 4.1).

:class:`EkfPose` has the ``reset(robot, pose0)`` / ``pose(robot)`` methods of
``trajopt.control.PoseSource`` (a structural type, so localize needs no import of trajopt) and
reads any robot with the methods of :class:`SensorRobot` (``hwio.Robot`` fits).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from localize.ekf import THESIS_UWB_BIAS, Ekf, EkfConfig
from localize.errors import InvalidInputError
from localize.gate import MedianGate
from localize.metrics import UwbCalibration, calibrate_uwb
from localize.odometry import Odometry, WheelGeometry

log = logging.getLogger(__name__)

MAX_WHEEL_SPEED_MPS = 1.0
"""A step-count change faster than this (five times the thesis robot's top speed) is a jump: the
motor board restarted and counts from 0 again."""


class _Steps(Protocol):
    @property
    def t_s(self) -> float: ...

    @property
    def left_steps(self) -> int: ...

    @property
    def right_steps(self) -> int: ...


class _Fix(Protocol):
    @property
    def x(self) -> float: ...

    @property
    def y(self) -> float: ...


class SensorRobot(Protocol):
    """What :class:`EkfPose` reads of a robot: its nominal geometry, step counts and UWB fixes,
    and (to calibrate at the start) its clock, letting time pass and stopping."""

    track_width_m: float
    wheel_diameter_m: float
    steps_per_rev: int

    def read_odometry(self) -> _Steps: ...

    def read_uwb(self) -> _Fix | None: ...

    def time(self) -> float: ...

    def sleep(self, seconds: float) -> None: ...

    def stop(self) -> None: ...


class EkfPose:
    """Odometry (step counts) fused with UWB fixes by :class:`localize.Ekf`.

    As shipped (the defaults) the filter trusts its model: the thesis's mean error of eq. 3.8-3.9
    is subtracted from each fix, R is eq. 3.10 and the odometry is taken as exact up to
    ``sigma_o``. :meth:`robust` makes the variant for a robot whose Pozyx and wheels are not the
    model's kind (benchmark ``mismatch``).

    Parameters
    ----------
    config : EkfConfig, optional
        Filter tuning; by default the thesis noise model with the mean error of eq. 3.8-3.9
        subtracted from each fix, the robot's track width and the exact arc motion model.
    sigma0 : float
        Standard deviation of the initial pose (m and rad alike).
    gate : MedianGate, optional
        The median gate of Figure 4.1: every fix enters it, and only those it accepts reach the
        filter (the filter's own chi-square gate still applies).
    record : bool
        Keep each period's fix (``fixes``: ``(x, y)`` or None) and pose covariance
        (``covariances``), for reports.
    calibrate_s : float
        Stand still at the known start pose this long before driving and calibrate the fixes
        against it (:func:`localize.calibrate_uwb`): the mean error becomes a filter state with
        the calibration's uncertainty, and R the measured noise. 0: no calibration.

    Examples
    --------
    >>> from hwio import SimRobot
    >>> from trajopt.control import KanayamaTracker, Reference, run_closed_loop
    >>> ref = Reference.from_points([[0.67, 0.67], [0.67, 1.2]], speed=0.05)
    >>> source = EkfPose(gate=MedianGate(window=5, threshold=0.3), record=True)
    >>> run = run_closed_loop(SimRobot(start=(0.67, 0.67, np.pi / 2), seed=1), KanayamaTracker(),
    ...                       ref, source, pose0=(0.67, 0.67, np.pi / 2))
    >>> run.finished, len(source.covariances) == len(run.t)
    (True, True)
    """

    name = "ekf"

    def __init__(self, config: EkfConfig | None = None, sigma0: float = 0.01,
                 gate: MedianGate | None = None, record: bool = False,
                 calibrate_s: float = 0.0) -> None:
        if not (math.isfinite(calibrate_s) and calibrate_s >= 0):
            raise InvalidInputError(
                f"calibrate_s must be a finite number >= 0, got {calibrate_s!r}"
            )
        self.config = config
        self.sigma0 = float(sigma0)
        self.gate = gate
        self.record = record
        self.calibrate_s = float(calibrate_s)
        self.fixes: list[tuple[float, float] | None] = []
        self.covariances: list[NDArray[np.float64]] = []
        self.calibration: UwbCalibration | None = None
        """What the last reset calibrated (None without ``calibrate_s``)."""

    @classmethod
    def robust(cls, calibrate_s: float = 20.0, bias_sigma0: float = 0.1,
               record: bool = False) -> EkfPose:
        """The filter for a Pozyx of unknown bias and noise on wheels of unknown diameters.

        The mean error of the fixes is a state, calibrated at the start when ``calibrate_s`` > 0
        and otherwise starting from the thesis value with the prior ``bias_sigma0`` (so the
        covariance covers it); the odometry's heading error from unequal wheels is a state too,
        which lets the filter trust the wheels more (``sigma_o`` 0.005 m/s instead of 0.01); a
        chi-square gate at 0.999 drops outliers. Measured in ``python -m benchmarks mismatch``.

        Examples
        --------
        >>> EkfPose.robust().config.estimate_wheel_ratio
        True
        """
        config = EkfConfig(sigma_o=0.005, uwb_bias=THESIS_UWB_BIAS, estimate_bias=True,
                           bias_sigma0=bias_sigma0, estimate_wheel_ratio=True,
                           gate_probability=0.999, model="arc")
        return cls(config, record=record, calibrate_s=calibrate_s)

    def reset(self, robot: SensorRobot, pose0: ArrayLike) -> None:
        """Start from the known pose ``pose0 = [x, y, theta]`` and the robot's step counts."""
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
        self._geometry = geometry
        self.ekf = Ekf(pose0, np.eye(3) * self.sigma0**2, config)
        self._t: float = 0.0
        self._steps: tuple[int, int] = (0, 0)
        self.resyncs = 0
        """Times the step counts jumped (a motor-board restart) and the odometry re-synchronised."""
        self._resync(robot.read_odometry())
        if self.gate is not None:
            self.gate.reset()
        self.fixes.clear()
        self.covariances.clear()

    def pose(self, robot: SensorRobot) -> NDArray[np.float64]:
        """Predict with the wheel speeds since the last call, correct with a new fix."""
        odo = robot.read_odometry()
        if odo.t_s > self._t and self._jumped(odo):
            log.warning("step counts jumped to (%d, %d) at t = %.2f s: the motor board restarted? "
                        "odometry re-synchronised", odo.left_steps, odo.right_steps, odo.t_s)
            self.resyncs += 1
            self._resync(odo)
        elif odo.t_s > self._t:  # the wheel speeds of the interval drive the prediction
            vw = self._odometry.update(odo.t_s, odo.left_steps, odo.right_steps)
            if vw is not None:
                self.ekf.predict(vw, dt=odo.t_s - self._t)
            self._t = odo.t_s
            self._steps = (odo.left_steps, odo.right_steps)
        fix = robot.read_uwb()
        if fix is not None and (self.gate is None or self.gate((fix.x, fix.y))):
            self.ekf.update([fix.x, fix.y])
        if self.record:
            self.fixes.append(None if fix is None else (fix.x, fix.y))
            self.covariances.append(self.ekf.P[:3, :3])
        return self.ekf.x[:3]


    def _jumped(self, odo: _Steps) -> bool:
        """Steps that no wheel can make in the time: the board restarted and counts from 0."""
        limit = MAX_WHEEL_SPEED_MPS * (odo.t_s - self._t) / self._geometry.metres_per_step + 2
        jump = max(abs(odo.left_steps - self._steps[0]), abs(odo.right_steps - self._steps[1]))
        return jump > limit

    def _resync(self, odo: _Steps) -> None:
        """Take the step counts as they are now, from the filter's pose, without moving."""
        self._odometry = Odometry(self.ekf.x[:3], self._geometry, model="arc")
        self._odometry.update(odo.t_s, odo.left_steps, odo.right_steps)
        self._t, self._steps = odo.t_s, (odo.left_steps, odo.right_steps)


def _calibrate(robot: SensorRobot, pose0: ArrayLike, seconds: float) -> UwbCalibration:
    """Stand still at the known ``pose0`` for ``seconds`` and calibrate the fixes against it."""
    robot.stop()
    fixes = []
    end = robot.time() + seconds
    while robot.time() < end:
        robot.sleep(0.05)
        fix = robot.read_uwb()
        if fix is not None:
            fixes.append((fix.x, fix.y))
    truth = np.tile(np.asarray(pose0, dtype=float)[:2], (len(fixes), 1))
    return calibrate_uwb(np.array(fixes).reshape(-1, 2), truth)

