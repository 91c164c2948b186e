"""The robot a mission drives: the simulated thesis robot by default, any :class:`hwio.Robot` else.

A mission builds its robot through a *robot factory*, ``factory(scenario, pose0, rng) -> Robot``,
so tests, fault injection and the real robot plug in without touching the runner. The default,
:func:`sim_robot`, is :class:`hwio.SimRobot` with the scenario's hidden truth: its sources feed the
Geiger-Muller counter and its blocked and hidden cells are boxes on the floor.

A robot a mission should be able to resume after a kill must pickle (the checkpoint holds it);
the simulated one does.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

import hwio
import radmap
from radscan.scenario import Cell, Scenario

RobotFactory = Callable[[Scenario, NDArray[np.float64], np.random.Generator], hwio.Robot]

#: Half the side of the box an obstacle puts on its cell, as a share of the cell size.
OBSTACLE_HALF_SIZE = 0.25


def obstacle_box(scenario: Scenario, cell: Cell) -> tuple[float, float, float, float]:
    """The box ``(xmin, ymin, xmax, ymax)`` an obstacle on ``cell`` occupies."""
    grid = scenario.room.grid
    x, y = grid.to_world([cell])[0]
    hx, hy = OBSTACLE_HALF_SIZE * grid.dx, OBSTACLE_HALF_SIZE * grid.dy
    return (float(x - hx), float(y - hy), float(x + hx), float(y + hy))


def sim_robot(scenario: Scenario, pose0: NDArray[np.float64],
              rng: np.random.Generator) -> hwio.SimRobot:
    """The simulated thesis robot in the scenario's room (the default robot factory).

    Examples
    --------
    >>> from radscan.scenario import load_scenario
    >>> s = load_scenario()
    >>> robot = sim_robot(s, np.array([0.67, 0.67, 0.0]), np.random.default_rng(0))
    >>> robot.read_geiger().counts
    0
    """
    grid = scenario.room.grid
    blocked = [(int(r), int(c)) for r, c in np.argwhere(~grid.free)]
    boxes = [obstacle_box(scenario, c) for c in [*blocked, *scenario.room.hidden]]
    det = scenario.detector
    decay = radmap.Decay(scenario.isotope) if scenario.isotope in radmap.HALF_LIFE_S else None
    rate = radmap.count_rate_function([(s.x, s.y, s.strength) for s in scenario.sources], det,
                                      decay=decay)
    robot = hwio.SimRobot(start=pose0, obstacles=boxes, seed=rng, count_rate=rate,
                          dead_time_s=det.dead_time_s)
    rate.clock = robot.time  # the sources' strengths are those at the start of the scan
    return robot
