"""Counts per counting interval, tagged with where the detector was."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from radmap.errors import InputError

Bounds = tuple[float, float, float, float]

_FIELDS = ("t0", "t1", "x0", "y0", "x1", "y1")


@dataclass(frozen=True, eq=False)
class Measurements:
    """One row per counting interval; the detector moves in a straight line at constant speed.

    Parameters
    ----------
    t0, t1 : array_like
        Start and end time of each interval, seconds (``t1 > t0``).
    x0, y0, x1, y1 : array_like
        Detector position at the start and at the end, metres.
    counts : array_like of int
        Counts recorded in the interval (>= 0).

    Examples
    --------
    >>> m = Measurements(t0=[0, 1], t1=[1, 2], x0=[0, 0.05], y0=[0, 0], x1=[0.05, 0.1],
    ...                  y1=[0, 0], counts=[3, 0])
    >>> len(m), m.duration_s
    (2, 2.0)
    """

    t0: NDArray[np.float64]
    t1: NDArray[np.float64]
    x0: NDArray[np.float64]
    y0: NDArray[np.float64]
    x1: NDArray[np.float64]
    y1: NDArray[np.float64]
    counts: NDArray[np.int64]

    def __init__(
        self,
        t0: ArrayLike,
        t1: ArrayLike,
        x0: ArrayLike,
        y0: ArrayLike,
        x1: ArrayLike,
        y1: ArrayLike,
        counts: ArrayLike,
    ) -> None:
        values = dict(zip(_FIELDS, (t0, t1, x0, y0, x1, y1), strict=True))
        arrays = {k: np.array(v, dtype=float).reshape(-1) for k, v in values.items()}
        raw = np.asarray(counts)
        n = arrays["t0"].size
        for name, arr in [*arrays.items(), ("counts", raw.reshape(-1))]:
            if arr.size != n:
                raise InputError(f"{name} must have one value per interval ({n}), got {arr.size}")
        for name, arr in arrays.items():
            if not np.all(np.isfinite(arr)):
                raise InputError(f"{name} must be finite, got {arr[~np.isfinite(arr)][0]!r}")
        bad = arrays["t1"] <= arrays["t0"]
        if np.any(bad):
            i = int(np.argmax(bad))
            raise InputError(f"t1 must be > t0 in every interval, got t0={arrays['t0'][i]!r}, "
                             f"t1={arrays['t1'][i]!r} at row {i}")
        flat = raw.reshape(-1)
        if flat.size and (not np.all(np.isfinite(flat.astype(float)))
                          or np.any(flat.astype(float) != np.round(flat.astype(float)))):
            raise InputError(f"counts must be whole numbers, got {flat.tolist()[:5]}")
        c = flat.astype(np.int64)
        if np.any(c < 0):
            raise InputError(f"counts must be >= 0, got {int(c[c < 0][0])}")
        for name, arr in arrays.items():
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        c.setflags(write=False)
        object.__setattr__(self, "counts", c)

    def __len__(self) -> int:
        return int(self.t0.size)

    @property
    def duration_s(self) -> float:
        """Total counting time, seconds."""
        return float(np.sum(self.t1 - self.t0))

    @classmethod
    def from_track(
        cls, t: ArrayLike, x: ArrayLike, y: ArrayLike, cumulative_counts: ArrayLike
    ) -> Measurements:
        """Intervals between consecutive readings of a cumulative counter along a track.

        ``t, x, y`` are the reading times and the detector positions then (EKF poses, say), and
        ``cumulative_counts`` the counter's cumulative counts (``hwio.GeigerReading.counts``).

        Examples
        --------
        >>> m = Measurements.from_track([0, 1, 2], [0, 0.05, 0.1], [0, 0, 0], [10, 13, 13])
        >>> m.counts.tolist()
        [3, 0]
        """
        tt, xx, yy = (np.asarray(v, dtype=float).reshape(-1) for v in (t, x, y))
        cc = np.asarray(cumulative_counts).reshape(-1)
        if not tt.size == xx.size == yy.size == cc.size:
            raise InputError(
                f"t, x, y and cumulative_counts must have equal lengths, got "
                f"{tt.size}, {xx.size}, {yy.size}, {cc.size}"
            )
        return cls(tt[:-1], tt[1:], xx[:-1], yy[:-1], xx[1:], yy[1:], np.diff(cc))

    @classmethod
    def concat(cls, *parts: Measurements) -> Measurements:
        """The intervals of several surveys, one after the other (a first and a second pass).

        Examples
        --------
        >>> a = Measurements([0], [1], [0], [0], [0], [0], [2])
        >>> len(Measurements.concat(a, a))
        2
        """
        return cls(*(np.concatenate([getattr(p, f) for p in parts])
                     for f in (*_FIELDS, "counts")))

    def subset(self, rows: ArrayLike) -> Measurements:
        """The intervals selected by ``rows`` (indices or a boolean mask)."""
        idx = np.asarray(rows)
        t0, t1, x0, y0, x1, y1, c = (getattr(self, f)[idx] for f in (*_FIELDS, "counts"))
        return Measurements(t0, t1, x0, y0, x1, y1, c)

    def with_counts(self, counts: ArrayLike) -> Measurements:
        """The same intervals with other counts (for simulation)."""
        return Measurements(self.t0, self.t1, self.x0, self.y0, self.x1, self.y1, counts)

    def check_inside(self, bounds: Bounds) -> None:
        """Raise :class:`InputError` unless every position lies inside ``bounds``."""
        xmin, xmax, ymin, ymax = check_bounds(bounds)
        xs = np.concatenate([self.x0, self.x1])
        ys = np.concatenate([self.y0, self.y1])
        tol = 1e-9
        if xs.size and (xs.min() < xmin - tol or xs.max() > xmax + tol
                        or ys.min() < ymin - tol or ys.max() > ymax + tol):
            raise InputError(
                f"bounds must contain the measured path, got bounds={tuple(bounds)!r} and path "
                f"x in [{xs.min():.3g}, {xs.max():.3g}], y in [{ys.min():.3g}, {ys.max():.3g}]"
            )


def check_bounds(bounds: Bounds) -> Bounds:
    """Validated ``(xmin, xmax, ymin, ymax)``."""
    try:
        xmin, xmax, ymin, ymax = (float(v) for v in bounds)
    except (TypeError, ValueError) as err:
        raise InputError(f"bounds must be (xmin, xmax, ymin, ymax), got {bounds!r}") from err
    if not (np.isfinite([xmin, xmax, ymin, ymax]).all() and xmin < xmax and ymin < ymax):
        raise InputError(f"bounds must be finite with xmin < xmax and ymin < ymax, got {bounds!r}")
    return xmin, xmax, ymin, ymax
