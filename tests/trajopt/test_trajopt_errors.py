"""Bad input fails fast with a message that names the argument, the rule and the value."""

from __future__ import annotations

import numpy as np
import pytest

import trajopt
from trajopt.timing import Dwell


@pytest.mark.parametrize(
    ("waypoints", "match"),
    [
        ([[0.0, 0.0]], "at least 2 points, got 1"),
        ([], r"shape \(k, 2\), got \(0,\)"),
        ([[0, 0, 0], [1, 1, 1]], r"shape \(k, 2\), got \(2, 3\)"),
        ([[0, 0], [1, 0], [1, 0]], r"not repeat consecutive points; points 1 and 2 .*\[1.0, 0.0\]"),
        ([[0, 0], [np.nan, 0]], r"must be finite; point 1 is \[nan, 0.0\]"),
        ([[0, 0], [np.inf, 0]], "must be finite; point 1"),
        ([["a", 0], [1, 0]], "array of numbers"),
    ],
)
def test_bad_waypoints(waypoints, match):
    with pytest.raises(trajopt.InvalidWaypointsError, match=match):
        trajopt.thesis_spline(waypoints)


def test_errors_are_builtin_subclasses():
    assert issubclass(trajopt.InvalidWaypointsError, ValueError)
    assert issubclass(trajopt.InvalidLimitsError, ValueError)
    assert issubclass(trajopt.InfeasibleError, RuntimeError)
    assert issubclass(trajopt.InvalidWaypointsError, trajopt.TrajoptError)


@pytest.mark.parametrize("name", ["wheel_speed", "wheel_accel", "v_max", "w_max", "track_width"])
@pytest.mark.parametrize("value", [-1.0, 0.0, float("nan")])
def test_bad_limits(name, value):
    with pytest.raises(trajopt.InvalidLimitsError, match=rf"Limits.{name} must be a number > 0"):
        trajopt.Limits(**{name: value})


def test_infinite_wheel_limit():
    with pytest.raises(trajopt.InvalidLimitsError, match="Limits.wheel_speed must be finite"):
        trajopt.Limits(wheel_speed=float("inf"))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"stop_s": -1.0}, r"Dwell.stop_s must be finite and >= 0, got -1.0"),
        ({"radius": -0.1}, r"Dwell.radius must be finite and >= 0"),
        ({"speed": 0.0}, r"Dwell.speed must be finite and > 0, got 0.0"),
    ],
)
def test_bad_dwell(kwargs, match):
    with pytest.raises(trajopt.InvalidLimitsError, match=match):
        Dwell(**kwargs)


def test_bad_spacing():
    with pytest.raises(trajopt.InvalidLimitsError, match="spacing must be finite and > 0"):
        trajopt.thesis_spline([[0, 0], [1, 0]], spacing=-0.1)


def test_limits_must_be_limits():
    path = trajopt.thesis_spline([[0, 0], [1, 0]]).path()
    with pytest.raises(trajopt.InvalidLimitsError, match="must be a trajopt.Limits, got dict"):
        trajopt.time_parametrize(path, {"wheel_speed": 1.0})


def test_path_must_be_a_path():
    spline = trajopt.thesis_spline([[0, 0], [1, 0]])
    with pytest.raises(trajopt.InvalidWaypointsError, match="trajopt.Path .* ThesisSpline"):
        trajopt.time_parametrize(spline)


def test_trajectory_times_must_increase():
    with pytest.raises(trajopt.InvalidWaypointsError, match="strictly increasing from 0"):
        trajopt.Trajectory([0, 1, 1], [0, 1, 2], [0] * 3, [0] * 3, [0] * 3, [0] * 3)
    with pytest.raises(trajopt.InvalidWaypointsError, match="Trajectory y must have 2 knots"):
        trajopt.Trajectory([0, 1], [0, 1], [0], [0, 0], [0, 0], [0, 0])


def test_waypoints_off_free_cells():
    grid = type("G", (), {"free": np.array([[True, False]]), "dx": 1.0, "dy": 1.0,
                          "origin": (0.0, 0.0)})()
    with pytest.raises(trajopt.InvalidWaypointsError, match=r"point 1 \[1.0, 0.0\] does not"):
        trajopt.segment_boxes(grid, [[0, 0], [1, 0]])
    grid.free = np.ones((1, 3), bool)
    with pytest.raises(trajopt.InvalidWaypointsError, match="4-adjacent cells; points 0 and 1"):
        trajopt.segment_boxes(grid, [[0, 0], [2, 0]])
    with pytest.raises(trajopt.InvalidLimitsError, match=r"margin must be below half the cell"):
        trajopt.segment_boxes(grid, [[0, 0], [1, 0]], margin=0.5)
