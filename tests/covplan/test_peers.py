"""The library peers of the benchmark: their tours expand to valid cover walks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings

import covplan
from covplan.errors import CovplanError
from covplan.peers import PEERS, distance_matrix, solve_peer, tour_to_walk
from tests.covplan.conftest import problems

SMALL = problems(max_side=5, max_cells=14)
UNHURRIED = {"time_limit": 600.0, "work_limit": covplan.DEFAULT_WORK_LIMIT}
# work limits, the time limits only safety nets, so an example ends the same way on a busy machine
OPTIONS = {"ortools-routing": {"time_limit": 600.0, "solution_limit": 20}, "lkh3": {"runs": 1},
           "cpsat-circuit": {"time_limit": 600.0, "deterministic_time": 5.0}}
PACKAGE = {"ortools-routing": "ortools", "lkh3": "elkai", "cpsat-circuit": "ortools"}


@pytest.mark.parametrize("peer", sorted(PEERS))
@settings(max_examples=12)
@given(problem=SMALL)
def test_peer_walks_are_valid_and_above_the_bound(peer: str,
                                                  problem: covplan.CoverageProblem) -> None:
    pytest.importorskip(PACKAGE[peer], reason=f"peer {peer} needs {PACKAGE[peer]} (dev extra)")
    result = solve_peer(problem, peer, **OPTIONS[peer])
    covplan.validate_path(problem, result.path)  # solve_peer checks too; this is the claim
    assert result.cost >= covplan.lower_bound(problem)
    assert result.lower_bound <= result.cost
    if result.optimal:
        assert result.cost == covplan.solve(problem, method="exact", **UNHURRIED).cost


@settings(max_examples=12)
@given(problem=SMALL)
def test_cpsat_circuit_proves_the_exact_optimum(problem: covplan.CoverageProblem) -> None:
    pytest.importorskip("ortools", reason="the CP-SAT peer needs ortools (dev extra)")
    result = solve_peer(problem, "cpsat-circuit", time_limit=600.0, deterministic_time=10.0)
    assert result.optimal
    assert result.cost == covplan.solve(problem, method="exact", **UNHURRIED).cost


def test_distance_matrix_is_the_grid_metric() -> None:
    problem = covplan.load_instance("thesis-8x8B")
    dist = distance_matrix(problem)
    assert np.array_equal(dist, dist.T)
    assert dist[problem.start_index].tolist() == \
        problem.graph.bfs_distances(problem.start_index).tolist()


def test_tour_to_walk_joins_cells_by_shortest_paths() -> None:
    problem = covplan.CoverageProblem(covplan.Grid.from_ascii("..."), start=(0, 0), goal=(0, 0))
    walk = tour_to_walk(problem, [0, 2, 1, 0])
    assert walk.tolist() == [0, 1, 2, 1, 0]


@pytest.mark.parametrize("order", [[0, 1, 2], [1, 0, 2, 3], [0, 1, 1, 3], [0, 2, 1, 3, 3]])
def test_tour_to_walk_refuses_bad_orders(order: list[int]) -> None:
    problem = covplan.CoverageProblem(covplan.Grid.from_ascii("..\n.."), start=(0, 0),
                                      goal=(1, 1))
    with pytest.raises(CovplanError, match=r"order must list the 4 cells once, from start 0 "
                                           r"to goal 3"):
        tour_to_walk(problem, order)


def test_unknown_peer_is_refused() -> None:
    with pytest.raises(CovplanError, match=r"peer must be one of \['cpsat-circuit', 'lkh3', "
                                           r"'ortools-routing'\], got 'gurobi'"):
        solve_peer(covplan.load_instance("thesis-5x5"), "gurobi")
