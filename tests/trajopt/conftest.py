"""Small hand-built tours for the trajopt tests (independent of covplan)."""

from __future__ import annotations

import pytest
from trajopt_tours import make_grid, snake_cells, to_world, tour_8x8_cells


@pytest.fixture
def thesis_room():
    """The thesis 4 x 4 m room: 5x5 waypoints 0.67 m apart from (0.67, 0.67), and its snake tour."""
    grid = make_grid(5, 5, 0.67, 0.67, origin=(0.67, 0.67))
    return grid, to_world(snake_cells(5, 5), 0.67, 0.67, origin=(0.67, 0.67))


@pytest.fixture
def room_8x8():
    grid = make_grid(8, 8, 0.5, 0.5)
    return grid, to_world(tour_8x8_cells(), 0.5, 0.5)
