"""Time parametrisation of a geometric path under the robot's drive limits.

A forward-backward pass over the path's samples (the numerical-integration form of time-optimal
path parametrisation, as in TOPP) gives the fastest speed profile ``v(s)`` that keeps, at every
sample and on every interval between samples,

- ``|v| <= v_max``, ``|w| = |kappa v| <= w_max`` and each wheel ``|v (1 +- kappa b/2)|`` within
  the wheel speed limit;
- each wheel's acceleration ``d/dt [v (1 +- kappa b/2)]`` within the wheel acceleration limit.

The pass works on ``x = v^2``, which is linear in ``s`` for constant acceleration; the wheel
acceleration bound is taken in the conservative form
``|a| (1 + |kappa|_max b/2) + v^2 |dkappa/ds| b/2 <= a_wheel`` on each interval, under which the
forward and backward passes agree (the backward pass never breaks what the forward pass
guaranteed). The resulting knots are then checked with the exact discrete wheel accelerations and
the few samples where rounding exceeds a limit are slowed until none does.

Stops (turns in place, the ends, optional dwells at waypoints) are samples with ``v = 0``; a turn
in place is driven with a bang-coast-bang turn rate within the same wheel limits.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from trajopt._checks import positive
from trajopt.errors import InfeasibleError, InvalidLimitsError, InvalidWaypointsError
from trajopt.path import Path
from trajopt.robot_model import Limits
from trajopt.trajectory import Spin, Trajectory

FloatArray = NDArray[np.float64]
logger = logging.getLogger(__name__)

_REPAIR_ROUNDS = 60
_REL_TOL = 1e-9


@dataclass(frozen=True)
class Dwell:
    """What the robot does at each waypoint so its counter can measure.

    Parameters
    ----------
    stop_s : float
        Stand still this many seconds at every waypoint (0: no stop).
    speed : float or None
        Drive no faster than this (m/s) within ``radius`` metres of path around every waypoint.
    radius : float
        Half-length of the slow zone along the path (m).

    Examples
    --------
    >>> Dwell(stop_s=2.0).stop_s
    2.0
    """

    stop_s: float = 0.0
    speed: float | None = None
    radius: float = 0.0

    def __post_init__(self) -> None:
        positive(self.stop_s, "Dwell.stop_s", allow_zero=True)
        positive(self.radius, "Dwell.radius", allow_zero=True)
        if self.speed is not None:
            positive(self.speed, "Dwell.speed")


def time_parametrize(
    path: Path, limits: Limits | None = None, dwell: Dwell | None = None
) -> Trajectory:
    """The fastest trajectory along ``path`` that meets ``limits`` (see the module notes).

    Parameters
    ----------
    path : Path
        The geometric path, e.g. ``thesis_spline(waypoints).path()``.
    limits : Limits, optional
        Drive limits; the assumed robot limits by default.
    dwell : Dwell, optional
        Stops or slow zones at the path's waypoints.

    Returns
    -------
    Trajectory
        Starts and ends at rest; records its turns in place in ``spins``.

    Examples
    --------
    >>> from trajopt.spline import thesis_spline
    >>> traj = time_parametrize(thesis_spline([[0, 0], [1, 0]]).path(), Limits(v_max=0.1))
    >>> round(traj.duration, 2)
    10.2
    """
    if not isinstance(path, Path):
        raise InvalidWaypointsError(
            f"path must be a trajopt.Path (e.g. thesis_spline(...).path()), got "
            f"{type(path).__name__}"
        )
    limits = Limits() if limits is None else limits
    if not isinstance(limits, Limits):
        raise InvalidLimitsError(f"limits must be a trajopt.Limits, got {type(limits).__name__}")
    dwell = Dwell() if dwell is None else dwell
    cap = _speed_cap(path, limits, dwell)
    c, d = _interval_terms(path, limits)
    ds = np.diff(path.s)
    cap = np.minimum(cap, _accel_cap(d, limits.wheel_accel))
    for _ in range(_REPAIR_ROUNDS):
        x = _passes(cap, ds, c, d, limits.wheel_accel)
        v = np.sqrt(x)
        bad = _violations(path, v, limits)
        if not np.any(bad):
            return _build(path, v, limits, dwell)
        cap[:-1][bad] = x[:-1][bad] * 0.9
        cap[1:][bad] = np.minimum(cap[1:][bad], x[1:][bad] * 0.9)
    raise InfeasibleError(  # pragma: no cover - the conservative passes leave only rounding
        f"time_parametrize: wheel acceleration still above {limits.wheel_accel} m/s^2 after "
        f"{_REPAIR_ROUNDS} repair rounds"
    )


def _speed_cap(path: Path, limits: Limits, dwell: Dwell) -> FloatArray:
    """Largest v^2 at each sample from the speed limits, stops and slow zones."""
    half_b = limits.track_width / 2.0
    kappa = np.abs(path.kappa)
    v = np.minimum(limits.v_max, limits.wheel_speed / (1.0 + kappa * half_b))
    with np.errstate(divide="ignore"):
        v = np.minimum(v, np.where(kappa > 0, limits.w_max / kappa, np.inf))
    if dwell.speed is not None:
        near = np.abs(path.s[:, None] - path.s[path.waypoint_index][None, :]).min(axis=1)
        v = np.where(near <= dwell.radius, np.minimum(v, dwell.speed), v)
    stops = np.zeros(len(v), dtype=bool)
    stops[[0, -1]] = True
    stops |= path.spin != 0.0
    if dwell.stop_s > 0:
        stops[path.waypoint_index] = True
    v[stops] = 0.0
    if np.any(stops[:-1] & stops[1:]):
        i = int(np.flatnonzero(stops[:-1] & stops[1:])[0])
        raise InvalidLimitsError(
            f"path samples {i} and {i + 1} must not both be stops; sample the path more finely"
        )
    return v * v


def _interval_terms(path: Path, limits: Limits) -> tuple[FloatArray, FloatArray]:
    """Per interval: the largest wheel factor ``1 + |kappa| b/2`` and ``|dkappa/ds| b/2``."""
    half_b = limits.track_width / 2.0
    kappa = np.abs(path.kappa)
    c = 1.0 + np.maximum(kappa[:-1], kappa[1:]) * half_b
    d = np.abs(np.diff(path.kappa)) / np.diff(path.s) * half_b
    return c, d


def _accel_cap(d: FloatArray, accel: float) -> FloatArray:
    """v^2 <= accel / d at both ends of each interval (else the curvature change alone is too
    fast for the wheels)."""
    with np.errstate(divide="ignore"):
        per_interval = np.where(d > 0, accel / d, np.inf)
    cap = np.full(len(d) + 1, np.inf)
    cap[:-1] = per_interval
    cap[1:] = np.minimum(cap[1:], per_interval)
    return cap


def _passes(cap: FloatArray, ds: FloatArray, c: FloatArray, d: FloatArray, accel: float):
    """Forward then backward pass on v^2 (relation x_hi (1 + k) <= x_lo + K per interval)."""
    big = 2.0 * ds * accel / c
    small = 2.0 * ds * d / c
    x = cap.copy()
    for i in range(len(ds)):
        x[i + 1] = min(x[i + 1], (x[i] + big[i]) / (1.0 + small[i]))
    for i in range(len(ds) - 1, -1, -1):
        x[i] = min(x[i], (x[i + 1] + big[i]) / (1.0 + small[i]))
    return x


def _violations(path: Path, v: FloatArray, limits: Limits) -> NDArray[np.bool_]:
    """Intervals whose exact wheel acceleration (as the Trajectory will drive it) is too high."""
    half_b = limits.track_width / 2.0
    dt = 2.0 * np.diff(path.s) / (v[:-1] + v[1:])
    w = path.kappa * v
    dv, dw = np.diff(v), np.diff(w)
    peak = np.maximum(np.abs(dv - dw * half_b), np.abs(dv + dw * half_b)) / dt
    return peak > limits.wheel_accel * (1.0 + _REL_TOL) - 1e-15


def _spin_profile(angle: float, limits: Limits) -> tuple[FloatArray, FloatArray]:
    """Times and turn rates of the knots of a bang-coast-bang turn in place by ``angle``."""
    rate, accel = limits.turn_rate, limits.turn_accel
    sign = math.copysign(1.0, angle)
    if abs(angle) <= rate * rate / accel:
        t_acc = math.sqrt(abs(angle) / accel)
        return np.array([t_acc, 2 * t_acc]), sign * np.array([accel * t_acc, 0.0])
    t_acc = rate / accel
    t_coast = (abs(angle) - rate * t_acc) / rate
    times = np.array([t_acc, t_acc + t_coast, 2 * t_acc + t_coast])
    return times, sign * np.array([rate, rate, 0.0])


def _build(path: Path, v: FloatArray, limits: Limits, dwell: Dwell) -> Trajectory:
    """Knots of the trajectory: one per sample, plus the dwells and turns in place."""
    dt = 2.0 * np.diff(path.s) / (v[:-1] + v[1:])
    arrive = np.concatenate([[0.0], np.cumsum(dt)])
    is_waypoint = np.zeros(len(v), dtype=bool)
    is_waypoint[path.waypoint_index] = True
    knots: list[tuple[float, float, float, float, float, float]] = []
    spins: list[Spin] = []
    reached: list[float] = []
    delay = 0.0
    for i in range(len(v)):
        t = arrive[i] + delay
        if is_waypoint[i]:
            reached.append(t)
        heading = float(path.theta[i])  # Trajectory unwraps; spin knots are < pi apart
        knots.append((t, path.x[i], path.y[i], heading, v[i], path.kappa[i] * v[i]))
        if is_waypoint[i] and dwell.stop_s > 0:
            t += dwell.stop_s
            knots.append((t, path.x[i], path.y[i], heading, 0.0, 0.0))
        if path.spin[i] != 0.0:
            times, rates = _spin_profile(float(path.spin[i]), limits)
            angles = _spin_angles(times, rates)
            for tk, wk, ak in zip(times, rates, angles, strict=True):
                knots.append((t + tk, path.x[i], path.y[i], heading + ak, 0.0, wk))
            spins.append(Spin(t, t + times[-1], path.x[i], path.y[i], float(path.spin[i])))
            t += times[-1]
        delay = t - arrive[i]
    tk, xk, yk, thk, vk, wk = np.array(knots).T
    logger.debug("time_parametrize: %d knots, %.2f s, %d spins", len(knots), tk[-1], len(spins))
    return Trajectory(
        tk, xk, yk, thk, vk, wk, spins=spins, track_width=limits.track_width,
        waypoint_times=reached,
    )


def _spin_angles(times: FloatArray, rates: FloatArray) -> FloatArray:
    """Heading change at each knot of a spin profile (trapezoid rule is exact: w is piecewise
    linear)."""
    t = np.concatenate([[0.0], times])
    w = np.concatenate([[0.0], rates])
    return np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))
