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
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize, stats

from radmap.detector import Detector
from radmap.errors import InputError, RadmapError
from radmap.likelihood import Likelihood, place_lattice
from radmap.measurements import Bounds, Measurements, check_bounds
from radmap.model import FloatArray, interval_kernel, quadrature_nodes, track_intervals
from radmap.status import Status
from trajopt import Limits


@dataclass(frozen=True)
class Survey:
    """A timed survey along a route.

    Attributes
    ----------
    t, x, y : ndarray
        Knots of the track: the detector moves in a straight line at constant speed between them.
    duration_s : float
        Time of the planned survey.
    baseline_duration_s, baseline_speed_mps : float
        Time and speed of the constant-speed survey along the same route with the same guarantee.
    piece_speed_mps : ndarray
        Cruise speed chosen on each piece of the route.
    threshold : float
        Calibrated detection threshold ``u`` of the score scan on the planned survey.
    status : Status
        HiGHS's status of the last covering LP (``OPTIMAL``; any other raises).
    runtime_s : float
        Wall time of the planning.
    """

    t: FloatArray
    x: FloatArray
    y: FloatArray
    duration_s: float
    baseline_duration_s: float
    baseline_speed_mps: float
    piece_speed_mps: FloatArray
    threshold: float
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
                "baseline_speed_mps": self.baseline_speed_mps, "threshold": self.threshold,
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


def _info_rates(ends: FloatArray, det: Detector, trigger: float, px: FloatArray,
                py: FloatArray) -> FloatArray:
    """``G[p, j]``: Fisher information about the strength at place p per second on piece j."""
    k = ends.shape[0] - 1
    rows = Measurements(np.zeros(k), np.ones(k), ends[:-1, 0], ends[:-1, 1], ends[1:, 0],
                        ends[1:, 1], np.zeros(k, dtype=np.int64))
    nodes = quadrature_nodes(rows, det.height_m)
    bg = max(det.background_usv_h, 1e-6)
    return interval_kernel(nodes, px, py, det.height_m, nodes.w,
                           lambda k: det.cps_per_usv_h * k**2 / (bg + trigger * k)).T


#: Places the covering LP starts with (evenly spread); the rest join only when violated.
FIRST_ROWS = 200


def _covering_times(g: FloatArray, need: float, least: FloatArray) -> FloatArray:
    """The least total time on the pieces (at least ``least`` each) such that every place ``p``
    collects ``g[p] @ t >= need``: the covering LP, solved by row generation.

    Most places are covered once their neighbours are, so the LP starts with
    :data:`FIRST_ROWS` of them and adds every violated place until none is: the same optimum
    as the LP over all places, without its places x pieces constraint matrix (10 x 8 m at
    0.1 m: 7296 x 1420) in HiGHS.
    """
    rows = np.zeros(g.shape[0], dtype=bool)
    rows[np.linspace(0, g.shape[0] - 1, min(FIRST_ROWS, g.shape[0])).astype(int)] = True
    bounds = np.column_stack([least, np.full(least.size, np.inf)])
    while True:
        res = optimize.linprog(np.ones(least.size), A_ub=-g[rows],
                               b_ub=-np.full(int(rows.sum()), need), bounds=bounds,
                               method="highs")
        if res.status != 0:
            raise RadmapError(f"the covering LP failed: {res.message}")
        violated = (g @ res.x < need * (1 - 1e-9)) & ~rows
        if not violated.any():
            return np.asarray(res.x)
        rows |= violated


def _ramp_time(length: float, v0: float, v1: float, vcap: float, accel: float) -> float:
    """Least time over ``length`` from speed v0 to v1, never above vcap, |a| <= accel."""
    d_up = (vcap**2 - v0**2) / (2 * accel)
    d_down = (vcap**2 - v1**2) / (2 * accel)
    if d_up + d_down <= length:
        return (vcap - v0) / accel + (vcap - v1) / accel + (length - d_up - d_down) / vcap
    vpeak = math.sqrt((2 * accel * length + v0**2 + v1**2) / 2)
    return (vpeak - v0) / accel + (vpeak - v1) / accel


def _profile(ends: FloatArray, lengths: FloatArray, corners: list[int], speeds: FloatArray,
             limits: Limits) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Drive the pieces at their cruise speeds within the limits: boundary speeds by a forward
    and a backward pass (stops at corners), spins on the spot at corners; returns the knots."""
    a = limits.wheel_accel
    n = lengths.size
    w = np.minimum(np.r_[speeds[:1], np.minimum(speeds[:-1], speeds[1:]), speeds[-1:]], np.inf)
    w[corners] = 0.0
    for i in range(1, n + 1):
        w[i] = min(w[i], math.sqrt(w[i - 1] ** 2 + 2 * a * lengths[i - 1]))
    for i in range(n - 1, -1, -1):
        w[i] = min(w[i], math.sqrt(w[i + 1] ** 2 + 2 * a * lengths[i]))
    spin_w = min(limits.w_max, 2 * limits.wheel_speed / limits.track_width)
    t, xs, ys = [0.0], [ends[0, 0]], [ends[0, 1]]
    heading = np.arctan2(*np.diff(ends, axis=0)[:, ::-1].T)
    corner_set = set(corners[1:-1])
    for j in range(n):
        if j in corner_set:
            turn = abs(math.remainder(heading[j] - heading[j - 1], 2 * math.pi))
            if turn > 1e-9:
                # the wheels travel turn * b / 2 each, with the same speed and accel limits
                arc = turn * limits.track_width / 2
                spin = _ramp_time(arc, 0.0, 0.0, spin_w * limits.track_width / 2, a)
                t.append(t[-1] + spin)
                xs.append(ends[j, 0])
                ys.append(ends[j, 1])
        t.append(t[-1] + _ramp_time(float(lengths[j]), w[j], w[j + 1], float(speeds[j]), a))
        xs.append(ends[j + 1, 0])
        ys.append(ends[j + 1, 1])
    return np.array(t), np.array(xs), np.array(ys)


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
        is still calibrated over all of ``bounds``.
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
    g = _info_rates(ends, det, trigger, px, py)
    v_max = min(limits.v_max, limits.wheel_speed)
    z_beta = float(stats.norm.ppf(power))
    # first guess of u: Bonferroni over a quarter of the places, then calibrated rounds
    u_plan = u_base = float(stats.norm.isf(alpha / max(1, px.size // 4))) ** 2
    for _ in range(max(1, rounds)):
        need = ((math.sqrt(u_plan) + z_beta) / trigger) ** 2
        speeds = np.minimum(lengths / _covering_times(g, need, lengths / v_max), v_max)
        track = _profile(ends, lengths, corners, speeds, limits)
        u_plan = _threshold(*track, det, b, alpha, scan_spacing_m, n_sim, rng)
        need_b = ((math.sqrt(u_base) + z_beta) / trigger) ** 2
        v_base = min(v_max, float(np.min(g @ lengths / need_b)))
        base = _profile(ends, lengths, corners, np.full(lengths.size, v_base), limits)
        u_base = _threshold(*base, det, b, alpha, scan_spacing_m, n_sim, rng)
    return Survey(
        t=track[0], x=track[1], y=track[2], duration_s=float(track[0][-1]),
        baseline_duration_s=float(base[0][-1]), baseline_speed_mps=v_base,
        piece_speed_mps=speeds, threshold=u_plan, status=Status.OPTIMAL,
        runtime_s=time.perf_counter() - start, baseline=base,
    )
