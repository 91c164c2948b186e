"""HardwareRobot (MotorBoard + Pozyx) against the fake board and the fake tag."""

from __future__ import annotations

import logging
import math
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hwio.errors import ConfigError, DeviceTimeoutError
from hwio.fakes import FakeMotorBoard, FakePozyx
from hwio.hardware import HardwareRobot
from hwio.motorboard import MotorBoard
from hwio.robot import Robot


def test_robot_interface_end_to_end() -> None:
    pytest.importorskip("pypozyx", reason="needs pypozyx (the pozyx extra)")
    from hwio.pozyx import Pozyx

    opened = time.monotonic()  # the clock of HardwareRobot.time
    with FakeMotorBoard() as board_fake, FakePozyx(position_m=(0.67, 0.67, 0.0)) as tag_fake:
        robot: Robot = HardwareRobot(
            MotorBoard(board_fake.url), Pozyx(tag_fake.url, suppress_warnings=True, timeout_s=1.0)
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
        robot = HardwareRobot(MotorBoard(board_fake.url), tag, tag_silent_limit=3)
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
