"""The thesis trajectory: cubic spline segments between consecutive waypoints (section 4.3).

Each segment ``n`` is a cubic Hermite curve from waypoint ``P_n`` to ``P_{n+1}`` whose end tangents
point along the waypoint headings of eq. 4.22,
``theta_n = atan2(y_{n+1} - y_{n-1}, x_{n+1} - x_{n-1})``; the two end points take the direction to
or from their one neighbour. The tangent length is the chord length ``D_n``, so in the chord-length
parameter the spline is C1 at every waypoint (and a straight segment is driven at uniform speed).
Each segment is sampled with ``k_s = round(D_n / spacing)`` points equidistant in arc length (the
thesis room: 24 segments of 0.67 m, 10 points each, 240 samples 0.067 m apart; section 5.3.3).

Where eq. 4.22 is undefined (the route turns straight back, ``P_{n-1} == P_{n+1}``) the robot
arrives along the incoming chord, turns in place by pi and leaves along the outgoing one. Given a
grid, a segment that would leave its free cells is driven straight, with turns in place at its
ends. The waypoint's ``spin`` is non-zero exactly where the robot turns in place.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicHermiteSpline, PPoly

from trajopt._checks import as_waypoints, positive
from trajopt.corridor import GridLike, on_free_cells
from trajopt.path import MAX_REFINE, MAX_TURN_RAD, Path, wrap_angle

FloatArray = NDArray[np.float64]

THESIS_SPACING_M = 0.067
"""Sample spacing of the thesis spline (section 5.3.3)."""

_ARC_TABLE = 257  # parameter samples per segment used to invert arc length


def thesis_headings(waypoints: ArrayLike) -> FloatArray:
    """Waypoint headings of eq. 4.22; end points point to/from their one neighbour.

    Where the neighbours coincide (a U-turn) the heading of the incoming chord is returned.

    Examples
    --------
    >>> thesis_headings([[0, 0], [1, 0], [1, 1]]).round(4).tolist()
    [0.0, 0.7854, 1.5708]
    """
    p = as_waypoints(waypoints)
    d = np.empty_like(p)
    d[1:-1] = p[2:] - p[:-2]
    d[0] = p[1] - p[0]
    d[-1] = p[-1] - p[-2]
    u_turn = np.zeros(len(p), dtype=bool)
    u_turn[1:-1] = np.all(d[1:-1] == 0.0, axis=1)
    d[u_turn] = (p[1:] - p[:-1])[:-1][u_turn[1:-1]]
    return np.arctan2(d[:, 1], d[:, 0])


@dataclass(frozen=True)
class ThesisSpline:
    """A cubic spline through waypoints, sampled as in the thesis; see :func:`thesis_spline`.

    Attributes
    ----------
    waypoints : ndarray, shape (k, 2)
        The route in metres.
    heading_in, heading_out : ndarray, shape (k,)
        Heading on arrival at and departure from each waypoint (equal unless the robot spins there).
    curve : scipy.interpolate.CubicHermiteSpline
        Every segment ``P(u)``, ``u`` in [0, 1], as one interpolant with a channel per segment
        (values of shape (k - 1, 2)): end points ``P_n``, ``P_{n+1}``, end tangents ``D_n``
        times the unit headings. Channels rather than one curve through all waypoints because a
        turn in place gives a waypoint two tangents.
    samples_per_segment : ndarray of int, shape (k - 1,)
        ``k_s`` of each segment.
    samples : ndarray, shape (sum k_s, 2)
        The ``k_s`` points of each segment, equidistant in arc length, excluding each segment's
        start and including its end (so the last sample is the last waypoint).
    """

    waypoints: FloatArray
    heading_in: FloatArray
    heading_out: FloatArray
    curve: CubicHermiteSpline
    samples_per_segment: NDArray[np.int64]
    samples: FloatArray

    @property
    def spin(self) -> FloatArray:
        """Signed turn in place at each waypoint (rad); zero where the spline takes the corner."""
        return wrap_angle(self.heading_out - self.heading_in)

    @property
    def n_segments(self) -> int:
        """Number of cubic segments, one less than the number of waypoints."""
        return len(self.waypoints) - 1

    @property
    def chord_lengths(self) -> FloatArray:
        """Straight-line length ``D_n`` of each segment."""
        return np.hypot(*np.diff(self.waypoints, axis=0).T)

    def evaluate(self, segment: int, u: ArrayLike, order: int = 0) -> FloatArray:
        """Position (order 0) or derivative with respect to chord length (order 1, 2) on a segment.

        Parameters
        ----------
        segment : int
            Segment index, 0 .. k - 2.
        u : array_like
            Parameter in [0, 1] along the segment.
        order : int
            0, 1 or 2. Derivatives are taken in the chord-length parameter ``u D_n``, in which the
            spline is C1 across waypoints.

        Examples
        --------
        >>> sp = thesis_spline([[0, 0], [1, 0], [1, 1]])
        >>> sp.evaluate(0, 1.0).round(6).tolist(), sp.evaluate(1, 0.0).round(6).tolist()
        ([1.0, 0.0], [1.0, 0.0])
        """
        if order not in (0, 1, 2):
            raise ValueError(f"order must be 0, 1 or 2, got {order}")
        # the one channel as a piecewise polynomial of its own (no copy, no re-solve)
        one = PPoly.construct_fast(self.curve.c[:, :, segment], self.curve.x)
        return np.asarray(one(np.asarray(u, dtype=float), nu=order)
                          / self.chord_lengths[segment] ** order)

    def arc_length(self, segment: int) -> float:
        """Arc length of a segment in metres."""
        return float(self._arc_tables[1][-1, segment])

    def arc_parameters(self, segment: int, fractions: ArrayLike) -> FloatArray:
        """Parameters ``u`` at the given fractions of the segment's arc length."""
        u, s = self._arc_tables
        return np.interp(np.asarray(fractions, dtype=float) * s[-1, segment], s[:, segment], u)

    @cached_property
    def _arc_tables(self) -> tuple[FloatArray, FloatArray]:
        """Parameters ``u`` and the arc length at each, of every segment (one column each)."""
        u = np.linspace(0.0, 1.0, _ARC_TABLE)
        steps = np.hypot(*np.moveaxis(np.diff(self.curve(u), axis=0), -1, 0))
        return u, np.vstack([np.zeros(self.n_segments), np.cumsum(steps, axis=0)])

    def _turn_steps(self, segment: int) -> int:
        """Samples a segment needs so that the heading turns by at most MAX_TURN_RAD per step."""
        u = np.linspace(0.0, 1.0, _ARC_TABLE)
        d1, d2 = self.evaluate(segment, u, 1), self.evaluate(segment, u, 2)
        kappa = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(*d1.T) ** 3
        return int(np.ceil(kappa.max() * self.arc_length(segment) / MAX_TURN_RAD))

    def path(self, ds: float = 0.01) -> Path:
        """The spline as a dense :class:`Path`, each segment cut into pieces of at most ``ds``.

        Where the spline bends tightly the pieces are shorter still, so that the heading turns by
        at most :data:`trajopt.path.MAX_TURN_RAD` from one sample to the next (the time
        parametrisation's ``w = kappa v`` is then the heading's derivative to that accuracy), down
        to ``ds / MAX_REFINE``.

        Heading and curvature come from the spline's derivatives. The thesis spline is C1, not
        C2: its curvature jumps at waypoints; the path takes the jump linearly over the sample
        steps either side, a transition whose offset from the spline is below ``|jump| ds^2``; the
        joint's heading and curvature are set so that the heading remains the trapezoid
        integral of the curvature.

        Examples
        --------
        >>> p = thesis_spline([[0, 0], [1, 0]]).path(ds=0.1)
        >>> len(p.x), round(p.length, 6)
        (11, 1.0)
        """
        ds = positive(ds, "ds")
        xs: list[FloatArray] = []
        ys: list[FloatArray] = []
        th: list[FloatArray] = []
        ka: list[FloatArray] = []
        spin: list[FloatArray] = []
        index = [0]
        for n in range(self.n_segments):
            plain = max(2, int(np.ceil(self.arc_length(n) / ds)))
            m = max(plain, min(self._turn_steps(n), MAX_REFINE * plain))
            u = self.arc_parameters(n, np.linspace(0.0, 1.0, m + 1))
            pts, d1, d2 = (self.evaluate(n, u, k) for k in range(3))
            speed = np.hypot(d1[:, 0], d1[:, 1])
            kappa = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / speed**3
            theta = np.arctan2(d1[:, 1], d1[:, 0])
            first = 0 if n == 0 else 1
            if n > 0 and self.spin[n] == 0.0:
                _smooth_joint(xs[-1], ys[-1], th[-1], ka[-1], pts[:2], theta[1], kappa[1])
            xs.append(pts[first:, 0])
            ys.append(pts[first:, 1])
            th.append(theta[first:])
            ka.append(kappa[first:])
            spin.append(np.zeros(len(u) - first))
            index.append(index[-1] + len(u) - 1)
        spins = np.concatenate(spin)
        waypoint_index = np.array(index, dtype=np.int64)
        spins[waypoint_index] = self.spin
        x, y = np.concatenate(xs), np.concatenate(ys)
        s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
        return Path(x, y, np.concatenate(th), np.concatenate(ka), s, spins, waypoint_index)


def _smooth_joint(xs, ys, th, ka, right: FloatArray, theta_next: float, kappa_next: float):
    """Take a waypoint's curvature jump over the steps either side of it, in place.

    The joint sample (the last of ``xs, ys, th, ka``) gets the curvature and heading for which
    the heading on both steps is the trapezoid integral of the curvature; with ``w = kappa v``
    the driven heading is then the integral of ``w``. Where the robot spins, it stops at the
    joint and none of this is needed.
    """
    ds_left = float(np.hypot(xs[-1] - xs[-2], ys[-1] - ys[-2]))
    ds_right = float(np.hypot(*(right[1] - right[0])))
    theta_prev = float(th[-2])
    turn = float(wrap_angle(theta_next - theta_prev))
    kappa = (2.0 * turn - ka[-2] * ds_left - kappa_next * ds_right) / (ds_left + ds_right)
    th[-1] = theta_prev + 0.5 * (ka[-2] + kappa) * ds_left
    ka[-1] = kappa


def _hermite(p: FloatArray, h_out: FloatArray, h_in: FloatArray) -> CubicHermiteSpline:
    """The cubic Hermite segments in ``u`` in [0, 1], one channel each, tangent length = chord."""
    chord = np.hypot(*np.diff(p, axis=0).T)[:, None]
    t0 = chord * np.column_stack([np.cos(h_out[:-1]), np.sin(h_out[:-1])])
    t1 = chord * np.column_stack([np.cos(h_in[1:]), np.sin(h_in[1:])])
    return CubicHermiteSpline([0.0, 1.0], np.stack([p[:-1], p[1:]]), np.stack([t0, t1]))


def _straighten(p: FloatArray, h_in: FloatArray, h_out: FloatArray, segments: NDArray[np.bool_]):
    """Point both end tangents of the chosen segments along their chords."""
    chord = np.diff(p, axis=0)
    direction = np.arctan2(chord[:, 1], chord[:, 0])
    h_out[:-1][segments] = direction[segments]
    h_in[1:][segments] = direction[segments]


def thesis_spline(
    waypoints: ArrayLike, spacing: float = THESIS_SPACING_M, grid: GridLike | None = None
) -> ThesisSpline:
    """The thesis spline through ``waypoints`` (section 4.3, eq. 4.22), sampled every ``spacing``.

    Parameters
    ----------
    waypoints : array_like, shape (k, 2)
        The route in metres (e.g. ``grid.to_world(result.path)``); k >= 2, finite, no two
        consecutive points equal.
    spacing : float
        Target distance between samples; each segment gets ``k_s = max(1, round(D / spacing))``.
    grid : grid-like, optional
        If given, a segment that would leave the free cells is driven straight, with turns in
        place at its ends (see :attr:`ThesisSpline.spin`).

    Examples
    --------
    >>> xs = 0.67 * np.arange(1, 6)
    >>> snake = [(x, y) for j, y in enumerate(xs) for x in (xs if j % 2 == 0 else xs[::-1])]
    >>> sp = thesis_spline(snake)
    >>> sp.n_segments, len(sp.samples)
    (24, 240)
    """
    p = as_waypoints(waypoints)
    spacing = positive(spacing, "spacing")
    heading = thesis_headings(p)
    h_in, h_out = heading.copy(), heading.copy()
    u_turn = np.zeros(len(p), dtype=bool)
    u_turn[1:-1] = np.all(p[2:] == p[:-2], axis=1)
    chord = np.diff(p, axis=0)
    h_out[:-1][u_turn[:-1]] = np.arctan2(chord[:, 1], chord[:, 0])[u_turn[:-1]]
    spline = _build(p, h_in, h_out, spacing)
    if grid is not None:
        leaves = np.array(
            [not np.all(on_free_cells(grid, spline.evaluate(n, np.linspace(0, 1, 65))))
             for n in range(spline.n_segments)]
        )
        if np.any(leaves):
            _straighten(p, h_in, h_out, leaves)
            spline = _build(p, h_in, h_out, spacing)
    return spline


def _build(p: FloatArray, h_in: FloatArray, h_out: FloatArray, spacing: float) -> ThesisSpline:
    """Hermite segments through ``p`` with the given headings, and their k_s samples."""
    curve = _hermite(p, h_out, h_in)
    chord = np.hypot(*np.diff(p, axis=0).T)
    k_s = np.maximum(1, np.round(chord / spacing)).astype(np.int64)
    draft = ThesisSpline(p, h_in, h_out, curve, k_s, np.empty((0, 2)))
    samples = np.concatenate(
        [draft.evaluate(n, draft.arc_parameters(n, np.arange(1, k + 1) / k))
         for n, k in enumerate(k_s)]
    )
    return ThesisSpline(p, h_in, h_out, curve, k_s, samples)
