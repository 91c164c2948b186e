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

The solver's own solution is returned as it is (:class:`QpSolution`, with OSQP's status and how far
the points lie outside their boxes, within OSQP's tolerance), never clipped into the boxes, so a
check of the boxes checks the solver. :func:`smooth_route` splits the route where it turns
straight back (a revisit): the robot stops there and turns in place (the thesis spline does the
same), and each piece between is smoothed on its own.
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
class QpSolution:
    """The corridor QP's solution as the solver returned it.

    Attributes
    ----------
    points : ndarray, shape (N, 2)
        The solver's points, not clipped: they meet the boxes to the solver's tolerance.
    status : str
        The solver's own status (OSQP: ``"solved"``; cvxpy: ``"optimal"``).
    box_violation : float
        Largest distance (m) by which a coordinate lies outside its box (0 when inside).
    iterations : int
        Solver iterations.
    solve_time_s : float
        The solver's own run time.
    """

    points: FloatArray
    status: str
    box_violation: float
    iterations: int
    solve_time_s: float


@dataclass(frozen=True)
class SmoothedRoute:
    """What :func:`smooth_route` found: the path and the QP solution of each piece.

    Attributes
    ----------
    path : Path
        The smoothed route, ready for :func:`trajopt.time_parametrize`.
    solutions : tuple of QpSolution
        One per piece between the route's reversals (no QP for a piece too short to bend).
    """

    path: Path
    solutions: tuple[QpSolution, ...]

    @property
    def status(self) -> str:
        """``"solved"`` when every piece's QP was solved (OSQP's word), else the first other."""
        return next((q.status for q in self.solutions if q.status != "solved"), "solved")


def _box_violation(points: FloatArray, boxes: FloatArray) -> float:
    lo = np.maximum(boxes[:, [0, 2]] - points, 0.0)
    hi = np.maximum(points - boxes[:, [1, 3]], 0.0)
    return float(max(lo.max(), hi.max()))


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
    >>> out.status, bool(out.points[2, 1] < 0.2)
    ('solved', True)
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

    def solve(self, points: ArrayLike, boxes: ArrayLike) -> QpSolution:
        """The smoothed points, shape (n, 2), each inside its box to OSQP's tolerance.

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
        z = np.column_stack([res.x[: self.n], res.x[self.n :]])
        return QpSolution(z, str(res.info.status), _box_violation(z, bx), int(res.info.iter),
                          self.last_solve_time_s)


def smooth_path(
    points: ArrayLike, boxes: ArrayLike, weight: float = 1.0, spacing: float | None = None
) -> QpSolution:
    """One-off corridor smoothing through OSQP directly (see :class:`CorridorSmoother`).

    ``spacing`` defaults to the mean distance between the points.

    Examples
    --------
    >>> ref = np.column_stack([np.linspace(0, 1, 5), [0, 0, 0.2, 0, 0]])
    >>> out = smooth_path(ref, np.tile([-1.0, 2.0, -1.0, 1.0], (5, 1)))
    >>> out.points.shape, out.status
    ((5, 2), 'solved')
    """
    pts, bx = _check_problem(points, boxes)
    h = float(np.mean(np.hypot(*np.diff(pts, axis=0).T))) if spacing is None else spacing
    return CorridorSmoother(len(pts), weight, h).solve(pts, bx)


def smooth_path_cvxpy(
    points: ArrayLike, boxes: ArrayLike, weight: float = 1.0, spacing: float | None = None
) -> tuple[QpSolution, dict[str, float]]:
    """The same QP stated in cvxpy and solved with OSQP; returns the solution and timings.

    The timings are ``{"total_s", "solver_s"}``: the whole call and OSQP's own share, so
    ``total_s - solver_s`` is cvxpy's modelling overhead.

    Examples
    --------
    >>> ref = np.column_stack([np.linspace(0, 1, 5), [0, 0, 0.2, 0, 0]])
    >>> out, times = smooth_path_cvxpy(ref, np.tile([-1.0, 2.0, -1.0, 1.0], (5, 1)))
    >>> out.points.shape, out.status, times["total_s"] >= times["solver_s"]
    ((5, 2), 'optimal', True)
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
    total = time.perf_counter() - t0
    stats = problem.solver_stats
    solver = float(stats.solve_time if stats.solve_time is not None else math.nan)
    out = QpSolution(value, str(problem.status), _box_violation(value, bx),
                     int(stats.num_iters or 0), solver)
    return out, {"total_s": total, "solver_s": solver}


def smooth_route(
    waypoints: ArrayLike,
    grid: GridLike,
    tolerance: float = 0.05,
    ds: float = 0.05,
    weight: float = 1.0,
    margin: float = 0.02,
) -> SmoothedRoute:
    """Corridor-smoothed route (see the module notes), ready for :func:`trajopt.time_parametrize`.

    Where the route turns straight back (``P[k-1] == P[k+1]``) the path stops on ``P[k]`` and
    turns in place; the pieces between are smoothed one by one, ends fixed.

    Raises
    ------
    InfeasibleError
        If OSQP does not solve a piece.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> g = SimpleNamespace(free=np.ones((2, 2), bool), dx=1.0, dy=1.0, origin=(0.0, 0.0))
    >>> out = smooth_route([[0, 0], [1, 0], [1, 1]], g)
    >>> out.status, bool(out.path.length < 2.0)
    ('solved', True)
    >>> back = smooth_route([[0, 0], [1, 0], [1, 1], [1, 0]], g)
    >>> turns = np.flatnonzero(back.path.spin)      # where the robot turns in place
    >>> turns.tolist() == [back.path.waypoint_index[2]]
    True
    """
    p = as_waypoints(waypoints)
    reversals = [k for k in range(1, len(p) - 1) if np.array_equal(p[k - 1], p[k + 1])]
    bounds = [0, *reversals, len(p) - 1]
    points: list[FloatArray] = []
    index: list[int] = []
    solutions = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        problem = corridor_points(p[a : b + 1], grid, ds=ds, tolerance=tolerance, margin=margin)
        if len(problem.points) >= 3:
            solution = smooth_path(problem.points, problem.boxes, weight=weight, spacing=ds)
            solutions.append(solution)
            piece = solution.points
        else:  # a straight piece no longer than ds: both ends fixed, nothing to smooth
            piece = problem.points
        skip = 0 if not points else 1  # the reversal point ends one piece and starts the next
        offset = sum(len(q) for q in points) - skip
        points.append(piece[skip:])
        index += [offset + int(i) for i in problem.waypoint_index[skip:]]
    path = Path.from_points(np.vstack(points), index, ds=min(ds, 0.01))
    return SmoothedRoute(path, tuple(solutions))
