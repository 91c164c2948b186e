"""Free-space corridors derived from a coverage grid.

Only the grid attributes ``free`` (2-D bool, ``[row, col]``, row 0 at the bottom), ``dx``, ``dy``
and ``origin`` are used, so any object with them works (``covplan.Grid`` does). A cell covers the
rectangle of half-size ``dx/2`` by ``dy/2`` around its waypoint ``(x0 + col dx, y0 + row dy)``.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt._checks import as_waypoints, positive
from trajopt.errors import InvalidLimitsError, InvalidWaypointsError

FloatArray = NDArray[np.float64]


class GridLike(Protocol):
    """What trajopt needs of a grid: the free mask, the spacing and the origin."""

    free: Any
    dx: float
    dy: float
    origin: Any


def cells_of(grid: GridLike, points: ArrayLike) -> NDArray[np.int64]:
    """(row, col) of the cell each point lies over (nearest waypoint), as a (k, 2) int array.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> g = SimpleNamespace(free=np.ones((2, 2), bool), dx=1.0, dy=1.0, origin=(0.0, 0.0))
    >>> cells_of(g, [[0.9, 0.2]]).tolist()
    [[0, 1]]
    """
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    x0, y0 = (float(v) for v in grid.origin)
    col = np.floor((pts[:, 0] - x0) / grid.dx + 0.5).astype(np.int64)
    row = np.floor((pts[:, 1] - y0) / grid.dy + 0.5).astype(np.int64)
    return np.column_stack([row, col])


def on_free_cells(grid: GridLike, points: ArrayLike) -> NDArray[np.bool_]:
    """Whether each point lies over a free cell of ``grid`` (outside the grid counts as blocked).

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> g = SimpleNamespace(free=np.array([[True, False]]), dx=1.0, dy=1.0, origin=(0.0, 0.0))
    >>> on_free_cells(g, [[0.2, 0.0], [1.0, 0.0], [5.0, 0.0]]).tolist()
    [True, False, False]
    """
    free = np.asarray(grid.free, dtype=bool)
    cells = cells_of(grid, points)
    inside = (
        (cells[:, 0] >= 0)
        & (cells[:, 0] < free.shape[0])
        & (cells[:, 1] >= 0)
        & (cells[:, 1] < free.shape[1])
    )
    result = np.zeros(len(cells), dtype=bool)
    result[inside] = free[cells[inside, 0], cells[inside, 1]]
    return result


def segment_boxes(grid: GridLike, waypoints: ArrayLike, margin: float = 0.0) -> FloatArray:
    """Axis-aligned box around each pair of consecutive waypoints: the union of their two cells.

    Two 4-adjacent free cells form a 1 x 2 rectangle that holds no obstacle, so a point inside the
    box of its segment is over a free cell. Each box is shrunk by ``margin`` on every side.

    Returns
    -------
    ndarray, shape (k - 1, 4)
        ``[x_lo, x_hi, y_lo, y_hi]`` per segment.

    Raises
    ------
    InvalidWaypointsError
        If a waypoint is not over a free cell or two consecutive waypoints are not in the same or
        4-adjacent cells.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> g = SimpleNamespace(free=np.ones((1, 2), bool), dx=1.0, dy=1.0, origin=(0.0, 0.0))
    >>> segment_boxes(g, [[0, 0], [1, 0]]).tolist()
    [[-0.5, 1.5, -0.5, 0.5]]
    """
    pts = as_waypoints(waypoints)
    margin = positive(margin, "margin", allow_zero=True)
    if margin >= min(grid.dx, grid.dy) / 2:
        raise InvalidLimitsError(
            f"margin must be below half the cell size ({min(grid.dx, grid.dy) / 2}), got {margin}"
        )
    free = on_free_cells(grid, pts)
    if not np.all(free):
        bad = int(np.flatnonzero(~free)[0])
        raise InvalidWaypointsError(
            f"waypoints must lie over free cells; point {bad} {pts[bad].tolist()} does not"
        )
    cells = cells_of(grid, pts)
    jumps = np.abs(np.diff(cells, axis=0)).sum(axis=1)
    if np.any(jumps > 1):
        bad = int(np.flatnonzero(jumps > 1)[0])
        raise InvalidWaypointsError(
            f"consecutive waypoints must be in 4-adjacent cells; points {bad} and {bad + 1} are in "
            f"cells {cells[bad].tolist()} and {cells[bad + 1].tolist()}"
        )
    x0, y0 = (float(v) for v in grid.origin)
    lo = np.minimum(cells[:-1], cells[1:])
    hi = np.maximum(cells[:-1], cells[1:])
    half_x, half_y = grid.dx / 2.0 - margin, grid.dy / 2.0 - margin
    return np.column_stack(
        [
            x0 + lo[:, 1] * grid.dx - half_x,
            x0 + hi[:, 1] * grid.dx + half_x,
            y0 + lo[:, 0] * grid.dy - half_y,
            y0 + hi[:, 0] * grid.dy + half_y,
        ]
    )


def in_boxes(points: ArrayLike, boxes: ArrayLike, tol: float = 0.0) -> NDArray[np.bool_]:
    """Whether each point lies inside its own box ``[x_lo, x_hi, y_lo, y_hi]`` (within ``tol``).

    Examples
    --------
    >>> in_boxes([[0.5, 0.5]], [[0, 1, 0, 1]]).tolist()
    [True]
    """
    p = np.atleast_2d(np.asarray(points, dtype=float))
    b = np.atleast_2d(np.asarray(boxes, dtype=float))
    return (
        (p[:, 0] >= b[:, 0] - tol)
        & (p[:, 0] <= b[:, 1] + tol)
        & (p[:, 1] >= b[:, 2] - tol)
        & (p[:, 1] <= b[:, 3] + tol)
    )
