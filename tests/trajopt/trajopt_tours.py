"""Hand-built tours and random grid walks shared by the trajopt tests (independent of covplan)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from hypothesis import strategies as st


def snake_cells(rows: int, cols: int) -> list[tuple[int, int]]:
    """Boustrophedon tour: rows alternate direction, from (0, 0)."""
    return [(r, c) for r in range(rows) for c in (range(cols) if r % 2 == 0 else range(cols)[::-1])]


def tour_8x8_cells() -> list[tuple[int, int]]:
    """A 65-waypoint cover walk of the 8x8 grid from (0, 0) to (7, 7): snake over rows 0-5, zigzag
    over columns in rows 6-7, then one revisit (a U-turn at (6, 7))."""
    cells = snake_cells(6, 8)
    for c in range(8):
        cells += [(6, c), (7, c)] if c % 2 == 0 else [(7, c), (6, c)]
    return cells + [(7, 7)]


def to_world(cells, dx: float, dy: float, origin=(0.0, 0.0)) -> np.ndarray:
    rc = np.asarray(cells, dtype=float)
    return np.column_stack([origin[0] + rc[:, 1] * dx, origin[1] + rc[:, 0] * dy])


def make_grid(rows: int, cols: int, dx: float, dy: float, origin=(0.0, 0.0), blocked=()):
    free = np.ones((rows, cols), dtype=bool)
    for r, c in blocked:
        free[r, c] = False
    return SimpleNamespace(free=free, dx=dx, dy=dy, origin=origin, shape=free.shape)


DIRS = [(0, 1), (1, 0), (0, -1), (-1, 0)]


@st.composite
def grid_walks(draw, min_size=2, max_size=12):
    """A 4-adjacent walk (U-turns allowed) with random spacing, in metres, and its cells."""
    n = draw(st.integers(min_size, max_size))
    cells = [(0, 0)]
    for k in draw(st.lists(st.integers(0, 3), min_size=n - 1, max_size=n - 1)):
        r, c = cells[-1]
        cells.append((r + DIRS[k][0], c + DIRS[k][1]))
    dx = draw(st.floats(0.2, 2.0))
    dy = draw(st.floats(0.2, 2.0))
    return to_world(cells, dx, dy), cells, dx, dy


@st.composite
def free_waypoints(draw):
    """Points anywhere in the plane, consecutive ones at least 0.05 m apart."""
    n = draw(st.integers(2, 10))
    pts = [np.zeros(2)]
    for _ in range(n - 1):
        angle = draw(st.floats(-np.pi, np.pi))
        step = draw(st.floats(0.05, 3.0))
        pts.append(pts[-1] + step * np.array([np.cos(angle), np.sin(angle)]))
    return np.array(pts)


REL = 1e-9


def check_limits(traj, limits) -> None:
    """Every drive limit holds at every knot and on every knot interval."""
    knots = traj.knots
    left, right = traj.wheel_speeds()
    assert np.all(np.abs(left) <= limits.wheel_speed * (1 + REL))
    assert np.all(np.abs(right) <= limits.wheel_speed * (1 + REL))
    al, ar = traj.wheel_accelerations()
    assert np.all(np.abs(al) <= limits.wheel_accel * (1 + REL))
    assert np.all(np.abs(ar) <= limits.wheel_accel * (1 + REL))
    assert np.all(np.abs(knots.v) <= limits.v_max * (1 + REL))
    assert np.all(np.abs(knots.w) <= limits.w_max * (1 + REL))
