"""The one interface of the whole robot, real or simulated.

Controllers and estimators talk to a :class:`Robot`: wheel speeds go in, odometry (step counts), UWB
fixes and anchor ranges come out, and :meth:`Robot.sleep` lets time pass, which on the real robot is
wall-clock time and on the simulated one advances the simulation. Code written against this class
runs unchanged on both.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

# The thesis robot (Table 3.1): the one home of its geometry in hwio. localize and trajopt may
# not import hwio (DESIGN.md) and hold their own copies; tests/test_thesis_constants.py checks
# that they agree.
THESIS_TRACK_WIDTH_M = 0.255
"""Wheel contact distance b: Table 3.1 gives the 0.28 m body width and the 0.025 m wheel
thickness but not b; with the wheels flush with the body sides, b = 0.28 - 0.025 m is assumed."""
THESIS_WHEEL_DIAMETER_M = 0.10
"""Wheel diameter (Table 3.1)."""
THESIS_STEPS_PER_REV = 200
"""Steps per wheel revolution of the 1.8 degree steppers (Table 3.1)."""


@dataclass(frozen=True)
class OdometryReading:
    """Cumulative wheel step counts at time ``t_s`` (seconds); forward steps count up."""

    t_s: float
    left_steps: int
    right_steps: int


@dataclass(frozen=True)
class UwbFix:
    """A UWB position fix in metres at time ``t_s`` (seconds), as the tag reports it."""

    t_s: float
    x: float
    y: float


@dataclass(frozen=True)
class AnchorRange:
    """Distance in metres from the tag to the anchor ``anchor_id`` at time ``t_s``."""

    t_s: float
    anchor_id: int
    range_m: float


@dataclass(frozen=True)
class GeigerReading:
    """Cumulative Geiger-Muller counts since the robot started, at time ``t_s`` (seconds).

    Like the motor board's GEIGER message: the counts of an interval are the difference of two
    readings.
    """

    t_s: float
    counts: int


class Robot(abc.ABC):
    """A differential-drive robot: wheel speeds in, odometry and UWB out.

    Attributes
    ----------
    track_width_m : float
        Distance between the wheel contact points, metres.
    wheel_diameter_m : float
        Wheel diameter, metres.
    steps_per_rev : int
        Stepper steps per wheel revolution (200 for 1.8 degree steppers).
    """

    track_width_m: float
    wheel_diameter_m: float
    steps_per_rev: int

    @abc.abstractmethod
    def set_wheel_speeds(self, left_mps: float, right_mps: float) -> None:
        """Command the left and right wheel surface speeds in m/s (forward positive)."""

    @abc.abstractmethod
    def read_odometry(self) -> OdometryReading:
        """The latest cumulative step counts."""

    @abc.abstractmethod
    def read_uwb(self) -> UwbFix | None:
        """The newest UWB fix not yet read, or None when none arrived since the last call."""

    @abc.abstractmethod
    def read_ranges(self) -> list[AnchorRange]:
        """Anchor ranges measured since the last call (empty when none)."""

    @abc.abstractmethod
    def time(self) -> float:
        """The robot's clock in seconds."""

    @abc.abstractmethod
    def sleep(self, seconds: float) -> None:
        """Let ``seconds`` pass: wall-clock on hardware, simulated time in a simulator."""

    #: Whether :meth:`sleep` waits in wall-clock time (a real robot) or advances a simulation.
    real_time: bool = True
    #: Whether no real robot drives: a simulation, or simulated hardware behind real ports (the
    #: ``radscan hil``); a survey of such a robot is reported as SIMULATED, never as a record.
    simulated: bool = False

    def read_geiger(self) -> GeigerReading | None:
        """The newest cumulative Geiger-Muller reading, or None when the robot has no counter."""
        return None

    def forward_range(self) -> float | None:
        """Distance ahead along the heading to the nearest obstacle, m (``math.inf`` when nothing
        is within the sensor's reach), or None when the robot has no forward range sensor."""
        return None

    def take_collision(self) -> bool:
        """Whether the robot hit something since the last call (read and clear); False for a
        robot that cannot tell."""
        return False

    @property
    def true_pose(self) -> NDArray[np.float64] | None:
        """The true pose ``[x, y, theta]`` where a simulator knows it; None on a real robot."""
        return None

    def stop(self) -> None:
        """Stop both wheels."""
        self.set_wheel_speeds(0.0, 0.0)

    def close(self) -> None:  # noqa: B027 - optional hook, nothing to release by default
        """Release the robot's ports; stops the wheels first."""
        self.stop()

    def __enter__(self) -> Robot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
