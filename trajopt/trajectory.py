"""Time-parametrised trajectories of a differential-drive robot: callables of time."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import InvalidTimeError, InvalidWaypointsError
from trajopt.path import wrap_angle
from trajopt.robot_model import TRACK_WIDTH_M, wheel_speeds

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TrajectoryPoint:
    """The reference state at time(s) ``t``: pose, velocities and accelerations (SI units).

    ``a`` is dv/dt and ``alpha`` is dw/dt. Each field is an array of the shape of ``t``.
    """

    t: FloatArray
    x: FloatArray
    y: FloatArray
    theta: FloatArray
    v: FloatArray
    w: FloatArray
    a: FloatArray
    alpha: FloatArray


@dataclass(frozen=True)
class Spin:
    """A turn in place: from ``t_start`` to ``t_end`` at ``(x, y)``, by ``angle`` radians."""

    t_start: float
    t_end: float
    x: float
    y: float
    angle: float


@dataclass(frozen=True)
class Drift:
    """Largest accumulated disagreement of a trajectory's pose with its own ``v`` and ``w``.

    ``heading_rad``: ``|theta(t) - theta(0) - integral of w|``; ``position_m``: the distance of
    ``(x, y)(t)`` from the start plus the integral of ``v`` along the heading; both maxima over
    the knots. See :meth:`Trajectory.drift`.
    """

    heading_rad: float
    position_m: float


class Trajectory:
    """A trajectory given by knots; between knots v and w change linearly (constant accelerations).

    Position and heading between knots are cubic Hermite interpolants whose end derivatives are
    the knots' velocities ``(v cos theta, v sin theta)`` and ``w``, so a straight line at constant
    acceleration and a turn in place at constant angular acceleration are reproduced exactly; on
    curves the knots must be dense (the builders in :mod:`trajopt` space them a few mm apart).

    Parameters
    ----------
    t : array_like, shape (n,)
        Knot times in s, strictly increasing from 0.
    x, y, theta, v, w : array_like, shape (n,)
        Pose (m, rad), body speed (m/s) and turn rate (rad/s) at the knots.
    spins : sequence of Spin
        Turns in place along the trajectory, for the record.
    track_width : float
        Track width used by :meth:`wheel_speeds` by default.
    waypoint_times : array_like, optional
        Time of arrival at each waypoint of the route, where the builder knows it.

    Examples
    --------
    >>> traj = Trajectory([0, 1, 2], [0, 0.05, 0.1], [0, 0, 0], [0, 0, 0], [0.05] * 3, [0] * 3)
    >>> traj.duration, float(traj(1.5).x)
    (2.0, 0.075)
    """

    def __init__(
        self,
        t: ArrayLike,
        x: ArrayLike,
        y: ArrayLike,
        theta: ArrayLike,
        v: ArrayLike,
        w: ArrayLike,
        spins: tuple[Spin, ...] | list[Spin] = (),
        track_width: float = TRACK_WIDTH_M,
        waypoint_times: ArrayLike | None = None,
    ) -> None:
        arrays = [np.array(a, dtype=float).ravel() for a in (t, x, y, theta, v, w)]
        n = len(arrays[0])
        names = ("t", "x", "y", "theta", "v", "w")
        for name, arr in zip(names, arrays, strict=True):
            if len(arr) != n:
                raise InvalidWaypointsError(
                    f"Trajectory {name} must have {n} knots like t, got {len(arr)}"
                )
            if not np.all(np.isfinite(arr)):
                raise InvalidWaypointsError(f"Trajectory {name} must be finite")
        if n < 2 or arrays[0][0] != 0.0 or np.any(np.diff(arrays[0]) <= 0):
            raise InvalidWaypointsError(
                "Trajectory t must be strictly increasing from 0 with at least 2 knots"
            )
        self._t, self._x, self._y, theta_arr, self._v, self._w = arrays
        self._theta = np.unwrap(theta_arr)
        h = np.diff(self._t)
        self._a = np.diff(self._v) / h
        self._alpha = np.diff(self._w) / h
        self.spins: tuple[Spin, ...] = tuple(spins)
        self.track_width = float(track_width)
        self.waypoint_times = (
            None if waypoint_times is None else np.asarray(waypoint_times, dtype=float)
        )

    @property
    def duration(self) -> float:
        """Time to drive the whole trajectory, in seconds."""
        return float(self._t[-1])

    @property
    def knots(self) -> TrajectoryPoint:
        """The knots themselves (accelerations are those of the interval after each knot)."""
        return TrajectoryPoint(
            t=self._t.copy(),
            x=self._x.copy(),
            y=self._y.copy(),
            theta=wrap_angle(self._theta),
            v=self._v.copy(),
            w=self._w.copy(),
            a=np.append(self._a, 0.0),
            alpha=np.append(self._alpha, 0.0),
        )

    def __call__(self, t: ArrayLike) -> TrajectoryPoint:
        """The reference state at time(s) ``t``, clamped to ``[0, duration]``.

        Raises
        ------
        InvalidTimeError
            When a time is NaN (infinite times clamp to the ends like any other).
        """
        tq = np.asarray(t, dtype=float)
        if np.isnan(tq).any():
            raise InvalidTimeError(f"t must not be NaN, got {t!r}")
        tq = np.clip(tq, 0.0, self.duration)
        i = np.clip(np.searchsorted(self._t, tq, side="right") - 1, 0, len(self._t) - 2)
        h = self._t[i + 1] - self._t[i]
        tau = tq - self._t[i]
        u = tau / h
        th0, th1 = self._theta[i], self._theta[i + 1]
        vx0, vy0 = self._v[i] * np.cos(th0), self._v[i] * np.sin(th0)
        vx1, vy1 = self._v[i + 1] * np.cos(th1), self._v[i + 1] * np.sin(th1)
        x = _hermite(self._x[i], self._x[i + 1], vx0 * h, vx1 * h, u)
        y = _hermite(self._y[i], self._y[i + 1], vy0 * h, vy1 * h, u)
        theta = _hermite(th0, th1, self._w[i] * h, self._w[i + 1] * h, u)
        return TrajectoryPoint(
            t=tq,
            x=x,
            y=y,
            theta=wrap_angle(theta),
            v=self._v[i] + self._a[i] * tau,
            w=self._w[i] + self._alpha[i] * tau,
            a=self._a[i],
            alpha=self._alpha[i],
        )

    def sample(self, rate_hz: float = 100.0) -> TrajectoryPoint:
        """States at ``rate_hz`` from 0, the last sample at the end.

        Examples
        --------
        >>> traj = Trajectory([0, 1], [0, 0.1], [0, 0], [0, 0], [0.1, 0.1], [0, 0])
        >>> len(traj.sample(100).t)
        101
        """
        n = int(np.floor(self.duration * rate_hz + 1e-9))
        t = np.arange(n + 1) / rate_hz
        if t[-1] < self.duration - 1e-12:
            t = np.append(t, self.duration)
        return self(t)

    def arc_length(self, t: ArrayLike | None = None) -> FloatArray:
        """Distance driven (integral of ``|v|``) up to time(s) ``t``; at the knots by default."""
        v0, v1 = np.abs(self._v[:-1]), np.abs(self._v[1:])
        same_sign = self._v[:-1] * self._v[1:] >= 0
        # |v| is linear unless v changes sign inside the interval: then two triangles
        area = np.where(same_sign, v0 + v1, (v0**2 + v1**2) / np.maximum(v0 + v1, 1e-300))
        s = np.concatenate([[0.0], np.cumsum(0.5 * area * np.diff(self._t))])
        return s if t is None else np.interp(np.asarray(t, dtype=float), self._t, s)

    def sample_arc_length(self, ds: float) -> TrajectoryPoint:
        """States at every ``ds`` metres driven (turns in place add no distance).

        Distance is interpolated linearly in time between knots, so with knots a few mm apart the
        spacing is ``ds`` to within a fraction of a percent.

        Examples
        --------
        >>> traj = Trajectory([0, 1], [0, 0.1], [0, 0], [0, 0], [0.1, 0.1], [0, 0])
        >>> traj.sample_arc_length(0.05).x.round(3).tolist()
        [0.0, 0.05, 0.1]
        """
        s = self.arc_length()
        targets = np.arange(0.0, s[-1] + 1e-12, ds)
        # s is non-decreasing; the first knot of each distance is a fine inverse
        keep = np.concatenate([[True], np.diff(s) > 0])
        return self(np.interp(targets, s[keep], self._t[keep]))

    def drift(self) -> Drift:
        """How far the pose strays from the integral of the trajectory's own ``v`` and ``w``.

        The heading is compared with ``theta(0)`` plus the integral of ``w`` (exact: ``w`` is
        linear between knots), the position with ``(x, y)(0)`` plus the integral of
        ``v (cos theta, sin theta)`` (Simpson, 4 panels per knot interval, on the interpolated
        heading); each difference is accumulated from the start and its largest value returned.
        A tracker's feed-forward (``v``, ``w``) drives the robot along the pose only when both are
        small.

        Examples
        --------
        >>> line = Trajectory([0, 1], [0, 0.1], [0, 0], [0, 0], [0.1, 0.1], [0, 0])
        >>> d = line.drift()
        >>> d.heading_rad, round(d.position_m, 12)
        (0.0, 0.0)
        >>> wrong = Trajectory([0, 1], [0, 0.1], [0, 0], [0, 0], [0.1, 0.1], [0, 0.5])
        >>> round(wrong.drift().heading_rad, 3)  # w says it turned a quarter radian; theta did not
        0.25
        """
        h = np.diff(self._t)
        turned = np.cumsum(np.diff(self._theta) - 0.5 * (self._w[:-1] + self._w[1:]) * h)
        u = np.linspace(0.0, 1.0, 9)
        simpson = np.array([1, 4, 2, 4, 2, 4, 2, 4, 1]) / 24.0
        p = self(self._t[:-1, None] + h[:, None] * u[None, :])
        step = (p.v * np.cos(p.theta)) @ simpson * h, (p.v * np.sin(p.theta)) @ simpson * h
        ex = np.cumsum(np.diff(self._x) - step[0])
        ey = np.cumsum(np.diff(self._y) - step[1])
        return Drift(
            heading_rad=float(np.abs(turned).max()),
            position_m=float(np.hypot(ex, ey).max()),
        )

    def wheel_speeds(
        self, t: ArrayLike | None = None, track_width: float | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Left and right wheel surface speeds (m/s) at time(s) ``t`` (the knots by default).

        Between knots they change linearly, so their extremes are at the knots.
        """
        p = self.knots if t is None else self(t)
        return wheel_speeds(p.v, p.w, self.track_width if track_width is None else track_width)

    def wheel_accelerations(
        self, track_width: float | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Left and right wheel accelerations (m/s^2) on each knot interval (constant within it)."""
        b = self.track_width if track_width is None else track_width
        return wheel_speeds(self._a, self._alpha, b)

    def to_dict(self, rate_hz: float = 100.0) -> dict[str, list[float]]:
        """The trajectory sampled at ``rate_hz`` as JSON-ready lists ``t, x, y, theta, v, w``."""
        p = self.sample(rate_hz)
        return {k: getattr(p, k).tolist() for k in ("t", "x", "y", "theta", "v", "w")}


def _hermite(p0, p1, m0, m1, u):
    """Cubic Hermite interpolation on u in [0, 1] with end tangents m0, m1 (already times h)."""
    u2, u3 = u * u, u * u * u
    return (
        (2 * u3 - 3 * u2 + 1) * p0
        + (u3 - 2 * u2 + u) * m0
        + (-2 * u3 + 3 * u2) * p1
        + (u3 - u2) * m1
    )
