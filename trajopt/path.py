"""Geometric paths: densely sampled curves with heading, curvature and turns in place."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt._checks import as_waypoints, positive
from trajopt.errors import InvalidWaypointsError

FloatArray = NDArray[np.float64]

MAX_TURN_RAD = 0.02
"""Largest heading change between consecutive samples of the paths trajopt builds, where the
path bends gently enough for MAX_REFINE times the requested sampling to resolve it."""

MAX_REFINE = 16
"""At most this many times the samples the requested spacing gives (a near-cusp of a spline has
unbounded curvature; its turn is then taken over steps ``ds / MAX_REFINE`` long)."""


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


def wrap(angle: float) -> float:
    """Wrap one angle to (-pi, pi]: :func:`wrap_angle` for the scalars of a control period
    (``math.remainder``, no array made).

    Examples
    --------
    >>> wrap(3 * math.pi / 2) == float(wrap_angle(3 * math.pi / 2))
    True
    """
    a = math.remainder(angle, 2.0 * math.pi)
    return math.pi if a == -math.pi else a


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
        cls,
        points: ArrayLike,
        waypoint_index: ArrayLike | None = None,
        ds: float | None = 0.01,
        cusp_angle: float = np.pi / 2,
    ) -> Path:
        """A path through ``points``: a cubic spline, turned in place at cusps.

        Between cusps the points are joined by a natural cubic spline in the chord-length
        parameter (C2, zero curvature at its ends), whose derivatives give heading and
        curvature; each chord is cut into pieces of at most ``ds`` and of at most
        :data:`MAX_TURN_RAD` of heading. Where the direction of the
        chords turns by more than ``cusp_angle`` at a point (the path reverses), the robot stops
        there and turns in place (``spin``), so heading, curvature and position stay consistent.

        Parameters
        ----------
        points : array_like, shape (n, 2)
            Points in metres; consecutive points must differ.
        waypoint_index : array_like of int, optional
            Indices into ``points`` of the route's waypoints; the two end points by default.
        ds : float or None
            Longest sample step (m); None keeps only the given points.
        cusp_angle : float
            Turn between consecutive chords (rad) above which the path turns in place.

        Examples
        --------
        >>> t = np.linspace(0, np.pi, 200)
        >>> p = Path.from_points(np.column_stack([np.cos(t), np.sin(t)]))
        >>> round(float(np.median(p.kappa)), 3)
        1.0
        >>> back = Path.from_points([[0, 0], [1, 0], [0.5, 0]], ds=0.25)
        >>> back.spin.round(4).tolist(), back.x.tolist()
        ([0.0, 0.0, 0.0, 0.0, 3.1416, 0.0, 0.0], [0.0, 0.25, 0.5, 0.75, 1.0, 0.75, 0.5])
        """
        pts = as_waypoints(points, "points")
        if ds is not None:
            ds = positive(ds, "ds")
        index = np.array([0, len(pts) - 1] if waypoint_index is None else waypoint_index)
        index = index.astype(np.int64)
        if np.any(index < 0) or np.any(index >= len(pts)) or np.any(np.diff(index) < 0):
            raise InvalidWaypointsError(
                f"waypoint_index must be sorted indices into points (0..{len(pts) - 1}), "
                f"got {index.tolist()}"
            )
        chord = np.diff(pts, axis=0)
        turn = wrap_angle(np.diff(np.arctan2(chord[:, 1], chord[:, 0])))
        cusps = (np.flatnonzero(np.abs(turn) > cusp_angle) + 1).tolist()
        pieces = []
        for a, b in zip([0, *cusps], [*cusps, len(pts) - 1], strict=True):
            pieces.append(_spline_piece(pts[a : b + 1], ds))
        # sample number of every input point, to carry the waypoint indices over
        steps = np.concatenate([piece[5] for piece in pieces])
        first = np.concatenate([[0], np.cumsum(steps)])
        xs, ys, th, ka, spin = ([pieces[0][k][:1]] for k in range(5))
        for piece in pieces:
            spin[-1][-1] = wrap_angle(piece[2][0] - th[-1][-1])
            for k, part in enumerate((xs, ys, th, ka, spin)):
                part.append(piece[k][1:])
        x, y = np.concatenate(xs), np.concatenate(ys)
        s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
        return cls(x, y, wrap_angle(np.concatenate(th)), np.concatenate(ka), s,
                   np.concatenate(spin), first[index].astype(np.int64))


def _spline_piece(pts: FloatArray, ds: float | None):
    """x, y, heading, curvature, zero spins and steps per chord of a natural cubic spline."""
    from scipy.interpolate import CubicSpline

    u = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    curve = CubicSpline(u, pts, bc_type="natural")
    steps = np.ones(len(pts) - 1, dtype=np.int64)
    if ds is not None:
        # at most ds, and at most MAX_TURN_RAD of heading (curvature at 8 points per chord)
        probe = u[:-1, None] + np.diff(u)[:, None] * np.linspace(0.0, 1.0, 8)[None, :]
        d1, d2 = curve(probe, 1), curve(probe, 2)
        kappa = np.abs(d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]) / np.hypot(
            d1[..., 0], d1[..., 1]) ** 3
        plain = np.ceil(np.diff(u) / ds)
        turn = np.minimum(kappa.max(axis=1) * np.diff(u) / MAX_TURN_RAD, MAX_REFINE * plain)
        steps = np.maximum(1, np.ceil(np.maximum(plain, turn))).astype(np.int64)
    fine = np.concatenate(
        [np.linspace(a, b, m, endpoint=False) for a, b, m in zip(u[:-1], u[1:], steps,
                                                                 strict=True)] + [u[-1:]]
    )
    p, d1, d2 = curve(fine), curve(fine, 1), curve(fine, 2)
    kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(d1[:, 0], d1[:, 1]) ** 3
    theta = np.unwrap(np.arctan2(d1[:, 1], d1[:, 0]))
    return p[:, 0], p[:, 1], theta, kappa, np.zeros(len(fine)), steps
