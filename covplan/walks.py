"""Cover walks built and repaired as edge multiplicities: the large-grid method's start walks.

A greedy walk (Warnsdorff's rule with breadth-first jumps), the rounding of a linear relaxation
with its parity repaired and its components joined, and a walk with a box of edges replaced by
such a rounding (the kicks of ``"lns"``). Each returns a connected multigraph whose degrees are
odd exactly at the terminals (see :mod:`covplan.multigraph`).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from covplan.graph import bfs, push, route_to
from covplan.multigraph import connect, patch
from covplan.problem import CoverageProblem


def rounded_relaxation(problem: CoverageProblem, x_lp: NDArray[np.float64]) -> NDArray[np.int64]:
    """A connected walk's multiplicities from the relaxation's solution: round, repair parity by
    flipping shortest paths between odd cells, then patch and join the components."""
    return _repaired(problem, np.clip(np.rint(x_lp), 0, 2).astype(np.int64))


def spliced(problem: CoverageProblem, x: NDArray[np.int64], x_lp: NDArray[np.float64],
            box: NDArray[np.bool_]) -> NDArray[np.int64]:
    """The walk ``x`` with the edges inside ``box`` (a cell mask) taken from the rounded
    relaxation ``x_lp``, repaired into a connected walk as in :func:`rounded_relaxation`."""
    edges = problem.graph.edges
    inside = box[edges[:, 0]] & box[edges[:, 1]]
    y = x.copy()
    y[inside] = np.clip(np.rint(x_lp[inside]), 0, 2)
    return _repaired(problem, y)


def _repaired(problem: CoverageProblem, x: NDArray[np.int64]) -> NDArray[np.int64]:
    graph = problem.graph
    odd = (graph.degree(x) - problem.terminals()) % 2 == 1
    _pair_odd_cells(graph.neighbor, graph.edge_of, x, odd)
    return connect(graph, patch(graph, x))


@njit(cache=True)
def _pair_odd_cells(neighbor: NDArray[np.int64], edge_of: NDArray[np.int64], x: NDArray[np.int64],
                    odd: NDArray[np.bool_]) -> None:  # pragma: no cover - compiled
    """Flip every edge of a shortest path from each odd cell to its nearest odd cell: -1 where
    used, +1 where not, which fixes both ends' parity and no other cell's."""
    n = neighbor.shape[0]
    left = odd.copy()  # odd cells not yet paired: where each search stops
    dist = np.full(n, -1, dtype=np.int64)
    parent = np.empty(n, dtype=np.int64)
    order = np.empty(n, dtype=np.int64)
    route = np.empty(n, dtype=np.int64)
    for source in range(n):
        if not left[source]:
            continue
        left[source] = False
        count = bfs(neighbor, source, left, dist, parent, order)
        found = order[count - 1]
        steps = route_to(parent, source, found, route)
        dist[order[:count]] = -1
        u = source
        for i in range(steps):
            v = route[i]
            for k in range(4):
                if neighbor[u, k] == v:
                    e = edge_of[u, k]
                    x[e] += -1 if x[e] >= 1 else 1
            u = v
        left[found] = False


@njit(cache=True)
def greedy_walk(neighbor: NDArray[np.int64], start: int, goal: int) -> NDArray[np.int64]:
    """To the unvisited 4-neighbour with the fewest unvisited neighbours (Warnsdorff's rule),
    else along a breadth-first shortest path to the nearest unvisited cell, and at the end to
    the goal (cell indices)."""
    n = neighbor.shape[0]
    unvisited = np.ones(n, dtype=np.bool_)
    open_around = np.zeros(n, dtype=np.int64)  # unvisited neighbours of each cell
    for u in range(n):
        for k in range(4):
            if neighbor[u, k] >= 0:
                open_around[u] += 1
    walk = np.empty(4 * n + 8, dtype=np.int64)
    length = 0
    dist = np.full(n, -1, dtype=np.int64)
    parent = np.empty(n, dtype=np.int64)
    order = np.empty(n, dtype=np.int64)
    route = np.empty(n, dtype=np.int64)
    current = start
    remaining = n
    while True:
        if unvisited[current]:
            unvisited[current] = False
            remaining -= 1
            for k in range(4):
                w = neighbor[current, k]
                if w >= 0:
                    open_around[w] -= 1
        walk = push(walk, length, current)
        length += 1
        if remaining == 0:
            break
        best, best_key = -1, 1 << 30
        for k in range(4):
            v = neighbor[current, k]
            if v >= 0 and unvisited[v]:
                key = open_around[v] + (8 if v == goal else 0)
                if key < best_key:
                    best, best_key = v, key
        if best >= 0:
            current = best
            continue
        # breadth-first search for the nearest unvisited cell, then walk there
        count = bfs(neighbor, current, unvisited, dist, parent, order)
        steps = route_to(parent, current, order[count - 1], route)
        dist[order[:count]] = -1
        for i in range(steps - 1):
            walk = push(walk, length, route[i])
            length += 1
        current = route[steps - 1]
    if current != goal:
        at_goal = np.zeros(n, dtype=np.bool_)
        at_goal[goal] = True
        count = bfs(neighbor, current, at_goal, dist, parent, order)
        steps = route_to(parent, current, goal, route)
        out = np.empty(length + steps, dtype=np.int64)
        out[:length] = walk[:length]
        out[length:] = route[:steps]
        return out
    return walk[:length].copy()
