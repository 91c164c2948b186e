"""Laser ground truth (thesis 3.4.3, 5.4.2): find the robot's 25 cm circle in a URG-04LX scan.

The URG-04LX (Table 3.2) sits at the origin and scans -30 to 210 degrees in steps of 360/1024
degrees, 20 mm to 5.6 m. Its accuracy is +-30 mm up to 1 m and +-3 % beyond; :func:`simulate_scan`
reads each bound as two standard deviations of Gaussian range noise (the spec gives bounds, not a
distribution).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from localize.errors import GeometryError, InvalidInputError

#: Diameter of the circle on top of the robot, metres (section 3.4.3).
ROBOT_CIRCLE_RADIUS_M = 0.125
URG_MIN_RANGE_M, URG_MAX_RANGE_M = 0.02, 5.6
URG_STEP_RAD = 2 * np.pi / 1024


def urg_angles(start_deg: float = -30.0, stop_deg: float = 210.0) -> NDArray[np.float64]:
    """Beam angles of the URG-04LX over the thesis's field of view, radians.

    Examples
    --------
    >>> len(urg_angles())
    683
    """
    start, stop = np.radians(start_deg), np.radians(stop_deg)
    return start + URG_STEP_RAD * np.arange(int(np.floor((stop - start) / URG_STEP_RAD)) + 1)


def urg_sigma(ranges: ArrayLike) -> NDArray[np.float64]:
    """Range noise standard deviation: half the Table 3.2 accuracy bound (15 mm, or 1.5 % > 1 m)."""
    r = np.asarray(ranges, dtype=float)
    return np.where(r <= 1.0, 0.015, 0.015 * r)


def _ray_circles(angles: NDArray[np.float64], circles: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance along each ray from the origin to the nearest circle it hits (inf when none)."""
    d = np.c_[np.cos(angles), np.sin(angles)]
    c, rad = circles[:, :2], circles[:, 2]
    proj = d @ c.T
    disc = proj**2 - np.sum(c**2, axis=1) + rad**2
    t = proj - np.sqrt(np.where(disc >= 0, disc, np.nan))
    t = np.where((disc >= 0) & (t > 0), t, np.inf)
    return np.min(t, axis=1)


def simulate_scan(
    center: ArrayLike,
    seed: int | np.random.Generator | None = None,
    radius: float = ROBOT_CIRCLE_RADIUS_M,
    clutter: ArrayLike | None = None,
    angles: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A simulated URG-04LX scan of the robot's circle among clutter.

    Parameters
    ----------
    center : array_like, shape (2,)
        Circle centre, metres.
    seed : int, Generator or None
    radius : float
    clutter : array_like, shape (k, 3), optional
        Other circular objects ``(x, y, r)`` (chair legs, people), metres.
    angles : array_like, optional
        Beam angles; default :func:`urg_angles`.

    Returns
    -------
    angles, ranges : ndarray
        Ranges in metres; NaN where the beam returns nothing within 20 mm - 5.6 m.

    Examples
    --------
    >>> a, r = simulate_scan([1.0, 1.0], seed=0)
    >>> int(np.sum(np.isfinite(r))) > 10
    True
    """
    rng = np.random.default_rng(seed)
    ang = urg_angles() if angles is None else np.asarray(angles, dtype=float)
    objects = [np.r_[np.asarray(center, dtype=float), radius]]
    if clutter is not None:
        objects.extend(np.atleast_2d(np.asarray(clutter, dtype=float)))
    true = _ray_circles(ang, np.asarray(objects))
    finite = np.isfinite(true)
    ranges = np.full_like(true, np.nan)
    ranges[finite] = true[finite] + rng.normal(0.0, urg_sigma(true[finite]))
    ranges[(ranges < URG_MIN_RANGE_M) | (ranges > URG_MAX_RANGE_M)] = np.nan
    return ang, ranges


@dataclass(frozen=True)
class CircleFit:
    """A fitted circle.

    Attributes
    ----------
    center : ndarray, shape (2,)
    radius : float
    rms : float
        Root-mean-square geometric residual of the points used, metres.
    n_points : int
        Points the final fit used (inliers).
    """

    center: NDArray[np.float64]
    radius: float
    rms: float
    n_points: int


def _algebraic(p: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """Kasa fit: least squares on x^2 + y^2 + D x + E y + F = 0 (centred for conditioning)."""
    m = p.mean(axis=0)
    q = p - m
    A = np.c_[q, np.ones(len(q))]
    sol = np.linalg.lstsq(A, -np.sum(q**2, axis=1), rcond=None)[0]
    c = -sol[:2] / 2
    return c + m, float(np.sqrt(max(c @ c - sol[2], 0.0)))


def _geometric(
    p: NDArray[np.float64], c: NDArray[np.float64], r: float, fixed_radius: bool
) -> tuple[NDArray[np.float64], float, float]:
    """Gauss-Newton on sum (|p - c| - r)^2 over the centre (and radius unless fixed).

    By hand, not scipy.optimize.least_squares: LM takes 1.5-2x as long on the same arcs and
    starts (`python -m benchmarks localize`, solver table), and find_circle runs it on every scan.
    """
    for _ in range(50):
        d = p - c
        dist = np.maximum(np.linalg.norm(d, axis=1), 1e-12)
        res = dist - r
        J = -d / dist[:, None]
        if not fixed_radius:
            J = np.c_[J, -np.ones(len(p))]
        step = np.linalg.lstsq(J, -res, rcond=None)[0]
        c = c + step[:2]
        if not fixed_radius:
            r = r + step[2]
        if np.linalg.norm(step) < 1e-10:
            break
    res = np.linalg.norm(p - c, axis=1) - r
    return c, float(r), float(np.sqrt(np.mean(res**2)))


def fit_circle(points: ArrayLike, radius: float | None = None) -> CircleFit:
    """Fit a circle to 2-D points: algebraic (Kasa) fit refined by geometric least squares.

    Parameters
    ----------
    points : array_like, shape (k, 2)
    radius : float, optional
        Known radius; then only the centre is refined, which is far better on short arcs.

    Examples
    --------
    >>> t = np.linspace(0, 2, 20)
    >>> fit = fit_circle(np.c_[1 + 0.5 * np.cos(t), 2 + 0.5 * np.sin(t)])
    >>> fit.center.round(6), round(fit.radius, 6)
    (array([1., 2.]), 0.5)
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or not np.all(np.isfinite(p)):
        raise InvalidInputError(f"points must be a finite (k, 2) array, got shape {p.shape}")
    if len(p) < 3:
        raise GeometryError(f"a circle fit needs at least 3 points, got {len(p)}")
    c, r = _algebraic(p)
    if radius is not None:
        c, r, rms = _geometric(p, c, radius, fixed_radius=True)
    else:
        c, r, rms = _geometric(p, c, r, fixed_radius=False)
    return CircleFit(c, r, rms, len(p))


def find_circle(
    angles: ArrayLike,
    ranges: ArrayLike,
    roi: tuple[float, float, float, float],
    radius: float = ROBOT_CIRCLE_RADIUS_M,
    tolerance: float | None = None,
    iterations: int = 200,
    seed: int | np.random.Generator | None = None,
) -> CircleFit:
    """Find the robot's circle in a laser scan within a region of interest (Figure 5.16).

    Points outside ``roi`` are ignored; inside it, RANSAC over 3-point circles with the known
    radius rejects clutter, then the inliers get the algebraic-plus-geometric fit with the radius
    fixed. A candidate counts only if it looks like the circle seen from the laser: its centre
    lies beyond its points and its points span at least half the bearing the circle subtends (a
    small object, such as a chair leg near the laser, fits any circle within tolerance but spans
    too little). A near-side arc puts the centre beyond the points, so a second start there guards
    against a flat arc fooling the algebraic fit; the lower-residual result is kept.

    Parameters
    ----------
    angles, ranges : array_like, shape (k,)
        A scan (radians, metres; NaN for no return), laser at the origin.
    roi : (x_min, x_max, y_min, y_max)
        Region of interest, metres.
    radius : float
        The circle's radius.
    tolerance : float, optional
        Largest geometric residual of an inlier, metres; default three standard deviations of
        the URG-04LX range noise at the point's range (:func:`urg_sigma`).
    iterations : int
        RANSAC samples.
    seed : int, Generator or None

    Raises
    ------
    GeometryError
        Fewer than 3 returns in the region, or no circle of that radius among them.

    Examples
    --------
    >>> a, r = simulate_scan([1.5, 1.0], seed=1, clutter=[[1.0, 1.8, 0.02]])
    >>> fit = find_circle(a, r, roi=(0.0, 4.0, 0.0, 4.0), seed=1)
    >>> bool(np.linalg.norm(fit.center - [1.5, 1.0]) < 0.03)
    True
    """
    a = np.asarray(angles, dtype=float)
    r = np.asarray(ranges, dtype=float)
    if a.shape != r.shape or a.ndim != 1:
        raise InvalidInputError(
            f"angles and ranges must be 1-D of equal length, got {a.shape}, {r.shape}"
        )
    x0, x1, y0, y1 = roi
    if not (x0 < x1 and y0 < y1):
        raise InvalidInputError(f"roi must be (x_min, x_max, y_min, y_max), min < max, got {roi}")
    ok = np.isfinite(r)
    p = np.c_[r[ok] * np.cos(a[ok]), r[ok] * np.sin(a[ok])]
    p = p[(p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)]
    if len(p) < 3:
        raise GeometryError(f"the region of interest holds {len(p)} laser returns, need >= 3")
    rng_p = np.linalg.norm(p, axis=1)
    tol = 3 * urg_sigma(rng_p) if tolerance is None else np.full(len(p), float(tolerance))
    inliers = _ransac(p, radius, tol, iterations, np.random.default_rng(seed))
    if inliers.sum() < 3:
        raise GeometryError(f"no circle of radius {radius} m found among {len(p)} returns")
    q = p[inliers]
    centroid = q.mean(axis=0)
    beyond = centroid + (2 / np.pi) * radius * centroid / np.linalg.norm(centroid)
    fits = [_geometric(q, c0, radius, True) for c0 in (_algebraic(q)[0], beyond)]
    c, _, rms = min(fits, key=lambda f: f[2])
    return CircleFit(c, radius, rms, len(q))


def _ransac(
    p: NDArray[np.float64],
    radius: float,
    tol: NDArray[np.float64],
    iterations: int,
    rng: np.random.Generator,
) -> NDArray[np.bool_]:
    best = np.zeros(len(p), dtype=bool)
    for _ in range(iterations):
        c, r = _algebraic(p[rng.choice(len(p), 3, replace=False)])
        if not abs(r - radius) < 0.5 * radius:
            continue
        inl = np.abs(np.linalg.norm(p - c, axis=1) - radius) < tol
        if inl.sum() > best.sum() and _seen_from_laser(p[inl], c, radius):
            best = inl
    return best


def _seen_from_laser(q: NDArray[np.float64], c: NDArray[np.float64], radius: float) -> bool:
    """The points are the near side of the circle: centre beyond them, bearing span at least
    half of what the circle subtends from the origin."""
    dist = float(np.hypot(*c))
    if len(q) < 3 or dist <= radius or dist <= np.median(np.linalg.norm(q, axis=1)):
        return False
    bearing = np.arctan2(q[:, 1], q[:, 0]) - np.arctan2(c[1], c[0])
    bearing = np.pi - np.mod(np.pi - bearing, 2 * np.pi)
    return bool(np.ptp(bearing) >= np.arcsin(radius / dist))
