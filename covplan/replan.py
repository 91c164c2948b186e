"""Re-planning when the robot meets an unknown obstacle (thesis section 5.2, appendix D).

The robot has driven part of a cover walk; a waypoint ahead turned out to be blocked. What is left
is a different problem from :class:`covplan.CoverageProblem`: on the grid minus the blocked cells,
walk from the current cell to the goal through every free cell *not yet visited* that is still
reachable; visited cells may be crossed but need not be (a Steiner-like cover walk). Two
strategies answer it:

``"fast"`` (the default)
    The walk as an order of first visits of the required cells, joined by shortest paths.
    Breadth-first distance rows from every required cell, a nearest-neighbour order (ties to the
    cell with the fewest uncovered neighbours, Warnsdorff's rule), then 2-opt and Or-opt moves on
    neighbour lists and random double-bridge kicks (iterated local search) while ``kicks`` and the
    time limit allow; joining the order skips cells already crossed on the way. All compiled with
    numba: milliseconds on a 32x32 grid.
``"thesis"``
    The thesis's rule: from the last visited waypoint (the current cell: the robot stops there
    when it sees the obstacle ahead), with the blocked waypoint deleted, run the least-visited walk
    of section 4.2.3 again, every cell starting with the visits it already has, so the walk seeks
    the unvisited ones; the shortest of the eight direction priorities is kept.

Examples
--------
>>> import numpy as np
>>> import covplan
>>> problem = covplan.CoverageProblem(covplan.Grid.from_room(), start=(0, 0), goal=(4, 4))
>>> visited = np.zeros((5, 5), dtype=bool)
>>> visited[0, :3] = True                     # drove (0, 0) -> (0, 2), (0, 3) is blocked
>>> r = covplan.replan(problem, visited, current=(0, 2), blocked=[(0, 3)])
>>> r.cost, r.lower_bound, r.unreachable
(23, 23, [])
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from covplan.bounds import parity_ceil
from covplan.errors import CovplanError, InvalidPathError, InvalidProblemError, UnknownMethodError
from covplan.graph import GridGraph, reachable_mask
from covplan.grid import Cell
from covplan.problem import CoverageProblem, Status
from covplan.seeds import generator
from covplan.solvers.heuristic import PRIORITIES, least_visited_kernel
from covplan.solvers.registry import Seed

log = logging.getLogger(__name__)

STRATEGIES = ("fast", "thesis")
NEIGHBOURS = 10  # candidate list length of the local search
KICKS = 500
KICK_SPAN = 30  # stops between the cuts of a kick
KICK_CHUNK = 25  # kicks between two looks at the clock
MAX_DISTANCE_ENTRIES = 20_000_000  # int32 distance rows: 80 MB at most (a 64x64 grid fits)


@dataclass
class ReplanResult:
    """What :func:`replan` returns.

    ``path`` runs from the current cell to the goal, (k, 2) of (row, col); ``cost = len(path)``
    (the thesis metric; the current cell counts, as in a plan from the start). ``lower_bound`` is
    proven for the re-planning problem (see :func:`replan`). ``unreachable`` lists the unvisited
    cells the blocked ones cut off (skipped); ``free`` is the map the plan was made on.
    """

    problem: CoverageProblem = field(repr=False)
    path: NDArray[np.int64]
    lower_bound: int
    status: Status
    runtime_s: float
    method: str
    required: int
    unreachable: list[Cell]
    free: NDArray[np.bool_] = field(repr=False)
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def cost(self) -> int:
        return int(len(self.path))

    @property
    def optimal(self) -> bool:
        return self.cost == self.lower_bound

    @property
    def gap(self) -> float:
        return (self.cost - self.lower_bound) / self.lower_bound

    @property
    def length_m(self) -> float:
        return self.problem.length_m(self.path)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary, the path included as a list of [row, col]."""
        return {
            "method": self.method, "cost": self.cost, "length_m": self.length_m,
            "lower_bound": self.lower_bound, "optimal": self.optimal, "gap": self.gap,
            "status": self.status.value, "runtime_s": self.runtime_s, "required": self.required,
            "unreachable": [list(c) for c in self.unreachable], "path": self.path.tolist(),
            "info": self.info,
        }


def replan(problem: CoverageProblem, visited: ArrayLike, current: Cell, blocked: ArrayLike = (),
           method: str = "fast", time_limit: float = 0.05, seed: Seed = None,
           kicks: int = KICKS) -> ReplanResult:
    """A new plan from ``current`` to the goal that covers what is left (thesis section 5.2).

    Parameters
    ----------
    problem : CoverageProblem
        The original problem; its goal stays the goal.
    visited : array_like of bool or int, shape ``problem.grid.shape``
        Visits so far per cell (True or a positive count where the robot has been). The
        ``"thesis"`` strategy starts its visit counts from it; ``current`` counts as visited.
    current : (row, col)
        Where the robot is: a free cell of the problem, not blocked.
    blocked : array_like of (row, col), shape (k, 2)
        Cells found blocked during execution (all of them so far). The goal may not be one.
    method : {"fast", "thesis"}
        See :mod:`covplan.replan`.
    time_limit : float
        Seconds for the kicks of ``"fast"``; the descent before them always runs to its end.
    seed : int, numpy Generator or None
        Draws the kicks; the same seed gives the same plan.
    kicks : int
        Most double-bridge kicks of ``"fast"`` (0: nearest neighbour and descent only); it stops
        sooner after as many kicks in a row in vain as there are cells to visit.

    Returns
    -------
    ReplanResult
        A checked plan: it starts at ``current``, ends at the goal, moves in 4-adjacent steps on
        free, unblocked cells, and visits every unvisited cell still reachable; with the executed
        prefix it covers every reachable free cell. Its lower bound holds for any such plan:
        each step changes the chessboard colour, so with ``a`` cells of ``current``'s colour and
        ``b`` of the other among those it must visit (the required ones, ``current``, the goal),
        the cost is at least ``2 max(b, a - 1) + 1`` when the goal has ``current``'s colour, else
        ``2 max(a, b)`` (as in :func:`covplan.lower_bound`); and at least
        ``d(current, r) + d(r, goal) + 1`` for each such cell ``r``, at the same parity.

    Raises
    ------
    InvalidProblemError
        Bad ``visited``, ``current`` or ``blocked``; ``current`` or the goal blocked; the goal cut
        off from ``current``.

    Examples
    --------
    >>> import numpy as np, covplan
    >>> p = covplan.CoverageProblem(covplan.Grid.from_ascii("...\\n...\\n..."), (0, 0), (2, 2))
    >>> seen = np.zeros((3, 3), dtype=int); seen[0, 0] = 1
    >>> r = covplan.replan(p, seen, (0, 0), blocked=[(1, 1)], method="thesis")
    >>> r.path.tolist()[:3], r.cost >= r.lower_bound
    ([[0, 0], [1, 0], [2, 0]], True)
    """
    t0 = time.perf_counter()
    if method not in STRATEGIES:
        raise UnknownMethodError(f"method must be one of {list(STRATEGIES)}, got {method!r}")
    if not (isinstance(time_limit, (int, float)) and time_limit > 0 and not math.isnan(time_limit)):
        raise InvalidProblemError(f"time_limit must be a positive number of seconds, got "
                                  f"{time_limit!r}")
    if isinstance(kicks, bool) or not isinstance(kicks, (int, np.integer)) or kicks < 0:
        raise InvalidProblemError(f"kicks must be a non-negative integer, got {kicks!r}")
    counts = _checked_visits(problem, visited)
    cur = _checked_current(problem, current)
    _check_history(problem, counts, cur)
    free = problem.grid.free & ~_checked_blocked(problem, blocked, cur)
    reach = reachable_mask(free, cur)
    if not reach[problem.goal]:
        raise InvalidProblemError(f"goal {problem.goal} is cut off from current {cur} by the "
                                  f"blocked cells")
    counts[cur] = max(counts[cur], 1)
    unreachable = [(int(r), int(c)) for r, c in
                   np.argwhere(problem.cover_mask & free & ~reach & (counts == 0))]
    graph = GridGraph.from_mask(reach)
    s, g = int(graph.index[cur]), int(graph.index[problem.goal])
    need = counts[graph.cells[:, 0], graph.cells[:, 1]] == 0
    if method == "fast":
        walk, distances, info = _fast(graph, s, g, need, t0 + time_limit, int(kicks),
                                      generator(seed))
    else:
        walk, info = _thesis(graph, s, g, counts[graph.cells[:, 0], graph.cells[:, 1]])
        distances, _ = _distance_rows(graph.neighbor, np.array([s, g], dtype=np.int64),
                                      np.full(graph.n, -1, dtype=np.int64), 0)
    path = graph.cells[walk]
    _check_plan(free, need, graph, cur, problem.goal, path)
    bound = _bound(graph, distances[0], distances[-1], s, g, need)
    runtime = time.perf_counter() - t0
    timed_out = bool(info.pop("timed_out", False))
    status = (Status.OPTIMAL if bound == len(path) else
              Status.TIME_LIMIT if timed_out else Status.FEASIBLE)
    log.debug("replan %s: %d required, cost %d bound %d in %.4f s", method, int(need.sum()),
              len(path), bound, runtime)
    return ReplanResult(problem=problem, path=path, lower_bound=bound, status=status,
                        runtime_s=runtime, method=method, required=int(need.sum()),
                        unreachable=unreachable, free=free, info=info)


def _checked_visits(problem: CoverageProblem, visited: ArrayLike) -> NDArray[np.int64]:
    array = np.asarray(visited)
    if array.shape != problem.grid.shape:
        raise InvalidProblemError(f"visited must have the grid's shape {problem.grid.shape}, got "
                                  f"{array.shape}")
    if array.dtype != np.bool_ and array.dtype.kind not in "iu":
        raise InvalidProblemError(f"visited must be boolean or integer visit counts, got dtype "
                                  f"{array.dtype}")
    counts = array.astype(np.int64)
    if (counts < 0).any():
        raise InvalidProblemError(f"visited counts must be >= 0, got {int(counts.min())}")
    on_obstacle = np.argwhere((counts > 0) & ~problem.grid.free)
    if len(on_obstacle):
        raise InvalidProblemError(f"visited marks {len(on_obstacle)} known obstacle cells, first "
                                  f"{tuple(int(v) for v in on_obstacle[0])}")
    return counts


def _check_history(problem: CoverageProblem, counts: NDArray[np.int64], current: Cell) -> None:
    """The robot drove a walk from the start to ``current``: the visited cells and ``current``
    are one 4-connected set that holds the start."""
    seen = counts > 0
    seen[current] = True
    if not seen[problem.start]:
        raise InvalidProblemError(f"visited must mark start {problem.start}, where the walk so far "
                                  f"began, unless current is the start; got current {current}")
    apart = np.argwhere(seen & ~reachable_mask(seen, problem.start))
    if len(apart):
        raise InvalidProblemError(f"visited and current must form one walk from start "
                                  f"{problem.start}: cell {tuple(int(v) for v in apart[0])} is "
                                  f"not connected to it through visited cells")


def _checked_current(problem: CoverageProblem, current: Any) -> Cell:
    try:
        values = tuple(current)
    except TypeError:
        values = ()
    if len(values) != 2 or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool)
                                   for v in values):
        raise InvalidProblemError(f"current must be a (row, col) pair of integers, got "
                                  f"{current!r}")
    cell = (int(values[0]), int(values[1]))
    if not problem.grid.contains(cell):
        raise InvalidProblemError(f"current {cell} lies outside the {problem.grid.shape[0]}x"
                                  f"{problem.grid.shape[1]} grid")
    if not problem.cover_mask[cell]:
        raise InvalidProblemError(f"current {cell} is not a cell of the problem (an obstacle, or "
                                  f"cut off from start {problem.start})")
    return cell


def _checked_blocked(problem: CoverageProblem, blocked: ArrayLike, current: Cell
                     ) -> NDArray[np.bool_]:
    cells = np.asarray(blocked)
    if cells.size == 0:
        cells = cells.reshape(0, 2).astype(np.int64)
    if cells.ndim != 2 or cells.shape[1] != 2 or cells.dtype.kind not in "iu":
        raise InvalidProblemError(f"blocked must be a (k, 2) integer array of (row, col), got "
                                  f"shape {cells.shape} dtype {cells.dtype}")
    rows, cols = problem.grid.shape
    outside = (cells[:, 0] < 0) | (cells[:, 0] >= rows) | (cells[:, 1] < 0) | (cells[:, 1] >= cols)
    if outside.any():
        cell = tuple(int(v) for v in cells[int(np.argmax(outside))])
        raise InvalidProblemError(f"blocked cell {cell} lies outside the {rows}x{cols} grid")
    mask = np.zeros(problem.grid.shape, dtype=bool)
    mask[cells[:, 0], cells[:, 1]] = True
    for name, cell in (("current", current), ("goal", problem.goal)):
        if mask[cell]:
            raise InvalidProblemError(f"{name} {cell} is blocked: no plan can "
                                      f"{'start' if name == 'current' else 'end'} there")
    return mask


def _check_plan(free: NDArray[np.bool_], need: NDArray[np.bool_], graph: GridGraph, current: Cell,
                goal: Cell, path: NDArray[np.int64]) -> None:
    """Guard against a solver bug: the plan must be a walk current -> goal on free cells that
    crosses every required cell."""
    steps = np.abs(np.diff(path, axis=0)).sum(axis=1)
    seen = np.zeros(free.shape, dtype=bool)
    seen[path[:, 0], path[:, 1]] = True
    required = graph.cells[need]
    if (tuple(path[0]) != current or tuple(path[-1]) != goal or (steps != 1).any()
            or not free[path[:, 0], path[:, 1]].all() or not seen[required[:, 0],
                                                                    required[:, 1]].all()):
        raise InvalidPathError(f"re-planning produced an invalid plan from {current} to {goal} "
                               f"(a bug): {path.tolist()}")


def _bound(graph: GridGraph, from_s: NDArray[np.int32], from_g: NDArray[np.int32], s: int, g: int,
           need: NDArray[np.bool_]) -> int:
    """Proven lower bound of :func:`replan`: chessboard colours, then distances through a cell."""
    colour = graph.colour()
    must = need.copy()  # cells any plan visits at least once
    must[s] = must[g] = True
    own = int(((colour == colour[s]) & must).sum())
    other = int(must.sum()) - own
    if colour[g] == colour[s]:  # own colour visited once more than the other
        by_colour = 2 * max(other, own - 1) + 1
    else:  # both colours equally often
        by_colour = 2 * max(own, other)
    through = int((from_s[must] + from_g[must]).max()) + 1
    return max(by_colour, parity_ceil(graph, s, g, through))


@dataclass
class Drive:
    """What :func:`simulate` returns: the cells driven, the obstacles met in order, and each
    re-plan with the index in ``walk`` of the cell the robot stood on when it made it."""

    walk: NDArray[np.int64]
    blocked: list[Cell]
    events: list[tuple[int, ReplanResult]]


def simulate(problem: CoverageProblem, plan: ArrayLike, hidden: ArrayLike, method: str = "fast",
             time_limit: float = 0.05, seed: Seed = None, kicks: int = KICKS) -> Drive:
    """Drive ``plan`` where the ``hidden`` cells are obstacles seen only when about to enter them,
    re-planning with :func:`replan` at each (the scenario of thesis Figure 5.10).

    Parameters
    ----------
    problem : CoverageProblem
    plan : array_like, shape (k, 2)
        The cells to drive, from ``problem.start``.
    hidden : array_like, shape (h, 2)
        Unknown obstacles; neither the start nor the goal.
    method, time_limit, seed, kicks
        As for :func:`replan`; the seed is drawn from once for the whole drive.

    Examples
    --------
    >>> import covplan
    >>> p = covplan.CoverageProblem(covplan.Grid.from_room(), start=(0, 0), goal=(4, 4))
    >>> plan = covplan.solve(p, method="exact").path
    >>> drive = simulate(p, plan, hidden=[(2, 2)], seed=0)
    >>> drive.blocked, len(drive.events), bool((drive.walk == (2, 2)).all(axis=1).any())
    ([(2, 2)], 1, False)
    """
    route = np.asarray(plan, dtype=np.int64)
    if route.ndim != 2 or route.shape[1:] != (2,) or len(route) == 0 or \
            tuple(route[0]) != problem.start:
        raise InvalidProblemError(f"plan must be a (k, 2) array of cells from start "
                                  f"{problem.start}, got shape {route.shape}")
    _check_steps(problem, route)
    hidden_mask = _checked_blocked(problem, hidden, problem.start)
    rng = generator(seed)
    visits = np.zeros(problem.grid.shape, dtype=np.int64)
    walk = [problem.start]
    visits[problem.start] = 1
    blocked: list[Cell] = []
    events = []
    step = 1
    while step < len(route):
        cell = (int(route[step, 0]), int(route[step, 1]))
        if hidden_mask[cell]:
            blocked.append(cell)
            result = replan(problem, visits, walk[-1], blocked, method=method,
                            time_limit=time_limit, seed=rng, kicks=kicks)
            events.append((len(walk) - 1, result))
            route, step = result.path, 1
            continue
        walk.append(cell)
        visits[cell] += 1
        step += 1
    return Drive(walk=np.array(walk, dtype=np.int64), blocked=blocked, events=events)


def _check_steps(problem: CoverageProblem, route: NDArray[np.int64]) -> None:
    """``route`` is a walk: free cells of the grid, each 4-adjacent to the one before."""
    rows, cols = problem.grid.shape
    inside = (route[:, 0] >= 0) & (route[:, 0] < rows) & (route[:, 1] >= 0) & (route[:, 1] < cols)
    if not inside.all():
        bad = tuple(int(v) for v in route[np.argmin(inside)])
        raise InvalidProblemError(f"plan must stay on the {rows}x{cols} grid, cell {bad} is off it")
    on_free = problem.grid.free[route[:, 0], route[:, 1]]
    if not on_free.all():
        bad = tuple(int(v) for v in route[np.argmin(on_free)])
        raise InvalidProblemError(f"plan must move on free cells, cell {bad} is a known obstacle")
    jumps = np.flatnonzero(np.abs(np.diff(route, axis=0)).sum(axis=1) != 1)
    if len(jumps):
        i = int(jumps[0])
        raise InvalidProblemError(f"plan must be a walk of 4-adjacent steps, step {i + 1} goes "
                                  f"from {tuple(int(v) for v in route[i])} to "
                                  f"{tuple(int(v) for v in route[i + 1])}")


# --- strategy "fast": order of first visits of the required cells -------------------------------

def _fast(graph: GridGraph, s: int, g: int, need: NDArray[np.bool_], deadline: float, kicks: int,
          rng: np.random.Generator) -> tuple[NDArray[np.int64], NDArray[np.int32], dict[str, Any]]:
    middle = np.flatnonzero(need & (np.arange(graph.n) != s) & (np.arange(graph.n) != g))
    cell_of = np.concatenate([[s], middle, [g]]).astype(np.int64)
    if len(cell_of) * graph.n > MAX_DISTANCE_ENTRIES:
        raise CovplanError(f"method 'fast' needs {len(cell_of)} distance rows of {graph.n} cells, "
                           f"more than {MAX_DISTANCE_ENTRIES} entries; use method='thesis'")
    stop_of = np.full(graph.n, -1, dtype=np.int64)
    stop_of[middle] = np.arange(1, len(middle) + 1)
    distances, nearest = _distance_rows(graph.neighbor, cell_of, stop_of, NEIGHBOURS)
    tour = _nearest_neighbour_order(graph.neighbor, distances, cell_of, need)
    _descend(tour, distances, cell_of, nearest, np.ones(len(tour), dtype=np.bool_))
    best, best_cost = tour.copy(), _tour_cost(tour, distances, cell_of)
    draws = rng.random((kicks if len(tour) >= 5 else 0, 3))
    tried, idle, timed_out = 0, 0, False
    # chunks of kicks, so the time limit is looked at between them; a stop per kick in vain
    while tried < len(draws) and idle < len(tour):
        if time.perf_counter() > deadline:
            timed_out = True
            break
        chunk = draws[tried:tried + KICK_CHUNK]
        best_cost, idle = _kick(best, best_cost, idle, distances, cell_of, nearest, chunk)
        tried += len(chunk)
    walk = _join(best, distances, cell_of, graph.neighbor, need)
    return walk, distances, {"kicks": tried, "timed_out": timed_out, "order_cost": best_cost}


@njit(cache=True)
def _kick(best: NDArray[np.int64], best_cost: int, idle: int, distances: NDArray[np.int32],
          cell_of: NDArray[np.int64], nearest: NDArray[np.int64],
          draws: NDArray[np.float64]) -> tuple[int, int]:  # pragma: no cover - compiled
    """Iterated local search: per row of ``draws`` (three uniforms) a double bridge between
    nearby stops (cuts at most ``KICK_SPAN`` apart, which the descent can repair; far cuts make
    joins too long), a descent from the stops at the new joins, and ``best`` kept in place.
    Returns the best cost and the kicks in a row that did not improve it."""
    m = best.shape[0]
    tour = np.empty(m, dtype=np.int64)
    for u in draws:
        first = 1 + int(u[0] * (m - 4))  # 1 <= first < second < third <= m - 2
        second = min(first + 1 + int(u[1] * KICK_SPAN), m - 3)
        third = min(second + 1 + int(u[2] * KICK_SPAN), m - 2)
        active = np.zeros(m, dtype=np.bool_)
        for c in (first, second, third):
            active[best[c - 1]] = active[best[c]] = True
        moved = third - second
        tour[:first] = best[:first]
        tour[first:first + moved] = best[second:third]
        tour[first + moved:third] = best[first:second]
        tour[third:] = best[third:]
        _descend(tour, distances, cell_of, nearest, active)
        cost = _tour_cost(tour, distances, cell_of)
        idle += 1
        if cost < best_cost:
            best[:] = tour
            best_cost, idle = cost, 0
    return best_cost, idle


@njit(cache=True)
def _distance_rows(neighbor: NDArray[np.int64], sources: NDArray[np.int64],
                   stop_of: NDArray[np.int64],
                   k: int) -> tuple[NDArray[np.int32], NDArray[np.int64]]:  # pragma: no cover
    """Breadth-first steps from each source to every cell (-1 where unreachable), and for each
    source the first ``k`` other stops the search meets (``stop_of[cell]`` >= 0 marks a stop): its
    nearest ones, -1 padded."""
    n = neighbor.shape[0]
    rows = np.full((sources.shape[0], n), -1, dtype=np.int32)
    nearest = np.full((sources.shape[0], k), -1, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    for i in range(sources.shape[0]):
        row = rows[i]
        row[sources[i]] = 0
        queue[0] = sources[i]
        head, tail, found = 0, 1, 0
        while head < tail:
            u = queue[head]
            head += 1
            if found < k and stop_of[u] >= 0 and u != sources[i]:
                nearest[i, found] = stop_of[u]
                found += 1
            for j in range(4):
                v = neighbor[u, j]
                if v >= 0 and row[v] < 0:
                    row[v] = row[u] + 1
                    queue[tail] = v
                    tail += 1
    return rows, nearest


@njit(cache=True)
def _nearest_neighbour_order(neighbor: NDArray[np.int64], distances: NDArray[np.int32],
                             cell_of: NDArray[np.int64],
                             need: NDArray[np.bool_]) -> NDArray[np.int64]:  # pragma: no cover
    """Stops in nearest-neighbour order from stop 0; ties go to the cell with the fewest required
    uncovered neighbours (Warnsdorff), so corridors are not left behind."""
    m = cell_of.shape[0]
    open_around = np.zeros(neighbor.shape[0], dtype=np.int64)
    for u in range(neighbor.shape[0]):
        for k in range(4):
            if neighbor[u, k] >= 0 and need[neighbor[u, k]]:
                open_around[u] += 1
    done = np.zeros(m, dtype=np.bool_)
    tour = np.empty(m, dtype=np.int64)
    tour[0], tour[m - 1] = 0, m - 1
    at = 0
    for step in range(1, m - 1):
        best, best_key = -1, 1 << 40
        for b in range(1, m - 1):
            if not done[b]:
                key = distances[at, cell_of[b]] * 8 + open_around[cell_of[b]]
                if key < best_key:
                    best, best_key = b, key
        done[best] = True
        tour[step] = best
        for k in range(4):
            v = neighbor[cell_of[best], k]
            if v >= 0:
                open_around[v] -= 1
        at = best
    return tour


@njit(cache=True)
def _tour_cost(tour: NDArray[np.int64], distances: NDArray[np.int32],
               cell_of: NDArray[np.int64]) -> int:  # pragma: no cover - compiled
    total = 1
    for i in range(tour.shape[0] - 1):
        total += distances[tour[i], cell_of[tour[i + 1]]]
    return total


@njit(cache=True)
def _descend(tour: NDArray[np.int64], distances: NDArray[np.int32], cell_of: NDArray[np.int64],
             nearest: NDArray[np.int64], active: NDArray[np.bool_]) -> None:  # pragma: no cover
    """First-improvement 2-opt and Or-opt (segments of 1-3 stops, either way round) on the
    neighbour lists, in place, end stops fixed, until no move improves. Don't-look bits: only
    stops flagged in ``active`` are tried; a move flags the stops at its new joins."""
    m = tour.shape[0]
    pos = np.empty(m, dtype=np.int64)
    for i in range(m):
        pos[tour[i]] = i
    improved = True
    while improved:
        improved = False
        for i in range(m - 1):
            if not active[tour[i]]:
                continue
            if _two_opt(tour, pos, i, distances, cell_of, nearest, active) or (
                    1 <= i and _or_opt(tour, pos, i, distances, cell_of, nearest, active)):
                improved = True
            else:
                active[tour[i]] = False


@njit(cache=True)
def _two_opt(tour: NDArray[np.int64], pos: NDArray[np.int64], i: int, distances: NDArray[np.int32],
             cell_of: NDArray[np.int64], nearest: NDArray[np.int64],
             active: NDArray[np.bool_]) -> bool:  # pragma: no cover - compiled
    """A 2-opt move that joins ``tour[i]`` to one of its near stops, if one gains."""
    m = tour.shape[0]
    a = tour[i]
    for b in nearest[a]:
        if b < 0:
            break
        lo, hi = min(i, pos[b]), max(i, pos[b])
        if hi - lo < 2:
            continue
        for variant in range(2):  # reverse lo+1..hi, or lo..hi-1
            first, last = (lo + 1, hi) if variant == 0 else (lo, hi - 1)
            if first < 1 or last > m - 2:
                continue
            before, after = tour[first - 1], tour[last + 1]
            old = distances[before, cell_of[tour[first]]] + distances[tour[last], cell_of[after]]
            new = distances[before, cell_of[tour[last]]] + distances[tour[first], cell_of[after]]
            if new < old:
                for stop in (before, after, tour[first], tour[last]):
                    active[stop] = True
                tour[first:last + 1] = tour[first:last + 1][::-1].copy()
                for j in range(first, last + 1):
                    pos[tour[j]] = j
                return True
    return False


@njit(cache=True)
def _or_opt(tour: NDArray[np.int64], pos: NDArray[np.int64], i: int, distances: NDArray[np.int32],
            cell_of: NDArray[np.int64], nearest: NDArray[np.int64],
            active: NDArray[np.bool_]) -> bool:  # pragma: no cover - compiled
    """Move the segment of 1-3 stops starting at ``i`` next to a near stop, if that gains."""
    m = tour.shape[0]
    for length in range(1, 4):
        end = i + length - 1
        if end > m - 2:
            return False
        head, tail = tour[i], tour[end]
        prev, nxt = tour[i - 1], tour[end + 1]
        gain = (distances[prev, cell_of[head]] + distances[tail, cell_of[nxt]]
                - distances[prev, cell_of[nxt]])
        for side in range(2):
            for b in nearest[head if side == 0 else tail]:
                if b < 0:
                    break
                for p in (pos[b] - 1, pos[b]):  # insert between tour[p] and tour[p + 1]
                    if p < 0 or p > m - 2 or (i - 1 <= p <= end):
                        continue
                    x, y = tour[p], tour[p + 1]
                    keep = distances[x, cell_of[head]] + distances[tail, cell_of[y]]
                    flip = distances[x, cell_of[tail]] + distances[head, cell_of[y]]
                    base = distances[x, cell_of[y]]
                    if min(keep, flip) - base < gain:
                        for stop in (prev, nxt, head, tail, x, y):
                            active[stop] = True
                        _move(tour, pos, i, end, p, flip < keep)
                        return True
    return False


@njit(cache=True)
def _move(tour: NDArray[np.int64], pos: NDArray[np.int64], i: int, end: int, p: int,
          flip: bool) -> None:  # pragma: no cover - compiled
    """Take ``tour[i..end]`` out and put it after the stop now at ``p`` (reversed if ``flip``)."""
    segment = tour[i:end + 1].copy()
    if flip:
        segment = segment[::-1].copy()
    length = end - i + 1
    if p < i:  # shift tour[p+1..i-1] right, segment goes at p+1
        tour[p + 1 + length:end + 1] = tour[p + 1:i].copy()
        tour[p + 1:p + 1 + length] = segment
        lo, hi = p + 1, end
    else:  # shift tour[end+1..p] left, segment ends at p
        tour[i:p - length + 1] = tour[end + 1:p + 1].copy()
        tour[p - length + 1:p + 1] = segment
        lo, hi = i, p
    for j in range(lo, hi + 1):
        pos[tour[j]] = j


@njit(cache=True)
def _join(tour: NDArray[np.int64], distances: NDArray[np.int32], cell_of: NDArray[np.int64],
          neighbor: NDArray[np.int64],
          need: NDArray[np.bool_]) -> NDArray[np.int64]:  # pragma: no cover - compiled
    """The walk along shortest paths between the stops, skipping stops already crossed; each step
    prefers an uncovered required cell among the neighbours that keep the path shortest."""
    left = need.copy()
    walk = np.empty(_tour_cost(tour, distances, cell_of), dtype=np.int64)
    u = cell_of[tour[0]]
    walk[0] = u
    left[u] = False
    length = 1
    m = tour.shape[0]
    for k in range(1, m):
        stop = tour[k]
        if k < m - 1 and not left[cell_of[stop]]:
            continue
        row = distances[stop]
        while u != cell_of[stop]:
            step = -1
            for j in range(4):
                v = neighbor[u, j]
                if v >= 0 and row[v] == row[u] - 1 and (step < 0 or (left[v] and not left[step])):
                    step = v
            u = step
            left[u] = False
            walk[length] = u
            length += 1
    return walk[:length].copy()


# --- strategy "thesis": the least-visited walk, resumed -----------------------------------------

def _thesis(graph: GridGraph, s: int, g: int,
            counts: NDArray[np.int64]) -> tuple[NDArray[np.int64], dict[str, Any]]:
    # Every cell keeps being visited (a cell visited finitely often next to one visited infinitely
    # often would become the least visited), so the walk ends; the cap only guards that argument.
    cap = 4 * graph.n * (graph.n + int(counts.max())) + 8
    walks = [least_visited_kernel(graph.neighbor, s, g, np.asarray(p, dtype=np.int64), counts,
                                  cap) for p in PRIORITIES]
    costs = [len(w) for w in walks]
    best = int(np.argmin(costs))
    if walks[best][-1] != g:
        raise CovplanError(f"the least-visited walk passed {cap} steps without finishing")
    return walks[best], {"costs": costs, "priority": list(PRIORITIES[best])}

