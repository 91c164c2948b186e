"""The fidelity suite's pieces: GA readings give valid walks, the Pozyx and delay models act."""

from __future__ import annotations

import numpy as np
import pytest

import covplan
from benchmarks import fidelity
from hwio import SimRobot
from hwio.sim import SimParams


@pytest.mark.parametrize("reading", list(fidelity.READINGS))
def test_every_reading_draws_cover_walks(reading):
    problem = covplan.load_instance("thesis-8x8C")
    pop, lens = fidelity._initial(problem, reading, 5, np.random.default_rng(0))
    cells = problem.graph.cells
    for walk, n in zip(pop, lens, strict=True):
        covplan.validate_path(problem, cells[walk[:n]])


def test_least_visited_reading_starts_near_the_heuristic_and_eq_4_21_far_above():
    problem = covplan.load_instance("thesis-8x8A")
    rng = np.random.default_rng(1)
    _, printed = fidelity._initial(problem, "eq. 4.21, walk on to the goal (ours)", 50, rng)
    _, least = fidelity._initial(problem, "least visited first, then shortest way", 50, rng)
    assert least.min() < 100 < 150 < printed.min()


def test_pozyx_noise_grows_with_turn_rate_and_near_the_centre():
    def spread(start, left, right):
        params = SimParams(uwb_turn_noise=fidelity.TURN_NOISE_M_PER_RAD_S)
        robot = fidelity.CentreNoise(SimRobot(params, start=start, seed=3), seed=3)
        robot.set_wheel_speeds(left, right)
        err = []
        for _ in range(200):
            robot.sleep(0.1)
            fix = robot.read_uwb()
            err.append([fix.x, fix.y] - robot.true_pose[:2])
        return float(np.std(np.array(err)))

    corner_straight = spread((0.5, 0.5, 0.0), 0.0, 0.0)
    corner_turning = spread((0.5, 0.5, 0.0), -0.15, 0.15)
    centre_straight = spread((2.0, 2.0, 0.0), 0.0, 0.0)
    assert corner_turning > 1.2 * corner_straight and centre_straight > 1.5 * corner_straight


def test_delayed_robot_applies_commands_late():
    sim = SimRobot(start=(0.0, 0.0, 0.0), seed=0)
    robot = fidelity.Delayed(sim, 2)
    for _ in range(2):
        robot.set_wheel_speeds(0.1, 0.1)
        robot.sleep(0.04)
    assert sim.true_pose[0] == 0.0
    robot.set_wheel_speeds(0.1, 0.1)
    robot.sleep(0.5)
    assert sim.true_pose[0] > 0.0
