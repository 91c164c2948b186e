"""Seeded problem generators for tests and benchmarks: random obstacles, rooms with doors."""

from __future__ import annotations

import numpy as np

from covplan.errors import CovplanError
from covplan.grid import Grid
from covplan.problem import CoverageProblem
from covplan.seeds import generator
from covplan.types import Seed


def random_problem(rows: int, cols: int, obstacles: float = 0.15,
                   seed: Seed = None) -> CoverageProblem:
    """A rows x cols grid whose cells are blocked independently with probability ``obstacles``.

    The walk covers the largest 4-connected region, from its bottom-left-most cell to its
    top-right-most cell (the thesis's corners when nothing blocks them); cells cut off from it are
    skipped.

    Examples
    --------
    >>> p = random_problem(16, 16, 0.15, seed=1)
    >>> p.grid.shape, p.n_cells > 150
    ((16, 16), True)
    """
    if rows < 1 or cols < 1:
        raise CovplanError(f"rows and cols must be positive, got {rows} x {cols}")
    if not 0.0 <= obstacles < 1.0:
        raise CovplanError(f"obstacles must be a probability in [0, 1), got {obstacles!r}")
    rng = generator(seed)
    free = rng.random((rows, cols)) >= obstacles
    if not free.any():
        free[0, 0] = True
    return _largest_region_problem(free)


def room_problem(rows: int, cols: int, room_size: int = 8, door_width: int = 2,
                 seed: Seed = None) -> CoverageProblem:
    """A floor of square rooms of ``room_size`` cells separated by one-cell walls, each wall
    between neighbouring rooms pierced by a door of ``door_width`` cells at a random place.

    Examples
    --------
    >>> p = room_problem(17, 17, room_size=8, seed=0)
    >>> p.n_cells < 17 * 17
    True
    """
    if room_size < 1 or not 1 <= door_width <= room_size:
        raise CovplanError(f"need room_size >= 1 and 1 <= door_width <= room_size, got "
                           f"{room_size} and {door_width}")
    rng = generator(seed)
    free = np.ones((rows, cols), dtype=bool)
    pitch = room_size + 1
    free[room_size::pitch, :] = False
    free[:, room_size::pitch] = False
    for wall in range(room_size, rows, pitch):  # horizontal walls: a door per room above
        for left in range(0, cols, pitch):
            width = min(room_size, cols - left)
            at = left + int(rng.integers(0, max(1, width - door_width + 1)))
            free[wall, at:at + door_width] = True
    for wall in range(room_size, cols, pitch):  # vertical walls: a door per room beside
        for bottom in range(0, rows, pitch):
            height = min(room_size, rows - bottom)
            at = bottom + int(rng.integers(0, max(1, height - door_width + 1)))
            free[at:at + door_width, wall] = True
    return _largest_region_problem(free)


def _largest_region_problem(free: np.ndarray) -> CoverageProblem:
    from scipy.ndimage import label

    labels, count = label(free)  # 4-connectivity by default
    sizes = np.bincount(labels.ravel())[1:]
    region = labels == 1 + int(np.argmax(sizes))
    cells = np.argwhere(region)
    first = cells[np.lexsort((cells[:, 1], cells[:, 0]))[0]]
    last = cells[np.lexsort((-cells[:, 1], -cells[:, 0]))[0]]
    return CoverageProblem(Grid(free), (int(first[0]), int(first[1])),
                           (int(last[0]), int(last[1])), skip_unreachable=True)
