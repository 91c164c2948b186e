"""The integer program over edge multiplicities and its cuts, shared by the LP bound, the exact
method and the large-grid windows (HiGHS).

An integer ``x_e`` in {0, 1, 2} per edge of a (sub)graph and an integer ``z_v`` per cell with
``sum_{e at v} x_e = 2 z_v + parity_v`` and ``sum_{e at v} x_e >= min_degree_v``; minimise
``sum x_e``. Connectivity enters as cuts ``x(delta(S)) >= need_S`` that callers add, for sets S
given as rows of a sparse 0/1 membership matrix (see :mod:`covplan.multigraph` for why a connected
solution is a cover walk).
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from covplan.budget import ITERATIONS_PER_UNIT, NODE_UNITS, RUN_UNITS, Budget
from covplan.graph import GridGraph
from covplan.multigraph import components

SUPPORT_EPS = 1e-6
MIP_TIME_SHARE = 0.8


class CoverMIP:
    """The model, kept between rounds of cuts.

    Parameters
    ----------
    graph : GridGraph
    parity : int array (n,)
        Required degree parity of each cell.
    min_degree : int array (n,)
        Lower bound on each cell's degree.
    integer : bool
        False drops integrality: the linear relaxation, whose optimum is a lower bound.
    presolve : bool
        HiGHS presolve; on tiny models (the large-grid windows) it costs more than it saves.
    """

    def __init__(self, graph: GridGraph, parity: NDArray[np.int64],
                 min_degree: NDArray[np.int64], integer: bool = True,
                 presolve: bool = True) -> None:
        import highspy

        self.graph = graph
        self.parity = parity
        m, n = len(graph.edges), graph.n
        self.m = m
        with _quiet_stdout():  # highspy.Highs prints a banner on construction
            self.highs = highspy.Highs()
        h = self.highs
        h.setOptionValue("output_flag", False)
        h.setOptionValue("mip_rel_gap", 0.0)
        # Each step changes colour on the grid, so the sum over one colour's cells of their
        # degrees, which is sum x, has one parity for all solutions: a gap below 2 is closed.
        h.setOptionValue("mip_abs_gap", 2.0 - 1e-6)
        h.setOptionValue("threads", 1)
        if not presolve:
            h.setOptionValue("presolve", "off")
        z_low = np.maximum(0, (min_degree - parity + 1) // 2)
        self.lower = np.concatenate([np.zeros(m), z_low]).astype(float)
        self.upper = np.concatenate([np.full(m, 2.0), z_low + 4.0])
        h.addVars(m + n, self.lower, self.upper)
        h.changeColsCost(m, np.arange(m, dtype=np.int32), np.ones(m))
        if integer:
            h.changeColsIntegrality(m + n, np.arange(m + n, dtype=np.int32),
                                    np.ones(m + n, dtype=np.uint8))
        self.incidence = graph.incidence()
        cells = np.arange(n)
        self._add_rows(np.concatenate([graph.edges.T.ravel(), cells]),
                       np.concatenate([np.tile(np.arange(m), 2), m + cells]),
                       np.concatenate([np.ones(2 * m), np.full(n, -2.0)]),
                       parity.astype(float), parity.astype(float))

    def warm_start(self, x: NDArray[np.int64]) -> None:
        """Offer the multiplicities ``x`` (feasible for the model) as a starting incumbent."""
        z = (self.graph.degree(x) - self.parity) // 2
        values = np.concatenate([x, z]).astype(float)
        self.highs.setSolution(len(values), np.arange(len(values), dtype=np.int32), values)

    def add_cuts(self, membership: Any, need: NDArray[np.int64]) -> None:
        """Rows ``x(delta(S)) >= need_S`` for the sets S of ``membership`` (sets x cells)."""
        cut = (membership.tocsr() @ self.incidence).tocoo()
        inside = cut.data == 2  # both ends in S
        self._add_cut_rows(cut.row[~inside], cut.col[~inside], need)

    def add_component_cuts(self, label: NDArray[np.int64], need: NDArray[np.int64]) -> None:
        """Rows ``x(delta(C)) >= need_C`` for the components C of a partition of the cells,
        given as a label per cell (the same cuts as :meth:`add_cuts`, without sparse algebra:
        the large-grid windows add them at every node of their search)."""
        u, v = self.graph.edges.T
        crossing = np.flatnonzero(label[u] != label[v])
        self._add_cut_rows(np.concatenate([label[u[crossing]], label[v[crossing]]]),
                           np.tile(crossing, 2), need)

    def _add_cut_rows(self, rows: NDArray[np.int64], cols: NDArray[np.int64],
                      need: NDArray[np.int64]) -> None:
        keep = need[rows] > 0
        rows, cols = rows[keep], cols[keep]
        used, rows = np.unique(rows, return_inverse=True)
        if len(used):
            self._add_rows(rows, cols, np.ones(len(rows)), need[used].astype(float),
                           np.full(len(used), np.inf))

    def set_integer(self, integer: bool) -> None:
        """Switch between the integer program and its linear relaxation."""
        count = self.m + self.graph.n
        self.highs.changeColsIntegrality(count, np.arange(count, dtype=np.int32),
                                         np.full(count, int(integer), dtype=np.uint8))

    def separate_support_cuts(self, terminals: NDArray[np.int64],
                              budget: Budget) -> tuple[float, NDArray[np.float64] | None]:
        """Solve the relaxation in rounds, each adding the cut of every component of the
        fractional support, until the support is connected or the budget is spent. Returns the
        best proven bound on ``sum x`` (0 if no round finished) and the last fractional
        solution."""
        self.set_integer(False)
        bound, last = 0.0, None
        while not budget.exhausted():
            x, objective = self.solve_relaxation(budget)
            if x is None:
                break
            bound, last = max(bound, objective), x
            label = components(self.graph, (x > SUPPORT_EPS).astype(np.int64))
            if label.max() == 0:
                break
            self.add_component_cuts(label, component_need(label, terminals))
        self.set_integer(True)
        return bound, last

    def solve_relaxation(self, budget: Budget) -> tuple[NDArray[np.float64] | None, float]:
        """Solve the linear relaxation (built with ``integer=False`` or switched off with
        :meth:`set_integer`) within the budget's time, charging its simplex iterations; return
        the fractional multiplicities (None unless solved) and the proven bound on ``sum x``
        (the dual objective when solved, else 0)."""
        import highspy

        h = self.highs
        _limit_time(h, budget.seconds_left())
        h.run()
        budget.spend_iterations(h.getInfo().simplex_iteration_count)
        if h.getModelStatus() == highspy.HighsModelStatus.kTimeLimit:
            budget.timed_out()
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            return None, 0.0
        values = np.asarray(h.getSolution().col_value[: self.m])
        return values, float(h.getInfo().objective_function_value)

    def dive(self, target: float, deadline: float,
             separate: Callable[[NDArray[np.float64]], bool],
             max_units: int | None = None) -> tuple[NDArray[np.int64] | None, int]:
        """Depth-first branch and bound on the relaxation (``integer=False``) for an integer
        solution of cost at most ``target``: its multiplicities, or None when there is none or
        time ran out or its simplex iterations reached ``max_units`` work units
        (:mod:`covplan.budget`); and the units it used. ``separate`` gets each node's solution
        and adds cuts (returning True; the node is solved again) where its support is not
        connected.

        On the large-grid windows (30-700 edges) this finds or rules out an improvement
        several times faster than HiGHS's MIP search, whose set-up dominates there: a few
        warm-started dual simplex solves (0.4 ms each over a 3 s run at 48x48, 1.5 ms on the
        20x20 windows) instead of 5-20 ms per MIP call on the small windows.
        """
        import highspy

        h = self.highs
        count = self.m + self.graph.n
        stack: list[list[tuple[int, float, float]]] = [[]]
        touched = np.zeros(0, dtype=np.int64)
        runs = iterations = 0

        def units() -> int:
            return runs * RUN_UNITS + math.ceil(iterations / ITERATIONS_PER_UNIT)

        while stack:
            changes = stack.pop()
            low, high = self.lower.copy(), self.upper.copy()
            for j, a, b in changes:
                low[j], high[j] = a, b
            # undo the bounds of the last node, set this node's
            touched = np.union1d(touched, [j for j, _, _ in changes]).astype(np.int64)
            h.changeColsBounds(len(touched), touched.astype(np.int32), low[touched],
                               high[touched])
            while True:
                remaining = deadline - time.perf_counter()
                if remaining <= 0 or (max_units is not None and units() >= max_units):
                    return None, units()
                _limit_time(h, remaining)
                h.run()
                runs += 1
                iterations += h.getInfo().simplex_iteration_count
                if (h.getModelStatus() != highspy.HighsModelStatus.kOptimal
                        or h.getInfo().objective_function_value > target + 1e-6):
                    break
                values = np.asarray(h.getSolution().col_value[:count])
                if separate(values[: self.m]):
                    continue
                gap = np.abs(values - np.rint(values))
                # Branch on a cell's parity variable first: the edges then mostly fall into
                # place (the 48x48 benchmark grid's first descent took 0.49 s, against 0.96 s
                # branching on the most fractional of all columns).
                parity_gap = gap[self.m:]
                j = (self.m + int(np.argmax(parity_gap)) if parity_gap.max() > 1e-6
                     else int(np.argmax(gap)))
                if gap[j] <= 1e-6:
                    return np.rint(values[: self.m]).astype(np.int64), units()
                v = values[j]  # branch, the nearer side first (popped first)
                down = [*changes, (j, low[j], float(np.floor(v)))]
                up = [*changes, (j, float(np.ceil(v)), high[j])]
                stack.extend([up, down] if v - np.floor(v) < 0.5 else [down, up])
                break
        return None, units()

    def solve(self, budget: Budget) -> tuple[NDArray[np.int64] | None, float, bool]:
        """Solve within the budget; return the multiplicities (None if none found), a proven
        lower bound on ``sum x`` and whether the solve finished (proven optimal for the current
        cuts). With a work limit, HiGHS may explore as many branch-and-bound nodes as the units
        left pay for (:data:`covplan.budget.NODE_UNITS` each), and is charged for those it used.

        HiGHS sums its time limit over runs, so rounds of cuts share one budget."""
        import highspy

        h = self.highs
        # HiGHS looks at its clock between phases of the MIP search and overshoots by up to a
        # fifth on thousands of cells (6.8 s on a 5.7 s limit at 1936 cells), so it gets 4/5. A
        # fresh budget per round (see _limit_time) overran more: 74 s on a 60 s limit at 32x32.
        h.setOptionValue("time_limit", max(MIP_TIME_SHARE * budget.seconds_left(), 1e-3))
        if budget.by_work:
            h.setOptionValue("mip_max_nodes", max(1, budget.work_left() // NODE_UNITS))
        h.run()
        info = h.getInfo()
        if budget.by_work:
            budget.spend(NODE_UNITS * max(1, int(info.mip_node_count)))
        if h.getModelStatus() == highspy.HighsModelStatus.kTimeLimit:
            budget.timed_out()
        dual = float(info.mip_dual_bound) if np.isfinite(info.mip_dual_bound) else 0.0
        finished = h.getModelStatus() == highspy.HighsModelStatus.kOptimal
        if info.primal_solution_status == 0:
            return None, dual, False
        values = np.asarray(h.getSolution().col_value[: self.m])
        return np.rint(values).astype(np.int64), dual, finished

    def _add_rows(self, rows: NDArray[np.int64], cols: NDArray[np.int64],
                  values: NDArray[np.float64], lower: NDArray[np.float64],
                  upper: NDArray[np.float64]) -> None:
        """Rows ``lower <= A x <= upper`` with A given by its entries (row, col, value)."""
        order = np.argsort(rows, kind="stable")
        starts = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=len(lower)))[:-1]])
        self.highs.addRows(len(lower), lower, upper, len(order), starts.astype(np.int32),
                           cols[order].astype(np.int32), values[order].astype(float))


def small_sets(graph: GridGraph) -> Any:
    """Every pair of adjacent cells and every 2x2 block of cells (cheap, often violated sets),
    as a sparse membership matrix (sets x cells)."""
    north, east = graph.neighbor[:, 0], graph.neighbor[:, 1]
    u = np.flatnonzero((north >= 0) & (east >= 0))
    u = u[east[north[u]] >= 0]
    blocks = np.column_stack([u, north[u], east[u], east[north[u]]])
    return membership_matrix([graph.edges, blocks], graph.n)


def component_need(label: NDArray[np.int64], terminals: NDArray[np.int64]) -> NDArray[np.int64]:
    """Right-hand sides ``2 - t_C mod 2`` of the cuts of the components given by ``label``."""
    return 2 - np.bincount(label, weights=terminals).astype(np.int64) % 2


def membership_matrix(groups: list[NDArray[np.int64]], n: int) -> Any:
    """Stack arrays of equal-sized sets (one set per row) into one sparse membership matrix."""
    from scipy.sparse import csr_matrix

    sizes = [len(g) for g in groups]
    rows = np.concatenate([np.repeat(np.arange(len(g)), g.shape[1]) + off
                           for g, off in zip(groups, np.cumsum([0, *sizes[:-1]]), strict=True)])
    cols = np.concatenate([g.ravel() for g in groups])
    return csr_matrix((np.ones(len(cols)), (rows, cols)), shape=(sum(sizes), n))


def cut_need(membership: Any, terminals: NDArray[np.int64],
             fixed: NDArray[np.int64] | None = None) -> NDArray[np.int64]:
    """Right-hand sides ``2 - t_S mod 2`` of connectivity cuts, less the cut edges already fixed
    outside the model (``fixed[v]``: fixed edges from v that leave S), never below the parity."""
    t = np.asarray(membership @ terminals).astype(np.int64)
    if fixed is None:
        return 2 - t % 2
    f = np.asarray(membership @ fixed).astype(np.int64)
    return np.maximum(2 - t % 2 - f, (t - f) % 2)


def _limit_time(highs: Any, seconds: float) -> None:
    """Let the next run take ``seconds``: HiGHS holds its time limit against the run time summed
    over every run of the object, which starved later rounds of the relaxation (a second solve
    under a 1 s limit stopped after 0.34 s, unsolved, at 100x100)."""
    highs.setOptionValue("time_limit", highs.getRunTime() + max(seconds, 1e-3))


_STDOUT = threading.Lock()  # two threads swapping descriptor 1 would leave it on /dev/null


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence writes to file descriptor 1 (C code that bypasses sys.stdout)."""
    with _STDOUT:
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
