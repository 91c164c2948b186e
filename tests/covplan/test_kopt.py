"""The k-opt trials of ``lns`` (covplan.solvers.kopt): moves checked against a brute-force
reconnection, walks checked as walks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import covplan
from covplan.budget import Budget
from covplan.generators import random_problem
from covplan.multigraph import components, multiplicity
from covplan.solvers import kopt


def _edges(tour: np.ndarray) -> set[frozenset[int]]:
    return {frozenset((int(tour[i]), int(tour[(i + 1) % len(tour)]))) for i in range(len(tour))}


def _one_cycle(edges: list[frozenset[int]], n: int) -> bool:
    """Brute force: every node of degree 2 and all of them on one cycle."""
    if len(edges) != n or len(set(edges)) != n or any(len(e) != 2 for e in edges):
        return False
    adjacent: dict[int, list[int]] = {v: [] for v in range(n)}
    for e in edges:
        a, b = tuple(e)
        adjacent[a].append(b)
        adjacent[b].append(a)
    if any(len(adjacent[v]) != 2 for v in range(n)):
        return False
    seen, stack = {0}, [0]
    while stack:
        for w in adjacent[stack.pop()]:
            if w not in seen:
                seen.add(w)
                stack.append(w)
    return len(seen) == n


@st.composite
def moves(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, int]:
    """A random tour and a sequential move on it: t0..t(2k-1), each (t2i, t2i+1) a tour edge."""
    n = draw(st.integers(5, 12))
    tour = np.array(draw(st.permutations(range(n))), dtype=np.int64)
    pos = np.empty(n, dtype=np.int64)
    pos[tour] = np.arange(n)
    k = draw(st.integers(2, min(kopt.KMAX, n // 2)))
    t = []
    for _ in range(k):
        a = draw(st.integers(0, n - 1))
        b = int(tour[(pos[a] + draw(st.sampled_from([1, n - 1]))) % n])
        t += [a, b]
    return tour, np.array(t + [0, 0], dtype=np.int64), k


@settings(max_examples=300)
@given(moves())
def test_a_move_is_feasible_exactly_when_it_leaves_one_tour(move):
    tour, t, k = move
    n = len(tour)
    pos = np.empty(n, dtype=np.int64)
    pos[tour] = np.arange(n)
    removed = [frozenset((int(t[2 * i]), int(t[2 * i + 1]))) for i in range(k)]
    added = [frozenset((int(t[2 * i + 1]), int(t[(2 * i + 2) % (2 * k)]))) for i in range(k)]
    kept = [e for e in _edges(tour) if e not in removed]
    expected = len(set(removed)) == k and _one_cycle(kept + added, n)
    work = np.zeros((4, 2 * kopt.KMAX + 2), dtype=np.int64)
    assert kopt._feasible(t, k, pos, work) == expected
    if expected:
        kopt._apply(t, k, tour, pos, np.empty(n, dtype=np.int64), work)
        assert sorted(tour) == list(range(n))
        assert (pos[tour] == np.arange(n)).all()
        assert _edges(tour) == set(kept + added)


@settings(max_examples=20)
@given(st.integers(0, 10_000))
def test_descents_and_trials_never_lengthen_a_tour(seed):
    rng = np.random.default_rng(seed)
    n = 40
    points = rng.random((n, 2)) * 100
    cost = np.rint(np.hypot(*(points[:, None] - points[None]).transpose(2, 0, 1))).astype(np.int64)
    u, v = np.nonzero(np.triu(cost > 0))
    u, v = u.astype(np.int64), v.astype(np.int64)
    tour = rng.permutation(n).astype(np.int64)
    cand, count, follow = kopt._pick(u, v, cost[u, v].astype(float), cost, tour, 0, 1, 5)
    pos = np.empty(n, dtype=np.int64)
    pos[tour] = np.arange(n)
    before = kopt._tour_cost(tour, cost)
    gain = kopt._descend(tour, pos, cost, cand, count, np.ones(n, dtype=np.bool_))
    after = kopt._tour_cost(tour, cost)
    assert gain >= 0 and after == before - gain
    assert sorted(tour) == list(range(n))
    cells = np.column_stack([np.arange(n) % 7, np.arange(n) // 7]).astype(np.int64)
    kopt._trials(tour, cost, cand, count, follow, cells, 3, seed)
    assert sorted(tour) == list(range(n)) and kopt._tour_cost(tour, cost) <= after


def test_polish_returns_a_shorter_cover_walk_or_none():
    problem = random_problem(14, 14, 0.15, seed=3)
    graph = problem.graph
    greedy = covplan.solve(problem, "heuristic", seed=0)
    x = multiplicity(graph, [int(graph.index[r, c]) for r, c in np.asarray(greedy.path)])
    search = kopt.TourSearch(problem, float(x.sum()))
    # too little work for one trial: the descent alone
    y, trials = search.polish(x, Budget(600.0, work_limit=1), seed=0)
    assert trials == 0
    assert y is not None and y.sum() < x.sum()  # the greedy walk is far from a local optimum
    degree = graph.degree(y)
    assert components(graph, y).max() == 0 and (degree > 0).all()
    assert ((degree + problem.terminals()) % 2 == 0).all()


def test_tour_search_needs_distinct_start_and_goal():
    grid = random_problem(8, 8, 0.0, seed=0).grid
    with pytest.raises(ValueError, match="differ"):
        kopt.TourSearch(covplan.CoverageProblem(grid, start=(0, 0), goal=(0, 0)), 100.0)


def test_lns_runs_trials_on_large_grids_and_can_be_told_not_to():
    problem = random_problem(38, 38, 0.15, seed=5)
    assert problem.graph.n >= 1000
    work = {"time_limit": 600.0, "work_limit": covplan.DEFAULT_WORK_LIMIT}
    with_trials = covplan.solve(problem, "lns", seed=0, **work)
    assert with_trials.info["trials"] > 0 and with_trials.info["kicks"] == 0
    without = covplan.solve(problem, "lns", seed=0, tours=False, **work)
    assert without.info["trials"] == 0
    for result in (with_trials, without):
        assert result.cost >= result.lower_bound
