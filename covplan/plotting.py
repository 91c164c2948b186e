"""Figures of plans, in the manner of the thesis's Figure 5.2 (matplotlib, optional)."""

from __future__ import annotations

from typing import Any

import numpy as np

from covplan.errors import CovplanError
from covplan.result import PlanResult


def plot_result(result: PlanResult, ax: Any = None, annotate: bool = True) -> Any:
    """Draw the grid, its obstacles, start and goal, and the walk with its visit order.

    Cells visited more than once are ringed in red; with ``annotate`` each cell shows the step
    numbers at which the walk passes it. Coordinates are world metres. The legend sits beside the
    grid; a figure made here uses matplotlib's constrained layout so that a plain ``savefig``
    keeps it whole. Returns the matplotlib Axes.

    Examples
    --------
    >>> import covplan
    >>> ax = covplan.plot(covplan.solve(covplan.load_instance("thesis-8x8C")))  # doctest: +SKIP
    """
    try:
        import matplotlib.pyplot as plt
    except ImportError as error:  # pragma: no cover - matplotlib ships with the dev extra
        raise CovplanError("plot needs matplotlib: pip install 'radscan[plot]'") from error
    problem = result.problem
    grid = problem.grid
    if ax is None:
        _, ax = plt.subplots(figsize=(2.5 + 0.7 * grid.shape[1], 1.0 + 0.7 * grid.shape[0]),
                             layout="constrained")
    every = np.argwhere(np.ones(grid.shape, dtype=bool))
    xy = grid.to_world(every)
    blocked = ~grid.free[every[:, 0], every[:, 1]]
    ax.scatter(xy[~blocked, 0], xy[~blocked, 1], s=30, c="0.75", zorder=1)
    ax.scatter(xy[blocked, 0], xy[blocked, 1], s=400, marker="s", c="0.2", zorder=1,
               label="obstacle")
    walk = grid.to_world(result.path)
    ax.plot(walk[:, 0], walk[:, 1], "-", c="tab:blue", lw=2, zorder=2, label="walk")
    cells, counts = np.unique(result.path, axis=0, return_counts=True)
    again = grid.to_world(cells[counts > 1])
    ax.scatter(again[:, 0], again[:, 1], s=220, facecolors="none", edgecolors="tab:red", lw=2,
               zorder=3, label="revisited")
    for name, cell, colour in (("start", problem.start, "tab:green"),
                               ("goal", problem.goal, "tab:orange")):
        x, y = grid.to_world([cell])[0]
        ax.scatter([x], [y], s=160, c=colour, zorder=4, label=name)
    if annotate:
        steps: dict[tuple[int, int], list[str]] = {}
        for k, (r, c) in enumerate(result.path.tolist(), start=1):
            steps.setdefault((r, c), []).append(str(k))
        for (r, c), ks in steps.items():
            x, y = grid.to_world([(r, c)])[0]
            ax.annotate(",".join(ks), (x, y), textcoords="offset points", xytext=(4, 4),
                        fontsize=7, zorder=5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{result.method}: cost {result.cost}, bound {result.lower_bound}"
                 + (" (optimal)" if result.optimal else ""))
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    return ax
