"""Shared strategies and helpers for the covplan tests."""

from __future__ import annotations

from collections import deque

import numpy as np
from hypothesis import strategies as st

import covplan


@st.composite
def problems(draw: st.DrawFn, max_side: int = 8, max_cells: int | None = None,
             obstacle_max: float = 0.35) -> covplan.CoverageProblem:
    """Random grids with random obstacles, start and goal on the start's component."""
    rows = draw(st.integers(1, max_side))
    cols = draw(st.integers(2 if rows == 1 else 1, max_side))
    density = draw(st.floats(0.0, obstacle_max))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    free = rng.random((rows, cols)) >= density
    cells = np.argwhere(free)
    if len(cells) < 2:
        free[:] = True
        cells = np.argwhere(free)
    start = tuple(int(v) for v in cells[draw(st.integers(0, len(cells) - 1))])
    grid = covplan.Grid(free)
    component = covplan.CoverageProblem(grid, start, start, skip_unreachable=True)
    reach = component.graph.cells
    if max_cells is not None and len(reach) > max_cells:
        # the cells nearest the start by BFS distance: a connected ball around it
        near = np.argsort(component.graph.bfs_distances(component.start_index), kind="stable")
        reach = reach[near[:max_cells]]
        free = np.zeros_like(free)
        free[reach[:, 0], reach[:, 1]] = True
        grid = covplan.Grid(free)
    goal = tuple(int(v) for v in reach[draw(st.integers(0, len(reach) - 1))])
    return covplan.CoverageProblem(grid, start, goal, skip_unreachable=True)


def brute_force_cost(problem: covplan.CoverageProblem) -> int:
    """Minimum cover-walk cost by breadth-first search over (cell, visited set) states."""
    graph = problem.graph
    n, s, g = graph.n, problem.start_index, problem.goal_index
    full = (1 << n) - 1
    start_state = (s, 1 << s)
    dist = {start_state: 1}
    queue = deque([start_state])
    while queue:
        u, seen = queue.popleft()
        if u == g and seen == full:
            return dist[(u, seen)]
        for v in graph.neighbor[u]:
            if v < 0:
                continue
            state = (int(v), seen | (1 << int(v)))
            if state not in dist:
                dist[state] = dist[(u, seen)] + 1
                queue.append(state)
    raise AssertionError("no cover walk exists")
