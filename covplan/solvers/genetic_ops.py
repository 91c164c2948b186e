"""numba kernels of the thesis genetic algorithm (sections 4.2.4-4.2.5) and its local search.

A chromosome is a walk stored in a flat int64 array of cell indices (``problem.graph``
numbering) with its length kept beside it; a population is a 2-D array, one walk per row, plus a
vector of lengths. ``neighbor`` is ``GridGraph.neighbor``: the (n, 4) array of 4-neighbours, -1
where there is none.

The kernels draw from numba's own generator, which is separate from numpy's global state; every
entry point takes a ``seed`` and reseeds it first, so a run is fixed by the integers its caller
draws from the user's Generator.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from covplan.graph import walk_through


@njit(cache=True)
def reseed(seed: int) -> None:
    """Seed numba's generator (not numpy's global one) for the kernels that follow."""
    np.random.seed(seed)


@njit(cache=True)
def visit_probabilities(visits: np.ndarray) -> np.ndarray:
    """Eq. 4.21: probability of each of the ``n`` available directions from their visit counts.

    ``Prob_i = (sum_k a_k - a_i) / ((n - 1) sum_k a_k)`` for n > 1 and 1 for n = 1. When no
    neighbour has been visited the formula reads 0/0; every direction is then equally likely.
    """
    n = len(visits)
    out = np.empty(n)
    total = visits.sum()
    if n == 1:
        out[0] = 1.0
    elif total == 0:
        out[:] = 1.0 / n
    else:
        for i in range(n):
            out[i] = (total - visits[i]) / ((n - 1) * total)
    return out


@njit(cache=True)
def _choose(probabilities: np.ndarray) -> int:
    r = np.random.random()
    acc = 0.0
    for i in range(len(probabilities) - 1):
        acc += probabilities[i]
        if r < acc:
            return i
    return len(probabilities) - 1


@njit(cache=True)
def _random_cover_walk(neighbor: np.ndarray, start: int, goal: int, buf: np.ndarray) -> int:
    """One Von Neumann random walk with eq. 4.21 probabilities, from ``start`` until every cell is
    visited and the walk stands on ``goal``. Returns its length, or -1 past ``len(buf)`` steps."""
    n = neighbor.shape[0]
    visits = np.zeros(n, dtype=np.int64)
    visits[start] = 1
    unvisited = n - 1
    buf[0] = start
    length = 1
    current = start
    options = np.empty(4, dtype=np.int64)
    counts = np.empty(4, dtype=np.int64)
    while unvisited > 0 or current != goal:
        if length == len(buf):
            return -1
        k = 0
        for d in range(4):
            v = neighbor[current, d]
            if v >= 0:
                options[k] = v
                counts[k] = visits[v]
                k += 1
        current = options[_choose(visit_probabilities(counts[:k]))]
        if visits[current] == 0:
            unvisited -= 1
        visits[current] += 1
        buf[length] = current
        length += 1
    return length


@njit(cache=True)
def initial_population(neighbor: np.ndarray, start: int, goal: int, size: int, cap: int,
                       seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``size`` random cover walks (section 4.2.4, initial population), concatenated.

    Returns the walks back to back in one array and the offsets of each (``size + 1`` entries).
    A walk longer than ``cap`` is drawn again; ``cap`` only guards the loop, walks come far shorter.
    """
    reseed(seed)
    buf = np.empty(cap, dtype=np.int64)
    flat = np.empty(max(size * 4 * neighbor.shape[0], 16), dtype=np.int64)
    offsets = np.zeros(size + 1, dtype=np.int64)
    for i in range(size):
        length = -1
        while length < 0:
            length = _random_cover_walk(neighbor, start, goal, buf)
        end = offsets[i] + length
        if end > len(flat):
            grown = np.empty(max(2 * len(flat), end), dtype=np.int64)
            grown[: offsets[i]] = flat[: offsets[i]]
            flat = grown
        flat[offsets[i]:end] = buf[:length]
        offsets[i + 1] = end
    return flat[: offsets[size]], offsets


@njit(cache=True)
def characteristic_positions(walk: np.ndarray, length: int, n: int) -> np.ndarray:
    """Positions in ``walk`` of the characteristic path: each cell's first visit, then the last
    position (the goal) when the goal was first visited earlier (section 4.2.4, crossover)."""
    seen = np.zeros(n, dtype=np.bool_)
    pos = np.empty(n + 1, dtype=np.int64)
    k = 0
    for i in range(length):
        if not seen[walk[i]]:
            seen[walk[i]] = True
            pos[k] = i
            k += 1
    if pos[k - 1] != length - 1:
        pos[k] = length - 1
        k += 1
    return pos[:k]


@njit(cache=True)
def _splice(a: np.ndarray, la: int, p: int, q: int, middle: np.ndarray, out: np.ndarray) -> int:
    """``a[:p+1] + middle + a[q:la]`` into ``out`` (``a[q:]`` from ``q + 1`` when ``a[p] == a[q]``,
    so a cell never follows itself); returns the new length."""
    out[: p + 1] = a[: p + 1]
    m = len(middle)
    out[p + 1: p + 1 + m] = middle
    q0 = q + 1 if a[p] == a[q] else q
    tail = la - q0
    out[p + 1 + m: p + 1 + m + tail] = a[q0:la]
    return p + 1 + m + tail


@njit(cache=True)
def crossover_child(a: np.ndarray, la: int, b: np.ndarray, lb: int, n: int,
                    out: np.ndarray) -> int:
    """One child of the characteristic-path crossover (section 4.2.4, Figure 4.8).

    A random cell of ``a``'s characteristic path is picked among those followed by garbage
    (revisited cells) before the next characteristic cell. The garbage is replaced by the shortest
    stretch of ``b`` between the same two cells, in either direction, when that stretch is shorter;
    the cells removed were all visited before, so the child is still a cover walk. Writes the
    child to ``out`` and returns its length.
    """
    pos = characteristic_positions(a, la, n)
    gaps = np.flatnonzero(pos[1:] - pos[:-1] > 1)
    if len(gaps) == 0:
        out[:la] = a[:la]
        return la
    j = gaps[np.random.randint(len(gaps))]
    p, q = pos[j], pos[j + 1]
    u, v = a[p], a[q]
    if u == v:  # trailing garbage after the goal's first visit: the shortest stretch is empty
        return _splice(a, la, p, q, a[:0].copy(), out)
    last_u, last_v, best, i0, i1 = -1, -1, lb + 1, 0, 0
    for i in range(lb):
        if b[i] == u:
            last_u = i
            if last_v >= 0 and i - last_v < best:
                best, i0, i1 = i - last_v, i, last_v
        elif b[i] == v:
            last_v = i
            if last_u >= 0 and i - last_u < best:
                best, i0, i1 = i - last_u, last_u, i
    if best >= q - p:
        out[:la] = a[:la]
        return la
    middle = b[i0 + 1: i1].copy() if i0 < i1 else b[i1 + 1: i0][::-1].copy()
    return _splice(a, la, p, q, middle, out)


@njit(cache=True)
def _random_path(neighbor: np.ndarray, u: int, v: int) -> np.ndarray:
    """A random simple 4-connected path from u to v: a loop-erased uniform random walk."""
    n = neighbor.shape[0]
    where = np.full(n, -1, dtype=np.int64)
    path = np.empty(n, dtype=np.int64)
    path[0] = u
    where[u] = 0
    k = 1
    options = np.empty(4, dtype=np.int64)
    while path[k - 1] != v:
        m = 0
        for d in range(4):
            w = neighbor[path[k - 1], d]
            if w >= 0:
                options[m] = w
                m += 1
        w = options[np.random.randint(m)]
        if where[w] >= 0:  # erase the loop just closed
            for i in range(where[w] + 1, k):
                where[path[i]] = -1
            k = where[w] + 1
        else:
            where[w] = k
            path[k] = w
            k += 1
    return path[:k]


@njit(cache=True)
def mutant(a: np.ndarray, la: int, neighbor: np.ndarray, lmax: int, out: np.ndarray) -> int:
    """Mutation (section 4.2.4, Figure 4.9): a random characteristic cell and the next one are
    joined by a random 4-connected path in place of the stretch between them.

    The replaced stretch held no first visits, so the mutant is a cover walk. A mutant longer than
    ``lmax`` (the population's row width) is dropped: ``a`` is copied unchanged.
    """
    n = neighbor.shape[0]
    pos = characteristic_positions(a, la, n)
    if len(pos) < 2:
        out[:la] = a[:la]
        return la
    j = np.random.randint(len(pos) - 1)
    p, q = pos[j], pos[j + 1]
    middle = _random_path(neighbor, a[p], a[q])[1:-1].copy()
    if la - (q - p - 1) + len(middle) > lmax:
        out[:la] = a[:la]
        return la
    return _splice(a, la, p, q, middle, out)


@njit(cache=True)
def first_visit_order(walk: np.ndarray, length: int, n: int, goal: int) -> np.ndarray:
    """The cells in order of first visit with ``goal`` moved to the end (kept first as well when it
    is the start): the order a shortest-path expansion must keep."""
    start = walk[0]
    seen = np.zeros(n, dtype=np.bool_)
    order = np.empty(n + 1, dtype=np.int64)
    k = 0
    for i in range(length):
        c = walk[i]
        if not seen[c]:
            seen[c] = True
            if c != goal or c == start:
                order[k] = c
                k += 1
    order[k] = goal
    return order[: k + 1]


@njit(cache=True)
def _two_opt(order: np.ndarray, dist: np.ndarray) -> bool:
    """First-improvement 2-opt on the interior of ``order`` (ends fixed); True if improved."""
    m = len(order)
    improved = False
    for i in range(1, m - 2):
        for j in range(i + 1, m - 1):
            a, b, c, d = order[i - 1], order[i], order[j], order[j + 1]
            if dist[a, c] + dist[b, d] < dist[a, b] + dist[c, d]:
                order[i: j + 1] = order[i: j + 1][::-1].copy()
                improved = True
    return improved


@njit(cache=True)
def _or_opt(order: np.ndarray, dist: np.ndarray) -> bool:
    """Or-opt: move a segment of 1-3 interior cells elsewhere, maybe reversed; True if improved."""
    m = len(order)
    improved = False
    for seg in range(1, 4):
        i = 1
        while i + seg < m:
            first, last = order[i], order[i + seg - 1]
            prev, nxt = order[i - 1], order[i + seg]
            gain = dist[prev, first] + dist[last, nxt] - dist[prev, nxt]
            moved = False
            for p in range(m - 1):
                if i - 1 <= p <= i + seg - 1:
                    continue
                x, y = order[p], order[p + 1]
                keep = dist[x, first] + dist[last, y] - dist[x, y]
                flip = dist[x, last] + dist[first, y] - dist[x, y]
                if min(keep, flip) < gain:
                    segment = order[i: i + seg].copy()
                    if flip < keep:
                        segment = segment[::-1].copy()
                    rest = np.concatenate((order[:i], order[i + seg:]))
                    at = p + 1 if p < i else p + 1 - seg
                    order[:] = np.concatenate((rest[:at], segment, rest[at:]))
                    improved = moved = True
                    break
            if not moved:
                i += 1
    return improved


@njit(cache=True)
def local_search(walk: np.ndarray, length: int, neighbor: np.ndarray, dist: np.ndarray,
                 goal: int) -> np.ndarray:
    """Memetic improvement of one walk: shortcut revisits, then 2-opt and Or-opt on the order of
    first visits, re-expanded with shortest paths, until the order no longer shortens.

    The result is never longer than the input (its first-visit order is a subsequence of the walk,
    and each move only shortens the expansion).
    """
    n = neighbor.shape[0]
    no_preference = np.zeros(n, dtype=np.bool_)
    best = walk[:length].copy()
    while True:
        order = first_visit_order(best, len(best), n, goal)
        while _two_opt(order, dist) or _or_opt(order, dist):
            pass
        candidate = walk_through(order, dist, order, neighbor, no_preference, False)
        if len(candidate) >= len(best):
            return best
        best = candidate


@njit(cache=True)
def generation(pop: np.ndarray, lens: np.ndarray, neighbor: np.ndarray, p_cross: float,
               p_mut: float, elite: int, memetic: bool, dist: np.ndarray, goal: int,
               seed: int) -> tuple[np.ndarray, np.ndarray]:
    """One iteration: crossover, mutation, selection (sections 4.2.4-4.2.5).

    ``size // 2`` random pairs of parents each give two children with probability ``p_cross``;
    every parent and child gives, with probability ``p_mut``, a mutated copy; with ``memetic``
    every child and mutant is improved by :func:`local_search`. The pool of parents, children
    and mutants is sorted by length; the ``elite`` shortest survive, and the rest of the new
    population is drawn at random, without replacement, from the rest of the sorted pool.
    """
    reseed(seed)
    size, lmax = pop.shape
    n = neighbor.shape[0]
    pool = np.empty((4 * size, lmax), dtype=np.int64)
    plen = np.empty(4 * size, dtype=np.int64)
    pool[:size] = pop
    plen[:size] = lens
    m = size
    for _ in range(size // 2):
        if np.random.random() < p_cross:
            a, b = np.random.randint(size), np.random.randint(size)
            plen[m] = crossover_child(pop[a], lens[a], pop[b], lens[b], n, pool[m])
            plen[m + 1] = crossover_child(pop[b], lens[b], pop[a], lens[a], n, pool[m + 1])
            m += 2
    for i in range(m):
        if np.random.random() < p_mut:
            plen[m] = mutant(pool[i], plen[i], neighbor, lmax, pool[m])
            m += 1
    if memetic:
        for i in range(size, m):
            better = local_search(pool[i], plen[i], neighbor, dist, goal)
            plen[i] = len(better)
            pool[i, : plen[i]] = better
    ranked = np.argsort(plen[:m], kind="mergesort")
    rest = ranked[elite:]
    drawn = rest[np.random.permutation(len(rest))[: size - elite]]
    chosen = np.concatenate((ranked[:elite], drawn))
    return pool[chosen].copy(), plen[chosen].copy()
