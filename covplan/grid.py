"""The connectivity grid of waypoints (thesis section 4.2.2)."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from covplan.errors import InvalidGridError
from covplan.types import Cell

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
        return cls(np.ones((rows, cols), dtype=bool), dx=dx, dy=dy, origin=(dx, dy))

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
