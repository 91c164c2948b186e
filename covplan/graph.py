"""The sparse graph of a problem's cells: index maps, 4-neighbour edges, CSR adjacency.

Solvers work on cell indices 0..n-1 (row-major order of the covered cells) instead of (row, col).
"""

from __future__ import annotations

from collections import deque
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
        dist = np.full(self.n, -1, dtype=np.int64)
        dist[source] = 0
        queue = deque([source])
        while queue:
            u = queue.popleft()
            for v in self.neighbor[u]:
                if v >= 0 and dist[v] < 0:
                    dist[v] = dist[u] + 1
                    queue.append(v)
        return dist

    def shortest_path(self, source: int, target: int) -> list[int]:
        """A shortest list of cell indices from ``source`` to ``target``, both included."""
        dist = self.bfs_distances(target)
        if dist[source] < 0:
            raise ValueError(f"cell {target} is unreachable from cell {source}")
        path = [source]
        while path[-1] != target:
            u = path[-1]
            path.append(next(int(v) for v in self.neighbor[u] if v >= 0 and dist[v] == dist[u] - 1))
        return path


def reachable_mask(free: NDArray[np.bool_], start: tuple[int, int]) -> NDArray[np.bool_]:
    """Free cells 4-connected to ``start``."""
    rows, cols = free.shape
    seen = np.zeros_like(free)
    seen[start] = True
    queue = deque([start])
    while queue:
        r, c = queue.popleft()
        for dr, dc in MOVES:
            nr, nc = r + int(dr), c + int(dc)
            if 0 <= nr < rows and 0 <= nc < cols and free[nr, nc] and not seen[nr, nc]:
                seen[nr, nc] = True
                queue.append((nr, nc))
    return seen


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
