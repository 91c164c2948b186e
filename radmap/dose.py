"""The dose-rate map at detector height with its uncertainty, and its figure."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from radmap.detector import Detector
from radmap.errors import InputError
from radmap.locate import SourceFit
from radmap.measurements import Bounds, Measurements, check_bounds
from radmap.model import FloatArray
from radmap.status import Status


@dataclass(frozen=True)
class DoseMap:
    """Dose rate (uSv/h) on a regular grid at detector height.

    Attributes
    ----------
    x, y : ndarray
        Grid coordinates (1-D), metres.
    dose, std : ndarray, shape (len(y), len(x))
        Dose rate from the fitted sources plus background, and its standard deviation from the
        fit's covariance (delta method), uSv/h.
    status : Status
        The status of the point fit mapped (``CONVERGED`` or ``NOT_CONVERGED``): the map itself
        is a closed-form evaluation.
    runtime_s : float
        Wall time of the map.
    """

    x: FloatArray
    y: FloatArray
    dose: FloatArray
    std: FloatArray
    status: Status
    runtime_s: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready arrays."""
        return {"x": self.x.tolist(), "y": self.y.tolist(), "dose": self.dose.tolist(),
                "std": self.std.tolist(), "status": self.status.value,
                "runtime_s": self.runtime_s}


def dose_map(fit: SourceFit, det: Detector, bounds: Bounds, *, spacing_m: float = 0.05
             ) -> DoseMap:
    """The dose rate at the detector's height over ``bounds`` from a point fit.

    Examples
    --------
    >>> from radmap import Detector, simulate, locate_sources
    >>> det = Detector()
    >>> t = np.linspace(0, 320, 17)
    >>> x = np.where(np.arange(17) % 2 == 0, 0.5, 3.5)
    >>> y = np.repeat(np.linspace(0.5, 3.5, 9), 2)[:17]
    >>> fit = locate_sources(simulate([(2.0, 1.5, 0.3)], det, t, x, y, seed=1), det, (0, 4, 0, 4))
    >>> m = dose_map(fit, det, (0, 4, 0, 4), spacing_m=0.5)
    >>> m.dose.shape, bool(m.dose.max() > 1.0), bool((m.std > 0).all())
    ((9, 9), True, True)
    """
    start = time.perf_counter()
    xmin, xmax, ymin, ymax = check_bounds(bounds)
    if not (math.isfinite(spacing_m) and spacing_m > 0):
        raise InputError(f"spacing_m must be a positive finite number, got {spacing_m!r}")
    gx = np.linspace(xmin, xmax, max(2, int(np.ceil((xmax - xmin) / spacing_m)) + 1))
    gy = np.linspace(ymin, ymax, max(2, int(np.ceil((ymax - ymin) / spacing_m)) + 1))
    px, py = (v.ravel() for v in np.meshgrid(gx, gy))
    theta, m = fit.theta, fit.background.size
    h2 = det.height_m**2
    basis = fit.background.basis(px, py)
    grads = list(basis.T)
    dose = basis @ theta[:m]
    for j in range((theta.size - m) // 3):
        sx, sy, s = theta[m + 3 * j : m + 3 * j + 3]
        inv = 1.0 / ((px - sx) ** 2 + (py - sy) ** 2 + h2)
        dose += s * inv
        grads += [2.0 * s * (px - sx) * inv**2, 2.0 * s * (py - sy) * inv**2, inv]
    g = np.stack(grads, axis=1)
    var = np.einsum("pi,ij,pj->p", g, fit.cov, g)
    shape = (gy.size, gx.size)
    return DoseMap(gx, gy, dose.reshape(shape), np.sqrt(np.maximum(var, 0.0)).reshape(shape),
                   fit.status, time.perf_counter() - start)


def plot_dose_map(
    dmap: DoseMap,
    meas: Measurements | None = None,
    fit: SourceFit | None = None,
    *,
    ax: Any = None,
    log_scale: bool = True,
) -> Any:
    """Heat map of the dose rate with the route (from ``meas``) and the fitted sources on top.

    Needs matplotlib (the ``plot`` extra); returns the axes.
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 5))
    norm = LogNorm(vmin=max(float(dmap.dose.min()), 1e-3), vmax=float(dmap.dose.max())) \
        if log_scale else None
    mesh = ax.pcolormesh(dmap.x, dmap.y, dmap.dose, shading="auto", cmap="inferno", norm=norm)
    ax.figure.colorbar(mesh, ax=ax, label="dose rate at detector height (uSv/h)")
    if meas is not None and len(meas):
        ax.plot(np.append(meas.x0, meas.x1[-1]), np.append(meas.y0, meas.y1[-1]),
                color="cyan", lw=1.0, label="route")
    if fit is not None and fit.sources:
        ax.plot([s.x for s in fit.sources], [s.y for s in fit.sources], "w+", ms=10,
                label="fitted sources")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if meas is not None or fit is not None:
        ax.legend(loc="upper right", fontsize="small")
    return ax
