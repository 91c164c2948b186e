"""The connectivity grid of waypoints (thesis section 4.2.2)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from covplan.errors import InvalidGridError
from covplan.types import Cell

MAX_ROOM_CELLS = 10_000_000
"""Most waypoints :meth:`Grid.from_room` makes (a 3162 x 3162 grid; the planners' distance rows
would already need far more memory): a larger request is refused before anything is allocated."""

FREE_SYMBOL = "."
BLOCKED_SYMBOL = "#"


class Grid:
    """A rectangular grid of waypoints, some of them blocked by known obstacles.

    Parameters
    ----------
    free : array_like of bool, shape (rows, cols)
        ``free[row, col]`` is True where the waypoint is free. Row 0 is the BOTTOM row and column 0
        the LEFT column, as in the thesis figures.
    dx, dy : float
        Spacing of the waypoints in metres along x (columns) and y (rows).
    origin : (float, float)
        World position (x, y) of cell (0, 0) in metres.

    Examples
    --------
    >>> import numpy as np
    >>> grid = Grid(np.ones((2, 3), dtype=bool), dx=0.5)
    >>> grid.shape, grid.n_free
    ((2, 3), 6)
    >>> grid.to_world([(1, 2)]).tolist()
    [[1.0, 1.0]]
    """

    def __init__(
        self,
        free: ArrayLike,
        dx: float = 1.0,
        dy: float = 1.0,
        origin: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        self.free: NDArray[np.bool_] = _checked_free(free)
        self.free.setflags(write=False)
        self.dx = _checked_spacing("dx", dx)
        self.dy = _checked_spacing("dy", dy)
        self.origin = _checked_origin(origin)

    @classmethod
    def from_ascii(cls, text: str, dx: float = 1.0, dy: float = 1.0,
                   origin: tuple[float, float] = (0.0, 0.0)) -> Grid:
        """Build a grid from ASCII art: first line = TOP row, ``.`` free, ``#`` blocked.

        Blank lines around the drawing and spaces at the ends of lines are ignored.

        Examples
        --------
        >>> Grid.from_ascii('''
        ... ..#
        ... ...
        ... ''').free[1].tolist()
        [True, True, False]
        """
        if not isinstance(text, str):
            raise InvalidGridError(f"text must be a str, got {type(text).__name__}")
        lines = [line.strip() for line in text.strip().splitlines()]
        if not lines or not lines[0]:
            raise InvalidGridError("text must hold at least one row of '.' and '#', got nothing")
        width = len(lines[0])
        for number, line in enumerate(lines, start=1):
            if len(line) != width:
                raise InvalidGridError(
                    f"text rows must all have the same length: line {number} has {len(line)} "
                    f"symbols, line 1 has {width}"
                )
            for column, symbol in enumerate(line, start=1):
                if symbol not in (FREE_SYMBOL, BLOCKED_SYMBOL):
                    raise InvalidGridError(
                        f"text may only hold '.' (free) and '#' (blocked): line {number}, "
                        f"column {column} holds {symbol!r}"
                    )
        free = np.array([[s == FREE_SYMBOL for s in line] for line in reversed(lines)])
        return cls(free, dx=dx, dy=dy, origin=origin)

    @classmethod
    def from_room(cls, width: float = 4.0, height: float = 4.0, dx: float = 0.67,
                  dy: float = 0.67) -> Grid:
        """The thesis ControlApp grid: waypoints every dx, dy inside a width x height room.

        Waypoints lie at x = dx, 2 dx, ... strictly inside the walls (Figure 3.3).

        Examples
        --------
        >>> g = Grid.from_room(4.0, 4.0, 0.67, 0.67)
        >>> g.shape, g.to_world([(0, 0), (4, 4)]).round(2).ravel().tolist()
        ((5, 5), [0.67, 0.67, 3.35, 3.35])
        """
        for name, size in (("width", width), ("height", height)):
            if not (math.isfinite(size) and size > 0):
                raise InvalidGridError(f"{name} must be a positive finite number, got {size!r}")
        dx, dy = _checked_spacing("dx", dx), _checked_spacing("dy", dy)
        cols = math.ceil(width / dx - 1e-9) - 1
        rows = math.ceil(height / dy - 1e-9) - 1
        if cols < 1 or rows < 1:
            raise InvalidGridError(
                f"the room ({width} x {height} m) must be wider than one spacing "
                f"(dx={dx}, dy={dy}) to hold a waypoint"
            )
        if rows * cols > MAX_ROOM_CELLS:
            raise InvalidGridError(
                f"the room ({width} x {height} m at dx={dx}, dy={dy}) needs {rows} x {cols} "
                f"waypoints, more than MAX_ROOM_CELLS = {MAX_ROOM_CELLS}"
            )
        return cls(np.ones((rows, cols), dtype=bool), dx=dx, dy=dy, origin=(dx, dy))

    @classmethod
    def from_ros_map(cls, yaml_path: str | Path, cell_m: float, robot_radius_m: float) -> Grid:
        """The waypoint grid of a ROS ``map_server`` map (YAML beside a PGM or PNG image).

        Reads ``image``, ``resolution``, ``origin``, ``negate``, ``occupied_thresh``,
        ``free_thresh`` and ``mode`` (trinary, scale, raw). Waypoints lie every ``cell_m`` metres
        at the centres of squares laid from the map's origin, so :meth:`to_world` gives the map's
        metres; a waypoint is free only where a robot of radius ``robot_radius_m`` can stand
        clear of occupied and unknown space and drive half-way to each free neighbour. The rules
        are spelled out in :mod:`covplan.maps`.

        Examples
        --------
        >>> from importlib import resources
        >>> ward = resources.files("covplan") / "data/maps/ward.yaml"
        >>> grid = Grid.from_ros_map(ward, cell_m=0.5, robot_radius_m=0.2)
        >>> grid.shape, grid.origin
        ((18, 22), (-0.25, -0.25))
        """
        from covplan.maps import cells_from_ros_map

        free, origin = cells_from_ros_map(yaml_path, cell_m, robot_radius_m)
        return cls(free, dx=cell_m, dy=cell_m, origin=origin)

    @classmethod
    def from_image(cls, path: str | Path, resolution: float, cell_m: float,
                   robot_radius_m: float, origin: tuple[float, float] = (0.0, 0.0),
                   negate: bool = False, occupied_thresh: float = 0.65,
                   free_thresh: float = 0.196) -> Grid:
        """The waypoint grid of a floor-plan image at ``resolution`` metres per pixel.

        Dark is occupied and light free (``negate`` swaps them), with the thresholds of
        :meth:`from_ros_map`; ``origin`` is the world position of the image's lower-left corner.

        Examples
        --------
        >>> from importlib import resources
        >>> plan = resources.files("covplan") / "data/maps/ward.pgm"
        >>> Grid.from_image(plan, resolution=0.05, cell_m=1.0, robot_radius_m=0.2).shape
        (9, 11)
        """
        from covplan.maps import cells_from_image

        free, first = cells_from_image(path, resolution, cell_m, robot_radius_m, origin=origin,
                                       negate=negate, occupied_thresh=occupied_thresh,
                                       free_thresh=free_thresh)
        return cls(free, dx=cell_m, dy=cell_m, origin=first)

    def to_ros_map(self, yaml_path: str | Path, path: ArrayLike | None = None,
                   resolution: float | None = None) -> Path:
        """Write the grid as a ``map_server`` map (YAML + PGM beside it), a walk drawn over it.

        Free cells are white, blocked ones black and the walk ``path`` (cells, as in
        ``CoverageResult.path``) a grey line, in the frame of :meth:`to_world`, so the map lies
        over the one it came from in RViz or Foxglove. ``resolution`` defaults to a tenth of the
        spacing. Returns the YAML path.

        Examples
        --------
        >>> import tempfile, pathlib
        >>> grid = Grid.from_ascii("..#\\n...", dx=0.5, dy=0.5)
        >>> out = grid.to_ros_map(pathlib.Path(tempfile.mkdtemp()) / "plan.yaml")
        >>> Grid.from_ros_map(out, cell_m=0.5, robot_radius_m=0.0) == grid
        True
        """
        from covplan.maps import write_ros_map

        return write_ros_map(self.free, (self.dx, self.dy), self.origin, yaml_path,
                             None if path is None else self.to_world(path), resolution)

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
        return (int(self.free.shape[0]), int(self.free.shape[1]))

    @property
    def n_free(self) -> int:
        """Number of free cells."""
        return int(self.free.sum())

    def contains(self, cell: Cell) -> bool:
        """True when ``cell`` lies inside the grid (free or not)."""
        return 0 <= cell[0] < self.shape[0] and 0 <= cell[1] < self.shape[1]

    def is_free(self, cell: Cell) -> bool:
        """True when ``cell`` is inside the grid and free."""
        return self.contains(cell) and bool(self.free[cell])

    def to_world(self, cells: ArrayLike) -> NDArray[np.float64]:
        """World positions (x, y) in metres of cells given as (row, col) pairs, shape (k, 2)."""
        rc = np.asarray(cells, dtype=float).reshape(-1, 2)
        x = self.origin[0] + rc[:, 1] * self.dx
        y = self.origin[1] + rc[:, 0] * self.dy
        return np.column_stack([x, y])

    def to_cell(self, xy: ArrayLike, *, clip: bool = True) -> NDArray[np.int64]:
        """The nearest cell (row, col) of each world point (x, y) in metres (``xy`` of shape
        (k, 2), or one point): the inverse of :meth:`to_world`, an int array of shape (k, 2).

        Each axis rounds to the nearest waypoint (a point half-way between two rounds to the even
        index, as ``numpy.rint``). Outside the grid: with ``clip`` (the default) a point takes the
        nearest cell of the grid, each index clipped to its range; with ``clip=False`` the index is
        returned as it falls, so it may lie outside the grid (check with :meth:`contains`).
        Blocked cells are returned like free ones.

        Examples
        --------
        >>> grid = Grid.from_room(4.0, 4.0, 0.67, 0.67)
        >>> grid.to_cell([(0.7, 0.6), (3.3, 1.4)]).tolist()
        [[0, 0], [1, 4]]
        >>> grid.to_cell([(-5.0, 9.0)]).tolist(), grid.to_cell([(-5.0, 9.0)], clip=False).tolist()
        ([[4, 0]], [[12, -8]])
        """
        points = np.asarray(xy, dtype=float)
        if points.ndim == 1 and points.size == 2:
            points = points.reshape(1, 2)
        if points.ndim != 2 or points.shape[1] != 2:
            raise InvalidGridError(f"xy must be (x, y) points of shape (k, 2), got {points.shape}")
        if not np.all(np.isfinite(points)):
            raise InvalidGridError(f"xy must be finite, got {points[~np.isfinite(points)][0]!r}")
        index = np.rint((points - self.origin) / (self.dx, self.dy))[:, ::-1].astype(np.int64)
        if clip:
            index = np.clip(index, 0, np.array(self.shape) - 1)
        return index

    def to_ascii(self) -> str:
        """The grid as ASCII art, TOP row first (the inverse of :meth:`from_ascii`)."""
        return "\n".join(
            "".join(FREE_SYMBOL if f else BLOCKED_SYMBOL for f in row) for row in self.free[::-1]
        )

    def thesis_number(self, cell: Cell) -> int:
        """The thesis's waypoint number of a cell (Figures 5.1 and 5.8a).

        Numbering is boustrophedon from 1 at the bottom-left: even rows (from the bottom) run left
        to right, odd rows right to left; blocked cells are numbered too.

        Examples
        --------
        >>> g = Grid.from_room()
        >>> g.thesis_number((0, 0)), g.thesis_number((1, 0)), g.thesis_number((4, 4))
        (1, 10, 25)
        """
        if not self.contains(cell):
            raise InvalidGridError(f"cell must lie inside the {self.shape} grid, got {cell}")
        row, col = int(cell[0]), int(cell[1])
        cols = self.shape[1]
        return row * cols + (col if row % 2 == 0 else cols - 1 - col) + 1

    def cell_of_thesis_number(self, number: int) -> Cell:
        """The cell that carries thesis waypoint ``number`` (inverse of :meth:`thesis_number`)."""
        rows, cols = self.shape
        if not 1 <= number <= rows * cols:
            raise InvalidGridError(f"number must be in 1..{rows * cols}, got {number}")
        row, offset = divmod(number - 1, cols)
        return (row, offset if row % 2 == 0 else cols - 1 - offset)

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, Grid) and np.array_equal(self.free, other.free)
                and (self.dx, self.dy, self.origin) == (other.dx, other.dy, other.origin))

    def __hash__(self) -> int:
        return hash((self.free.tobytes(), self.shape, self.dx, self.dy, self.origin))

    def __repr__(self) -> str:
        return (f"Grid(shape={self.shape}, free={self.n_free}, dx={self.dx}, dy={self.dy}, "
                f"origin={self.origin})")


def _checked_free(free: ArrayLike) -> NDArray[np.bool_]:
    array = np.asarray(free)
    if array.ndim != 2:
        raise InvalidGridError(f"free must be a 2-D array [row, col], got {array.ndim}-D "
                               f"with shape {array.shape}")
    if array.size == 0:
        raise InvalidGridError(f"free must not be empty, got shape {array.shape}")
    if array.dtype == np.bool_:
        result = array.copy()
    elif array.dtype.kind == "f" and np.isnan(array).any():
        raise InvalidGridError("free must be boolean, got a float array that contains NaN")
    elif array.dtype.kind in "iu" and np.isin(array, (0, 1)).all():
        result = array.astype(bool)
    else:
        raise InvalidGridError(f"free must be boolean (or 0/1 integers), got dtype {array.dtype}")
    if not result.any():
        raise InvalidGridError("free must hold at least one free cell, got none")
    return result


def _checked_spacing(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InvalidGridError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise InvalidGridError(f"{name} must be a positive finite number of metres, got {value!r}")
    return float(value)


def _checked_origin(origin: Iterable[float]) -> tuple[float, float]:
    values = tuple(origin)
    if len(values) != 2 or not all(isinstance(v, (int, float, np.number)) and math.isfinite(v)
                                   for v in values):
        raise InvalidGridError(f"origin must be two finite numbers (x, y), got {origin!r}")
    return (float(values[0]), float(values[1]))
