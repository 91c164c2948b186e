"""The clearance verdict and the Currie limits per place.

"clean" must be wrong at most 5 % of the time for a room holding a trigger-level source anywhere
inside the bounds. The construction: after the point fit (:func:`radmap.locate_sources`), at every
place ``p`` of a fine lattice the hypothesis "one more source of strength ``trigger`` at ``p``" is
tested against "a weaker one" by the one-sided profile likelihood ratio (background profiled, the
found sources held at their fit), and each found source's own strength by its one-sided upper
limit. The room is clean only when every place and every found source rejects at 5 %. For a room
whose one trigger-level source sits at ``p*`` the verdict is "clean" only if the test at ``p*``
rejected, which happens with probability at most 5 %: requiring all places to reject can only lower
that, so the look-elsewhere effect costs power on clean rooms, not the guarantee. The lattice is
finer than the detector height (the width of the sharpest response); a source strong enough for a
lattice offset to matter is found by the fit and judged at its fitted position.

Currie (Anal. Chem. 40 (1968) 586) per place, for the place's efficient (matched-filter) strength
estimate with standard deviation ``sigma_0`` under the fitted model: the decision threshold is
``S_C = z sigma_0`` and the detection limit ``S_D`` solves ``S_D = S_C + z sigma(S_D)``, where
``sigma(S)`` is the estimate's standard deviation with a source ``S`` present (z = 1.645: 5 %
false positives and 5 % false negatives).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radmap.detector import Decay, Detector
from radmap.errors import InputError
from radmap.likelihood import Likelihood, Scan, place_lattice
from radmap.locate import (
    EXTERNAL_M,
    SourceFit,
    _check_common,
    _refine,
    _result,
    check_model_options,
    fit_order,
)
from radmap.measurements import Bounds, Measurements
from radmap.model import FloatArray
from radmap.order import Region, _source_starts
from radmap.status import Status

Z95 = 1.6448536269514722
#: chi-square(1) quantile for a one-sided 95 % test: z^2.
Q95 = Z95 * Z95

@dataclass(frozen=True)
class Verdict:
    """Result of :func:`clearance`.

    Attributes
    ----------
    status : Status
        ``CLEAN``, ``CONTAMINATED`` or ``UNDETERMINED`` (equal to the strings "clean", ...).
    trigger : float
        The trigger strength, uSv/h at 1 m.
    fit : SourceFit
        The point fit the verdict rests on.
    x, y : ndarray
        The lattice of places tested.
    cleared : ndarray of bool
        Places where a trigger-level source is excluded at 95 % and whose detection limit is at
        or under the trigger.
    decision_threshold, detection_limit : ndarray
        Currie's S_C and S_D per place, uSv/h at 1 m (next to a found source: that source's 95 %
        upper limit, the test that decides there).
    judged_by : ndarray of int
        Per place, the index in ``fit.sources`` of the found source whose test decides it
        (-1: the place's own test).
    false_clean_rate, false_contaminated_rate : float
        The verdict's stated error rates: a trigger-level source anywhere is called "clean", and
        a source at the trigger "contaminated", each at most this often (0.05).
    runtime_s : float
        Wall time of the verdict, the point fit included.
    undetermined_x, undetermined_y : ndarray
        Places that need another measurement (empty unless undetermined).
    """

    status: Status
    trigger: float
    fit: SourceFit
    x: FloatArray
    y: FloatArray
    runtime_s: float
    cleared: NDArray[np.bool_] = field(repr=False)
    decision_threshold: FloatArray = field(repr=False)
    detection_limit: FloatArray = field(repr=False)
    judged_by: NDArray[np.intp] = field(repr=False)
    false_clean_rate: float = 0.05
    false_contaminated_rate: float = 0.05

    @property
    def undetermined_x(self) -> FloatArray:
        """x of the places still open (none when the room is clean or contaminated)."""
        return self.x[~self.cleared] if self.status is Status.UNDETERMINED else self.x[:0]

    @property
    def undetermined_y(self) -> FloatArray:
        """y of the places still open."""
        return self.y[~self.cleared] if self.status is Status.UNDETERMINED else self.y[:0]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (places as lists)."""
        return {
            "status": self.status.value,
            "trigger": self.trigger,
            "fit": self.fit.to_dict(),
            "places_cleared": int(self.cleared.sum()),
            "places": int(self.cleared.size),
            "undetermined": np.column_stack([self.undetermined_x, self.undetermined_y]).tolist(),
            "max_detection_limit": float(np.max(self.detection_limit)),
            "false_clean_rate": self.false_clean_rate,
            "false_contaminated_rate": self.false_contaminated_rate,
            "runtime_s": self.runtime_s,
        }



def _mu(base: FloatArray, e: FloatArray, a: FloatArray, beta: FloatArray, s: FloatArray
        ) -> FloatArray:
    """Expected counts ``mu = base + beta e + s a`` per interval (rows) and place (columns)."""
    mu = a * s[None, :]
    mu += base[:, None]
    mu += e[:, None] * beta[None, :]
    return np.maximum(mu, 1e-300, out=mu)


def _loglik(base: FloatArray, e: FloatArray, a: FloatArray, c: FloatArray, beta: FloatArray,
            s: FloatArray) -> FloatArray:
    """Poisson log-likelihood per place (constants dropped)."""
    mu = _mu(base, e, a, beta, s)
    return c @ np.log(mu) - mu.sum(axis=0)


def _maximise(base: FloatArray, e: FloatArray, a: FloatArray, c: FloatArray, s: FloatArray,
              free: bool, iters: int = 6) -> tuple[FloatArray, FloatArray]:
    """Maximise the log-likelihood at every place over the background shift ``beta`` and, when
    ``free``, the extra strength ``s >= 0`` (else ``s`` stays as given): Newton's method on this
    concave problem, the strength projected onto ``s >= 0``. Returns (s, beta)."""
    s = s.copy()
    beta = np.zeros(s.size)
    lo = -np.min(base / e) * 0.999  # keeps the background non-negative
    for _ in range(iters):
        mu = _mu(base, e, a, beta, s)
        r = c[:, None] / mu
        w = r / mu
        r -= 1.0
        g_b, h_bb = e @ r, np.maximum((e * e) @ w, 1e-300)
        if free:
            g_s = np.einsum("ip,ip->p", a, r)
            h_ss = np.einsum("ip,ip->p", a * a, w)
            h_sb = np.einsum("ip,ip->p", a * e[:, None], w)
            det = np.maximum(h_ss * h_bb - h_sb**2, 1e-300)
            s_new = s + (h_bb * g_s - h_sb * g_b) / det
            # where the strength would turn negative, keep it at 0 and step in beta alone
            clip = s_new < 0
            beta = np.where(clip, beta + g_b / h_bb, beta + (h_ss * g_b - h_sb * g_s) / det)
            s = np.where(clip, 0.0, s_new)
        else:
            beta = beta + g_b / h_bb
        beta = np.maximum(beta, lo)
    return s, beta


PlaceTests = tuple[NDArray[np.bool_], FloatArray, FloatArray, FloatArray]


def _place_tests(lik: Likelihood, theta: FloatArray, px: FloatArray, py: FloatArray,
                 trigger: float) -> PlaceTests:
    """Per place: whether a trigger-level extra source is rejected, Currie's S_C and S_D, and
    the share of a new source's information that the fitted parameters leave (near a found
    source it is small: a new source there only duplicates it).

    Each place's test is its own, so the places go block by block
    (:meth:`Likelihood.scan_blocks`)."""
    parts = lik.scan_blocks(theta, px, py, lambda _, scan: _block_tests(lik, scan, trigger))
    return tuple(np.concatenate([p[i] for p in parts]) for i in range(4))  # type: ignore[return-value]


def _uniform_shift(lik: Likelihood, scan_jac: FloatArray) -> FloatArray:
    """d mu / d (the same shift of the background everywhere): the hats sum to one."""
    return np.asarray(scan_jac[:, :lik.m].sum(axis=1))


def _block_tests(lik: Likelihood, scan: Scan, trigger: float) -> PlaceTests:
    """:func:`_place_tests` at the places of ``scan``, all at once."""
    base, e, a, c = scan.mu, _uniform_shift(lik, scan.jac), scan.a, lik.counts
    s0 = np.maximum(scan.score(c) * scan.inv_info, 0.0)  # the score's one-step estimate
    s_hat, beta_hat = _maximise(base, e, a, c, s0, free=True)
    ll_free = _loglik(base, e, a, c, beta_hat, s_hat)
    trig = np.full(scan.info.size, trigger)
    _, beta_t = _maximise(base, e, a, c, trig, free=False, iters=4)
    ll_trigger = _loglik(base, e, a, c, beta_t, trig)
    cleared = (s_hat < trigger) & (2.0 * (ll_free - ll_trigger) > Q95)
    # Currie: sigma(S) from the information with a source S present, reduced by the same factor
    # as the null information by the fitted parameters' projection
    raw0 = np.einsum("ip,ip->p", a, a / base[:, None])
    efficiency = scan.info / np.maximum(raw0, 1e-300)
    s_c = Z95 / np.sqrt(scan.info)
    s_d = 2.0 * s_c
    for _ in range(10):  # fixed-point iteration; sigma(S) grows slower than S
        info_s = efficiency * np.einsum("ip,ip->p", a, a / (base[:, None] + s_d[None, :] * a))
        s_d = s_c + Z95 / np.sqrt(np.maximum(info_s, 1e-300))
    return cleared, s_c, s_d, efficiency


def _trigger_loglik(lik: Likelihood, scan: Scan, trigger: float) -> FloatArray:
    """Per place of ``scan``: the log-likelihood with a trigger-level source added there, the
    background profiled."""
    trig = np.full(scan.info.size, trigger)
    e = _uniform_shift(lik, scan.jac)
    _, beta = _maximise(scan.mu, e, scan.a, lik.counts, trig, free=False, iters=3)
    return _loglik(scan.mu, e, scan.a, lik.counts, beta, trig)


def _constrained(lik: Likelihood, s_idx: int, trigger: float, region: Region,
                 starts: list[FloatArray]) -> FloatArray:
    """Best fit with parameter ``s_idx`` (a strength) held at ``trigger``, from several starts."""
    fits = []
    for start in starts:
        start = start.copy()
        start[s_idx] = trigger
        fits.append(_refine(lik, start, region, fixed=s_idx)[0])
    return min(fits, key=lik.nll)


def _signed_lr(lik: Likelihood, free: FloatArray, fixed: FloatArray, s_idx: int,
               trigger: float, above: bool) -> float:
    """One-sided likelihood ratio against "strength <= trigger" (``above``) or ">= trigger":
    positive when the free fit lies on the tested side."""
    q = 2.0 * (lik.nll(fixed) - lik.nll(free))
    on_side = free[s_idx] > trigger if above else free[s_idx] < trigger
    return q if on_side else -abs(q)


def _source_beyond(lik: Likelihood, theta: FloatArray, j: int, trigger: float, region: Region,
                   spacing_m: float, n_boot: int, rng: np.random.Generator, above: bool) -> bool:
    """Whether found source ``j`` (of ``theta``) is above ``trigger`` (``above``: its 95 % lower
    confidence bound is at or above it) or below it (its 95 % upper bound is under it).

    The statistic is the one-sided profile likelihood ratio with the strength fixed at the trigger
    and every other parameter, the source's own position included, refitted (from five starts:
    the position and strength of a source off the track trade against each other). Its null law
    is not Wilks's chi-square at survey count levels (on the thesis survey the asymptotic test
    passed 11 % of trigger-level sources instead of 5 %), so it is drawn by a parametric bootstrap
    at the constrained fit: ``n_boot`` simulated surveys, each refitted both ways, and the Monte
    Carlo p-value ``(1 + #{T_b >= T}) / (n_boot + 1)`` must be at most 0.05 (Besag & Clifford,
    Biometrika 78 (1991) 301: valid for any number of replicates). A source exactly at the
    trigger is therefore called above (contaminated) at most 5 % of the time, and below (clean)
    at most 5 % of the time: the verdict's two error rates.
    """
    s_idx = lik.strength_index(j)
    xmin, xmax, ymin, ymax = region.bounds
    starts = []
    for dx, dy in ((0, 0), (0.15, 0), (-0.15, 0), (0, 0.15), (0, -0.15)):
        start = theta.copy()
        start[s_idx - 2] = np.clip(start[s_idx - 2] + dx, xmin, xmax)
        start[s_idx - 1] = np.clip(start[s_idx - 1] + dy, ymin, ymax)
        starts.append(start)
    # the constrained optimum can lie across a track line from the free one (a source on either
    # side of a line gives that line the same counts): also start from the best places of a
    # lattice (``spacing_m`` apart), each with the source moved there at the trigger and the
    # background profiled
    others = np.delete(theta, [s_idx - 2, s_idx - 1, s_idx])
    px, py = place_lattice(region.bounds, spacing_m)
    ll = np.concatenate(lik.scan_blocks(others, px, py,
                                        lambda _, scan: _trigger_loglik(lik, scan, trigger)))
    for c in _source_starts(px, py, ll - ll.min(), k=3):
        start = theta.copy()
        start[s_idx - 2 : s_idx] = px[c], py[c]
        starts.append(start)
    null = _constrained(lik, s_idx, trigger, region, starts)
    observed = _signed_lr(lik, theta, null, s_idx, trigger, above)
    if observed <= Q95:  # not even the asymptotic test rejects
        return False
    mu = lik.mu(null)
    exceed = 0
    for _ in range(n_boot):
        sim = lik.with_counts(rng.poisson(mu))
        free = min((_refine(sim, s0, region)[0] for s0 in (null, theta)), key=sim.nll)
        fixed = _constrained(sim, s_idx, trigger, region, [null, free])
        exceed += _signed_lr(sim, free, fixed, s_idx, trigger, above) >= observed
        if (1 + exceed) / (n_boot + 1) > 0.05:
            return False
    return True


#: A place is judged with a found source when a new source there keeps less than this share of
#: its information (the fitted source's parameters explain its counts): its test is the source's.
CONFOUNDED_EFFICIENCY = 0.5


def _judge_places(fit: SourceFit, px: FloatArray, py: FloatArray, tests: PlaceTests,
                  below: dict[int, bool], trigger: float
                  ) -> tuple[NDArray[np.bool_], FloatArray, NDArray[np.intp]]:
    """Per place: cleared (the trigger excluded and the detection limit at or under it), its
    detection limit, and the found source it is judged with (-1: none).

    A place next to a found source cannot tell a new source from more of the found one: there
    the found source's own test decides, and the place's detection limit is that source's 95 %
    upper limit (strength + 1.645 sigma)."""
    cleared_lr, _, s_d, efficiency = tests
    cleared = cleared_lr & (s_d <= trigger)
    limit = s_d.copy()
    judged_by = np.full(px.size, -1, dtype=np.intp)
    for rank, source in enumerate(fit.sources):
        distance = np.hypot(px - source.x, py - source.y)
        near = (distance < 0.5) & (efficiency < CONFOUNDED_EFFICIENCY)
        near[np.argmin(distance)] = True
        upper = source.strength + Z95 * math.sqrt(max(float(source.cov[2, 2]), 0.0))
        cleared[near] = below[rank]
        limit[near] = upper
        judged_by[near] = rank
    return cleared, limit, judged_by


def clearance(
    meas: Measurements,
    det: Detector,
    bounds: Bounds,
    trigger: float,
    *,
    max_sources: int = 3,
    alpha: float = 0.05,
    spacing_m: float = 0.05,
    scan_spacing_m: float = 0.1,
    n_sim: int = 200,
    n_boot: int = 39,
    background: str = "auto",
    external_m: tuple[float, float] | None = EXTERNAL_M,
    max_external: int = 2,
    decay: Decay | None = None,
    seed: int | np.random.Generator | None = 0,
) -> Verdict:
    """Is the room clean at ``trigger``?

    Parameters
    ----------
    meas, det, bounds
        As for :func:`radmap.locate_sources`.
    trigger : float
        Source strength (uSv/h at 1 m) that makes a room contaminated (> 0).
    max_sources, alpha, n_sim, background, external_m, max_external, decay, seed
        Passed to the point fit (:func:`radmap.locate_sources`).
    spacing_m : float
        Spacing of the places where a trigger-level source is tested, metres (at most the detector
        height is sensible); the verdict's ``x``, ``y``.
    scan_spacing_m : float
        Spacing of the places the point fit scans for one more source, metres (its
        ``spacing_m``; also where the test of a found source starts its constrained refits).
    n_boot : int
        Bootstrap surveys of the tests of a found source's strength against the trigger (>= 19).

    Returns
    -------
    Verdict
        "contaminated" when a found source inside the bounds has its 95 % lower confidence bound
        on strength at or above ``trigger`` (a source at the trigger: at most 5 % of the time);
        "clean" when every place excludes a trigger-level source at 95 % with its detection limit
        at or under the trigger, and every found source's 95 % upper bound is under it (a
        trigger-level source anywhere: at most 5 % of the time); else "undetermined", with the
        places that need another measurement. External sources (beyond the bounds) are nuisances:
        they never make a room contaminated.

    Examples
    --------
    >>> from radmap import Detector, simulate
    >>> det = Detector()
    >>> t = np.linspace(0, 320, 17)
    >>> x = np.where(np.arange(17) % 2 == 0, 0.5, 3.5)
    >>> y = np.repeat(np.linspace(0.5, 3.5, 9), 2)[:17]
    >>> meas = simulate([(2.0, 1.5, 0.5)], det, t, x, y, seed=1)
    >>> str(clearance(meas, det, bounds=(0.3, 3.7, 0.3, 3.7), trigger=0.15, spacing_m=0.1).status)
    'contaminated'
    """
    b = _check_common(meas, det, bounds)
    if not (isinstance(trigger, int | float) and math.isfinite(trigger) and trigger > 0):
        raise InputError(f"trigger must be a positive finite number, got {trigger!r}")
    for name, value in (("spacing_m", spacing_m), ("scan_spacing_m", scan_spacing_m)):
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a positive finite number, got {value!r}")
    if not (isinstance(n_boot, int) and n_boot >= 19):
        raise InputError(f"n_boot must be an int >= 19, got {n_boot!r}")
    check_model_options(background, external_m, max_external)
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    region = Region(b, external_m)
    order = fit_order(meas, det, region, decay=decay, background=background,
                      max_sources=max_sources, max_external=max_external, alpha=alpha,
                      spacing_m=scan_spacing_m, n_sim=n_sim, rng=rng)
    fit = _result(order, region, alpha, time.perf_counter() - start)
    lik, theta = order.lik, order.theta

    def beyond(rank: int, above: bool) -> bool:
        return _source_beyond(lik, theta, fit.source_index[rank], trigger, region,
                              scan_spacing_m, n_boot, rng, above)

    above = [beyond(r, True) for r, s in enumerate(fit.sources) if s.strength > trigger]
    below = {r: s.strength < trigger and beyond(r, False) for r, s in enumerate(fit.sources)}
    px, py = place_lattice(b, spacing_m)
    tests = _place_tests(lik, theta, px, py, trigger)
    cleared, limit, judged_by = _judge_places(fit, px, py, tests, below, trigger)
    if any(above):
        status = Status.CONTAMINATED
    else:
        status = Status.CLEAN if bool(cleared.all()) else Status.UNDETERMINED
    return Verdict(status, float(trigger), fit, px, py, time.perf_counter() - start, cleared,
                   tests[1], limit, judged_by)
