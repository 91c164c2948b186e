"""The grid model: conventions of DESIGN.md, thesis numbering, instances."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import covplan


def test_room_grid_matches_the_thesis_figure_3_3() -> None:
    grid = covplan.Grid.from_room(4.0, 4.0, 0.67, 0.67)
    assert grid.shape == (5, 5)
    xy = grid.to_world([(0, c) for c in range(5)])
    assert np.allclose(xy[:, 0], [0.67, 1.34, 2.01, 2.68, 3.35]) and np.allclose(xy[:, 1], 0.67)


def test_row_zero_is_the_bottom() -> None:
    grid = covplan.Grid.from_ascii("#.\n..", dx=2.0, dy=3.0, origin=(1.0, 1.0))
    assert not grid.free[1, 0] and grid.free[0, 0]
    assert grid.to_world([(1, 1)]).tolist() == [[3.0, 4.0]]


def test_length_with_unequal_spacing() -> None:
    problem = covplan.CoverageProblem(covplan.Grid(np.ones((2, 2), dtype=bool), dx=0.5, dy=2.0),
                                      (0, 0), (1, 0))
    result = covplan.solve(problem, method="exact")
    assert result.cost == 4 and result.length_m == 0.5 + 2.0 + 0.5


def test_thesis_numbers_follow_figure_5_8a() -> None:
    problem = covplan.load_instance("thesis-8x8C")
    grid = problem.grid
    # obstacles {50..53}, {34..37}, {47, 48, 49, 64} of the reconstruction
    blocked = sorted(grid.thesis_number(tuple(c)) for c in np.argwhere(~grid.free))
    assert blocked == [34, 35, 36, 37, 47, 48, 49, 50, 51, 52, 53, 64]


@settings(max_examples=50)
@given(st.integers(1, 9), st.integers(1, 9), st.data())
def test_thesis_numbering_round_trips(rows: int, cols: int, data: st.DataObject) -> None:
    grid = covplan.Grid(np.ones((rows, cols), dtype=bool))
    number = data.draw(st.integers(1, rows * cols))
    cell = grid.cell_of_thesis_number(number)
    assert grid.thesis_number(cell) == number


@settings(max_examples=50)
@given(arrays(bool, st.tuples(st.integers(1, 7), st.integers(1, 7))))
def test_ascii_round_trips(free: np.ndarray) -> None:
    if not free.any():
        free[0, 0] = True
    grid = covplan.Grid(free)
    assert covplan.Grid.from_ascii(grid.to_ascii()) == grid


spacings = st.floats(0.01, 10.0)
origins = st.tuples(st.floats(-100.0, 100.0), st.floats(-100.0, 100.0))


@settings(max_examples=100)
@given(st.integers(1, 40), st.integers(1, 40), spacings, spacings, origins, st.data())
def test_to_cell_inverts_to_world(rows: int, cols: int, dx: float, dy: float,
                                  origin: tuple[float, float], data: st.DataObject) -> None:
    grid = covplan.Grid(np.ones((rows, cols), dtype=bool), dx=dx, dy=dy, origin=origin)
    cells = np.array(data.draw(st.lists(st.tuples(st.integers(0, rows - 1),
                                                   st.integers(0, cols - 1)), max_size=20)),
                     dtype=np.int64).reshape(-1, 2)
    assert np.array_equal(grid.to_cell(grid.to_world(cells)), cells)
    # a point within a third of a spacing of a waypoint is that waypoint's, clipped or not
    jitter = np.array(data.draw(st.tuples(st.floats(-0.33, 0.33), st.floats(-0.33, 0.33))))
    moved = grid.to_world(cells) + jitter * (dx, dy)
    assert np.array_equal(grid.to_cell(moved, clip=False), cells)


def test_to_cell_outside_the_grid_clips_or_says_where() -> None:
    grid = covplan.Grid(np.ones((2, 3), dtype=bool), dx=0.5, dy=1.0, origin=(1.0, 1.0))
    far = [(-4.0, 1.0), (1.5, 9.0), (100.0, -100.0)]
    assert grid.to_cell(far).tolist() == [[0, 0], [1, 1], [0, 2]]
    raw = grid.to_cell(far, clip=False)
    assert raw.tolist() == [[0, -10], [8, 1], [-101, 198]]
    assert not any(grid.contains((int(r), int(c))) for r, c in raw)
    assert grid.to_cell((1.5, 2.0)).tolist() == [[1, 1]]  # one point as (x, y)
    with pytest.raises(covplan.InvalidGridError, match="xy must be finite"):
        grid.to_cell([(np.nan, 1.0)])
    with pytest.raises(covplan.InvalidGridError, match=r"xy must be .* shape \(k, 2\)"):
        grid.to_cell([(1.0, 2.0, 3.0)])


def test_shipped_instances() -> None:
    assert covplan.instances() == ["thesis-5x5", "thesis-8x8A", "thesis-8x8B", "thesis-8x8C"]
    for name in covplan.instances():
        info = covplan.instance_info(name)
        assert covplan.load_instance(name).n_cells == info["free_cells"]


def test_methods_registered() -> None:
    assert {"heuristic", "exact"} <= set(covplan.methods())


def test_plot_draws_the_walk() -> None:
    import matplotlib

    matplotlib.use("Agg")
    result = covplan.solve(covplan.load_instance("thesis-8x8C"), method="exact")
    ax = covplan.plot(result)
    walk_line = ax.get_lines()[0]
    assert len(walk_line.get_xdata()) == result.cost
    assert "optimal" in ax.get_title()


def test_from_room_refuses_a_huge_grid_before_allocating_it() -> None:
    from covplan.grid import MAX_ROOM_CELLS

    with pytest.raises(covplan.InvalidGridError, match="needs 99999999 x 99999999 waypoints, "
                       f"more than MAX_ROOM_CELLS = {MAX_ROOM_CELLS}"):
        covplan.Grid.from_room(1e6, 1e6, 0.01, 0.01)
    assert covplan.Grid.from_room(30.0, 30.0, 0.01, 0.01).shape == (2999, 2999)  # 9 M: allowed


def test_plot_legend_is_whole_in_a_plain_savefig(tmp_path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for name in ("thesis-5x5", "thesis-8x8C"):
        ax = covplan.plot(covplan.solve(covplan.load_instance(name), method="heuristic"))
        ax.figure.savefig(tmp_path / f"{name}.png")  # no bbox_inches="tight"
        box, page = ax.get_legend().get_window_extent(), ax.figure.bbox
        assert page.x0 <= box.x0 and box.x1 <= page.x1 and page.y0 <= box.y0 and box.y1 <= page.y1
        plt.close(ax.figure)


def test_import_covplan_brings_generators_and_instances_is_the_function() -> None:
    import subprocess
    import sys

    code = ("import covplan; p = covplan.generators.random_problem(5, 5, seed=0); "
            "print(callable(covplan.instances), covplan.instances()[0])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True", "thesis-5x5"]
