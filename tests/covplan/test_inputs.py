"""Bad input fails fast with an error that names the argument and the rule."""

from __future__ import annotations

import math

import numpy as np
import pytest

import covplan
from covplan import InvalidGridError, InvalidPathError, InvalidProblemError


@pytest.mark.parametrize(
    ("free", "message"),
    [
        (np.ones(4, dtype=bool), r"free must be a 2-D array .* got 1-D"),
        (np.ones((2, 2, 2), dtype=bool), r"free must be a 2-D array .* got 3-D"),
        (np.ones((0, 3), dtype=bool), r"free must not be empty"),
        (np.array([[1.0, np.nan]]), r"free must be boolean, got a float array that contains NaN"),
        (np.array([[0.5, 1.0]]), r"free must be boolean .* got dtype float64"),
        (np.array([[0, 2]]), r"free must be boolean .* got dtype int"),
        (np.array([["a", "b"]]), r"free must be boolean .* got dtype <U1"),
        (np.zeros((2, 2), dtype=bool), r"free must hold at least one free cell"),
    ],
)
def test_bad_free_array(free: np.ndarray, message: str) -> None:
    with pytest.raises(InvalidGridError, match=message):
        covplan.Grid(free)


def test_integer_zero_one_grid_is_accepted() -> None:
    assert covplan.Grid(np.array([[0, 1], [1, 1]])).n_free == 3


@pytest.mark.parametrize("name", ["dx", "dy"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.inf, math.nan])
def test_bad_spacing(name: str, value: float) -> None:
    with pytest.raises(InvalidGridError, match=rf"{name} must be a positive finite number"):
        covplan.Grid(np.ones((2, 2), dtype=bool), **{name: value})


def test_bad_origin() -> None:
    with pytest.raises(InvalidGridError, match=r"origin must be two finite numbers"):
        covplan.Grid(np.ones((2, 2), dtype=bool), origin=(0.0, math.nan))


def test_ascii_unknown_symbol() -> None:
    with pytest.raises(InvalidGridError, match=r"line 2, column 3 holds 'x'"):
        covplan.Grid.from_ascii("...\n..x\n...")


def test_ascii_ragged_rows() -> None:
    with pytest.raises(InvalidGridError, match=r"line 2 has 2 symbols, line 1 has 3"):
        covplan.Grid.from_ascii("...\n..\n...")


def test_ascii_empty() -> None:
    with pytest.raises(InvalidGridError, match=r"at least one row"):
        covplan.Grid.from_ascii("  \n ")


def test_room_too_small() -> None:
    with pytest.raises(InvalidGridError, match=r"wider than one spacing"):
        covplan.Grid.from_room(0.5, 4.0, 0.67, 0.67)


GRID = covplan.Grid.from_ascii("""
...
.#.
...
""")


@pytest.mark.parametrize(
    ("start", "goal", "message"),
    [
        ((3, 0), (0, 2), r"start \(3, 0\) lies outside the 3x3 grid"),
        ((0, 0), (0, -1), r"goal \(0, -1\) lies outside the 3x3 grid"),
        ((1, 1), (0, 2), r"start \(1, 1\) is on an obstacle"),
        ((0, 0), (1, 1), r"goal \(1, 1\) is on an obstacle"),
        ((0, 0.5), (0, 2), r"start must be a \(row, col\) pair of integers"),
        ("ab", (0, 2), r"start must be a \(row, col\) pair of integers"),
    ],
)
def test_bad_start_goal(start: object, goal: object, message: str) -> None:
    with pytest.raises(InvalidProblemError, match=message):
        covplan.CoverageProblem(GRID, start, goal)  # type: ignore[arg-type]


def test_unreachable_cells_are_listed() -> None:
    grid = covplan.Grid.from_ascii("..#.\n..#.")
    with pytest.raises(InvalidProblemError,
                       match=r"2 free cells are unreachable from start \(0, 0\): "
                             r"\(0, 3\), \(1, 3\); pass skip_unreachable=True"):
        covplan.CoverageProblem(grid, (0, 0), (1, 1))
    problem = covplan.CoverageProblem(grid, (0, 0), (1, 1), skip_unreachable=True)
    assert problem.n_cells == 4 and problem.skipped == [(0, 3), (1, 3)]


def test_unreachable_goal() -> None:
    grid = covplan.Grid.from_ascii(".#.")
    with pytest.raises(InvalidProblemError, match=r"goal \(0, 2\) is unreachable from start"):
        covplan.CoverageProblem(grid, (0, 0), (0, 2), skip_unreachable=True)


PROBLEM = covplan.CoverageProblem(GRID, (0, 0), (0, 2))
GOOD = [(0, 0), (1, 0), (2, 0), (2, 1), (2, 2), (1, 2), (0, 2), (0, 1), (0, 2)]


def test_good_path_passes() -> None:
    covplan.validate_path(PROBLEM, GOOD)


@pytest.mark.parametrize(
    ("path", "message"),
    [
        ([], r"path must be a non-empty \(k, 2\) array"),
        ([[0, 0, 0]], r"path must be a non-empty \(k, 2\) array"),
        ([(0.0, 0.0), (0.0, 1.0)], r"path cells must be integers"),
        ([(0, 1)] + GOOD[1:], r"path must start at \(0, 0\), starts at \(0, 1\)"),
        (GOOD[:-1], r"path must end at \(0, 2\), ends at \(0, 1\)"),
        ([(0, 0), (-1, 0), (0, 0)] + GOOD[1:], r"path leaves the 3x3 grid at step 1: \(-1, 0\)"),
        ([(0, 0), (0, 1), (1, 1), (1, 2)] + GOOD[5:], r"path steps on an obstacle at step 2"),
        ([(0, 0), (2, 0)] + GOOD[3:], r"path jumps from \(0, 0\) to \(2, 0\) at step 1"),
        ([(0, 0), (0, 0)] + GOOD[1:], r"path jumps from \(0, 0\) to \(0, 0\) at step 1"),
        ([(0, 0), (0, 1), (0, 2)], r"path misses 5 cells: \(1, 0\), \(1, 2\)"),
    ],
)
def test_bad_paths(path: list, message: str) -> None:
    with pytest.raises(InvalidPathError, match=message):
        covplan.validate_path(PROBLEM, np.array(path))


def test_unknown_method() -> None:
    with pytest.raises(covplan.UnknownMethodError, match=r"method must be one of .* got 'magic'"):
        covplan.solve(PROBLEM, method="magic")


@pytest.mark.parametrize("limit", [0, -1.0, math.nan, "1"])
def test_bad_time_limit(limit: object) -> None:
    with pytest.raises(covplan.CovplanError, match=r"time_limit must be a positive number"):
        covplan.solve(PROBLEM, method="heuristic", time_limit=limit)  # type: ignore[arg-type]


def test_unknown_option() -> None:
    with pytest.raises(covplan.InvalidOptionError,
                       match=r"method 'exact' has no options \['colour'\]; it takes "
                             r"\['initial_path'\]"):
        covplan.solve(PROBLEM, method="exact", colour="red")
    with pytest.raises(covplan.InvalidOptionError, match=r"method 'auto' has no options "
                                                         r"\['window'\]; it takes none"):
        covplan.solve(PROBLEM, window=4)


@pytest.mark.parametrize("bound", [66, 71, 1000])
def test_exact_takes_no_bound_it_cannot_prove(bound: int) -> None:
    # issue 18: a caller's known_bound above the optimum (65) came back as an OPTIMAL 71; the
    # option is gone, so only bounds the method proves itself reach the result
    problem = covplan.load_instance("thesis-8x8A")
    with pytest.raises(covplan.InvalidOptionError, match=r"has no options \['known_bound'\]"):
        covplan.solve(problem, method="exact", known_bound=bound)
    result = covplan.solve(problem, method="exact")
    assert (result.cost, result.lower_bound, result.optimal) == (65, 65, True)


@pytest.mark.parametrize("method", ["auto", "exact", "genetic", "heuristic", "lns"])
def test_each_method_lists_its_options_with_defaults(method: str) -> None:
    options = covplan.method_options(method)
    # the defaults are accepted as given, and each option is a keyword of solve
    result = covplan.solve(covplan.load_instance("thesis-5x5"), method=method, seed=0,
                           **options)
    assert result.cost >= result.lower_bound
    assert isinstance(covplan.InvalidOptionError("x"), ValueError)


def test_option_lists() -> None:
    assert covplan.method_options("auto") == {}
    assert covplan.method_options("exact") == {"initial_path": None}
    assert covplan.method_options("lns") == {"window": 6, "max_window": 8, "wide_window": 20,
                                             "kicks": 50, "workers": None, "tours": True}
    assert covplan.method_options("genetic")["population"] == 50
    with pytest.raises(covplan.UnknownMethodError, match=r"got 'magic'"):
        covplan.method_options("magic")


def test_unknown_instance() -> None:
    with pytest.raises(covplan.CovplanError, match=r"name must be one of \[.*\], got 'nope'"):
        covplan.load_instance("nope")
