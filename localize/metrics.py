"""Error metrics: the thesis tracking error (eq. 5.1), RMSE, NEES and NIS with chi-square bands."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from localize.errors import InvalidInputError


def _points(name: str, value: ArrayLike, min_rows: int = 1) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < min_rows:
        raise InvalidInputError(
            f"{name} must be a (k, 2) array with k >= {min_rows}, got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be finite, got a NaN or infinite value")
    return arr


def point_to_polyline_sq(points: ArrayLike, polyline: ArrayLike) -> NDArray[np.float64]:
    """Squared distance from each point to the nearest point of a polyline.

    Parameters
    ----------
    points : array_like, shape (k, 2)
    polyline : array_like, shape (m, 2)
        Vertices in driving order; a single vertex is a point.

    Returns
    -------
    ndarray, shape (k,)

    Examples
    --------
    >>> point_to_polyline_sq([[0.5, 1.0]], [[0, 0], [1, 0]])
    array([1.])
    """
    return _polyline_sq(_points("points", points), _points("polyline", polyline))


def _polyline_sq(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    if len(q) == 1:
        return np.sum((p - q[0]) ** 2, axis=1)
    a, b = q[:-1], q[1:]
    ab = b - a
    len2 = np.sum(ab**2, axis=1)
    # Project every point on every segment, clamp to the segment, keep the nearest.
    ap = p[:, None, :] - a[None, :, :]
    safe = np.where(len2 > 0, len2, 1.0)
    s = np.clip(np.sum(ap * ab[None], axis=2) / safe, 0.0, 1.0)
    s = np.where(len2 > 0, s, 0.0)
    d = ap - s[:, :, None] * ab[None]
    return np.min(np.sum(d**2, axis=2), axis=1)


def path_error(reference: ArrayLike, driven: ArrayLike) -> float:
    """Thesis tracking error, eq. 5.1.

    The sum over the reference samples of the squared distance to the nearest point of the driven
    path. The driven path is treated as a polyline (point-to-segment distance), so the figure does
    not depend on how densely the robot's poses were logged; with the thesis's dense logging the
    two readings agree closely.

    Parameters
    ----------
    reference : array_like, shape (k, 2)
        Reference samples (the 240 spline samples in the thesis), metres.
    driven : array_like, shape (m, 2)
        Positions the robot drove through, in order, metres.

    Returns
    -------
    float
        Sum of squared distances, m^2.

    Examples
    --------
    >>> path_error([[0.0, 1.0], [2.0, 1.0]], [[0.0, 0.0], [2.0, 0.0]])
    2.0
    """
    ref = _points("reference", reference)
    drv = _points("driven", driven)
    return float(np.sum(_polyline_sq(ref, drv)))
