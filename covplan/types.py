"""Types that every layer of covplan shares: a cell, a seed, how a search ended."""

from __future__ import annotations

import enum

import numpy as np

Cell = tuple[int, int]
"""A grid cell as (row, col); row 0 is the bottom row."""

Seed = int | np.random.Generator | None
"""What every stochastic function takes; turned into a Generator once, at the API boundary."""


class Status(enum.Enum):
    """How a solver ended."""

    OPTIMAL = "optimal"        # cost proven equal to the lower bound
    FEASIBLE = "feasible"      # a valid walk, optimality not proven, the method ran to its end
    TIME_LIMIT = "time_limit"  # a valid walk, the time limit stopped the method
    WORK_LIMIT = "work_limit"  # a valid walk, the work limit stopped the method (reproducible)
