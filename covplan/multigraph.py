"""Cover walks as edge multiplicities, and back.

A walk from s to g that visits every cell is the same thing as a connected multigraph on the cells
whose degrees are even except at s and g (Euler's theorem); its cost is the number of edges plus
one. Exact and large-grid solvers search over edge multiplicities ``x`` (one int per
``graph.edges`` row, 0, 1 or 2 suffice) and turn the result into a walk here.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from covplan.graph import GridGraph


def components(graph: GridGraph, x: NDArray[np.int64]) -> NDArray[np.int64]:
    """Label (0, 1, ... in order of the lowest cell) of the connected component of each cell in
    the multigraph ``x``.

    Union-find compiled with numba: the large-grid windows call it for every trial, and
    ``python -m benchmarks graph`` measured it 0.44 ms on a 200x200 walk where scipy's
    ``csgraph.connected_components`` (the same labels) took 6.1 ms with its sparse matrix built.
    """
    return _label_kernel(graph.edges, np.asarray(x), graph.n)


@njit(cache=True)
def _label_kernel(edges: NDArray[np.int64], x: NDArray[Any], n: int
                  ) -> NDArray[np.int64]:  # pragma: no cover - compiled
    parent = np.arange(n)
    for k in range(edges.shape[0]):
        if x[k] > 0:
            a, b = _find(parent, edges[k, 0]), _find(parent, edges[k, 1])
            if a != b:
                parent[max(a, b)] = min(a, b)
    label = np.empty(n, dtype=np.int64)
    count = 0
    for u in range(n):
        root = _find(parent, u)
        if root == u:
            label[u] = count
            count += 1
        else:
            label[u] = label[root]
    return label


def edge_ids(graph: GridGraph) -> dict[tuple[int, int], int]:
    """Map from an ordered cell-index pair (u < v) to its row in ``graph.edges``."""
    return {(int(u), int(v)): k for k, (u, v) in enumerate(graph.edges)}


def connect(graph: GridGraph, x: NDArray[np.int64]) -> NDArray[np.int64]:
    """Join the components of ``x`` by doubling grid edges between them (+2 each), keeping every
    degree's parity.

    The components partition the cells and the grid is connected, so some grid edge always joins
    two components: a spanning tree of such edges (Kruskal with union-find) joins them all.
    Returns a new array.
    """
    x = x.copy()
    _connect_kernel(graph.edges, x, components(graph, x))
    return x


@njit(cache=True)
def _find(parent: NDArray[np.int64], a: int) -> int:  # pragma: no cover - compiled
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@njit(cache=True)
def _connect_kernel(edges: NDArray[np.int64], x: NDArray[np.int64],
                    label: NDArray[np.int64]) -> None:  # pragma: no cover - compiled
    parent = np.arange(label.max() + 1)
    for k in range(edges.shape[0]):
        a, b = _find(parent, label[edges[k, 0]]), _find(parent, label[edges[k, 1]])
        if a != b:
            parent[a] = b
            x[k] += 2
    for k in range(x.shape[0]):
        if x[k] >= 3:
            x[k] -= 2


def patch(graph: GridGraph, x: NDArray[np.int64], budget: int = 400) -> NDArray[np.int64]:
    """Merge components of ``x`` at no extra cost by swapping parallel edges of unit squares.

    Where a unit square has two opposite sides used by different components, one copy of each is
    replaced by the other two sides: degrees and the edge count stay the same (the classic subtour
    patching move). The swap joins the two components unless both sides were bridges (used once,
    with no other way round); a breadth-first search of at most ``budget`` cells looks for that
    other way. Returns a new array; what this cannot join is left to :func:`connect`.
    """
    x = x.copy()
    label = components(graph, x)
    if label.max() > 0:
        _patch_kernel(graph.neighbor, graph.edge_of, x, label, budget)
    return x


@njit(cache=True)
def _patch_kernel(neighbor: NDArray[np.int64], edge_of: NDArray[np.int64], x: NDArray[np.int64],
                  label: NDArray[np.int64], budget: int) -> None:  # pragma: no cover - compiled
    n = neighbor.shape[0]
    parent = np.arange(label.max() + 1)
    stamp = np.zeros(n, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    mark = 0
    merged = True
    while merged:
        merged = False
        for u in range(n):
            a, b = neighbor[u, 0], neighbor[u, 1]  # north and east
            if a < 0 or b < 0 or neighbor[a, 1] < 0:
                continue
            c = neighbor[a, 1]
            # (side, side, replacement, replacement): bottom/top by left/right, and the reverse
            for pair in range(2):
                if pair == 0:
                    p1, p2, q1, q2 = u, b, a, c
                    e1, e2, f1, f2 = edge_of[u, 1], edge_of[a, 1], edge_of[u, 0], edge_of[b, 0]
                else:
                    p1, p2, q1, q2 = u, a, b, c
                    e1, e2, f1, f2 = edge_of[u, 0], edge_of[b, 0], edge_of[u, 1], edge_of[a, 1]
                if x[e1] == 0 or x[e2] == 0:
                    continue
                ra, rb = _find(parent, label[p1]), _find(parent, label[q1])
                if ra == rb:
                    continue
                # Without a side the two components each split at most in two, and the new
                # sides join the halves crosswise: all of it stays one piece unless both sides
                # were bridges.
                mark += 1
                if x[e1] == 1 and not _detour(neighbor, edge_of, x, p1, p2, e1, stamp, mark,
                                              queue, budget):
                    mark += 1
                    if x[e2] == 1 and not _detour(neighbor, edge_of, x, q1, q2, e2, stamp, mark,
                                                  queue, budget):
                        continue
                x[e1] -= 1
                x[e2] -= 1
                x[f1] += 1
                x[f2] += 1
                parent[ra] = rb
                merged = True
                break
    for k in range(x.shape[0]):
        if x[k] >= 3:
            x[k] -= 2


@njit(cache=True)
def _detour(neighbor: NDArray[np.int64], edge_of: NDArray[np.int64], x: NDArray[np.int64],
            source: int, target: int, skip: int, stamp: NDArray[np.int64], mark: int,
            queue: NDArray[np.int64], budget: int) -> bool:  # pragma: no cover - compiled
    """Whether the support of ``x`` joins ``source`` to ``target`` without edge ``skip``, found
    by a breadth-first search of at most ``budget`` cells."""
    head, tail = 0, 1
    queue[0] = source
    stamp[source] = mark
    while head < tail and tail < budget:
        u = queue[head]
        head += 1
        for k in range(4):
            v = neighbor[u, k]
            e = edge_of[u, k]
            if v < 0 or e == skip or x[e] == 0 or stamp[v] == mark:
                continue
            if v == target:
                return True
            stamp[v] = mark
            queue[tail] = v
            tail += 1
    return False


def multiplicity(graph: GridGraph, walk: NDArray[np.int64] | list[int]) -> NDArray[np.int64]:
    """Edge multiplicities of a walk given as cell indices, reduced to 1 or 2 per used edge."""
    ids = edge_ids(graph)
    x = np.zeros(len(graph.edges), dtype=np.int64)
    for u, v in zip(walk[:-1], walk[1:], strict=True):
        x[ids[(min(u, v), max(u, v))]] += 1
    x[x >= 3] = 2 - x[x >= 3] % 2
    return x


def euler_walk(graph: GridGraph, x: NDArray[np.int64], start: int) -> list[int]:
    """An Euler trail of the connected multigraph ``x`` from ``start`` (Hierholzer's algorithm).

    With odd degrees at ``start`` and one other cell the trail ends there; with all degrees even it
    is a closed walk back to ``start``.
    """
    incident: list[list[int]] = [[] for _ in range(graph.n)]
    for e in np.flatnonzero(x).tolist():
        p, q = graph.edges[e].tolist()
        for _ in range(int(x[e])):
            incident[p].append(e)
            incident[q].append(e)
    left = x.astype(np.int64).copy()
    pointer = [0] * graph.n
    stack, walk = [start], []
    while stack:
        u = stack[-1]
        while pointer[u] < len(incident[u]) and left[incident[u][pointer[u]]] == 0:
            pointer[u] += 1
        if pointer[u] == len(incident[u]):
            walk.append(stack.pop())
            continue
        k = incident[u][pointer[u]]
        left[k] -= 1
        a, b = (int(c) for c in graph.edges[k])
        stack.append(int(b if a == u else a))
    return walk[::-1]
