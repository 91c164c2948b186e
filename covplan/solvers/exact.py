"""Method ``"exact"``: a proven optimum by integer programming over edge multiplicities (HiGHS).

Model (see :mod:`covplan.multigraph`): an integer ``x_e`` in {0, 1, 2} per grid edge and an integer
``z_v`` per cell with ``sum_{e at v} x_e = 2 z_v + p_v`` (``p_v`` = 1 at s and g when they differ),
``z_v`` bounded below by the forced visits of :func:`covplan.bounds.forced_visits`; minimise
``sum x_e``. Connectivity is imposed lazily: after each MIP solve every component S of the solution
gets the cut ``x(delta(S)) >= 2 - t_S mod 2`` (t_S = terminals in S), and the loop repeats until
the solution is connected, which is then optimal. The cuts of every 2-cell and 2x2-cell set are
added up front. Each round's disconnected solution, patched at no cost where unit squares allow
and joined by doubled paths otherwise, is a feasible walk, so the method is anytime: on the time
limit it returns the best walk with the MIP's dual bound.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from covplan.bounds import forced_visits, lower_bound
from covplan.errors import CovplanError
from covplan.graph import GridGraph
from covplan.multigraph import components, connect, euler_walk, multiplicity, patch
from covplan.problem import CoverageProblem
from covplan.solvers.heuristic import solve_heuristic
from covplan.solvers.registry import SolverOutput, register


@register("exact")
def solve_exact(problem: CoverageProblem, *, time_limit: float, rng: np.random.Generator,
                **options: Any) -> SolverOutput:
    """Prove the optimum, or return the best walk found and a proven bound on the time limit."""
    if options:
        raise CovplanError(f"method 'exact' takes no options, got {sorted(options)}")
    deadline = time.perf_counter() + time_limit
    graph, s, g = problem.graph, problem.start_index, problem.goal_index
    best = np.asarray(solve_heuristic(problem, time_limit=time_limit, rng=rng).path)
    bound = lower_bound(problem)
    history = [(0.0, len(best))]
    if len(best) == bound or len(graph.edges) == 0:
        return SolverOutput(path=best, lower_bound=bound, proven_optimal=True, history=history)
    model = _CoverModel(graph, s, g)
    model.warm_start(multiplicity(graph, best))
    rounds = 0
    while True:
        remaining = deadline - time.perf_counter()
        if remaining <= 0:
            return SolverOutput(path=best, lower_bound=bound, timed_out=True, history=history,
                                info={"rounds": rounds})
        x, dual, finished = model.solve(remaining)
        rounds += 1
        bound = max(bound, dual)
        if x is None:
            return SolverOutput(path=best, lower_bound=bound, timed_out=True, history=history,
                                info={"rounds": rounds})
        label = components(graph, x)
        joined = connect(graph, patch(graph, x), s) if label.max() > 0 else x
        if int(joined.sum()) + 1 < len(best):
            best = np.asarray(euler_walk(graph, joined, s))
            history.append((time.perf_counter() - deadline + time_limit, len(best)))
        if label.max() == 0 and finished:
            return SolverOutput(path=best, lower_bound=len(best), proven_optimal=True,
                                history=history, info={"rounds": rounds})
        if len(best) == bound:
            return SolverOutput(path=best, lower_bound=bound, proven_optimal=True,
                                history=history, info={"rounds": rounds})
        if not finished:
            return SolverOutput(path=best, lower_bound=bound, timed_out=True, history=history,
                                info={"rounds": rounds})
        model.add_cuts([np.flatnonzero(label == c) for c in range(int(label.max()) + 1)])


class _CoverModel:
    """The HiGHS model of the module docstring, kept between rounds of cuts."""

    def __init__(self, graph: GridGraph, start: int, goal: int) -> None:
        import highspy

        self.graph = graph
        self.terminals = np.zeros(graph.n, dtype=np.int64)
        self.terminals[start] += 1
        self.terminals[goal] += 1
        parity = self.terminals % 2
        m, n = len(graph.edges), graph.n
        with _quiet_stdout():  # highspy.Highs prints a banner on construction
            self.highs = highspy.Highs()
        h = self.highs
        h.setOptionValue("output_flag", False)
        h.setOptionValue("mip_rel_gap", 0.0)
        h.setOptionValue("mip_abs_gap", 1.0 - 1e-6)  # objective is integral
        h.setOptionValue("threads", 1)
        z_low = forced_visits(graph, start, goal) - (self.terminals + parity) // 2
        h.addVars(m + n, np.concatenate([np.zeros(m), z_low]).astype(float),
                  np.concatenate([np.full(m, 2.0), np.full(n, 4.0)]))
        h.changeColsCost(m, np.arange(m, dtype=np.int32), np.ones(m))
        h.changeColsIntegrality(m + n, np.arange(m + n, dtype=np.int32),
                                np.ones(m + n, dtype=np.uint8))
        self.m = m
        # degree rows: sum of x at v minus 2 z_v equals p_v
        rows: list[tuple[list[int], list[float], float, float]] = []
        for v in range(n):
            at_v = np.flatnonzero((graph.edges == v).any(axis=1)).tolist()
            rows.append((at_v + [m + v], [1.0] * len(at_v) + [-2.0], parity[v], parity[v]))
        self._add_rows(rows)
        self.add_cuts(_small_sets(graph))

    def warm_start(self, x: NDArray[np.int64]) -> None:
        degree = np.zeros(self.graph.n, dtype=np.int64)
        np.add.at(degree, self.graph.edges[:, 0], x)
        np.add.at(degree, self.graph.edges[:, 1], x)
        z = (degree - self.terminals % 2) // 2
        values = np.concatenate([x, z]).astype(float)
        self.highs.setSolution(len(values), np.arange(len(values), dtype=np.int32), values)

    def add_cuts(self, sets: list[NDArray[np.int64]]) -> None:
        """``x(delta(S)) >= 2 - t_S mod 2`` for each proper subset S of the cells."""
        inside = np.zeros(self.graph.n, dtype=bool)
        rows = []
        for cells in sets:
            if len(cells) in (0, self.graph.n):
                continue
            inside[:] = False
            inside[cells] = True
            cut = np.flatnonzero(inside[self.graph.edges[:, 0]] != inside[self.graph.edges[:, 1]])
            need = 2 - int(self.terminals[cells].sum()) % 2
            rows.append((cut.tolist(), [1.0] * len(cut), float(need), np.inf))
        self._add_rows(rows)

    def solve(self, time_limit: float) -> tuple[NDArray[np.int64] | None, int, bool]:
        """Solve; return the edge multiplicities (None if none found), the proven cost bound
        (edges + 1) and whether the MIP finished."""
        import highspy

        h = self.highs
        h.setOptionValue("time_limit", max(time_limit, 1e-3))
        h.run()
        status = h.getModelStatus()
        info = h.getInfo()
        finite = np.isfinite(info.mip_dual_bound)
        dual = int(np.ceil(info.mip_dual_bound - 1e-6)) + 1 if finite else 0
        if info.primal_solution_status == 0:
            return None, dual, False
        values = np.asarray(h.getSolution().col_value[: self.m])
        return np.rint(values).astype(np.int64), dual, status == highspy.HighsModelStatus.kOptimal

    def _add_rows(self, rows: list[tuple[list[int], list[float], float, float]]) -> None:
        if not rows:
            return
        starts = np.cumsum([0] + [len(r[0]) for r in rows[:-1]]).astype(np.int32)
        index = np.concatenate([np.asarray(r[0], dtype=np.int32) for r in rows])
        value = np.concatenate([np.asarray(r[1], dtype=float) for r in rows])
        self.highs.addRows(len(rows), np.array([r[2] for r in rows], dtype=float),
                           np.array([r[3] for r in rows], dtype=float), len(index), starts,
                           index, value)


def _small_sets(graph: GridGraph) -> list[NDArray[np.int64]]:
    """Every pair of adjacent cells and every 2x2 block of cells: cheap, often violated sets."""
    sets = [np.asarray(e) for e in graph.edges]
    north, east = graph.neighbor[:, 0], graph.neighbor[:, 1]
    for u in range(graph.n):
        a, b = north[u], east[u]
        if a >= 0 and b >= 0 and east[a] >= 0:
            sets.append(np.array([u, a, b, east[a]]))
    return sets


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence writes to file descriptor 1 (C code that bypasses sys.stdout)."""
    try:
        fd = os.dup(1)
    except OSError:  # no stdout to silence
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(fd, 1)
        os.close(fd)
