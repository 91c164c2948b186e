"""The Trajectory type: a callable of time with duration, arc-length sampling and wheel speeds."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import covplan
import trajopt


@settings(max_examples=50)
@given(st.floats(-1, 1), st.floats(-5, 5), st.floats(0.1, 0.5))
def test_wheel_speeds_invert_body_velocity(v, w, b):
    left, right = trajopt.wheel_speeds(v, w, b)
    v2, w2 = trajopt.body_velocity(left, right, b)
    assert v2 == pytest.approx(v, abs=1e-12) and w2 == pytest.approx(w, abs=1e-12)
    assert right - left == pytest.approx(w * b, abs=1e-12)  # eq. 3.6: w = (V_r - V_l) / b


def test_constant_acceleration_line_and_spin_are_exact():
    # accelerate at 0.1 m/s^2 for 2 s along theta = 0.3, then spin at constant angular accel
    t = [0.0, 2.0, 3.0]
    x = [0.0, 0.2 * np.cos(0.3), 0.2 * np.cos(0.3)]
    y = [0.0, 0.2 * np.sin(0.3), 0.2 * np.sin(0.3)]
    traj = trajopt.Trajectory(t, x, y, [0.3, 0.3, 0.3], [0.0, 0.2, 0.0], [0.0, 0.0, 0.0])
    p = traj(1.0)
    assert float(p.x) == pytest.approx(0.05 * np.cos(0.3), abs=1e-12)
    assert float(p.v) == pytest.approx(0.1) and float(p.a) == pytest.approx(0.1)
    spin = trajopt.Trajectory([0.0, 1.0], [0, 0], [0, 0], [0.0, 0.5], [0, 0], [0.0, 1.0])
    q = spin(0.5)
    assert float(q.theta) == pytest.approx(0.125) and float(q.alpha) == pytest.approx(1.0)
    assert traj.duration == 3.0 and float(traj(10.0).x) == pytest.approx(x[-1])  # clamped


def test_sampling_and_arc_length(thesis_room):
    _, tour = thesis_room
    traj = trajopt.time_parametrize(trajopt.thesis_spline(tour).path())
    s = traj.sample(100.0)
    assert s.t[0] == 0.0 and s.t[-1] == pytest.approx(traj.duration)
    assert np.allclose(np.diff(s.t)[:-1], 0.01)
    by_distance = traj.sample_arc_length(0.067)
    gaps = np.hypot(np.diff(by_distance.x), np.diff(by_distance.y))
    # distance is interpolated linearly in time between knots (a few mm apart): 1 % slack
    assert np.all(gaps <= 0.067 * 1.01) and np.median(gaps) == pytest.approx(0.067, rel=1e-3)
    assert traj.waypoint_times is not None and len(traj.waypoint_times) == len(tour)
    at = traj(traj.waypoint_times)
    np.testing.assert_allclose(np.column_stack([at.x, at.y]), tour, atol=1e-9)
    d = traj.to_dict(100.0)
    assert set(d) == {"t", "x", "y", "theta", "v", "w"} and len(d["t"]) == len(s.t)


def test_works_with_covplan_grid():
    grid = covplan.Grid.from_room(width=4.0, height=4.0, dx=0.67, dy=0.67)
    cells = [(r, c) for r in range(5) for c in (range(5) if r % 2 == 0 else range(4, -1, -1))]
    route = np.asarray(grid.to_world(np.array(cells)), dtype=float)
    spline = trajopt.thesis_spline(route, grid=grid)
    assert len(spline.samples) == 240 and np.all(spline.spin == 0)
    boxes = trajopt.segment_boxes(grid, route)
    assert boxes.shape == (24, 4)


def test_a_nan_time_is_refused_not_answered_with_nan():
    traj = trajopt.Trajectory([0, 1], [0, 0.1], [0, 0], [0, 0], [0.1, 0.1], [0, 0])
    with pytest.raises(trajopt.InvalidTimeError, match="t must not be NaN, got nan"):
        traj(float("nan"))
    with pytest.raises(trajopt.InvalidTimeError, match="t must not be NaN"):
        traj([0.5, float("nan")])
    assert float(traj(float("inf")).x) == pytest.approx(0.1)  # infinite times clamp to the end
