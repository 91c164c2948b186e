"""Wheel odometry of the differential-drive robot (thesis section 3.4.2, eq. 3.5-3.6 and 3.12-3.13).

Two integrators of the unicycle model (eq. 3.12) over one sampling interval: ``"euler"``, the
thesis's eq. 3.13, and ``"arc"``, the exact solution for constant ``V`` and ``w`` over the interval
(the robot moves on a circular arc). Both are written as a chord of length ``V dt sinc(w dt / 2)``
along the mid-interval heading (``"euler"`` uses the start heading and no sinc), so the Jacobian
with respect to heading is the same expression for both: ``dx/dtheta = -dy``, ``dy/dtheta = dx``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from localize.errors import InvalidInputError

MOTION_MODELS = ("euler", "arc")

#: Track width b assumed for the thesis robot: Table 3.1 gives a body 0.28 m wide with wheels
#: 0.025 m thick; wheels sitting inside that width put the contact points 0.28 - 0.025 m apart.
THESIS_TRACK_WIDTH_M = 0.255
THESIS_WHEEL_DIAMETER_M = 0.10
THESIS_STEPS_PER_REV = 200


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64] | float:
    """Wrap angles to (-pi, pi].

    Examples
    --------
    >>> float(wrap_angle(3 * np.pi / 2))
    -1.5707963267948966
    """
    a = np.asarray(angle, dtype=float)
    wrapped = np.pi - np.mod(np.pi - a, 2 * np.pi)
    return float(wrapped) if wrapped.ndim == 0 else wrapped


@njit(cache=True)
def wrap(a: float) -> float:
    """:func:`wrap_angle` of one angle, compiled for the filter's and odometry's kernels."""
    return math.pi - (math.pi - a) % (2 * math.pi)


@njit(cache=True)
def chord(theta: float, v: float, w: float, dt: float, arc: bool) -> tuple[float, float, float]:
    """Displacement (dx, dy) over dt and the heading it is taken along."""
    if not arc:
        return v * dt * math.cos(theta), v * dt * math.sin(theta), theta
    half = 0.5 * w * dt
    sinc = 1.0 - half * half / 6.0 if abs(half) < 1e-4 else math.sin(half) / half
    mid = theta + half
    return v * dt * sinc * math.cos(mid), v * dt * sinc * math.sin(mid), mid


@njit(cache=True)
def _integrate(poses: np.ndarray, v: np.ndarray, w: np.ndarray, dt: np.ndarray, arc: bool) -> None:
    for k in range(len(v)):
        dx, dy, _ = chord(poses[k, 2], v[k], w[k], dt[k], arc)
        poses[k + 1, 0] = poses[k, 0] + dx
        poses[k + 1, 1] = poses[k, 1] + dy
        poses[k + 1, 2] = wrap(poses[k, 2] + w[k] * dt[k])


def body_velocity(
    v_left: ArrayLike, v_right: ArrayLike, track_width: float = THESIS_TRACK_WIDTH_M
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Linear and angular velocity from the wheel speeds, eq. 3.5-3.6.

    Examples
    --------
    >>> v, w = body_velocity([0.1], [0.2], track_width=0.25)
    >>> v.round(6), w.round(6)
    (array([0.15]), array([0.4]))
    """
    check_positive("track_width", track_width)
    vl = np.asarray(v_left, dtype=float)
    vr = np.asarray(v_right, dtype=float)
    return (vr + vl) / 2.0, (vr - vl) / track_width


def integrate(
    pose0: ArrayLike,
    v: ArrayLike,
    w: ArrayLike,
    dt: ArrayLike,
    model: str = "arc",
) -> NDArray[np.float64]:
    """Dead-reckon a pose sequence from body velocities (eq. 3.12; ``model="euler"`` is eq. 3.13).

    Parameters
    ----------
    pose0 : array_like, shape (3,)
        Start pose [x, y, theta].
    v, w : array_like, shape (k,)
        Linear (m/s) and angular (rad/s) velocity held over each interval.
    dt : float or array_like, shape (k,)
        Interval lengths, seconds.
    model : {"arc", "euler"}

    Returns
    -------
    ndarray, shape (k + 1, 3)
        Poses at the start and after each interval, heading wrapped to (-pi, pi].

    Examples
    --------
    >>> integrate([0, 0, 0], [1.0], [np.pi / 2], [1.0]).round(4)
    array([[0.    , 0.    , 0.    ],
           [0.6366, 0.6366, 1.5708]])
    """
    arc = model_flag(model)
    p0 = np.asarray(pose0, dtype=float)
    if p0.shape != (3,):
        raise InvalidInputError(f"pose0 must have shape (3,), got {p0.shape}")
    vv = np.atleast_1d(np.asarray(v, dtype=float))
    ww = np.atleast_1d(np.asarray(w, dtype=float))
    dd = np.broadcast_to(np.asarray(dt, dtype=float), vv.shape).copy()
    if vv.ndim != 1 or ww.shape != vv.shape:
        raise InvalidInputError(f"v and w must be 1-D of equal length, got {vv.shape}, {ww.shape}")
    if np.any(dd < 0):
        raise InvalidInputError("dt must be >= 0 for every interval, got a negative value")
    poses = np.empty((len(vv) + 1, 3))
    poses[0] = p0
    _integrate(poses, vv, ww, dd, arc)
    return poses


def model_flag(model: str) -> bool:
    """Whether ``model`` (checked) is the exact arc model rather than Euler's."""
    if model not in MOTION_MODELS:
        raise InvalidInputError(f"model must be one of {MOTION_MODELS}, got {model!r}")
    return model == "arc"


def check_positive(name: str, value: float) -> None:
    """Raise :class:`InvalidInputError` naming ``name`` unless ``value`` is positive and finite."""
    if not (np.isfinite(value) and value > 0):
        raise InvalidInputError(f"{name} must be a positive finite number, got {value!r}")


@dataclass(frozen=True)
class WheelGeometry:
    """Wheel geometry that turns step counts into distances (thesis Table 3.1).

    Attributes
    ----------
    track_width_m : float
        Distance b between the wheel contact points.
    wheel_diameter_m : float
    steps_per_rev : int
    """

    track_width_m: float = THESIS_TRACK_WIDTH_M
    wheel_diameter_m: float = THESIS_WHEEL_DIAMETER_M
    steps_per_rev: int = THESIS_STEPS_PER_REV

    def __post_init__(self) -> None:
        check_positive("track_width_m", self.track_width_m)
        check_positive("wheel_diameter_m", self.wheel_diameter_m)
        check_positive("steps_per_rev", self.steps_per_rev)

    @property
    def metres_per_step(self) -> float:
        """Wheel travel of one motor step."""
        return math.pi * self.wheel_diameter_m / self.steps_per_rev


class Odometry:
    """Pose from cumulative step counts, integrated interval by interval.

    Parameters
    ----------
    pose0 : array_like, shape (3,)
        Start pose [x, y, theta].
    geometry : WheelGeometry
    model : {"arc", "euler"}

    Examples
    --------
    >>> odo = Odometry([0.0, 0.0, 0.0])
    >>> odo.update(0.0, 0, 0)
    >>> v, w = odo.update(1.0, 100, 100)   # half a turn of both wheels in one second
    >>> round(float(odo.pose[0]), 4), round(v, 4), w
    (0.1571, 0.1571, 0.0)
    """

    def __init__(
        self, pose0: ArrayLike, geometry: WheelGeometry | None = None, model: str = "arc"
    ) -> None:
        self._arc = model_flag(model)
        self.geometry = geometry if geometry is not None else WheelGeometry()
        self.pose = np.array(pose0, dtype=float)
        if self.pose.shape != (3,):
            raise InvalidInputError(f"pose0 must have shape (3,), got {self.pose.shape}")
        self._last: tuple[float, int, int] | None = None

    def update(self, t_s: float, left_steps: int, right_steps: int) -> tuple[float, float] | None:
        """Advance to a new reading; return the interval's (V, w), or None on the first reading."""
        last, self._last = self._last, (t_s, left_steps, right_steps)
        if last is None:
            return None
        dt = t_s - last[0]
        if dt <= 0:
            raise InvalidInputError(f"t_s must increase between readings, got {last[0]} -> {t_s}")
        step = self.geometry.metres_per_step
        vl = (left_steps - last[1]) * step / dt
        vr = (right_steps - last[2]) * step / dt
        v, w = (vr + vl) / 2.0, (vr - vl) / self.geometry.track_width_m
        dx, dy, _ = chord(self.pose[2], v, w, dt, self._arc)
        self.pose += (dx, dy, 0.0)
        self.pose[2] = wrap(self.pose[2] + w * dt)
        return v, w
