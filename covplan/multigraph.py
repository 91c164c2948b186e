"""Cover walks as edge multiplicities, and back.

A walk from s to g that visits every cell is the same thing as a connected multigraph on the cells
whose degrees are even except at s and g (Euler's theorem); its cost is the number of edges plus
one. Exact and large-grid solvers search over edge multiplicities ``x`` (one int per
``graph.edges`` row, 0, 1 or 2 suffice) and turn the result into a walk here.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import NDArray

from covplan.graph import GridGraph


def components(graph: GridGraph, x: NDArray[np.int64]) -> NDArray[np.int64]:
    """Label of the connected component of each cell in the multigraph ``x``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    used = graph.edges[x > 0]
    adjacency = coo_matrix((np.ones(len(used)), (used[:, 0], used[:, 1])), shape=(graph.n,) * 2)
    return connected_components(adjacency, directed=False)[1].astype(np.int64)


def edge_ids(graph: GridGraph) -> dict[tuple[int, int], int]:
    """Map from an ordered cell-index pair (u < v) to its row in ``graph.edges``."""
    return {(int(u), int(v)): k for k, (u, v) in enumerate(graph.edges)}


def connect(graph: GridGraph, x: NDArray[np.int64], start: int) -> NDArray[np.int64]:
    """Join the components of ``x`` by doubled shortest paths, keeping every degree's parity.

    Grows the component of ``start``: a breadth-first search from all its cells finds the nearest
    cell of another component, and each edge of that path is added twice. Returns a new array.
    """
    x = x.copy()
    label = components(graph, x)
    ids = edge_ids(graph)
    joined = label == label[start]
    while not joined.all():
        parent = np.full(graph.n, -1, dtype=np.int64)
        queue = deque(np.flatnonzero(joined).tolist())
        seen = joined.copy()
        reached = -1
        while reached < 0:
            u = queue.popleft()
            for v in graph.neighbor[u]:
                if v >= 0 and not seen[v]:
                    seen[v], parent[v] = True, u
                    if not joined[v]:
                        reached = int(v)
                        break
                    queue.append(int(v))
        v = reached
        while not joined[v]:
            u = int(parent[v])
            x[ids[(min(u, v), max(u, v))]] += 2
            joined |= label == label[v]
            v = u
    x[x >= 3] -= 2  # still connected (the edge stays), same parity
    return x


def patch(graph: GridGraph, x: NDArray[np.int64]) -> NDArray[np.int64]:
    """Merge components of ``x`` at no extra cost by swapping parallel edges of unit squares.

    Where a unit square has two opposite sides used by different components, one copy of each is
    replaced by the other two sides: degrees and the edge count stay the same, and the swap is kept
    when it lowers the number of components (the classic subtour patching move). Returns a new
    array; what this cannot join is left to :func:`connect`.
    """
    x = x.copy()
    label = components(graph, x)
    ids = edge_ids(graph)
    north, east = graph.neighbor[:, 0], graph.neighbor[:, 1]
    squares = [(u, int(north[u]), int(east[u]), int(east[north[u]])) for u in range(graph.n)
               if north[u] >= 0 and east[u] >= 0 and east[north[u]] >= 0]
    merged = True
    while merged and label.max() > 0:
        merged = False
        for u, a, b, c in squares:
            for (p1, p2), (q1, q2) in (((u, b), (a, c)), ((u, a), (b, c))):
                e1, e2 = ids[(p1, p2)], ids[(q1, q2)]
                if x[e1] == 0 or x[e2] == 0 or label[p1] == label[q1]:
                    continue
                y = x.copy()
                y[[e1, e2]] -= 1
                y[[ids[(min(p1, q1), max(p1, q1))], ids[(min(p2, q2), max(p2, q2))]]] += 1
                relabel = components(graph, y)
                if relabel.max() < label.max():
                    x, label, merged = y, relabel, True
                    break
    x[x >= 3] -= 2
    return x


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
    for k in np.flatnonzero(x):
        u, v = graph.edges[k]
        for _ in range(int(x[k])):
            incident[u].append(int(k))
            incident[v].append(int(k))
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
        a, b = graph.edges[k]
        stack.append(int(b if a == u else a))
    return walk[::-1]
