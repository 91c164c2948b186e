"""HardwareRobot (MotorBoard + Pozyx + URG) against the fake board, tag and laser."""

from __future__ import annotations

import logging
import math
import time

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from hwio.errors import ConfigError, DeviceStatusError, DeviceTimeoutError
from hwio.fakes import FakeMotorBoard, FakePozyx, FakeURG
from hwio.hardware import URG_HALF_WIDTH_M, HardwareRobot
from hwio.motorboard import MotorBoard
from hwio.robot import Robot
from hwio.urg import URG


def test_robot_interface_end_to_end() -> None:
    pytest.importorskip("pypozyx", reason="needs pypozyx (the pozyx extra)")
    from hwio.pozyx import Pozyx

    opened = time.monotonic()  # the clock of HardwareRobot.time
    with FakeMotorBoard() as board_fake, FakePozyx(position_m=(0.67, 0.67, 0.0)) as tag_fake:
        robot: Robot = HardwareRobot(
            MotorBoard(board_fake.url), Pozyx(tag_fake.url, suppress_warnings=True, timeout_s=1.0),
            uwb_period_s=0.0,
        )
        with robot:
            # 0.05 m/s on a 0.10 m wheel with 200 steps per turn: 31.8 steps/s
            robot.set_wheel_speeds(0.05, -0.05)
            assert (board_fake.left_sps, board_fake.right_sps) == (32, -32)
            start = robot.read_odometry()  # the board-to-host clock offset comes from here
            offset_from = robot.time()
            robot.sleep(0.7)  # longer than the board's watchdog: sleep keeps the command alive
            assert not board_fake.watchdog_stopped
            odo = robot.read_odometry()
            assert odo.t_s > start.t_s and odo.left_steps - start.left_steps >= 15
            # on the robot's clock: sent after the board opened, arrived by now but for the age
            # of the report the offset came from (and the board clock's 1 ms step)
            assert opened - 1e-3 <= odo.t_s <= robot.time() + (offset_from - opened) + 1e-3
            assert odo.right_steps < start.right_steps
            fix = robot.read_uwb()
            assert fix is not None and (fix.x, fix.y) == (0.67, 0.67)
            assert len(robot.read_ranges()) == 4
            tag_fake.anchors.clear()
            assert robot.read_uwb() is None and robot.read_ranges() == []
        assert board_fake.watchdog_stopped or (board_fake.left_sps, board_fake.right_sps) == (0, 0)


def test_speed_conversion_and_validation() -> None:
    with FakeMotorBoard() as fake:
        robot = HardwareRobot(MotorBoard(fake.url))
        assert robot.steps_per_s(0.1) == 64 and robot.steps_per_s(-0.1) == -64
        assert robot.read_uwb() is None and robot.read_ranges() == []
        robot.set_wheel_speeds(0.1, 0.1)
        with pytest.raises(ConfigError, match="needs 25465 steps/s, over 4000"):
            robot.set_wheel_speeds(40.0, 0.0)
        assert (fake.left_sps, fake.right_sps) == (0, 0)  # refused: the wheels stopped
        robot.set_wheel_speeds(0.1, 0.1)
        with pytest.raises(ConfigError, match="wheel speed must be finite, got nan"):
            robot.set_wheel_speeds(0.1, math.nan)
        assert (fake.left_sps, fake.right_sps) == (0, 0)
        with pytest.raises(ConfigError, match="wheel_diameter_m must be a finite number > 0"):
            HardwareRobot(robot.board, wheel_diameter_m=0)
        robot.close()


@settings(max_examples=25)
@given(st.floats(allow_nan=True, allow_infinity=True), st.floats(-8.0, 8.0))
@example(2.8238097729461282e305, 0.0)  # steps/s overflowed to inf: round() raised OverflowError
def test_fuzz_wheel_speeds_reach_the_board_only_when_valid(left: float, right: float) -> None:
    with FakeMotorBoard() as fake:
        robot = HardwareRobot(MotorBoard(fake.url))
        robot.set_wheel_speeds(0.05, 0.05)
        try:
            robot.set_wheel_speeds(left, right)
        except ConfigError:
            assert (fake.left_sps, fake.right_sps) == (0, 0)
        else:
            assert (fake.left_sps, fake.right_sps) == (
                robot.steps_per_s(left),
                robot.steps_per_s(right),
            )
            assert max(abs(fake.left_sps), abs(fake.right_sps)) <= 4000
        robot.close()


def test_no_fix_is_info_but_a_silent_tag_warns_and_then_raises(
    caplog: pytest.LogCaptureFixture,
) -> None:
    pytest.importorskip("pypozyx", reason="needs pypozyx (the pozyx extra)")
    from hwio.pozyx import Pozyx

    with FakeMotorBoard() as board_fake, FakePozyx(position_m=(1.0, 1.0, 0.0)) as tag_fake:
        # each answer comes at once; the silent tag costs three timeouts
        tag = Pozyx(tag_fake.url, suppress_warnings=True, timeout_s=0.5)
        robot = HardwareRobot(MotorBoard(board_fake.url), tag, uwb_period_s=0.0,
                              tag_silent_limit=3)
        caplog.set_level(logging.INFO, logger="hwio.hardware")
        anchors = dict(tag_fake.anchors)
        tag_fake.anchors.clear()  # occlusion-like: the tag answers "not enough anchors"
        for _ in range(5):
            assert robot.read_uwb() is None
        assert robot.tag_timeouts == 0
        assert {r.levelname for r in caplog.records} == {"INFO"}
        caplog.clear()
        tag_fake.anchors.update(anchors)
        tag_fake.silent = True  # the tag dies: no answer at all
        assert robot.read_uwb() is None and robot.read_uwb() is None
        assert robot.tag_timeouts == 2
        assert [r.levelname for r in caplog.records] == ["WARNING", "WARNING"]
        with pytest.raises(DeviceTimeoutError, match="timed out 3 times in a row"):
            robot.read_uwb()
        tag_fake.silent = False
        fix = robot.read_uwb()
        assert fix is not None and robot.tag_timeouts == 0
        robot.close()


def test_the_tag_is_asked_for_a_fix_once_per_uwb_period() -> None:
    from hwio.fakes import FakePozyx
    from hwio.pozyx import Pozyx

    with FakeMotorBoard() as board_fake, FakePozyx(position_m=(1.0, 1.0, 0.0)) as tag_fake:
        tag = Pozyx(tag_fake.url, suppress_warnings=True, timeout_s=1.0)
        slow = HardwareRobot(MotorBoard(board_fake.url), tag, uwb_period_s=3600.0)
        assert slow.read_uwb() is not None
        assert slow.read_uwb() is None  # the next fix is an hour away
        every_call = HardwareRobot(slow.board, tag, uwb_period_s=0.0)
        assert every_call.read_uwb() is not None and every_call.read_uwb() is not None
        with pytest.raises(ConfigError, match="uwb_period_s must be a finite number >= 0"):
            HardwareRobot(slow.board, tag, uwb_period_s=-1.0)
        slow.close()


# --- the forward range from the URG ------------------------------------------------------------
# The fake's room is 4 m x 4 m; the sensor at (1.0, 2.0) faces +x, so the wall ahead (x = 4) is
# 3.0 m away across the whole corridor. The fake sends whole millimetres.
RESOLUTION_M = 0.002


def test_forward_range_is_none_without_a_urg() -> None:
    with FakeMotorBoard() as fake, HardwareRobot(MotorBoard(fake.url)) as robot:
        assert robot.urg is None and robot.forward_range() is None
        assert robot.take_collision() is False and robot.real_time and robot.true_pose is None


def test_forward_range_sees_the_wall_ahead_in_a_front_sector_scan() -> None:
    with (
        FakeMotorBoard() as board_fake,
        FakeURG(sensor_pose=(1.0, 2.0, 0.0), robot_xy=None, noise_m=0.0) as urg_fake,
    ):
        urg = URG(urg_fake.url, timeout_s=2.0)  # generous: the CI machine may be busy
        robot = HardwareRobot(MotorBoard(board_fake.url), urg=urg)
        assert urg_fake.laser_on  # switched on once, at construction
        assert robot.forward_range() == pytest.approx(3.0, abs=RESOLUTION_M)
        urg_fake.sensor_pose = (3.2, 2.0, 0.0)
        assert robot.forward_range() == pytest.approx(0.8, abs=RESOLUTION_M)
        # one BM, then only scans of the front sector: +-171 steps (60.1 degrees) around AFRT
        assert urg_fake.received.count("BM") == 1
        assert urg_fake.received[-2:] == ["GD0213055501", "GD0213055501"]
        robot.close()
        assert not urg_fake.laser_on and urg_fake.received[-1] == "QT"
        assert not urg._port.is_open


def test_forward_range_keeps_a_corridor_clear_not_a_single_ray() -> None:
    # a 25 cm circle 1 m ahead and 0.2 m to the left: the ray along the heading misses it (it
    # reaches down to y = 0.075) but the body's corridor (|y| <= 0.16) does not
    with (
        FakeMotorBoard() as board_fake,
        FakeURG(sensor_pose=(1.0, 2.0, 0.0), robot_xy=(2.0, 2.2), noise_m=0.0) as urg_fake,
    ):
        robot = HardwareRobot(MotorBoard(board_fake.url), urg=URG(urg_fake.url, timeout_s=2.0))
        edge = 1.0 - math.sqrt(0.125**2 - (0.2 - URG_HALF_WIDTH_M) ** 2)  # circle at |y| = 0.16
        assert robot.forward_range() == pytest.approx(edge, abs=RESOLUTION_M)
        assert urg_fake.ranges_mm(np.array([384]))[0] == 3000  # straight ahead: the wall
        narrow = HardwareRobot(robot.board, urg=robot.urg, urg_half_width_m=0.05)
        assert narrow.forward_range() == pytest.approx(3.0, abs=RESOLUTION_M)
        robot.close()


def test_forward_range_is_inf_when_nothing_is_within_the_sensors_reach() -> None:
    # a 12 m room: the wall ahead is past the URG-04LX's 5.6 m, which sends code 0 (NaN)
    with (
        FakeMotorBoard() as board_fake,
        FakeURG(
            room_m=(12.0, 4.0), sensor_pose=(1.0, 2.0, 0.0), robot_xy=None, noise_m=0.0
        ) as urg_fake,
    ):
        robot = HardwareRobot(MotorBoard(board_fake.url), urg=URG(urg_fake.url, timeout_s=2.0))
        assert robot.forward_range() == math.inf
        robot.close()


def test_a_urg_error_is_raised_not_read_as_a_clear_way(caplog: pytest.LogCaptureFixture) -> None:
    with (
        FakeMotorBoard() as board_fake,
        FakeURG(sensor_pose=(1.0, 2.0, 0.0), robot_xy=None, noise_m=0.0) as urg_fake,
    ):
        robot = HardwareRobot(MotorBoard(board_fake.url), urg=URG(urg_fake.url, timeout_s=2.0))
        urg_fake.faults.status["GD"] = "55"
        with pytest.raises(DeviceStatusError, match="hardware fault"):
            robot.forward_range()
        urg_fake.faults.status.clear()
        urg_fake.faults.silent = True  # the laser cannot be switched off: logged, still closed
        assert robot.urg is not None
        robot.urg._timeout_s = 0.2  # the timeout is the point here, not the busy machine
        caplog.set_level(logging.WARNING, logger="hwio.hardware")
        robot.close()
        assert not robot.urg._port.is_open
        assert "could not switch the URG's laser off" in caplog.text


def test_urg_settings_are_checked() -> None:
    with FakeMotorBoard() as fake:
        board = MotorBoard(fake.url)
        with pytest.raises(ConfigError, match="urg_half_width_m must be a finite number > 0"):
            HardwareRobot(board, urg_half_width_m=math.nan)
        with pytest.raises(ConfigError, match="urg_half_angle_rad must be in"):
            HardwareRobot(board, urg_half_angle_rad=0.0)
        board.close()
