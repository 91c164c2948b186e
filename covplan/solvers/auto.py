"""Method ``"auto"``, the recommended default: proven optima where they fit, else near-optimal
plans with a proven bound and gap."""

from __future__ import annotations

import numpy as np

from covplan.budget import Budget
from covplan.problem import CoverageProblem
from covplan.solvers.exact import ExactParams, solve_exact
from covplan.solvers.lns import LnsParams, solve_lns
from covplan.solvers.registry import NoParams, SolverOutput, register

# With 30 s, the MIP finished the proof on 5 of 6 random 26x26 grids (about 580 cells) where LNS
# alone had not met the LP bound in its 15 s; from LNS's 917 on the 32x32 grid (884 cells,
# optimum 915) it found nothing in 32 s; at 1936 cells one round of HiGHS's root cuts took 6.9 s
# on a 6 s limit. Above this size LNS gets all the time.
EXACT_UP_TO_CELLS = 700


@register("auto")
def solve_auto(problem: CoverageProblem, params: NoParams, *, budget: Budget,
               rng: np.random.Generator) -> SolverOutput:
    """``"exact"`` (which starts with ``"lns"`` above 100 cells) up to ``EXACT_UP_TO_CELLS``
    cells, ``"lns"`` above."""
    if problem.n_cells <= EXACT_UP_TO_CELLS:
        return solve_exact(problem, ExactParams(), budget=budget, rng=rng)
    return solve_lns(problem, LnsParams(), budget=budget, rng=rng)
