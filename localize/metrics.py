"""Error metrics: the thesis tracking error (eq. 5.1), RMSE, NEES and NIS with chi-square bands."""

from __future__ import annotations

from dataclasses import dataclass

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


def _paired_points(
    name_a: str, a: ArrayLike, name_b: str, b: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Two (k, 2) arrays of the same k: positions compared row by row."""
    pa, pb = _points(name_a, a), _points(name_b, b)
    if pa.shape != pb.shape:
        raise InvalidInputError(
            f"{name_a} and {name_b} must have equal shapes, got {pa.shape}, {pb.shape}"
        )
    return pa, pb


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
    # Chunk the points so the (points x segments) work arrays stay a few MB on long drives.
    chunk = max(1, 2**20 // max(len(q), 1))
    blocks = [_polyline_sq_block(p[i : i + chunk], q) for i in range(0, len(p), chunk)]
    return np.concatenate(blocks)


def _polyline_sq_block(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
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


def rmse(estimate: ArrayLike, truth: ArrayLike) -> float:
    """Root-mean-square position error between two (k, 2) position sequences, metres.

    Examples
    --------
    >>> rmse([[0, 0], [3, 4]], [[0, 0], [0, 0]])
    3.5355339059327378
    """
    e, t = _paired_points("estimate", estimate, "truth", truth)
    return float(np.sqrt(np.mean(np.sum((e - t) ** 2, axis=1))))


def _quadratic(err: NDArray[np.float64], cov: NDArray[np.float64]) -> NDArray[np.float64]:
    if err.ndim != 2 or cov.shape != (*err.shape, err.shape[1]):
        raise InvalidInputError(
            f"errors must be (k, n) and covariances (k, n, n), got {err.shape}, {cov.shape}"
        )
    return np.einsum("ki,ki->k", err, np.linalg.solve(cov, err[..., None])[..., 0])


def nees(
    estimate: ArrayLike, truth: ArrayLike, covariance: ArrayLike, angle_index: int | None = 2
) -> NDArray[np.float64]:
    """Normalised estimation error squared per step: ``e^T P^-1 e`` with ``e = estimate - truth``.

    Parameters
    ----------
    estimate, truth : array_like, shape (k, n)
    covariance : array_like, shape (k, n, n)
    angle_index : int or None
        Component whose error is wrapped to (-pi, pi] (the heading); None for none.

    Examples
    --------
    >>> nees([[1.0, 0.0]], [[0.0, 0.0]], [np.eye(2) * 0.25], angle_index=None)
    array([4.])
    """
    err = np.atleast_2d(np.asarray(estimate, dtype=float) - np.asarray(truth, dtype=float))
    if angle_index is not None:
        err[:, angle_index] = np.pi - np.mod(np.pi - err[:, angle_index], 2 * np.pi)
    return _quadratic(err, np.asarray(covariance, dtype=float))


def nis(innovation: ArrayLike, innovation_cov: ArrayLike) -> NDArray[np.float64]:
    """Normalised innovation squared per step: ``y^T S^-1 y``.

    Examples
    --------
    >>> nis([[0.2, 0.0]], [np.eye(2) * 0.01])
    array([4.])
    """
    y = np.atleast_2d(np.asarray(innovation, dtype=float))
    return _quadratic(y, np.asarray(innovation_cov, dtype=float))


def chi2_band(dof: int, n_runs: int = 1, probability: float = 0.95) -> tuple[float, float]:
    """Two-sided band for the mean of ``n_runs`` independent chi-square(dof) values (NEES, NIS).

    The sum of ``n_runs`` such values is chi-square with ``n_runs * dof`` degrees of freedom, so the
    mean lies in the returned band with the given probability when the filter is consistent.

    Examples
    --------
    >>> [round(b, 3) for b in chi2_band(3, n_runs=50)]
    [2.36, 3.716]
    """
    from scipy.stats import chi2

    if dof < 1 or n_runs < 1 or not 0 < probability < 1:
        raise InvalidInputError(
            f"need dof >= 1, n_runs >= 1, 0 < probability < 1; got {dof}, {n_runs}, {probability}"
        )
    tail = (1 - probability) / 2
    k = dof * n_runs
    return float(chi2.ppf(tail, k) / n_runs), float(chi2.ppf(1 - tail, k) / n_runs)


def calibrate_uwb_bias(fixes: ArrayLike, truth: ArrayLike) -> tuple[float, float]:
    """Mean error of UWB fixes against ground truth (laser), as eq. 3.8-3.9 were obtained.

    The median per axis, so outliers among the fixes do not move it. Pass it as
    ``EkfConfig(uwb_bias=...)``; :func:`calibrate_uwb` also gives its uncertainty.

    Examples
    --------
    >>> bx, by = calibrate_uwb_bias([[1.1, 2.0], [2.1, 3.0], [9.0, 9.0]], [[1, 2], [2, 3], [3, 4]])
    >>> round(bx, 9), round(by, 9)
    (0.1, 0.0)
    """
    f, t = _paired_points("fixes", fixes, "truth", truth)
    bx, by = np.median(f - t, axis=0)
    return float(bx), float(by)


REJECT_SIGMAS = 3.5
"""Fixes farther than this many robust standard deviations (1.4826 MAD) from the median error, on
either axis, are outliers to :func:`calibrate_uwb`."""


@dataclass(frozen=True)
class UwbCalibration:
    """What :func:`calibrate_uwb` measured.

    Attributes
    ----------
    bias : (float, float)
        Mean error of a fix (fix minus truth), metres.
    bias_cov : ndarray, shape (2, 2)
        Covariance of that estimate, m^2 (the fixes' covariance over their number).
    noise_cov : ndarray, shape (2, 2)
        Covariance of one fix about the mean error, m^2: the EKF's ``uwb_R``.
    used, rejected : int
        Fixes averaged and fixes dropped as outliers.
    """

    bias: tuple[float, float]
    bias_cov: NDArray[np.float64]
    noise_cov: NDArray[np.float64]
    used: int
    rejected: int


def calibrate_uwb(fixes: ArrayLike, truth: ArrayLike) -> UwbCalibration:
    """Mean error and noise of UWB fixes against known positions, robust to outliers.

    The truth is a known pose (the robot standing at its start) or the laser's; fixes whose error
    lies more than :data:`REJECT_SIGMAS` robust standard deviations from the median error are
    dropped, the rest averaged (a mean: about 1.6 times as efficient as the median on Gaussian
    noise), so the bias comes with a covariance an EKF can carry.

    Raises
    ------
    InvalidInputError
        Fewer than 3 fixes left after the outliers.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> fixes = np.array([1.0, 2.0]) + [0.05, -0.02] + rng.normal(0, 0.03, (200, 2))
    >>> fixes[:5] += 2.0                                    # five outliers
    >>> cal = calibrate_uwb(fixes, np.tile([1.0, 2.0], (200, 1)))
    >>> np.round(cal.bias, 2).tolist(), cal.rejected, bool(cal.bias_cov[0, 0] < 1e-5)
    ([0.05, -0.02], 6, True)

    (The five outliers and one fix of the 200 Gaussian ones beyond 3.5 sigmas.)
    """
    f, t = _paired_points("fixes", fixes, "truth", truth)
    err = f - t
    median = np.median(err, axis=0)
    scale = np.maximum(1.4826 * np.median(np.abs(err - median), axis=0), 1e-4)
    keep = np.all(np.abs(err - median) <= REJECT_SIGMAS * scale, axis=1)
    inliers = err[keep]
    if len(inliers) < 3:
        raise InvalidInputError(
            f"fixes must hold at least 3 fixes that are not outliers, got {len(inliers)}"
        )
    noise = np.atleast_2d(np.cov(inliers.T))
    return UwbCalibration(
        bias=(float(inliers[:, 0].mean()), float(inliers[:, 1].mean())),
        bias_cov=noise / len(inliers),
        noise_cov=noise,
        used=len(inliers),
        rejected=int((~keep).sum()),
    )
