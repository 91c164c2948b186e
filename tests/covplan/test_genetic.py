"""The thesis genetic algorithm: operators keep walks feasible, eq. 4.21, seeds, bounds, options."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import covplan
from covplan.errors import InvalidOptionError
from covplan.graph import distance_rows
from covplan.solvers import genetic_ops as ops
from covplan.solvers.genetic import GeneticParams
from tests.covplan.conftest import problems

SMALL = problems(max_side=6)


def _population(problem: covplan.CoverageProblem, size: int, seed: int) -> list[np.ndarray]:
    graph = problem.graph
    n = graph.n
    flat, offsets = ops.initial_population(graph.neighbor, problem.start_index,
                                           problem.goal_index, size, 4 * n * n + 8, seed)
    return [flat[offsets[i]:offsets[i + 1]] for i in range(size)]


def _assert_cover_walk(problem: covplan.CoverageProblem, walk: np.ndarray) -> None:
    covplan.validate_path(problem, problem.graph.cells[walk])


@settings(max_examples=40)
@given(SMALL, st.integers(0, 2**31 - 2))
def test_initial_population_children_and_mutants_are_cover_walks(
        problem: covplan.CoverageProblem, seed: int) -> None:
    graph = problem.graph
    walks = _population(problem, 6, seed)
    width = max(len(w) for w in walks) + 2 * graph.n
    out = np.empty(width, dtype=np.int64)
    ops.reseed(seed)
    for walk in walks:
        _assert_cover_walk(problem, walk)
    for a, b in zip(walks, walks[1:] + walks[:1], strict=True):
        length = ops.crossover_child(a, len(a), b, len(b), graph.n, out)
        _assert_cover_walk(problem, out[:length])
        assert length <= len(a)  # the garbage is only ever swapped for a shorter stretch
        length = ops.mutant(a, len(a), graph.neighbor, width, out)
        _assert_cover_walk(problem, out[:length])
        assert length <= width


def test_crossover_takes_the_shorter_stretch_of_the_other_parent() -> None:
    # 1x4 corridor 0-1-2-3 from 0 to 3: parent a walks 0 1 2 1 2 3, whose only garbage is "1 2"
    # between the first visits of 2 and 3; parent b is the straight walk, where 2 and 3 touch.
    problem = covplan.CoverageProblem(covplan.Grid.from_ascii("...."), start=(0, 0), goal=(0, 3))
    a = np.array([0, 1, 2, 1, 2, 3], dtype=np.int64)
    b = np.array([0, 1, 2, 3], dtype=np.int64)
    out = np.empty(8, dtype=np.int64)
    length = ops.crossover_child(a, len(a), b, len(b), problem.graph.n, out)
    assert out[:length].tolist() == [0, 1, 2, 3]
    length = ops.crossover_child(b, len(b), a, len(a), problem.graph.n, out)
    assert out[:length].tolist() == [0, 1, 2, 3]  # no garbage: the child is the parent


def test_characteristic_path_ends_at_the_goal() -> None:
    walk = np.array([0, 1, 2, 1, 0, 3, 0], dtype=np.int64)  # goal 0 = start: closed walk
    assert ops.characteristic_positions(walk, len(walk), 4).tolist() == [0, 1, 2, 5, 6]
    walk = np.array([0, 1, 2, 3], dtype=np.int64)
    assert ops.characteristic_positions(walk, len(walk), 4).tolist() == [0, 1, 2, 3]


@settings(max_examples=200)
@given(st.lists(st.integers(0, 50), min_size=1, max_size=4))
def test_eq_4_21_probabilities(visits: list[int]) -> None:
    a = np.asarray(visits, dtype=np.int64)
    prob = ops.visit_probabilities(a)
    assert (prob >= 0).all()
    assert prob.sum() == pytest.approx(1.0)
    for i in range(len(a)):
        for j in range(len(a)):
            if a[i] < a[j]:
                assert prob[i] >= prob[j]
    if len(a) > 1 and a.sum() > 0:
        expected = (a.sum() - a) / ((len(a) - 1) * a.sum())
        np.testing.assert_allclose(prob, expected)


@settings(max_examples=15)
@given(SMALL, st.integers(0, 1000), st.booleans())
def test_same_seed_same_run(problem: covplan.CoverageProblem, seed: int, memetic: bool) -> None:
    # iterations, not the clock, end both runs: the first one may pay numba's compile time
    kwargs = {"seed": seed, "iterations": 15, "local_search": memetic, "time_limit": 600.0}
    a = covplan.solve(problem, method="genetic", **kwargs)
    b = covplan.solve(problem, method="genetic", **kwargs)
    assert np.array_equal(a.path, b.path)
    assert a.info["best_cost"] == b.info["best_cost"] and a.info["mean_cost"] == b.info["mean_cost"]
    assert [c for _, c in a.history] == a.info["best_cost"]


@settings(max_examples=30)
@given(SMALL, st.integers(0, 1000), st.booleans())
def test_best_is_above_the_bound_and_never_worse_than_the_initial_best(
        problem: covplan.CoverageProblem, seed: int, memetic: bool) -> None:
    result = covplan.solve(problem, method="genetic", seed=seed, iterations=20,
                           population=10, local_search=memetic)
    bests = result.info["best_cost"]
    assert [cost for _, cost in result.history] == bests
    seconds = [t for t, _ in result.history]
    assert 0 <= seconds[0] and seconds == sorted(seconds) and seconds[-1] <= result.runtime_s
    assert result.cost >= covplan.lower_bound(problem)
    assert result.cost == bests[-1] <= result.info["initial_best"] == bests[0]
    assert all(x >= y for x, y in zip(bests, bests[1:], strict=False))  # elitism
    assert len(result.info["mean_cost"]) == len(bests)
    assert all(m >= b for m, b in zip(result.info["mean_cost"], bests, strict=True))


@settings(max_examples=30)
@given(SMALL, st.integers(0, 2**31 - 2))
def test_local_search_keeps_walks_valid_and_never_longer(problem: covplan.CoverageProblem,
                                                         seed: int) -> None:
    graph = problem.graph
    dist = distance_rows(graph.neighbor, np.arange(graph.n))
    for walk in _population(problem, 3, seed):
        better = ops.local_search(walk, len(walk), graph.neighbor, dist, problem.goal_index)
        _assert_cover_walk(problem, better)
        assert len(better) <= len(walk)


def test_distance_rows_match_scipy() -> None:
    from scipy.sparse.csgraph import shortest_path

    problem = covplan.load_instance("thesis-8x8C")
    graph = problem.graph
    dist = distance_rows(graph.neighbor, np.arange(graph.n))
    expected = shortest_path(graph.incidence() @ graph.incidence().T, unweighted=True)
    assert (dist == expected.astype(np.int64)).all()


@pytest.mark.parametrize("name", covplan.instances())
def test_memetic_reaches_the_proven_optimum_on_the_thesis_grids(name: str) -> None:
    problem = covplan.load_instance(name)
    optimum = covplan.solve(problem, method="exact").cost
    for seed in range(3):
        result = covplan.solve(problem, method="genetic", seed=seed, local_search=True)
        assert (result.cost, result.optimal) == (optimum, True)


def test_faithful_run_records_every_iteration() -> None:
    result = covplan.solve(covplan.load_instance("thesis-8x8A"), method="genetic", seed=0,
                           iterations=30)
    assert len(result.history) == len(result.info["best_cost"]) == 31  # 65 is not met in 30
    assert result.status is covplan.Status.FEASIBLE


def test_time_limit_stops_between_generations() -> None:
    result = covplan.solve(covplan.load_instance("thesis-8x8B"), method="genetic", seed=0,
                           time_limit=1e-9)
    assert result.status is covplan.Status.TIME_LIMIT
    assert len(result.history) == 1


@pytest.mark.parametrize(("options", "message"), [
    ({"population": 1}, r"population must be an integer >= 2, got 1"),
    ({"iterations": -1}, r"iterations must be an integer >= 0, got -1"),
    ({"iterations": 2.5}, r"iterations must be an integer >= 0, got 2.5"),
    ({"crossover": 1.5}, r"crossover must lie in \[0, 1\], got 1.5"),
    ({"mutation": float("nan")}, r"mutation must lie in \[0, 1\], got nan"),
    ({"elite": -0.1}, r"elite must lie in \[0, 1\], got -0.1"),
    ({"local_search": "yes"}, r"local_search must be True or False, got 'yes'"),
    ({"popsize": 10}, r"method 'genetic' has no options \['popsize'\]"),
])
def test_bad_options_are_refused(options: dict[str, object], message: str) -> None:
    with pytest.raises(InvalidOptionError, match=message):
        covplan.solve(covplan.load_instance("thesis-5x5"), method="genetic", **options)
    assert issubclass(InvalidOptionError, ValueError)


def test_params_defaults_are_table_5_1() -> None:
    p = GeneticParams()
    assert (p.population, p.iterations, p.crossover, p.mutation) == (50, 100, 0.95, 0.2)
    assert p.n_elite == 5
