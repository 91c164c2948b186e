"""Proven lower bounds on the cost of a cover walk: combinatorial (forced visits and colours,
O(n)) and the linear relaxation of the edge-multiplicity model with connectivity cuts.

Dropping integrality from :class:`covplan.model.CoverMIP` and keeping the degree rows, the
forced-visit bounds, the cuts of every 2-cell and 2x2-cell set, and the cut of every component of
the fractional support (added in rounds until the support is connected) leaves a linear program
whose optimum bounds every cover walk from below (raised to the parity every walk's cost has, see
:func:`parity_ceil`). On random grids it lies 1-2 % above the combinatorial bound, and its
solution is mostly integral, which the large-grid method uses as a starting point.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from covplan.budget import Budget
from covplan.graph import GridGraph
from covplan.model import CoverMIP, cut_need, small_sets
from covplan.problem import CoverageProblem


def lower_bound(problem: CoverageProblem, lp: bool = False, time_limit: float = 60.0) -> int:
    """A proven lower bound on the cost (waypoints, revisits counted) of any cover walk.

    With ``lp=True`` the bound is the larger of the combinatorial one below and the linear
    relaxation with connectivity cuts (:class:`Relaxation`; HiGHS; seconds on 10,000 cells,
    within ``time_limit``).

    The argument, in two steps.

    1. *Forced visits per cell (dead ends, articulation points).* Read a walk from s to g as a
       connected multigraph on the cells in which every cell has even degree except s and g (odd;
       both even when s = g), and in which cell u occurs ``(deg(u) + [u=s] + [u=g]) / 2`` times.
       Remove u: for each component C of what is left, the walk's edges between C and u form the
       cut of C, whose size is at least 1 (C must be reached) and has the parity of the number of
       terminals in C (sum of degrees in C). So each component without a terminal, or with both,
       costs u at least 2 edges, one with a single terminal at least 1, and
       ``visits(u) >= L(u) = (sum_C (2 - t_C mod 2) + [u=s] + [u=g]) / 2``. A dead-end corridor of
       k cells gives each of its cells and its entrance one extra visit: k revisits.
    2. *Colour (parity).* Colour the cells like a chessboard. Each step changes colour, so a walk
       from s to g visits s's colour exactly once more than the other when s and g share a colour,
       and both colours equally often when they do not. With ``L_s``, ``L_o`` the sums of L over the
       two colours, the cost is at least ``2 max(L_o, L_s - 1) + 1`` in the first case and
       ``2 max(L_s, L_o)`` in the second. On the 8x8 grid with opposite corners (same colour, 32
       cells each) this gives 65, not 64.

    The per-cell bounds come from one depth-first search (Tarjan's articulation points), so the
    bound costs O(n).

    Examples
    --------
    >>> import covplan
    >>> covplan.lower_bound(covplan.load_instance("thesis-8x8A"))
    65
    """
    if lp:
        return max(lower_bound(problem), relaxation(problem, time_limit)[0])
    graph, s, g = problem.graph, problem.start_index, problem.goal_index
    return colour_bound(graph, s, g, forced_visits(graph, s, g))


def colour_bound(graph: GridGraph, start: int, goal: int, visits: NDArray[np.int64]) -> int:
    """Step 2 of :func:`lower_bound`: the least cost of a walk from ``start`` to ``goal`` that
    visits each cell u at least ``visits[u]`` times, by the chessboard colours alone.

    Examples
    --------
    >>> import covplan
    >>> p = covplan.load_instance("thesis-8x8A")
    >>> colour_bound(p.graph, p.start_index, p.goal_index, np.ones(64, dtype=np.int64))
    65
    """
    colour = graph.colour()
    own = int(colour[start])
    l_own = int(visits[colour == own].sum())
    l_other = int(visits[colour != own].sum())
    if colour[goal] == own:  # own colour visited once more than the other
        return 2 * max(l_other, l_own - 1) + 1
    return 2 * max(l_own, l_other)  # both colours equally often


def parity_ceil(graph: GridGraph, start: int, goal: int, bound: float) -> int:
    """The least cost at or above ``bound`` that a walk from ``start`` to ``goal`` can have.

    Each step changes the chessboard colour (step 2 of :func:`lower_bound`), so the number of
    steps is even when start and goal share a colour and odd otherwise: every walk's cost (steps
    + 1) has one parity, and a bound of another parity, say a linear relaxation's, rises by one.

    Examples
    --------
    >>> import covplan
    >>> p = covplan.load_instance("thesis-8x8A")  # start and goal share a colour: odd costs
    >>> parity_ceil(p.graph, p.start_index, p.goal_index, 63.2)
    65
    """
    colour = graph.colour()
    parity = 1 + int(colour[start] != colour[goal])
    least = int(np.ceil(bound - 1e-6))
    return least + (least - parity) % 2


def forced_visits(graph: GridGraph, start: int, goal: int) -> NDArray[np.int64]:
    """L(u) of :func:`lower_bound` for every cell: visits that any cover walk makes to u."""
    n = graph.n
    terminals = np.zeros(n, dtype=np.int64)
    terminals[start] += 1
    terminals[goal] += 1
    order, parent, low = _dfs_low(graph, start)
    disc = np.empty(n, dtype=np.int64)
    disc[order] = np.arange(n)
    subtree_terminals = terminals.copy()
    for v in order[::-1]:  # children before parents
        if parent[v] >= 0:
            subtree_terminals[parent[v]] += subtree_terminals[v]
    # cut edges needed around u: 2 - (terminals in the component) mod 2 per component of G - u
    cut_edges = np.zeros(n, dtype=np.int64)
    separated_terminals = np.zeros(n, dtype=np.int64)
    for v in order[1:]:
        u = parent[v]
        if u == start or low[v] >= disc[u]:  # v's subtree is a component of G - u
            cut_edges[u] += 2 - subtree_terminals[v] % 2
            separated_terminals[u] += subtree_terminals[v]
    rest = 2 - terminals - separated_terminals  # terminals in the component that holds the root
    not_root = np.arange(n) != start
    cut_edges[not_root] += 2 - rest[not_root] % 2
    return (cut_edges + terminals) // 2


def _dfs_low(graph: GridGraph, root: int) -> tuple[NDArray[np.int64], ...]:
    """Iterative DFS from ``root``: visit order, DFS parent and low-link of every cell."""
    n = graph.n
    neighbor = graph.neighbor
    disc = np.full(n, -1, dtype=np.int64)
    low = np.zeros(n, dtype=np.int64)
    parent = np.full(n, -1, dtype=np.int64)
    order = []
    disc[root] = low[root] = 0
    order.append(root)
    stack = [(root, 0)]
    while stack:
        u, k = stack[-1]
        if k < 4:
            stack[-1] = (u, k + 1)
            v = int(neighbor[u, k])
            if v < 0:
                continue
            if disc[v] < 0:
                parent[v] = u
                disc[v] = low[v] = len(order)
                order.append(v)
                stack.append((v, 0))
            elif v != parent[u]:
                low[u] = min(low[u], disc[v])
        else:
            stack.pop()
            if parent[u] >= 0:
                low[parent[u]] = min(low[parent[u]], low[u])
    return np.array(order, dtype=np.int64), parent, low


class Relaxation:
    """The relaxation of ``problem`` with its cuts, kept so that it can be solved again, also
    under other edge costs (the large-grid method's kicks take parts of such solutions)."""

    def __init__(self, problem: CoverageProblem) -> None:
        graph = problem.graph
        self.problem = problem
        self.terminals = problem.terminals()
        self.model = CoverMIP(graph, self.terminals % 2,
                              2 * forced_visits(graph, problem.start_index, problem.goal_index)
                              - self.terminals, integer=False)
        sets = small_sets(graph)
        self.model.add_cuts(sets, cut_need(sets, self.terminals))

    def solve(self, budget: Budget,
              costs: NDArray[np.float64] | None = None) -> tuple[int, NDArray[np.float64] | None]:
        """The proven bound on the cost (0 if not even one round finished in the budget, and 0
        under ``costs``, one per edge instead of 1, which bound nothing) and the last fractional
        solution (edge multiplicities, or None). Cuts found on the way stay in the model."""
        m = self.model.m
        self.model.highs.changeColsCost(m, np.arange(m, dtype=np.int32),
                                        np.ones(m) if costs is None else costs)
        objective, x = self.model.separate_support_cuts(self.terminals, budget)
        if x is None or costs is not None:
            return 0, x
        problem = self.problem
        return parity_ceil(problem.graph, problem.start_index, problem.goal_index,
                           objective + 1), x


def relaxation(problem: CoverageProblem,
               time_limit: float = 60.0) -> tuple[int, NDArray[np.float64] | None]:
    """The relaxation's proven bound on the cost (0 if not even one round finished in time)
    and its last fractional solution (edge multiplicities, or None)."""
    return Relaxation(problem).solve(Budget(time_limit))
