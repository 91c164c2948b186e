"""Method ``"lns"``: near-optimal walks on large grids by windowed integer programming.

Works on the sparse grid graph only (memory linear in the cells), in three steps.

1. *Start*: the linear relaxation (:mod:`covplan.solvers.relaxation`) rounded, its parity
   repaired along shortest paths and its components joined (:func:`rounded_relaxation`). If the
   relaxation does not finish in 40 % of the time, a greedy walk (numba) instead: to the
   unvisited 4-neighbour with the fewest unvisited neighbours (Warnsdorff's rule), else along a
   breadth-first shortest path to the nearest unvisited cell, and at the end to the goal.
2. *Large neighbourhood search*: the walk becomes edge multiplicities (see
   :mod:`covplan.multigraph`). Around a cell visited more often than it must be (its forced
   visits, :func:`covplan.bounds.forced_visits`), a window of cells is re-optimised exactly
   while every edge outside stays fixed: degrees keep their parity, and connectivity cuts are
   added until the whole multigraph is connected again. A shorter walk visits each chessboard
   colour once less, so only windows with excess cells of both colours are tried; each is
   searched by :meth:`covplan.solvers.mip.CoverMIP.dive`, a depth-first branch and bound on the
   relaxation, for a walk 2 shorter (every walk's cost has one parity). Windows are drawn until
   no excess cell is left untried, then two cells wider up to 8x8, then 20x20 ones: on the
   48x48 benchmark grid those find improvements that no 10x10 window holds (2025 to 2023).
3. *Kicks*: the local optimum depends on the start. While time is left, the edges inside a
   random box of the best walk (16x16 twice, then the whole grid) are replaced by the rounding
   of the relaxation solved under edge costs perturbed at random (by up to 10 %; that moves its
   optimal vertex), the walk is repaired, and windows start again around the box; the result
   is kept when it is no longer, until many kicks in a row find nothing shorter: a large
   neighbourhood search with the relaxation as its "recreate" step.

From ``PARALLEL_CELLS`` cells on, wide windows are searched two at a time in threads (HiGHS
releases the GIL), on windows that share no cell. On the 48x48 benchmark grid in
3 s (seeds 100-119) that reached LKH-3's 2023 in 11 of 20 runs (mean 2024.5), two independent
searches in threads in 7 (mean 2025.0).
"""

from __future__ import annotations

import os
import time
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from covplan.bounds import forced_visits
from covplan.errors import CovplanError
from covplan.graph import GridGraph, push
from covplan.multigraph import components, connect, euler_walk, multiplicity, patch
from covplan.problem import CoverageProblem
from covplan.solvers.mip import SUPPORT_EPS, CoverMIP, component_need, cut_need, small_sets
from covplan.solvers.registry import SolverOutput, register
from covplan.solvers.relaxation import Relaxation

WINDOW_CELLS = 6
MAX_WINDOW_CELLS = 8
WINDOW_TIME_S = 0.05  # improving windows take less; the rest would only prove there is none
# After the small windows, wide ones: improvements of 2 that no 10x10 window holds. Most such
# windows are ruled out or improved in 0.01-0.1 s; improving ones took up to 0.5 s (48x48).
WIDE_WINDOW_CELLS = 20
WIDE_TIME_S = 0.2
KICKS_IN_VAIN = 50
# Each perturbed relaxation serves three kicks: two 16x16 boxes and the whole grid (a restart,
# which the floors of rooms need: 1969-1971 there in 10 s, 1969-1977 with boxes alone).
KICK_BOXES = (16, 16, None)
WORKERS = 2
BUSY_TRIES = 20  # random centres tried for a window clear of those being searched
PARALLEL_CELLS = 1000  # below: one thread, so that a seed gives one walk (they end in seconds)
COST_NOISE = 0.1  # kicks round the LP solved with each edge's cost drawn from [1, 1.1)


@register("lns")
def solve_lns(problem: CoverageProblem, *, time_limit: float, rng: np.random.Generator,
              window: int = WINDOW_CELLS, max_window: int = MAX_WINDOW_CELLS,
              wide_window: int = WIDE_WINDOW_CELLS, kicks: int | None = KICKS_IN_VAIN,
              workers: int | None = None, **options: Any) -> SolverOutput:
    """Rounded relaxation, then windowed exact re-optimisation until no window improves; when
    no window of one size improves, windows two cells wider are tried. Then kicks (step 3 of
    the module's description) until the time is up, the walk meets the bound or kicks stop
    paying.

    Options: ``window`` (side of the first square window in cells, default 6), ``max_window``
    (the widest of the small ones, default 8), ``wide_window`` (the side of the wide windows
    tried after them, default 20; 0: none), ``kicks`` (how many kicks in a row may find
    nothing better before the search stops, default 50; 0: no kick; None: kick until the time
    is up or the walk meets the bound) and ``workers`` (threads that search wide windows side
    by side, default 2 from ``PARALLEL_CELLS`` cells on where the machine has two cores or
    more, else 1; with more than one, which window finishes first can change the walk that
    a seed gives).
    """
    if options:
        raise CovplanError(f"method 'lns' takes only the options 'window', 'max_window', "
                           f"'wide_window', 'kicks' and 'workers', got {sorted(options)}")
    if workers is None:
        workers = min(WORKERS, os.cpu_count() or 1) if problem.graph.n >= PARALLEL_CELLS else 1
    for name, value, least in (("window", window, 2), ("max_window", max_window, 2),
                               ("wide_window", wide_window, 0),
                               ("kicks", 0 if kicks is None else kicks, 0),
                               ("workers", workers, 1)):
        if not isinstance(value, int) or value < least:
            raise CovplanError(f"{name} must be an integer >= {least}, got {value!r}")
    sizes = [*range(window, max(window, max_window) + 1, 2)]
    if workers == 1:
        return _search(problem, time_limit, rng, sizes, wide_window, kicks, None)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return _search(problem, time_limit, rng, sizes, wide_window, kicks, (pool, workers))


def _search(problem: CoverageProblem, time_limit: float, rng: np.random.Generator,
            sizes: list[int], wide_window: int, kicks: int | None,
            pool: tuple[ThreadPoolExecutor, int] | None) -> SolverOutput:
    """Steps 1-3 of the module's description; ``pool``: threads for wide windows, and how
    many."""
    t0 = time.perf_counter()
    deadline = t0 + time_limit
    graph, s = problem.graph, problem.start_index
    lp = Relaxation(problem)
    bound, x_lp = lp.solve(t0 + 0.4 * time_limit)
    if x_lp is None:
        start = multiplicity(graph, greedy_walk(graph.neighbor, s, problem.goal_index))
    else:
        start = rounded_relaxation(problem, x_lp)
    history = [(time.perf_counter() - t0, int(start.sum()) + 1)]
    search = _WindowSearch(problem, start, sizes, wide_window, pool)
    timed_out = search.descend(bound, deadline, rng, history, t0, search.cost())
    best, done, in_vain = search.x, 0, 0
    while (x_lp is not None and not timed_out and search.cost() > bound
           and (kicks is None or in_vain < kicks)):
        _, x_alt = lp.solve(deadline, costs=1.0 + COST_NOISE * rng.random(len(graph.edges)))
        if x_alt is None:
            timed_out = True
            break
        for side in KICK_BOXES:
            box = _random_box(problem, side, rng)
            search.reset(spliced(problem, best, x_alt, box))
            timed_out = search.descend(bound, deadline, rng, history, t0, int(best.sum()) + 1,
                                       _grown(problem, box, sizes[0] // 2))
            done += 1
            in_vain = 0 if search.x.sum() < best.sum() else in_vain + 1
            if search.x.sum() <= best.sum():  # equal walks too: the search drifts on plateaus
                best = search.x
            else:
                search.reset(best)
            if timed_out or search.cost() == bound:
                break
    return SolverOutput(path=euler_walk(graph, best, s), lower_bound=bound, timed_out=timed_out,
                        history=history,
                        info={"windows": search.windows, "improved": search.improved,
                              "kicks": done, "workers": 1 if pool is None else pool[1]})


def _random_box(problem: CoverageProblem, side: int | None,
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


class _WindowSearch:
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

    def descend(self, bound: int, deadline: float, rng: np.random.Generator,
                history: list[tuple[float, int]], t0: float, best_cost: int,
                near: NDArray[np.bool_] | None = None) -> bool:
        """Windows of each size in turn, the next whenever one no longer improves, until the
        cost meets ``bound``; True when the deadline stopped it. ``history`` gets each cost
        below ``best_cost``. With ``near``, windows start only around those cells, and spread
        from where they improve."""
        for size in self.sizes:
            self.window = size
            if self.run(deadline, rng, history, t0, best_cost, near):
                return True
            best_cost = min(best_cost, self.cost())
            if self.cost() == bound:
                break
        return False

    def run(self, deadline: float, rng: np.random.Generator,
            history: list[tuple[float, int]], t0: float, best_cost: int,
            near: NDArray[np.bool_] | None = None) -> bool:
        """Improve until no untried excess cell is left; True when the deadline stopped it.

        Wide windows are searched one per thread of ``pool`` (HiGHS releases the GIL), on
        windows that share no cell: a window changes only edges between its own cells, so the
        others keep the degrees they were built with; a result is taken only if the walk it
        joins is still connected."""
        tried = np.zeros(self.graph.n, dtype=bool) if near is None else ~near
        slots = self.pool[1] if self.window == self.wide and self.pool else 1
        flying: list[tuple[Future[NDArray[np.int64] | None], int, _Window]] = []
        busy = np.zeros(self.graph.n, dtype=bool)
        stopped = False
        while True:
            stopped = stopped or time.perf_counter() >= deadline
            while not stopped and len(flying) < slots:
                centre = self._free_centre(tried, busy, rng)
                if centre < 0:
                    break
                self.windows += 1
                window = self._prepare(self._box(centre, self.window))
                if window is None:
                    self._tried(tried, centre)
                    continue
                end = min(deadline, time.perf_counter() + (
                    WIDE_TIME_S if self.window == self.wide else WINDOW_TIME_S))
                if slots == 1:
                    future: Future[NDArray[np.int64] | None] = Future()
                    future.set_result(window.dive(end))
                else:
                    future = self.pool[0].submit(window.dive, end)
                flying.append((future, centre, window))
                busy[window.members] = True
            if not flying:
                return stopped
            done = next((f for f in flying if f[0].done()), None)
            if done is None:
                wait([f[0] for f in flying], return_when=FIRST_COMPLETED)
                continue
            flying.remove(done)
            future, centre, window = done
            busy[window.members] = False
            if self._apply(window, future.result()):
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

    def _prepare(self, cells: NDArray[np.int64]) -> _Window | None:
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
        return _Window(self, model, members, edge_ids, current, self.x.copy())

    def _apply(self, window: _Window, new: NDArray[np.int64] | None) -> bool:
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
class _Window:
    """One window's model and what it was built from (``base``: the walk at the time)."""

    search: _WindowSearch
    model: CoverMIP
    members: NDArray[np.int64]
    edge_ids: NDArray[np.int64]
    current: NDArray[np.int64]
    base: NDArray[np.int64]

    def dive(self, deadline: float) -> NDArray[np.int64] | None:
        """A walk 2 shorter (costs have one parity, see CoverMIP), or None."""
        return self.model.dive(self.current.sum() - 2, deadline, self._separate)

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


def rounded_relaxation(problem: CoverageProblem, x_lp: NDArray[np.float64]) -> NDArray[np.int64]:
    """A connected walk's multiplicities from the relaxation's solution: round, repair parity by
    flipping shortest paths between odd cells, then patch and join the components."""
    return _repaired(problem, np.clip(np.rint(x_lp), 0, 2).astype(np.int64))


def spliced(problem: CoverageProblem, x: NDArray[np.int64], x_lp: NDArray[np.float64],
            box: NDArray[np.bool_]) -> NDArray[np.int64]:
    """The walk ``x`` with the edges inside ``box`` (a cell mask) taken from the rounded
    relaxation ``x_lp``, repaired into a connected walk as in :func:`rounded_relaxation`."""
    edges = problem.graph.edges
    inside = box[edges[:, 0]] & box[edges[:, 1]]
    y = x.copy()
    y[inside] = np.clip(np.rint(x_lp[inside]), 0, 2)
    return _repaired(problem, y)


def _repaired(problem: CoverageProblem, x: NDArray[np.int64]) -> NDArray[np.int64]:
    graph = problem.graph
    odd = (graph.degree(x) - problem.terminals()) % 2 == 1
    _pair_odd_cells(graph.neighbor, graph.edge_of, x, odd)
    return connect(graph, patch(graph, x))


@njit(cache=True)
def _pair_odd_cells(neighbor: NDArray[np.int64], edge_of: NDArray[np.int64], x: NDArray[np.int64],
                    odd: NDArray[np.bool_]) -> None:  # pragma: no cover - compiled
    """Flip every edge of a shortest path from each odd cell to its nearest odd cell: -1 where
    used, +1 where not, which fixes both ends' parity and no other cell's."""
    n = neighbor.shape[0]
    parent = np.full(n, -1, dtype=np.int64)
    stamp = np.zeros(n, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    route = np.empty(n, dtype=np.int64)
    even = ~odd  # _bfs_route looks for the nearest cell that is not "visited"
    for source in range(n):
        if even[source]:
            continue
        even[source] = True
        steps = _bfs_route(neighbor, source, even, -1, parent, stamp, source + 1, queue, route)
        u = source
        for i in range(steps):
            v = route[i]
            for k in range(4):
                if neighbor[u, k] == v:
                    e = edge_of[u, k]
                    x[e] += -1 if x[e] >= 1 else 1
            u = v
        even[u] = True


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


@njit(cache=True)
def greedy_walk(neighbor: NDArray[np.int64], start: int, goal: int) -> NDArray[np.int64]:
    """Warnsdorff walk with breadth-first jumps to the nearest unvisited cell (step 1 above)."""
    n = neighbor.shape[0]
    visited = np.zeros(n, dtype=np.bool_)
    open_around = np.zeros(n, dtype=np.int64)  # unvisited neighbours of each cell
    for u in range(n):
        for k in range(4):
            if neighbor[u, k] >= 0:
                open_around[u] += 1
    walk = np.empty(4 * n + 8, dtype=np.int64)
    length = 0
    parent = np.full(n, -1, dtype=np.int64)
    stamp = np.zeros(n, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    route = np.empty(n, dtype=np.int64)
    current = start
    remaining = n
    rounds = 0
    while True:
        if not visited[current]:
            visited[current] = True
            remaining -= 1
            for k in range(4):
                w = neighbor[current, k]
                if w >= 0:
                    open_around[w] -= 1
        walk = push(walk, length, current)
        length += 1
        if remaining == 0:
            break
        best, best_key = -1, 1 << 30
        for k in range(4):
            v = neighbor[current, k]
            if v >= 0 and not visited[v]:
                key = open_around[v] + (8 if v == goal else 0)
                if key < best_key:
                    best, best_key = v, key
        if best >= 0:
            current = best
            continue
        # breadth-first search for the nearest unvisited cell, then walk there
        rounds += 1
        steps = _bfs_route(neighbor, current, visited, -1, parent, stamp, rounds, queue, route)
        for i in range(steps - 1):
            walk = push(walk, length, route[i])
            length += 1
        current = route[steps - 1]
    if current != goal:
        rounds += 1
        steps = _bfs_route(neighbor, current, visited, goal, parent, stamp, rounds, queue, route)
        out = np.empty(length + steps, dtype=np.int64)
        out[:length] = walk[:length]
        out[length:] = route[:steps]
        return out
    return walk[:length].copy()


@njit(cache=True)
def _bfs_route(neighbor: NDArray[np.int64], source: int, visited: NDArray[np.bool_], target: int,
               parent: NDArray[np.int64], stamp: NDArray[np.int64], mark: int,
               queue: NDArray[np.int64], route: NDArray[np.int64]) -> int:
    """Cells after ``source`` up to ``target`` (or, when ``target`` < 0, the nearest unvisited
    cell) on a shortest path, written into ``route``; returns their number."""
    head, tail = 0, 1
    queue[0] = source
    stamp[source] = mark
    found = -1
    while head < tail and found < 0:
        u = queue[head]
        head += 1
        for k in range(4):
            v = neighbor[u, k]
            if v >= 0 and stamp[v] != mark:
                stamp[v] = mark
                parent[v] = u
                if v == target or (target < 0 and not visited[v]):
                    found = v
                    break
                queue[tail] = v
                tail += 1
    steps = 0
    v = found
    while v != source:
        route[steps] = v
        steps += 1
        v = parent[v]
    route[:steps] = route[:steps][::-1].copy()
    return steps
