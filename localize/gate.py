"""The median-based gate of thesis Figure 4.1: drop UWB fixes far from the median of recent ones."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numpy.typing import ArrayLike

from localize.errors import InvalidInputError


class MedianGate:
    """Sliding-median outlier gate for UWB fixes (section 4.1.1, Figure 4.1).

    Every fix enters the window, accepted or not, so the gate follows the robot even after a run of
    rejections (the median, not the fix, sets the gate's centre). A fix is accepted when it lies
    within ``threshold`` metres of the per-axis median of the window, including itself. Until
    ``min_fill`` fixes are in the window every fix is accepted.

    Parameters
    ----------
    window : int
        Number of recent fixes the median is taken over (>= 1).
    threshold : float
        Largest accepted distance from the median, metres.
    min_fill : int or None
        Fixes needed before the gate closes; default ``window // 2 + 1``, a majority.

    Examples
    --------
    >>> gate = MedianGate(window=5, threshold=0.3)
    >>> [gate(p) for p in [(1, 1), (1.02, 1), (1.01, 0.99), (3.0, 1.0), (1.03, 1.01)]]
    [True, True, True, False, True]
    """

    def __init__(self, window: int = 5, threshold: float = 0.3, min_fill: int | None = None):
        if not isinstance(window, int) or window < 1:
            raise InvalidInputError(f"window must be an integer >= 1, got {window!r}")
        if not (math.isfinite(threshold) and threshold > 0):
            raise InvalidInputError(f"threshold must be a positive number, got {threshold!r}")
        fill = window // 2 + 1 if min_fill is None else min_fill
        if not isinstance(fill, int) or not 1 <= fill <= window:
            raise InvalidInputError(f"min_fill must be an integer in [1, window], got {min_fill!r}")
        self.window, self.threshold, self.min_fill = window, threshold, fill
        self._fixes: deque[tuple[float, float]] = deque(maxlen=window)
        self.median: tuple[float, float] | None = None

    def __call__(self, fix: ArrayLike) -> bool:
        """Add a fix ``(x, y)`` to the window; True when it passes the gate."""
        x, y = np.asarray(fix, dtype=float)
        if not (math.isfinite(x) and math.isfinite(y)):
            raise InvalidInputError(f"fix must be finite, got {fix!r}")
        self._fixes.append((float(x), float(y)))
        mx, my = np.median(np.asarray(self._fixes), axis=0)
        self.median = (float(mx), float(my))
        if len(self._fixes) < self.min_fill:
            return True
        return math.hypot(x - mx, y - my) <= self.threshold

    def reset(self) -> None:
        """Forget the window."""
        self._fixes.clear()
        self.median = None
