"""Time parametrisation: never exceeds a limit, monotone in time, stops where it must."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajopt_tours import check_limits, free_waypoints, grid_walks

import trajopt
from trajopt.timing import Dwell, time_parametrize

limit_sets = st.builds(
    trajopt.Limits,
    wheel_speed=st.floats(0.05, 1.0),
    wheel_accel=st.floats(0.05, 2.0),
    v_max=st.one_of(st.just(np.inf), st.floats(0.02, 1.0)),
    w_max=st.one_of(st.just(np.inf), st.floats(0.2, 5.0)),
    track_width=st.floats(0.1, 0.5),
)


@settings(max_examples=40)
@given(grid_walks(min_size=2, max_size=8), limit_sets)
def test_never_exceeds_a_limit_and_is_monotone(walk, limits):
    p, _, _, _ = walk
    path = trajopt.thesis_spline(p).path(ds=0.02)
    traj = time_parametrize(path, limits)
    check_limits(traj, limits)
    knots = traj.knots
    assert np.all(np.diff(knots.t) > 0)
    assert np.all(knots.v >= 0)  # drives forward only: distance never decreases
    assert np.all(np.diff(traj.arc_length()) >= 0)
    assert knots.v[0] == 0 and knots.v[-1] == 0
    # the knots run through every sample of the path, in order
    assert is_subsequence(path.points, np.column_stack([knots.x, knots.y]))


def is_subsequence(needles: np.ndarray, haystack: np.ndarray) -> bool:
    j = 0
    for row in haystack:
        if j < len(needles) and np.array_equal(row, needles[j]):
            j += 1
    return j == len(needles)


@settings(max_examples=30)
@given(free_waypoints(), limit_sets)
def test_sharp_turns_of_free_waypoints_keep_every_limit(p, limits):
    traj = time_parametrize(trajopt.thesis_spline(p).path(ds=0.01), limits)
    check_limits(traj, limits)
    assert np.all(traj.knots.v >= 0)


@settings(max_examples=25)
@given(grid_walks(min_size=3, max_size=8), st.floats(0.1, 3.0))
def test_stops_at_every_waypoint_for_the_dwell(walk, stop_s):
    p, _, _, _ = walk
    path = trajopt.thesis_spline(p).path(ds=0.02)
    traj = time_parametrize(path, dwell=Dwell(stop_s=stop_s))
    check_limits(traj, trajopt.Limits())
    knots = traj.knots
    for x, y in p:
        at = (np.hypot(knots.x - x, knots.y - y) < 1e-9) & (knots.v == 0)
        times = knots.t[at]
        assert times.max() - times.min() >= stop_s - 1e-9


def test_slow_zone_caps_speed_near_waypoints(thesis_room):
    _, tour = thesis_room
    path = trajopt.thesis_spline(tour).path()
    traj = time_parametrize(path, dwell=Dwell(speed=0.03, radius=0.1))
    s = traj.arc_length()
    near = np.abs(s[:, None] - path.s[path.waypoint_index][None, :]).min(axis=1) <= 0.1 - 1e-3
    assert np.all(traj.knots.v[near] <= 0.03 + 1e-12)
    assert traj.knots.v.max() > 0.1


def test_u_turn_is_a_recorded_turn_in_place(room_8x8):
    _, tour = room_8x8
    limits = trajopt.Limits()
    traj = time_parametrize(trajopt.thesis_spline(tour).path(), limits)
    check_limits(traj, limits)
    assert len(traj.spins) == 1
    spin = traj.spins[0]
    assert (spin.x, spin.y) == (3.5, 3.0) and abs(abs(spin.angle) - np.pi) < 1e-9
    during = traj(np.linspace(spin.t_start, spin.t_end, 50))
    assert np.allclose(during.x, 3.5) and np.allclose(during.v, 0.0)
    turned = trajopt.wrap_angle(during.theta[-1] - during.theta[0])
    assert abs(abs(turned) - np.pi) < 1e-9


def test_thesis_speed_drive_takes_length_over_speed(thesis_room):
    _, tour = thesis_room
    path = trajopt.thesis_spline(tour).path()
    traj = time_parametrize(path, trajopt.Limits(v_max=trajopt.THESIS_SPEED_MPS))
    # at 0.05 m/s the ramps cost 0.05 / 0.5 s each end, plus the slow-downs in tight curves
    assert traj.duration >= path.length / 0.05
    assert traj.duration < path.length / 0.05 * 1.01
    assert traj.arc_length()[-1] == pytest.approx(path.length, rel=1e-6)


def test_trajectory_matches_its_own_velocities(thesis_room):
    """Integrating (v, w) of the trajectory reproduces its pose: the type is self-consistent."""
    _, tour = thesis_room
    traj = time_parametrize(trajopt.thesis_spline(tour).path(ds=0.005))
    p = traj.sample(200.0)
    dt = np.diff(p.t)
    theta = p.theta[0] + np.concatenate([[0], np.cumsum(0.5 * (p.w[1:] + p.w[:-1]) * dt)])
    assert np.max(np.abs(trajopt.wrap_angle(theta - p.theta))) < 0.02
    vx, vy = p.v * np.cos(p.theta), p.v * np.sin(p.theta)
    x = p.x[0] + np.concatenate([[0], np.cumsum(0.5 * (vx[1:] + vx[:-1]) * dt)])
    y = p.y[0] + np.concatenate([[0], np.cumsum(0.5 * (vy[1:] + vy[:-1]) * dt)])
    assert np.max(np.hypot(x - p.x, y - p.y)) < 0.01
