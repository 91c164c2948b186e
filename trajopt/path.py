"""Geometric paths: densely sampled curves with heading, curvature and turns in place."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt._checks import as_waypoints
from trajopt.errors import InvalidWaypointsError

FloatArray = NDArray[np.float64]


def wrap_angle(angle: ArrayLike) -> FloatArray:
    """Wrap angles to (-pi, pi].

    Examples
    --------
    >>> float(wrap_angle(3 * np.pi / 2))
    -1.5707963267948966
    """
    a = np.asarray(angle, dtype=float)
    wrapped = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    return np.where(wrapped == -np.pi, np.pi, wrapped)


@dataclass(frozen=True)
class Path:
    """A geometric path sampled densely along its arc length.

    Between samples the path is taken as straight with curvature changing linearly; at sample ``i``
    the robot may turn in place by ``spin[i]`` radians before going on (a differential drive can).

    Attributes
    ----------
    x, y : ndarray
        Sample positions in metres, shape (n,).
    theta : ndarray
        Heading on arrival at each sample (rad); the heading on departure is ``theta + spin``.
    kappa : ndarray
        Signed curvature at each sample (1/m).
    s : ndarray
        Arc length from the start (m), strictly increasing.
    spin : ndarray
        Signed turn in place at each sample (rad), mostly zero.
    waypoint_index : ndarray
        Index of the sample at each waypoint of the route the path was built from.
    """

    x: FloatArray
    y: FloatArray
    theta: FloatArray
    kappa: FloatArray
    s: FloatArray
    spin: FloatArray
    waypoint_index: NDArray[np.int64]

    def __post_init__(self) -> None:
        n = len(self.x)
        for name in ("y", "theta", "kappa", "s", "spin"):
            if len(getattr(self, name)) != n:
                raise InvalidWaypointsError(
                    f"Path.{name} must have the length of Path.x ({n}), "
                    f"got {len(getattr(self, name))}"
                )
        if n < 2 or np.any(np.diff(self.s) <= 0):
            raise InvalidWaypointsError(
                "Path.s must be strictly increasing with at least 2 samples"
            )

    @property
    def length(self) -> float:
        """Total arc length in metres."""
        return float(self.s[-1])

    @property
    def points(self) -> FloatArray:
        """Sample positions as an (n, 2) array."""
        return np.column_stack([self.x, self.y])

    @classmethod
    def from_points(
        cls, points: ArrayLike, waypoint_index: ArrayLike | None = None
    ) -> Path:
        """Build a path through dense ``points``, heading and curvature from finite differences.

        Parameters
        ----------
        points : array_like, shape (n, 2)
            Points in metres; consecutive points must differ.
        waypoint_index : array_like of int, optional
            Sample indices of the route's waypoints; the two end points by default.

        Examples
        --------
        >>> t = np.linspace(0, np.pi, 200)
        >>> p = Path.from_points(np.column_stack([np.cos(t), np.sin(t)]))
        >>> round(float(np.median(p.kappa)), 3)
        1.0
        """
        pts = as_waypoints(points, "points")
        step = np.diff(pts, axis=0)
        s = np.concatenate([[0.0], np.cumsum(np.hypot(step[:, 0], step[:, 1]))])
        dx = np.gradient(pts[:, 0], s)
        dy = np.gradient(pts[:, 1], s)
        theta = np.unwrap(np.arctan2(dy, dx))
        kappa = np.gradient(theta, s)
        if waypoint_index is None:
            index = np.array([0, len(pts) - 1], dtype=np.int64)
        else:
            index = np.asarray(waypoint_index, dtype=np.int64)
            if np.any(index < 0) or np.any(index >= len(pts)) or np.any(np.diff(index) < 0):
                raise InvalidWaypointsError(
                    f"waypoint_index must be sorted indices into points (0..{len(pts) - 1}), "
                    f"got {index.tolist()}"
                )
        return cls(pts[:, 0], pts[:, 1], wrap_angle(theta), kappa, s, np.zeros(len(pts)), index)
