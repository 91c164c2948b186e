"""Corridor smoothing of a path as a quadratic program, solved with OSQP.

Given ``N`` reference points ``r_i`` and a box ``[x_lo, x_hi, y_lo, y_hi]`` for each, find points
``p_i`` that minimise

    sum_i |p_{i+1} - 2 p_i + p_{i-1}|^2 / h^4  +  weight * sum_i |p_i - r_i|^2

(squared curvature of a uniformly sampled curve, plus a pull to the reference) with every ``p_i``
inside its box. ``x`` and ``y`` decouple, so the Hessian is block-diagonal and banded and the
constraint matrix is the identity. :class:`CorridorSmoother` builds the OSQP problem once for a
given ``N`` and only updates the reference and the boxes on each solve;
:func:`smooth_path_cvxpy` states the same problem in cvxpy, for readability and to measure
cvxpy's modelling overhead against the direct call.

:func:`corridor_points` turns a grid route into such a problem: the route densified to about
``ds`` spacing, each point boxed by the two free cells its segment joins, each waypoint boxed to
within ``tolerance`` of itself (a square of half-side ``tolerance / sqrt(2)``), the two ends fixed.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt._checks import as_waypoints, positive
from trajopt.corridor import GridLike, segment_boxes
from trajopt.errors import InfeasibleError, InvalidWaypointsError
from trajopt.path import Path

FloatArray = NDArray[np.float64]
logger = logging.getLogger(__name__)

_OSQP_SETTINGS = {"eps_abs": 1e-6, "eps_rel": 1e-6, "max_iter": 20000}


@dataclass(frozen=True)
class CorridorProblem:
    """Reference points, their boxes and where the route's waypoints are among them.

    Attributes
    ----------
    points : ndarray, shape (N, 2)
    boxes : ndarray, shape (N, 4)
        ``[x_lo, x_hi, y_lo, y_hi]`` of each point.
    waypoint_index : ndarray of int, shape (k,)
    """

    points: FloatArray
    boxes: FloatArray
    waypoint_index: NDArray[np.int64]


def corridor_points(
    waypoints: ArrayLike,
    grid: GridLike,
    ds: float = 0.05,
    tolerance: float = 0.05,
    margin: float = 0.02,
) -> CorridorProblem:
    """The corridor problem of a grid route (see the module notes).

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> g = SimpleNamespace(free=np.ones((1, 2), bool), dx=1.0, dy=1.0, origin=(0.0, 0.0))
    >>> cp = corridor_points([[0, 0], [1, 0]], g, ds=0.25, margin=0.0)
    >>> len(cp.points), cp.boxes[2].tolist()
    (5, [-0.5, 1.5, -0.5, 0.5])
    """
    p = as_waypoints(waypoints)
    ds = positive(ds, "ds")
    tolerance = positive(tolerance, "tolerance")
    seg_boxes = segment_boxes(grid, p, margin=margin)
    pieces = np.maximum(1, np.ceil(np.hypot(*np.diff(p, axis=0).T) / ds)).astype(int)
    points, boxes, index = [p[:1]], [np.zeros((1, 4))], [0]
    for n, m in enumerate(pieces):
        u = np.arange(1, m + 1)[:, None] / m
        points.append(p[n] + u * (p[n + 1] - p[n]))
        boxes.append(np.repeat(seg_boxes[n : n + 1], m, axis=0))
        index.append(index[-1] + m)
    pts, bx = np.vstack(points), np.vstack(boxes)
    waypoint_index = np.array(index, dtype=np.int64)
    half = tolerance / math.sqrt(2.0)
    wp = pts[waypoint_index]
    bx[waypoint_index] = np.column_stack([wp[:, 0] - half, wp[:, 0] + half,
                                          wp[:, 1] - half, wp[:, 1] + half])
    bx[[0, -1]] = np.column_stack([pts[[0, -1], 0]] * 2 + [pts[[0, -1], 1]] * 2)  # ends fixed
    return CorridorProblem(pts, bx, waypoint_index)


def _check_problem(points: ArrayLike, boxes: ArrayLike) -> tuple[FloatArray, FloatArray]:
    pts = as_waypoints(points, "points")
    bx = np.asarray(boxes, dtype=float)
    if bx.shape != (len(pts), 4):
        raise InvalidWaypointsError(f"boxes must have shape ({len(pts)}, 4), got {bx.shape}")
    if np.any(bx[:, 0] > bx[:, 1]) or np.any(bx[:, 2] > bx[:, 3]):
        bad = int(np.flatnonzero((bx[:, 0] > bx[:, 1]) | (bx[:, 2] > bx[:, 3]))[0])
        raise InvalidWaypointsError(f"boxes must have lo <= hi; box {bad} is {bx[bad].tolist()}")
    return pts, bx


def _hessian(n: int, weight: float, spacing: float):
    """Upper triangle of the per-axis Hessian (scaled by 2, OSQP's 1/2 x'Px convention)."""
    import scipy.sparse as sp

    d2 = sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(n - 2, n)) / spacing**2
    k = 2.0 * (d2.T @ d2 + weight * sp.identity(n))
    return sp.triu(sp.block_diag([k, k]), format="csc")


class CorridorSmoother:
    """OSQP corridor smoother for paths of ``n`` points, built once and updated per solve.

    Parameters
    ----------
    n : int
        Number of points (>= 3).
    weight : float
        Pull towards the reference points (> 0), relative to the curvature term.
    spacing : float
        Nominal distance between points (m), scales the curvature term.

    Examples
    --------
    >>> sm = CorridorSmoother(5, weight=1.0, spacing=0.25)
    >>> ref = np.column_stack([np.linspace(0, 1, 5), [0, 0, 0.2, 0, 0]])
    >>> box = np.tile([-1.0, 2.0, -1.0, 1.0], (5, 1))
    >>> out = sm.solve(ref, box)
    >>> bool(out[2, 1] < 0.2)
    True
    """

    def __init__(self, n: int, weight: float = 1.0, spacing: float = 0.05) -> None:
        import osqp
        import scipy.sparse as sp

        if not (isinstance(n, int) and n >= 3):
            raise InvalidWaypointsError(f"n must be an int >= 3, got {n!r}")
        self.n = n
        self.weight = positive(weight, "weight")
        spacing = positive(spacing, "spacing")
        self._solver = osqp.OSQP()
        zeros = np.zeros(2 * n)
        self._solver.setup(
            _hessian(n, self.weight, spacing), zeros, sp.identity(2 * n, format="csc"),
            zeros - 1.0, zeros + 1.0, verbose=False, **_OSQP_SETTINGS,
        )
        self.last_solve_time_s = math.nan

    def solve(self, points: ArrayLike, boxes: ArrayLike) -> FloatArray:
        """The smoothed points, shape (n, 2), each inside its box.

        Raises
        ------
        InfeasibleError
            If OSQP does not report a solution.
        """
        pts, bx = _check_problem(points, boxes)
        if len(pts) != self.n:
            raise InvalidWaypointsError(f"points must have {self.n} rows, got {len(pts)}")
        ref = np.concatenate([pts[:, 0], pts[:, 1]])
        lo = np.concatenate([bx[:, 0], bx[:, 2]])
        hi = np.concatenate([bx[:, 1], bx[:, 3]])
        self._solver.update(q=-2.0 * self.weight * ref, l=lo, u=hi)
        res = self._solver.solve(raise_error=False)
        if res.info.status != "solved":
            raise InfeasibleError(f"CorridorSmoother: OSQP ended with status {res.info.status!r}")
        self.last_solve_time_s = float(res.info.run_time)
        # OSQP meets the boxes to its tolerance (1e-6); clip that residual
        x = np.clip(res.x[: self.n], bx[:, 0], bx[:, 1])
        y = np.clip(res.x[self.n :], bx[:, 2], bx[:, 3])
        return np.column_stack([x, y])


def smooth_path(
    points: ArrayLike, boxes: ArrayLike, weight: float = 1.0, spacing: float | None = None
) -> FloatArray:
    """One-off corridor smoothing through OSQP directly (see :class:`CorridorSmoother`).

    ``spacing`` defaults to the mean distance between the points.

    Examples
    --------
    >>> ref = np.column_stack([np.linspace(0, 1, 5), [0, 0, 0.2, 0, 0]])
    >>> out = smooth_path(ref, np.tile([-1.0, 2.0, -1.0, 1.0], (5, 1)))
    >>> out.shape
    (5, 2)
    """
    pts, bx = _check_problem(points, boxes)
    h = float(np.mean(np.hypot(*np.diff(pts, axis=0).T))) if spacing is None else spacing
    return CorridorSmoother(len(pts), weight, h).solve(pts, bx)


def smooth_path_cvxpy(
    points: ArrayLike, boxes: ArrayLike, weight: float = 1.0, spacing: float | None = None
) -> tuple[FloatArray, dict[str, float]]:
    """The same QP stated in cvxpy and solved with OSQP; returns the points and timings.

    The timings are ``{"total_s", "solver_s"}``: the whole call and OSQP's own share, so
    ``total_s - solver_s`` is cvxpy's modelling overhead.

    Examples
    --------
    >>> ref = np.column_stack([np.linspace(0, 1, 5), [0, 0, 0.2, 0, 0]])
    >>> out, times = smooth_path_cvxpy(ref, np.tile([-1.0, 2.0, -1.0, 1.0], (5, 1)))
    >>> out.shape, times["total_s"] >= times["solver_s"]
    ((5, 2), True)
    """
    import time

    import cvxpy as cp

    t0 = time.perf_counter()
    pts, bx = _check_problem(points, boxes)
    h = float(np.mean(np.hypot(*np.diff(pts, axis=0).T))) if spacing is None else spacing
    weight = positive(weight, "weight")
    z = cp.Variable(pts.shape)
    curvature = (z[2:] - 2 * z[1:-1] + z[:-2]) / h**2
    objective = cp.sum_squares(curvature) + weight * cp.sum_squares(z - pts)
    constraints = [z[:, 0] >= bx[:, 0], z[:, 0] <= bx[:, 1], z[:, 1] >= bx[:, 2],
                   z[:, 1] <= bx[:, 3]]
    problem = cp.Problem(cp.Minimize(objective), constraints)
    problem.solve(solver=cp.OSQP, **_OSQP_SETTINGS)
    if problem.status != cp.OPTIMAL:
        raise InfeasibleError(f"smooth_path_cvxpy: status {problem.status!r}")
    value = np.asarray(z.value, dtype=float)
    out = np.column_stack([np.clip(value[:, 0], bx[:, 0], bx[:, 1]),
                           np.clip(value[:, 1], bx[:, 2], bx[:, 3])])
    total = time.perf_counter() - t0
    solver = problem.solver_stats.solve_time
    return out, {"total_s": total, "solver_s": float(solver if solver is not None else math.nan)}


def smooth_route(
    waypoints: ArrayLike,
    grid: GridLike,
    tolerance: float = 0.05,
    ds: float = 0.05,
    weight: float = 1.0,
    margin: float = 0.02,
) -> Path:
    """Corridor-smoothed route as a :class:`Path`, ready for :func:`trajopt.time_parametrize`.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> g = SimpleNamespace(free=np.ones((2, 2), bool), dx=1.0, dy=1.0, origin=(0.0, 0.0))
    >>> path = smooth_route([[0, 0], [1, 0], [1, 1]], g)
    >>> bool(path.length < 2.0)
    True
    """
    problem = corridor_points(waypoints, grid, ds=ds, tolerance=tolerance, margin=margin)
    smoothed = smooth_path(problem.points, problem.boxes, weight=weight, spacing=ds)
    return Path.from_points(smoothed, problem.waypoint_index)
