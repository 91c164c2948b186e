"""The re-planner's order solver (strategy ``"fast"`` of :func:`covplan.replan`).

The walk as an order of first visits of the required cells, joined by shortest paths.
Breadth-first distance rows from every required cell, a nearest-neighbour order (ties to the cell
with the fewest uncovered neighbours, Warnsdorff's rule), then 2-opt and Or-opt moves on neighbour
lists and random double-bridge kicks (iterated local search) while ``kicks`` and the time limit
allow; joining the order skips cells already crossed on the way. All compiled with numba:
milliseconds on a 32x32 grid.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from covplan.errors import CovplanError
from covplan.graph import GridGraph, bfs, walk_through

NEIGHBOURS = 10  # candidate list length of the local search
KICK_SPAN = 30  # stops between the cuts of a kick
KICK_CHUNK = 25  # kicks between two looks at the clock
MAX_DISTANCE_ENTRIES = 20_000_000  # int32 distance rows: 80 MB at most (a 64x64 grid fits)


def solve_tour(graph: GridGraph, s: int, g: int, need: NDArray[np.bool_], deadline: float,
               kicks: int, rng: np.random.Generator
               ) -> tuple[NDArray[np.int64], NDArray[np.int32], dict[str, Any]]:
    """A walk from ``s`` to ``g`` (cell indices) that crosses every ``need`` cell, the distance
    rows of its stops (first ``s``, last ``g``) and ``info`` (kicks tried, whether the deadline
    stopped them, whether all ``kicks`` ran, the order's cost)."""
    middle = np.flatnonzero(need & (np.arange(graph.n) != s) & (np.arange(graph.n) != g))
    cell_of = np.concatenate([[s], middle, [g]]).astype(np.int64)
    if len(cell_of) * graph.n > MAX_DISTANCE_ENTRIES:
        raise CovplanError(f"method 'fast' needs {len(cell_of)} distance rows of {graph.n} cells, "
                           f"more than {MAX_DISTANCE_ENTRIES} entries; use method='thesis'")
    stop_of = np.full(graph.n, -1, dtype=np.int64)
    stop_of[middle] = np.arange(1, len(middle) + 1)
    distances, nearest = _stop_rows(graph.neighbor, cell_of, stop_of, NEIGHBOURS)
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
    walk = walk_through(cell_of[best], distances, best, graph.neighbor, need, True)
    return walk, distances, {"kicks": tried, "timed_out": timed_out,
                             "kicks_spent": tried == kicks > 0, "order_cost": best_cost}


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
def _stop_rows(neighbor: NDArray[np.int64], sources: NDArray[np.int64],
               stop_of: NDArray[np.int64],
               k: int) -> tuple[NDArray[np.int32], NDArray[np.int64]]:  # pragma: no cover
    """Breadth-first steps from each source to every cell (-1 where unreachable), and for each
    source the first ``k`` other stops the search meets (``stop_of[cell]`` >= 0 marks a stop): its
    nearest ones, -1 padded."""
    n = neighbor.shape[0]
    rows = np.full((sources.shape[0], n), -1, dtype=np.int32)
    nearest = np.full((sources.shape[0], k), -1, dtype=np.int64)
    never = np.zeros(n, dtype=np.bool_)
    parent = np.empty(n, dtype=np.int64)
    order = np.empty(n, dtype=np.int64)
    for i in range(sources.shape[0]):
        count = bfs(neighbor, sources[i], never, rows[i], parent, order)
        found = 0
        for j in range(1, count):  # order[0] is the source
            if found == k:
                break
            if stop_of[order[j]] >= 0:
                nearest[i, found] = stop_of[order[j]]
                found += 1
    return rows, nearest
