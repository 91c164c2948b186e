"""Surveys timed to a detection limit: the speed along a route so that a trigger-level source
anywhere inside the bounds is detected with the stated probability, in the least time.

Detection is the score scan of :func:`radmap.locate_sources` (efficient score of one source at
any place against background only, its maximum over the places beyond the simulated (1 - alpha)
threshold ``u``). For a source of strength ``s`` at ``p`` the place's estimate is about normal with
standard deviation ``1 / sqrt(I_p)``, ``I_p`` the Fisher information about ``s``, which for a
Poisson process is ``I_p = integral eps k_p(t)^2 / (b + s k_p(t)) dt`` along the track (``k_p`` the
inverse-square kernel, ``eps`` the sensitivity, ``b`` the background): so it is detected with
probability ``1 - beta`` when ``s sqrt(I_p) >= sqrt(u) + z_(1-beta)``. ``I_p`` is linear in the time
spent on each piece of the route, which makes the least-time timing a covering linear programme:
minimise ``sum tau_j`` subject to ``G tau >= R`` at every place of a lattice and
``tau_j >= L_j / v_max`` (solved by HiGHS through ``scipy.optimize.linprog``). ``u`` depends on the
survey, so plan and calibration alternate (a few rounds; ``u`` moves little). The same bound met
with equality also gives clean rooms their "clean" verdict with probability ``1 - alpha``: a place's
95 % upper limit stays below the trigger while its estimate stays below ``sqrt(u) sigma_p``.

The baseline is the constant speed on the same route meeting the same bound. Both are driven
within ``trajopt.Limits``: the robot stops at each corner and turns on the spot, and speeds change
with at most the wheel acceleration, which only lengthens the time spent on a piece (more counts,
the bound still met).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from radmap.detector import Decay, Detector
from radmap.errors import InputError, RadmapError
from radmap.likelihood import Likelihood, place_lattice
from radmap.measurements import Bounds, Measurements, check_bounds
from radmap.model import (
    PLACE_BLOCK,
    FloatArray,
    Nodes,
    quadrature_nodes,
    track_intervals,
)
from radmap.status import Status
from trajopt import Limits


@dataclass(frozen=True)
class Survey:
    """A timed survey along a route.

    Attributes
    ----------
    t, x, y : ndarray
        Knots of the track: the detector moves in a straight line at constant speed between them.
    hold : ndarray of bool
        Per knot, whether it ends a stop: the robot stands still to count from the knot before
        (at the same place) until this one.
    duration_s : float
        Time of the planned survey.
    baseline_duration_s : float
        Time of the fair baseline with the same guarantee: one constant speed along the same
        route and stops where the places it leaves short need them (the best of a few speeds).
    baseline_dwells : int
        Its number of stops.
    baseline_margin : float
        Its ``verified_margin``.
    constant_duration_s, constant_speed_mps : float
        Time and speed of the constant-speed survey with no stops and the same guarantee (the
        former baseline: it crawls for the few places that bind).
    piece_speed_mps : ndarray
        Cruise speed chosen on each piece of the route.
    stops : int
        Places on the route where the planned survey stops to count (the programme may also
        stop the robot: a stop next to a binding place can cost less than a slow piece).
    threshold : float
        Calibrated detection threshold ``u`` of the score scan on the planned survey.
    verified_margin : float
        The least ratio, over a lattice ``verified_spacing_m`` apart (4x finer than the plan's)
        with the decay and the background's estimation, of the detection margin
        ``trigger sqrt(I_eff)`` to the one the guarantee needs (>= 1 where it holds everywhere;
        places found short are added to the plan, two rounds, then the whole timing is
        stretched by what is still short).
    verified_spacing_m : float
    places_added : int
        Places of the finer lattice the verification added to the plan.
    status : Status
        HiGHS's status of the last covering LP (``OPTIMAL``; any other raises).
    runtime_s : float
        Wall time of the planning.
    """

    t: FloatArray
    x: FloatArray
    y: FloatArray
    hold: NDArray[np.bool_]
    duration_s: float
    baseline_duration_s: float
    baseline_dwells: int
    baseline_margin: float
    constant_duration_s: float
    constant_speed_mps: float
    piece_speed_mps: FloatArray
    stops: int
    threshold: float
    verified_margin: float
    verified_spacing_m: float
    places_added: int
    status: Status
    runtime_s: float
    baseline: tuple[FloatArray, FloatArray, FloatArray]

    def intervals(self, *, interval_s: float = 1.0) -> Measurements:
        """The counting intervals of the planned survey (zero counts)."""
        return track_intervals(self.t, self.x, self.y, interval_s=interval_s)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary with the track."""
        return {"t": self.t.tolist(), "x": self.x.tolist(), "y": self.y.tolist(),
                "duration_s": self.duration_s, "baseline_duration_s": self.baseline_duration_s,
                "baseline_dwells": self.baseline_dwells, "stops": self.stops,
                "baseline_margin": self.baseline_margin,
                "constant_duration_s": self.constant_duration_s,
                "constant_speed_mps": self.constant_speed_mps, "threshold": self.threshold,
                "verified_margin": self.verified_margin,
                "verified_spacing_m": self.verified_spacing_m, "places_added": self.places_added,
                "status": self.status.value, "runtime_s": self.runtime_s}


def _pieces(route: FloatArray, piece_length_m: float
            ) -> tuple[FloatArray, FloatArray, list[int]]:
    """Split the route into pieces of at most ``piece_length_m``: their end points (k+1, 2),
    lengths, and the indices of the piece boundaries that are route corners (where the robot
    stops)."""
    points = [route[0]]
    corners = [0]
    for a, b in zip(route[:-1], route[1:], strict=True):
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / piece_length_m))
        points += [a + (b - a) * (i / n) for i in range(1, n + 1)]
        corners.append(len(points) - 1)
    ends = np.array(points)
    return ends, np.hypot(*np.diff(ends, axis=0).T), corners


def _segment_nodes(ends: FloatArray, stops: list[int], det: Detector) -> Nodes:
    """Quadrature nodes of the route's segments, each as one interval of 1 s (a node's weight
    is its share of the time on the segment): the pieces, then a stop (a segment of length 0)
    at each of the piece boundaries ``stops`` (the route's waypoints)."""
    x0 = np.r_[ends[:-1, 0], ends[stops, 0]]
    y0 = np.r_[ends[:-1, 1], ends[stops, 1]]
    x1 = np.r_[ends[1:, 0], ends[stops, 0]]
    y1 = np.r_[ends[1:, 1], ends[stops, 1]]
    k = x0.size
    return quadrature_nodes(Measurements(np.zeros(k), np.ones(k), x0, y0, x1, y1,
                                         np.zeros(k, dtype=np.int64)), det.height_m)


#: Least efficient share the planner counts on. Where the route's geometry confounds a source
#: with the background (a place seen from one short stretch only) more time barely helps: the
#: plan does not crawl for it, and the verdict's detection limit says what is left.
EFFICIENCY_FLOOR = 0.5


#: How far a place's information reaches: the background the verdict fits is a spline with knots
#: at least 1 m apart, so counts farther off than its support do not pin a place's background, and
#: they add under 1e-4 of its strength information (1/r^4). Kept sparse, the information grows
#: with the route and the places, not their product (10 x 8 m: 7125 places x 2000 segments).
INFO_REACH_M = 2.0


@dataclass
class Information:
    """Per place (rows) and segment (columns), the Fisher information per second on it, with
    a trigger-level source at the place, from the segments within :data:`INFO_REACH_M`: about
    its strength (``ss``), between strength and background (``sb``) and about the background
    (``bb``), sparse (CSR). The background must be estimated from the same counts, which
    leaves ``ss - sb^2 / bb`` of the strength's information (the efficient information, Cox &
    Hinkley 9.3): that, not ``ss``, sets the detection limit."""

    ss: Any
    sb: Any
    bb: Any

    def rows(self, keep: NDArray[np.bool_] | NDArray[np.intp]) -> Information:
        index = np.flatnonzero(keep) if keep.dtype == bool else keep
        return Information(self.ss[index], self.sb[index], self.bb[index])

    def stack(self, other: Information) -> Information:
        from scipy import sparse

        return Information(*(sparse.vstack([a, b], format="csr") for a, b in
                             ((self.ss, other.ss), (self.sb, other.sb), (self.bb, other.bb))))

    def strength_rates(self, scale: FloatArray) -> Any:
        """``ss`` with each segment's column times ``scale`` (CSR)."""
        from scipy import sparse

        return (self.ss @ sparse.diags(scale)).tocsr()

    def efficiency(self, tau: FloatArray, fade: FloatArray) -> FloatArray:
        """The efficient share of the strength's information at timing ``tau`` (s per segment),
        the sources' strength ``fade`` times the reference on each segment."""
        return _efficient_share(self.ss @ (tau * fade**2), self.sb @ (tau * fade),
                                self.bb @ tau)

    def efficient(self, tau: FloatArray, fade: FloatArray) -> FloatArray:
        """The efficient information about the strength per place."""
        return (self.ss @ (tau * fade**2)) * self.efficiency(tau, fade)


def _near(nodes: Nodes, bx: FloatArray, by: FloatArray) -> NDArray[np.intp]:
    """The nodes in the box of the places ``(bx, by)`` widened by :data:`INFO_REACH_M`, and a
    hair more: a node whose distance rounds to the reach exactly is inside it."""
    reach = INFO_REACH_M + 1e-9
    return np.flatnonzero((nodes.x >= bx.min() - reach) & (nodes.x <= bx.max() + reach)
                          & (nodes.y >= by.min() - reach) & (nodes.y <= by.max() + reach))


def _node_rates(nodes: Nodes, det: Detector, trigger: float, bx: FloatArray, by: FloatArray
                ) -> tuple[NDArray[np.intp], tuple[FloatArray, FloatArray, FloatArray]]:
    """The nodes within reach of the block of places ``(bx, by)`` and, per such node (rows) and
    place, its share of the information rates about strength, strength and background, and
    background (zero beyond :data:`INFO_REACH_M`)."""
    bg = max(det.background_usv_h, 1e-6)
    near = _near(nodes, bx, by)
    dx = nodes.x[near, None] - bx[None, :]
    dy = nodes.y[near, None] - by[None, :]
    r2 = dx * dx + dy * dy
    k = 1.0 / (r2 + det.height_m**2)
    inv = np.where(r2 <= INFO_REACH_M**2,
                   nodes.w[near, None] * det.cps_per_usv_h / (bg + trigger * k), 0.0)
    return near, (inv * k * k, inv * k, inv)


def _information(nodes: Nodes, det: Detector, trigger: float, px: FloatArray, py: FloatArray,
                 ) -> Information:
    """:class:`Information` at the places, :data:`PLACE_BLOCK` places at a time, each block
    from the nodes within reach of it only."""
    from scipy import sparse

    segments = nodes.starts.size
    parts: list[list[Any]] = [[], [], []]
    for lo in range(0, px.size, PLACE_BLOCK):
        near, rates = _node_rates(nodes, det, trigger, px[lo:lo + PLACE_BLOCK],
                                  py[lo:lo + PLACE_BLOCK])
        summing = sparse.csr_matrix((np.ones(near.size), (nodes.interval[near],
                                                           np.arange(near.size))),
                                    shape=(segments, near.size))
        for i, values in enumerate(rates):
            parts[i].append(sparse.csr_matrix((summing @ values).T))
    return Information(*(sparse.vstack(p, format="csr") for p in parts))


def _efficient_at(nodes: Nodes, det: Detector, trigger: float, px: FloatArray, py: FloatArray,
                  tau: FloatArray, fade: FloatArray) -> FloatArray:
    """:meth:`Information.efficient` of the places at timing ``tau``, summed node by node
    (each node weighted by its segment's time) without building the sparse rows: the
    verification's many places need only this number. The places go in square tiles of
    :data:`VERIFY_TILE_M`, each against the nodes within reach of its tile."""
    on_node = [w[nodes.interval] * nodes.w for w in (tau * fade**2, tau * fade, tau)]
    tile = np.floor(np.column_stack([px, py]) / VERIFY_TILE_M).astype(np.int64)
    order = np.lexsort((tile[:, 1], tile[:, 0]))
    cuts = np.flatnonzero(np.any(np.diff(tile[order], axis=0) != 0, axis=1)) + 1
    rates = np.empty((3, px.size))
    for group in np.split(order, cuts):
        bx, by = px[group], py[group]
        near = _near(nodes, bx, by)
        rates[:, group] = _information_sums(
            nodes.x[near], nodes.y[near], on_node[0][near], on_node[1][near], on_node[2][near],
            bx, by, det.height_m**2, det.cps_per_usv_h, max(det.background_usv_h, 1e-6),
            trigger, INFO_REACH_M**2)
    return rates[0] * _efficient_share(*rates)


#: Side of the square tiles the verification's places are summed in, m.
VERIFY_TILE_M = 0.25


@njit(cache=True)
def _information_sums(nx: FloatArray, ny: FloatArray, w_ss: FloatArray, w_sb: FloatArray,
                      w_bb: FloatArray, px: FloatArray, py: FloatArray, h2: float, eps: float,
                      bg: float, trigger: float, reach2: float) -> FloatArray:
    """Per place, the information about strength, strength and background, and background
    that nodes at ``(nx, ny)`` with weights ``w_*`` (seconds, times the sources' fade) give
    within ``sqrt(reach2)``: the sums :func:`_node_rates` and the segment times make, fused."""
    out = np.zeros((3, px.size))
    for j in range(px.size):
        ss = sb = bb = 0.0
        for i in range(nx.size):
            dx, dy = nx[i] - px[j], ny[i] - py[j]
            r2 = dx * dx + dy * dy
            if r2 <= reach2:
                k = 1.0 / (r2 + h2)
                inv = eps / (bg + trigger * k)
                ss += w_ss[i] * inv * k * k
                sb += w_sb[i] * inv * k
                bb += w_bb[i] * inv
        out[0, j], out[1, j], out[2, j] = ss, sb, bb
    return out


def _efficient_share(ss: FloatArray, sb: FloatArray, bb: FloatArray) -> FloatArray:
    """The share ``1 - sb^2 / (ss bb)`` of the strength's information left once the background
    is estimated from the same counts, at least :data:`EFFICIENCY_FLOOR`."""
    return np.clip(1.0 - sb**2 / np.maximum(ss * bb, 1e-300), EFFICIENCY_FLOOR, 1.0)


#: Places the covering LP starts with (evenly spread); the rest join only when violated, at
#: most ``ADDED_ROWS`` at a time, the most violated first (about 2x faster than all at once on
#: the 8 x 6 m room's programmes; 100 at a time was faster still, its plan 2.5 % longer).
FIRST_ROWS, ADDED_ROWS = 200, 300

#: Share of a place's largest information rate under which a segment's is left out of the
#: covering programme.
SPARSE_SHARE = 1e-2


def _covering_times(g: Any, need: FloatArray, least: FloatArray) -> FloatArray:
    """The least total time on the pieces (at least ``least`` each) such that every place ``p``
    collects ``g[p] @ t >= need``: one :class:`_CoveringLP` solved once."""
    return _CoveringLP(g.shape[1]).solve(g, np.ones(g.shape[1]), need, least)


class _CoveringLP:
    """The covering LP of a plan, kept between its solves, each solved by row generation.

    Most places are covered once their neighbours are, so the LP starts with
    :data:`FIRST_ROWS` of them and adds the :data:`ADDED_ROWS` most violated places until none
    is: a timing that covers every place, without the places x pieces constraint matrix (10 x 8
    m at 0.1 m: 7125 x 1721) in HiGHS. A place's row in the programme is sparsified
    (:func:`_sparsified`, a little conservative), the check of the places not yet in it is not,
    so the fewer rows join, the less time the timing takes: adding the most violated ones only
    is both faster and shorter.

    The plan's rounds change the sources' fade on each piece, the places' need and, after the
    verification, the places: in the programme's variables ``u = scale * t`` (the time weighted
    by the fade) the rows stay the same, only the costs, the bounds and the needs change, so a
    later solve starts from the last one's rows and its optimal basis, where HiGHS's dual
    simplex goes on (10 x 8 m: the plan's five programmes 43 s -> 31 s).
    """

    def __init__(self, n_pieces: int) -> None:
        import highspy

        self._inf = highspy.kHighsInf
        self._optimal = highspy.HighsModelStatus.kOptimal
        h = self._h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("threads", 1)
        h.setOptionValue("simplex_strategy", 1)  # dual: it warm-starts after rows are added
        h.addVars(n_pieces, np.zeros(n_pieces), np.full(n_pieces, self._inf))
        self._rows = np.zeros(0, dtype=np.intp)  # the places in the programme, in its order
        self._g: Any = None  # the last solve's rates and their sparsified rows
        self._sparse_g: Any = None

    def solve(self, g: Any, scale: FloatArray, need: FloatArray, least: FloatArray
              ) -> FloatArray:
        """The least total time ``t`` (at least ``least``) with ``g @ (scale * t) >= need`` at
        every place (row of ``g``, CSR; a place keeps its row from one solve to the next)."""
        h, n = self._h, scale.size
        cols = np.arange(n, dtype=np.int32)
        h.changeColsCost(n, cols, 1.0 / scale)
        h.changeColsBounds(n, cols, least * scale, np.full(n, self._inf))
        if self._rows.size:
            h.changeRowsBounds(  # type: ignore[attr-defined]  # missing from its stubs
                self._rows.size, np.arange(self._rows.size, dtype=np.int32), need[self._rows],
                np.full(self._rows.size, self._inf))
        if g is not self._g:  # the rounds share one information matrix until places join
            self._g, self._sparse_g = g, _sparsified(g)
        sparse_g = self._sparse_g
        rows = np.zeros(g.shape[0], dtype=bool)
        rows[self._rows] = True
        new = (np.zeros(0, dtype=np.intp) if self._rows.size else
               np.linspace(0, g.shape[0] - 1, min(FIRST_ROWS, g.shape[0])).astype(np.intp))
        while True:
            self._add_rows(sparse_g, new, need)
            rows[new] = True
            h.run()
            if h.getModelStatus() != self._optimal:
                status = h.modelStatusToString(h.getModelStatus())
                raise RadmapError(f"the covering LP failed: {status}")
            x = np.maximum(np.asarray(h.getSolution().col_value) / scale, least)
            ratio = np.divide(g @ (scale * x), need, out=np.full(need.size, np.inf),
                              where=need > 0)
            new = np.flatnonzero((ratio < 1 - 1e-9) & ~rows)
            if not new.size:
                return x
            new = new[np.argsort(ratio[new], kind="stable")[:ADDED_ROWS]]

    def _add_rows(self, sparse_g: Any, new: NDArray[np.intp], need: FloatArray) -> None:
        if not new.size:
            return
        block = sparse_g[new]
        self._h.addRows(new.size, need[new], np.full(new.size, self._inf), block.nnz,
                        block.indptr[:-1].astype(np.int32), block.indices.astype(np.int32),
                        block.data)
        self._rows = np.r_[self._rows, new]


def _sparsified(a: Any) -> Any:
    """``a`` (CSR) without the entries under :data:`SPARSE_SHARE` of their row's largest.

    The far segments' share of a place's information (1/r^4) dropped: the programme then counts
    less than the place gets, so its timing meets the full constraint too, and HiGHS solves the
    sparser matrix several times faster.
    """
    a = a.copy()
    row_max = np.asarray(a.max(axis=1).todense()).ravel()
    of_row = np.repeat(np.arange(a.shape[0]), np.diff(a.indptr))
    a.data[a.data < SPARSE_SHARE * row_max[of_row]] = 0.0
    a.eliminate_zeros()
    return a


def _ramp_time(length: float, v0: float, v1: float, vcap: float, accel: float) -> float:
    """Least time over ``length`` from speed v0 to v1, never above vcap, |a| <= accel."""
    d_up = (vcap**2 - v0**2) / (2 * accel)
    d_down = (vcap**2 - v1**2) / (2 * accel)
    if d_up + d_down <= length:
        return (vcap - v0) / accel + (vcap - v1) / accel + (length - d_up - d_down) / vcap
    vpeak = math.sqrt((2 * accel * length + v0**2 + v1**2) / 2)
    return (vpeak - v0) / accel + (vpeak - v1) / accel


Track = tuple[FloatArray, FloatArray, FloatArray]


def _profile(ends: FloatArray, lengths: FloatArray, corners: list[int], speeds: FloatArray,
             limits: Limits, dwell: FloatArray | None = None
             ) -> tuple[Track, FloatArray, NDArray[np.bool_]]:
    """Drive the pieces at their cruise speeds within the limits: boundary speeds by a forward
    and a backward pass (stops at corners and where ``dwell``, seconds per piece boundary, is
    positive), spins on the spot at corners; returns the knots, each segment's middle time
    (the pieces', then the stops') and which knots end a stop (the robot stood still since the
    knot before to count)."""
    a = limits.wheel_accel
    n = lengths.size
    dwell = np.zeros(n + 1) if dwell is None else dwell
    w = np.minimum(np.r_[speeds[:1], np.minimum(speeds[:-1], speeds[1:]), speeds[-1:]], np.inf)
    w[corners] = 0.0
    w[dwell > 0] = 0.0
    for i in range(1, n + 1):
        w[i] = min(w[i], math.sqrt(w[i - 1] ** 2 + 2 * a * lengths[i - 1]))
    for i in range(n - 1, -1, -1):
        w[i] = min(w[i], math.sqrt(w[i + 1] ** 2 + 2 * a * lengths[i]))
    spin_w = min(limits.w_max, 2 * limits.wheel_speed / limits.track_width)
    t, xs, ys = [0.0], [ends[0, 0]], [ends[0, 1]]
    mid = np.empty(2 * n + 1)
    heading = np.arctan2(*np.diff(ends, axis=0)[:, ::-1].T)
    corner_set = set(corners[1:-1])

    hold = [False]

    def stay(j: int, seconds: float, stop: bool = False) -> None:
        t.append(t[-1] + seconds)
        xs.append(ends[j, 0])
        ys.append(ends[j, 1])
        hold.append(stop)

    mid[n] = dwell[0] / 2
    if dwell[0] > 0:
        stay(0, float(dwell[0]), stop=True)
    for j in range(n):
        if j in corner_set:
            turn = abs(math.remainder(heading[j] - heading[j - 1], 2 * math.pi))
            if turn > 1e-9:
                # the wheels travel turn * b / 2 each, with the same speed and accel limits
                arc = turn * limits.track_width / 2
                stay(j, _ramp_time(arc, 0.0, 0.0, spin_w * limits.track_width / 2, a))
        drive = _ramp_time(float(lengths[j]), w[j], w[j + 1], float(speeds[j]), a)
        mid[j] = t[-1] + drive / 2
        stay(j + 1, drive)
        mid[n + j + 1] = t[-1] + dwell[j + 1] / 2
        if dwell[j + 1] > 0:
            stay(j + 1, float(dwell[j + 1]), stop=True)
    return (np.array(t), np.array(xs), np.array(ys)), mid, np.array(hold)


def _threshold(t: FloatArray, x: FloatArray, y: FloatArray, det: Detector, bounds: Bounds,
               alpha: float, spacing_m: float, n_sim: int, rng: np.random.Generator) -> float:
    """The score scan's calibrated threshold on a background-only room along this track, over
    places ``spacing_m`` apart."""
    lik = Likelihood(track_intervals(t, x, y), det)
    px, py = place_lattice(bounds, spacing_m)
    return lik.null_threshold(np.array([max(det.background_usv_h, 1e-6)]), px, py, alpha,
                              n_sim, rng)


def plan_survey(
    waypoints_xy: ArrayLike,
    det: Detector,
    bounds: Bounds,
    trigger: float,
    *,
    limits: Limits | None = None,
    alpha: float = 0.05,
    power: float = 0.95,
    piece_length_m: float = 0.1,
    spacing_m: float = 0.1,
    scan_spacing_m: float = 0.1,
    n_sim: int = 300,
    rounds: int = 3,
    places: tuple[ArrayLike, ArrayLike] | None = None,
    decay: Decay | None = None,
    seed: int | np.random.Generator | None = 0,
) -> Survey:
    """Speeds along the route so that a ``trigger`` source anywhere in ``bounds`` is detected
    with probability ``power`` at false-alarm rate ``alpha``, in the least time.

    Parameters
    ----------
    waypoints_xy : array_like, shape (n, 2)
        The route's corners in metres (covplan's cells in world coordinates, say), driven in
        straight lines with a stop and a turn on the spot at each.
    det : Detector
        The counter; its ``background_usv_h`` is the background the plan assumes.
    bounds : (xmin, xmax, ymin, ymax)
        Where a source must be detectable; must contain the route.
    trigger : float
        Source strength to detect, uSv/h at 1 m.
    limits : trajopt.Limits, optional
        Speed and acceleration limits (trajopt's defaults otherwise).
    alpha, power : float
        False-alarm rate of the detection and the probability to detect.
    piece_length_m : float
        Longest piece of the route that gets its own speed, metres (a length along the route).
    spacing_m : float
        Spacing of the places where detection is required, metres.
    scan_spacing_m : float
        Spacing of the places of the score scan whose look-elsewhere threshold is calibrated
        (as :func:`radmap.locate_sources`'s ``spacing_m``), metres.
    n_sim : int
        Simulated surveys per threshold calibration.
    rounds : int
        Plan / calibrate rounds.
    places : (x, y) arrays, optional
        Where detection is required (a second pass: the places the first left open); a lattice
        over ``bounds`` of spacing ``spacing_m`` by default. The scan's look-elsewhere threshold
        is still calibrated over all of ``bounds``; the verification on a finer lattice is for
        the default lattice only.
    decay : Decay, optional
        The isotope's decay: the survey starts at its reference time, and a source must still
        be detected at its strength later on.
    seed : int, Generator or None
        Seed of the calibration.

    Examples
    --------
    >>> from radmap import Detector
    >>> route = [(0.5, 0.5), (3.5, 0.5), (3.5, 1.5), (0.5, 1.5)]
    >>> s = plan_survey(route, Detector(), bounds=(0.2, 3.8, 0.2, 1.8), trigger=0.3, n_sim=100)
    >>> str(s.status), s.duration_s < s.baseline_duration_s
    ('optimal', True)
    """
    start = time.perf_counter()
    route = np.asarray(waypoints_xy, dtype=float)
    if route.ndim != 2 or route.shape[1] != 2 or route.shape[0] < 2:
        raise InputError(f"waypoints_xy must have shape (n >= 2, 2), got {route.shape}")
    if not np.all(np.isfinite(route)):
        raise InputError("waypoints_xy must be finite")
    xmin, xmax, ymin, ymax = b = check_bounds(bounds)
    if (route[:, 0].min() < xmin or route[:, 0].max() > xmax or route[:, 1].min() < ymin
            or route[:, 1].max() > ymax):
        raise InputError(f"bounds must contain the route, got bounds={tuple(bounds)!r}")
    if not (isinstance(trigger, int | float) and math.isfinite(trigger) and trigger > 0):
        raise InputError(f"trigger must be a positive finite number, got {trigger!r}")
    for name, v in (("alpha", alpha), ("power", power)):
        if not 0 < v < 1:
            raise InputError(f"{name} must lie in (0, 1), got {v!r}")
    for name, v in (("piece_length_m", piece_length_m), ("spacing_m", spacing_m),
                    ("scan_spacing_m", scan_spacing_m)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive finite number, got {v!r}")
    if np.any(np.hypot(*np.diff(route, axis=0).T) == 0):
        raise InputError("waypoints_xy must not repeat a point twice in a row")
    limits = limits if limits is not None else Limits()
    rng = np.random.default_rng(seed)
    ends, lengths, corners = _pieces(route, piece_length_m)
    if places is None:
        px, py = place_lattice(b, spacing_m)
    else:
        px, py = (np.asarray(v, dtype=float).reshape(-1) for v in places)
        if px.size != py.size or px.size == 0 or not np.all(np.isfinite(np.r_[px, py])):
            raise InputError("places must be two equal-length, non-empty arrays of finite values")
    nodes = _segment_nodes(ends, corners, det)
    info = _information(nodes, det, trigger, px, py)
    unseen = np.flatnonzero(np.diff(info.ss.indptr) == 0)
    if unseen.size:
        raise InputError(f"{unseen.size} place(s) lie more than {INFO_REACH_M} m from the route, "
                         f"where its counts say nothing, e.g. ({px[unseen[0]]:.2f}, "
                         f"{py[unseen[0]]:.2f}): a route that covers the bounds is needed")
    v_max = min(limits.v_max, limits.wheel_speed)
    n = lengths.size
    least = np.r_[lengths / v_max, np.zeros(len(corners))]  # the pieces at top speed, no stop
    z_beta = float(stats.norm.ppf(power))

    def need_of(u: float) -> float:
        return ((math.sqrt(u) + z_beta) / trigger) ** 2

    # first guess of u: Bonferroni over a quarter of the places, then calibrated rounds
    u_plan = u_base = float(stats.norm.isf(alpha / max(1, px.size // 4))) ** 2
    fade, eta = np.ones(least.size), np.ones(px.size)

    def drive(tau: FloatArray) -> tuple[Track, FloatArray, NDArray[np.bool_]]:
        dwell = np.zeros(n + 1)
        dwell[corners] = tau[n:]
        track, mid, hold = _profile(ends, lengths, corners, np.minimum(lengths / tau[:n], v_max),
                                    limits, dwell)
        return track, _fade(decay, np.r_[mid[:n], mid[n:][corners]]), hold

    programme = _CoveringLP(least.size)

    def covering(info: Information, fade: FloatArray, eta: FloatArray) -> FloatArray:
        return _stops_cut(programme.solve(info.ss, fade**2, need_of(u_plan) / eta, least), n)

    def verified(tau: FloatArray) -> tuple[FloatArray, float]:
        """``tau`` stretched by what is still short on the finer lattice, and its margin."""
        fade = drive(tau)[1]
        margin = _short_places(nodes, det, trigger, fx, fy, tau, fade, need_of(u_plan))[1]
        if margin >= 1.0:
            return tau, margin
        # information grows with the time spent, so a little more of it everywhere closes it
        tau = tau * (1.001 / margin) ** 2
        fade = drive(tau)[1]
        return tau, _short_places(nodes, det, trigger, fx, fy, tau, fade, need_of(u_plan))[1]

    for _ in range(max(1, rounds)):
        tau = covering(info, fade, eta)
        track, fade, _ = drive(tau)
        eta = info.efficiency(tau, fade)
        u_plan = _threshold(*track, det, b, alpha, scan_spacing_m, n_sim, rng)
        need_b = need_of(u_base)
        unit = np.r_[lengths, np.zeros(len(corners))]  # the timing at 1 m/s
        v_base = min(v_max, float(np.min(info.efficient(unit, fade) / need_b)))
        constant, _, _ = _profile(ends, lengths, corners, np.full(lengths.size, v_base), limits)
        u_base = _threshold(*constant, det, b, alpha, scan_spacing_m, n_sim, rng)
    # the timing for the threshold calibrated last (the baseline's too)
    tau = covering(info, fade, eta)
    track, fade, _ = drive(tau)
    # the guarantee between the lattice's places: a lattice VERIFY_FINER times finer, with the
    # decay and the background's estimation; every place found short joins the programme
    fx, fy = place_lattice(b, spacing_m / VERIFY_FINER) if places is None else (px, py)
    added = 0
    for _ in range(VERIFY_ROUNDS):
        short, _ = _short_places(nodes, det, trigger, fx, fy, tau, fade, need_of(u_plan))
        if short is None:
            break
        info, px, py = info.stack(short[0]), np.r_[px, short[1]], np.r_[py, short[2]]
        added += short[1].size
        eta = info.efficiency(tau, fade)
        tau = covering(info, fade, eta)
        track, fade, _ = drive(tau)
    tau, margin = verified(tau)
    track, fade, hold = drive(tau)
    tau_base, base_margin = verified(_dwell_baseline(
        info, lengths, len(corners), need_of(u_plan) / eta, fade, v_max,
        lambda timing: float(drive(timing)[0][0][-1])))
    base = drive(tau_base)[0]
    if base[0][-1] < track[0][-1] and base_margin >= 1.0:
        # the programmes count only each place's nearer segments, so in a small room the
        # baseline's timing can come out a little shorter: it meets the same guarantee
        tau, margin = tau_base, base_margin
        track, fade, hold = drive(tau)
    return Survey(
        t=track[0], x=track[1], y=track[2], hold=hold, duration_s=float(track[0][-1]),
        baseline_duration_s=float(base[0][-1]),
        baseline_dwells=int(np.count_nonzero(tau_base[n:])), baseline_margin=base_margin,
        constant_duration_s=float(constant[0][-1]), constant_speed_mps=v_base,
        piece_speed_mps=np.minimum(lengths / tau[:n], v_max), stops=int(np.count_nonzero(
            tau[n:])), threshold=u_plan,
        verified_margin=margin, verified_spacing_m=spacing_m / VERIFY_FINER,
        places_added=added, status=Status.OPTIMAL,
        runtime_s=time.perf_counter() - start, baseline=base,
    )


#: How much finer than the plan's lattice the guarantee is verified on, and how many rounds of
#: adding the places found short (each one more covering programme).
VERIFY_FINER = 4
VERIFY_ROUNDS = 2


def _fade(decay: Decay | None, mid: FloatArray) -> FloatArray:
    """Strength over the reference strength on each piece (the survey starts at the decay's
    reference time)."""
    if decay is None:
        return np.ones(mid.size)
    return np.asarray(decay.factor(decay.reference_time_s + mid))


def _short_places(nodes: Nodes, det: Detector, trigger: float, fx: FloatArray, fy: FloatArray,
                  tau: FloatArray, fade: FloatArray, need: float
                  ) -> tuple[tuple[Information, FloatArray, FloatArray] | None, float]:
    """The places of ``(fx, fy)`` whose efficient information falls short of ``need`` (their
    information rows and coordinates; None: none), and the least ratio of the detection margin
    ``trigger sqrt(I_eff)`` to the one required, over all of them."""
    found: list[tuple[Information, FloatArray, FloatArray]] = []
    least = math.inf
    for lo in range(0, fx.size, VERIFY_BLOCK):
        bx, by = fx[lo:lo + VERIFY_BLOCK], fy[lo:lo + VERIFY_BLOCK]
        ratio = _efficient_at(nodes, det, trigger, bx, by, tau, fade) / need
        least = min(least, float(np.sqrt(ratio.min())))
        short = ratio < 1.0 - 1e-6
        if short.any():
            found.append((_information(nodes, det, trigger, bx[short], by[short]), bx[short],
                          by[short]))
    if not found:
        return None, least
    info = found[0][0]
    for more in found[1:]:
        info = info.stack(more[0])
    return (info, np.concatenate([f[1] for f in found]),
            np.concatenate([f[2] for f in found])), least


#: Places per block of the verification.
VERIFY_BLOCK = 2048


def _stops_cut(tau: FloatArray, n: int) -> FloatArray:
    """The programme's timing with stops of under a millisecond (rounding) dropped."""
    tau = tau.copy()
    tau[n:] = np.where(tau[n:] > 1e-3, tau[n:], 0.0)
    return tau


def _dwell_baseline(info: Information, lengths: FloatArray, n_stops: int, need: FloatArray,
                    fade: FloatArray, v_max: float, duration: Callable[[FloatArray], float]
                    ) -> FloatArray:
    """The fair baseline's timing: one constant speed along the route and stops where the
    places it leaves short need them (the least total stop time: a covering programme over the
    stops), the best of a few speeds by ``duration``."""
    n = lengths.size

    def at_speed(v: float) -> FloatArray:
        moving = info.ss[:, :n] @ (lengths / v * fade[:n] ** 2)
        stop = _covering_times(info.strength_rates(fade**2)[:, n:],
                               np.maximum(need - moving, 0.0),
                               np.zeros(n_stops))
        return _stops_cut(np.r_[lengths / v, stop], n)

    return min((at_speed(v) for v in v_max / np.array([1.0, 2.0, 4.0, 8.0])), key=duration)
