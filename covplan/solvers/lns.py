"""Method ``"lns"``: near-optimal walks on large grids by windowed integer programming.

Works on the sparse grid graph only (memory linear in the cells), in three steps.

1. *Start*: the linear relaxation (:class:`covplan.bounds.Relaxation`) rounded, its parity
   repaired along shortest paths and its components joined
   (:func:`covplan.walks.rounded_relaxation`). If the
   relaxation does not finish in 40 % of the time, a greedy walk (numba) instead: to the
   unvisited 4-neighbour with the fewest unvisited neighbours (Warnsdorff's rule), else along a
   breadth-first shortest path to the nearest unvisited cell, and at the end to the goal.
2. *Large neighbourhood search* (:mod:`covplan.solvers.windows`): the walk becomes edge
   multiplicities (see :mod:`covplan.multigraph`); around a cell visited more often than it
   must be, a window of cells is re-optimised exactly while every edge outside stays fixed.
   Windows are drawn until
   no excess cell is left untried, then two cells wider up to 8x8, then 20x20 ones: on the
   48x48 benchmark grid those find improvements that no 10x10 window holds (2025 to 2023).
3. *Kicks*: the local optimum depends on the start. While time is left, the edges inside a
   random box of the best walk (16x16 twice, then the whole grid) are replaced by the rounding
   of the relaxation solved under edge costs perturbed at random (by up to 10 %; that moves its
   optimal vertex), the walk is repaired, and windows start again around the box; the result
   is kept when it is no longer, until many kicks in a row find nothing shorter: a large
   neighbourhood search with the relaxation as its "recreate" step.

From ``PARALLEL_CELLS`` cells on (start and goal differing, time limits of ``TOURS_MIN_S`` or
more), step 3 is instead chained k-opt trials on the order of the walk's first visits
(:mod:`covplan.solvers.kopt`), prepared in a thread beside the first descent: they make the
long exchanges that no window holds.

From ``PARALLEL_CELLS`` cells on, wide windows are searched two at a time in threads (HiGHS
releases the GIL), on windows that share no cell. On the 48x48 benchmark grid (grid seed 0) in
3 s (solver seeds 100-119) that reached LKH-3's 2023 in 11 of 20 runs (mean 2024.5), two
independent searches in threads in 7 (mean 2025.0), with kicks. ``python -m benchmarks
generalise`` measures the method on held-out 48x48 grids against LKH-3's cost (10 runs): with
the trials, 8 and 9 of 10 grids at 3 s in two runs (docs/benchmarks.md, "Large grids").
"""

from __future__ import annotations

import os
import time
from concurrent.futures import Future, ThreadPoolExecutor, TimeoutError
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from covplan.bounds import Relaxation
from covplan.budget import Budget
from covplan.multigraph import euler_walk, multiplicity
from covplan.problem import CoverageProblem
from covplan.solvers.kopt import TourSearch
from covplan.solvers.registry import SolverOutput, check_bool, check_int, register
from covplan.solvers.windows import WindowSearch
from covplan.walks import greedy_walk, rounded_relaxation, spliced

WINDOW_CELLS = 6
MAX_WINDOW_CELLS = 8
# After the small windows, wide ones: improvements of 2 that no 10x10 window holds.
WIDE_WINDOW_CELLS = 20
KICKS_IN_VAIN = 50
# Each perturbed relaxation serves three kicks: two 16x16 boxes and the whole grid (a restart,
# which the floors of rooms need: 1969-1971 there in 10 s, 1969-1977 with boxes alone).
KICK_BOXES = (16, 16, None)
WORKERS = 2
PARALLEL_CELLS = 1000  # below: one thread, so that a seed gives one walk (they end in seconds)
COST_NOISE = 0.1  # kicks round the LP solved with each edge's cost drawn from [1, 1.1)
UPPER_MARGIN = 0.01  # the k-opt ascent's estimate of the cost: the bound and 1 %
# Below this the first descent leaves the trials no time (48x48: 0.5-1.7 s, preparing 0.6 s).
TOURS_MIN_S = 2.0
TOURS_LEFT_S = 0.5  # trials start only with this much time left
# The same under a work limit, in units of covplan.budget (about a millisecond each).
TOURS_MIN_UNITS = 2000
TOURS_LEFT_UNITS = 500


@dataclass(frozen=True)
class LnsParams:
    """Options of ``"lns"``.

    Parameters
    ----------
    window : int
        Side of the first square window in cells (at least 2).
    max_window : int
        The widest of the small windows; they grow by two cells while none improves.
    wide_window : int
        Side of the wide windows tried after them (0: none).
    kicks : int or None
        How many kicks in a row may find nothing better before the search stops (0: no kick;
        None: kick until the time is up or the walk meets the bound).
    workers : int or None
        Threads that search wide windows side by side; None: 2 from ``PARALLEL_CELLS`` cells on
        where the machine has two cores or more (under a work limit whatever the cores, so
        that the walk does not depend on the machine), else 1. With more than one and no work
        limit, which window finishes first can change the walk that a seed gives.
    tours : bool
        From ``PARALLEL_CELLS`` cells on (start and goal differing), spend the time after the
        first descent on k-opt trials (:mod:`covplan.solvers.kopt`) instead of kicks.

    Examples
    --------
    >>> LnsParams(window=4).max_window
    8
    """

    window: int = WINDOW_CELLS
    max_window: int = MAX_WINDOW_CELLS
    wide_window: int = WIDE_WINDOW_CELLS
    kicks: int | None = KICKS_IN_VAIN
    workers: int | None = None
    tours: bool = True

    def __post_init__(self) -> None:
        check_int("window", self.window, 2)
        check_int("max_window", self.max_window, 2)
        check_int("wide_window", self.wide_window, 0)
        check_int("kicks", self.kicks, 0, none_ok=True)
        check_int("workers", self.workers, 1, none_ok=True)
        check_bool("tours", self.tours)


@register("lns", params=LnsParams)
def solve_lns(problem: CoverageProblem, params: LnsParams, *, budget: Budget,
              rng: np.random.Generator) -> SolverOutput:
    """Rounded relaxation, then windowed exact re-optimisation until no window improves; when
    no window of one size improves, windows two cells wider are tried. Then kicks (step 3 of
    the module's description) until the budget is spent, the walk meets the bound or kicks
    stop paying."""
    workers = params.workers
    if workers is None:
        cores = WORKERS if budget.by_work else os.cpu_count() or 1
        workers = min(WORKERS, cores) if problem.graph.n >= PARALLEL_CELLS else 1
    sizes = [*range(params.window, max(params.window, params.max_window) + 1, 2)]
    enough = (budget.work_left() >= TOURS_MIN_UNITS if budget.by_work
              else budget.seconds_left() >= TOURS_MIN_S)
    tours = (params.tours and problem.graph.n >= PARALLEL_CELLS and enough
             and problem.start_index != problem.goal_index)
    beside = ThreadPoolExecutor(max_workers=1) if tours else None
    try:
        if workers == 1:
            return _search(problem, budget, rng, sizes, params, None, beside)
        with ThreadPoolExecutor(max_workers=workers) as pool:
            return _search(problem, budget, rng, sizes, params, (pool, workers), beside)
    finally:
        if beside is not None:  # a preparation left unused ends on its own, without delaying us
            beside.shutdown(wait=False)


def _search(problem: CoverageProblem, budget: Budget, rng: np.random.Generator,
            sizes: list[int], params: LnsParams, pool: tuple[ThreadPoolExecutor, int] | None,
            beside: ThreadPoolExecutor | None) -> SolverOutput:
    """Steps 1-3 of the module's description; ``pool``: threads for wide windows, and how
    many; ``beside``: a thread that prepares the k-opt trials during the first descent (None:
    kicks instead; under a work limit the search waits for it, the time limit aside)."""
    t0 = time.perf_counter()
    graph, s = problem.graph, problem.start_index
    lp = Relaxation(problem)
    bound, x_lp = lp.solve(budget.part(0.4))
    if x_lp is None:
        start = multiplicity(graph, greedy_walk(graph.neighbor, s, problem.goal_index))
    else:
        start = rounded_relaxation(problem, x_lp)
    history = [(time.perf_counter() - t0, int(start.sum()) + 1)]
    tours = None if beside is None else beside.submit(TourSearch, problem,
                                                       (1 + UPPER_MARGIN) * max(bound, 1))
    search = WindowSearch(problem, start, sizes, params.wide_window, pool)
    stopped = search.descend(bound, budget, rng, history, t0, search.cost())
    best, done, in_vain, trials = search.x, 0, 0, 0
    time_for_trials = (budget.work_left() >= TOURS_LEFT_UNITS if budget.by_work
                       else budget.seconds_left() >= TOURS_LEFT_S)
    prepared = (None if tours is None or stopped or search.cost() == bound or not time_for_trials
                else _ready(tours, budget.deadline - (0.0 if budget.by_work else TOURS_LEFT_S)))
    if prepared is not None:
        shorter, trials = prepared.polish(best, budget, int(rng.integers(2**31)), bound - 1)
        stopped = True  # the trials ran to the end of the budget
        if shorter is not None:
            best = shorter
            history.append((time.perf_counter() - t0, int(best.sum()) + 1))
    while (x_lp is not None and not stopped and search.cost() > bound
           and (params.kicks is None or in_vain < params.kicks)):
        _, x_alt = lp.solve(budget, costs=1.0 + COST_NOISE * rng.random(len(graph.edges)))
        if x_alt is None:
            stopped = True
            break
        for side in KICK_BOXES:
            box = random_box(problem, side, rng)
            search.reset(spliced(problem, best, x_alt, box))
            stopped = search.descend(bound, budget, rng, history, t0, int(best.sum()) + 1,
                                     _grown(problem, box, sizes[0] // 2))
            done += 1
            in_vain = 0 if search.x.sum() < best.sum() else in_vain + 1
            if search.x.sum() <= best.sum():  # equal walks too: the search drifts on plateaus
                best = search.x
            else:
                search.reset(best)
            if stopped or search.cost() == bound:
                break
    return SolverOutput(path=euler_walk(graph, best, s), lower_bound=bound, stopped=stopped,
                        history=history,
                        info={"windows": search.windows, "improved": search.improved,
                              "kicks": done, "trials": trials,
                              "workers": 1 if pool is None else pool[1]})


def _ready(tours: Future[TourSearch], until: float) -> TourSearch | None:
    """The prepared trials, waiting for them until ``until`` at most (None: kicks instead; a
    fresh install compiles the trials' kernels for about 15 s, beside the search)."""
    try:
        return tours.result(timeout=max(0.0, until - time.perf_counter()))
    except TimeoutError:
        return None


def random_box(problem: CoverageProblem, side: int | None,
                rng: np.random.Generator) -> NDArray[np.bool_]:
    """A square of ``side`` cells around a random free cell (so never empty, even where whole
    regions are blocked), clipped to the grid; all cells if ``side`` is None."""
    cells = problem.graph.cells
    if side is None:
        return np.ones(len(cells), dtype=bool)
    lo = cells[rng.integers(len(cells))] - side // 2
    return ((cells >= lo) & (cells < lo + side)).all(axis=1)


def _grown(problem: CoverageProblem, box: NDArray[np.bool_], margin: int) -> NDArray[np.bool_]:
    """The cells within ``margin`` rows and columns of the box."""
    cells = problem.graph.cells
    lo, hi = cells[box].min(axis=0) - margin, cells[box].max(axis=0) + margin
    return ((cells >= lo) & (cells <= hi)).all(axis=1)
