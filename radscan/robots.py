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
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

import hwio
from radscan.scenario import Cell, Scenario, Source

RobotFactory = Callable[[Scenario, NDArray[np.float64], np.random.Generator], hwio.Robot]

#: Half the side of the box an obstacle puts on its cell, as a share of the cell size.
OBSTACLE_HALF_SIZE = 0.25


@dataclass
class CountRate:
    """True count rate (counts/s, before dead-time losses) of the detector over the floor.

    The dose rate at the detector, ``height_m`` above ``(x, y)``, is the background plus
    ``S / (dx^2 + dy^2 + h^2)`` for each source (design contract), each strength decaying with
    ``half_life_s`` from time 0 of ``clock`` (the robot's, set once the robot exists); the counter
    reads ``cps_per_usv_h`` times it. A plain class, not a closure, so the robot holding it pickles.

    Examples
    --------
    >>> rate = CountRate((Source(1.0, 1.0, 0.3),), cps_per_usv_h=2.9, background_usv_h=0.1,
    ...                  height_m=0.1)
    >>> round(rate(1.0, 1.0), 2)
    87.29
    >>> rate.half_life_s, rate.clock = 60.0, lambda: 60.0   # one half-life later
    >>> round(rate(1.0, 1.0), 2)
    43.79
    """

    sources: tuple[Source, ...]
    cps_per_usv_h: float
    background_usv_h: float
    height_m: float
    half_life_s: float | None = None
    clock: Callable[[], float] | None = None

    def __call__(self, x: float, y: float) -> float:
        h2 = self.height_m * self.height_m
        dose = 0.0
        for s in self.sources:
            dose += s.strength / ((x - s.x) ** 2 + (y - s.y) ** 2 + h2)
        if self.half_life_s is not None and self.clock is not None:
            dose *= 2.0 ** (-self.clock() / self.half_life_s)
        return self.cps_per_usv_h * (self.background_usv_h + dose)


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
    import radmap

    det = scenario.detector
    rate = CountRate(scenario.sources, det["cps_per_usv_h"], det["background_usv_h"],
                     det["height_m"], half_life_s=radmap.HALF_LIFE_S.get(scenario.isotope))
    robot = hwio.SimRobot(start=pose0, obstacles=boxes, seed=rng, count_rate=rate,
                          dead_time_s=det["dead_time_s"])
    rate.clock = robot.time  # the sources' strengths are those at the start of the scan
    return robot
