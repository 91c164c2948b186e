"""The room's background dose rate: a constant, or a non-negative bilinear spline over the bounds.

Concrete, granite and the room next door make real backgrounds uneven. The background is
``b(x, y) = sum_k c_k h_k(x, y)`` with ``h_k`` the bilinear hat functions on a lattice of knots
over the bounds (one knot per axis: the constant). The hats are non-negative and sum to one, so
the background is non-negative wherever every coefficient is (a box constraint the fit can keep)
and a constant ``b`` is ``c_k = b``. The knot lattices 1, 2, 3, 5, 9 per axis are nested (each
holds the knots of the one before), so every level holds the field of the level before exactly:
the model-order test compares nested models (:mod:`radmap.order`). Knots are never closer than
:data:`MIN_KNOT_SPACING_M`: the background is a field over metres, a sharper feature is a source.

Examples
--------
>>> bg = Background.constant((0.0, 4.0, 0.0, 3.0))
>>> bg.size, bg.finer().size, bg.finer().finer().size
(1, 4, 9)
>>> fine = bg.finer()
>>> coef = fine.embed(bg, np.array([0.1]))
>>> [round(float(v), 3) for v in fine.values(coef, [0.0, 2.0], [1.0, 3.0])]
[0.1, 0.1]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from radmap.measurements import Bounds
from radmap.model import FloatArray

#: Knots per axis of the nested levels.
KNOT_LEVELS = (1, 2, 3, 5, 9)

#: Least distance between two knots of an axis, metres.
MIN_KNOT_SPACING_M = 1.0


def _axis_knots(lo: float, hi: float, level: int) -> int:
    """Knots along an axis ``hi - lo`` long at ``level``, no closer than the least spacing."""
    length = hi - lo
    allowed = [n for n in KNOT_LEVELS[:level + 1]
               if n == 1 or length / (n - 1) >= MIN_KNOT_SPACING_M]
    return allowed[-1]


def _hats(u: FloatArray, lo: float, hi: float, n: int) -> FloatArray:
    """Piecewise-linear hat functions of ``n`` knots over ``[lo, hi]`` at ``u`` (points x n);
    constant beyond the ends."""
    if n == 1:
        return np.ones((u.size, 1))
    knots = np.linspace(lo, hi, n)
    pos = np.clip((u - lo) / (knots[1] - knots[0]), 0.0, n - 1.0)
    return np.maximum(0.0, 1.0 - np.abs(pos[:, None] - np.arange(n)[None, :]))


@dataclass(frozen=True)
class Background:
    """A background model: the bilinear hats of ``nx`` x ``ny`` knots over ``bounds``.

    ``level`` indexes :data:`KNOT_LEVELS`; coefficients are ordered x fastest.
    """

    bounds: Bounds
    level: int
    nx: int
    ny: int

    @classmethod
    def constant(cls, bounds: Bounds) -> Background:
        """The one-number background."""
        return cls(bounds, 0, 1, 1)

    @property
    def size(self) -> int:
        """Number of coefficients."""
        return self.nx * self.ny

    @property
    def name(self) -> str:
        """``"constant"`` or ``"bilinear NX x NY"``, for reports."""
        return "constant" if self.size == 1 else f"bilinear spline {self.nx} x {self.ny}"

    def finer(self) -> Background | None:
        """The next level with more knots, or None when the room allows no finer one."""
        xmin, xmax, ymin, ymax = self.bounds
        for level in range(self.level + 1, len(KNOT_LEVELS)):
            nx, ny = _axis_knots(xmin, xmax, level), _axis_knots(ymin, ymax, level)
            if nx * ny > self.size:
                return Background(self.bounds, level, nx, ny)
        return None

    def basis(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """The hat functions at the points (points x coefficients)."""
        xmin, xmax, ymin, ymax = self.bounds
        hx = _hats(np.asarray(x, dtype=float).ravel(), xmin, xmax, self.nx)
        hy = _hats(np.asarray(y, dtype=float).ravel(), ymin, ymax, self.ny)
        return (hy[:, :, None] * hx[:, None, :]).reshape(hx.shape[0], -1)

    def values(self, coef: FloatArray, x: ArrayLike, y: ArrayLike) -> FloatArray:
        """The background dose rate (uSv/h) at the points."""
        return self.basis(x, y) @ np.asarray(coef, dtype=float)

    def knots(self) -> tuple[FloatArray, FloatArray]:
        """The knots' x and y, in the coefficients' order."""
        xmin, xmax, ymin, ymax = self.bounds
        gx = np.linspace(xmin, xmax, self.nx) if self.nx > 1 else np.array([(xmin + xmax) / 2])
        gy = np.linspace(ymin, ymax, self.ny) if self.ny > 1 else np.array([(ymin + ymax) / 2])
        kx, ky = np.meshgrid(gx, gy)
        return kx.ravel(), ky.ravel()

    def embed(self, coarser: Background, coef: FloatArray) -> FloatArray:
        """The coefficients of this model that give ``coarser``'s field ``coef`` (exact: the
        levels are nested)."""
        return coarser.values(coef, *self.knots())


@dataclass(frozen=True)
class BackgroundMap:
    """A background dose rate given on a grid, bilinear between its points and constant beyond
    its edges: the simulated truth of an uneven background (a scenario's ``background_map``).

    Parameters
    ----------
    x, y : sequence of float
        The grid's coordinates, metres, each strictly increasing (at least 2).
    usv_h : sequence of sequences of float
        Dose rates (uSv/h, >= 0), one row per ``y``, one column per ``x``.

    Examples
    --------
    >>> step = BackgroundMap((0.0, 1.99, 2.01, 4.0), (0.0, 3.0), ((0.1, 0.1, 0.16, 0.16),) * 2)
    >>> [round(float(v), 3) for v in step([1.0, 3.0, 9.0], [1.0, 1.0, 1.0])]
    [0.1, 0.16, 0.16]
    """

    x: tuple[float, ...]
    y: tuple[float, ...]
    usv_h: tuple[tuple[float, ...], ...]

    def __post_init__(self) -> None:
        from radmap.errors import InputError

        for name, axis in (("x", self.x), ("y", self.y)):
            a = np.asarray(axis, dtype=float)
            if a.ndim != 1 or a.size < 2 or not np.all(np.isfinite(a)) or np.any(np.diff(a) <= 0):
                raise InputError(f"background map {name} must be at least 2 finite, strictly "
                                 f"increasing numbers, got {axis!r}")
        grid = np.asarray(self.usv_h, dtype=float)
        if grid.shape != (len(self.y), len(self.x)):
            raise InputError(f"background map usv_h must have {len(self.y)} rows of "
                             f"{len(self.x)} values (rows along y), got shape {grid.shape}")
        if not (np.all(np.isfinite(grid)) and np.all(grid >= 0)):
            raise InputError("background map usv_h must be finite and >= 0")

    def __call__(self, x: ArrayLike, y: ArrayLike) -> FloatArray:
        gx, gy = np.asarray(self.x), np.asarray(self.y)
        grid = np.asarray(self.usv_h)
        px = np.clip(np.asarray(x, dtype=float), gx[0], gx[-1])
        py = np.clip(np.asarray(y, dtype=float), gy[0], gy[-1])
        i = np.clip(np.searchsorted(gx, px) - 1, 0, gx.size - 2)
        j = np.clip(np.searchsorted(gy, py) - 1, 0, gy.size - 2)
        u = (px - gx[i]) / (gx[i + 1] - gx[i])
        v = (py - gy[j]) / (gy[j + 1] - gy[j])
        return np.asarray((1 - v) * ((1 - u) * grid[j, i] + u * grid[j, i + 1])
                          + v * ((1 - u) * grid[j + 1, i] + u * grid[j + 1, i + 1]))
