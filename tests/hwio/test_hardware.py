"""HardwareRobot (MotorBoard + Pozyx) against the fake board and the fake tag."""

from __future__ import annotations

import pytest

from hwio.fakes import FakeMotorBoard, FakePozyx
from hwio.hardware import HardwareRobot
from hwio.motorboard import MotorBoard
from hwio.robot import Robot


def test_robot_interface_end_to_end() -> None:
    pytest.importorskip("pypozyx")
    from hwio.pozyx import Pozyx

    with FakeMotorBoard() as board_fake, FakePozyx(position_m=(0.67, 0.67, 0.0)) as tag_fake:
        robot: Robot = HardwareRobot(
            MotorBoard(board_fake.url), Pozyx(tag_fake.url, suppress_warnings=True, timeout_s=1.0)
        )
        with robot:
            # 0.05 m/s on a 0.10 m wheel with 200 steps per turn: 31.8 steps/s
            robot.set_wheel_speeds(0.05, -0.05)
            assert (board_fake.left_sps, board_fake.right_sps) == (32, -32)
            start = robot.read_odometry()
            robot.sleep(0.7)  # longer than the board's watchdog: sleep keeps the command alive
            assert not board_fake.watchdog_stopped
            odo = robot.read_odometry()
            assert odo.t_s > start.t_s and odo.left_steps - start.left_steps >= 15
            assert robot.time() - 0.5 < odo.t_s <= robot.time()  # on the robot's clock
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
        with pytest.raises(ValueError, match="needs 25465 steps/s, over 4000"):
            robot.set_wheel_speeds(40.0, 0.0)
        with pytest.raises(ValueError, match="wheel_diameter_m must be > 0, got 0"):
            HardwareRobot(robot.board, wheel_diameter_m=0)
        robot.close()
