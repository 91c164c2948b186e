"""covplan's numba kernels, compiled once per install at the first import.

A time limit is a promise, and numba compiles a kernel on its first call: on a fresh install the
first ``solve(48x48, time_limit=3)`` took 6.4 s (10-13 s on a loaded 2-core machine), most of it
compiling. A fallback without kernels while they compile in a thread would keep the time limit
but not the walk that a seed and a work limit give (and the compiler holds the GIL), so the
kernels are compiled here instead, before any search starts: the first ``import covplan`` after an
install or a change of a kernel's source runs every method once on small grids, which compiles
the kernels into numba's on-disk cache (``cache=True``), and writes a stamp beside that cache.
Later imports find the stamp and load kernels lazily, as numba does. The coverage guide
(docs/guides/coverage.md, "Time limits, work limits and the first call") gives the cost.
"""

from __future__ import annotations

import hashlib
import logging
import platform
import sys
import time
from pathlib import Path

import numba
import numpy as np

log = logging.getLogger(__name__)

SOURCES = ("graph.py", "multigraph.py", "walks.py", "solvers/heuristic.py", "solvers/tour.py",
           "solvers/kopt.py", "solvers/genetic_ops.py")
"""The files that hold kernels, relative to the package: a change to one compiles again."""
STAMP = "covplan-kernels.stamp"


def ensure_compiled() -> None:
    """Compile every kernel unless the stamp says this install's cache holds them.

    Examples
    --------
    >>> ensure_compiled()  # the package's import did it: returns at once
    """
    if numba.config.DISABLE_JIT:  # type: ignore[attr-defined]  # set from the environment
        return
    path, stamp = _stamp_path(), _stamp()
    try:
        if path.read_text() == stamp:
            return
    except OSError:
        pass
    log.info("compiling covplan's numba kernels once for this install (a minute or more)")
    t0 = time.perf_counter()
    warm_up()
    log.info("compiled covplan's kernels in %.1f s", time.perf_counter() - t0)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(stamp)
    except OSError as error:  # a read-only install: the next import compiles or loads again
        log.warning("cannot write %s (%s): covplan's kernels are checked at each import", path,
                    error)


def warm_up() -> None:
    """Call every kernel with the types the methods use: each method once on small grids.

    Grids below ``covplan.solvers.lns.PARALLEL_CELLS`` cells start no thread, which an import
    must not (a thread that imports would wait for the import lock held here).
    """
    from covplan.generators import random_problem
    from covplan.replan import replan
    from covplan.solvers.kopt import load_kernels
    from covplan.solvers.registry import solve

    problem = random_problem(14, 14, 0.15, seed=1)  # above LNS_FIRST_CELLS: exact runs lns
    solve(problem, method="auto", time_limit=60.0, seed=0)
    for local_search in (False, True):
        solve(problem, method="genetic", time_limit=60.0, seed=0, iterations=1,
              stop_at_bound=False, population=4, local_search=local_search)
    visited = np.zeros(problem.grid.shape, dtype=bool)
    for strategy in ("fast", "thesis"):
        replan(problem, visited, problem.start, method=strategy, time_limit=60.0, seed=0,
               kicks=30)
    load_kernels()


def _stamp() -> str:
    """What the cache depends on: numba, Python, the machine and the kernels' sources."""
    root = Path(__file__).parent
    parts = [numba.__version__, sys.version, platform.machine()]
    for name in SOURCES:
        info = (root / name).stat()
        parts.append(f"{name}:{info.st_mtime_ns}:{info.st_size}")
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def _stamp_path() -> Path:
    """Beside numba's cache: ``NUMBA_CACHE_DIR`` where set, else the package's __pycache__."""
    base = numba.config.CACHE_DIR  # type: ignore[attr-defined]  # set from the environment
    return (Path(base) if base else Path(__file__).parent / "__pycache__") / STAMP
