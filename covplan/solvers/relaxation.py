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
from covplan.problem import CoverageProblem
from covplan.solvers.mip import CoverMIP, cut_need, small_sets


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
    objective, x = model.separate_support_cuts(terminals, deadline)
    return (int(np.ceil(objective - 1e-6)) + 1 if x is not None else 0), x
