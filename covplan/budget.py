"""What a search may spend: a time limit, and optionally a work limit that does not depend on the
machine's load.

The wall clock makes a search stop at a point that depends on how busy the machine is, so the same
seed can give two walks. A work limit counts units that each step of a search charges, the same on
every run: HiGHS's simplex iterations (:data:`ITERATIONS_PER_UNIT` to a unit), its branch-and-bound
nodes (:data:`NODE_UNITS` each) and k-opt trials
(:func:`covplan.solvers.kopt.trial_units`). With a work limit, every
choice of a search (when to stop a window, how many trials, which thread's result comes first)
follows the units, not the clock, so a seed and a work limit give one walk; the time limit stays a
safety net, and when it fires first the status says so (``TIME_LIMIT``, not ``WORK_LIMIT``).

One unit is about a millisecond of this project's 2-core reference machine (see
docs/guides/coverage.md, "Time limits, work limits and the first call").
"""

from __future__ import annotations

import math
import time

import numpy as np

from covplan.errors import InvalidOptionError
from covplan.types import Status

ITERATIONS_PER_UNIT = 100  # simplex iterations
RUN_UNITS = 1  # one solve of a window's LP with its cuts and callback (the set-up dominates)
NODE_UNITS = 20  # a branch-and-bound node of the exact method's MIP (a few hundred cells)
DEFAULT_WORK_LIMIT = 5000
"""A work limit for a mission's plan: the thesis room and the ward at 0.5 m end far below it
(proven optima), the 48x48 benchmark grid uses it all (docs/guides/coverage.md)."""


class Budget:
    """The time and the work one search may spend; phases take a :meth:`part` of it.

    Parameters
    ----------
    time_limit : float
        Seconds from now.
    work_limit : int or None
        Units of work (None: the time limit alone).

    Examples
    --------
    >>> budget = Budget(10.0, work_limit=5)
    >>> budget.spend(5)
    >>> budget.exhausted(), budget.timed
    (True, False)
    """

    def __init__(self, time_limit: float, work_limit: int | None = None,
                 parent: Budget | None = None) -> None:
        self.deadline = time.perf_counter() + time_limit
        self.work_limit = work_limit
        self.used = 0
        self.parent = parent
        self.timed = False  # the clock stopped a step: the result may depend on the load

    @property
    def by_work(self) -> bool:
        """Whether a work limit decides (then nothing may follow the clock but the safety net)."""
        return self.work_limit is not None

    def seconds_left(self) -> float:
        return self.deadline - time.perf_counter()

    def work_left(self) -> int:
        """Units left (a large number without a work limit)."""
        return 2**62 if self.work_limit is None else max(0, self.work_limit - self.used)

    def spend(self, units: int) -> None:
        """Charge ``units`` here and to every budget this one is a part of."""
        self.used += int(units)
        if self.parent is not None:
            self.parent.spend(units)

    def spend_iterations(self, iterations: int) -> None:
        """Charge one solve of HiGHS and its simplex iterations."""
        self.spend(RUN_UNITS + math.ceil(iterations / ITERATIONS_PER_UNIT))

    def exhausted(self) -> bool:
        """Whether the time or the work is spent (the time noted in ``timed``)."""
        if time.perf_counter() >= self.deadline:
            self.timed_out()
            return True
        return self.work_limit is not None and self.used >= self.work_limit

    def timed_out(self) -> None:
        """Note that the clock stopped a step (here and in every budget this is a part of)."""
        self.timed = True
        if self.parent is not None:
            self.parent.timed_out()

    def part(self, share: float) -> Budget:
        """A budget for one phase: ``share`` of the time and of the work left, charged here too."""
        work = None if self.work_limit is None else int(share * self.work_left())
        return Budget(share * max(0.0, self.seconds_left()), work, parent=self)

    def stop_status(self) -> Status:
        """The status of a search that a limit stopped: TIME_LIMIT unless a work limit decided
        every step."""
        return Status.WORK_LIMIT if self.by_work and not self.timed else Status.TIME_LIMIT


def checked_work_limit(work_limit: object) -> int | None:
    """``work_limit`` if it is None or a positive integer, else :class:`InvalidOptionError`."""
    if work_limit is None:
        return None
    if (isinstance(work_limit, bool) or not isinstance(work_limit, (int, np.integer))
            or work_limit < 1):
        raise InvalidOptionError(f"work_limit must be a positive integer or None, got "
                                 f"{work_limit!r}")
    return int(work_limit)
