"""Re-planning benchmark: unknown obstacles met while driving a plan (thesis section 5.2).

For each layout (random 8x8 and 32x32 grids with 15 % known obstacles, a floor of rooms with doors)
and each seed: a plan from ``covplan.solve(method="auto")``, then ``--hidden`` of the cells (never
the start or the goal, always leaving the goal reachable) become obstacles the robot sees only when
about to enter them; :func:`covplan.simulate` drives the plan and re-plans at each. Both strategies,
``"fast"`` and the thesis's ``"thesis"``, drive the same plan among the same hidden cells. Each
re-plan is then timed again on its own inputs (median of ``--repeats`` warm runs, the numba kernels
loaded by a warm-up), and the table gives the median, min and max of those medians over all
re-plans, the cells driven against the original plan's cost, and the lower bound of a plan made in
hindsight knowing every obstacle.
"""

from __future__ import annotations

import argparse
import statistics
from functools import partial
from typing import Any

import numpy as np

import covplan
from benchmarks.common import progress, table, timed
from covplan.generators import random_problem, room_problem
from covplan.graph import reachable_mask

GOAL_MS = {"random 8x8": 10.0, "random 32x32": 100.0}
STRATEGIES = ["fast", "thesis"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=int, default=5, help="layouts per size (seeds 0..N-1)")
    parser.add_argument("--hidden", type=float, default=0.05,
                        help="share of the cells that are unknown obstacles")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per re-plan (median)")
    parser.add_argument("--plan-time", type=float, default=2.0,
                        help="time limit of the original plan, s")


def layouts(seed: int) -> dict[str, covplan.CoverageProblem]:
    """The benchmark's problems for one seed."""
    return {
        "random 8x8": random_problem(8, 8, 0.15, seed=seed),
        "random 32x32": random_problem(32, 32, 0.15, seed=seed),
        "rooms 26x26": room_problem(26, 26, room_size=8, door_width=2, seed=seed),
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    _warm_up()
    report: dict[str, Any] = {"suite": "replan", "seeds": args.seeds, "hidden": args.hidden,
                              "repeats": args.repeats, "layouts": {}}
    for seed in range(args.seeds):
        for name, problem in layouts(seed).items():
            progress("replan", f"{name} seed {seed} ...")
            entry = _layout(problem, seed, args)
            report["layouts"].setdefault(name, []).append(entry)
    rows = [_row(name, strategy, entries) for name, entries in report["layouts"].items()
            for strategy in STRATEGIES]
    print(table(["layout", "strategy", "re-plans", "ms median (min-max)", "goal ms", "driven",
                 "plan", "driven/plan", "hindsight bound", "driven/bound"], rows))
    print(f"* {args.seeds} seeds per layout, {args.hidden:.0%} of the cells hidden obstacles; "
          f"re-plan times are medians of {args.repeats} warm runs per re-plan, then median "
          "(min-max) over all re-plans. driven, plan and bound are sums over the seeds: cells "
          "driven with re-planning, the original plan's cost (no hidden obstacles), the proven "
          "lower bound of a plan that knew every obstacle. Wall-clock on a shared machine.")
    return report


def _layout(problem: covplan.CoverageProblem, seed: int, args: argparse.Namespace
            ) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    hidden = _hidden_cells(problem, args.hidden, rng)
    plan = covplan.solve(problem, method="auto", time_limit=args.plan_time, seed=seed)
    truth = problem.grid.free.copy()
    truth[hidden[:, 0], hidden[:, 1]] = False
    hindsight = covplan.CoverageProblem(covplan.Grid(truth), problem.start, problem.goal,
                                        skip_unreachable=True)
    entry: dict[str, Any] = {"seed": seed, "cells": problem.n_cells, "hidden": hidden.tolist(),
                             "plan_cost": plan.cost, "hindsight_bound":
                             covplan.lower_bound(hindsight), "strategies": {}}
    for strategy in STRATEGIES:
        drive = covplan.simulate(problem, plan.path, hidden, method=strategy, seed=seed)
        times = [_time_event(problem, drive, k, strategy, args.repeats)
                 for k in range(len(drive.events))]
        entry["strategies"][strategy] = {
            "driven": len(drive.walk), "replans": len(drive.events), "times_s": times,
            "costs": [result.cost for _, result in drive.events],
            "bounds": [result.lower_bound for _, result in drive.events],
        }
    return entry


def _hidden_cells(problem: covplan.CoverageProblem, share: float,
                  rng: np.random.Generator) -> np.ndarray:
    """Random cells of the problem, never start or goal, dropping any that would cut the goal off
    from the start (no walk could reach it)."""
    cells = problem.graph.cells
    ends = (cells == problem.start).all(axis=1) | (cells == problem.goal).all(axis=1)
    free = problem.grid.free.copy()
    hidden = []
    for cell in rng.permutation(cells[~ends])[:round(share * len(cells))]:
        free[cell[0], cell[1]] = False
        if reachable_mask(free, problem.start)[problem.goal]:
            hidden.append(cell)
        else:
            free[cell[0], cell[1]] = True
    return np.array(hidden, dtype=np.int64).reshape(-1, 2)


def _time_event(problem: covplan.CoverageProblem, drive: covplan.Drive, k: int, strategy: str,
                repeats: int) -> float:
    """Median time of re-plan ``k`` of a drive, re-run on the inputs it had."""
    at, _ = drive.events[k]
    visits = np.zeros(problem.grid.shape, dtype=np.int64)
    np.add.at(visits, (drive.walk[:at + 1, 0], drive.walk[:at + 1, 1]), 1)
    current = (int(drive.walk[at, 0]), int(drive.walk[at, 1]))
    fn = partial(covplan.replan, problem, visits, current, drive.blocked[:k + 1], method=strategy,
                 seed=0)
    return timed(fn, repeats=repeats, warmup=1)[1]["median"]


def _row(name: str, strategy: str, entries: list[dict[str, Any]]) -> list[Any]:
    runs = [e["strategies"][strategy] for e in entries]
    times = [t * 1e3 for r in runs for t in r["times_s"]]
    driven = sum(r["driven"] for r in runs)
    plan = sum(e["plan_cost"] for e in entries)
    bound = sum(e["hindsight_bound"] for e in entries)
    spread = (f"{statistics.median(times):.2f} ({min(times):.2f}-{max(times):.2f})" if times
              else "-")
    return [name, strategy, len(times), spread, GOAL_MS.get(name), driven, plan,
            round(driven / plan, 3), bound, round(driven / bound, 3)]


def _warm_up() -> None:
    """Load (or compile) the numba kernels of both strategies before anything is timed."""
    problem = covplan.CoverageProblem(covplan.Grid.from_room(), (0, 0), (4, 4))
    for strategy in STRATEGIES:
        covplan.replan(problem, np.zeros((5, 5), dtype=bool), (0, 0), [(2, 2)], method=strategy)

