"""Library peers for the benchmark: what a user would run instead of covplan.

A cover walk from s to g is an open travelling-salesman path with fixed ends on the grid's
shortest-path metric: visit the cells in some order, joining each to the next by a shortest path.
Each peer gets the distance matrix between the problem's cells, returns an order (s first, g last),
and :func:`tour_to_walk` expands it back to a cell walk, which :func:`solve_peer` validates.

- ``"ortools-routing"``: OR-Tools routing, one vehicle with start depot s and end depot g,
  path-cheapest-arc start and guided local search until the time limit.
- ``"lkh3"``: LKH-3 through the ``elkai`` package, on the closed tour with a dummy node tied to s
  and g at zero cost and to every other node at a prohibitive one.
- ``"cpsat-circuit"``: OR-Tools CP-SAT with one ``add_circuit`` constraint over every ordered pair
  of cells and the arc g -> s forced: exact, with a proven bound on the time limit.

The packages are imported inside the functions that use them: OR-Tools is a core dependency,
``elkai`` comes with the ``bench`` extra (:data:`REQUIRES` names each peer's package).
They are not registered as ``covplan.solve`` methods: they are outside references, kept here so
the benchmark and the tests drive them in one way.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from covplan.bounds import lower_bound
from covplan.errors import CovplanError
from covplan.graph import distance_rows, walk_through
from covplan.problem import CoverageProblem, validate_path
from covplan.result import CoverageResult
from covplan.types import Status

Order = NDArray[np.int64]


@functools.lru_cache(maxsize=1)
def distance_matrix(problem: CoverageProblem) -> NDArray[np.int64]:
    """Steps of a shortest 4-connected walk between every pair of the problem's cells.

    Read-only, and kept for the last problem asked: a peer's solve and the expansion of its tour
    share one N^2 build.

    Examples
    --------
    >>> import covplan
    >>> d = distance_matrix(covplan.load_instance("thesis-5x5"))
    >>> d.shape, int(d[0, 24])
    ((25, 25), 8)
    """
    graph = problem.graph
    dist = distance_rows(graph.neighbor, np.arange(graph.n)).astype(np.int64)
    dist.setflags(write=False)
    return dist


def tour_to_walk(problem: CoverageProblem, order: Any,
                 dist: NDArray[np.int64] | None = None) -> NDArray[np.int64]:
    """Expand an order of cell indices (start first, goal last, every cell once; the start again
    at the end when it is also the goal) into a walk of cell indices joined by shortest paths.

    Examples
    --------
    >>> import covplan
    >>> p = covplan.CoverageProblem(covplan.Grid.from_ascii("..\\n.."), (0, 0), (0, 1))
    >>> tour_to_walk(p, [0, 2, 3, 1]).tolist()
    [0, 2, 3, 1]
    """
    order = np.asarray(order, dtype=np.int64)
    n, s, g = problem.graph.n, problem.start_index, problem.goal_index
    body = order[:-1] if s == g else order
    if len(order) < 1 or order[0] != s or order[-1] != g or sorted(body.tolist()) != list(range(n)):
        raise CovplanError(f"order must list the {n} cells once, from start {s} to goal {g}, "
                           f"got {order.tolist()[:12]}")
    return walk_through(order, distance_matrix(problem) if dist is None else dist, order,
                        problem.graph.neighbor, np.zeros(n, dtype=bool), False)


def _terminal_nodes(problem: CoverageProblem) -> tuple[NDArray[np.int64], int, int]:
    """The distance matrix with a copy of the goal appended when it is the start (so s and g are
    two nodes of the tour), the index of s and that of g's node."""
    dist = distance_matrix(problem)
    s, g = problem.start_index, problem.goal_index
    if s != g:
        return dist, s, g
    grown = np.zeros((dist.shape[0] + 1,) * 2, dtype=np.int64)
    grown[:-1, :-1] = dist
    grown[-1, :-1] = grown[:-1, -1] = dist[g]
    return grown, s, dist.shape[0]


def _as_order(problem: CoverageProblem, nodes: list[int]) -> Order:
    """Map the copy of the goal (an index past the cells) back to the goal."""
    n = problem.graph.n
    return np.array([problem.goal_index if v >= n else v for v in nodes], dtype=np.int64)


def ortools_routing(problem: CoverageProblem, time_limit: float = 1.0,
                    solution_limit: int | None = None) -> tuple[Order, int, bool]:
    """OR-Tools routing with guided local search; returns (order, proven bound 0, proven False).

    ``solution_limit`` (OR-Tools' own work limit: improving solutions found) stops the search
    the same way on every run; ``time_limit`` stays the safety net.

    Examples
    --------
    >>> import covplan
    >>> order, _, _ = ortools_routing(covplan.load_instance("thesis-5x5"), time_limit=0.2)
    >>> len(order)
    25
    """
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    dist, s, g = _terminal_nodes(problem)
    manager = pywrapcp.RoutingIndexManager(dist.shape[0], 1, [s], [g])
    routing = pywrapcp.RoutingModel(manager)
    routing.SetArcCostEvaluatorOfAllVehicles(routing.RegisterTransitMatrix(dist.tolist()))
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH)
    params.time_limit.FromMilliseconds(max(1, int(time_limit * 1e3)))
    if solution_limit is not None:
        params.solution_limit = int(solution_limit)
    solution = routing.SolveWithParameters(params)
    if solution is None:
        raise CovplanError(f"OR-Tools routing found no route in time_limit={time_limit} s")
    index, nodes = routing.Start(0), []
    while not routing.IsEnd(index):
        nodes.append(manager.IndexToNode(index))
        index = solution.Value(routing.NextVar(index))
    nodes.append(manager.IndexToNode(index))
    return _as_order(problem, nodes), 0, False


def lkh3(problem: CoverageProblem, runs: int = 10) -> tuple[Order, int, bool]:
    """LKH-3 (``elkai``) on the closed tour through a dummy node between g and s.

    Examples
    --------
    >>> import covplan
    >>> order, _, _ = lkh3(covplan.load_instance("thesis-5x5"), runs=1)
    >>> len(order)
    25
    """
    import elkai

    dist, s, g = _terminal_nodes(problem)
    m = dist.shape[0]
    far = int(dist.max()) * m + 1  # more than any whole tour of the real nodes
    full = np.full((m + 1, m + 1), far, dtype=np.int64)
    full[:m, :m] = dist
    full[m, m] = 0
    full[m, [s, g]] = full[[s, g], m] = 0
    tour = elkai.DistanceMatrix(full.tolist()).solve_tsp(runs=runs)[:-1]
    at = tour.index(m)
    nodes = tour[at + 1:] + tour[:at]
    if nodes[0] != s:
        nodes = nodes[::-1]
    return _as_order(problem, nodes), 0, False


def cpsat_circuit(problem: CoverageProblem, time_limit: float = 10.0, workers: int = 1,
                  deterministic_time: float | None = None) -> tuple[Order, int, bool]:
    """CP-SAT with a circuit constraint; returns (order, proven cost bound, proven optimal).

    ``deterministic_time`` (CP-SAT's work limit, in its deterministic seconds) with one worker
    gives the same answer on every run; ``time_limit`` stays the safety net.

    Examples
    --------
    >>> import covplan
    >>> order, bound, proven = cpsat_circuit(covplan.load_instance("thesis-5x5"))
    >>> len(order), bound, proven
    (25, 25, True)
    """
    from ortools.sat.python import cp_model

    dist, s, g = _terminal_nodes(problem)
    m = dist.shape[0]
    model = cp_model.CpModel()
    arcs, cost = {}, []
    for i in range(m):
        for j in range(m):
            if i != j:
                arcs[i, j] = model.new_bool_var(f"x{i}_{j}")
                if (i, j) != (g, s):
                    cost.append(int(dist[i, j]) * arcs[i, j])
    model.add(arcs[g, s] == 1)
    model.add_circuit([(i, j, x) for (i, j), x in arcs.items()])
    model.minimize(sum(cost))
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = float(time_limit)
    solver.parameters.num_workers = int(workers)
    if deterministic_time is not None:
        solver.parameters.max_deterministic_time = float(deterministic_time)
    status = solver.solve(model)
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        raise CovplanError(f"CP-SAT found no circuit in time_limit={time_limit} s "
                           f"(status {solver.status_name(status)})")
    succ = {i: j for (i, j), x in arcs.items() if solver.value(x)}
    nodes = [s]
    while nodes[-1] != g:
        nodes.append(succ[nodes[-1]])
    bound = int(np.ceil(solver.best_objective_bound - 1e-6)) + 1
    return _as_order(problem, nodes), bound, status == cp_model.OPTIMAL


PEERS: dict[str, Callable[..., tuple[Order, int, bool]]] = {
    "ortools-routing": ortools_routing,
    "lkh3": lkh3,
    "cpsat-circuit": cpsat_circuit,
}
REQUIRES = {"ortools-routing": "ortools", "lkh3": "elkai", "cpsat-circuit": "ortools"}
""":data:`PEERS` name -> the package it imports."""


def solve_peer(problem: CoverageProblem, peer: str, **options: Any) -> CoverageResult:
    """Run a peer and return its validated walk as a :class:`CoverageResult`.

    ``options`` go to the peer's function (``time_limit``, ``solution_limit``, ``runs``,
    ``workers``, ``deterministic_time``).

    Examples
    --------
    >>> import covplan
    >>> r = solve_peer(covplan.load_instance("thesis-8x8A"), "lkh3", runs=2)
    >>> r.cost, r.lower_bound
    (65, 65)
    """
    if peer not in PEERS:
        raise CovplanError(f"peer must be one of {sorted(PEERS)}, got {peer!r}")
    t0 = time.perf_counter()
    order, peer_bound, proven = PEERS[peer](problem, **options)
    walk = tour_to_walk(problem, order)
    runtime = time.perf_counter() - t0
    path = problem.graph.cells[walk]
    validate_path(problem, path)
    bound = max(peer_bound, lower_bound(problem))
    optimal = proven or bound == len(path)
    if optimal:
        bound = len(path)
    status = Status.OPTIMAL if optimal else Status.FEASIBLE
    return CoverageResult(problem=problem, path=path, lower_bound=bound, status=status,
                          runtime_s=runtime, method=peer)
