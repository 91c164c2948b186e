"""The registry of solver methods and the one front door, :func:`solve`."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from covplan.bounds import lower_bound
from covplan.errors import CovplanError, UnknownMethodError
from covplan.problem import CoverageProblem, CoverageResult, Status, validate_path
from covplan.seeds import generator

log = logging.getLogger(__name__)

Seed = int | np.random.Generator | None


@dataclass
class SolverOutput:
    """What a registered solver hands back to :func:`solve`.

    ``path`` is a list or array of cell indices (``problem.graph`` numbering) from start to goal;
    ``lower_bound`` is the solver's own proven bound (``solve`` takes the larger of it and
    :func:`covplan.lower_bound`); ``timed_out`` says the time limit stopped the search.
    """

    path: NDArray[np.int64] | list[int]
    lower_bound: int = 0
    proven_optimal: bool = False
    timed_out: bool = False
    history: list[tuple[float, int]] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)


Solver = Callable[..., SolverOutput]
_REGISTRY: dict[str, Solver] = {}


def register(name: str) -> Callable[[Solver], Solver]:
    """Decorator: make ``fn(problem, *, time_limit, rng, **options)`` a method ``name``."""

    def add(fn: Solver) -> Solver:
        if name in _REGISTRY:
            raise CovplanError(f"method {name!r} is already registered")
        _REGISTRY[name] = fn
        return fn

    return add


def methods() -> list[str]:
    """Names of the registered methods.

    Examples
    --------
    >>> import covplan
    >>> {"heuristic", "exact"} <= set(covplan.methods())
    True
    """
    return sorted(_REGISTRY)


def solve(problem: CoverageProblem, method: str = "auto", time_limit: float = 10.0,
          seed: Seed = None, **options: Any) -> CoverageResult:
    """Plan a cover walk of ``problem`` with a registered method.

    Parameters
    ----------
    problem : CoverageProblem
    method : str
        One of :func:`methods`: ``"auto"`` (the default: proven optimum where it fits in the
        time limit, else the best near-optimal walk with a proven bound), ``"exact"``,
        ``"lns"`` (large grids), ``"heuristic"`` and ``"genetic"`` (the thesis algorithms).
    time_limit : float
        Seconds; anytime methods return their best walk when it runs out (status TIME_LIMIT).
    seed : int, numpy Generator or None
        Randomness of stochastic methods; the same seed gives the same walk.
    **options
        Method-specific options.

    Returns
    -------
    CoverageResult
        Always a validated walk, with a proven lower bound.

    Examples
    --------
    >>> import covplan
    >>> r = covplan.solve(covplan.load_instance("thesis-8x8A"), method="exact")
    >>> r.cost, r.optimal
    (65, True)
    """
    if method not in _REGISTRY:
        raise UnknownMethodError(f"method must be one of {methods()}, got {method!r}")
    if not (isinstance(time_limit, (int, float)) and time_limit > 0 and not math.isnan(time_limit)):
        raise CovplanError(f"time_limit must be a positive number of seconds, got {time_limit!r}")
    rng = generator(seed)
    t0 = time.perf_counter()
    out = _REGISTRY[method](problem, time_limit=float(time_limit), rng=rng, **options)
    runtime = time.perf_counter() - t0
    path = problem.graph.cells[np.asarray(out.path, dtype=np.int64)]
    validate_path(problem, path)
    bound = max(int(out.lower_bound), lower_bound(problem))
    if bound > len(path):
        raise CovplanError(f"method {method!r} claims bound {bound} above its cost {len(path)}")
    optimal = bound == len(path)
    status = Status.OPTIMAL if optimal else Status.TIME_LIMIT if out.timed_out else Status.FEASIBLE
    log.debug("%s: cost %d bound %d in %.4f s", method, len(path), bound, runtime)
    return CoverageResult(problem=problem, path=path, lower_bound=bound, optimal=optimal,
                          status=status, runtime_s=runtime, method=method, history=out.history,
                          info=out.info)
