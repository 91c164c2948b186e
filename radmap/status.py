"""How a radmap result ended: one status type for every result."""

from __future__ import annotations

import enum


class Status(str, enum.Enum):
    """The status of a radmap result; a ``str``, so ``verdict.status == "clean"`` holds.

    A verdict is one of ``CLEAN``, ``CONTAMINATED``, ``UNDETERMINED`` (see
    :func:`radmap.clearance`); a fit or a plan takes its optimiser's own word: ``CONVERGED`` or
    ``NOT_CONVERGED`` (L-BFGS-B's success flag, for :func:`radmap.locate_sources`; 2-opt's local
    optimum, for :func:`radmap.second_pass`), ``OPTIMAL`` or
    ``OPTIMAL_INACCURATE`` or ``ITERATION_LIMIT`` (the convex or linear solver's status, for
    :func:`radmap.fit_lattice` and :func:`radmap.plan_survey`).

    Examples
    --------
    >>> Status.CLEAN == "clean", str(Status.CLEAN), f"{Status.NOT_CONVERGED}"
    (True, 'clean', 'not_converged')
    """

    CLEAN = "clean"
    CONTAMINATED = "contaminated"
    UNDETERMINED = "undetermined"
    CONVERGED = "converged"
    NOT_CONVERGED = "not_converged"
    OPTIMAL = "optimal"
    OPTIMAL_INACCURATE = "optimal_inaccurate"
    ITERATION_LIMIT = "iteration_limit"

    # the value, not "Status.CLEAN", in messages, tables and f-strings on every Python version
    def __str__(self) -> str:
        return str(self.value)

    def __format__(self, spec: str) -> str:
        return format(str(self.value), spec)
