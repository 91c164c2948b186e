"""Coverage problems and the validity check of a cover walk."""

from __future__ import annotations

from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from covplan.errors import InvalidPathError, InvalidProblemError
from covplan.graph import GridGraph, reachable_mask
from covplan.grid import Grid
from covplan.types import Cell

_MAX_LISTED = 12


class CoverageProblem:
    """Visit every free cell reachable from ``start``, from ``start`` to ``goal`` (section 4.2.1).

    Parameters
    ----------
    grid : Grid
    start, goal : (row, col)
        Free cells. They may coincide (a closed tour); the thesis uses distinct corners.
    skip_unreachable : bool
        Free cells that no 4-connected walk from ``start`` reaches make the problem infeasible and
        raise :class:`InvalidProblemError` listing them; with True they are left out instead.

    Examples
    --------
    >>> p = CoverageProblem(Grid.from_room(), start=(0, 0), goal=(4, 4))
    >>> p.n_cells
    25
    """

    def __init__(self, grid: Grid, start: Cell, goal: Cell, *,
                 skip_unreachable: bool = False) -> None:
        if not isinstance(grid, Grid):
            raise InvalidProblemError(f"grid must be a covplan.Grid, got {type(grid).__name__}")
        self.grid = grid
        self.start = checked_cell(grid, "start", start)
        self.goal = checked_cell(grid, "goal", goal)
        self.cover_mask = reachable_mask(grid.free, self.start)
        if not self.cover_mask[self.goal]:
            raise InvalidProblemError(f"goal {self.goal} is unreachable from start {self.start}")
        unreachable = np.argwhere(grid.free & ~self.cover_mask)
        if len(unreachable) and not skip_unreachable:
            listed = ", ".join(str(_cell(c)) for c in unreachable[:_MAX_LISTED])
            extra = len(unreachable) - _MAX_LISTED
            more = f" and {extra} more" if extra > 0 else ""
            raise InvalidProblemError(
                f"{len(unreachable)} free cells are unreachable from start {self.start}: "
                f"{listed}{more}; pass skip_unreachable=True to leave them out"
            )
        self.cover_mask.setflags(write=False)
        self.skipped = [_cell(c) for c in unreachable]

    @cached_property
    def graph(self) -> GridGraph:
        """The cells to cover and their adjacency, indexed 0..n-1."""
        return GridGraph.from_mask(self.cover_mask)

    @property
    def n_cells(self) -> int:
        """Number of cells the walk must visit."""
        return int(self.cover_mask.sum())

    @property
    def start_index(self) -> int:
        return int(self.graph.index[self.start])

    @property
    def goal_index(self) -> int:
        return int(self.graph.index[self.goal])

    def terminals(self) -> NDArray[np.int64]:
        """Per cell: 1 at start and at goal (2 where they coincide), else 0."""
        t = np.zeros(self.n_cells, dtype=np.int64)
        t[self.start_index] += 1
        t[self.goal_index] += 1
        return t

    def length_m(self, path: ArrayLike) -> float:
        """Metres driven along a walk of 4-adjacent cells: dx per column step, dy per row step."""
        steps = np.abs(np.diff(np.asarray(path).reshape(-1, 2), axis=0))
        return float(steps[:, 1].sum() * self.grid.dx + steps[:, 0].sum() * self.grid.dy)

    def __repr__(self) -> str:
        return f"CoverageProblem({self.grid!r}, start={self.start}, goal={self.goal})"


def validate_path(problem: CoverageProblem, path: ArrayLike) -> None:
    """Raise :class:`InvalidPathError` unless ``path`` is a valid cover walk of ``problem``.

    A valid walk starts at ``problem.start``, ends at ``problem.goal``, moves in 4-adjacent steps,
    stays on free cells inside the grid and visits every cell of the problem.

    Examples
    --------
    >>> p = CoverageProblem(Grid.from_ascii("..\\n.."), start=(0, 0), goal=(1, 0))
    >>> validate_path(p, [(0, 0), (0, 1), (1, 1), (1, 0)])
    >>> validate_path(p, [(0, 0), (1, 0)])
    Traceback (most recent call last):
    ...
    covplan.errors.InvalidPathError: path misses 2 cells: (0, 1), (1, 1)
    """
    cells = np.asarray(path)
    if cells.ndim != 2 or cells.shape[1:] != (2,) or len(cells) == 0:
        raise InvalidPathError(f"path must be a non-empty (k, 2) array of (row, col), "
                               f"got shape {cells.shape}")
    if cells.dtype.kind not in "iu":
        raise InvalidPathError(f"path cells must be integers, got dtype {cells.dtype}")
    if _cell(cells[0]) != problem.start:
        raise InvalidPathError(f"path must start at {problem.start}, starts at {_cell(cells[0])}")
    if _cell(cells[-1]) != problem.goal:
        raise InvalidPathError(f"path must end at {problem.goal}, ends at {_cell(cells[-1])}")
    rows, cols = problem.grid.shape
    outside = (cells[:, 0] < 0) | (cells[:, 0] >= rows) | (cells[:, 1] < 0) | (cells[:, 1] >= cols)
    if outside.any():
        k = int(np.argmax(outside))
        raise InvalidPathError(f"path leaves the {rows}x{cols} grid at step {k}: {_cell(cells[k])}")
    blocked = ~problem.grid.free[cells[:, 0], cells[:, 1]]
    if blocked.any():
        k = int(np.argmax(blocked))
        raise InvalidPathError(f"path steps on an obstacle at step {k}: {_cell(cells[k])}")
    jumps = np.abs(np.diff(cells, axis=0)).sum(axis=1) != 1
    if jumps.any():
        k = int(np.argmax(jumps))
        raise InvalidPathError(f"path jumps from {_cell(cells[k])} to {_cell(cells[k + 1])} at "
                               f"step {k + 1}: consecutive cells must be 4-adjacent")
    seen = np.zeros(problem.grid.shape, dtype=bool)
    seen[cells[:, 0], cells[:, 1]] = True
    missed = np.argwhere(problem.cover_mask & ~seen)
    if len(missed):
        listed = ", ".join(str(_cell(c)) for c in missed[:_MAX_LISTED])
        raise InvalidPathError(f"path misses {len(missed)} cells: {listed}")


def checked_cell(grid: Grid, name: str, cell: Any, allowed: NDArray[np.bool_] | None = None,
                 why: str = "is on an obstacle") -> Cell:
    """``cell`` as a (row, col) tuple, or :class:`InvalidProblemError` naming ``name`` unless it
    is a pair of integers inside ``grid`` where ``allowed`` (default: the free cells) holds;
    ``why`` says what the message says otherwise."""
    try:
        values = tuple(cell)
    except TypeError:
        values = ()
    if len(values) != 2 or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool)
                                   for v in values):
        raise InvalidProblemError(f"{name} must be a (row, col) pair of integers, got {cell!r}")
    result = (int(values[0]), int(values[1]))
    if not grid.contains(result):
        raise InvalidProblemError(f"{name} {result} lies outside the {grid.shape[0]}x"
                                  f"{grid.shape[1]} grid")
    if not (grid.free if allowed is None else allowed)[result]:
        raise InvalidProblemError(f"{name} {result} {why}")
    return result


def _cell(values: Any) -> Cell:
    return (int(values[0]), int(values[1]))
