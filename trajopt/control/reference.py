"""The reference a controller tracks: a dense table of the path with its time law.

Every controller consumes a :class:`Reference`: arc-length queries for the path followers (thesis
point and segment following, pure pursuit) and the reference state at time ``t`` for the
time-varying trackers. It is built from a :class:`trajopt.Trajectory` (:meth:`from_trajectory`,
its time law kept), a :class:`trajopt.Path` driven at constant speed (:meth:`from_path`) or
points driven at constant speed (:meth:`from_points`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt._checks import as_waypoints, positive
from trajopt.errors import InvalidWaypointsError

if TYPE_CHECKING:
    from trajopt.path import Path
    from trajopt.trajectory import Trajectory

Array = NDArray[np.float64]


class Reference:
    """A path sampled densely in time: position, heading, speed and turn rate at each sample.

    Parameters
    ----------
    t : array_like, shape (n,)
        Strictly increasing sample times from 0, seconds.
    xy : array_like, shape (n, 2)
        Positions at those times, metres.
    heading, speed, turn_rate : array_like, shape (n,), optional
        Reference heading (rad), body speed (m/s) and turn rate (rad/s); by default from finite
        differences of ``xy`` and ``t``.

    Attributes
    ----------
    t, xy, s : ndarray
        Times, positions and cumulative arc length of the samples.
    heading, speed, turn_rate : ndarray
        As given (heading unwrapped).

    Examples
    --------
    >>> ref = Reference.from_points([[0, 0], [1, 0]], speed=0.5)
    >>> ref.duration, ref.length
    (2.0, 1.0)
    >>> ref.state(1.0).round(3).tolist()
    [0.5, 0.0, 0.0, 0.5, 0.0]
    """

    def __init__(
        self,
        t: ArrayLike,
        xy: ArrayLike,
        heading: ArrayLike | None = None,
        speed: ArrayLike | None = None,
        turn_rate: ArrayLike | None = None,
    ) -> None:
        self.xy = np.array(xy, dtype=float)
        self.t = np.array(t, dtype=float)
        n = len(self.xy)
        if self.xy.ndim != 2 or self.xy.shape[1] != 2 or n < 2 or not np.all(np.isfinite(self.xy)):
            raise InvalidWaypointsError(
                f"xy must be a finite (n, 2) array with n >= 2, got shape {self.xy.shape}"
            )
        if self.t.shape != (n,) or self.t[0] != 0.0 or np.any(np.diff(self.t) <= 0):
            raise InvalidWaypointsError(
                f"t must be strictly increasing from 0 with one time per point ({n}), "
                f"got shape {self.t.shape}"
            )
        self.s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self.xy, axis=0).T))])
        if heading is None:
            d = np.gradient(self.xy, axis=0)
            heading = np.arctan2(d[:, 1], d[:, 0])
        self.heading = np.unwrap(np.asarray(heading, dtype=float))
        self.speed = np.gradient(self.s, self.t) if speed is None else np.asarray(speed, float)
        self.turn_rate = (
            np.gradient(self.heading, self.t) if turn_rate is None else np.asarray(turn_rate, float)
        )
        for name in ("heading", "speed", "turn_rate"):
            if getattr(self, name).shape != (n,):
                raise InvalidWaypointsError(
                    f"{name} must have one value per point ({n}), got {getattr(self, name).shape}"
                )
        if self.length <= 0:
            raise InvalidWaypointsError("xy must not stand still: the path has zero length")

    @classmethod
    def from_points(cls, points: ArrayLike, speed: float, spacing: float = 0.002) -> Reference:
        """The polyline through ``points`` resampled every ``spacing`` metres, at constant speed.

        Examples
        --------
        >>> Reference.from_points([[0, 0], [0, 1]], speed=0.1).duration
        10.0
        """
        pts = as_waypoints(points, "points")
        speed = positive(speed, "speed")
        spacing = positive(spacing, "spacing")
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        n = max(2, math.ceil(s[-1] / spacing) + 1)
        grid = np.linspace(0.0, s[-1], n)
        xy = np.column_stack([np.interp(grid, s, pts[:, 0]), np.interp(grid, s, pts[:, 1])])
        return cls(grid / speed, xy)

    @classmethod
    def from_path(cls, path: Path, speed: float) -> Reference:
        """A :class:`trajopt.Path` driven at constant ``speed`` (heading and curvature kept).

        Examples
        --------
        >>> from trajopt import thesis_spline
        >>> ref = Reference.from_path(thesis_spline([[0, 0], [1, 0]]).path(), speed=0.05)
        >>> round(ref.duration, 6)
        20.0
        """
        speed = positive(speed, "speed")
        if np.any(path.spin != 0.0):
            raise InvalidWaypointsError(
                "path turns in place; build a Trajectory for it and use Reference.from_trajectory"
            )
        return cls(path.s / speed, path.points, path.theta, np.full(len(path.s), speed),
                   path.kappa * speed)

    @classmethod
    def from_trajectory(cls, trajectory: Trajectory, dt: float = 0.02) -> Reference:
        """Sample a :class:`trajopt.Trajectory` every ``dt`` seconds, its time law kept.

        Examples
        --------
        >>> from trajopt import Trajectory
        >>> traj = Trajectory([0, 10], [0, 1], [0, 0], [0, 0], [0.1, 0.1], [0, 0])
        >>> round(Reference.from_trajectory(traj).length, 6)
        1.0
        """
        p = trajectory.sample(1.0 / positive(dt, "dt"))
        return cls(p.t, np.column_stack([p.x, p.y]), p.theta, p.v, p.w)

    @property
    def duration(self) -> float:
        """Time from the first to the last sample, seconds."""
        return float(self.t[-1])

    @property
    def length(self) -> float:
        """Arc length of the path, metres."""
        return float(self.s[-1])

    @property
    def end(self) -> Array:
        """Last position."""
        return self.xy[-1].copy()

    def state(self, t: float) -> Array:
        """Reference ``[x, y, heading, speed, turn_rate]`` at time ``t`` (clamped to the ends)."""
        tau = min(max(t, 0.0), self.duration)
        i = int(np.clip(np.searchsorted(self.t, tau) - 1, 0, len(self.t) - 2))
        a = (tau - self.t[i]) / (self.t[i + 1] - self.t[i])
        row = [self.xy[:, 0], self.xy[:, 1], self.heading, self.speed, self.turn_rate]
        out = np.array([(1 - a) * c[i] + a * c[i + 1] for c in row])
        if t > self.duration:  # after the end the reference stands at the goal
            out[3:] = 0.0
        return out

    def at_arc(self, s: float | ArrayLike) -> Array:
        """Positions at arc length(s) ``s`` (clamped to the ends)."""
        s_arr = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        return np.stack([np.interp(s_arr, self.s, self.xy[:, 0]),
                         np.interp(s_arr, self.s, self.xy[:, 1])], axis=-1)

    def heading_at_arc(self, s: float) -> float:
        """Tangent direction at arc length ``s``."""
        return float(np.interp(min(max(s, 0.0), self.length), self.s, self.heading))

    def resample(self, spacing: float) -> Array:
        """Points every ``spacing`` metres of arc length, both ends included: shape (k, 2)."""
        spacing = positive(spacing, "spacing")
        n = max(2, round(self.length / spacing) + 1)
        return self.at_arc(np.linspace(0.0, self.length, n))

    def project(self, xy: ArrayLike, s_lo: float = 0.0, s_hi: float = math.inf) -> float:
        """Arc length of the path point nearest to ``xy`` among those with ``s_lo <= s <= s_hi``.

        The window keeps the progress of a follower monotone where the path passes near itself.
        """
        p = np.asarray(xy, dtype=float)[:2]
        lo = max(0, int(np.searchsorted(self.s, s_lo)) - 1)
        hi = min(len(self.s), int(np.searchsorted(self.s, s_hi)) + 1)
        a, b = self.xy[lo : hi - 1], self.xy[lo + 1 : hi]
        if len(a) == 0:
            return float(min(max(s_lo, 0.0), self.length))
        ab = b - a
        len2 = np.sum(ab**2, axis=1)
        # Samples of a turn in place coincide: treat those pieces as points.
        u = np.clip(np.sum((p - a) * ab, axis=1) / np.maximum(len2, 1e-300), 0.0, 1.0)
        d2 = np.sum((a + u[:, None] * ab - p) ** 2, axis=1)
        k = int(np.argmin(d2))
        return float(self.s[lo + k] + u[k] * (self.s[lo + k + 1] - self.s[lo + k]))
