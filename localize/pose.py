"""The EKF as a pose source of a closed loop: wheel odometry fused with UWB fixes (Figure 4.1).

:class:`EkfPose` has the ``reset(robot, pose0)`` / ``pose(robot)`` methods of
``trajopt.control.PoseSource`` (a structural type, so localize needs no import of trajopt) and
reads any robot with the methods of :class:`SensorRobot` (``hwio.Robot`` fits).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from localize.ekf import THESIS_UWB_BIAS, Ekf, EkfConfig
from localize.gate import MedianGate
from localize.odometry import Odometry, WheelGeometry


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
    """What :class:`EkfPose` reads of a robot: its nominal geometry, step counts and UWB fixes."""

    track_width_m: float
    wheel_diameter_m: float
    steps_per_rev: int

    def read_odometry(self) -> _Steps: ...

    def read_uwb(self) -> _Fix | None: ...


class EkfPose:
    """Odometry (step counts) fused with UWB fixes by :class:`localize.Ekf`.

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
                 gate: MedianGate | None = None, record: bool = False) -> None:
        self.config = config
        self.sigma0 = float(sigma0)
        self.gate = gate
        self.record = record
        self.fixes: list[tuple[float, float] | None] = []
        self.covariances: list[NDArray[np.float64]] = []

    def reset(self, robot: SensorRobot, pose0: ArrayLike) -> None:
        """Start from the known pose ``pose0 = [x, y, theta]`` and the robot's step counts."""
        config = self.config
        if config is None:
            config = EkfConfig(track_width=robot.track_width_m, uwb_bias=THESIS_UWB_BIAS,
                               model="arc")
        geometry = WheelGeometry(robot.track_width_m, robot.wheel_diameter_m, robot.steps_per_rev)
        self._odometry = Odometry(pose0, geometry, model="arc")
        odo = robot.read_odometry()
        self._odometry.update(odo.t_s, odo.left_steps, odo.right_steps)
        self._t = odo.t_s
        self.ekf = Ekf(pose0, np.eye(3) * self.sigma0**2, config)
        if self.gate is not None:
            self.gate.reset()
        self.fixes.clear()
        self.covariances.clear()

    def pose(self, robot: SensorRobot) -> NDArray[np.float64]:
        """Predict with the wheel speeds since the last call, correct with a new fix."""
        odo = robot.read_odometry()
        if odo.t_s > self._t:  # the wheel speeds of the interval drive the prediction
            vw = self._odometry.update(odo.t_s, odo.left_steps, odo.right_steps)
            if vw is not None:
                self.ekf.predict(vw, dt=odo.t_s - self._t)
            self._t = odo.t_s
        fix = robot.read_uwb()
        if fix is not None and (self.gate is None or self.gate((fix.x, fix.y))):
            self.ekf.update([fix.x, fix.y])
        if self.record:
            self.fixes.append(None if fix is None else (fix.x, fix.y))
            self.covariances.append(self.ekf.P[:3, :3])
        return self.ekf.x[:3]
