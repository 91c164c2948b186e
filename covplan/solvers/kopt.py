"""Chained k-opt trials on the order of a walk's first visits: the move the windows of ``"lns"``
cannot make.

A walk's cells in the order of their first visits, joined by shortest paths, is a tour of the
open TSP over the cells (a dummy node joins the goal back to the start at no cost). On that tour:

1. *Penalties and candidates* (Held and Karp 1970; Helsgaun 2000, section 4): a subgradient
   ascent of the spanning-tree bound (degree 1 at the start and goal, 2 elsewhere) over the pairs
   of cells at most ``RADIUS`` steps apart gives a penalty ``pi`` per cell; the costs become
   ``100 d(u, v) + pi_u + pi_v`` (the same optimal tours), and each cell's candidates are its
   ``CANDIDATES`` pairs of least alpha-nearness (cost above the tree's largest edge on the path
   between them) and its two tour neighbours.
2. *Moves*: sequential exchanges of up to 5 edges with a positive partial gain, chained as in
   Lin-Kernighan (the best 5-exchange keeps going from its last node while no closing gains,
   its edges tabu for the rest of the chain); a move's feasibility comes from sorting the removed
   edges by tour position.
3. *Local trials* (after Helsgaun's trial tours): inside a random box of ``BOX`` cells the tour is
   rebuilt at random along candidate edges, elsewhere it follows the best tour where the edge is
   a tree edge; only cells whose neighbours changed start the moves; a trial's tour replaces the
   best when it is no longer. Two chains of trials run side by side (``CHAINS``), the shorter
   tour is kept.

From the 3 s walks of ``"lns"`` on held-out 48x48 grids this reaches LKH-3's 10-run cost where
the windows do not (docs/benchmarks.md, "Large grids").
"""

from __future__ import annotations

import functools
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import njit
from numpy.typing import NDArray

from covplan.budget import Budget
from covplan.graph import distance_rows, walk_through
from covplan.multigraph import euler_walk, multiplicity
from covplan.problem import CoverageProblem
from covplan.solvers.genetic_ops import first_visit_order

RADIUS = 3  # pairs of cells this many steps apart or fewer enter the ascent and the candidates
CANDIDATES = 5
ASCENT_ROUNDS = 300
BOX = 16
KMAX = 5
MAX_CHAIN = 50  # chains end before this (50 and 300 gave the same trials); bounds a trial
PRECISION = 100
CHAINS = 2  # independent chains of trials, one per thread (the kernels release the GIL)
# A trial's work: a fixed part (the descent around its box) and one that grows with the tour;
# at 48x48 (1937 nodes) it costs about as much as 75 solves of a window's LP.
TRIAL_UNITS = 10
TRIAL_NODES_PER_UNIT = 30


def trial_units(nodes: int) -> int:
    """Work units (:mod:`covplan.budget`) charged for one trial on a tour of ``nodes`` nodes.

    Examples
    --------
    >>> trial_units(1937)
    74
    """
    return TRIAL_UNITS + nodes // TRIAL_NODES_PER_UNIT


class TourSearch:
    """The walk-independent part (distances, penalties, alpha-nearness), made once per problem;
    :meth:`polish` then runs trials on walks. Start and goal must differ.

    ``upper``: an estimate of the walk's cost, for the ascent's step sizes.
    """

    def __init__(self, problem: CoverageProblem, upper: float) -> None:
        graph, s, g = problem.graph, problem.start_index, problem.goal_index
        if s == g:
            raise ValueError("TourSearch needs a start and a goal that differ")
        self.problem = problem
        self.dist = distance_rows(graph.neighbor, np.arange(graph.n))
        self.pairs = _pairs(self.dist)
        target = np.full(graph.n, 2.0)
        target[[s, g]] = 1.0
        u, v = self.pairs
        pi = _ascent(u, v, self.dist[u, v].astype(np.float64), target, upper, ASCENT_ROUNDS)
        self.cost = _costs(self.dist, pi, s, g)
        # a tour's penalised cost is PRECISION * (its steps) + 2 * (sum of the penalties)
        self.offset = 2 * int(np.rint(PRECISION * pi).sum())
        self.alpha = _alpha(graph.n, u, v, self.dist[u, v] + pi[u] + pi[v])
        # C order: the kernels are compiled (covplan.kernels) for C-ordered arrays only
        self.cells = np.ascontiguousarray(np.vstack([graph.cells, [[-1, -1]]]), dtype=np.int64)
        load_kernels()

    def polish(self, x: NDArray[np.int64], budget: Budget, seed: int,
               bound: int = 0) -> tuple[NDArray[np.int64] | None, int]:
        """Local trials on the walk with multiplicities ``x`` until the budget is spent or a walk
        of ``bound`` steps (a lower bound on walks' steps): the multiplicities of a shorter walk
        (or None) and the number of trials run. Under a work limit each chain runs its share of
        the units' trials (:func:`trial_units`), so the threads' speeds change nothing."""
        graph, s, g = self.problem.graph, self.problem.start_index, self.problem.goal_index
        n = graph.n
        walk = np.asarray(euler_walk(graph, x, s), dtype=np.int64)
        tour = np.append(first_visit_order(walk, len(walk), n, g), n)
        cand, count, follow = _pick(*self.pairs, self.alpha, self.cost, tour, s, g, CANDIDATES)
        pos = np.empty(n + 1, dtype=np.int64)
        pos[tour] = np.arange(n + 1)
        _descend(tour, pos, self.cost, cand, count, np.ones(n + 1, dtype=np.bool_))
        chains = [tour.copy() for _ in range(CHAINS)]
        each = trial_units(n + 1)
        most = budget.work_left() // (CHAINS * each) if budget.by_work else None
        with ThreadPoolExecutor(max_workers=CHAINS) as pool:
            done = list(pool.map(lambda k: self._chain(chains[k], cand, count, follow, budget,
                                                       most, seed + 1_000_003 * k, bound),
                                 range(CHAINS)))
        trials = sum(done)
        budget.spend(trials * each)
        tour = min(chains, key=lambda c: _tour_cost(c, self.cost))
        at = int(np.flatnonzero(tour == n)[0])
        order = np.concatenate([tour[at + 1:], tour[:at]])
        if order[0] != s:
            order = np.ascontiguousarray(order[::-1])  # C order, as compiled
        walk = walk_through(order, self.dist, order, graph.neighbor,
                            np.zeros(n, dtype=np.bool_), False)
        y = multiplicity(graph, walk)
        return (y if y.sum() < x.sum() else None), trials


    def _chain(self, tour: NDArray[np.int64], cand: NDArray[np.int64], count: NDArray[np.int64],
               follow: NDArray[np.bool_], budget: Budget, most: int | None, seed: int,
               bound: int) -> int:
        """Trials on ``tour`` until ``most`` of them (None: the deadline, less the longest trial
        so far) or the bound; returns how many. The deadline stops them in any case."""
        trials, longest = 0, 0.0
        while (trials != most
               and _tour_cost(tour, self.cost) > PRECISION * bound + self.offset):
            now = time.perf_counter()
            if now + (0.0 if most is not None else longest) >= budget.deadline:
                if most is not None:
                    budget.timed_out()
                break
            _trials(tour, self.cost, cand, count, follow, self.cells, 1, seed + trials)
            trials += 1
            longest = max(longest, time.perf_counter() - now)
        return trials


@functools.cache
def load_kernels() -> None:
    """Run every kernel once on a line of 6 nodes, so that compiling or loading them
    happens here (in the thread that prepares, or in a benchmark's warm-up) and not in the first
    timed trial.

    Examples
    --------
    >>> load_kernels()
    """
    n = 6
    tour = np.arange(n, dtype=np.int64)
    line = np.abs(np.subtract.outer(tour, tour)) * PRECISION
    u, v = np.nonzero(np.triu(line > 0))
    u, v = u.astype(np.int64), v.astype(np.int64)
    neighbor = np.full((n, 4), -1, dtype=np.int64)
    neighbor[1:, 0], neighbor[:-1, 2] = tour[:-1], tour[1:]
    walk_through(tour, distance_rows(neighbor, tour), tour, neighbor, np.zeros(n, np.bool_),
                 False)
    first_visit_order(tour, n, n, n - 1)
    weight = line[u, v].astype(np.float64)
    _ascent(u, v, weight, np.full(n, 2.0), 10.0, 2)
    _alpha(n, u, v, weight)
    cand, count, follow = _pick(u, v, np.zeros(len(u)), line, tour, 0, n - 2, 2)
    pos = tour.copy()
    _descend(tour, pos, line, cand, count, np.ones(n, dtype=np.bool_))
    _trials(tour, line, cand, count, follow, np.zeros((n, 2), dtype=np.int64), 1, 0)


def _pairs(dist: NDArray[np.int32]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The pairs of cells at most RADIUS steps apart (u < v)."""
    u, v = np.nonzero(np.triu((dist <= RADIUS) & (dist > 0)))
    return u.astype(np.int64), v.astype(np.int64)


def _costs(dist: NDArray[np.int32], pi: NDArray[np.float64], s: int, g: int) -> NDArray[np.int64]:
    """Penalised integer costs over the cells and the dummy node (the last): the dummy joins the
    goal and the start at no cost, anything else at more than any tour."""
    n = dist.shape[0]
    p = np.append(np.rint(PRECISION * pi), 0).astype(np.int64)
    cost = np.full((n + 1, n + 1), PRECISION * 4 * (n + 1), dtype=np.int64)
    cost[:n, :n] = PRECISION * dist
    cost[n, [s, g]] = cost[[s, g], n] = 0
    cost += p[:, None] + p[None, :]
    np.fill_diagonal(cost, 0)
    return cost


@njit(cache=True, nogil=True)
def _find(parent: NDArray[np.int64], a: int) -> int:  # pragma: no cover - compiled
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@njit(cache=True, nogil=True)
def _tree(n: int, u: NDArray[np.int64], v: NDArray[np.int64], w: NDArray[np.float64],
          in_tree: NDArray[np.bool_]) -> float:  # pragma: no cover - compiled
    """Kruskal's minimum spanning tree of the sparse edges; marks ``in_tree``, returns its
    weight."""
    parent = np.arange(n)
    total = 0.0
    in_tree[:] = False
    for k in np.argsort(w):
        a, b = _find(parent, u[k]), _find(parent, v[k])
        if a != b:
            parent[a] = b
            in_tree[k] = True
            total += w[k]
    return total


@njit(cache=True, nogil=True)
def _ascent(u: NDArray[np.int64], v: NDArray[np.int64], c: NDArray[np.float64],
            target: NDArray[np.float64], upper: float,
            rounds: int) -> NDArray[np.float64]:  # pragma: no cover - compiled
    """Subgradient ascent of the tree bound with Polyak steps towards ``upper``; the step's
    factor halves after 20 rounds without a better bound."""
    n = target.shape[0]
    pi = np.zeros(n)
    best_pi = pi.copy()
    best = -1e18
    in_tree = np.zeros(u.shape[0], dtype=np.bool_)
    degree = np.zeros(n)
    factor, stall = 2.0, 0
    for _ in range(rounds):
        bound = _tree(n, u, v, c + pi[u] + pi[v], in_tree) - (pi * target).sum()
        if bound > best + 1e-9:
            best, stall = bound, 0
            best_pi[:] = pi
        else:
            stall += 1
            if stall >= 20:
                factor, stall = factor / 2.0, 0
        degree[:] = 0.0
        for k in range(u.shape[0]):
            if in_tree[k]:
                degree[u[k]] += 1.0
                degree[v[k]] += 1.0
        slope = degree - target
        norm = (slope * slope).sum()
        if norm == 0.0 or factor < 1e-4:
            break
        pi += factor * (upper - bound) / norm * slope
    return best_pi


@njit(cache=True, nogil=True)
def _alpha(n: int, u: NDArray[np.int64], v: NDArray[np.int64],
           w: NDArray[np.float64]) -> NDArray[np.float64]:  # pragma: no cover - compiled
    """Alpha-nearness of each sparse edge: its weight less the largest weight on the tree path
    between its ends (0 on the tree)."""
    m = u.shape[0]
    in_tree = np.zeros(m, dtype=np.bool_)
    _tree(n, u, v, w, in_tree)
    head = np.full(n, -1, dtype=np.int64)
    link = np.full(2 * m, -1, dtype=np.int64)
    to = np.empty(2 * m, dtype=np.int64)
    weight = np.empty(2 * m)
    e = 0
    for k in range(m):
        if in_tree[k]:
            for a, b in ((u[k], v[k]), (v[k], u[k])):
                to[e], weight[e], link[e] = b, w[k], head[a]
                head[a] = e
                e += 1
    alpha = np.zeros(m)
    largest = np.zeros(n)
    mark = np.full(n, -1, dtype=np.int64)
    stack = np.empty(n, dtype=np.int64)
    by_source = np.argsort(u)
    k = 0
    for i in range(n):
        mark[i], largest[i] = i, 0.0
        top = 1
        stack[0] = i
        while top > 0:
            top -= 1
            a = stack[top]
            p = head[a]
            while p >= 0:
                b = to[p]
                if mark[b] != i:
                    mark[b] = i
                    largest[b] = max(largest[a], weight[p])
                    stack[top] = b
                    top += 1
                p = link[p]
        while k < m and u[by_source[k]] == i:
            j = by_source[k]
            alpha[j] = 0.0 if in_tree[j] else w[j] - largest[v[j]]
            k += 1
    return alpha


@njit(cache=True)
def _pick(u: NDArray[np.int64], v: NDArray[np.int64], alpha: NDArray[np.float64],
          cost: NDArray[np.int64], tour: NDArray[np.int64], s: int, g: int,
          keep: int) -> tuple[NDArray[np.int64], NDArray[np.int64],
                              NDArray[np.bool_]]:  # pragma: no cover - compiled
    """Per node: its ``keep`` candidates of least alpha, the dummy's link to s and g and the
    tour's own edges, sorted by cost; their count; and which of them trial tours follow (tree
    edges, alpha 0, and tour edges)."""
    n1 = cost.shape[0]
    dummy = n1 - 1
    width = keep + 3
    cand = np.zeros((n1, width), dtype=np.int64)
    count = np.zeros(n1, dtype=np.int64)
    follow = np.zeros((n1, width), dtype=np.bool_)
    best_alpha = np.full((n1, keep), np.inf)
    best_to = np.full((n1, keep), -1, dtype=np.int64)
    for k in range(u.shape[0]):  # keep the `keep` least alphas per node (insertion)
        for a, b in ((u[k], v[k]), (v[k], u[k])):
            x, y = alpha[k], b
            for j in range(keep):
                if x < best_alpha[a, j]:
                    best_alpha[a, j], x = x, best_alpha[a, j]
                    best_to[a, j], y = y, best_to[a, j]
    for a in range(n1 - 1):
        for j in range(keep):
            if best_to[a, j] >= 0:
                cand[a, count[a]] = best_to[a, j]
                follow[a, count[a]] = best_alpha[a, j] <= 1e-9
                count[a] += 1
    for a in (s, g):
        cand[a, count[a]], follow[a, count[a]] = dummy, True
        count[a] += 1
        cand[dummy, count[dummy]], follow[dummy, count[dummy]] = a, True
        count[dummy] += 1
    n = tour.shape[0]
    for i in range(n):  # the tour's own edges
        a, b = tour[i], tour[(i + 1) % n]
        for x, y in ((a, b), (b, a)):
            known = False
            for j in range(count[x]):
                if cand[x, j] == y:
                    known = True
                    follow[x, j] = True
            if not known and count[x] < width:
                cand[x, count[x]], follow[x, count[x]] = y, True
                count[x] += 1
    for a in range(n1):  # cheapest first: the gain criterion then ends a scan early
        order = np.argsort(cost[a, cand[a, :count[a]]], kind="mergesort")
        cand[a, :count[a]] = cand[a, :count[a]][order]
        follow[a, :count[a]] = follow[a, :count[a]][order]
    return cand, count, follow


@njit(cache=True)
def _segments(t: NDArray[np.int64], k: int, pos: NDArray[np.int64],
              work: NDArray[np.int64]) -> bool:  # pragma: no cover - compiled
    """For the move ``t`` (removed edges (t0, t1), (t2, t3), ...; added (t1, t2), ..., (t2k-1,
    t0)): the removed edges' tour positions in order (``work[0]``, ``work[1]``) and, per end of
    the tour's pieces between them, the end it is joined to (``work[3]``). False when two removed
    edges coincide or an end is joined twice."""
    n = pos.shape[0]
    left, rank, end, partner = work[0], work[1], work[2], work[3]
    for i in range(k):
        a, b = pos[t[2 * i]], pos[t[2 * i + 1]]
        left[i] = a if (a + 1) % n == b else b
        rank[i] = i
    for i in range(1, k):  # insertion sort of at most KMAX
        j = i
        while j > 0 and left[rank[j - 1]] > left[rank[j]]:
            rank[j - 1], rank[j] = rank[j], rank[j - 1]
            j -= 1
    for i in range(1, k):
        if left[rank[i]] == left[rank[i - 1]]:
            return False
    for j in range(k):
        i = rank[j]
        before, after = ((j - 1) % k) * 2 + 1, j * 2
        if pos[t[2 * i]] == left[i]:
            end[2 * i], end[2 * i + 1] = before, after
        else:
            end[2 * i], end[2 * i + 1] = after, before
    partner[: 2 * k] = -1
    for i in range(k):
        a, b = end[2 * i + 1], end[(2 * i + 2) % (2 * k)]
        if a == b or partner[a] >= 0 or partner[b] >= 0:
            return False
        partner[a], partner[b] = b, a
    return True


@njit(cache=True)
def _feasible(t: NDArray[np.int64], k: int, pos: NDArray[np.int64],
              work: NDArray[np.int64]) -> bool:  # pragma: no cover - compiled
    """Whether the move ``t`` leaves one tour."""
    if not _segments(t, k, pos, work):
        return False
    partner = work[3]
    here, pieces = 0, 0
    while True:
        pieces += 1
        here = partner[here ^ 1]
        if here == 0:
            return pieces == k
        if pieces > k:
            return False


@njit(cache=True)
def _apply(t: NDArray[np.int64], k: int, tour: NDArray[np.int64], pos: NDArray[np.int64],
           scratch: NDArray[np.int64], work: NDArray[np.int64]) -> None:  # pragma: no cover
    """Make the (feasible) move ``t``."""
    _segments(t, k, pos, work)
    n = tour.shape[0]
    left, rank, partner = work[0], work[1], work[3]
    w, here = 0, 0
    for _ in range(k):
        piece = here // 2
        first, last = (left[rank[piece]] + 1) % n, left[rank[(piece + 1) % k]]
        p, stop, step = (first, last, 1) if here % 2 == 0 else (last, first, n - 1)
        while True:
            scratch[w] = tour[p]
            w += 1
            if p == stop:
                break
            p = (p + step) % n
        here = partner[here ^ 1]
    tour[:] = scratch
    for i in range(n):
        pos[tour[i]] = i


@njit(cache=True)
def _holds(table: NDArray[np.int64], a: int, b: int) -> bool:  # pragma: no cover - compiled
    for j in range(table.shape[1]):
        if table[a, j] == b:
            return True
    return False


@njit(cache=True)
def _note(table: NDArray[np.int64], a: int, b: int) -> None:  # pragma: no cover - compiled
    for j in range(table.shape[1]):
        if table[a, j] < 0:
            table[a, j] = b
            return


@njit(cache=True)
def _removed(t: NDArray[np.int64], k: int, a: int, b: int) -> bool:  # pragma: no cover
    for i in range(k):
        x, y = t[2 * i], t[2 * i + 1]
        if (x == a and y == b) or (x == b and y == a):
            return True
    return False


@njit(cache=True)
def _deepen(G: int, tour: NDArray[np.int64], pos: NDArray[np.int64], cost: NDArray[np.int64],
            cand: NDArray[np.int64], count: NDArray[np.int64], t: NDArray[np.int64],
            best_t: NDArray[np.int64], best_g: NDArray[np.int64], work: NDArray[np.int64],
            scratch: NDArray[np.int64], added: NDArray[np.int64],
            dropped: NDArray[np.int64]) -> int:  # pragma: no cover - compiled
    """Depth-first search from the removed edge (t[0], t[1]) with partial gain ``G`` for a
    sequential move of up to KMAX exchanges that gains (made; its gain returned), noting the best
    feasible KMAX-exchange move that does not (``best_t``, ``best_g``)."""
    n = tour.shape[0]
    t1 = t[0]
    gain = np.empty(KMAX + 1, dtype=np.int64)
    next_try = np.zeros(KMAX + 1, dtype=np.int64)
    level = 1
    gain[1] = G
    while level >= 1:
        t2 = t[2 * level - 1]
        deeper = False
        while next_try[level] < 2 * count[t2]:
            j = next_try[level]
            next_try[level] += 1
            t3 = cand[t2, j // 2]
            g1 = gain[level] - cost[t2, t3]
            if g1 <= 0:  # candidates are cheapest first: none further gains
                next_try[level] = 2 * count[t2]
                break
            if t3 == t[2 * level - 2] or _holds(dropped, t2, t3):
                next_try[level] = 2 * (j // 2 + 1)
                continue
            t4 = tour[(pos[t3] + (1 if j % 2 == 0 else n - 1)) % n]
            if t4 == t2 or t4 == t1 or _removed(t, level, t3, t4) or _holds(added, t3, t4):
                continue
            t[2 * level], t[2 * level + 1] = t3, t4
            g2 = g1 + cost[t3, t4]
            if g2 - cost[t4, t1] > 0:
                if _feasible(t, level + 1, pos, work):
                    _apply(t, level + 1, tour, pos, scratch, work)
                    return g2 - cost[t4, t1]
            elif level + 1 == KMAX and g2 > best_g[0] and _feasible(t, KMAX, pos, work):
                best_g[0] = g2
                best_t[: 2 * KMAX] = t[: 2 * KMAX]
            if level + 1 < KMAX:
                level += 1
                gain[level] = g2
                next_try[level] = 0
                deeper = True
                break
        if not deeper:
            level -= 1
    return 0


@njit(cache=True)
def _improve_from(t1: int, tour: NDArray[np.int64], pos: NDArray[np.int64],
                  cost: NDArray[np.int64], cand: NDArray[np.int64], count: NDArray[np.int64],
                  buffers: tuple) -> int:  # pragma: no cover - compiled
    """One Lin-Kernighan step from ``t1``: the gain of the chain of moves made, or 0 (the tour
    as it was)."""
    t, best_t, best_g, work, scratch, saved, added, dropped, touched = buffers
    n = tour.shape[0]
    for side in (1, n - 1):
        t2 = tour[(pos[t1] + side) % n]
        G = cost[t1, t2]
        made, noted, gained = False, 0, 0
        for _ in range(MAX_CHAIN):
            t[0], t[1] = t1, t2
            best_g[0] = 0
            gained = _deepen(G, tour, pos, cost, cand, count, t, best_t, best_g, work, scratch,
                             added, dropped)
            if gained > 0 or best_g[0] <= 0:
                break
            if not made:
                saved[:] = tour
                made = True
            for i in range(KMAX):  # the chain may not undo its own exchanges
                a, b, c = best_t[2 * i], best_t[2 * i + 1], best_t[(2 * i + 2) % (2 * KMAX)]
                _note(dropped, a, b)
                _note(dropped, b, a)
                _note(added, b, c)
                _note(added, c, b)
                if noted + 3 <= touched.shape[0]:
                    touched[noted], touched[noted + 1], touched[noted + 2] = a, b, c
                    noted += 3
            _apply(best_t, KMAX, tour, pos, scratch, work)
            t2, G = best_t[2 * KMAX - 1], best_g[0]
        for i in range(noted):
            added[touched[i]] = -1
            dropped[touched[i]] = -1
        if gained > 0:
            return gained
        if made:
            tour[:] = saved
            for i in range(n):
                pos[tour[i]] = i
    return 0


@njit(cache=True)
def _descend(tour: NDArray[np.int64], pos: NDArray[np.int64], cost: NDArray[np.int64],
             cand: NDArray[np.int64], count: NDArray[np.int64],
             active: NDArray[np.bool_]) -> int:  # pragma: no cover - compiled
    """Lin-Kernighan steps from the ``active`` nodes, and from every node a gain touches, until
    none gains; returns the total gain."""
    n = tour.shape[0]
    width = cand.shape[1] + 4
    buffers = (np.empty(2 * KMAX + 2, dtype=np.int64), np.empty(2 * KMAX + 2, dtype=np.int64),
               np.zeros(1, dtype=np.int64), np.zeros((4, 2 * KMAX + 2), dtype=np.int64),
               np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64),
               np.full((n, width), -1, dtype=np.int64), np.full((n, width), -1, dtype=np.int64),
               np.empty(3 * KMAX * MAX_CHAIN, dtype=np.int64))
    queue = np.empty(n, dtype=np.int64)
    queued = np.zeros(n, dtype=np.bool_)
    head, size = 0, 0
    for v in range(n):
        if active[v]:
            queue[(head + size) % n] = v
            size += 1
            queued[v] = True
    total = 0
    t = buffers[0]
    while size > 0:
        v = queue[head]
        head, size = (head + 1) % n, size - 1
        queued[v] = False
        gained = _improve_from(v, tour, pos, cost, cand, count, buffers)
        if gained > 0:
            total += gained
            for u in t[: 2 * KMAX]:
                if 0 <= u < n and not queued[u]:
                    queue[(head + size) % n] = u
                    size += 1
                    queued[u] = True
            if not queued[v]:
                queue[(head + size) % n] = v
                size += 1
                queued[v] = True
    return total


@njit(cache=True)
def _tour_cost(tour: NDArray[np.int64], cost: NDArray[np.int64]) -> int:  # pragma: no cover
    total = 0
    for i in range(tour.shape[0]):
        total += cost[tour[i], tour[(i + 1) % tour.shape[0]]]
    return total


@njit(cache=True)
def _trial_tour(best: NDArray[np.int64], cand: NDArray[np.int64], count: NDArray[np.int64],
                follow: NDArray[np.bool_], free: NDArray[np.bool_],
                out: NDArray[np.int64]) -> None:  # pragma: no cover - compiled
    """A random walk over all nodes: along an edge of ``best`` that trial tours follow, unless
    both ends are ``free``; else to a random unvisited candidate; else to the next unvisited node
    in ``best``'s order."""
    n = best.shape[0]
    where = np.empty(n, dtype=np.int64)
    where[best] = np.arange(n)
    taken = np.zeros(n, dtype=np.bool_)
    choice = np.empty(cand.shape[1], dtype=np.int64)
    node = np.random.randint(0, n)
    taken[node] = True
    out[0] = node
    for w in range(1, n):
        succ, pred = best[(where[node] + 1) % n], best[(where[node] + n - 1) % n]
        options = 0
        for j in range(count[node]):
            y = cand[node, j]
            if (not taken[y] and (y == succ or y == pred) and follow[node, j]
                    and not (free[node] and free[y])):
                choice[options] = y
                options += 1
        if options == 0:
            for j in range(count[node]):
                if not taken[cand[node, j]]:
                    choice[options] = cand[node, j]
                    options += 1
        if options == 0:
            p = where[node]
            while taken[best[p]]:
                p = (p + 1) % n
            node = best[p]
        else:
            node = choice[np.random.randint(0, options)]
        taken[node] = True
        out[w] = node


@njit(cache=True, nogil=True)
def _trials(tour: NDArray[np.int64], cost: NDArray[np.int64], cand: NDArray[np.int64],
            count: NDArray[np.int64], follow: NDArray[np.bool_], cells: NDArray[np.int64],
            trials: int, seed: int) -> None:  # pragma: no cover - compiled
    """``trials`` local trials (step 3 of the module's description) from the tour ``tour``,
    which ends as the best tour seen."""
    np.random.seed(seed)
    n = tour.shape[0]
    best = tour.copy()
    best_cost = _tour_cost(best, cost)
    pos = np.empty(n, dtype=np.int64)
    where = np.empty(n, dtype=np.int64)
    free = np.zeros(n, dtype=np.bool_)
    active = np.zeros(n, dtype=np.bool_)
    for _ in range(trials):
        centre = np.random.randint(0, n - 1)
        r0, c0 = cells[centre, 0] - BOX // 2, cells[centre, 1] - BOX // 2
        for v in range(n):
            free[v] = (r0 <= cells[v, 0] < r0 + BOX) and (c0 <= cells[v, 1] < c0 + BOX)
        _trial_tour(best, cand, count, follow, free, tour)
        pos[tour] = np.arange(n)
        where[best] = np.arange(n)
        for v in range(n):
            a, b = best[(where[v] + 1) % n], best[(where[v] + n - 1) % n]
            x, y = tour[(pos[v] + 1) % n], tour[(pos[v] + n - 1) % n]
            active[v] = not ((a == x and b == y) or (a == y and b == x))
        _descend(tour, pos, cost, cand, count, active)
        trial_cost = _tour_cost(tour, cost)
        if trial_cost <= best_cost:
            best_cost = trial_cost
            best[:] = tour
    tour[:] = best
