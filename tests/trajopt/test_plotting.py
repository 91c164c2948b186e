"""The trajectory plot draws the cells, the path coloured by speed, and the turns in place."""

from __future__ import annotations

import matplotlib
import numpy as np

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
