"""Tests of the simulated robot: kinematics, limits, quantisation, sensors, errors, seeding."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hwio import SimRobot
from hwio.robot import Robot
from hwio.sim import THESIS_UWB_BIAS_M, THESIS_UWB_COV_M2, SimConfigError, SimParams

speeds = st.floats(-0.3, 0.3, allow_nan=False)
poses = st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-3.1, 3.1))
durations = st.floats(0.0, 3.0)


def test_is_a_robot() -> None:
    assert isinstance(SimRobot(), Robot)


@settings(max_examples=25)
@given(start=poses, seconds=durations)
def test_zero_wheel_speeds_keep_the_pose(start: tuple[float, float, float], seconds: float) -> None:
    robot = SimRobot(start=start, seed=0)
    robot.sleep(seconds)
    np.testing.assert_allclose(robot.true_pose[:2], start[:2])
    turned = math.remainder(robot.true_pose[2] - start[2], 2 * math.pi)
    assert math.isclose(turned, 0.0, abs_tol=1e-12)


@settings(max_examples=25)
@given(start=poses, v=speeds, seconds=durations)
def test_equal_speeds_drive_straight(start: tuple[float, float, float], v: float, seconds: float):
    robot = SimRobot(start=start, seed=0)
    robot.set_wheel_speeds(v, v)
    robot.sleep(seconds)
    x, y, th = robot.true_pose
    assert math.isclose(math.remainder(th - start[2], 2 * math.pi), 0.0, abs_tol=1e-12)
    # The displacement is along the heading: its cross product with the heading is zero.
    dx, dy = x - start[0], y - start[1]
    assert abs(dx * math.sin(start[2]) - dy * math.cos(start[2])) < 1e-9
    steps = robot.read_odometry().left_steps
    assert math.isclose(math.hypot(dx, dy), abs(steps) * robot.params.step_m, abs_tol=1e-9)


@settings(max_examples=25)
@given(start=poses, v=speeds, seconds=durations)
def test_opposite_speeds_turn_in_place(start: tuple[float, float, float], v: float, seconds: float):
    robot = SimRobot(start=start, seed=0)
    robot.set_wheel_speeds(-v, v)
    robot.sleep(seconds)
    np.testing.assert_allclose(robot.true_pose[:2], start[:2], atol=1e-12)
    odo = robot.read_odometry()
    assert odo.left_steps == -odo.right_steps
    turned = 2 * odo.right_steps * robot.params.step_m / robot.params.track_width_m
    assert math.isclose(math.remainder(robot.true_pose[2] - start[2] - turned, 2 * math.pi), 0.0,
                        abs_tol=1e-9)


def test_speed_limit_clips_commands() -> None:
    robot = SimRobot(start=(0, 0, 0))
    robot.set_wheel_speeds(5.0, 5.0)
    robot.sleep(2.0)
    vmax, amax = robot.params.max_wheel_speed_mps, robot.params.max_wheel_accel_mps2
    ramp = vmax / amax
    expected = vmax * (2.0 - ramp) + 0.5 * vmax * ramp
    assert robot.true_pose[0] == pytest.approx(expected, abs=2 * robot.params.step_m)


def test_acceleration_limit_delays_the_start() -> None:
    slow = SimRobot(SimParams(max_wheel_accel_mps2=0.1), start=(0, 0, 0))
    fast = SimRobot(SimParams(max_wheel_accel_mps2=1.0), start=(0, 0, 0))
    for robot in (slow, fast):
        robot.set_wheel_speeds(0.2, 0.2)
        robot.sleep(0.5)
    # 0.1 m/s^2 for 0.5 s: 0.5 a t^2 = 0.0125 m; the fast robot is at speed after 0.2 s.
    assert slow.true_pose[0] == pytest.approx(0.0125, abs=0.002)
    assert fast.true_pose[0] == pytest.approx(0.2 * 0.5 - 0.5 * 0.2 * 0.2, abs=0.002)


def test_odometry_counts_whole_steps_of_1_8_degrees() -> None:
    robot = SimRobot(start=(0, 0, 0))
    assert robot.params.step_m == pytest.approx(math.pi * 0.10 / 200)
    robot.set_wheel_speeds(0.05, 0.05)
    robot.sleep(0.3)
    x = robot.true_pose[0]
    steps = robot.read_odometry().left_steps
    assert isinstance(steps, int)
    assert x == pytest.approx(steps * robot.params.step_m)


def test_unequal_wheels_curve_and_wrong_b_misturns() -> None:
    curving = SimRobot(SimParams(right_diameter_scale=1.01), start=(0, 0, 0))
    curving.set_wheel_speeds(0.1, 0.1)
    curving.sleep(5.0)
    odo = curving.read_odometry()
    assert odo.left_steps == odo.right_steps  # the odometry believes it drove straight
    assert curving.true_pose[2] > 0.01  # the bigger right wheel turns it left

    wrong_b = SimRobot(SimParams(true_track_width_m=0.30), start=(0, 0, 0))
    wrong_b.set_wheel_speeds(-0.1, 0.1)
    wrong_b.sleep(2.0)
    odo = wrong_b.read_odometry()
    believed = 2 * odo.right_steps * wrong_b.params.step_m / wrong_b.params.track_width_m
    assert wrong_b.true_pose[2] == pytest.approx(believed * 0.255 / 0.30, rel=1e-6)


def test_slip_perturbs_the_path_but_not_the_counts() -> None:
    clean = SimRobot(start=(0, 0, 0), seed=3)
    slippy = SimRobot(SimParams(slip_std=0.05), start=(0, 0, 0), seed=3)
    for robot in (clean, slippy):
        robot.set_wheel_speeds(0.1, 0.12)
        robot.sleep(3.0)
    assert clean.read_odometry() == slippy.read_odometry()
    assert not np.allclose(clean.true_pose, slippy.true_pose)


def test_uwb_error_model_matches_eq_3_8_to_3_10() -> None:
    robot = SimRobot(start=(1.0, 2.0, 0.0), seed=7)
    errors = []
    for _ in range(4000):
        robot.sleep(0.1)
        fix = robot.read_uwb()
        assert fix is not None
        errors.append((fix.x - 1.0, fix.y - 2.0))
    err = np.array(errors)
    np.testing.assert_allclose(err.mean(axis=0), THESIS_UWB_BIAS_M, atol=0.003)
    np.testing.assert_allclose(np.cov(err.T), THESIS_UWB_COV_M2, atol=1.5e-4)


def test_uwb_rate_and_read_once() -> None:
    robot = SimRobot(SimParams(uwb_rate_hz=5.0), seed=0)
    robot.sleep(0.1)
    assert robot.read_uwb() is None
    robot.sleep(0.1)
    fix = robot.read_uwb()
    assert fix is not None and fix.t_s == pytest.approx(0.2)
    assert robot.read_uwb() is None


def test_outliers_are_spikes() -> None:
    params = SimParams(uwb_outlier_prob=0.2, uwb_outlier_std_m=1.0)
    robot = SimRobot(params, start=(1.0, 1.0, 0.0), seed=2)
    far = 0
    for _ in range(500):
        robot.sleep(0.1)
        fix = robot.read_uwb()
        far += math.hypot(fix.x - 1.0, fix.y - 1.0) > 0.4
    assert 0.1 * 500 < far < 0.3 * 500


def test_anchor_ranges_follow_the_geometry() -> None:
    robot = SimRobot(SimParams(range_std_m=0.0), start=(1.0, 1.0, 0.0))
    robot.sleep(0.25)
    ranges = robot.read_ranges()
    assert len(ranges) == 2 * len(robot.params.anchors)
    for r in ranges:
        ax, ay = robot.params.anchors[r.anchor_id]
        assert r.range_m == pytest.approx(math.hypot(1.0 - ax, 1.0 - ay))
    assert robot.read_ranges() == []


def test_forward_range_sees_obstacles_and_they_stop_the_robot() -> None:
    robot = SimRobot(start=(0.0, 0.0, 0.0), obstacles=[(1.0, -0.2, 1.4, 0.2)])
    assert robot.forward_range() == pytest.approx(1.0)
    robot.add_obstacle((-1.0, 3.0, 1.0, 4.0))
    assert robot.forward_range() == pytest.approx(1.0)
    robot.set_wheel_speeds(0.2, 0.2)
    robot.sleep(8.0)
    assert robot.take_collision()
    assert not robot.take_collision()  # read and clear
    assert robot.true_pose[0] == pytest.approx(1.0 - robot.params.body_radius_m, abs=0.01)
    turned = SimRobot(start=(0.0, 0.0, math.pi / 2), obstacles=[(1.0, -0.2, 1.4, 0.2)])
    assert turned.forward_range() == math.inf


def test_same_seed_same_run() -> None:
    def run(seed: int) -> tuple:
        robot = SimRobot(SimParams(slip_std=0.02, uwb_outlier_prob=0.1), seed=seed)
        robot.set_wheel_speeds(0.05, 0.07)
        fixes = []
        for _ in range(20):
            robot.sleep(0.1)
            fixes.append(robot.read_uwb())
        return tuple(robot.true_pose), tuple(fixes)

    assert run(11) == run(11)
    assert run(11) != run(12)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"dt_s": 0.0}, "dt_s must be a positive finite number, got 0.0"),
        ({"slip_std": -0.1}, "slip_std must be a non-negative finite number, got -0.1"),
        ({"steps_per_rev": 0}, "steps_per_rev must be a positive int, got 0"),
        ({"uwb_outlier_prob": 1.5}, r"uwb_outlier_prob must lie in \[0, 1\], got 1.5"),
        ({"uwb_cov_m2": ((1.0, 2.0), (2.0, 1.0))}, "uwb_cov_m2 must be a symmetric positive"),
        ({"true_track_width_m": -1.0}, "true_track_width_m must be a positive"),
        ({"uwb_noise_dof": 2.0}, "uwb_noise_dof must be a finite number > 2 or None, got 2.0"),
        ({"uwb_turn_noise": -0.1}, "uwb_turn_noise must be a non-negative finite number"),
    ],
)
def test_bad_params_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(SimConfigError, match=message):
        SimParams(**kwargs)


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(SimConfigError, match=r"start must be a finite \[x, y, theta\]"):
        SimRobot(start=(0.0, 0.0))
    robot = SimRobot()
    with pytest.raises(SimConfigError, match="left_mps must be finite, got nan"):
        robot.set_wheel_speeds(math.nan, 0.0)
    with pytest.raises(SimConfigError, match="seconds must be a non-negative"):
        robot.sleep(-1.0)
    with pytest.raises(SimConfigError, match="box must satisfy xmin < xmax"):
        robot.add_obstacle((1.0, 0.0, 0.0, 1.0))
    with pytest.raises(ValueError):
        SimParams(dt_s=math.inf)


def test_non_finite_speed_stops_the_wheels() -> None:
    robot = SimRobot(start=(0.0, 0.0, 0.0))
    robot.set_wheel_speeds(0.1, 0.1)
    robot.sleep(1.0)
    with pytest.raises(SimConfigError, match="right_mps must be finite, got inf"):
        robot.set_wheel_speeds(0.1, math.inf)
    robot.sleep(1.0)  # decelerates to rest
    x = robot.true_pose[0]
    robot.sleep(0.5)
    assert robot.true_pose[0] == x


def _fix_errors(params: SimParams, left: float, right: float, seconds: float = 300.0) -> np.ndarray:
    robot = SimRobot(params, start=(2.0, 2.0, 0.0), seed=3)
    robot.set_wheel_speeds(left, right)
    robot.sleep(1.0)  # up to speed
    errors = []
    for _ in range(round(seconds * params.uwb_rate_hz)):
        robot.sleep(1.0 / params.uwb_rate_hz)
        fix = robot.read_uwb()
        assert fix is not None
        errors.append(np.array([fix.x, fix.y]) - robot.true_pose[:2])
    return np.array(errors) - params.uwb_bias_m


def test_heavy_tails_and_turn_rate_noise() -> None:
    cov = np.array(THESIS_UWB_COV_M2)
    # Student-t with 4 dof: covariance dof / (dof - 2) = 2 times the scale, kurtosis above 3
    tails = _fix_errors(SimParams(uwb_noise_dof=4.0), 0.0, 0.0)
    assert np.cov(tails.T)[0, 0] == pytest.approx(2 * cov[0, 0], rel=0.25)
    z = tails[:, 0] / tails[:, 0].std()
    assert np.mean(z**4) > 4.0  # Gaussian: 3
    # spinning at w = 0.78 rad/s adds 0.1 * 0.78 m of noise per axis; standing still adds none
    turning = SimParams(uwb_turn_noise=0.1)
    w = 2 * 0.1 / turning.track_width_m
    spin = _fix_errors(turning, -0.1, 0.1, seconds=60.0)
    assert np.cov(spin.T)[1, 1] == pytest.approx(cov[1, 1] + (0.1 * w) ** 2, rel=0.25)
    still = _fix_errors(turning, 0.0, 0.0, seconds=60.0)
    assert np.cov(still.T)[1, 1] == pytest.approx(cov[1, 1], rel=0.25)



def test_faults_on_a_schedule() -> None:
    from hwio.sim import Fault

    faults = (Fault("uwb_outage", 1.05, 1.0), Fault("uwb_outliers", 3.05, 1.0),
              Fault("board_reset", 5.05, 1.0), Fault("link_loss", 8.05, 2.0),
              Fault("gm_silent", 11.05, 2.0))
    robot = SimRobot(start=(1.0, 1.0, 0.0), seed=2, count_rate=lambda x, y: 100.0, faults=faults)

    def fixes(seconds: float) -> list:
        out = []
        for _ in range(round(seconds * 10)):
            robot.sleep(0.1)
            out.append(robot.read_uwb())
        return out

    robot.set_wheel_speeds(0.1, 0.1)
    assert all(f is not None for f in fixes(1.0))
    robot.read_ranges()
    assert all(f is None for f in fixes(1.0))  # outage: no fix, no range
    assert robot.read_ranges() == []
    fixes(1.0)
    burst = fixes(1.0)  # every fix a spike of 0.5 m per axis
    errors = [np.hypot(f.x - robot.true_pose[0], f.y - robot.true_pose[1]) for f in burst]
    assert np.median(errors) > 0.2
    fixes(1.0)
    robot.sleep(0.1)  # t = 5.1: the board restarted, counts from 0, drops commands as it boots
    assert robot.read_odometry().left_steps == 0
    robot.set_wheel_speeds(0.1, 0.1)
    robot.sleep(0.5)
    assert robot.read_odometry().left_steps == 0
    robot.sleep(0.6)  # booted
    robot.set_wheel_speeds(0.1, 0.1)
    robot.sleep(1.8)  # t = 8.0; the link goes down at 8.05, the watchdog stops the wheels at 8.55
    robot.sleep(0.4)
    moving = robot.read_odometry().left_steps
    robot.sleep(0.3)
    assert robot.read_odometry().left_steps > moving  # still the last command
    robot.sleep(0.5)
    stopped = robot.read_odometry().left_steps
    robot.sleep(0.5)
    assert robot.read_odometry().left_steps == stopped
    robot.sleep(2.0)  # t = 11.7: the tube has been silent since 11.05
    before = robot.read_geiger().counts
    robot.sleep(1.2)
    assert robot.read_geiger().counts == before
    robot.sleep(1.0)
    assert robot.read_geiger().counts > before  # working again
    with pytest.raises(SimConfigError, match="fault kind must be one of"):
        Fault("meteor", 0.0, 1.0)
    with pytest.raises(SimConfigError, match="faults must be Fault records"):
        SimRobot(faults=("uwb_outage",))  # type: ignore[arg-type]
