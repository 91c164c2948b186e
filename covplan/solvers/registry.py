"""The registry of solver methods, their parameters, and the one front door, :func:`solve`.

A method is a function ``fn(problem, params, *, budget, rng) -> SolverOutput`` registered
with a frozen dataclass of its parameters (PyVRP's ``SolveParams`` is the model): ``solve`` builds
the parameters from its keyword options once, so a bad option fails there with
:class:`covplan.InvalidOptionError` naming it, before any search starts. ``budget`` is a
:class:`covplan.budget.Budget`: the time limit and the optional work limit.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from covplan.bounds import lower_bound
from covplan.budget import Budget, checked_work_limit
from covplan.errors import CovplanError, InvalidOptionError, UnknownMethodError
from covplan.problem import CoverageProblem, validate_path
from covplan.result import CoverageResult
from covplan.seeds import generator
from covplan.types import Seed, Status

log = logging.getLogger(__name__)


@dataclass
class SolverOutput:
    """What a registered solver hands back to :func:`solve`.

    ``path`` is a list or array of cell indices (``problem.graph`` numbering) from start to goal;
    ``lower_bound`` is the solver's own proven bound (``solve`` takes the larger of it and
    :func:`covplan.lower_bound`); ``stopped`` says a limit of the budget stopped the search
    (which one, the budget knows).
    """

    path: NDArray[np.int64] | list[int]
    lower_bound: int = 0
    stopped: bool = False
    history: list[tuple[float, int]] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class NoParams:
    """The parameters of a method that takes no options."""


Solver = Callable[..., SolverOutput]


@dataclass(frozen=True)
class _Method:
    solver: Solver
    params: type


_REGISTRY: dict[str, _Method] = {}


def register(name: str, params: type = NoParams) -> Callable[[Solver], Solver]:
    """Decorator: make ``fn(problem, params, *, budget, rng)`` the method ``name``, whose
    options are the fields of the frozen dataclass ``params`` (checked in its ``__post_init__``).
    """
    if not dataclasses.is_dataclass(params):
        raise CovplanError(f"params of method {name!r} must be a dataclass, got {params!r}")

    def add(fn: Solver) -> Solver:
        if name in _REGISTRY:
            raise CovplanError(f"method {name!r} is already registered")
        _REGISTRY[name] = _Method(fn, params)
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


def method_options(method: str) -> dict[str, Any]:
    """The options of ``method`` (keyword arguments of :func:`solve`) with their defaults.

    Examples
    --------
    >>> import covplan
    >>> covplan.method_options("genetic")["population"]
    50
    >>> covplan.method_options("auto")
    {}
    """
    spec = _spec(method)
    return {f.name: f.default for f in dataclasses.fields(spec.params)}


def solve(problem: CoverageProblem, method: str = "auto", time_limit: float = 10.0,
          seed: Seed = None, work_limit: int | None = None, **options: Any) -> CoverageResult:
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
        With a work limit it is only a safety net.
    seed : int, numpy Generator or None
        Randomness of stochastic methods; the same seed gives the same walk.
    work_limit : int or None
        Units of work (:mod:`covplan.budget`; about a millisecond each on the reference
        machine, :data:`covplan.DEFAULT_WORK_LIMIT` for a mission): the search stops when they
        are spent (status WORK_LIMIT), and every choice it makes follows the units, not the
        clock, so a seed and a work limit give the same walk whatever the machine's load, unless
        the time limit fires first (status TIME_LIMIT). None: the time limit alone decides.
    **options
        Method-specific options: the fields of the method's parameters, listed with their
        defaults by :func:`method_options`.

    Returns
    -------
    CoverageResult
        Always a validated walk, with a proven lower bound.

    Raises
    ------
    UnknownMethodError, InvalidOptionError
        An unregistered method; an unknown option or a bad value.

    Examples
    --------
    >>> import covplan
    >>> r = covplan.solve(covplan.load_instance("thesis-8x8A"), method="exact")
    >>> r.cost, r.optimal
    (65, True)
    >>> p = covplan.generators.random_problem(30, 30, 0.15, seed=0)
    >>> a, b = (covplan.solve(p, time_limit=60, work_limit=200, seed=1) for _ in range(2))
    >>> a.status, bool((a.path == b.path).all())
    (<Status.WORK_LIMIT: 'work_limit'>, True)
    """
    spec = _spec(method)
    if not (isinstance(time_limit, (int, float)) and time_limit > 0 and not math.isnan(time_limit)):
        raise CovplanError(f"time_limit must be a positive number of seconds, got {time_limit!r}")
    t0 = time.perf_counter()
    budget = Budget(float(time_limit), checked_work_limit(work_limit))
    params = _params(method, spec.params, options)
    rng = generator(seed)
    out = spec.solver(problem, params, budget=budget, rng=rng)
    runtime = time.perf_counter() - t0
    path = problem.graph.cells[np.asarray(out.path, dtype=np.int64)]
    validate_path(problem, path)
    bound = max(int(out.lower_bound), lower_bound(problem))
    if bound > len(path):
        raise CovplanError(f"method {method!r} claims bound {bound} above its cost {len(path)}")
    status = (Status.OPTIMAL if bound == len(path) else
              budget.stop_status() if out.stopped or (budget.by_work and budget.timed)
              else Status.FEASIBLE)
    log.debug("%s: cost %d bound %d in %.4f s, %d work units", method, len(path), bound, runtime,
              budget.used)
    return CoverageResult(problem=problem, path=path, lower_bound=bound, status=status,
                          runtime_s=runtime, method=method, history=out.history,
                          info={**out.info, "work": budget.used})


def _spec(method: str) -> _Method:
    if method not in _REGISTRY:
        raise UnknownMethodError(f"method must be one of {methods()}, got {method!r}")
    return _REGISTRY[method]


def _params(method: str, params: type, options: dict[str, Any]) -> Any:
    known = [f.name for f in dataclasses.fields(params)]
    unknown = sorted(set(options) - set(known))
    if unknown:
        takes = f"it takes {sorted(known)}" if known else "it takes none"
        raise InvalidOptionError(f"method {method!r} has no options {unknown}; {takes}")
    return params(**options)


# --- checks for the __post_init__ of parameter classes ------------------------------------------

def check_int(name: str, value: Any, least: int, none_ok: bool = False) -> None:
    """Raise :class:`InvalidOptionError` unless ``value`` is an integer >= ``least`` (or None
    where ``none_ok``)."""
    if none_ok and value is None:
        return
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
        raise InvalidOptionError(f"{name} must be an integer >= {least}"
                                 f"{' or None' if none_ok else ''}, got {value!r}")


def check_fraction(name: str, value: Any) -> None:
    """Raise :class:`InvalidOptionError` unless ``value`` is a number in [0, 1]."""
    if (isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value)
            or not 0.0 <= value <= 1.0):
        raise InvalidOptionError(f"{name} must lie in [0, 1], got {value!r}")


def check_bool(name: str, value: Any) -> None:
    """Raise :class:`InvalidOptionError` unless ``value`` is True or False."""
    if not isinstance(value, bool):
        raise InvalidOptionError(f"{name} must be True or False, got {value!r}")
