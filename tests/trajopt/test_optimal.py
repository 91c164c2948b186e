"""CasADi minimum time: its controls, integrated independently, meet every constraint."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from trajopt_tours import make_grid, to_world

import trajopt
from trajopt.optimal import integrate_controls, optimal_trajectory

TOL = 1e-6


def drive(res, b):
    """Integrate the unicycle under the result's controls with scipy (independent of trajopt)."""
    state = res.states[0].copy()
    out = [state]
    dense = []

    for u, dt in zip(res.controls, res.dt, strict=True):
        def rhs(_t, s, u=u):
            v, w = (s[3] + s[4]) / 2, (s[4] - s[3]) / b
            return [v * np.cos(s[2]), v * np.sin(s[2]), w, u[0], u[1]]

        sol = solve_ivp(rhs, (0, dt), state, rtol=1e-11, atol=1e-12, dense_output=True)
        dense.append(sol.sol(np.linspace(0, dt, 9)).T)
        state = sol.y[:, -1]
        out.append(state)
    return np.array(out), np.vstack(dense)


def check(res, waypoints, tolerance, limits, grid=None, n=3):
    b = limits.track_width
    knots, dense = drive(res, b)
    miss = np.hypot(*(knots[::n, :2] - waypoints).T)
    assert miss.max() <= tolerance + TOL
    assert np.abs(dense[:, 3:]).max() <= limits.wheel_speed + TOL
    assert np.abs(res.controls).max() <= limits.wheel_accel + TOL
    assert np.all(res.dt > 0)
    assert np.abs(knots[-1, 3:]).max() <= TOL  # ends at rest
    if grid is not None:
        assert np.all(trajopt.on_free_cells(grid, dense[:, :2]))
    # the returned trajectory is what the controls drive
    traj = res.trajectory
    np.testing.assert_allclose(traj(np.cumsum(np.r_[0, res.dt])).x, knots[:, 0], atol=1e-6)
    left, right = traj.wheel_speeds()
    assert max(np.abs(left).max(), np.abs(right).max()) <= limits.wheel_speed + TOL


DIRS = [(0, 1), (1, 0), (0, -1), (-1, 0)]


@st.composite
def self_avoiding_walks(draw):
    cells = [(0, 0)]
    for _ in range(draw(st.integers(1, 5))):
        options = [(cells[-1][0] + dr, cells[-1][1] + dc) for dr, dc in DIRS]
        options = [c for c in options if c not in cells and min(c) >= 0]
        if not options:
            break
        cells.append(draw(st.sampled_from(options)))
    return cells


@settings(max_examples=12, suppress_health_check=[HealthCheck.too_slow])
@given(self_avoiding_walks(), st.floats(0.3, 0.8), st.floats(0.02, 0.1),
       st.floats(0.1, 0.4), st.floats(0.2, 1.0))
def test_integrated_result_meets_constraints(cells, spacing, tolerance, wheel, accel):
    rc = np.array(cells)
    grid = make_grid(rc[:, 0].max() + 2, rc[:, 1].max() + 2, spacing, spacing)
    waypoints = to_world(cells, spacing, spacing)
    limits = trajopt.Limits(wheel_speed=wheel, wheel_accel=accel)
    res = optimal_trajectory(waypoints, tolerance, limits, grid)
    check(res, waypoints, tolerance, limits, grid)
    # the NLP's few intervals cannot copy the spline exactly, so allow 2 % either way
    assert res.duration <= 1.02 * res.warm_start.duration


def test_thesis_room_faster_than_spline(thesis_room):
    grid, tour = thesis_room
    limits = trajopt.Limits()
    res = optimal_trajectory(tour, 0.05, limits, grid)
    assert res.status == "Solve_Succeeded"
    check(res, tour, 0.05, limits, grid)
    assert res.duration < 0.97 * res.warm_start.duration


def test_jerk_weight_smooths_controls(thesis_room):
    grid, tour = thesis_room
    plain = optimal_trajectory(tour[:8], 0.05, grid=grid)
    smooth = optimal_trajectory(tour[:8], 0.05, grid=grid, jerk_weight=5.0)
    check(smooth, tour[:8], 0.05, trajopt.Limits(), grid)
    jerk = [np.sum(np.diff(r.controls, axis=0) ** 2) for r in (plain, smooth)]
    assert jerk[1] < jerk[0]
    assert smooth.duration >= plain.duration - 1e-6


def test_integrate_controls_matches_scipy():
    rng = np.random.default_rng(3)
    controls = rng.uniform(-0.5, 0.5, (5, 2))
    dt = rng.uniform(0.1, 1.0, 5)
    t, states = integrate_controls([0, 0, 0.3, 0.1, 0.05], controls, dt, 0.255, substeps=1)

    class R:
        pass

    r = R()
    r.states, r.controls, r.dt = np.array([[0, 0, 0.3, 0.1, 0.05]]), controls, dt
    knots, _ = drive(r, 0.255)
    np.testing.assert_allclose(states, knots, atol=1e-7)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"tolerance": 0.0}, "tolerance must be finite and > 0, got 0.0"),
        ({"jerk_weight": -1.0}, "jerk_weight must be finite and >= 0"),
        ({"intervals_per_segment": 0}, "intervals_per_segment must be an int >= 1, got 0"),
        ({"limits": 3}, "limits must be a trajopt.Limits, got int"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(trajopt.InvalidLimitsError, match=match):
        optimal_trajectory([[0, 0], [1, 0]], **kwargs)


def test_iteration_limit_falls_back_to_the_feasible_spline(room_8x8):
    grid, tour = room_8x8
    res = optimal_trajectory(tour[:12], 0.05, grid=grid, max_iter=2)
    assert res.status == "fallback-spline (Maximum_Iterations_Exceeded)"
    assert res.trajectory is res.warm_start
    left, right = res.trajectory.wheel_speeds()
    assert max(np.abs(left).max(), np.abs(right).max()) <= trajopt.Limits().wheel_speed + TOL
    k = res.trajectory.knots
    assert np.all(trajopt.on_free_cells(grid, np.column_stack([k.x, k.y])))


def test_bad_time_limit():
    with pytest.raises(trajopt.InvalidLimitsError, match="time_limit must be finite and > 0"):
        optimal_trajectory([[0, 0], [1, 0]], time_limit=-1.0)
