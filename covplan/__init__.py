"""covplan: coverage planning on a room's connectivity grid.

A walk from a fixed start to a fixed goal that visits every free waypoint of a 4-connected grid,
with the fewest waypoints (thesis section 4.2): an open TSP with fixed end points on the grid's
shortest-path metric. One front door, :func:`solve`, runs any registered method and returns a
:class:`CoverageResult` with a proven lower bound.

Examples
--------
>>> import covplan
>>> problem = covplan.load_instance("thesis-8x8A")
>>> result = covplan.solve(problem, method="exact")
>>> result.cost, result.lower_bound, result.optimal
(65, 65, True)
"""

import logging

from covplan import generators
from covplan.bounds import lower_bound
from covplan.budget import DEFAULT_WORK_LIMIT
from covplan.catalog import instance_info, instances, load_instance
from covplan.errors import (
    CovplanError,
    InvalidGridError,
    InvalidOptionError,
    InvalidPathError,
    InvalidProblemError,
    InvalidSeedError,
    UnknownMethodError,
)
from covplan.grid import Grid
from covplan.kernels import ensure_compiled
from covplan.problem import CoverageProblem, validate_path
from covplan.replan import Drive, ReplanResult, replan, simulate
from covplan.result import CoverageResult, PlanResult
from covplan.solvers import auto, exact, genetic, heuristic, lns  # noqa: F401 - importing registers the methods
from covplan.solvers.registry import method_options, methods, register, solve
from covplan.types import Status

logging.getLogger(__name__).addHandler(logging.NullHandler())
ensure_compiled()  # once per install, so that no time limit pays for numba (covplan.kernels)


def plot(result, ax=None, **kwargs):  # type: ignore[no-untyped-def]
    """Draw a result like the thesis's Figure 5.2; see :func:`covplan.plotting.plot_result`."""
    from covplan.plotting import plot_result

    return plot_result(result, ax=ax, **kwargs)


__all__ = [
    "DEFAULT_WORK_LIMIT", "CoverageProblem", "CoverageResult", "CovplanError", "Drive", "Grid",
    "InvalidGridError", "InvalidOptionError", "InvalidPathError", "InvalidProblemError",
    "InvalidSeedError",
    "PlanResult", "ReplanResult", "Status", "UnknownMethodError", "instance_info", "instances",
    "load_instance", "lower_bound", "generators", "method_options", "methods", "plot", "register",
    "replan", "simulate", "solve", "validate_path",
]
