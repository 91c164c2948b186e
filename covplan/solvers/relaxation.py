"""The linear relaxation of the edge-multiplicity model, with connectivity cuts (HiGHS).

Dropping integrality from :class:`covplan.solvers.mip.CoverMIP` and keeping the degree rows, the
forced-visit bounds, the cuts of every 2-cell and 2x2-cell set, and the cut of every component of
the fractional support (added in rounds until the support is connected) leaves a linear program
whose optimum bounds every cover walk from below (raised to the parity every walk's cost has, see
:func:`covplan.bounds.parity_ceil`). On random grids it lies 1-2 % above
:func:`covplan.bounds.lower_bound`, and its solution is mostly integral, which the large-grid
method uses as a starting point.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from covplan.bounds import forced_visits, parity_ceil
from covplan.problem import CoverageProblem
from covplan.solvers.mip import CoverMIP, cut_need, small_sets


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

    def solve(self, deadline: float,
              costs: NDArray[np.float64] | None = None) -> tuple[int, NDArray[np.float64] | None]:
        """The proven bound on the cost (0 if not even one round finished in time, and 0 under
        ``costs``, one per edge instead of 1, which bound nothing) and the last fractional
        solution (edge multiplicities, or None). Cuts found on the way stay in the model."""
        m = self.model.m
        self.model.highs.changeColsCost(m, np.arange(m, dtype=np.int32),
                                        np.ones(m) if costs is None else costs)
        objective, x = self.model.separate_support_cuts(self.terminals, deadline)
        if x is None or costs is not None:
            return 0, x
        problem = self.problem
        return parity_ceil(problem.graph, problem.start_index, problem.goal_index,
                           objective + 1), x


def relaxation(problem: CoverageProblem,
               time_limit: float = 60.0) -> tuple[int, NDArray[np.float64] | None]:
    """The relaxation's proven bound on the cost (0 if not even one round finished in time)
    and its last fractional solution (edge multiplicities, or None)."""
    return Relaxation(problem).solve(time.perf_counter() + time_limit)
