"""The sequential clearance test: Wald's SPRT at every place, updated after each counting interval.

For every place ``p`` of a lattice over the bounds the test keeps the log-likelihood ratio

``L_p = sum_i [ n_i log(mu1_pi / mu0_i) - (mu1_pi - mu0_i) ]``

of "a source of strength ``trigger`` at ``p`` plus the background" (means ``mu1_pi``) against "the
background only" (``mu0_i``), the sum over the counting intervals ``i`` that passed within
``reach_m`` of ``p`` (the means are integrated along each interval's segment with the dead time
applied at each quadrature node, as :func:`radmap.expected_counts` does). A place is *cleared*
when ``L_p <= log(beta)`` and raises the *alarm* when ``L_p >= log(1 / alpha_p)``; both states are
final. These are Wald's boundaries ``log(beta / (1 - alpha))`` and ``log((1 - beta) / alpha)`` in
the form for which Ville's inequality makes the error bounds exact, whatever the overshoot, the
truncation, or a pace that depends on the counts seen so far (the likelihood ratio of each new
interval has mean one given the past, so the ratio is a non-negative martingale): with a
trigger-level source at ``p`` the place is cleared with probability at most ``beta``, and in a
clean room it alarms with probability at most ``alpha_p``.

Room-level rates. "Clean" needs every place cleared, so a room whose trigger-level source sits at
``p*`` is called clean at most as often as ``p*`` is cleared: ``beta`` per place is the room's
false-clean rate, with no split (the same argument as :func:`radmap.clearance`'s). A clean room
is spoiled by an alarm at any place, so the alarm rate is split over the places (Bonferroni,
``alpha_p = alpha_room / places``): the places are strongly correlated, so this is conservative,
but it is exact without simulation and it only raises the alarm boundary, which costs time only
in rooms that hold a source; the clean rooms' time is set by the lower boundary alone.

Background: known (the detector's ``background_usv_h``, or a field such as a
:class:`radmap.BackgroundMap`), not estimated from the counts so far. The SPRT's guarantee is for
simple hypotheses; a running estimate from the same counts is pulled up by the very source tested
(a trigger-level source doubles the mean count rate of the thesis route), which clears places
that hold it. The price: a background overstated by a factor lowers the false-clean protection
(the expected counts under the source are then overstated too), an understated one raises false
alarms; measure the background where the room is entered, and let :func:`radmap.clearance` with
its fitted background give the recorded verdict on the same counts.

Only intervals within ``reach_m`` of a place enter its ratio: the ratio of a subset of
independent intervals chosen by geometry alone is still an exact likelihood ratio, so the error
bounds hold; the far intervals carry little information (1/r^4) and most of the model's risk (an
uneven background). Each update touches only the places near its segment, found by index
arithmetic on the regular lattice.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse

from radmap.detector import Decay, Detector
from radmap.errors import InputError
from radmap.measurements import Bounds, Measurements, check_bounds
from radmap.model import (
    Background,
    FloatArray,
    background_at,
    interval_kernel,
    kernel,
    quadrature_nodes,
    track_intervals,
)
from radmap.status import Status
from radmap.survey import _covering_times, _pieces, _profile, _segment_nodes
from trajopt import Limits

#: Place states.
UNDECIDED, CLEARED, ALARM = 0, 1, 2


def _probability(name: str, value: float) -> None:
    if not (isinstance(value, int | float) and 0 < value < 1):
        raise InputError(f"{name} must lie in (0, 1), got {value!r}")


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise InputError(f"{name} must be a positive finite number, got {value!r}")


@dataclass(frozen=True)
class Step:
    """What one :meth:`SequentialClearance.update` decided.

    Attributes
    ----------
    cleared, alarmed : ndarray of int
        Indices of the places cleared and alarmed by this interval.
    touched : int
        Places whose ratio the interval updated.
    """

    cleared: NDArray[np.intp]
    alarmed: NDArray[np.intp]
    touched: int


class SequentialClearance:
    """Wald's SPRT of a trigger-level source at every place, fed one counting interval at a time.

    Parameters
    ----------
    det : Detector
        The counter; its ``background_usv_h`` is the known background unless
        ``background_usv_h`` is given.
    bounds : (xmin, xmax, ymin, ymax)
        Where a source must be excluded.
    trigger : float
        Source strength tested, uSv/h at 1 m.
    beta : float
        Room-level false-clean rate: a trigger-level source anywhere gives "clean" at most this
        often (the per-place rate, see the module's notes).
    alpha_room : float
        Room-level false-alarm rate: a clean room raises an alarm at most this often
        (``alpha_room / places`` per place).
    spacing_m : float, optional
        Lattice spacing; half the detector height by default (finer than the sharpest peak).
    reach_m : float
        Intervals within this distance of a place enter its ratio.
    background_usv_h : float or callable, optional
        The known background (a field ``f(x, y)`` allowed).
    decay : Decay, optional
        The isotope's decay; the test's clock starts at ``start_s`` on the decay's time axis.
    start_s : float
        Clock at the first interval, seconds.

    Attributes
    ----------
    x, y : ndarray
        The places.
    llr : ndarray
        Log-likelihood ratio per place (frozen once decided).
    state : ndarray of int8
        :data:`UNDECIDED`, :data:`CLEARED` or :data:`ALARM` per place.
    lower, upper : float
        The boundaries ``log(beta)`` and ``log(places / alpha_room)``.
    clock_s : float
        Time after the intervals seen.
    first_alarm_s : float or None
        Clock at the end of the interval that raised the first alarm.

    Examples
    --------
    >>> test = SequentialClearance(Detector(), (0.0, 1.0, 0.0, 1.0), 0.15)
    >>> for x in np.arange(0.0, 1.0, 0.01):           # a pass at 1 cm/s that counts nothing
    ...     _ = test.update(1.0, x, 0.5, x + 0.01, 0.5, 0)
    >>> str(test.status), test.first_alarm_s
    ('clean', None)
    """

    def __init__(self, det: Detector, bounds: Bounds, trigger: float, *, beta: float = 0.05,
                 alpha_room: float = 0.10, spacing_m: float | None = None, reach_m: float = 1.5,
                 background_usv_h: Background | None = None, decay: Decay | None = None,
                 start_s: float = 0.0) -> None:
        self.bounds = check_bounds(bounds)
        _positive("trigger", trigger)
        _probability("beta", beta)
        _probability("alpha_room", alpha_room)
        spacing = det.height_m / 2 if spacing_m is None else spacing_m
        _positive("spacing_m", spacing)
        _positive("reach_m", reach_m)
        if not math.isfinite(start_s):
            raise InputError(f"start_s must be finite, got {start_s!r}")
        self.det, self.trigger, self.reach_m, self.decay = det, float(trigger), reach_m, decay
        self.background: Background = (det.background_usv_h if background_usv_h is None
                                       else background_usv_h)
        if not callable(self.background) and not float(self.background) > 0:
            raise InputError(f"background_usv_h must be > 0 (the ratio divides by it), "
                             f"got {self.background!r}")
        xmin, xmax, ymin, ymax = self.bounds
        self._nx = max(2, int(np.ceil((xmax - xmin) / spacing)) + 1)
        self._ny = max(2, int(np.ceil((ymax - ymin) / spacing)) + 1)
        self._gx, self._gy = np.linspace(xmin, xmax, self._nx), np.linspace(ymin, ymax, self._ny)
        gx, gy = np.meshgrid(self._gx, self._gy)
        self.x, self.y = gx.ravel(), gy.ravel()
        self.llr = np.zeros(self.x.size)
        self.state = np.zeros(self.x.size, dtype=np.int8)
        self.beta, self.alpha_room = beta, alpha_room
        self.alpha_place = alpha_room / self.x.size
        self.lower = math.log(beta)
        self.upper = math.log(1.0 / self.alpha_place)
        self.clock_s = float(start_s)
        self.first_alarm_s: float | None = None
        self.intervals = 0
        self.update_s = 0.0

    @property
    def undecided(self) -> NDArray[np.bool_]:
        """Places neither cleared nor alarmed."""
        return self.state == UNDECIDED

    @property
    def status(self) -> Status:
        """``CONTAMINATED`` once any place alarmed, ``CLEAN`` once every place is cleared,
        ``UNDETERMINED`` before."""
        if np.any(self.state == ALARM):
            return Status.CONTAMINATED
        return Status.CLEAN if np.all(self.state == CLEARED) else Status.UNDETERMINED

    def near(self, x0: float, y0: float, x1: float, y1: float, reach_m: float | None = None
             ) -> NDArray[np.intp]:
        """Indices of the places within ``reach_m`` (the test's by default) of the segment, from
        the lattice's index ranges (cost: the places in the segment's padded box)."""
        r = self.reach_m if reach_m is None else reach_m
        ix = np.arange(*np.searchsorted(self._gx, [min(x0, x1) - r, max(x0, x1) + r + 1e-12]))
        iy = np.arange(*np.searchsorted(self._gy, [min(y0, y1) - r, max(y0, y1) + r + 1e-12]))
        if ix.size == 0 or iy.size == 0:
            return np.zeros(0, dtype=np.intp)
        px, py = np.meshgrid(self._gx[ix], self._gy[iy])
        dx, dy = x1 - x0, y1 - y0
        length2 = dx * dx + dy * dy
        u = (np.clip(((px - x0) * dx + (py - y0) * dy) / length2, 0.0, 1.0) if length2 > 0
             else np.zeros_like(px))
        inside = np.hypot(px - x0 - u * dx, py - y0 - u * dy) <= r
        idx = (iy[:, None] * self._nx + ix[None, :])[inside]
        return np.asarray(idx, dtype=np.intp)

    def update(self, dt: float, x0: float, y0: float, x1: float, y1: float, counts: int) -> Step:
        """Add one counting interval: ``dt`` seconds on the straight segment from ``(x0, y0)``
        to ``(x1, y1)`` with ``counts`` recorded.

        Raises
        ------
        InputError
            When ``dt`` is not positive and finite, a coordinate is not finite or ``counts`` is
            negative.
        """
        start = time.perf_counter()
        _positive("dt", dt)
        for name, v in (("x0", x0), ("y0", y0), ("x1", x1), ("y1", y1)):
            if not math.isfinite(v):
                raise InputError(f"{name} must be finite, got {v!r}")
        if counts < 0:
            raise InputError(f"counts must be >= 0, got {counts!r}")
        t0 = self.clock_s
        self.clock_s += dt
        self.intervals += 1
        idx = self.near(x0, y0, x1, y1)
        idx = idx[self.state[idx] == UNDECIDED]
        if idx.size == 0:
            self.update_s += time.perf_counter() - start
            return Step(idx, idx, 0)
        meas = Measurements([t0], [t0 + dt], [x0], [y0], [x1], [y1], [counts])
        nodes = quadrature_nodes(meas, self.det.height_m)
        eps = self.det.cps_per_usv_h
        bg = background_at(self.background, nodes.x, nodes.y)
        fade = 1.0 if self.decay is None else self.decay.factor(nodes.t)[:, None]
        k = kernel(nodes, self.x[idx], self.y[idx], self.det.height_m)
        mu0 = float(nodes.w @ self.det.recorded_rate(eps * bg))
        mu1 = nodes.w @ self.det.recorded_rate(eps * (bg[:, None] + self.trigger * fade * k))
        self.llr[idx] += counts * np.log(mu1 / mu0) - (mu1 - mu0)
        lr = self.llr[idx]
        cleared, alarmed = idx[lr <= self.lower], idx[lr >= self.upper]
        self.state[cleared] = CLEARED
        self.state[alarmed] = ALARM
        if alarmed.size and self.first_alarm_s is None:
            self.first_alarm_s = self.clock_s
        self.update_s += time.perf_counter() - start
        return Step(cleared, alarmed, int(idx.size))

    def feed(self, meas: Measurements) -> None:
        """Add every interval of ``meas`` in order (the clock follows their durations)."""
        for i in range(len(meas)):
            self.update(float(meas.t1[i] - meas.t0[i]), float(meas.x0[i]), float(meas.y0[i]),
                        float(meas.x1[i]), float(meas.y1[i]), int(meas.counts[i]))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {"status": self.status.value, "places": int(self.x.size),
                "cleared": int(np.sum(self.state == CLEARED)),
                "alarmed": int(np.sum(self.state == ALARM)),
                "undecided": int(np.sum(self.undecided)), "lower": self.lower,
                "upper": self.upper, "beta": self.beta, "alpha_room": self.alpha_room,
                "clock_s": self.clock_s, "first_alarm_s": self.first_alarm_s,
                "intervals": self.intervals, "update_s": self.update_s}


def _kl_rate(det: Detector, trigger: float, background: float) -> Callable[[FloatArray],
                                                                            FloatArray]:
    """Per unit node weight: ``eps [s k - b log(1 + s k / b)]``, the Kullback-Leibler rate of
    "background" from "source at the place" (counts/s; the dead time is negligible here)."""
    eps = det.cps_per_usv_h

    def rate(k: FloatArray) -> FloatArray:
        sk = trigger * k
        return eps * (sk - background * np.log1p(sk / background))

    return rate


def _wald_need(beta: float, alpha_place: float) -> float:
    """Wald's approximation of ``-E_0[L_N]``: ``(1 - alpha) |log beta| - alpha log(1/alpha)``."""
    return (1 - alpha_place) * -math.log(beta) - alpha_place * math.log(1 / alpha_place)


def wald_times(t: ArrayLike, x: ArrayLike, y: ArrayLike, det: Detector,
               places: tuple[ArrayLike, ArrayLike], trigger: float, *, beta: float = 0.05,
               alpha_place: float = 1e-5, interval_s: float = 1.0) -> FloatArray:
    """Wald's expected time to clear each place of a clean room along a given track.

    Wald's approximation: the place is cleared, on average, when the Kullback-Leibler
    divergence collected along the track reaches ``-E_0[L_N] ~ (1 - alpha) |log beta|``; the
    divergence is the ideal one (every count's time, the whole track), so no test on these
    counts clears it sooner on average.

    Parameters
    ----------
    t, x, y : array_like
        Knots of the track, as for :func:`radmap.simulate`.
    det : Detector
        The counter and its background.
    places : (x, y) arrays
        The places.
    trigger : float
        Source strength tested, uSv/h at 1 m.
    beta, alpha_place : float
        The place's error rates.
    interval_s : float
        Time resolution of the answer, seconds.

    Returns
    -------
    ndarray
        Seconds from the track's start per place; ``inf`` where the track never collects enough.

    Examples
    --------
    >>> det = Detector()
    >>> w = wald_times([0, 40], [0, 2], [0, 0], det, ([1.0, 1.0], [0.0, 1.5]), 0.15)
    >>> bool(w[0] < 40), bool(np.isinf(w[1]))
    (True, True)
    """
    _positive("trigger", trigger)
    _probability("beta", beta)
    _probability("alpha_place", alpha_place)
    rows = track_intervals(t, x, y, interval_s=interval_s)
    px, py = (np.asarray(v, dtype=float).reshape(-1) for v in places)
    nodes = quadrature_nodes(rows, det.height_m)
    bg = max(det.background_usv_h, 1e-6)
    kl = interval_kernel(nodes, px, py, det.height_m, nodes.w, _kl_rate(det, trigger, bg))
    total = np.cumsum(kl, axis=0)
    need = _wald_need(beta, alpha_place)
    reached = total >= need
    first = np.argmax(reached, axis=0)
    out = np.where(reached.any(axis=0), rows.t1[first] - rows.t0[0], np.inf)
    return np.asarray(out, dtype=float)


@dataclass(frozen=True)
class SprtBound:
    """Result of :func:`sprt_lower_bound`.

    Attributes
    ----------
    duration_s : float
        Time of the least-time timing of the route, driven within the limits (stops, turns,
        acceleration), that gives every place Wald's expected divergence to be cleared.
    moving_s : float
        The covering programme's optimum: time on the pieces and stops alone.
    need : float
        The divergence each place must collect.
    places : int
    corners : int
        The route's corners in the best prefix (all of them: the whole route).
    status : Status
        ``OPTIMAL`` (HiGHS solved the programme; any failure raises).
    runtime_s : float
    """

    duration_s: float
    moving_s: float
    need: float
    places: int
    corners: int
    status: Status
    runtime_s: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {"duration_s": self.duration_s, "moving_s": self.moving_s, "need": self.need,
                "places": self.places, "corners": self.corners, "status": self.status.value,
                "runtime_s": self.runtime_s}


def sprt_lower_bound(waypoints_xy: ArrayLike, det: Detector, bounds: Bounds, trigger: float, *,
                     limits: Limits | None = None, beta: float = 0.05, alpha_room: float = 0.10,
                     spacing_m: float = 0.1, piece_length_m: float = 0.1,
                     test_places: int | None = None) -> SprtBound:
    """The expected time of an ideal SPRT to clear a clean room along a route.

    The speeds along the route (and stops at its corners) are chosen, as in
    :func:`radmap.plan_survey`, by a covering linear programme, here so that every place collects
    Wald's expected divergence ``(1 - alpha) |log beta|`` in the least time; the survey may end
    at any corner (the least over the route's prefixes: a test that has cleared every place
    stops the robot). An SPRT that knew in advance where to slow down would need that time on
    average; the adaptive survey learns it from the counts, so this is the limit it is measured
    against (Wald's approximation, not a strict bound: it neglects the overshoot).

    Parameters
    ----------
    waypoints_xy : array_like, shape (n, 2)
        The route's corners.
    det : Detector
        The counter and its background.
    bounds : (xmin, xmax, ymin, ymax)
        Where the places lie.
    trigger : float
        Source strength tested.
    limits : trajopt.Limits, optional
        Speed and acceleration limits.
    beta, alpha_room : float
        The room-level rates of :class:`SequentialClearance`.
    spacing_m, piece_length_m : float
        Lattice of the places, and longest piece of the route with its own speed.
    test_places : int, optional
        The number of places the SPRT splits ``alpha_room`` over (the bound's lattice's by
        default).

    Examples
    --------
    >>> route = [(0.5, 0.5), (3.5, 0.5), (3.5, 1.5), (0.5, 1.5)]
    >>> b = sprt_lower_bound(route, Detector(), (0.2, 3.8, 0.2, 1.8), 0.3)
    >>> str(b.status), b.duration_s > b.moving_s > 0
    ('optimal', True)
    """
    from radmap.likelihood import place_lattice

    start = time.perf_counter()
    route = np.asarray(waypoints_xy, dtype=float)
    if route.ndim != 2 or route.shape[1] != 2 or route.shape[0] < 2:
        raise InputError(f"waypoints_xy must have shape (n >= 2, 2), got {route.shape}")
    _positive("trigger", trigger)
    _probability("beta", beta)
    _probability("alpha_room", alpha_room)
    b = check_bounds(bounds)
    limits = limits if limits is not None else Limits()
    px, py = place_lattice(b, spacing_m)
    ends, lengths, corners = _pieces(route, piece_length_m)
    nodes = _segment_nodes(ends, corners, det)
    bg = max(det.background_usv_h, 1e-6)
    g = interval_kernel(nodes, px, py, det.height_m, nodes.w, _kl_rate(det, trigger, bg)).T
    need = _wald_need(beta, alpha_room / (test_places or px.size))
    v_max = limits.speed
    n = lengths.size
    best: tuple[float, float, int] | None = None
    # the test may end the survey once every place is cleared: the least over the route's
    # prefixes ending at a corner (each its own covering programme)
    for m in range(1, len(corners)):
        c = corners[m]
        cols = np.r_[np.arange(c), n + np.arange(m + 1)]
        least = np.r_[lengths[:c] / v_max, np.zeros(m + 1)]
        if best is not None and least.sum() >= best[0]:
            break  # a longer prefix driven at top speed already takes longer
        tau = _covering_times(sparse.csr_matrix(g[:, cols]), np.full(px.size, need), least)
        tau[c:] = np.where(tau[c:] > 1e-3, tau[c:], 0.0)
        dwell = np.zeros(c + 1)
        dwell[corners[:m + 1]] = tau[c:]
        track, _, _ = _profile(ends[:c + 1], lengths[:c], corners[:m + 1],
                               np.minimum(lengths[:c] / tau[:c], v_max), limits, dwell)
        if best is None or track[0][-1] < best[0]:
            best = (float(track[0][-1]), float(tau.sum()), m)
    assert best is not None
    return SprtBound(duration_s=best[0], moving_s=best[1], need=need, places=int(px.size),
                     corners=best[2] + 1, status=Status.OPTIMAL,
                     runtime_s=time.perf_counter() - start)
