"""Every trajectory method's heading is the integral of its w, its position that of v along it.

A tracker's feed-forward (v, w) steers the robot along the reference pose only if they agree; the
routes are random 4-adjacent walks with U-turns (revisits), where the path reverses and the robot
must stop and turn in place.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from trajopt_tours import grid_walks, make_grid

import trajopt

# The thesis spline is C1: at a waypoint of a tight route its curvature jumps, taken over one
# 1 cm sample step while the speed changes too, and w = kappa v, linear between knots, then turns
# the heading a little more or less than the path does (worst seen: 0.025 rad over 700 random walks
# with 0.2 m spacing; 0.002 rad on the thesis tours). The QP and CasADi paths stay far below.
HEADING_RAD = 0.05
POSITION_M = 0.002
SETTINGS = {"suppress_health_check": [HealthCheck.too_slow]}


def _grid_of(walk):
    p, cells, dx, dy = walk
    rc = np.array(cells)
    lo = rc.min(axis=0)
    grid = make_grid(*(rc.max(axis=0) - lo + 1), dx, dy, origin=(lo[1] * dx, lo[0] * dy))
    grid.free[:] = False
    grid.free[rc[:, 0] - lo[0], rc[:, 1] - lo[1]] = True
    return p, grid


METHODS = {
    "thesis-0.05": lambda p, grid, limits: trajopt.time_parametrize(
        trajopt.thesis_spline(p, grid=grid).path(), trajopt.Limits(v_max=0.05)),
    "spline-topp": lambda p, grid, limits: trajopt.time_parametrize(
        trajopt.thesis_spline(p, grid=grid).path(), limits),
    "qp-topp": lambda p, grid, limits: trajopt.time_parametrize(
        trajopt.smooth_route(p, grid, tolerance=0.4 * min(grid.dx, grid.dy, 0.125)).path, limits),
}


def _check(traj: trajopt.Trajectory) -> None:
    drift = traj.drift()
    assert drift.heading_rad <= HEADING_RAD, drift
    assert drift.position_m <= POSITION_M, drift


@settings(max_examples=40, **SETTINGS)
@given(grid_walks(min_size=2, max_size=14))
def test_time_parametrised_methods_agree_with_themselves(walk):
    p, grid = _grid_of(walk)
    for build in METHODS.values():
        _check(build(p, grid, trajopt.Limits()))


@settings(max_examples=6, **SETTINGS)
@given(grid_walks(min_size=2, max_size=6))
def test_casadi_agrees_with_itself(walk):
    p, grid = _grid_of(walk)
    _check(trajopt.optimal_trajectory(p, 0.4 * min(grid.dx, grid.dy, 0.125), grid=grid).trajectory)


def test_qp_route_stops_and_turns_where_it_reverses():
    grid = make_grid(1, 3, 0.5, 0.5)
    p = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [0.5, 0.0], [0.0, 0.0]])
    route = trajopt.smooth_route(p, grid)
    assert route.status == "solved" and len(route.solutions) == 2
    at = route.path.waypoint_index[2]
    assert np.flatnonzero(route.path.spin).tolist() == [at]
    assert abs(route.path.spin[at]) == np.pi  # a straight corridor: straight back
    traj = trajopt.time_parametrize(route.path)
    (spin,) = traj.spins
    stop = traj(np.linspace(spin.t_start, spin.t_end, 5))
    np.testing.assert_allclose(stop.v, 0.0, atol=1e-12)
    np.testing.assert_allclose(stop.x, 1.0, atol=1e-12)
    _check(traj)
