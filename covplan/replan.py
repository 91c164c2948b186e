"""Re-planning when the robot meets an unknown obstacle (thesis section 5.2, appendix D).

The robot has driven part of a cover walk; a waypoint ahead turned out to be blocked. What is left
is a different problem from :class:`covplan.CoverageProblem`: on the grid minus the blocked cells,
walk from the current cell to the goal through every free cell *not yet visited* that is still
reachable; visited cells may be crossed but need not be (a Steiner-like cover walk). Two
strategies answer it:

``"fast"`` (the default)
    The walk as an order of first visits of the required cells, joined by shortest paths, and
    improved by local search and kicks (:mod:`covplan.solvers.tour`): milliseconds on a 32x32
    grid.
``"thesis"``
    The thesis's rule: from the last visited waypoint (the current cell: the robot stops there
    when it sees the obstacle ahead), with the blocked waypoint deleted, run the least-visited walk
    of section 4.2.3 again (:func:`covplan.solvers.heuristic.least_visited`), every cell starting
    with the visits it already has, so the walk seeks the unvisited ones; the shortest of the
    eight direction priorities is kept.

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
from numpy.typing import ArrayLike, NDArray

from covplan.bounds import colour_bound, parity_ceil
from covplan.errors import InvalidPathError, InvalidProblemError, UnknownMethodError
from covplan.graph import GridGraph, distance_rows, reachable_mask
from covplan.problem import CoverageProblem, checked_cell
from covplan.result import PlanResult
from covplan.seeds import generator
from covplan.solvers.heuristic import least_visited
from covplan.solvers.tour import solve_tour
from covplan.types import Cell, Seed, Status

log = logging.getLogger(__name__)

STRATEGIES = ("fast", "thesis")
KICKS = 500


@dataclass(kw_only=True)
class ReplanResult(PlanResult):
    """What :func:`replan` returns.

    ``path`` runs from the current cell to the goal, (k, 2) of (row, col); ``cost = len(path)``
    (the thesis metric; the current cell counts, as in a plan from the start). ``lower_bound`` is
    proven for the re-planning problem (see :func:`replan`). ``unreachable`` lists the unvisited
    cells the blocked ones cut off (skipped); ``free`` is the map the plan was made on.
    """

    required: int
    unreachable: list[Cell]
    free: NDArray[np.bool_] = field(repr=False)

    def _details(self) -> dict[str, Any]:
        return {"required": self.required, "unreachable": [list(c) for c in self.unreachable]}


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
        When it stops the kicks (status TIME_LIMIT), the plan depends on the machine's load.
    seed : int, numpy Generator or None
        Draws the kicks; the same seed gives the same plan unless the time limit stopped them.
    kicks : int
        The work limit of ``"fast"``: most double-bridge kicks (0: nearest neighbour and descent
        only; status WORK_LIMIT when all of them ran); it stops sooner after as many kicks in a
        row in vain as there are cells to visit. A seeded plan whose time limit does not fire is
        the same plan on any machine.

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
    cur = checked_cell(problem.grid, "current", current, problem.cover_mask,
                       f"is not a cell of the problem (an obstacle, or cut off from start "
                       f"{problem.start})")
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
        walk, distances, info = solve_tour(graph, s, g, need, t0 + time_limit, int(kicks),
                                      generator(seed))
    else:
        walk, info = least_visited(graph, s, g, counts[graph.cells[:, 0], graph.cells[:, 1]])
        distances = distance_rows(graph.neighbor, np.array([s, g], dtype=np.int64))
    path = graph.cells[walk]
    _check_plan(free, need, graph, cur, problem.goal, path)
    bound = _bound(graph, distances[0], distances[-1], s, g, need)
    runtime = time.perf_counter() - t0
    timed_out, spent = bool(info.pop("timed_out", False)), bool(info.pop("kicks_spent", False))
    status = (Status.OPTIMAL if bound == len(path) else Status.TIME_LIMIT if timed_out else
              Status.WORK_LIMIT if spent else Status.FEASIBLE)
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
    must = need.copy()  # cells any plan visits at least once
    must[s] = must[g] = True
    by_colour = colour_bound(graph, s, g, must.astype(np.int64))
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
