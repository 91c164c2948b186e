"""The sparse graph of a problem's cells: index maps, 4-neighbour edges, CSR adjacency.

Solvers work on cell indices 0..n-1 (row-major order of the covered cells) instead of (row, col).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

# Von Neumann moves as (d_row, d_col): north (up a row), east, south, west.
MOVES = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)], dtype=np.int64)


@dataclass(frozen=True, eq=False)
class GridGraph:
    """Cells to cover and their 4-adjacency.

    Attributes
    ----------
    cells : (n, 2) int array of (row, col), row-major.
    index : int array of the grid's shape: the index of each cell, -1 where not covered.
    edges : (m, 2) int array of index pairs (u < v) of 4-adjacent cells.
    neighbor : (n, 4) int array: the index of the neighbour in each direction of ``MOVES``, or -1.
    edge_of : (n, 4) int array: the row of ``edges`` joining a cell to that neighbour, or -1.
    """

    cells: NDArray[np.int64]
    index: NDArray[np.int64]
    edges: NDArray[np.int64]
    neighbor: NDArray[np.int64]
    edge_of: NDArray[np.int64]

    @classmethod
    def from_mask(cls, mask: NDArray[np.bool_]) -> GridGraph:
        rows, cols = mask.shape
        cells = np.argwhere(mask).astype(np.int64)
        index = np.full(mask.shape, -1, dtype=np.int64)
        index[cells[:, 0], cells[:, 1]] = np.arange(len(cells))
        neighbor = np.full((len(cells), 4), -1, dtype=np.int64)
        for k, (dr, dc) in enumerate(MOVES):
            r, c = cells[:, 0] + dr, cells[:, 1] + dc
            inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
            neighbor[inside, k] = index[r[inside], c[inside]]
        # east and north neighbours give each edge once, with u < v
        pairs = [np.column_stack([np.arange(len(cells)), neighbor[:, k]]) for k in (1, 0)]
        edges = np.concatenate(pairs)
        ids = np.full(len(edges), -1, dtype=np.int64)
        ids[edges[:, 1] >= 0] = np.arange(int((edges[:, 1] >= 0).sum()))
        edges = edges[edges[:, 1] >= 0]
        edge_of = np.full((len(cells), 4), -1, dtype=np.int64)
        edge_of[:, 1], edge_of[:, 0] = ids[: len(cells)], ids[len(cells):]
        for k, back in ((3, 1), (2, 0)):  # west and south edges are the neighbours' east and north
            has = neighbor[:, k] >= 0
            edge_of[has, k] = edge_of[neighbor[has, k], back]
        return cls(cells=cells, index=index, edges=edges, neighbor=neighbor, edge_of=edge_of)

    @property
    def n(self) -> int:
        return len(self.cells)

    def incidence(self) -> Any:
        """Cell-by-edge incidence matrix (scipy CSR, n x m, ones)."""
        from scipy.sparse import csr_matrix

        m = len(self.edges)
        rows = self.edges.T.ravel()
        cols = np.concatenate([np.arange(m), np.arange(m)])
        return csr_matrix((np.ones(2 * m), (rows, cols)), shape=(self.n, m))

    def degree(self, x: NDArray[np.int64]) -> NDArray[np.int64]:
        """Degree of each cell in the multigraph with multiplicity ``x`` per edge."""
        return np.bincount(self.edges.ravel(), weights=np.repeat(x, 2),
                           minlength=self.n).astype(np.int64)

    def colour(self) -> NDArray[np.int64]:
        """Chessboard colour (row + col) mod 2 of each cell."""
        return (self.cells.sum(axis=1) % 2).astype(np.int64)

    def bfs_distances(self, source: int) -> NDArray[np.int64]:
        """Steps from ``source`` to every cell (-1 where unreachable)."""
        return distance_rows(self.neighbor, np.array([source], dtype=np.int64))[0].astype(np.int64)


def reachable_mask(free: NDArray[np.bool_], start: tuple[int, int]) -> NDArray[np.bool_]:
    """Free cells 4-connected to ``start``.

    scipy's connected-component labelling (C, 4-connectivity): 0.27 ms on the 200x200 benchmark
    grid, where scipy's csgraph search (the graph built) took 29 ms and the breadth-first search
    in Python that this replaced 371 ms (``python -m benchmarks graph``).
    """
    from scipy.ndimage import label

    labels, _ = label(free)
    return np.asarray(labels == labels[start]) & free


@njit(cache=True)
def bfs(neighbor: NDArray[np.int64], source: int, stop: NDArray[np.bool_], dist: NDArray[Any],
        parent: NDArray[np.int64], order: NDArray[np.int64]) -> int:  # pragma: no cover
    """Breadth-first search from ``source`` over the neighbour table: the one search of covplan.

    Writes the steps from ``source`` into ``dist`` (which must hold -1 on every cell: callers
    that search again reset ``dist[order[:count]]``), each reached cell's predecessor into
    ``parent`` and the cells in the order reached (neighbours in ``MOVES`` order) into
    ``order``. Stops as soon as it reaches a cell where ``stop`` is True, the last of ``order``.
    Returns the number of cells reached.

    Compiled (numba) rather than scipy's: the large-grid walks and the re-planner call it
    thousands of times per plan, and ``python -m benchmarks graph`` measured scipy slower at
    both jobs on the 200x200 grid: 1029 distance rows 5.5 s by ``csgraph.shortest_path`` against
    1.2 s, and 200 searches for the nearest of a few targets 358 ms by
    ``csgraph.breadth_first_order`` (it has no early stop) against 0.47 ms.
    """
    dist[source] = 0
    parent[source] = -1
    order[0] = source
    head, tail = 0, 1
    while head < tail:
        u = order[head]
        head += 1
        for k in range(4):
            v = neighbor[u, k]
            if v >= 0 and dist[v] < 0:
                dist[v] = dist[u] + 1
                parent[v] = u
                order[tail] = v
                tail += 1
                if stop[v]:
                    return tail
    return tail


@njit(cache=True, nogil=True)
def distance_rows(neighbor: NDArray[np.int64],
                  sources: NDArray[np.int64]) -> NDArray[np.int32]:  # pragma: no cover
    """Breadth-first steps from each source to every cell (-1 where unreachable), one row per
    source."""
    n = neighbor.shape[0]
    rows = np.full((sources.shape[0], n), -1, dtype=np.int32)
    never = np.zeros(n, dtype=np.bool_)
    parent = np.empty(n, dtype=np.int64)
    order = np.empty(n, dtype=np.int64)
    for i in range(sources.shape[0]):
        bfs(neighbor, sources[i], never, rows[i], parent, order)
    return rows


@njit(cache=True)
def route_to(parent: NDArray[np.int64], source: int, target: int,
             route: NDArray[np.int64]) -> int:  # pragma: no cover - compiled
    """The cells after ``source`` up to ``target`` along the ``parent`` links of a search from
    ``source``, written into ``route`` in walking order; returns their number."""
    steps = 0
    v = target
    while v != source:
        route[steps] = v
        steps += 1
        v = parent[v]
    route[:steps] = route[:steps][::-1].copy()
    return steps


@njit(cache=True)
def walk_through(stops: NDArray[np.int64], rows: NDArray[Any], row_of: NDArray[np.int64],
                 neighbor: NDArray[np.int64], prefer: NDArray[np.bool_],
                 skip_crossed: bool) -> NDArray[np.int64]:  # pragma: no cover - compiled
    """The walk through the cells ``stops`` in order, joined by shortest paths: the one
    order-to-walk step of covplan.

    ``rows[row_of[i]]`` holds the steps from every cell to ``stops[i]``. Each step goes to the
    first neighbour (in ``MOVES`` order) that keeps the path shortest, or to one in ``prefer``
    that is not yet on the walk where there is one. With ``skip_crossed`` a stop other than the
    last that the walk has already crossed adds nothing (it must be in ``prefer``, which is how
    crossed cells are told). A repeated stop in a row adds nothing.
    """
    left = prefer.copy()
    total = 1
    for i in range(stops.shape[0] - 1):
        total += rows[row_of[i + 1], stops[i]]
    walk = np.empty(total, dtype=np.int64)
    u = stops[0]
    walk[0] = u
    left[u] = False
    length = 1
    m = stops.shape[0]
    for k in range(1, m):
        if skip_crossed and k < m - 1 and not left[stops[k]]:
            continue
        row = rows[row_of[k]]
        while u != stops[k]:
            step = -1
            for j in range(4):
                v = neighbor[u, j]
                if v >= 0 and row[v] == row[u] - 1 and (step < 0 or (left[v] and not left[step])):
                    step = v
            u = step
            left[u] = False
            walk[length] = u
            length += 1
    return walk[:length].copy()


@njit(cache=True)
def push(buffer: NDArray[np.int64], length: int, value: int) -> NDArray[np.int64]:
    """Write ``value`` at ``buffer[length]``, doubling the buffer when full; returns the buffer
    (a new one when it grew). For walks of unknown length built in compiled loops."""
    if length == buffer.shape[0]:
        grown = np.empty(2 * buffer.shape[0], dtype=np.int64)
        grown[:length] = buffer
        buffer = grown
    buffer[length] = value
    return buffer
