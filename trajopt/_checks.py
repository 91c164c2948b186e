"""Input checks shared by the trajopt modules; each raises with the argument, rule and value."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import InvalidLimitsError, InvalidWaypointsError


def as_waypoints(waypoints: ArrayLike, name: str = "waypoints") -> NDArray[np.float64]:
    """Return ``waypoints`` as a (k, 2) float array with k >= 2, finite, no repeated neighbours."""
    try:
        arr = np.array(waypoints, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidWaypointsError(f"{name} must be a (k, 2) array of numbers: {exc}") from exc
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InvalidWaypointsError(f"{name} must have shape (k, 2), got {arr.shape}")
    if len(arr) < 2:
        raise InvalidWaypointsError(f"{name} needs at least 2 points, got {len(arr)}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[0])
        raise InvalidWaypointsError(f"{name} must be finite; point {bad} is {arr[bad].tolist()}")
    steps = np.hypot(*np.diff(arr, axis=0).T)
    if np.any(steps == 0.0):
        bad = int(np.flatnonzero(steps == 0.0)[0])
        raise InvalidWaypointsError(
            f"{name} must not repeat consecutive points; points {bad} and {bad + 1} are both "
            f"{arr[bad].tolist()}"
        )
    return arr


def positive(value: float, name: str, allow_zero: bool = False) -> float:
    """Return ``value`` as float if it is finite and > 0 (or >= 0 with ``allow_zero``)."""
    try:
        val = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidLimitsError(f"{name} must be a number, got {value!r}") from exc
    ok = val >= 0.0 if allow_zero else val > 0.0
    if not ok or not math.isfinite(val):
        rule = ">= 0" if allow_zero else "> 0"
        raise InvalidLimitsError(f"{name} must be finite and {rule}, got {value!r}")
    return val
