"""The linear relaxation of the edge-multiplicity model, with connectivity cuts (HiGHS).

Dropping integrality from :class:`covplan.solvers.mip.CoverMIP` and keeping the degree rows, the
forced-visit bounds, the cuts of every 2-cell and 2x2-cell set, and the cut of every component of
the fractional support (added in rounds until the support is connected) leaves a linear program
whose optimum bounds every cover walk from below. On random grids it lies 1-2 % above
:func:`covplan.bounds.lower_bound`, and its solution is mostly integral, which the large-grid
method uses as a starting point.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from covplan.bounds import forced_visits
from covplan.multigraph import components
from covplan.problem import CoverageProblem
from covplan.solvers.mip import CoverMIP, component_sets, cut_need, small_sets

SUPPORT_EPS = 1e-6


def relaxation(problem: CoverageProblem,
               time_limit: float = 60.0) -> tuple[int, NDArray[np.float64] | None]:
    """The relaxation's proven bound on the cost (0 if not even one round finished in time)
    and its last fractional solution (edge multiplicities, or None)."""
    deadline = time.perf_counter() + time_limit
    graph = problem.graph
    terminals = problem.terminals()
    model = CoverMIP(graph, terminals % 2,
                     2 * forced_visits(graph, problem.start_index, problem.goal_index) - terminals,
                     integer=False)
    sets = small_sets(graph)
    model.add_cuts(sets, cut_need(sets, terminals))
    bound, best_x = 0, None
    while (remaining := deadline - time.perf_counter()) > 0:
        x, objective = model.solve_relaxation(remaining)
        if x is None:
            break
        bound, best_x = max(bound, int(np.ceil(objective - 1e-6)) + 1), x
        label = components(graph, (x > SUPPORT_EPS).astype(np.int64))
        if label.max() == 0:
            break
        sets = component_sets(label)
        model.add_cuts(sets, cut_need(sets, terminals))
    return bound, best_x
