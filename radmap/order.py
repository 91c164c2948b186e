"""The model-order search: sources inside the bounds, external sources beyond them, and the
background's level, each added only when a calibrated Monte Carlo test says the counts need it.

At each step three things could be added to the current fit: a source at some place inside the
bounds, an external source at some place beyond them (the room next door: an injected patient
behind a wall), or the next, finer level of the background spline (:mod:`radmap.background`).
Each has its own statistic: the efficient score statistic maximised over its places
(:class:`radmap.likelihood.Scan`) for the two kinds of source, and the efficient score's quadratic
form ``U' I^-1 U`` over the finer level's new directions for the background (Rao's score test,
Cox & Hinkley 9.3). The null law of all three is drawn from the same ``n_sim`` Poisson surveys
simulated from the current fit, nuisances included, and each gives a Monte Carlo p-value
``(1 + #{T_sim >= T}) / (n_sim + 1)`` (exact at any ``n_sim``: Barnard 1963). Among the tests
significant at ``alpha`` the one furthest past its (1 - alpha) quantile is taken, everything is
refitted jointly, and the search goes on until none is significant. A source inside the bounds is
therefore added at level ``alpha`` against a null that already holds every nuisance the counts
showed, which is what keeps an uneven background or a patient next door from being reported as
contamination.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from radmap.background import Background
from radmap.likelihood import Likelihood, Scan, place_lattice
from radmap.measurements import Bounds
from radmap.model import FloatArray

#: Spacing of the places scanned for an external source, metres (its field inside is smooth).
EXTERNAL_SPACING_M = 0.25

#: Log-likelihood an external source must gain beyond what a source inside would, nats: where
#: the counts cannot tell a spill in a corner from a patient behind the wall, the spill wins (a
#: room is never cleared by calling its contamination external).
EXTERNAL_HANDICAP = 3.0

Box = list[tuple[float | None, float | None]]


@dataclass(frozen=True)
class Region:
    """Where sources may lie: inside ``bounds``, or (external) between ``external_m[0]`` and
    ``external_m[1]`` metres beyond them (None: no external sources)."""

    bounds: Bounds
    external_m: tuple[float, float] | None

    def is_external(self, x: float, y: float) -> bool:
        """Whether a source at ``(x, y)`` lies beyond the bounds."""
        xmin, xmax, ymin, ymax = self.bounds
        return not (xmin <= x <= xmax and ymin <= y <= ymax)

    def side(self, x: float, y: float) -> str:
        """The wall an external source lies behind: "west", "east", "south" or "north"."""
        xmin, xmax, ymin, ymax = self.bounds
        beyond = {"west": xmin - x, "east": x - xmax, "south": ymin - y, "north": y - ymax}
        return max(beyond, key=lambda k: beyond[k])

    def box(self, x: float, y: float) -> Box:
        """The box a source at ``(x, y)`` is refitted in: the bounds, or its side's band."""
        xmin, xmax, ymin, ymax = self.bounds
        if not self.is_external(x, y) or self.external_m is None:
            inside: Box = [(xmin, xmax), (ymin, ymax)]
            return inside
        near, far = self.external_m
        wide_x, wide_y = (xmin - far, xmax + far), (ymin - far, ymax + far)
        bands: dict[str, Box] = {"west": [(xmin - far, xmin - near), wide_y],
                                 "east": [(xmax + near, xmax + far), wide_y],
                                 "south": [wide_x, (ymin - far, ymin - near)],
                                 "north": [wide_x, (ymax + near, ymax + far)]}
        return bands[self.side(x, y)]

    def external_places(self) -> tuple[FloatArray, FloatArray]:
        """A lattice of the band where external sources are sought (empty without one)."""
        if self.external_m is None:
            return np.zeros(0), np.zeros(0)
        near, far = self.external_m
        xmin, xmax, ymin, ymax = self.bounds
        px, py = place_lattice((xmin - far, xmax + far, ymin - far, ymax + far),
                               EXTERNAL_SPACING_M)
        gap = np.maximum.reduce([xmin - px, px - xmax, ymin - py, py - ymax])
        keep = (gap >= near) & (gap <= far)
        return px[keep], py[keep]


@dataclass(frozen=True)
class Step:
    """One test of the search: what it would add, its statistic and the simulated (1 - alpha)
    quantile and p-value of the statistic's null law."""

    kind: str
    statistic: float
    threshold: float
    p_value: float


@dataclass
class OrderFit:
    """The search's result: the likelihood (with the background level chosen), the parameters,
    the tests of every step (the chosen one of each, then the tests that stopped it) and whether
    every refit converged."""

    lik: Likelihood
    theta: FloatArray
    steps: list[Step]
    converged: bool


Refine = Callable[[Likelihood, FloatArray], tuple[FloatArray, bool]]


class BackgroundScan:
    """The efficient score test of a finer background level at the current fit."""

    def __init__(self, lik: Likelihood, theta: FloatArray, finer: Background) -> None:
        mu, jac = lik.jacobian(theta)
        _, n = lik._node_rates(theta)
        g = lik.nodes.w * lik.det.recorded_slope(n) * lik.det.cps_per_usv_h
        self.a = lik.nodes.per_interval(g[:, None] * finer.basis(lik.nodes.x, lik.nodes.y))
        wj = jac / mu[:, None]
        i_fn = self.a.T @ wj
        self.proj = i_fn @ np.linalg.pinv(jac.T @ wj, hermitian=True)
        info = self.a.T @ (self.a / mu[:, None]) - self.proj @ i_fn.T
        vals, vecs = np.linalg.eigh((info + info.T) / 2)
        keep = vals > 1e-9 * max(float(vals.max()), 1e-300)  # the coarser level's directions: 0
        self.whiten = vecs[:, keep] / np.sqrt(vals[keep])
        self.mu, self.jac = mu, jac

    def statistic(self, counts: FloatArray) -> FloatArray:
        """``U' I^-1 U`` of each count vector (rows)."""
        r = counts / self.mu - 1.0
        u = r @ self.a - (r @ self.jac) @ self.proj.T
        return np.asarray(np.sum((u @ self.whiten) ** 2, axis=1), dtype=float)


def _step(kind: str, observed: float, null: FloatArray, alpha: float) -> Step:
    p = (1 + int(np.sum(null >= observed))) / (null.size + 1)
    return Step(kind, observed, float(np.quantile(null, 1.0 - alpha)), p)


def _source_starts(px: FloatArray, py: FloatArray, t: FloatArray, k: int = 4) -> list[int]:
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


def _add_source(lik: Likelihood, theta: FloatArray, t: FloatArray, strength: FloatArray,
                px: FloatArray, py: FloatArray, refine: Refine) -> tuple[FloatArray, bool]:
    """The best joint refit with one more source started at the places of the highest
    statistic ``t``, at the score's one-step ``strength`` there."""
    fits = [refine(lik, np.concatenate([theta, [px[c], py[c], max(strength[c], 1e-3)]]))
            for c in _source_starts(px, py, t)]
    return min(fits, key=lambda f: lik.nll(f[0]))


def search(lik: Likelihood, theta: FloatArray, region: Region, refine: Refine, *,
           max_sources: int, max_external: int, finer_background: bool, spacing_m: float,
           alpha: float, n_sim: int, rng: np.random.Generator) -> OrderFit:
    """Add sources, external sources and background levels while a test is significant."""
    px, py = place_lattice(region.bounds, spacing_m)
    ex, ey = region.external_places()
    steps: list[Step] = []
    ok = True
    while True:
        kinds = _counts_by_kind(lik, theta, region)
        sims = rng.poisson(lik.mu(theta), size=(n_sim, lik.counts.size))
        tests: dict[str, tuple[Step, Callable[[], tuple[Likelihood, FloatArray, bool]]]] = {}
        if kinds["source"] < max_sources:
            tests["source"] = _source_test(lik, theta, px, py, sims, alpha, refine, "source")
        if kinds["external"] < max_external and ex.size:
            tests["external"] = _source_test(lik, theta, ex, ey, sims, alpha, refine, "external")
        finer = lik.background.finer() if finer_background else None
        if finer is not None:
            tests["background"] = _background_test(lik, theta, finer, sims, alpha, refine)
        significant = [t for t in tests.values() if t[0].p_value <= alpha]
        if not significant:
            steps += [t[0] for t in tests.values()]
            return OrderFit(lik, theta, steps, ok)
        step, (lik, theta, step_ok) = _best_addition(lik, theta, significant)
        steps.append(step)
        ok = ok and step_ok


def _best_addition(lik: Likelihood, theta: FloatArray,
                   significant: list[tuple[Step, Callable[[], tuple[Likelihood, FloatArray,
                                                                    bool]]]]
                   ) -> tuple[Step, tuple[Likelihood, FloatArray, bool]]:
    """Of the significant additions, the one whose refit explains the counts best for its
    parameters (the log-likelihood gain less the parameters added, Akaike's penalty): a patient
    behind the east wall is better explained by an external source than by a tilted background,
    and a spill by a source inside than by either (an external source needs
    :data:`EXTERNAL_HANDICAP` more)."""

    def gain(step: Step, fitted: tuple[Likelihood, FloatArray, bool]) -> float:
        new_lik, new_theta, _ = fitted
        added = new_lik.m + new_theta.size - lik.m - theta.size
        handicap = EXTERNAL_HANDICAP if step.kind == "external" else 0.0
        return lik.nll(theta) - new_lik.nll(new_theta) - added - handicap

    tried = [(step, apply()) for step, apply in significant]
    return max(tried, key=lambda t: gain(*t))


def _counts_by_kind(lik: Likelihood, theta: FloatArray, region: Region) -> dict[str, int]:
    ext = sum(region.is_external(x, y) for x, y, _ in lik.sources(theta))
    return {"source": len(lik.sources(theta)) - ext, "external": ext}


def _source_test(lik: Likelihood, theta: FloatArray, px: FloatArray, py: FloatArray,
                 sims: np.ndarray, alpha: float, refine: Refine, kind: str
                 ) -> tuple[Step, Callable[[], tuple[Likelihood, FloatArray, bool]]]:
    t, strength = np.empty(px.size), np.empty(px.size)

    def null_maxima(block: slice, scan: Scan) -> FloatArray:
        t[block] = scan.statistic(lik.counts[None, :])[0]
        strength[block] = scan.score(lik.counts) * scan.inv_info
        return scan.max_statistic(sims)

    null = np.max(lik.scan_blocks(theta, px, py, null_maxima), axis=0)

    def apply() -> tuple[Likelihood, FloatArray, bool]:
        return (lik, *_add_source(lik, theta, t, strength, px, py, refine))

    return _step(kind, float(t.max()), null, alpha), apply


def _background_test(lik: Likelihood, theta: FloatArray, finer: Background, sims: np.ndarray,
                     alpha: float, refine: Refine
                     ) -> tuple[Step, Callable[[], tuple[Likelihood, FloatArray, bool]]]:
    scan = BackgroundScan(lik, theta, finer)
    observed = float(scan.statistic(lik.counts[None, :])[0])

    def apply() -> tuple[Likelihood, FloatArray, bool]:
        fine = lik.with_background(finer)
        start = np.concatenate([finer.embed(lik.background, theta[:lik.m]), theta[lik.m:]])
        return (fine, *refine(fine, start))

    return _step("background", observed, scan.statistic(sims.astype(float)), alpha), apply
