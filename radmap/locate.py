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

from radmap.background import Background
from radmap.detector import Decay, Detector
from radmap.errors import InputError
from radmap.likelihood import Likelihood, place_lattice
from radmap.measurements import Bounds, Measurements, check_bounds
from radmap.model import FloatArray, Source
from radmap.order import Box, OrderFit, Region, Step, search
from radmap.status import Status

log = logging.getLogger(__name__)


#: The background models :func:`locate_sources` takes: "auto" lets the model-order test choose the
#: spline's level (:mod:`radmap.background`), "constant" is one number (the model before uneven
#: backgrounds were handled).
BACKGROUND_MODELS = ("auto", "constant")

#: Default band beyond the bounds where external sources are sought, metres: from past the wall
#: (the robot keeps 0.3 m from it; walls are 0.1 m or more thick) to a few metres into the next
#: room.
EXTERNAL_M = (0.4, 3.0)


@dataclass(frozen=True)
class ExternalSource:
    """A source beyond the bounds fitted as a nuisance: the room next door, not contamination.

    Attributes
    ----------
    source : Source
        Its fitted position and strength (uSv/h at 1 m, as seen through the wall).
    wall : str
        The side of the bounds it lies beyond: "west", "east", "south" or "north".
    dose_at_wall_usv_h : float
        The most it adds at the bounds' edge on that side (detector height), uSv/h.
    """

    source: Source
    wall: str
    dose_at_wall_usv_h: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        s = self.source
        return {"x": s.x, "y": s.y, "strength": s.strength, "wall": self.wall,
                "dose_at_wall_usv_h": self.dose_at_wall_usv_h}


@dataclass(frozen=True)
class SourceFit:
    """Result of :func:`locate_sources`.

    Attributes
    ----------
    sources : list of Source
        Sources inside the bounds, strongest first; each with its (x, y, strength) covariance
        from the observed information.
    external : list of ExternalSource
        Sources beyond the bounds (the external field), strongest first.
    background_usv_h, background_std : float
        Fitted background dose rate averaged over the bounds, and its standard deviation.
    background_model : str
        "constant" or "bilinear spline NX x NY" (the level the order test chose).
    cov : ndarray
        Covariance of all parameters ``[c_1, ..., c_m, x1, y1, S1, ...]`` (``theta``).
    log_likelihood : float
        Poisson log-likelihood at the fit, constants dropped.
    statistics, thresholds : list of float
        For each test of the model-order search: its statistic and the simulated (1 - alpha)
        quantile of its null law (``steps`` says what each would have added).
    steps : list of Step
        The tests: kind ("source", "external", "background"), statistic, threshold, p-value.
    alpha : float
        False-alarm probability of each step of the model-order test.
    status : Status
        ``CONVERGED`` when every optimisation (L-BFGS-B) reported success, else
        ``NOT_CONVERGED``.
    runtime_s : float
        Wall time of the fit.
    """

    sources: list[Source]
    external: list[ExternalSource]
    background_usv_h: float
    background_std: float
    background_model: str
    cov: FloatArray
    log_likelihood: float
    steps: list[Step]
    alpha: float
    status: Status
    runtime_s: float
    theta: FloatArray = field(repr=False)
    background: Background = field(repr=False)
    region: Region = field(repr=False)
    #: index in ``theta``'s sources of each of ``sources``
    source_index: list[int] = field(repr=False, default_factory=list)

    @property
    def statistics(self) -> list[float]:
        """Each test's statistic."""
        return [s.statistic for s in self.steps]

    @property
    def thresholds(self) -> list[float]:
        """Each test's simulated (1 - alpha) quantile."""
        return [s.threshold for s in self.steps]

    def background_at(self, x: Any, y: Any) -> FloatArray:
        """The fitted background dose rate (uSv/h) at the points."""
        return self.background.values(self.theta[:self.background.size], x, y)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "sources": [
                {"x": s.x, "y": s.y, "strength": s.strength, "cov": s.cov.tolist()}
                for s in self.sources
            ],
            "external": [e.to_dict() for e in self.external],
            "background_usv_h": self.background_usv_h,
            "background_std": self.background_std,
            "background_model": self.background_model,
            "log_likelihood": self.log_likelihood,
            "steps": [{"kind": s.kind, "statistic": s.statistic, "threshold": s.threshold,
                       "p_value": s.p_value} for s in self.steps],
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


def _refine(lik: Likelihood, theta0: FloatArray, region: Region, fixed: int | None = None
            ) -> tuple[FloatArray, bool]:
    """Joint maximum likelihood from ``theta0`` (L-BFGS-B on scaled parameters), each source in
    its region's box; ``fixed`` names a parameter held at its start value."""
    m = lik.m
    scale = np.abs(theta0).copy()
    scale[:m] = np.maximum(scale[:m], 1e-3)
    box: Box = [(1e-9 / scale[i], None) for i in range(m)]
    for j, (x, y, _) in enumerate(lik.sources(theta0)):
        i = m + 3 * j
        scale[i:i + 2] = 1.0
        scale[i + 2] = max(scale[i + 2], 1e-2)
        box += [*region.box(x, y), (0.0, None)]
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
    non_negative[:lik.m] = True
    non_negative[lik.m + 2::3] = True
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


def fit_order(meas: Measurements, det: Detector, region: Region, *, decay: Decay | None,
              background: str, max_sources: int, max_external: int, alpha: float,
              spacing_m: float, n_sim: int, rng: np.random.Generator) -> OrderFit:
    """The model-order search of :mod:`radmap.order` from the constant background."""
    lik = Likelihood(meas, det, decay, Background.constant(region.bounds))
    theta, ok = _refine(lik, np.array([_background_start(lik)]), region)

    def refine(lk: Likelihood, start: FloatArray) -> tuple[FloatArray, bool]:
        return _refine(lk, start, region)

    fit = search(lik, theta, region, refine, max_sources=max_sources, max_external=max_external,
                 finer_background=background == "auto", spacing_m=spacing_m, alpha=alpha,
                 n_sim=n_sim, rng=rng)
    fit.converged = fit.converged and ok
    return fit


def check_model_options(background: str, external_m: tuple[float, float] | None,
                        max_external: int) -> None:
    """Refuse a background model or an external band that cannot be fitted."""
    if background not in BACKGROUND_MODELS:
        raise InputError(f"background must be one of {', '.join(BACKGROUND_MODELS)}, "
                         f"got {background!r}")
    if external_m is not None:
        try:
            near, far = (float(v) for v in external_m)
        except (TypeError, ValueError) as err:
            raise InputError(f"external_m must be (near, far) metres or None, got "
                             f"{external_m!r}") from err
        if not (math.isfinite(near) and math.isfinite(far) and 0 < near < far):
            raise InputError(f"external_m must be (near, far) with 0 < near < far, got "
                             f"{external_m!r}")
    if not (isinstance(max_external, int) and max_external >= 0):
        raise InputError(f"max_external must be an int >= 0, got {max_external!r}")


def locate_sources(
    meas: Measurements,
    det: Detector,
    bounds: Bounds,
    *,
    max_sources: int = 3,
    alpha: float = 0.05,
    spacing_m: float = 0.1,
    n_sim: int = 200,
    background: str = "auto",
    external_m: tuple[float, float] | None = EXTERNAL_M,
    max_external: int = 2,
    decay: Decay | None = None,
    seed: int | np.random.Generator | None = 0,
) -> SourceFit:
    """Point sources, external sources and background from counts, with a calibrated choice of
    the model.

    The counts of each interval are Poisson with the path-integrated mean of
    :func:`radmap.model.expected_counts`; the background is a field of the same likelihood.
    Sources inside ``bounds`` (up to ``max_sources``), external sources beyond them (up to
    ``max_external``, in the band ``external_m``) and finer background levels are added one at a
    time (:mod:`radmap.order`): each must be significant at ``alpha`` by a Monte Carlo test
    against ``n_sim`` surveys simulated from the current model, nuisances included (the null law
    is that of the maximum over the places: the look-elsewhere correction). Each accepted source
    is started at up to four well-scoring places 0.15 m or more apart, and all parameters are
    refitted jointly by L-BFGS-B with the analytic gradient; the best fit is kept. Covariances
    are the inverse observed information.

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
    background : {"auto", "constant"}
        "auto": a constant or a bilinear spline, its level chosen by the order test
        (:mod:`radmap.background`); "constant": one number.
    external_m : (near, far) or None
        The band beyond ``bounds`` (metres from their edge) where external sources (the room
        next door) are sought; None: none are.
    max_external : int
        Largest number of external sources.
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
    check_model_options(background, external_m, max_external)
    region = Region(b, external_m)
    order = fit_order(meas, det, region, decay=decay, background=background,
                      max_sources=max_sources, max_external=max_external, alpha=alpha,
                      spacing_m=spacing_m, n_sim=n_sim, rng=np.random.default_rng(seed))
    return _result(order, region, alpha, time.perf_counter() - start)


def _result(order: OrderFit, region: Region, alpha: float, runtime_s: float) -> SourceFit:
    lik, theta = order.lik, order.theta
    cov = _covariance(lik, theta)
    bg, m = lik.background, lik.m
    inside: list[tuple[int, Source]] = []
    outside: list[ExternalSource] = []
    for j, (x, y, strength) in enumerate(lik.sources(theta)):
        sl = slice(m + 3 * j, m + 3 * j + 3)
        source = Source(float(x), float(y), float(strength), cov=cov[sl, sl].copy())
        if region.is_external(x, y):
            outside.append(ExternalSource(source, region.side(x, y),
                                          _dose_at_edge(source, bg.bounds, lik.det.height_m)))
        else:
            inside.append((j, source))
    inside.sort(key=lambda js: -js[1].strength)
    outside.sort(key=lambda e: -e.source.strength)
    # the background averaged over the bounds: the mean of its hats on a fine lattice
    weights = bg.basis(*place_lattice(bg.bounds, 0.1)).mean(axis=0)
    return SourceFit(
        sources=[s for _, s in inside],
        external=outside,
        background_usv_h=float(weights @ theta[:m]),
        background_std=float(math.sqrt(max(float(weights @ cov[:m, :m] @ weights), 0.0))),
        background_model=bg.name,
        cov=cov,
        log_likelihood=-lik.nll(theta),
        steps=order.steps,
        alpha=alpha,
        status=Status.CONVERGED if order.converged else Status.NOT_CONVERGED,
        runtime_s=runtime_s,
        theta=theta,
        background=bg,
        region=region,
        source_index=[j for j, _ in inside],
    )


def _dose_at_edge(source: Source, bounds: Bounds, height_m: float) -> float:
    """The most ``source`` adds along the bounds' edges, uSv/h (the edge nearest it)."""
    xmin, xmax, ymin, ymax = bounds
    x = float(np.clip(source.x, xmin, xmax))
    y = float(np.clip(source.y, ymin, ymax))
    return source.strength / ((source.x - x) ** 2 + (source.y - y) ** 2 + height_m ** 2)
