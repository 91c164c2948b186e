"""Source localisation: Poisson maximum likelihood with a calibrated model-order test."""

from __future__ import annotations

import functools
import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize
from threadpoolctl import ThreadpoolController

from radmap.detector import Decay, Detector
from radmap.errors import InputError
from radmap.likelihood import Likelihood, place_lattice
from radmap.measurements import Bounds, Measurements, check_bounds
from radmap.model import FloatArray, Source
from radmap.status import Status

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SourceFit:
    """Result of :func:`locate_sources`.

    Attributes
    ----------
    sources : list of Source
        Strongest first; each with its (x, y, strength) covariance from the observed information.
    background_usv_h, background_std : float
        Fitted background dose rate and its standard deviation.
    cov : ndarray
        Covariance of all parameters ``[b, x1, y1, S1, ...]``.
    log_likelihood : float
        Poisson log-likelihood at the fit, constants dropped.
    statistics, thresholds : list of float
        For each order tried: the maximum score statistic for one more source and the simulated
        (1 - alpha) quantile of its null law (the last pair is the test that stopped the search,
        unless ``max_sources`` did; a clear "no" stops the simulation early, so its quantile
        rests on fewer replicates).
    alpha : float
        False-alarm probability of each step of the model-order test.
    status : Status
        ``CONVERGED`` when every optimisation (L-BFGS-B) reported success, else
        ``NOT_CONVERGED``.
    runtime_s : float
        Wall time of the fit.
    """

    sources: list[Source]
    background_usv_h: float
    background_std: float
    cov: FloatArray
    log_likelihood: float
    statistics: list[float]
    thresholds: list[float]
    alpha: float
    status: Status
    runtime_s: float
    theta: FloatArray = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "sources": [
                {"x": s.x, "y": s.y, "strength": s.strength, "cov": s.cov.tolist()}
                for s in self.sources
            ],
            "background_usv_h": self.background_usv_h,
            "background_std": self.background_std,
            "log_likelihood": self.log_likelihood,
            "statistics": self.statistics,
            "thresholds": self.thresholds,
            "alpha": self.alpha,
            "status": self.status.value,
            "runtime_s": self.runtime_s,
        }


def _check_common(meas: Measurements, det: Detector, bounds: Bounds) -> Bounds:
    if not isinstance(meas, Measurements):
        raise InputError(f"meas must be a Measurements, got {type(meas).__name__}")
    if not isinstance(det, Detector):
        raise InputError(f"det must be a Detector, got {type(det).__name__}")
    if len(meas) == 0:
        raise InputError("meas must hold at least one interval, got 0")
    b = check_bounds(bounds)
    meas.check_inside(b)
    return b


def _background_start(lik: Likelihood) -> float:
    exposure = float(np.sum(lik.meas.t1 - lik.meas.t0)) * lik.det.cps_per_usv_h
    rate = float(np.sum(lik.counts)) / exposure
    return max(rate, 1e-3 * max(lik.det.background_usv_h, 1e-3))


@functools.cache
def _blas_controller() -> ThreadpoolController:
    """The BLAS thread pools, found once (finding them takes about 10 ms)."""
    return ThreadpoolController()


def _refine(
    lik: Likelihood, theta0: FloatArray, bounds: Bounds, fixed: int | None = None
) -> tuple[FloatArray, bool]:
    """Joint maximum likelihood from ``theta0`` (L-BFGS-B on scaled parameters); ``fixed`` names
    a parameter held at its start value."""
    xmin, xmax, ymin, ymax = bounds
    scale = np.abs(theta0).copy()
    scale[0] = max(scale[0], 1e-3)
    k = (theta0.size - 1) // 3
    for j in range(k):
        scale[1 + 3 * j : 3 + 3 * j] = 1.0
        scale[3 + 3 * j] = max(scale[3 + 3 * j], 1e-2)
    box: list[tuple[float | None, float | None]] = [(1e-9 / scale[0], None)]
    for _ in range(k):
        box += [(xmin, xmax), (ymin, ymax), (0.0, None)]
    if fixed is not None:
        box[fixed] = (theta0[fixed] / scale[fixed],) * 2

    def fun(z: FloatArray) -> tuple[float, FloatArray]:
        f, g = lik.nll_grad(z * scale)
        return f, g * scale

    # one BLAS thread: with OpenBLAS's threads, L-BFGS-B's small dense steps made ten small fits
    # take 2.8 s instead of 0.33 s on the loaded two-core machine
    with _blas_controller().limit(limits=1, user_api="blas"):
        res = optimize.minimize(
            fun, theta0 / scale, jac=True, method="L-BFGS-B", bounds=box,
            options={"maxiter": 500, "ftol": 1e-13, "gtol": 1e-9},
        )
    return np.asarray(res.x) * scale, bool(res.success)


def _covariance(lik: Likelihood, theta: FloatArray) -> FloatArray:
    """Inverse observed information: the Hessian of the NLL by central differences of its
    analytic gradient (the expected information where the observed one is not positive)."""
    p = theta.size
    h = np.maximum(np.abs(theta), 1.0) * 1e-5
    # the background and the strengths are >= 0: at the boundary a central step would leave the
    # domain (a negative mean count), so those take a forward difference there
    non_negative = np.zeros(p, dtype=bool)
    non_negative[0] = non_negative[3::3] = True
    grad0 = lik.nll_grad(theta)[1]
    hess = np.empty((p, p))
    for j in range(p):
        e = np.zeros(p)
        e[j] = h[j]
        if non_negative[j] and theta[j] < h[j]:
            hess[:, j] = (lik.nll_grad(theta + e)[1] - grad0) / h[j]
        else:
            hess[:, j] = (lik.nll_grad(theta + e)[1] - lik.nll_grad(theta - e)[1]) / (2 * h[j])
    hess = (hess + hess.T) / 2
    if np.min(np.linalg.eigvalsh(hess)) <= 0:
        mu, jac = lik.jacobian(theta)
        hess = jac.T @ (jac / mu[:, None])
    return np.asarray(np.linalg.pinv(hess, hermitian=True), dtype=float)


def _starts(px: FloatArray, py: FloatArray, t: FloatArray, k: int = 4) -> list[int]:
    """Up to ``k`` start places: the best-scoring one and the next best ones scoring at least half
    of it and 0.15 m from every start chosen (a weak source near a track line and a stronger one
    farther away explain the same counts, so the likelihood can have several optima)."""
    order = np.argsort(-t)
    chosen = [int(order[0])]
    for c in order[1:]:
        if t[c] < 0.5 * t[order[0]] or len(chosen) == k:
            break
        if np.min(np.hypot(px[chosen] - px[c], py[chosen] - py[c])) >= 0.15:
            chosen.append(int(c))
    return chosen


def fit_order(
    lik: Likelihood,
    bounds: Bounds,
    max_sources: int,
    alpha: float,
    spacing_m: float,
    n_sim: int,
    rng: np.random.Generator,
) -> tuple[FloatArray, list[float], list[float], bool]:
    """Greedy model-order search: add a source while the best place's statistic beats the
    simulated threshold (places ``spacing_m`` apart), refitting every parameter jointly (from
    several start places) after each addition."""
    px, py = place_lattice(bounds, spacing_m)
    theta, ok = _refine(lik, np.array([_background_start(lik)]), bounds)
    stats: list[float] = []
    thresholds: list[float] = []
    while (theta.size - 1) // 3 < max_sources:
        scan = lik.scan(theta, px, py)
        t = scan.statistic(lik.counts[None, :])[0]
        best = int(np.argmax(t))
        significant, u = scan.test(float(t[best]), alpha, n_sim, rng)
        stats.append(float(t[best]))
        thresholds.append(u)
        if not significant:
            break
        score = scan.score(lik.counts)
        candidates = []
        for c in _starts(px, py, t):
            s0 = max(score[c] * scan.inv_info[c], 1e-3)
            candidates.append(_refine(lik, np.concatenate([theta, [px[c], py[c], s0]]), bounds))
        nlls = [lik.nll(c[0]) for c in candidates]
        theta, step_ok = candidates[int(np.argmin(nlls))]
        ok = ok and step_ok
    return theta, stats, thresholds, ok


def locate_sources(
    meas: Measurements,
    det: Detector,
    bounds: Bounds,
    *,
    max_sources: int = 3,
    alpha: float = 0.05,
    spacing_m: float = 0.1,
    n_sim: int = 200,
    decay: Decay | None = None,
    seed: int | np.random.Generator | None = 0,
) -> SourceFit:
    """Point sources and background from counts, with a calibrated choice of their number.

    The counts of each interval are Poisson with the path-integrated mean of
    :func:`radmap.model.expected_counts`; the background is a parameter of the same likelihood.
    Sources are added one at a time (0 up to ``max_sources``): the efficient score statistic of a
    new source, maximised over a lattice of places inside ``bounds``, must be significant at
    ``alpha`` by a Monte Carlo test against ``n_sim`` surveys simulated from the current model
    (this is the look-elsewhere correction: the null law is that of the maximum). Each accepted
    source is started at up to four well-scoring places 0.15 m or more apart, and all parameters
    are refitted jointly by L-BFGS-B with the analytic gradient; the best fit is kept.
    Covariances are the inverse observed information.

    Parameters
    ----------
    meas : Measurements
        The counts.
    det : Detector
        The counter (its background is only a starting hint; it is fitted).
    bounds : (xmin, xmax, ymin, ymax)
        Where sources may lie; must contain the measured path.
    max_sources : int
        Largest number of sources.
    alpha : float
        False-alarm probability of each step of the order test.
    spacing_m : float
        Spacing of the places scanned for a new source, metres.
    n_sim : int
        Simulated surveys per test. A Monte Carlo test has its stated level for any number of
        replicates (Barnard 1963; the p-value ``(1 + k) / (n_sim + 1)`` is exact); more only add
        power, and 200 lose little (Hope, JRSS B 30 (1968) 582).
    decay : Decay, optional
        Decay of the strengths from their reference time.
    seed : int, Generator or None
        Seed of the threshold simulation (fixed by default so that a fit is reproducible).

    Returns
    -------
    SourceFit

    Examples
    --------
    >>> from radmap import Detector, simulate
    >>> det = Detector()
    >>> t = np.linspace(0, 320, 17)
    >>> x = np.where(np.arange(17) % 2 == 0, 0.5, 3.5)
    >>> y = np.repeat(np.linspace(0.5, 3.5, 9), 2)[:17]
    >>> meas = simulate([(2.0, 1.5, 0.3)], det, t, x, y, seed=1)
    >>> fit = locate_sources(meas, det, bounds=(0, 4, 0, 4))
    >>> len(fit.sources), abs(fit.sources[0].x - 2.0) < 0.1
    (1, True)
    """
    start = time.perf_counter()
    b = _check_common(meas, det, bounds)
    if not (isinstance(max_sources, int) and max_sources >= 0):
        raise InputError(f"max_sources must be an int >= 0, got {max_sources!r}")
    if not 0 < alpha < 1:
        raise InputError(f"alpha must lie in (0, 1), got {alpha!r}")
    if not (math.isfinite(spacing_m) and spacing_m > 0):
        raise InputError(f"spacing_m must be a positive finite number, got {spacing_m!r}")
    if not (isinstance(n_sim, int) and n_sim >= 20):
        raise InputError(f"n_sim must be an int >= 20, got {n_sim!r}")
    rng = np.random.default_rng(seed)
    lik = Likelihood(meas, det, decay)
    theta, stats, thresholds, ok = fit_order(lik, b, max_sources, alpha, spacing_m, n_sim, rng)
    return _result(lik, theta, stats, thresholds, alpha, ok, time.perf_counter() - start)


def _result(
    lik: Likelihood,
    theta: FloatArray,
    stats: list[float],
    thresholds: list[float],
    alpha: float,
    ok: bool,
    runtime_s: float,
) -> SourceFit:
    cov = _covariance(lik, theta)
    sources = []
    for j in range((theta.size - 1) // 3):
        sl = slice(1 + 3 * j, 4 + 3 * j)
        sources.append(Source(float(theta[sl][0]), float(theta[sl][1]), float(theta[sl][2]),
                              cov=cov[sl, sl].copy()))
    order = np.argsort([-s.strength for s in sources], kind="stable")
    return SourceFit(
        sources=[sources[i] for i in order],
        background_usv_h=float(theta[0]),
        background_std=float(math.sqrt(max(cov[0, 0], 0.0))),
        cov=cov,
        log_likelihood=-lik.nll(theta),
        statistics=stats,
        thresholds=thresholds,
        alpha=alpha,
        status=Status.CONVERGED if ok else Status.NOT_CONVERGED,
        runtime_s=runtime_s,
        theta=theta,
    )
