"""Plot a trajectory over its grid, coloured by speed (matplotlib, imported lazily)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from trajopt.corridor import GridLike
from trajopt.errors import TrajoptError
from trajopt.trajectory import Trajectory


def plot_trajectory(
    trajectory: Trajectory,
    grid: GridLike | None = None,
    waypoints: ArrayLike | None = None,
    ax: Any = None,
    rate_hz: float = 20.0,
    title: str | None = None,
) -> Any:
    """Draw the cells (blocked ones dark), the waypoints and the trajectory, coloured by speed.

    The start is marked with a green triangle, the end with a red square, turns in place with
    circles; ``title`` defaults to the duration and length driven. A figure made here uses
    matplotlib's constrained layout, so a plain ``savefig`` keeps the legend and colour bar whole.
    Returns the matplotlib Axes.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> traj = Trajectory([0, 1], [0, 0.1], [0, 0], [0, 0], [0.1, 0.1], [0, 0])
    >>> ax = plot_trajectory(traj)
    >>> len(ax.collections) >= 1, ax.get_title()
    (True, 'trajectory: 1.0 s, 0.10 m')
    """
    try:
        import matplotlib.pyplot as plt
        from matplotlib.collections import LineCollection
        from matplotlib.patches import Rectangle
    except ImportError as error:
        raise TrajoptError("plot_trajectory needs matplotlib: pip install 'radscan[plot]'"
                           ) from error

    if ax is None:
        _, ax = plt.subplots(figsize=(6.5, 6), layout="constrained")
    if grid is not None:
        free = np.asarray(grid.free, dtype=bool)
        x0, y0 = (float(v) for v in grid.origin)
        for (row, col), is_free in np.ndenumerate(free):
            ax.add_patch(Rectangle(
                (x0 + (col - 0.5) * grid.dx, y0 + (row - 0.5) * grid.dy), grid.dx, grid.dy,
                facecolor="white" if is_free else "0.3", edgecolor="0.8", linewidth=0.5))
    s = trajectory.sample(rate_hz)
    segments = np.stack([np.column_stack([s.x[:-1], s.y[:-1]]),
                         np.column_stack([s.x[1:], s.y[1:]])], axis=1)
    lines = LineCollection(list(segments), cmap="viridis", linewidth=2.0)
    lines.set_array(np.abs(s.v[:-1]))
    ax.add_collection(lines)
    ax.figure.colorbar(lines, ax=ax, label="speed |v| (m/s)", shrink=0.8)
    if waypoints is not None:
        wp = np.asarray(waypoints, dtype=float)
        ax.plot(wp[:, 0], wp[:, 1], "k.", markersize=4, label="waypoints")
    if trajectory.spins:
        ax.plot([sp.x for sp in trajectory.spins], [sp.y for sp in trajectory.spins], "o",
                markerfacecolor="none", markeredgecolor="red", label="turn in place")
    ax.plot(s.x[:1], s.y[:1], "^", color="tab:green", markersize=10, label="start", zorder=4)
    ax.plot(s.x[-1:], s.y[-1:], "s", color="tab:red", markersize=9, label="end", zorder=4)
    length = float(trajectory.arc_length(trajectory.duration))
    ax.set_title(title if title is not None
                 else f"trajectory: {trajectory.duration:.1f} s, {length:.2f} m")
    ax.legend(loc="best", fontsize=8)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return ax
