"""Method ``"genetic"``: the thesis genetic algorithm (sections 4.2.4-4.2.5, Table 5.1).

Chromosomes are feasible cover walks only. The initial population is drawn by Von Neumann random
walks whose direction probabilities follow the visit counts (eq. 4.21); crossover swaps the
"garbage" between two characteristic cells for the shorter stretch of the other parent; mutation
joins a characteristic cell to the next by a random 4-connected path; fitness is the number of
cells; selection keeps the best 10 % and fills the rest at random from the sorted pool. The
operators are numba kernels in :mod:`covplan.solvers.genetic_ops`.

``local_search=True`` turns it into a memetic algorithm (an improvement, off by default): the
heuristic's walk joins the initial population, and every individual of the initial population
and every child and mutant is shortened by revisit shortcutting, 2-opt and Or-opt on its order of
first visits (:func:`covplan.solvers.genetic_ops.local_search`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from covplan.bounds import lower_bound
from covplan.budget import Budget
from covplan.graph import distance_rows
from covplan.problem import CoverageProblem
from covplan.solvers import genetic_ops as ops
from covplan.solvers.heuristic import HeuristicParams, solve_heuristic
from covplan.solvers.registry import (
    SolverOutput,
    check_bool,
    check_fraction,
    check_int,
    register,
)

log = logging.getLogger(__name__)

_SEED_SPAN = 2**31 - 1
GENERATION_CELLS = 10_000  # cells of walks bred per work unit (covplan.budget)
_NO_DISTANCES = np.zeros((0, 0), dtype=np.int32)  # the faithful GA needs no distance matrix


@dataclass(frozen=True)
class GeneticParams:
    """Parameters of the genetic algorithm; the defaults are the thesis's Table 5.1.

    Parameters
    ----------
    population : int
        Chromosomes per generation (at least 2).
    iterations : int
        Generations after the initial population (at least 0).
    crossover : float
        Probability that a pair of parents gives two children, in [0, 1].
    mutation : float
        Probability that a chromosome gives a mutated copy, in [0, 1].
    elite : float
        Fraction of the new population taken as the best of the pool (section 4.2.5), in [0, 1].
    local_search : bool
        The memetic improvement of the module docstring (not in the thesis).
    stop_at_bound : bool
        Stop once the best walk meets the proven lower bound: no later generation can beat it.

    Examples
    --------
    >>> GeneticParams().population, GeneticParams().iterations
    (50, 100)
    >>> GeneticParams(mutation=1.5)
    Traceback (most recent call last):
    ...
    covplan.errors.InvalidOptionError: mutation must lie in [0, 1], got 1.5
    """

    population: int = 50
    iterations: int = 100
    crossover: float = 0.95
    mutation: float = 0.2
    elite: float = 0.1
    local_search: bool = False
    stop_at_bound: bool = True

    def __post_init__(self) -> None:
        check_int("population", self.population, 2)
        check_int("iterations", self.iterations, 0)
        for name in ("crossover", "mutation", "elite"):
            check_fraction(name, getattr(self, name))
        for name in ("local_search", "stop_at_bound"):
            check_bool(name, getattr(self, name))

    @property
    def n_elite(self) -> int:
        """Number of chromosomes kept as the best of the pool (at least one: the best survives)."""
        return max(1, round(self.elite * self.population))


@register("genetic", params=GeneticParams)
def solve_genetic(problem: CoverageProblem, params: GeneticParams, *, budget: Budget,
                  rng: np.random.Generator) -> SolverOutput:
    """Run the genetic algorithm; its options are the fields of :class:`GeneticParams`.

    ``history`` holds ``(seconds, best cost)`` as every method does: the time since the solve
    started and the best cost so far, from iteration 0 (the initial population) on, one entry
    per iteration. By iteration, ``info["best_cost"][k]`` and ``info["mean_cost"][k]`` are the
    population's best and mean cost after iteration ``k``. The budget is checked between
    generations; each charges one work unit per ``GENERATION_CELLS`` cells of its population's
    walks.

    Examples
    --------
    >>> import covplan
    >>> r = covplan.solve(covplan.load_instance("thesis-5x5"), method="genetic", seed=1)
    >>> r.cost >= 25 and r.info["best_cost"][-1] == r.cost == r.history[-1][1]
    True
    """
    graph = problem.graph
    g = problem.goal_index
    bound = lower_bound(problem)
    dist = (distance_rows(graph.neighbor, np.arange(graph.n)) if params.local_search
            else _NO_DISTANCES)
    t0 = time.perf_counter()
    pop, lens = _initial(problem, params, dist, rng)
    bests, means = [int(lens.min())], [float(lens.mean())]
    history = [(time.perf_counter() - t0, bests[0])]
    stopped = False
    for _ in range(params.iterations):
        if params.stop_at_bound and bests[-1] == bound:
            break
        if budget.exhausted():
            stopped = True
            break
        budget.spend(max(1, int(lens.sum()) // GENERATION_CELLS))
        pop, lens = ops.generation(pop, lens, graph.neighbor, params.crossover, params.mutation,
                                   params.n_elite, params.local_search, dist, g,
                                   int(rng.integers(_SEED_SPAN)))
        bests.append(int(lens.min()))
        means.append(float(lens.mean()))
        history.append((time.perf_counter() - t0, bests[-1]))
    best = int(np.argmin(lens))
    log.debug("genetic: best %d after %d iterations", lens[best], len(history) - 1)
    return SolverOutput(path=pop[best, : lens[best]].copy(), lower_bound=bound,
                        stopped=stopped, history=history,
                        info={"best_cost": bests, "mean_cost": means, "initial_best": bests[0],
                              "iterations_run": len(bests) - 1})


def _initial(problem: CoverageProblem, params: GeneticParams, dist: np.ndarray,
             rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The initial population as rows of one array (width: longest walk + 2n, room for mutants)."""
    graph = problem.graph
    n, s, g = graph.n, problem.start_index, problem.goal_index
    flat, offsets = ops.initial_population(graph.neighbor, s, g, params.population,
                                           4 * n * n + 8, int(rng.integers(_SEED_SPAN)))
    walks = [flat[offsets[i]:offsets[i + 1]] for i in range(params.population)]
    if params.local_search:
        heuristic = np.asarray(solve_heuristic(problem, HeuristicParams(), budget=Budget(1.0),
                                               rng=rng).path)
        walks = [heuristic] + walks[1:]
        walks = [ops.local_search(w, len(w), graph.neighbor, dist, g) for w in walks]
    lens = np.array([len(w) for w in walks], dtype=np.int64)
    pop = np.zeros((params.population, int(lens.max()) + 2 * n), dtype=np.int64)
    for i, w in enumerate(walks):
        pop[i, : len(w)] = w
    return pop, lens
