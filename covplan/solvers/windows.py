"""The window search of ``"lns"``: re-optimise a window of a walk exactly, all else fixed.

Around a cell visited more often than it must be (its forced visits,
:func:`covplan.bounds.forced_visits`), a window of cells is re-optimised while every edge outside
stays fixed: degrees keep their parity, and connectivity cuts are added until the whole
multigraph is connected again. A shorter walk visits each chessboard colour once less, so only
windows with excess cells of both colours are tried; each is searched by
:meth:`covplan.model.CoverMIP.dive`, a depth-first branch and bound on the relaxation, for a walk
2 shorter (every walk's cost has one parity).
"""

from __future__ import annotations

import time
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from covplan.bounds import forced_visits
from covplan.budget import Budget
from covplan.graph import GridGraph
from covplan.model import SUPPORT_EPS, CoverMIP, component_need, cut_need, small_sets
from covplan.multigraph import components
from covplan.problem import CoverageProblem

WINDOW_TIME_S = 0.05  # improving windows take less; the rest would only prove there is none
# Most wide windows are ruled out or improved in 0.01-0.1 s; improving ones took up to 0.5 s
# (48x48).
WIDE_TIME_S = 0.2
# The same caps under a work limit, in units of simplex iterations (covplan.budget).
WINDOW_UNITS = 50
WIDE_UNITS = 200
BUSY_TRIES = 20  # random centres tried for a window clear of those being searched


class WindowSearch:
    """The multiplicities ``x`` of a connected walk and the bookkeeping to improve them."""

    def __init__(self, problem: CoverageProblem, x: NDArray[np.int64], sizes: list[int],
                 wide: int = 0, pool: tuple[ThreadPoolExecutor, int] | None = None) -> None:
        self.problem = problem
        self.pool = pool
        self.graph = problem.graph
        self.reset(x)
        self.wide = wide if wide > sizes[-1] else 0
        self.sizes = sizes + [self.wide] * bool(self.wide)
        self.window = sizes[0]
        self.terminals = problem.terminals()
        self.forced = forced_visits(self.graph, problem.start_index, problem.goal_index)
        self.colour = self.graph.colour()
        self.windows = 0
        self.improved = 0

    def reset(self, x: NDArray[np.int64]) -> None:
        """Search on from the walk ``x`` instead."""
        self.x = x
        self.degree = self.graph.degree(x)

    def cost(self) -> int:
        return int(self.x.sum()) + 1

    def excess_cells(self) -> NDArray[np.int64]:
        visits = (self.degree + self.terminals) // 2
        return np.flatnonzero(visits > self.forced)

    def descend(self, bound: int, budget: Budget, rng: np.random.Generator,
                history: list[tuple[float, int]], t0: float, best_cost: int,
                near: NDArray[np.bool_] | None = None) -> bool:
        """Windows of each size in turn, the next whenever one no longer improves, until the
        cost meets ``bound``; True when the budget stopped it. ``history`` gets each cost
        below ``best_cost``. With ``near``, windows start only around those cells, and spread
        from where they improve."""
        for size in self.sizes:
            self.window = size
            if self.run(budget, rng, history, t0, best_cost, near):
                return True
            best_cost = min(best_cost, self.cost())
            if self.cost() == bound:
                break
        return False

    def run(self, budget: Budget, rng: np.random.Generator,
            history: list[tuple[float, int]], t0: float, best_cost: int,
            near: NDArray[np.bool_] | None = None) -> bool:
        """Improve until no untried excess cell is left; True when the budget stopped it.

        Wide windows are searched one per thread of ``pool`` (HiGHS releases the GIL), on
        windows that share no cell: a window changes only edges between its own cells, so the
        others keep the degrees they were built with; a result is taken only if the walk it
        joins is still connected. Under a work limit each window's search ends on its units,
        not its seconds, and results are taken in the order the windows were started, so that
        which thread finishes first changes nothing."""
        tried = np.zeros(self.graph.n, dtype=bool) if near is None else ~near
        pool = self.pool if self.window == self.wide else None
        slots = 1 if pool is None else pool[1]
        flying: list[tuple[Future[tuple[NDArray[np.int64] | None, int]], int, Window]] = []
        busy = np.zeros(self.graph.n, dtype=bool)
        wide = self.window == self.wide
        stopped = False
        while True:
            stopped = stopped or budget.exhausted()
            while not stopped and len(flying) < slots:
                centre = self._free_centre(tried, busy, rng)
                if centre < 0:
                    break
                self.windows += 1
                window = self._prepare(self._box(centre, self.window))
                if window is None:
                    self._tried(tried, centre)
                    continue
                if budget.by_work:
                    end, units = budget.deadline, min(WIDE_UNITS if wide else WINDOW_UNITS,
                                                      budget.work_left())
                else:
                    end, units = min(budget.deadline, time.perf_counter() + (
                        WIDE_TIME_S if wide else WINDOW_TIME_S)), None
                if pool is None:
                    future: Future[tuple[NDArray[np.int64] | None, int]] = Future()
                    future.set_result(window.dive(end, units))
                else:
                    future = pool[0].submit(window.dive, end, units)
                flying.append((future, centre, window))
                busy[window.members] = True
            if not flying:
                return stopped
            done = flying[0] if budget.by_work else next((f for f in flying if f[0].done()),
                                                         None)
            if done is None:
                wait([f[0] for f in flying], return_when=FIRST_COMPLETED)
                continue
            flying.remove(done)
            future, centre, window = done
            busy[window.members] = False
            new, used = future.result()
            budget.spend(used)
            if self._apply(window, new):
                self.improved += 1
                tried[window.members] = False
                if self.cost() < best_cost:
                    best_cost = self.cost()
                    history.append((time.perf_counter() - t0, best_cost))
            else:
                self._tried(tried, centre)

    def _free_centre(self, tried: NDArray[np.bool_], busy: NDArray[np.bool_],
                     rng: np.random.Generator) -> int:
        """A random untried excess cell whose window holds no ``busy`` cell, or -1."""
        candidates = self.excess_cells()
        candidates = candidates[~tried[candidates] & ~busy[candidates]]
        if len(candidates) == 0:
            return -1
        if not busy.any():
            return int(candidates[rng.integers(len(candidates))])
        for centre in rng.permutation(candidates)[:BUSY_TRIES]:
            if not busy[self._box(int(centre), self.window)].any():
                return int(centre)
        return -1

    def _tried(self, tried: NDArray[np.bool_], centre: int) -> None:
        if self.window == self.wide:  # it holds the centres around it: not tried again
            tried[self._box(centre, self.window // 2)] = True
        else:
            tried[centre] = True

    def _box(self, centre: int, side: int) -> NDArray[np.int64]:
        """Indices of the covered cells in the square of ``side`` cells around ``centre``."""
        rows, cols = self.problem.grid.shape
        r, c = self.graph.cells[centre]
        half = side // 2
        r0, c0 = max(0, r - half), max(0, c - half)
        r1, c1 = min(rows, r0 + side), min(cols, c0 + side)
        block = self.graph.index[r0:r1, c0:c1]
        return block[block >= 0]

    def _prepare(self, cells: NDArray[np.int64]) -> Window | None:
        """The window of ``cells`` with its model, or None when it cannot improve: a walk 2
        shorter visits each colour once less (every edge joins the two), so it needs excess
        cells of both colours."""
        graph = self.graph
        excess = (self.degree[cells] + self.terminals[cells]) // 2 > self.forced[cells]
        if np.unique(self.colour[cells[excess]]).size < 2:
            return None
        local, members = _subgraph(graph, cells)
        edge_ids = graph.edge_of[members[local.edges[:, 0]], _direction(local)]
        current = self.x[edge_ids]
        fixed = self.degree[members] - local.degree(current)
        terminals = self.terminals[members]
        model = CoverMIP(local, (terminals - fixed) % 2,
                         np.maximum(0, 2 * self.forced[members] - terminals - fixed),
                         integer=False, presolve=False)
        sets = small_sets(local)
        model.add_cuts(sets, cut_need(sets, terminals, fixed))
        return Window(self, model, members, edge_ids, current, self.x.copy())

    def _apply(self, window: Window, new: NDArray[np.int64] | None) -> bool:
        """Put the window's new edges into the walk if it stays connected."""
        if new is None:
            return False
        candidate = self.x.copy()
        candidate[window.edge_ids] = new
        if components(self.graph, candidate).max() > 0:  # a window searched beside it joined
            return False
        self.x = candidate
        self.degree[window.members] += window.model.graph.degree(new - window.current)
        return True


@dataclass
class Window:
    """One window's model and what it was built from (``base``: the walk at the time)."""

    search: WindowSearch
    model: CoverMIP
    members: NDArray[np.int64]
    edge_ids: NDArray[np.int64]
    current: NDArray[np.int64]
    base: NDArray[np.int64]

    def dive(self, deadline: float,
             units: int | None = None) -> tuple[NDArray[np.int64] | None, int]:
        """A walk 2 shorter (costs have one parity, see CoverMIP), or None; and the work units
        the search used (at most about ``units``)."""
        return self.model.dive(self.current.sum() - 2, deadline, self._separate, units)

    def _separate(self, values: NDArray[np.float64]) -> bool:
        """Give the model the cut of each component of the walk with the window's edges
        ``values`` (their support); False when it is connected."""
        support = self.base.copy()
        support[self.edge_ids] = values > SUPPORT_EPS
        label = components(self.search.graph, support)
        if label.max() == 0:
            return False
        self.model.add_component_cuts(label[self.members],
                                      component_need(label, self.search.terminals))
        return True


def _subgraph(graph: GridGraph, cells: NDArray[np.int64]) -> tuple[GridGraph, NDArray[np.int64]]:
    """The graph of ``cells`` alone and, per local cell, its index in ``graph``."""
    rc = graph.cells[cells]
    lo = rc.min(axis=0)
    shape = tuple(rc.max(axis=0) - lo + 1)
    mask = np.zeros(shape, dtype=bool)
    mask[rc[:, 0] - lo[0], rc[:, 1] - lo[1]] = True
    local = GridGraph.from_mask(mask)
    members = graph.index[local.cells[:, 0] + lo[0], local.cells[:, 1] + lo[1]]
    return local, members


def _direction(local: GridGraph) -> NDArray[np.int64]:
    """Direction (index of ``MOVES``) from the first to the second cell of each local edge."""
    delta = local.cells[local.edges[:, 1]] - local.cells[local.edges[:, 0]]
    return np.where(delta[:, 0] == 1, 0, 1)  # u < v in row-major order: north or east
