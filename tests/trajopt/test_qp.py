"""QP corridor smoothing: the solver's own solution meets its boxes; OSQP direct and cvxpy agree.

Nothing is clipped: the boxes are checked on the points the solver returned, to the solver's
tolerance (OSQP's eps_abs + eps_rel |x|, here below 1e-5 m), with the solver's status.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajopt_tours import check_limits, grid_walks, make_grid, snake_cells, to_world

import trajopt
from trajopt.qp import (
    CorridorSmoother,
    corridor_points,
    smooth_path,
    smooth_path_cvxpy,
    smooth_route,
)

BOX_TOL = 1e-5


def check_solution(sol, boxes):
    assert sol.status in ("solved", "optimal")
    assert trajopt.in_boxes(sol.points, boxes, tol=BOX_TOL).all()
    assert sol.box_violation <= BOX_TOL
    assert not trajopt.in_boxes(sol.points, boxes, tol=-BOX_TOL).all() or sol.box_violation == 0


def roughness(p, h):
    return np.sum(((p[2:] - 2 * p[1:-1] + p[:-2]) / h**2) ** 2)


@st.composite
def boxed_paths(draw):
    """A jagged path and a random box around each point (containing it)."""
    n = draw(st.integers(3, 40))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    pts = np.cumsum(rng.uniform(0.05, 0.2, (n, 2)) * rng.choice([-1, 1], (n, 2)), axis=0)
    lo = pts - rng.uniform(0.0, 0.3, (n, 2))
    hi = pts + rng.uniform(0.0, 0.3, (n, 2))
    return pts, np.column_stack([lo[:, 0], hi[:, 0], lo[:, 1], hi[:, 1]])


@settings(max_examples=40)
@given(boxed_paths(), st.floats(0.01, 100.0))
def test_osqp_result_stays_in_its_boxes_and_is_smoother(problem, weight):
    pts, boxes = problem
    sol = smooth_path(pts, boxes, weight=weight)
    check_solution(sol, boxes)
    out = sol.points
    h = float(np.mean(np.hypot(*np.diff(pts, axis=0).T)))
    # the reference itself is feasible, so the optimum costs no more than it does
    assert roughness(out, h) + weight * np.sum((out - pts) ** 2) <= roughness(pts, h) * (1 + 1e-4)


@settings(max_examples=10)
@given(boxed_paths())
def test_cvxpy_agrees_with_osqp_direct(problem):
    pts, boxes = problem
    direct = smooth_path(pts, boxes).points
    sol, times = smooth_path_cvxpy(pts, boxes)
    check_solution(sol, boxes)
    via_cvxpy = sol.points
    h = float(np.mean(np.hypot(*np.diff(pts, axis=0).T)))
    costs = [roughness(z, h) + np.sum((z - pts) ** 2) for z in (direct, via_cvxpy)]
    assert costs[0] == pytest.approx(costs[1], rel=1e-3, abs=1e-6)
    assert times["total_s"] >= times["solver_s"]


@settings(max_examples=25)
@given(grid_walks(min_size=2, max_size=10), st.floats(0.01, 0.2))
def test_route_corridor_keeps_waypoints_within_tolerance_and_over_free_cells(walk, tolerance):
    p, cells, dx, dy = walk
    rc = np.array(cells)
    lo = rc.min(axis=0)
    grid = make_grid(*(rc.max(axis=0) - lo + 1), dx, dy, origin=(lo[1] * dx, lo[0] * dy))
    grid.free[:] = False
    grid.free[rc[:, 0] - lo[0], rc[:, 1] - lo[1]] = True
    tolerance = min(tolerance, 0.4 * min(dx, dy))
    problem = corridor_points(p, grid, ds=0.05, tolerance=tolerance)
    sol = smooth_path(problem.points, problem.boxes)
    check_solution(sol, problem.boxes)
    out = sol.points
    assert np.all(trajopt.on_free_cells(grid, out))
    miss = np.hypot(*(out[problem.waypoint_index] - p).T)
    assert miss.max() <= tolerance + 2 * BOX_TOL
    np.testing.assert_allclose(out[[0, -1]], p[[0, -1]], atol=BOX_TOL)
    # its finite-difference curvature is rough, yet the time parametrisation keeps every limit
    limits = trajopt.Limits()
    check_limits(trajopt.time_parametrize(trajopt.Path.from_points(out, problem.waypoint_index),
                                          limits), limits)


def test_smoother_reuses_its_problem(thesis_room):
    grid, tour = thesis_room
    problem = corridor_points(tour, grid, ds=0.05)
    sm = CorridorSmoother(len(problem.points), spacing=0.05)
    first = sm.solve(problem.points, problem.boxes)
    shifted = problem.boxes + np.array([0.01, 0.01, 0.0, 0.0])
    second = sm.solve(problem.points, shifted)
    check_solution(second, shifted)
    assert not np.allclose(first.points, second.points)
    again = sm.solve(problem.points, problem.boxes).points
    np.testing.assert_allclose(again, first.points, atol=1e-5)


def test_smoothed_route_drives_faster_than_the_thesis_spline():
    grid = make_grid(5, 5, 0.67, 0.67)
    tour = to_world(snake_cells(5, 5), 0.67, 0.67)
    route = smooth_route(tour, grid)
    assert route.status == "solved" and len(route.solutions) == 1
    qp = trajopt.time_parametrize(route.path)
    spline = trajopt.time_parametrize(trajopt.thesis_spline(tour).path())
    assert qp.duration < spline.duration


@pytest.mark.parametrize(
    ("boxes", "match"),
    [
        (np.zeros((3, 3)), r"boxes must have shape \(3, 4\), got \(3, 3\)"),
        (np.tile([1.0, 0.0, 0.0, 1.0], (3, 1)), r"lo <= hi; box 0 is \[1.0, 0.0, 0.0, 1.0\]"),
    ],
)
def test_bad_boxes(boxes, match):
    with pytest.raises(trajopt.InvalidWaypointsError, match=match):
        smooth_path([[0, 0], [1, 0], [2, 0]], boxes)


def test_bad_smoother_size():
    with pytest.raises(trajopt.InvalidWaypointsError, match="n must be an int >= 3, got 2"):
        CorridorSmoother(2)
    sm = CorridorSmoother(3)
    with pytest.raises(trajopt.InvalidWaypointsError, match="points must have 3 rows, got 4"):
        sm.solve(np.arange(8.0).reshape(4, 2), np.zeros((4, 4)))
    with pytest.raises(trajopt.InvalidLimitsError, match="weight must be finite and > 0"):
        CorridorSmoother(3, weight=-1.0)
