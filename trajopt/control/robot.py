"""What the closed loop needs of a robot, as structural types (Protocols).

trajopt sits below the device layer (DESIGN.md: it may use covplan only), so it names no device
class: :class:`hwio.Robot` (``SimRobot``, ``HardwareRobot``) fits these by its methods, and so
does any stand-in a user writes.
"""

from __future__ import annotations

from typing import Protocol

from numpy.typing import ArrayLike


class OdometryLike(Protocol):
    """Cumulative wheel step counts at a time (``hwio.OdometryReading`` fits)."""

    @property
    def t_s(self) -> float: ...

    @property
    def left_steps(self) -> int: ...

    @property
    def right_steps(self) -> int: ...


class FixLike(Protocol):
    """A position fix in metres (``hwio.UwbFix`` fits)."""

    @property
    def x(self) -> float: ...

    @property
    def y(self) -> float: ...


class Robot(Protocol):
    """A differential-drive robot: wheel speeds in, odometry and position fixes out, a clock.

    Attributes
    ----------
    track_width_m, wheel_diameter_m : float
        Nominal geometry, metres.
    steps_per_rev : int
        Motor steps per wheel revolution.
    true_pose : array_like or None
        The exact pose ``[x, y, theta]`` where a simulator knows it; None on a real robot
        (``hwio.Robot``'s default).
    """

    track_width_m: float
    wheel_diameter_m: float
    steps_per_rev: int

    @property
    def true_pose(self) -> ArrayLike | None: ...

    def set_wheel_speeds(self, left_mps: float, right_mps: float) -> None: ...

    def read_odometry(self) -> OdometryLike: ...

    def read_uwb(self) -> FixLike | None: ...

    def time(self) -> float: ...

    def sleep(self, seconds: float) -> None: ...

    def stop(self) -> None: ...
