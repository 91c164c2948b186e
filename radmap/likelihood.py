"""The Poisson likelihood of the counts and the score scan for one more source.

Parameters are ``theta = [c_1, ..., c_m, x1, y1, S1, x2, y2, S2, ...]``: the background's
coefficients (uSv/h; :class:`radmap.background.Background`, one for a constant) and, per source,
its position (m) and strength (uSv/h at 1 m). The negative log-likelihood is
``sum(mu - c log mu)`` (constant terms dropped), ``mu`` the expected recorded counts of
:mod:`radmap.model`; its gradient and the Jacobian of ``mu`` are analytic.

The scan for one more source: at each candidate place ``p`` the score for a new strength ``s_p``
at 0, made efficient by projecting out every parameter already fitted (Rao's score test with
nuisance parameters; Cox & Hinkley, *Theoretical Statistics*, 9.3), gives
``T_p = max(U_p, 0)^2 / I_p``. Its maximum over the places is the statistic for "one more source",
and its null distribution is drawn by simulating Poisson counts from the fitted model: the
look-elsewhere effect (the maximum of many correlated one-sided chi-square variables) is then in
the threshold by construction. The score needs no fit per place, so a simulation costs two matrix
products.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from radmap.background import Background
from radmap.detector import Decay, Detector
from radmap.measurements import Bounds, Measurements
from radmap.model import (
    PLACE_BLOCK,
    FloatArray,
    Nodes,
    decay_factor,
    interval_kernel,
    kernel,
    quadrature_nodes,
)

T = TypeVar("T")

#: Entries (intervals x places) of one block's scan in :meth:`Likelihood.scan_blocks`: 16 MiB
#: of doubles, 600 places of the 10 x 8 m survey's 3515 intervals, 190 of the 11000 of its
#: constant-speed baseline's.
SCAN_BLOCK_ENTRIES = 2**21


def place_lattice(bounds: Bounds, spacing_m: float) -> tuple[FloatArray, FloatArray]:
    """Places on a lattice covering ``bounds`` (edges included), spacing at most ``spacing_m``."""
    xmin, xmax, ymin, ymax = bounds
    nx = max(2, int(np.ceil((xmax - xmin) / spacing_m)) + 1)
    ny = max(2, int(np.ceil((ymax - ymin) / spacing_m)) + 1)
    gx, gy = np.meshgrid(np.linspace(xmin, xmax, nx), np.linspace(ymin, ymax, ny))
    return gx.ravel(), gy.ravel()


@dataclass
class Scan:
    """Efficient scores of a new source at each place, at the current fit.

    ``a`` is d mu / d s_p (intervals x places), ``info`` the efficient Fisher information of s_p,
    ``proj`` the projection that removes the fitted parameters' scores. ``inv_info`` is
    ``1 / info`` where a new source is identifiable and 0 where it is not (its efficient
    information under 1e-9 of the raw one: a place on a fitted source, whose strength it merely
    duplicates); there its score is rounding noise and must not count.
    """

    a: FloatArray
    info: FloatArray
    inv_info: FloatArray
    proj: FloatArray
    jac: FloatArray
    mu: FloatArray

    def statistic(self, counts: FloatArray) -> FloatArray:
        """``T`` per place for count vectors ``counts`` (rows: replicas, columns: intervals)."""
        r = counts / self.mu - 1.0
        u = r @ self.a - (r @ self.jac) @ self.proj.T
        return np.maximum(u, 0.0) ** 2 * self.inv_info

    def score(self, counts: FloatArray) -> FloatArray:
        """Efficient score ``U`` per place for one count vector."""
        r = counts / self.mu - 1.0
        return r @ self.a - (r @ self.jac) @ self.proj.T

    def threshold(self, alpha: float, n_sim: int, rng: np.random.Generator) -> float:
        """The (1 - alpha) quantile of ``max_p T_p`` under the fitted model, by simulation."""
        return float(np.quantile(self._null_maxima(n_sim, rng, np.inf, alpha), 1.0 - alpha))

    def test(self, observed: float, alpha: float, n_sim: int, rng: np.random.Generator
             ) -> tuple[bool, float]:
        """Monte Carlo test of ``max_p T_p = observed``: (significant at alpha, the simulated
        (1 - alpha) quantile). Significant when ``(1 + #{max T >= observed}) / (n_sim + 1)`` is at
        most alpha; simulation stops as soon as enough replicates exceed the observed value to
        settle the answer (Besag & Clifford, Biometrika 78 (1991) 301), so a clear "no" is cheap.
        """
        maxima = self._null_maxima(n_sim, rng, observed, alpha)
        exceed = int(np.sum(maxima >= observed))
        significant = maxima.size == n_sim and (1 + exceed) / (n_sim + 1) <= alpha
        return significant, float(np.quantile(maxima, 1.0 - alpha))

    def _null_maxima(self, n_sim: int, rng: np.random.Generator, observed: float,
                     alpha: float) -> FloatArray:
        limit = alpha * (n_sim + 1) - 1  # more exceedances than this settle "not significant"
        maxima: list[FloatArray] = []
        done = 0
        while done < n_sim:
            size = min(100, n_sim - done)
            maxima.append(self.max_statistic(rng.poisson(self.mu, size=(size, self.mu.size))))
            done += size
            if np.sum(np.concatenate(maxima) >= observed) > limit:
                break
        return np.concatenate(maxima)

    def max_statistic(self, sims: NDArray[np.int64]) -> FloatArray:
        """``max_p T_p`` of each simulated count vector (rows of ``sims``).

        Single precision halves the cost of the products and the statistic needs no more; the
        places go :data:`PLACE_BLOCK` at a time, so that no single-precision copy of all of
        ``a`` (intervals x places) is held beside it.
        """
        r = sims.astype(np.float32) / self.mu.astype(np.float32) - 1.0
        rj = r @ self.jac.astype(np.float32)
        best = np.zeros(r.shape[0], dtype=np.float32)
        for lo in range(0, self.a.shape[1], PLACE_BLOCK):
            block = slice(lo, lo + PLACE_BLOCK)
            u = r @ self.a[:, block].astype(np.float32) - rj @ self.proj[block].T.astype(
                np.float32)
            t = np.maximum(u, 0.0) ** 2 * self.inv_info[block].astype(np.float32)
            best = np.maximum(best, t.max(axis=1))
        return best.astype(float)


class Likelihood:
    """The Poisson likelihood of ``meas`` under the point-source model of ``det``, the
    background ``background`` (a constant over the measured path's box by default)."""

    def __init__(self, meas: Measurements, det: Detector, decay: Decay | None = None,
                 background: Background | None = None) -> None:
        self.meas, self.det = meas, det
        self.nodes: Nodes = quadrature_nodes(meas, det.height_m)
        self.decay = decay_factor(self.nodes, decay)
        self.counts = meas.counts.astype(float)
        self._set_background(background or Background.constant(
            (float(self.nodes.x.min()), float(self.nodes.x.max()) + 1e-9,
             float(self.nodes.y.min()), float(self.nodes.y.max()) + 1e-9)))

    def _set_background(self, background: Background) -> None:
        self.background = background
        self.m = background.size
        self.phi = background.basis(self.nodes.x, self.nodes.y)

    def with_background(self, background: Background) -> Likelihood:
        """The same survey under another background model (shares the nodes)."""
        other = copy.copy(self)
        other._set_background(background)
        return other

    def sources(self, theta: FloatArray) -> FloatArray:
        """The sources of ``theta`` as a (k, 3) array of x, y, strength."""
        return theta[self.m:].reshape(-1, 3)

    def strength_index(self, j: int) -> int:
        """Index in ``theta`` of source ``j``'s strength."""
        return self.m + 3 * j + 2

    def with_counts(self, counts: NDArray[np.int64]) -> Likelihood:
        """The same survey with other counts (shares the nodes)."""
        other = copy.copy(self)
        other.counts = np.asarray(counts, dtype=float)
        return other

    def _node_rates(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        src = self.sources(theta)
        k = kernel(self.nodes, src[:, 0], src[:, 1], self.det.height_m)
        dose = self.phi @ theta[:self.m] + self.decay * (k @ src[:, 2])
        return k, self.det.cps_per_usv_h * dose

    def mu(self, theta: FloatArray) -> FloatArray:
        """Expected recorded counts per interval."""
        _, n = self._node_rates(theta)
        return self.nodes.per_interval(self.nodes.w * self.det.recorded_rate(n))

    def jacobian(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``mu`` and ``d mu / d theta`` (intervals x parameters)."""
        nodes = self.nodes
        k, n = self._node_rates(theta)
        mu = nodes.per_interval(nodes.w * self.det.recorded_rate(n))
        # d mu / d dose at each node
        g = nodes.w * self.det.recorded_slope(n) * self.det.cps_per_usv_h
        src = self.sources(theta)
        cols = list((g[:, None] * self.phi).T)
        for j in range(src.shape[0]):
            kj = k[:, j]
            common = g * self.decay * src[j, 2] * 2.0 * kj * kj
            cols += [common * (nodes.x - src[j, 0]), common * (nodes.y - src[j, 1]),
                     g * self.decay * kj]
        return mu, nodes.per_interval(np.stack(cols, axis=1))

    def nll(self, theta: FloatArray) -> float:
        """Negative log-likelihood (constants dropped)."""
        mu = self.mu(theta)
        return float(np.sum(mu - self.counts * np.log(mu)))

    def nll_grad(self, theta: FloatArray) -> tuple[float, FloatArray]:
        """Negative log-likelihood and its gradient."""
        mu, jac = self.jacobian(theta)
        return float(np.sum(mu - self.counts * np.log(mu))), (1.0 - self.counts / mu) @ jac

    def null_threshold(self, theta: FloatArray, px: FloatArray, py: FloatArray, alpha: float,
                       n_sim: int, rng: np.random.Generator) -> float:
        """``scan(theta, px, py).threshold(alpha, n_sim, rng)``, the same simulated counts,
        scanned by blocks of places (:meth:`scan_blocks`): the intervals x places scan of a long
        track (a survey planner's slow baseline) is never held whole."""
        mu = self.mu(theta)
        sims = rng.poisson(mu, size=(n_sim, mu.size))
        maxima = self.scan_blocks(theta, px, py, lambda _, scan: scan.max_statistic(sims))
        return float(np.quantile(np.max(maxima, axis=0), 1.0 - alpha))

    def scan_blocks(self, theta: FloatArray, px: FloatArray, py: FloatArray,
                    use: Callable[[slice, Scan], T]) -> list[T]:
        """``use(places, scan)`` for the :meth:`scan` of each block of places (``places``: its
        slice of ``px``; :data:`SCAN_BLOCK_ENTRIES` intervals x places): each place's statistic
        is its own, and the intervals x places array of a room of real size is never held whole
        (10 x 8 m: 3515 x 7125, 191 MiB), nor two blocks' at once."""
        step = max(1, SCAN_BLOCK_ENTRIES // max(1, self.counts.size))
        return [use(block, self.scan(theta, px[block], py[block]))
                for block in (slice(lo, lo + step) for lo in range(0, px.size, step))]

    def scan(self, theta: FloatArray, px: FloatArray, py: FloatArray) -> Scan:
        """The efficient score scan of a new source at the places ``(px, py)``."""
        mu, jac = self.jacobian(theta)
        _, n = self._node_rates(theta)
        g = self.nodes.w * self.det.recorded_slope(n) * self.det.cps_per_usv_h * self.decay
        a = interval_kernel(self.nodes, px, py, self.det.height_m, g)
        wj = jac / mu[:, None]
        i_nn = jac.T @ wj
        i_pn = a.T @ wj
        proj = i_pn @ np.linalg.pinv(i_nn, hermitian=True)  # a source at 0 has no position info
        raw = np.einsum("ip,ip,i->p", a, a, 1.0 / mu)  # no intervals x places temporary
        info = raw - np.einsum("pj,pj->p", proj, i_pn)
        ok = info > 1e-9 * raw
        info = np.where(ok, info, 1e-9 * raw)
        inv = np.where(ok, 1.0 / np.maximum(info, 1e-300), 0.0)
        return Scan(a=a, info=np.maximum(info, 1e-300), inv_info=inv, proj=proj, jac=jac, mu=mu)
