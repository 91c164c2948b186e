"""The thesis heuristic (section 4.2.3, Figure 4.5, appendix C)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from covplan.budget import Budget
from covplan.errors import CovplanError, InvalidOptionError
from covplan.graph import GridGraph, push
from covplan.problem import CoverageProblem
from covplan.solvers.registry import SolverOutput, register

# Directions index covplan.graph.MOVES: 0 north (up a row), 1 east, 2 south, 3 west.
# The thesis draws eight direction priorities (Figure 4.5) but does not list them in the text. We
# take the eight symmetries of the square applied to N > E > S > W: the clockwise order and the
# anticlockwise order, each starting from each of the four directions. They include the two
# boustrophedon-friendly orders E > N > W > S and N > E > S > W from the start corner.
PRIORITIES: tuple[tuple[int, int, int, int], ...] = (
    (0, 1, 2, 3), (1, 2, 3, 0), (2, 3, 0, 1), (3, 0, 1, 2),  # clockwise
    (0, 3, 2, 1), (3, 2, 1, 0), (2, 1, 0, 3), (1, 0, 3, 2),  # anticlockwise
)


def least_visited(graph: GridGraph, start: int, goal: int, visits: NDArray[np.int64],
                  priorities: tuple[tuple[int, ...], ...] = PRIORITIES,
                  ) -> tuple[NDArray[np.int64], dict[str, Any]]:
    """The thesis rule from the visit counts ``visits`` (the start's visit included), once per
    direction priority: the shortest walk, and ``{"costs": each priority's, "priority": the
    best}``.

    From the current cell step to the 4-neighbour visited least often so far; among equally visited
    neighbours the first in the priority wins. The walk ends on reaching ``goal`` once every cell
    has been visited. This is the vertex ant walk of Wagner, Lindenbaum and Bruckstein (1996),
    which covers a connected graph, and keeps covering it, in at most n * diameter steps (a cell
    visited finitely often next to one visited infinitely often would become the least visited);
    the step cap only guards that theorem. Re-planning (the thesis's rule after an obstacle)
    resumes it from the visits so far.
    """
    cap = 4 * graph.n * (graph.n + int(visits.max())) + 8
    walks = [least_visited_kernel(graph.neighbor, start, goal, np.asarray(p, dtype=np.int64),
                                  visits, cap) for p in priorities]
    costs = [len(w) for w in walks]
    best = int(np.argmin(costs))
    if walks[best][-1] != goal:
        raise CovplanError(f"the least-visited walk passed {cap} steps without finishing")
    return walks[best], {"costs": costs, "priority": list(priorities[best])}


@njit(cache=True)
def least_visited_kernel(neighbor: NDArray[np.int64], start: int, goal: int,
                         priority: NDArray[np.int64], visits0: NDArray[np.int64],
                         cap: int) -> NDArray[np.int64]:  # pragma: no cover - compiled
    """The rule from the visit counts ``visits0`` (the start's visit included): step to the
    least-visited neighbour, first in ``priority`` on ties, until no cell has zero visits and the
    walk stands on ``goal``, or the walk reaches ``cap`` cells."""
    visits = visits0.copy()
    unvisited = 0
    for u in range(visits.shape[0]):
        if visits[u] == 0:
            unvisited += 1
    walk = np.empty(2 * visits.shape[0] + 8, dtype=np.int64)
    walk[0] = start
    length = 1
    current = start
    while (unvisited > 0 or current != goal) and length < cap:
        best = -1
        best_visits = np.iinfo(np.int64).max
        for k in priority:
            v = neighbor[current, k]
            if v >= 0 and visits[v] < best_visits:
                best = v
                best_visits = visits[v]
        if best_visits == 0:
            unvisited -= 1
        visits[best] += 1
        walk = push(walk, length, best)
        length += 1
        current = best
    return walk[:length].copy()


@dataclass(frozen=True)
class HeuristicParams:
    """Options of ``"heuristic"``: ``priorities``, the direction priorities to run (each an order
    of the directions 0..3 of :data:`covplan.graph.MOVES`; default the eight of
    :data:`PRIORITIES`)."""

    priorities: tuple[tuple[int, ...], ...] = PRIORITIES

    def __post_init__(self) -> None:
        for p in self.priorities:
            if sorted(p) != [0, 1, 2, 3]:
                raise InvalidOptionError(f"each priority must order the directions 0..3, got {p}")


@register("heuristic", params=HeuristicParams)
def solve_heuristic(problem: CoverageProblem, params: HeuristicParams, *, budget: Budget,
                    rng: np.random.Generator) -> SolverOutput:
    """Run the least-visited rule once per direction priority and keep the shortest walk.

    Deterministic: ``rng`` and ``budget`` are not used (eight runs take milliseconds).
    ``info["costs"]`` lists the cost of each priority's walk.
    """
    visits = np.zeros(problem.n_cells, dtype=np.int64)
    visits[problem.start_index] = 1
    walk, info = least_visited(problem.graph, problem.start_index, problem.goal_index, visits,
                               params.priorities)
    return SolverOutput(path=walk, info=info)
