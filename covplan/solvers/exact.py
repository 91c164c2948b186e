"""Method ``"exact"``: a proven optimum by integer programming over edge multiplicities (HiGHS).

The model is :class:`covplan.model.CoverMIP` on the whole grid, with each cell's degree
bounded below by its forced visits (:func:`covplan.bounds.forced_visits`). Connectivity is imposed
lazily: after each MIP solve every component S of the solution gets the cut
``x(delta(S)) >= 2 - t_S mod 2`` (t_S = terminals in S), and the loop repeats until the solution is
connected, which is then optimal. The cuts of every 2-cell and 2x2-cell set are added up front.
Each round's disconnected solution, patched at no cost where unit squares allow and joined by
doubled paths otherwise, is a feasible walk, so the method is anytime: on the time limit it returns
the best walk with the MIP's dual bound.

Above ``LNS_FIRST_CELLS`` cells HiGHS's own heuristics find poor walks (923 on the 32x32 benchmark
grid in 60 s, whose optimum is 915), while its bound is often tight once raised to the parity of
every walk's cost (:func:`covplan.bounds.parity_ceil`). So, unless given a walk, the method first
spends up to half its time in ``"lns"``, which stops as soon as its walk meets the relaxation's
bound (a proof), and warm-starts the MIP from the result: one search up to ``ONE_SEARCH_CELLS``
cells, where the MIP closes the rest in seconds, and above that kicks until the bound is met.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from covplan.bounds import forced_visits, lower_bound, parity_ceil
from covplan.budget import Budget
from covplan.model import CoverMIP, component_need, cut_need, small_sets
from covplan.multigraph import components, connect, euler_walk, multiplicity, patch
from covplan.problem import CoverageProblem, validate_path
from covplan.solvers.heuristic import HeuristicParams, solve_heuristic
from covplan.solvers.lns import LnsParams, solve_lns
from covplan.solvers.registry import SolverOutput, register

LNS_FIRST_CELLS = 100  # up to this the MIP alone proves optima in milliseconds
ONE_SEARCH_CELLS = 500
LNS_SHARE = 0.5


@dataclass(frozen=True)
class ExactParams:
    """Options of ``"exact"``.

    Parameters
    ----------
    initial_path : array_like of (row, col) or None
        A valid walk, used as the first incumbent when shorter than the thesis heuristic's (and
        then no ``"lns"`` start); checked with :func:`covplan.validate_path`.
    """

    initial_path: Any = None


@register("exact", params=ExactParams)
def solve_exact(problem: CoverageProblem, params: ExactParams, *, budget: Budget,
                rng: np.random.Generator) -> SolverOutput:
    """Prove the optimum, or return the best walk found and a proven bound when the budget is
    spent."""
    initial_path = params.initial_path
    known_bound = 0  # a bound proven on the way (by the relaxation of "lns")
    t0 = time.perf_counter()
    graph, s, g = problem.graph, problem.start_index, problem.goal_index
    history: list[tuple[float, int]] = []
    info: dict[str, Any] = {"rounds": 0}
    if initial_path is None and problem.n_cells > LNS_FIRST_CELLS:
        kicks = 0 if problem.n_cells <= ONE_SEARCH_CELLS else None
        near = solve_lns(problem, LnsParams(kicks=kicks), budget=budget.part(LNS_SHARE), rng=rng)
        history, info["lns"] = near.history, near.info
        initial_path = graph.cells[np.asarray(near.path)]
        known_bound = near.lower_bound
    best = np.asarray(solve_heuristic(problem, HeuristicParams(), budget=budget, rng=rng).path)
    if initial_path is not None:
        validate_path(problem, initial_path)
        cells = np.asarray(initial_path)
        if len(cells) < len(best):
            best = graph.index[cells[:, 0], cells[:, 1]]
    bound = max(lower_bound(problem), known_bound)
    if not history or history[-1][1] > len(best):
        history.append((time.perf_counter() - t0, len(best)))

    def result(proven: bool) -> SolverOutput:
        return SolverOutput(path=best, lower_bound=len(best) if proven else bound,
                            stopped=not proven, history=history, info=info)

    if len(best) == bound or len(graph.edges) == 0:
        return result(True)
    terminals = problem.terminals()
    model = CoverMIP(graph, terminals % 2, 2 * forced_visits(graph, s, g) - terminals)
    sets = small_sets(graph)
    model.add_cuts(sets, cut_need(sets, terminals))
    model.warm_start(multiplicity(graph, best))
    while True:
        if budget.exhausted():
            return result(False)
        x, dual, finished = model.solve(budget)
        info["rounds"] += 1
        bound = max(bound, parity_ceil(graph, s, g, dual + 1))
        if x is None:
            return result(False)
        label = components(graph, x)
        joined = connect(graph, patch(graph, x)) if label.max() > 0 else x
        if int(joined.sum()) + 1 < len(best):
            best = np.asarray(euler_walk(graph, joined, s))
            history.append((time.perf_counter() - t0, len(best)))
        if len(best) == bound or (label.max() == 0 and finished):
            return result(True)
        if not finished:
            return result(False)
        model.add_component_cuts(label, component_need(label, terminals))
