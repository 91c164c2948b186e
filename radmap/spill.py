"""Distributed contamination: non-negative intensities on a lattice, a convex Poisson problem.

Each lattice cell holds a point source at its centre whose strength (uSv/h at 1 m) is a variable
``w_j >= 0``; with the background ``b`` the expected counts are linear, ``mu = b e + A w``, and
the Poisson negative log-likelihood ``sum(mu - c log mu)`` is convex, so the optimum is global
(solved by cvxpy's exponential-cone interface with Clarabel). A
point source is the sparse case (one non-zero cell); ``sparsity`` adds ``lambda * sum(w)`` (an L1
penalty, since ``w >= 0``) to favour few cells. Dead time makes ``mu`` nonlinear; it is handled by
the live-time factor of each interval from its own recorded rate (``1 - m tau`` for a
non-paralysable counter, ``exp(-n tau)`` at the inverted true rate for a paralysable one), which
keeps the problem convex.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from radmap.detector import Detector
from radmap.errors import InputError, RadmapError
from radmap.likelihood import place_lattice
from radmap.locate import _check_common, locate_sources
from radmap.measurements import Bounds, Measurements
from radmap.model import FloatArray, interval_kernel, quadrature_nodes
from radmap.status import Status

#: cvxpy's statuses that come with a solution, in radmap's words.
_SOLVER_STATUS = {"optimal": Status.OPTIMAL, "optimal_inaccurate": Status.OPTIMAL_INACCURATE,
                  "user_limit": Status.ITERATION_LIMIT}


@dataclass(frozen=True)
class LatticeFit:
    """Result of :func:`fit_lattice`: cell centres, their strengths and the background.

    ``status`` is the convex solver's (``OPTIMAL``, ``OPTIMAL_INACCURATE`` or
    ``ITERATION_LIMIT``); ``runtime_s`` the wall time of the fit.
    """

    x: FloatArray
    y: FloatArray
    strength: FloatArray
    background_usv_h: float
    status: Status
    runtime_s: float

    @property
    def total_strength(self) -> float:
        """Sum of the cell strengths, uSv/h at 1 m."""
        return float(self.strength.sum())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {"x": self.x.tolist(), "y": self.y.tolist(), "strength": self.strength.tolist(),
                "background_usv_h": self.background_usv_h, "status": self.status.value,
                "runtime_s": self.runtime_s}


def fit_lattice(
    meas: Measurements,
    det: Detector,
    bounds: Bounds,
    *,
    spacing_m: float = 0.25,
    sparsity: float = 0.0,
    background_usv_h: float | None = None,
) -> LatticeFit:
    """Non-negative source intensities on a lattice over ``bounds`` (a spill, not a point).

    The background is held at ``background_usv_h``, by default the point fit's estimate
    (:func:`radmap.locate_sources`): fitted freely beside the lattice it is not identifiable,
    since many faint cells far from the track add up to a nearly uniform field (on the thesis
    survey the free fit put it at 0 and spread its counts over the room).

    Examples
    --------
    >>> from radmap import Detector, simulate
    >>> det = Detector()
    >>> t = np.linspace(0, 320, 17)
    >>> x = np.where(np.arange(17) % 2 == 0, 0.5, 3.5)
    >>> y = np.repeat(np.linspace(0.5, 3.5, 9), 2)[:17]
    >>> spill = [(1.9 + 0.1 * i, 1.5, 0.1) for i in range(3)]
    >>> fit = fit_lattice(simulate(spill, det, t, x, y, seed=1), det, (0, 4, 0, 4), spacing_m=0.25)
    >>> str(fit.status), 0.2 < fit.total_strength < 0.4
    ('optimal', True)
    """
    import cvxpy as cp

    start = time.perf_counter()
    b = _check_common(meas, det, bounds)
    if not (math.isfinite(spacing_m) and spacing_m > 0):
        raise InputError(f"spacing_m must be a positive finite number, got {spacing_m!r}")
    if not (math.isfinite(sparsity) and sparsity >= 0):
        raise InputError(f"sparsity must be a non-negative finite number, got {sparsity!r}")
    px, py = place_lattice(b, spacing_m)
    nodes = quadrature_nodes(meas, det.height_m)
    dt = meas.t1 - meas.t0
    recorded = meas.counts / dt
    tau = det.dead_time_s
    if det.paralysable:
        live = np.exp(-det.true_rate(np.minimum(recorded, 1 / (math.e * tau) if tau else np.inf))
                      * tau)
    else:
        live = np.clip(1.0 - recorded * tau, 0.05, 1.0)
    scale = det.cps_per_usv_h * live
    a = interval_kernel(nodes, px, py, det.height_m, nodes.w) * scale[:, None]
    e = dt * scale
    if background_usv_h is None:
        background_usv_h = locate_sources(meas, det, b).background_usv_h
    if not (math.isfinite(background_usv_h) and background_usv_h >= 0):
        raise InputError(
            f"background_usv_h must be a non-negative finite number, got {background_usv_h!r}"
        )
    w = cp.Variable(px.size, nonneg=True)
    mu = background_usv_h * e + a @ w
    c = meas.counts.astype(float)
    objective = cp.sum(mu) - c @ cp.log(mu) + sparsity * cp.sum(w)
    problem = cp.Problem(cp.Minimize(objective))
    problem.solve(solver=cp.CLARABEL)
    if w.value is None or problem.status not in _SOLVER_STATUS:
        raise RadmapError(f"the lattice fit failed: solver status {problem.status}")
    return LatticeFit(px, py, np.maximum(np.asarray(w.value), 0.0), float(background_usv_h),
                      _SOLVER_STATUS[problem.status], time.perf_counter() - start)
