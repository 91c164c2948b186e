"""The trajectory plot draws the cells, the path coloured by speed, and the turns in place."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import trajopt  # noqa: E402
from trajopt.plotting import plot_trajectory  # noqa: E402


def test_plot_colours_by_speed_and_marks_spins(room_8x8):
    grid, tour = room_8x8
    traj = trajopt.time_parametrize(trajopt.thesis_spline(tour).path())
    ax = plot_trajectory(traj, grid=grid, waypoints=tour)
    lines = ax.collections[0]
    speeds = np.asarray(lines.get_array())
    assert speeds.max() <= trajopt.WHEEL_SPEED_MAX_MPS + 1e-9 and speeds.min() >= 0
    assert len(ax.patches) == grid.free.size
    labels = [line.get_label() for line in ax.lines]
    assert "turn in place" in labels and "waypoints" in labels
    matplotlib.pyplot.close(ax.figure)


def test_plot_has_a_title_start_and_end_and_keeps_its_legend_when_saved(room_8x8, tmp_path):
    grid, tour = room_8x8
    traj = trajopt.time_parametrize(trajopt.thesis_spline(tour).path())
    ax = plot_trajectory(traj, grid=grid, waypoints=tour)
    driven = float(traj.arc_length(traj.duration))
    assert ax.get_title() == f"trajectory: {traj.duration:.1f} s, {driven:.2f} m"
    marks = {line.get_label(): line for line in ax.lines}
    end = traj(traj.duration)
    assert marks["start"].get_xydata().tolist() == [[float(traj(0.0).x), float(traj(0.0).y)]]
    assert np.allclose(marks["end"].get_xydata(), [[end.x, end.y]])
    assert plot_trajectory(traj, title="mine").get_title() == "mine"
    _assert_saved_whole(ax.figure, ax.get_legend(), tmp_path)
    matplotlib.pyplot.close("all")


def _assert_saved_whole(fig, legend, tmp_path) -> None:
    fig.savefig(tmp_path / "plot.png")  # a plain savefig: no bbox_inches="tight"
    box, page = legend.get_window_extent(), fig.bbox
    assert page.x0 <= box.x0 and box.x1 <= page.x1 and page.y0 <= box.y0 and box.y1 <= page.y1


def test_plot_without_matplotlib_says_what_to_install(monkeypatch) -> None:
    import sys

    traj = trajopt.Trajectory([0, 1], [0, 0.1], [0, 0], [0, 0], [0.1, 0.1], [0, 0])
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)  # import fails as if absent
    with pytest.raises(trajopt.TrajoptError, match=r"needs matplotlib: pip install"):
        plot_trajectory(traj)
