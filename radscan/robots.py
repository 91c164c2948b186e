"""The robot a mission drives: the simulated thesis robot by default, any :class:`hwio.Robot` else.

A mission builds its robot through a *robot factory*, ``factory(scenario, pose0, rng) -> Robot``,
so tests, fault injection and the real robot plug in without touching the runner. The default,
:func:`sim_robot`, is :class:`hwio.SimRobot` with the scenario's hidden truth: its sources feed the
Geiger-Muller counter and its blocked and hidden cells are boxes on the floor.

:func:`hardware_robot` is the real robot of a configuration (:class:`hwio.HardwareRobot` with its
board, tag and optional URG): its ports do not pickle and its state is in the room, not in
memory, so a checkpoint leaves it out (:func:`kept_in_checkpoint`) and a resumed mission opens it
again from the configuration. Any other robot a mission should be able to resume after a kill
must pickle (the checkpoint holds it), as the simulated one does.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

import hwio
import radmap
from radscan.scenario import Cell, Scenario

if TYPE_CHECKING:
    from radscan.robotconfig import RobotConfig

RobotFactory = Callable[[Scenario, NDArray[np.float64], np.random.Generator], hwio.Robot]

#: Longest wait for the motor board's first Geiger report when a real robot opens, s (the
#: board sends one a second).
FIRST_GEIGER_S = 3.0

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
    rate = scenario.truth_rate(decay)
    robot = hwio.SimRobot(start=pose0, obstacles=boxes, seed=rng, count_rate=rate,
                          dead_time_s=det.dead_time_s)
    rate.clock = robot.time  # the sources' strengths are those at the start of the scan
    return robot


def kept_in_checkpoint(robot: hwio.Robot) -> bool:
    """Whether a mission's checkpoint keeps ``robot`` itself (pickled): any but a robot on ports
    (:class:`hwio.HardwareRobot`), which a resumed mission opens again from its configuration.

    Examples
    --------
    >>> kept_in_checkpoint(hwio.SimRobot())
    True
    """
    return not isinstance(robot, hwio.HardwareRobot)


def hardware_robot(config: RobotConfig) -> RobotFactory:
    """The factory of the configured real robot: it opens the motor board, the Pozyx tag with
    the configured anchors and the URG when one is configured (the scenario's hidden truth is
    not used: the real room has its own). The robot must stand at the mission's start pose."""

    def build(scenario: Scenario, pose0: NDArray[np.float64],
              rng: np.random.Generator) -> hwio.HardwareRobot:
        from hwio.motorboard import MotorBoard
        from hwio.pozyx import Anchor, Pozyx
        from hwio.urg import URG

        board = MotorBoard(config.board_port)
        try:  # a device that fails to open must not leave the board's port open
            board.wait_ready()
            # a simulated robot's tag is a pty, which pypozyx cannot identify as a Pozyx
            tag = (None if config.uwb_port is None else
                   Pozyx(config.uwb_port, [Anchor(a.id, a.x, a.y, a.z) for a in config.anchors],
                         suppress_warnings=config.simulated))
            urg = (URG(config.range_port) if config.range_kind == "urg" and config.range_port
                   else None)
            robot = hwio.HardwareRobot(board, tag, urg=urg, track_width_m=config.track_width_m,
                                       wheel_diameter_m=config.wheel_diameter_m,
                                       steps_per_rev=config.steps_per_rev,
                                       simulated=config.simulated)
            # the board reports the tube once a second: the mission's first reading must wait
            deadline = time.monotonic() + FIRST_GEIGER_S
            while robot.read_geiger() is None and time.monotonic() < deadline:
                robot.sleep(0.05)
            return robot
        except BaseException:
            board.close()
            raise

    return build
