"""The thesis robot's geometry, its assumed drive limits, and differential-drive kinematics.

Geometry is Table 3.1 of the thesis. The track width ``b`` is not given there; we take the distance
between the wheel mid-planes of a 0.28 m wide robot with 0.025 m thick wheels mounted flush with its
sides: ``b = 0.28 - 0.025 = 0.255 m``. The thesis drives at a constant 0.05 m/s (Table 5.7) and
gives no motor limits; the wheel speed and acceleration limits below are our assumptions for NEMA 17
steppers on 0.10 m wheels, used as defaults everywhere and overridable through :class:`Limits`.

Kinematics (eq. 3.6, 4.26-4.27): ``v = (v_r + v_l) / 2``, ``w = (v_r - v_l) / b``, so
``v_l = v - w b / 2`` and ``v_r = v + w b / 2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import InvalidLimitsError

ROBOT_WIDTH_M = 0.28
"""The robot's width (m), thesis Table 3.1."""
ROBOT_LENGTH_M = 0.35
"""The robot's length (m), thesis Table 3.1."""
WHEEL_DIAMETER_M = 0.10
"""The wheels' diameter (m), thesis Table 3.1."""
WHEEL_THICKNESS_M = 0.025
ROBOT_MASS_KG = 3.4
STEPS_PER_REV = 200
"""Steps per wheel turn of the NEMA 17 steppers (1.8 degrees a step), thesis section 3.2."""
TRACK_WIDTH_M = ROBOT_WIDTH_M - WHEEL_THICKNESS_M
"""Assumed track width b (0.255 m): robot width minus one wheel thickness."""

THESIS_SPEED_MPS = 0.05
"""The constant driving speed of the thesis experiments (Tables 5.7 and 5.8)."""

WHEEL_SPEED_MAX_MPS = 0.20
"""Assumed wheel surface speed limit (m/s); not in the thesis."""

WHEEL_ACCEL_MAX_MPS2 = 0.50
"""Assumed wheel surface acceleration limit (m/s^2); not in the thesis."""


@dataclass(frozen=True)
class Limits:
    """Drive limits of a differential-drive robot, checked when built.

    Parameters
    ----------
    wheel_speed : float
        Largest wheel surface speed ``|v +- w b/2|`` in m/s (> 0).
    wheel_accel : float
        Largest wheel surface acceleration in m/s^2 (> 0).
    v_max : float
        Largest body speed ``|v|`` in m/s (> 0); ``inf`` leaves only the wheel limit.
    w_max : float
        Largest turn rate ``|w|`` in rad/s (> 0); ``inf`` leaves only the wheel limit.
    track_width : float
        Track width ``b`` in metres (> 0).

    Examples
    --------
    >>> Limits(wheel_speed=0.1).wheel_speed
    0.1
    """

    wheel_speed: float = WHEEL_SPEED_MAX_MPS
    wheel_accel: float = WHEEL_ACCEL_MAX_MPS2
    v_max: float = math.inf
    w_max: float = math.inf
    track_width: float = TRACK_WIDTH_M

    def __post_init__(self) -> None:
        for name in ("wheel_speed", "wheel_accel", "v_max", "w_max", "track_width"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0) or math.isnan(value):
                raise InvalidLimitsError(f"Limits.{name} must be a number > 0, got {value!r}")
        for name in ("wheel_speed", "wheel_accel", "track_width"):
            if math.isinf(getattr(self, name)):
                raise InvalidLimitsError(f"Limits.{name} must be finite, got inf")

    @property
    def speed(self) -> float:
        """Largest body speed on a straight line: ``min(v_max, wheel_speed)``."""
        return min(self.v_max, self.wheel_speed)

    @property
    def turn_rate(self) -> float:
        """Largest turn rate in place: ``min(w_max, 2 wheel_speed / b)``."""
        return min(self.w_max, 2.0 * self.wheel_speed / self.track_width)

    @property
    def turn_accel(self) -> float:
        """Largest angular acceleration in place: ``2 wheel_accel / b``."""
        return 2.0 * self.wheel_accel / self.track_width


def wheel_speeds(
    v: ArrayLike, w: ArrayLike, track_width: float = TRACK_WIDTH_M
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Left and right wheel surface speeds of body speed ``v`` and turn rate ``w`` (eq. 4.26-4.27).

    Examples
    --------
    >>> left, right = wheel_speeds(0.1, 1.0, track_width=0.2)
    >>> float(left), float(right)
    (0.0, 0.2)
    """
    v_arr = np.asarray(v, dtype=float)
    half = np.asarray(w, dtype=float) * track_width / 2.0
    return v_arr - half, v_arr + half


def body_velocity(
    left: ArrayLike, right: ArrayLike, track_width: float = TRACK_WIDTH_M
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Body speed and turn rate of left/right wheel speeds (eq. 3.6): the inverse of
    :func:`wheel_speeds`.

    Examples
    --------
    >>> v, w = body_velocity(0.0, 0.2, track_width=0.2)
    >>> float(v), float(w)
    (0.1, 1.0)
    """
    left_arr = np.asarray(left, dtype=float)
    right_arr = np.asarray(right, dtype=float)
    return (right_arr + left_arr) / 2.0, (right_arr - left_arr) / track_width
