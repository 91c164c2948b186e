"""Solvers cross-checked against each other, against brute force and against the bound."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import covplan
from covplan.multigraph import connect, euler_walk, multiplicity, patch
from tests.covplan.conftest import brute_force_cost, problems

CORE_METHODS = ["heuristic", "exact"]
# A work limit decides, the time limit is only a safety net: an outcome never depends on the load.
UNHURRIED = {"time_limit": 600.0, "work_limit": covplan.DEFAULT_WORK_LIMIT}


@settings(max_examples=60)
@given(problems(max_side=8))
def test_every_method_gives_a_valid_walk_above_the_bound(problem: covplan.CoverageProblem) -> None:
    bound = covplan.lower_bound(problem)
    costs = {}
    for method in CORE_METHODS:
        result = covplan.solve(problem, method=method, seed=1, **UNHURRIED)
        covplan.validate_path(problem, result.path)
        assert result.cost >= bound
        assert result.lower_bound >= bound
        assert result.optimal == (result.cost == result.lower_bound)
        costs[method] = result.cost
    exact = covplan.solve(problem, method="exact", **UNHURRIED)
    assert exact.optimal
    assert exact.cost == min(costs.values())


@settings(max_examples=80)
@given(problems(max_side=5, max_cells=12))
def test_exact_equals_brute_force(problem: covplan.CoverageProblem) -> None:
    result = covplan.solve(problem, method="exact", **UNHURRIED)
    assert result.optimal
    assert result.cost == brute_force_cost(problem)


@settings(max_examples=20)
@given(problems(max_side=6), st.integers(0, 1000))
def test_same_seed_same_path(problem: covplan.CoverageProblem, seed: int) -> None:
    for method in CORE_METHODS:
        a = covplan.solve(problem, method=method, seed=seed, **UNHURRIED)
        b = covplan.solve(problem, method=method, seed=seed, **UNHURRIED)
        assert np.array_equal(a.path, b.path)


@pytest.mark.parametrize(("name", "optimum"), [("thesis-5x5", 25), ("thesis-8x8A", 65),
                                               ("thesis-8x8B", 61), ("thesis-8x8C", 61)])
def test_thesis_optima_are_proven(name: str, optimum: int) -> None:
    problem = covplan.load_instance(name)
    result = covplan.solve(problem, method="exact", **UNHURRIED)
    assert (result.cost, result.optimal, result.status) == (optimum, True, covplan.Status.OPTIMAL)
    assert covplan.lower_bound(problem) == optimum


def test_heuristic_is_optimal_on_the_thesis_room() -> None:
    result = covplan.solve(covplan.load_instance("thesis-5x5"), method="heuristic")
    assert result.cost == 25  # Table 5.3
    assert len(result.info["costs"]) == 8


def test_parity_makes_64_unreachable_on_8x8() -> None:
    problem = covplan.load_instance("thesis-8x8A")
    assert problem.n_cells == 64 and covplan.lower_bound(problem) == 65


def test_dead_end_corridor_bound() -> None:
    # a 3-cell dead end off a 2x3 block: entering and leaving costs 3 revisits (12), and then the
    # colours (6 forced visits on each, start and goal on the same one) force one more
    problem = covplan.CoverageProblem(covplan.Grid.from_ascii("""
    #.#
    #.#
    #.#
    ...
    ...
    """), start=(0, 0), goal=(0, 2))
    assert covplan.lower_bound(problem) == 9 + 3 + 1
    exact = covplan.solve(problem, method="exact", **UNHURRIED)
    assert exact.cost == 13 == brute_force_cost(problem)


def test_exact_time_limit_returns_a_valid_walk() -> None:
    rng = np.random.default_rng(5)
    free = rng.random((14, 14)) > 0.15
    grid = covplan.Grid(free)
    cells = covplan.CoverageProblem(grid, (0, 0), (0, 0), skip_unreachable=True).graph.cells \
        if free[0, 0] else None
    assert cells is not None
    problem = covplan.CoverageProblem(grid, (0, 0), tuple(cells[-1]), skip_unreachable=True)
    result = covplan.solve(problem, method="exact", time_limit=0.05)
    covplan.validate_path(problem, result.path)
    assert result.status in (covplan.Status.TIME_LIMIT, covplan.Status.OPTIMAL)
    assert result.lower_bound <= result.cost
    spent = covplan.solve(problem, method="exact", time_limit=600.0, work_limit=1)
    covplan.validate_path(problem, spent.path)
    assert spent.status in (covplan.Status.WORK_LIMIT, covplan.Status.OPTIMAL)
    assert spent.lower_bound <= spent.cost


def test_bad_work_limit_is_refused() -> None:
    with pytest.raises(covplan.InvalidOptionError,
                       match=r"work_limit must be a positive integer or None, got 0"):
        covplan.solve(covplan.load_instance("thesis-5x5"), work_limit=0)


@settings(max_examples=40)
@given(problems(max_side=7))
def test_multiplicities_round_trip_through_euler(problem: covplan.CoverageProblem) -> None:
    walk = covplan.solve(problem, method="heuristic").path
    idx = problem.graph.index[walk[:, 0], walk[:, 1]]
    x = multiplicity(problem.graph, idx)
    again = euler_walk(problem.graph, x, problem.start_index)
    assert again[-1] == problem.goal_index
    assert len(again) == x.sum() + 1 <= len(walk)
    covplan.validate_path(problem, problem.graph.cells[again])


def test_patch_and_connect_join_two_cycles() -> None:
    problem = covplan.CoverageProblem(covplan.Grid(np.ones((2, 4), dtype=bool)), (0, 0), (0, 0))
    g = problem.graph
    ids = {tuple(e): k for k, e in enumerate(g.edges.tolist())}
    x = np.zeros(len(g.edges), dtype=np.int64)
    for left in (0, 2):  # two unit squares side by side
        a, b = g.index[0, left], g.index[0, left + 1]
        c, d = g.index[1, left], g.index[1, left + 1]
        for u, v in ((a, b), (c, d), (a, c), (b, d)):
            x[ids[(min(u, v), max(u, v))]] = 1
    patched = patch(g, x)
    assert patched.sum() == x.sum()  # merged at no cost
    walk = euler_walk(g, patched, problem.start_index)
    covplan.validate_path(problem, g.cells[walk])
    joined = connect(g, x)
    assert joined.sum() == x.sum() + 2


def test_result_to_dict_is_json() -> None:
    result = covplan.solve(covplan.load_instance("thesis-8x8C"), method="exact", **UNHURRIED)
    data = json.loads(json.dumps(result.to_dict()))
    assert data["cost"] == len(data["path"]) == 61 and data["status"] == "optimal"
