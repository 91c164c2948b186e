"""EkfPose in a closed loop: as shipped, and robust (calibrated at the start, the mean error and the
wheel ratio as states)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hwio import SimRobot
from hwio.sim import SimParams
from localize import EkfPose, InvalidInputError
from localize.ekf import THESIS_UWB_BIAS
from trajopt.control import KanayamaTracker, Reference, run_closed_loop

START = (0.67, 0.67, math.pi / 2)


def test_robust_ekf_calibrates_an_unknown_bias_at_the_start() -> None:
    off = (THESIS_UWB_BIAS[0] + 0.05, THESIS_UWB_BIAS[1])  # 5 cm from what the filter assumes
    params = SimParams(uwb_bias_m=off, left_diameter_scale=1.005, right_diameter_scale=0.995)
    ref = Reference.from_points([[0.67, 0.67], [0.67, 1.6], [1.3, 1.6]], speed=0.05)
    source = EkfPose.robust(calibrate_s=10.0)
    robot = SimRobot(params, start=START, seed=4)
    res = run_closed_loop(robot, KanayamaTracker(), ref, source, START)
    cal = source.calibration
    assert cal is not None and cal.used >= 90  # 10 s of fixes at 10 Hz, standing still
    sd = np.sqrt(np.diag(cal.bias_cov))
    assert np.all(np.abs(np.array(cal.bias) - off) < 4 * sd)
    assert np.all(np.abs(source.ekf.uwb_bias - off) < 0.02)  # carried as a state
    assert source.ekf.wheel_ratio < 0  # right wheel smaller: e = -1 %, heading drifts right
    assert res.true_pose is not None
    err = np.linalg.norm(res.estimate[-50:, :2] - res.true_pose[-50:, :2], axis=1)
    assert err.max() < 0.05
    robot = SimRobot(params, start=START, seed=4)
    naive = run_closed_loop(robot, KanayamaTracker(), ref, EkfPose(), START)
    assert naive.true_pose is not None  # the shipped filter's estimate is off by the bias
    off_x = naive.estimate[-50:, 0] - naive.true_pose[-50:, 0]
    assert abs(np.mean(off_x) - 0.05) < 0.02
    with pytest.raises(InvalidInputError, match="calibrate_s must be a finite number >= 0, got -1"):
        EkfPose(calibrate_s=-1)



def test_a_board_restart_resynchronises_the_odometry() -> None:
    from hwio.sim import Fault

    robot = SimRobot(start=START, seed=1, faults=(Fault("board_reset", 6.0, 0.5),))
    source = EkfPose()
    source.reset(robot, START)
    for _ in range(250):  # 10 s at 25 Hz; the board restarts at 6 s and boots for 0.5 s
        robot.set_wheel_speeds(0.1, 0.1)
        robot.sleep(0.04)
        pose = source.pose(robot)
    assert source.resyncs == 1
    assert np.hypot(*(pose[:2] - robot.true_pose[:2])) < 0.05  # no jump back towards the start
