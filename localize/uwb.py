"""UWB at the range level: the thesis anchor layout and multilateration of a tag from ranges."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from localize.errors import GeometryError, InvalidInputError

#: Pozyx anchors of the real test room, Table 5.11: id -> (x, y) in metres.
THESIS_ANCHORS: dict[int, tuple[float, float]] = {
    0x6817: (-0.5, 0.3),
    0x683F: (4.0, 0.0),
    0x6837: (0.0, 4.3),
    0x6830: (4.0, 4.0),
}


def thesis_anchor_array() -> NDArray[np.float64]:
    """The Table 5.11 anchors as a (4, 2) array, in the order of ``THESIS_ANCHORS``."""
    return np.array(list(THESIS_ANCHORS.values()))


@dataclass(frozen=True)
class Multilateration:
    """A position solved from anchor ranges.

    Attributes
    ----------
    position : ndarray, shape (2,)
    covariance : ndarray, shape (2, 2)
        ``sigma^2 (J^T J)^-1`` at the solution: the Gauss-Newton (Cramer-Rao) covariance.
    residuals : ndarray, shape (k,)
        Measured minus solved ranges, metres.
    iterations : int
    converged : bool
    """

    position: NDArray[np.float64]
    covariance: NDArray[np.float64]
    residuals: NDArray[np.float64]
    iterations: int
    converged: bool


def _check(
    anchors: ArrayLike, ranges: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    a = np.asarray(anchors, dtype=float)
    r = np.asarray(ranges, dtype=float)
    if a.ndim != 2 or a.shape[1] != 2:
        raise InvalidInputError(f"anchors must be a (k, 2) array, got shape {a.shape}")
    if r.shape != (len(a),):
        raise InvalidInputError(f"ranges must have shape ({len(a)},) like anchors, got {r.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(r))) or np.any(r < 0):
        raise InvalidInputError("anchors and ranges must be finite and ranges >= 0")
    if len(a) < 3:
        raise GeometryError(f"multilateration in 2-D needs at least 3 anchors, got {len(a)}")
    spread = np.linalg.svd(a - a.mean(axis=0), compute_uv=False)
    if spread[1] <= 1e-6 * max(spread[0], 1e-12):
        raise GeometryError(
            "anchors are collinear: the position is ambiguous (mirror images across their line)"
        )
    return a, r


def _linear_guess(a: NDArray[np.float64], r: NDArray[np.float64]) -> NDArray[np.float64]:
    """Closed-form start: subtracting the mean of the equations |p - a_i|^2 = r_i^2 removes |p|^2,
    leaving 2 (a_i - c) . p = |a_i|^2 - mean |a|^2 - (r_i^2 - mean r^2), linear in p."""
    sq = np.sum(a**2, axis=1)
    A = 2.0 * (a - a.mean(axis=0))
    b = sq - sq.mean() - (r**2 - np.mean(r**2))
    return np.linalg.lstsq(A, b, rcond=None)[0]


def multilaterate(
    anchors: ArrayLike,
    ranges: ArrayLike,
    sigma: float = 0.05,
    x0: ArrayLike | None = None,
    max_iter: int = 20,
    tol: float = 1e-10,
) -> Multilateration:
    """Position of a tag from its ranges to three or more anchors (Gauss-Newton least squares).

    Parameters
    ----------
    anchors : array_like, shape (k, 2)
        Anchor positions (``thesis_anchor_array()`` for the Table 5.11 room), metres.
    ranges : array_like, shape (k,)
        Measured distances, metres.
    sigma : float
        Range standard deviation, metres; scales the covariance.
    x0 : array_like, shape (2,), optional
        Start point; default the linear least-squares solution.
    max_iter, tol : int, float
        Gauss-Newton iteration limit and step-size tolerance (metres).

    Returns
    -------
    Multilateration

    Raises
    ------
    GeometryError
        Fewer than 3 anchors, or all anchors on one line.

    Examples
    --------
    >>> anchors = thesis_anchor_array()
    >>> ranges = np.linalg.norm(anchors - [1.0, 2.0], axis=1)
    >>> multilaterate(anchors, ranges).position.round(6)
    array([1., 2.])
    """
    a, r = _check(anchors, ranges)
    if not sigma > 0:
        raise InvalidInputError(f"sigma must be > 0, got {sigma!r}")
    p = _linear_guess(a, r) if x0 is None else np.array(x0, dtype=float)
    iterations, converged = 0, False
    # Gauss-Newton by hand, not scipy.optimize.least_squares: on the same residuals and starts
    # LM takes 1.4-3x as long per solve (`python -m benchmarks localize`, solver table), and the
    # localize suite runs hundreds of thousands of these.
    while iterations < max_iter and not converged:
        h, J = _ranges_jacobian(p, a)
        step = np.linalg.lstsq(J, r - h, rcond=None)[0]
        p = p + step
        iterations += 1
        converged = bool(np.linalg.norm(step) < tol)
    h, J = _ranges_jacobian(p, a)
    # numpy's stubs type inv() as floating[Any]; the result is float64 like J.
    cov = np.asarray(sigma**2 * np.linalg.inv(J.T @ J), dtype=np.float64)
    return Multilateration(p, cov, r - h, iterations, converged)


def _ranges_jacobian(
    p: NDArray[np.float64], a: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    d = p - a
    h = np.linalg.norm(d, axis=1)
    return h, d / np.maximum(h, 1e-12)[:, None]
