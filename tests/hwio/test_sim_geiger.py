"""The simulated Geiger-Muller counter of SimRobot and the Geiger reading of HardwareRobot."""

from __future__ import annotations

import doctest
import math
import time

import numpy as np
import pytest
from scipy import stats

import hwio.sim
from hwio import GeigerReading, HardwareRobot, MotorBoard, SimRobot
from hwio.fakes import FakeMotorBoard
from hwio.sim import SimConfigError


def test_no_counter_reads_none() -> None:
    assert SimRobot(seed=0).read_geiger() is None


def test_sim_docstring_examples() -> None:
    result = doctest.testmod(hwio.sim)
    assert result.attempted > 0 and result.failed == 0


def test_counts_are_cumulative_and_time_stamped() -> None:
    robot = SimRobot(count_rate=lambda x, y: 20.0, seed=3)
    first = robot.read_geiger()
    assert first == GeigerReading(0.0, 0)
    robot.sleep(1.0)
    a = robot.read_geiger()
    robot.sleep(1.0)
    b = robot.read_geiger()
    assert a is not None and b is not None
    assert math.isclose(a.t_s, 1.0) and math.isclose(b.t_s, 2.0)
    assert 0 <= a.counts <= b.counts


@pytest.mark.parametrize("paralysable", [False, True])
def test_stationary_counts_follow_the_dead_time_law(paralysable: bool) -> None:
    n, tau, seconds, reps = 2000.0, 1e-4, 1.0, 40
    m = n * math.exp(-n * tau) if paralysable else n / (1 + n * tau)
    totals = []
    for seed in range(reps):
        robot = SimRobot(
            count_rate=lambda x, y: n, dead_time_s=tau, paralysable=paralysable, seed=seed
        )
        robot.sleep(seconds)
        reading = robot.read_geiger()
        assert reading is not None
        totals.append(reading.counts)
    # the mean of 40 Poisson(m) draws lies within 4 standard errors of m
    assert abs(np.mean(totals) - m * seconds) < 4 * math.sqrt(m * seconds / reps)
    # and their dispersion is Poisson's: chi-square test of the index of dispersion
    dispersion = np.var(totals, ddof=1) * (reps - 1) / np.mean(totals)
    assert stats.chi2(reps - 1).sf(dispersion) > 1e-3


def test_counts_integrate_the_rate_along_the_driven_path() -> None:
    # rate 1000 * x cps while driving along x at 0.1 m/s from x = 0.5 for 5 s: the expected counts
    # are the integral of the rate over the path as driven (acceleration included), read from the
    # robot's own pose each step
    robot = SimRobot(start=(0.5, 0.0, 0.0), count_rate=lambda x, y: 1000.0 * x, seed=5)
    robot.set_wheel_speeds(0.1, 0.1)
    xs = []
    for _ in range(1000):
        robot.sleep(robot.params.dt_s)
        xs.append(float(robot.true_pose[0]))
    expected = 1000.0 * sum(xs) * robot.params.dt_s
    reading = robot.read_geiger()
    assert reading is not None
    assert abs(reading.counts - expected) < 5 * math.sqrt(expected)
    assert expected > 1000.0 * 0.5 * 5.0  # it moved toward the higher rate


def test_same_seed_same_counts() -> None:
    def run(seed: int) -> int:
        robot = SimRobot(count_rate=lambda x, y: 30.0 + x, seed=seed)
        robot.set_wheel_speeds(0.1, 0.05)
        robot.sleep(3.0)
        reading = robot.read_geiger()
        assert reading is not None
        return reading.counts

    assert run(7) == run(7)


def test_bad_rate_and_dead_time_are_named() -> None:
    with pytest.raises(SimConfigError, match="dead_time_s"):
        SimRobot(count_rate=lambda x, y: 1.0, dead_time_s=-1e-6)
    robot = SimRobot(count_rate=lambda x, y: -1.0)
    with pytest.raises(SimConfigError, match="count_rate"):
        robot.sleep(0.1)


def test_hardware_robot_reads_the_board_geiger_in_seconds() -> None:
    started = time.monotonic()  # the clock of HardwareRobot.time
    with FakeMotorBoard() as fake, HardwareRobot(MotorBoard(fake.url)) as robot:
        set_at = robot.time()
        fake.geiger_counts = 1234
        robot.read_odometry()  # the board-to-host clock offset comes from this report
        offset_from = robot.time()
        # the board reports every SLOW_PERIOD_MS; the guard only ends a run that would hang
        hang = set_at + 30.0
        reading = robot.read_geiger()
        while (reading is None or reading.counts != 1234) and robot.time() < hang:
            robot.sleep(0.05)
            reading = robot.read_geiger()
        assert reading is not None and reading.counts == 1234
        # on the host's clock the report was sent after the count was set, and it arrived by now
        # but for the age of the report the offset came from (and the board clock's 1 ms step)
        assert set_at - 1e-3 <= reading.t_s <= robot.time() + (offset_from - started) + 1e-3
