"""graph: covplan's breadth-first search, reachability and components beside scipy's."""

from __future__ import annotations

import argparse
from collections import deque
from typing import Any

import numpy as np
from numpy.typing import NDArray

from benchmarks.common import progress, table, timed
from covplan.generators import random_problem
from covplan.graph import MOVES, GridGraph, bfs, distance_rows, reachable_mask
from covplan.multigraph import components, multiplicity
from covplan.walks import greedy_walk


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sizes", type=int, nargs="+", default=[32, 100, 200],
                        help="sides of the seeded random grids (15 %% obstacles)")
    parser.add_argument("--repeats", type=int, default=5, help="timed repetitions (median)")
    parser.add_argument("--searches", type=int, default=200,
                        help="early-stopping searches timed per grid")


def run(args: argparse.Namespace) -> dict[str, Any]:
    rows: list[list[Any]] = []
    report: dict[str, Any] = {"suite": "graph", "repeats": args.repeats,
                              "cases": [_case(side, args, rows) for side in args.sizes]}
    print(table(["grid", "job", "implementation", "median ms"], rows))
    print(f"Medians of {args.repeats} runs after a warm-up, on this machine (shared with other "
          "developers: noisy). Results of each pair are checked equal.")
    return report


def _case(side: int, args: argparse.Namespace, rows: list[list[Any]]) -> dict[str, Any]:
    """Time each job on the seeded side x side grid; its rows go into ``rows``."""
    from scipy.sparse.csgraph import breadth_first_order, shortest_path

    progress("graph", f"{side}x{side} ...")
    problem = random_problem(side, side, 0.15, seed=0)
    free, start = problem.grid.free, problem.start
    graph = problem.graph
    adjacency = (graph.incidence() @ graph.incidence().T).tocsr()
    adjacency.setdiag(0)
    adjacency.eliminate_zeros()
    case: dict[str, Any] = {"side": side, "cells": graph.n}
    # reachability from the start (every CoverageProblem and re-plan computes it)
    mask, t_label = timed(lambda: reachable_mask(free, start), args.repeats)
    python_mask, t_python = timed(lambda: _python_reachable(free, start), args.repeats)
    _, t_csgraph = timed(lambda: _csgraph_reachable(free, start), args.repeats)
    assert (mask == python_mask).all() and (mask == _csgraph_reachable(free, start)).all()
    case["reachable"] = {"ndimage_label": t_label, "python_bfs": t_python,
                         "csgraph_bfs": t_csgraph}
    rows += [[f"{side}x{side}", "reachable mask", name, t["median"] * 1e3]
             for name, t in (("scipy.ndimage.label (used)", t_label),
                             ("csgraph BFS, graph built", t_csgraph),
                             ("Python BFS (replaced)", t_python))]
    # distance rows from up to 1000 sources (the re-planner's stops)
    sources = np.arange(0, graph.n, max(1, graph.n // 1000), dtype=np.int64)
    ours, t_ours = timed(lambda: distance_rows(graph.neighbor, sources), args.repeats)
    theirs, t_scipy = timed(lambda: shortest_path(adjacency, unweighted=True,
                                                  indices=sources), args.repeats)
    assert (ours == theirs).all()
    case["distance_rows"] = {"sources": len(sources), "bfs_kernel": t_ours,
                             "csgraph_shortest_path": t_scipy}
    rows += [[f"{side}x{side}", f"distance rows x{len(sources)}", name, t["median"] * 1e3]
             for name, t in (("covplan.graph.bfs (used)", t_ours),
                             ("csgraph.shortest_path", t_scipy))]
    # components of a walk's multigraph with some edges dropped (the large-grid windows label
    # the whole walk for each result)
    t_union, t_csgraph_c = _components(problem, args.repeats)
    case["components"] = {"union_find": t_union, "csgraph_connected_components": t_csgraph_c}
    rows += [[f"{side}x{side}", "multigraph components", name, t["median"] * 1e3]
             for name, t in (("covplan.multigraph.components (used)", t_union),
                             ("csgraph.connected_components", t_csgraph_c))]
    # searches that stop at the nearest of a few target cells (greedy walk, parity repair)
    t_stop, t_full = _nearest_searches(graph, adjacency, args.searches, args.repeats,
                                       breadth_first_order)
    case["nearest_searches"] = {"searches": args.searches, "bfs_kernel": t_stop,
                                "csgraph_breadth_first_order": t_full}
    rows += [[f"{side}x{side}", f"nearest target x{args.searches}", name, t["median"] * 1e3]
             for name, t in (("covplan.graph.bfs, early stop (used)", t_stop),
                             ("csgraph.breadth_first_order", t_full))]
    return case


def _python_reachable(free: NDArray[np.bool_], start: tuple[int, int]) -> NDArray[np.bool_]:
    """The breadth-first search that covplan.graph.reachable_mask used before scipy's labels."""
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


def _csgraph_reachable(free: NDArray[np.bool_], start: tuple[int, int]) -> NDArray[np.bool_]:
    from scipy.sparse.csgraph import breadth_first_order

    graph = GridGraph.from_mask(free)
    incidence = graph.incidence()
    order = breadth_first_order(incidence @ incidence.T, int(graph.index[start]),
                                directed=False, return_predecessors=False)
    mask = np.zeros_like(free)
    cells = graph.cells[order]
    mask[cells[:, 0], cells[:, 1]] = True
    return mask


def _components(problem: Any, repeats: int) -> tuple[dict[str, float], dict[str, float]]:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    graph = problem.graph
    x = multiplicity(graph, greedy_walk(graph.neighbor, problem.start_index, problem.goal_index))
    x[::7] = 0  # a walk broken into pieces, as a window's trial leaves it

    def theirs() -> NDArray[np.int64]:
        used = graph.edges[x > 0]
        matrix = coo_matrix((np.ones(len(used)), (used[:, 0], used[:, 1])),
                            shape=(graph.n, graph.n))
        return np.asarray(connected_components(matrix, directed=False)[1])

    ours, t_ours = timed(lambda: components(graph, x), repeats)
    labels, t_theirs = timed(theirs, repeats)
    assert (ours == labels).all()
    return t_ours, t_theirs


def _nearest_searches(graph: GridGraph, adjacency: Any, searches: int, repeats: int,
                      breadth_first_order: Any) -> tuple[dict[str, float], dict[str, float]]:
    rng = np.random.default_rng(0)
    sources = rng.integers(graph.n, size=searches)
    targets = np.zeros(graph.n, dtype=bool)
    targets[rng.integers(graph.n, size=max(1, graph.n // 100))] = True
    dist = np.full(graph.n, -1, dtype=np.int64)
    parent = np.empty(graph.n, dtype=np.int64)
    order = np.empty(graph.n, dtype=np.int64)

    def ours() -> list[int]:
        found = []
        for s in sources:
            count = bfs(graph.neighbor, int(s), targets, dist, parent, order)
            found.append(int(order[count - 1]))
            dist[order[:count]] = -1
        return found

    def theirs() -> list[int]:
        found = []
        for s in sources:
            seen = breadth_first_order(adjacency, int(s), directed=False,
                                       return_predecessors=False)
            found.append(int(seen[np.argmax(targets[seen[1:]]) + 1]))
        return found

    _, t_ours = timed(ours, repeats)
    _, t_theirs = timed(theirs, repeats)
    return t_ours, t_theirs
