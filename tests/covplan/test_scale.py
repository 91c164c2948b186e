"""Large-grid methods, the LP bound and the default method: validity, bounds, time and work
limits."""

from __future__ import annotations

import itertools
import threading
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import covplan
from covplan.bounds import parity_ceil, relaxation
from covplan.generators import random_problem, room_problem
from covplan.solvers import lns
from covplan.solvers.auto import EXACT_UP_TO_CELLS
from covplan.solvers.exact import ONE_SEARCH_CELLS
from covplan.solvers.lns import KICKS_IN_VAIN, random_box
from covplan.solvers.windows import WIDE_UNITS
from covplan.walks import greedy_walk, rounded_relaxation, spliced
from tests.covplan.conftest import problems

# A work limit decides, the time limit is only a safety net: an outcome never depends on the load.
UNHURRIED = {"time_limit": 600.0, "work_limit": covplan.DEFAULT_WORK_LIMIT}


@st.composite
def large_problems(draw: st.DrawFn) -> covplan.CoverageProblem:
    side = draw(st.integers(2, 40))
    density = draw(st.sampled_from([0.0, 0.1, 0.15, 0.3]))
    return random_problem(side, draw(st.integers(2, 40)), density, seed=draw(st.integers(0, 999)))


@settings(max_examples=15)
@given(large_problems(), st.sampled_from(["lns", "auto"]))
def test_large_grid_methods_give_valid_walks_above_the_bound(
        problem: covplan.CoverageProblem, method: str) -> None:
    result = covplan.solve(problem, method=method, time_limit=1.0, seed=0)
    covplan.validate_path(problem, result.path)
    assert result.lower_bound >= covplan.lower_bound(problem)
    assert result.cost >= result.lower_bound


@settings(max_examples=40)
@given(problems(max_side=7))
def test_lp_bound_lies_between_the_combinatorial_bound_and_the_optimum(
        problem: covplan.CoverageProblem) -> None:
    optimum = covplan.solve(problem, method="exact", **UNHURRIED).cost
    assert covplan.lower_bound(problem) <= covplan.lower_bound(problem, lp=True) <= optimum


@settings(max_examples=40)
@given(problems(max_side=7))
def test_lns_and_auto_are_never_below_the_exact_optimum(problem: covplan.CoverageProblem) -> None:
    optimum = covplan.solve(problem, method="exact", **UNHURRIED)
    assert optimum.optimal
    for method in ("lns", "auto"):
        assert covplan.solve(problem, method=method, seed=3).cost >= optimum.cost


@settings(max_examples=20)
@given(large_problems())
def test_greedy_and_rounded_relaxation_are_cover_walks(problem: covplan.CoverageProblem) -> None:
    graph = problem.graph
    walk = greedy_walk(graph.neighbor, problem.start_index, problem.goal_index)
    covplan.validate_path(problem, graph.cells[walk])
    _, x_lp = relaxation(problem, time_limit=5.0)
    assert x_lp is not None
    x = rounded_relaxation(problem, x_lp)
    walk = covplan.multigraph.euler_walk(graph, x, problem.start_index)
    covplan.validate_path(problem, graph.cells[walk])


@settings(max_examples=40)
@given(problems(max_side=8), st.floats(-5.0, 5.0))
def test_every_walk_cost_has_the_parity_that_raises_bounds(
        problem: covplan.CoverageProblem, offset: float) -> None:
    graph, s, g = problem.graph, problem.start_index, problem.goal_index
    for method in ("heuristic", "exact"):
        cost = covplan.solve(problem, method=method, seed=0, **UNHURRIED).cost
        assert parity_ceil(graph, s, g, cost) == cost
        raised = parity_ceil(graph, s, g, cost + offset)
        assert cost + offset - 1e-6 <= raised < cost + offset + 2  # 1e-6: float tolerance
        assert (raised - cost) % 2 == 0  # so a bound below the cost never rises above it


def test_exact_proves_a_large_optimum_with_lns_walks() -> None:
    problem = random_problem(26, 26, 0.15, seed=2)
    assert problem.n_cells > ONE_SEARCH_CELLS
    result = covplan.solve(problem, method="exact", seed=0, **UNHURRIED)
    assert result.optimal and "lns" in result.info and result.info["rounds"] == 0
    assert result.cost == covplan.lower_bound(problem, lp=True)  # the proof is the LP's bound


def test_relaxation_bound_is_stronger_on_a_random_grid() -> None:
    problem = random_problem(24, 24, 0.15, seed=0)
    assert covplan.lower_bound(problem, lp=True) > covplan.lower_bound(problem)


@pytest.mark.parametrize("method", ["lns", "auto", "exact"])
def test_time_limit_stops_every_phase_with_a_valid_walk(method: str,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    problem = random_problem(40, 40, 0.15, seed=7)
    # a stub clock that moves 10 ms each time it is read (threads too): time runs out after so
    # many looks, whatever the machine's speed
    clock = itertools.count(0.0, 0.01)
    monkeypatch.setattr(time, "perf_counter", lambda: next(clock))
    result = covplan.solve(problem, method=method, time_limit=0.5, seed=0)
    covplan.validate_path(problem, result.path)
    assert result.status is covplan.Status.TIME_LIMIT
    assert result.lower_bound <= result.cost


def _keep_a_core_busy(stop: threading.Event) -> None:
    spin = 0
    while not stop.is_set():
        spin += 1


def test_same_seed_and_work_limit_give_the_same_walk_on_a_busy_machine(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # every thread of lns on a small grid: wide windows two at a time, k-opt trials prepared
    # beside the first descent and run in two chains
    monkeypatch.setattr(lns, "PARALLEL_CELLS", 200)
    monkeypatch.setattr(lns, "TOURS_MIN_UNITS", 300)
    problem = random_problem(20, 20, 0.15, seed=6)  # its first descent ends above the bound
    quiet = covplan.solve(problem, method="lns", time_limit=600.0, work_limit=800, seed=3)
    stop = threading.Event()
    busy = threading.Thread(target=_keep_a_core_busy, args=(stop,))
    busy.start()
    try:
        loaded = covplan.solve(problem, method="lns", time_limit=600.0, work_limit=800, seed=3)
    finally:
        stop.set()
        busy.join()
    assert quiet.status is loaded.status is covplan.Status.WORK_LIMIT
    assert quiet.info["trials"] > 0 and quiet.info["workers"] == 2
    assert np.array_equal(quiet.path, loaded.path)
    assert quiet.info == loaded.info


def test_auto_with_a_work_limit_stops_on_it() -> None:
    problem = random_problem(30, 30, 0.15, seed=0)
    result = covplan.solve(problem, time_limit=600.0, work_limit=200, seed=1)
    assert result.status is covplan.Status.WORK_LIMIT
    assert 200 <= result.info["work"] < 200 + 2 * WIDE_UNITS
    covplan.validate_path(problem, result.path)


def test_lns_same_seed_same_walk() -> None:
    problem = room_problem(20, 20, room_size=6, seed=2)
    a = covplan.solve(problem, method="lns", seed=11, **UNHURRIED)
    b = covplan.solve(problem, method="lns", seed=11, **UNHURRIED)
    assert np.array_equal(a.path, b.path)


def test_lns_kicks_keep_the_best_walk() -> None:
    problem = random_problem(20, 20, 0.15, seed=4)  # its first search ends above the bound
    # a limit far beyond the run's length: the search must end by itself (kicks in vain or the
    # bound met), on a loaded machine too
    result = covplan.solve(problem, method="lns", time_limit=600.0, seed=0)
    costs = [cost for _, cost in result.history]
    assert costs == sorted(set(costs), reverse=True)  # best-so-far: strictly falling
    assert costs[-1] == result.cost
    if result.cost > result.lower_bound:
        assert result.info["kicks"] >= KICKS_IN_VAIN  # it stopped because they did not pay
    single = covplan.solve(problem, method="lns", time_limit=600.0, seed=0, kicks=0)
    assert single.info["kicks"] == 0 and single.cost >= result.cost


@settings(max_examples=15)
@given(large_problems(), st.integers(0, 99))
def test_wide_windows_searched_side_by_side_give_valid_walks(
        problem: covplan.CoverageProblem, seed: int) -> None:
    # small windows make grids of a few hundred cells hold several wide ones at a time
    result = covplan.solve(problem, method="lns", time_limit=600.0, work_limit=300, seed=seed,
                           window=2, max_window=2, wide_window=6, workers=2)
    covplan.validate_path(problem, result.path)
    assert result.info["workers"] == 2
    assert covplan.lower_bound(problem) <= result.lower_bound <= result.cost
    assert [c for _, c in result.history] == sorted({c for _, c in result.history}, reverse=True)


@settings(max_examples=50)
@given(large_problems(), st.one_of(st.none(), st.integers(1, 20)), st.integers(0, 99))
def test_kick_boxes_are_never_empty(problem: covplan.CoverageProblem, side: int | None,
                                    seed: int) -> None:
    box = random_box(problem, side, np.random.default_rng(seed))
    rows = problem.graph.cells[box, 0]
    assert box.any() and (side is None or rows.max() - rows.min() < side)


def test_lns_kicks_on_a_grid_with_a_blocked_quadrant() -> None:
    base = random_problem(40, 40, 0.15, seed=3)
    free = base.grid.free.copy()
    free[:22, 18:] = False  # an L-shaped room: boxes placed anywhere in the grid could be empty
    problem = covplan.CoverageProblem(covplan.Grid(free), base.start, base.goal,
                                      skip_unreachable=True)
    result = covplan.solve(problem, method="lns", time_limit=600.0, work_limit=1500, seed=0,
                           kicks=None)
    covplan.validate_path(problem, result.path)
    assert result.info["kicks"] >= 1


@settings(max_examples=15)
@given(large_problems(), st.integers(0, 99))
def test_spliced_walks_are_cover_walks(problem: covplan.CoverageProblem, seed: int) -> None:
    graph, rng = problem.graph, np.random.default_rng(seed)
    _, x_lp = relaxation(problem, time_limit=5.0)
    assert x_lp is not None
    walk = covplan.solve(problem, method="heuristic").path
    x = covplan.multigraph.multiplicity(graph, graph.index[walk[:, 0], walk[:, 1]])
    box = rng.random(graph.n) < rng.random()  # any cell mask, not only boxes
    y = spliced(problem, x, x_lp + rng.normal(0, 0.3, len(x_lp)), box)
    covplan.validate_path(problem, graph.cells[covplan.multigraph.euler_walk(
        graph, y, problem.start_index)])
    nowhere, everywhere = np.zeros(graph.n, dtype=bool), np.ones(graph.n, dtype=bool)
    assert np.array_equal(spliced(problem, x, x_lp, nowhere), x)  # a walk is left as it is
    assert np.array_equal(spliced(problem, y, x.astype(float), everywhere), x)


def test_auto_proves_an_optimum_above_the_lp_bound_with_lns_then_the_mip() -> None:
    problem = random_problem(24, 24, 0.05, seed=2)  # 547 cells: LNS with kicks, then the MIP
    assert ONE_SEARCH_CELLS < problem.n_cells <= EXACT_UP_TO_CELLS
    result = covplan.solve(problem, seed=0, **UNHURRIED)
    assert result.optimal and result.info["lns"]["kicks"] >= 1 and result.info["rounds"] >= 1
    assert result.cost > covplan.lower_bound(problem, lp=True)


def test_auto_is_the_default_and_proves_small_optima() -> None:
    result = covplan.solve(random_problem(12, 12, 0.15, seed=4), **UNHURRIED)
    assert result.method == "auto" and result.optimal


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"window": 1}, r"window must be an integer >= 2, got 1"),
    ({"radius": 3}, r"method 'lns' has no options \['radius'\]; it takes \['kicks', "
     r"'max_window', 'tours', 'wide_window', 'window', 'workers'\]"),
    ({"tours": 1}, r"tours must be True or False, got 1"),
    ({"workers": 0}, r"workers must be an integer >= 1 or None, got 0"),
    ({"wide_window": -1}, r"wide_window must be an integer >= 0, got -1"),
    ({"kicks": -1}, r"kicks must be an integer >= 0"),
])
def test_lns_bad_options(kwargs: dict, message: str) -> None:
    with pytest.raises(covplan.InvalidOptionError, match=message):
        covplan.solve(covplan.load_instance("thesis-5x5"), method="lns", **kwargs)


@pytest.mark.parametrize(("call", "message"), [
    (lambda: random_problem(0, 5), r"rows and cols must be positive"),
    (lambda: random_problem(5, 5, obstacles=1.0), r"obstacles must be a probability"),
    (lambda: room_problem(10, 10, room_size=4, door_width=5), r"door_width <= room_size"),
])
def test_generator_bad_input(call, message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(covplan.CovplanError, match=message):
        call()
