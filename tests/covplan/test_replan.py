"""Re-planning after unknown obstacles: coverage stays complete, bounds hold, bad input fails."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import covplan
from covplan.graph import reachable_mask
from covplan.replan import simulate
from tests.covplan.conftest import problems

STRATEGIES = ["fast", "thesis"]
Cell = tuple[int, int]


def _cells(array: np.ndarray) -> list[Cell]:
    return [(int(r), int(c)) for r, c in array]


@st.composite
def drives(draw: st.DrawFn, max_side: int = 8) -> tuple[covplan.CoverageProblem, np.ndarray]:
    """A problem and hidden obstacles among its cells (never the start or the goal)."""
    problem = draw(problems(max_side=max_side))
    cells = _cells(problem.graph.cells)
    others = [c for c in cells if c not in (problem.start, problem.goal)]
    drawn = draw(st.lists(st.sampled_from(others), unique=True, max_size=len(others) // 3)
                 if others else st.just([]))
    return problem, _keeping_goal_reachable(problem, drawn)


def _keeping_goal_reachable(problem: covplan.CoverageProblem, cells: list) -> np.ndarray:
    """The cells, in order, that can be hidden while the goal stays reachable from the start (a
    walk to a goal cut off in truth cannot exist)."""
    free = problem.grid.free.copy()
    hidden = []
    for cell in cells:
        free[cell] = False
        if reachable_mask(free, problem.start)[problem.goal]:
            hidden.append(cell)
        else:
            free[cell] = True
    return np.array(hidden, dtype=np.int64).reshape(-1, 2)


def _check_drive(problem: covplan.CoverageProblem, hidden: np.ndarray,
                 drive: covplan.Drive) -> None:
    walk = drive.walk
    assert tuple(walk[0]) == problem.start and tuple(walk[-1]) == problem.goal
    assert (np.abs(np.diff(walk, axis=0)).sum(axis=1) == 1).all()
    truth = problem.grid.free.copy()
    truth[hidden[:, 0], hidden[:, 1]] = False
    assert truth[walk[:, 0], walk[:, 1]].all(), "the robot entered an obstacle"
    seen = np.zeros(truth.shape, dtype=bool)
    seen[walk[:, 0], walk[:, 1]] = True
    left = np.argwhere(reachable_mask(truth, problem.goal) & ~seen)
    assert len(left) == 0, f"reachable cells never visited: {left.tolist()}"
    assert set(drive.blocked) <= set(_cells(hidden))
    for _, result in drive.events:
        assert result.cost >= result.lower_bound
        for cell in result.unreachable:  # skipped cells really are cut off from the goal
            assert not reachable_mask(result.free, problem.goal)[cell]


@settings(max_examples=60)
@given(drives(), st.sampled_from(STRATEGIES))
def test_coverage_stays_complete_under_discovered_obstacles(
        case: tuple[covplan.CoverageProblem, np.ndarray], method: str) -> None:
    problem, hidden = case
    plan = covplan.solve(problem, method="heuristic").path
    drive = simulate(problem, plan, hidden, method=method, seed=0)
    _check_drive(problem, hidden, drive)


@pytest.mark.parametrize("seed", range(3))
def test_coverage_stays_complete_on_larger_grids(seed: int) -> None:
    from covplan.generators import random_problem, room_problem

    for problem in (random_problem(24, 24, 0.15, seed=seed), room_problem(17, 17, seed=seed)):
        rng = np.random.default_rng(seed)
        cells = problem.graph.cells
        ends = (cells == problem.start).all(axis=1) | (cells == problem.goal).all(axis=1)
        drawn = _cells(rng.permutation(cells[~ends])[:len(cells) // 20])
        hidden = _keeping_goal_reachable(problem, drawn)
        plan = covplan.solve(problem, method="lns", time_limit=1.0, seed=seed).path
        for method in STRATEGIES:
            _check_drive(problem, hidden, simulate(problem, plan, hidden, method=method, seed=1))


def _subset_optimum(free: np.ndarray, required: np.ndarray, start: tuple[int, int],
                    goal: tuple[int, int]) -> int:
    """Fewest cells of a walk start -> goal on ``free`` through every ``required`` cell, by
    breadth-first search over (cell, required cells seen) states."""
    bit = {cell: k for k, cell in enumerate(_cells(np.argwhere(required)))}
    full = (1 << len(bit)) - 1

    def seen(cell: tuple[int, int], mask: int) -> int:
        return mask | (1 << bit[cell]) if cell in bit else mask

    first = (start, seen(start, 0))
    dist = {first: 1}
    queue = deque([first])
    while queue:
        cell, mask = queue.popleft()
        if cell == goal and mask == full:
            return dist[(cell, mask)]
        for dr, dc in ((1, 0), (0, 1), (-1, 0), (0, -1)):
            nxt = (cell[0] + dr, cell[1] + dc)
            if 0 <= nxt[0] < free.shape[0] and 0 <= nxt[1] < free.shape[1] and free[nxt]:
                state = (nxt, seen(nxt, mask))
                if state not in dist:
                    dist[state] = dist[(cell, mask)] + 1
                    queue.append(state)
    raise AssertionError("no walk covers the required cells")


@settings(max_examples=60)
@given(problems(max_side=5, max_cells=14), st.data())
def test_bound_below_brute_force_optimum_below_cost(problem: covplan.CoverageProblem,
                                                    data: st.DataObject) -> None:
    cells = _cells(problem.graph.cells)
    # the walk so far: random 4-adjacent steps from the start; current is where it ends
    visited = np.zeros(problem.grid.shape, dtype=bool)
    current = problem.start
    for _ in range(data.draw(st.integers(0, 2 * len(cells)))):
        visited[current] = True
        r, c = current
        steps = [n for n in ((r + 1, c), (r, c + 1), (r - 1, c), (r, c - 1)) if n in cells]
        if not steps:  # a one-cell problem
            break
        current = data.draw(st.sampled_from(steps))
    others = [c for c in cells if c not in (current, problem.goal) and not visited[c]]
    blocked = data.draw(st.lists(st.sampled_from(others), unique=True, max_size=3)
                        if others else st.just([]))
    free = problem.grid.free.copy()
    for cell in blocked:
        free[cell] = False
    if not reachable_mask(free, current)[problem.goal]:
        with pytest.raises(covplan.InvalidProblemError, match="is cut off from current"):
            covplan.replan(problem, visited, current, blocked)
        return
    for method in STRATEGIES:
        result = covplan.replan(problem, visited, current, blocked, method=method, seed=0)
        required = reachable_mask(free, current) & ~visited
        required[current] = False
        best = _subset_optimum(free, required, current, problem.goal)
        assert result.lower_bound <= best <= result.cost
        assert result.required == int(required.sum())


@settings(max_examples=30)
@given(problems(max_side=8))
def test_with_nothing_visited_the_plans_are_cover_walks(problem: covplan.CoverageProblem) -> None:
    nothing = np.zeros(problem.grid.shape, dtype=bool)
    fast = covplan.replan(problem, nothing, problem.start, [], seed=0)
    covplan.validate_path(problem, fast.path)
    assert fast.cost >= covplan.lower_bound(problem)
    # the resumed least-visited walk from zero counts is the thesis heuristic itself
    thesis = covplan.replan(problem, nothing, problem.start, [], method="thesis")
    assert np.array_equal(thesis.path, covplan.solve(problem, method="heuristic").path)


def test_same_seed_same_plan() -> None:
    from covplan.generators import random_problem

    problem = random_problem(16, 16, 0.15, seed=4)
    plan = covplan.solve(problem, method="heuristic").path
    visited = np.zeros(problem.grid.shape, dtype=bool)
    visited[plan[:20, 0], plan[:20, 1]] = True
    current = (int(plan[19, 0]), int(plan[19, 1]))
    blocked = [c for c in _cells(problem.graph.cells[100:110]) if not visited[c]][:4]
    runs = [covplan.replan(problem, visited, current, blocked, seed=7, kicks=50,
                           time_limit=10.0) for _ in range(2)]
    assert np.array_equal(runs[0].path, runs[1].path)
    drives = [simulate(problem, plan, blocked, seed=3, time_limit=10.0) for _ in range(2)]
    assert np.array_equal(drives[0].walk, drives[1].walk)


def test_cut_off_cells_are_listed_and_skipped() -> None:
    problem = covplan.CoverageProblem(covplan.Grid.from_ascii("...#.\n....."), (0, 0), (0, 2))
    visited = np.zeros((2, 5), dtype=bool)
    visited[0, :2] = True  # drove (0, 0) -> (0, 1) and back: (0, 3) ahead is blocked
    result = covplan.replan(problem, visited, (0, 0), blocked=[(0, 3)])
    assert result.unreachable == [(0, 4), (1, 4)]
    assert result.path.tolist() == [[0, 0], [1, 0], [1, 1], [1, 2], [0, 2]]
    assert result.optimal and result.status is covplan.Status.OPTIMAL


def test_to_dict_is_json_ready() -> None:
    import json

    problem = covplan.CoverageProblem(covplan.Grid.from_room(), (0, 0), (4, 4))
    result = covplan.replan(problem, np.zeros((5, 5), dtype=int), (0, 0), [(2, 2)])
    summary = json.loads(json.dumps(result.to_dict()))
    assert summary["cost"] == result.cost and summary["required"] == 23


ROOM = covplan.CoverageProblem(covplan.Grid.from_ascii("....\n.#..\n...."), (0, 0), (2, 3))
NONE = np.zeros((3, 4), dtype=bool)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"current": (5, 0)}, r"current \(5, 0\) lies outside the 3x4 grid"),
    ({"current": (1, 1)}, r"current \(1, 1\) is not a cell of the problem"),
    ({"current": (0, 1.5)}, "current must be a .row, col. pair of integers"),
    ({"blocked": [(0, 0)]}, r"current \(0, 0\) is blocked"),
    ({"blocked": [(2, 3)]}, r"goal \(2, 3\) is blocked"),
    ({"blocked": [(1, 3), (2, 2)]}, r"goal \(2, 3\) is cut off from current \(0, 0\)"),
    ({"blocked": [(9, 9)]}, r"blocked cell \(9, 9\) lies outside the 3x4 grid"),
    ({"blocked": [1, 2, 3]}, r"blocked must be a \(k, 2\) integer array"),
    ({"visited": np.zeros((4, 3), dtype=bool)}, r"visited must have the grid's shape \(3, 4\)"),
    ({"visited": np.full((3, 4), 0.5)}, "visited must be boolean or integer visit counts"),
    ({"visited": np.full((3, 4), -1)}, "visited counts must be >= 0, got -1"),
    ({"visited": np.ones((3, 4), dtype=bool)}, r"visited marks 1 known obstacle cells"),
    ({"method": "astar"}, r"method must be one of \['fast', 'thesis'\], got 'astar'"),
    ({"time_limit": 0}, "time_limit must be a positive number of seconds, got 0"),
    ({"kicks": -1}, "kicks must be a non-negative integer, got -1"),
    ({"current": (2, 2)}, r"visited must mark start \(0, 0\), .* got current \(2, 2\)"),
    ({"visited": np.array([[1, 0, 1, 0]] + [[0] * 4] * 2, dtype=bool), "current": (0, 0)},
     r"visited and current must form one walk from start \(0, 0\): cell \(0, 2\) is not"),
    ({"visited": np.pad(np.ones((1, 1), dtype=bool), ((0, 2), (0, 3))), "current": (2, 2)},
     r"must form one walk from start \(0, 0\): cell \(2, 2\) is not connected"),
])
def test_bad_input_is_rejected(kwargs: dict, message: str) -> None:
    args = {"visited": NONE, "current": (0, 0), "blocked": [], **kwargs}
    with pytest.raises(covplan.CovplanError, match=message):
        covplan.replan(ROOM, **args)


@pytest.mark.parametrize(("plan", "hidden", "message"), [
    ([(0, 1), (0, 0)], [], r"plan must be a \(k, 2\) array of cells from start \(0, 0\)"),
    ([(0, 0), (0, 1)], [(2, 3)], r"goal \(2, 3\) is blocked"),
    ([(0, 0), (0, 1)], [(0, 0)], r"current \(0, 0\) is blocked"),
    ([(0, 0), (0, 2), (0, 3)], [], r"4-adjacent steps, step 1 goes from \(0, 0\) to \(0, 2\)"),
    ([(0, 0), (0, 0)], [], r"walk of 4-adjacent steps, step 1 goes from \(0, 0\) to \(0, 0\)"),
    ([(0, 0), (1, 0), (1, 1)], [], r"free cells, cell \(1, 1\) is a known obstacle"),
    ([(0, 0), (-1, 0)], [], r"stay on the 3x4 grid, cell \(-1, 0\) is off it"),
])
def test_simulate_rejects_bad_input(plan: list, hidden: list, message: str) -> None:
    with pytest.raises(covplan.InvalidProblemError, match=message):
        simulate(ROOM, plan, hidden)
