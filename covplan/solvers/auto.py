"""Method ``"auto"``, the recommended default: proven optima where they fit, else near-optimal
plans with a proven bound and gap."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from covplan.errors import CovplanError
from covplan.problem import CoverageProblem
from covplan.solvers.exact import solve_exact
from covplan.solvers.lns import RESTARTS_IN_VAIN, solve_lns
from covplan.solvers.registry import SolverOutput, register

EXACT_FIRST_CELLS = 100  # below this the exact method proves optima in milliseconds
EXACT_AFTER_CELLS = 1000  # above this the MIP spends seconds per round of root cuts, which its
# time limit cannot interrupt, and rarely closes the gap: the LNS result stands
LNS_SHARE = 0.5


@register("auto")
def solve_auto(problem: CoverageProblem, *, time_limit: float, rng: np.random.Generator,
               **options: Any) -> SolverOutput:
    """Small grids go straight to ``"exact"``. Larger ones get ``"lns"`` (with its linear
    relaxation bound): all the time, with restarts, on grids over ``EXACT_AFTER_CELLS`` cells,
    else one search in up to half of it; if a gap is left, ``"exact"`` spends the rest
    warm-started from that walk and bound.
    """
    if options:
        raise CovplanError(f"method 'auto' takes no options, got {sorted(options)}")
    deadline = time.perf_counter() + time_limit
    if problem.n_cells <= EXACT_FIRST_CELLS:
        return solve_exact(problem, time_limit=time_limit, rng=rng)
    share = 1.0 if problem.n_cells > EXACT_AFTER_CELLS else LNS_SHARE
    # with the exact method to follow, one LNS search: the proof needs the time more than
    # the restarts do
    near = solve_lns(problem, time_limit=share * time_limit, rng=rng,
                     restarts=RESTARTS_IN_VAIN if share == 1.0 else 0)
    lns_time = time_limit - (deadline - time.perf_counter())
    remaining = deadline - time.perf_counter()
    if len(near.path) == near.lower_bound or problem.n_cells > EXACT_AFTER_CELLS or remaining <= 0:
        near.timed_out = near.timed_out or remaining <= 0
        return near
    walk = problem.graph.cells[np.asarray(near.path)]
    proof = solve_exact(problem, time_limit=remaining, rng=rng, initial_path=walk,
                        known_bound=near.lower_bound)
    proof.history = near.history + [(t + lns_time, c) for t, c in proof.history]
    proof.info = {"lns": near.info, "exact": proof.info}
    return proof
