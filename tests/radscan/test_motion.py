"""Legs: approach, spline pieces and holds."""

from __future__ import annotations

import numpy as np
import pytest

import covplan
import trajopt
from radscan.motion import WHEEL_HEADROOM, TimeLaw, make_leg


def test_leg_starts_where_the_robot_stands_and_follows_the_cells() -> None:
    grid = covplan.Grid.from_room(2.0, 2.0, 0.5, 0.5)
    cells = np.array([[0, 0], [0, 1], [0, 2], [1, 2]])
    leg = make_leg(1, cells, grid, np.array([1.5, 1.5, 0.0]), TimeLaw(0.1, 0.255))
    kinds = [m.kind for m in leg.moves]
    assert kinds[:3] == ["rotate", "track", "rotate"]  # turn, straight to the start, turn
    straight, follow = leg.moves[1], leg.moves[3]
    assert not straight.route and follow.route
    np.testing.assert_allclose(straight.xy[0], [1.5, 1.5])
    np.testing.assert_allclose(straight.xy[-1], [0.5, 0.5], atol=1e-9)
    # the followed reference passes every waypoint of the route
    for wp in leg.waypoints:
        assert np.min(np.hypot(*(follow.xy - wp).T)) < 0.01


def test_time_law_keeps_the_wheels_within_their_headroom() -> None:
    grid = covplan.Grid.from_room(2.0, 2.0, 0.5, 0.5)
    cells = np.array([[0, 0], [0, 1], [1, 1], [1, 0], [2, 0]])
    leg = make_leg(1, cells, grid, np.array([0.5, 0.5, 0.0]), TimeLaw(0.3, 0.255))
    for move in leg.moves:
        if move.kind == "track":
            wheels = np.abs(move.speed[:, None] + np.outer(move.turn_rate, [-1, 1]) * 0.255 / 2)
            assert wheels.max() <= WHEEL_HEADROOM * 0.2 + 1e-6
            assert move.speed.max() <= 0.3 + 1e-9


def test_u_turn_is_cut_into_pieces_with_a_turn_in_place() -> None:
    grid = covplan.Grid.from_room(2.0, 2.0, 0.5, 0.5)
    cells = np.array([[0, 0], [0, 1], [0, 0]])
    leg = make_leg(1, cells, grid, np.array([0.5, 0.5, 0.0]), TimeLaw(0.1, 0.255))
    assert [m.kind for m in leg.moves] == ["rotate", "track", "rotate", "track"]
    assert leg.moves[2].heading == pytest.approx(np.pi) or leg.moves[2].heading == pytest.approx(
        -np.pi)


def test_one_cell_leg_holds_for_its_dwell() -> None:
    grid = covplan.Grid.from_room(2.0, 2.0, 0.5, 0.5)
    law = TimeLaw(0.1, 0.255, dwell=trajopt.Dwell(stop_s=12.0))
    leg = make_leg(2, np.array([[1, 1]]), grid, np.array([1.0, 1.0, 0.0]), law)
    assert [m.kind for m in leg.moves] == ["hold"] and leg.duration_s == 12.0
    assert make_leg(2, np.array([[1, 1]]), grid, np.zeros(3), TimeLaw(0.1, 0.255)).moves == []
