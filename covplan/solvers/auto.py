"""Method ``"auto"``, the recommended default: proven optima where they fit, else near-optimal
plans with a proven bound and gap."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from covplan.errors import CovplanError
from covplan.problem import CoverageProblem
from covplan.solvers.exact import solve_exact
from covplan.solvers.lns import solve_lns
from covplan.solvers.registry import SolverOutput, register

EXACT_FIRST_CELLS = 100  # below this the exact method proves optima in milliseconds
ONE_SEARCH_CELLS = 500  # up to this the exact method often proves the optimum: half the time
# Above this the MIP rarely closes the gap, and one round of HiGHS's root cuts can outlast the time
# left (7 s on a 5 s limit at 1936 cells): the LNS result stands.
EXACT_AFTER_CELLS = 2500
LNS_SHARE = 0.5


@register("auto")
def solve_auto(problem: CoverageProblem, *, time_limit: float, rng: np.random.Generator,
               **options: Any) -> SolverOutput:
    """Small grids go straight to ``"exact"``. Up to ``ONE_SEARCH_CELLS`` cells, one ``"lns"``
    search (with its linear relaxation bound) gets up to half the time; larger grids get
    ``"lns"`` with kicks for all of it, which it leaves early when kicks stop paying. If a
    gap and time are left and the grid has at most ``EXACT_AFTER_CELLS`` cells, ``"exact"``
    spends the rest warm-started from that walk and bound.
    """
    if options:
        raise CovplanError(f"method 'auto' takes no options, got {sorted(options)}")
    deadline = time.perf_counter() + time_limit
    if problem.n_cells <= EXACT_FIRST_CELLS:
        return solve_exact(problem, time_limit=time_limit, rng=rng)
    if problem.n_cells <= ONE_SEARCH_CELLS:
        near = solve_lns(problem, time_limit=LNS_SHARE * time_limit, rng=rng, kicks=0)
    else:
        near = solve_lns(problem, time_limit=time_limit, rng=rng)
        if near.timed_out or problem.n_cells > EXACT_AFTER_CELLS:
            return near
    lns_time = time_limit - (deadline - time.perf_counter())
    remaining = deadline - time.perf_counter()
    if len(near.path) == near.lower_bound or remaining <= 0:
        near.timed_out = near.timed_out or remaining <= 0
        return near
    walk = problem.graph.cells[np.asarray(near.path)]
    proof = solve_exact(problem, time_limit=remaining, rng=rng, initial_path=walk,
                        known_bound=near.lower_bound)
    proof.history = near.history + [(t + lns_time, c) for t, c in proof.history]
    proof.info = {"lns": near.info, "exact": proof.info}
    return proof
