"""Generalisation of covplan's large-grid tuning (issue 18, item 7): held-out grids against LKH-3.

The constants of ``lns`` (:mod:`covplan.solvers.lns`, :mod:`covplan.solvers.windows`) and
``auto`` were tuned on the scale suite's grids (grid seed 0). This suite runs the method on
random grids of *other* seeds (default: 48x48, 15 % obstacles, grid seeds 100-109, none used in
tuning; seeds 200-209 are the tuning set), solver seed 0 and a 3 s limit, and LKH-3 (``elkai``,
10 runs) on each; the goal: cost at most LKH-3's on at least 8 of the 10 within the limit (times
may overrun it by 2 %, the time-limit check's granularity). Single 3 s runs of one grid differ by
2-6 steps (two threads; see :mod:`covplan.solvers.lns`), so ``--repeats R`` runs each grid with
R solver seeds from ``--solver-seed`` on and judges the median over the runs of the count of
grids met.

The method runs first, one grid after the other in this process after a warm-up on a tiny grid
(numba kernels compiled or loaded), so that LKH-3 does not share the cores with its timed runs;
then LKH-3, ``--jobs`` grids at a time in worker processes (its time is reported, not judged).
LKH-3 with 10 runs takes 9 min and more per 48x48 grid on the 2-core development machine; its
result depends only on the grid and the runs (LKH's fixed default seed), so ``--lkh-cache PATH``
keeps each result in a JSON file and reuses it, and ``--cached-only`` gives the grids without one
no LKH-3 result instead of running it (met only where the method proved its walk optimal).
``benchmarks/data/generalise-lkh3.json`` holds LKH-3's results on the held-out grids (10 runs)
and the tuning grids (1 run), made with this suite on 2026-12-15.
Every walk is validated (:func:`covplan.validate_path`, inside ``solve`` and ``solve_peer``).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import covplan
from benchmarks.common import missing, progress, table
from covplan.generators import random_problem
from covplan.peers import REQUIRES
from covplan.solvers.kopt import load_kernels

HELD_OUT_SEEDS = list(range(100, 110))
TUNING_SEEDS = list(range(200, 210))
OVERRUN = 1.02  # the time-limit check's granularity
TINY = 6  # side of the warm-up grid


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=int, nargs="+", default=HELD_OUT_SEEDS,
                        help="grid seeds (default 100-109, held out; 200-209 are for tuning)")
    parser.add_argument("--tuning", action="store_true", help="the tuning seeds 200-209")
    parser.add_argument("--size", type=int, default=48, help="grid side (default 48)")
    parser.add_argument("--obstacles", type=float, default=0.15, help="blocked share (0.15)")
    parser.add_argument("--method", default="lns", choices=["lns", "auto"])
    parser.add_argument("--time-limit", type=float, default=3.0, help="seconds (default 3)")
    parser.add_argument("--solver-seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=1,
                        help="runs per grid, solver seeds --solver-seed and up (default 1)")
    parser.add_argument("--lkh-runs", type=int, default=10, help="LKH-3 runs (default 10)")
    parser.add_argument("--jobs", type=int, default=1, help="LKH-3 grids at a time (default 1)")
    parser.add_argument("--lkh-cache", type=Path, default=None,
                        help="JSON file of LKH-3 results, read and extended")
    parser.add_argument("--cached-only", action="store_true",
                        help="no new LKH-3 runs: grids not in --lkh-cache get none")
    parser.add_argument("--need", type=int, default=8,
                        help="grids that must meet LKH-3's cost for PASS (default 8)")


def run(args: argparse.Namespace) -> dict[str, Any]:
    seeds = TUNING_SEEDS if args.tuning else list(args.seeds)
    if args.repeats < 1:
        raise SystemExit(f"generalise: --repeats must be at least 1, got {args.repeats}")
    settings = {"seeds": seeds, "size": args.size, "obstacles": args.obstacles,
                "method": args.method, "time_limit_s": args.time_limit,
                "solver_seeds": list(range(args.solver_seed, args.solver_seed + args.repeats)),
                "lkh_runs": args.lkh_runs, "need": args.need,
                "load_average": os.getloadavg()}
    progress("generalise", f"load average before: {settings['load_average'][0]:.2f}")
    ours = _ours(settings)
    note = missing(REQUIRES["lkh3"])
    peer = [None] * len(seeds) if note else _lkh(settings, args.jobs, args.lkh_cache,
                                                 args.cached_only)
    rows: list[dict[str, Any]] = [
        {"grid_seed": seed, "runs": runs, "lkh3": lkh,
         "met": [_met(run, lkh, args.time_limit) for run in runs]}
        for seed, runs, lkh in zip(seeds, ours, peer, strict=True)]
    per_run = [sum(row["met"][k] for row in rows) for k in range(args.repeats)]
    met = _median(per_run)
    print(table(["grid seed", "cells", f"{args.method}@{args.time_limit:g}s", "time s",
                 f"LKH-3 x{args.lkh_runs}", "LKH-3 s", "bound", "met"],
                [[r["grid_seed"], r["runs"][0]["cells"],
                  " ".join(str(run["cost"]) for run in r["runs"]),
                  max(run["time_s"] for run in r["runs"]),
                  None if r["lkh3"] is None else r["lkh3"]["cost"],
                  None if r["lkh3"] is None else r["lkh3"]["time_s"], r["runs"][0]["bound"],
                  _verdict(r)] for r in rows]))
    if note:
        print(f"LKH-3: {note}")
    load = os.getloadavg()
    verdict = "PASS" if met >= args.need and not note else "FAIL"
    spread = "" if args.repeats == 1 else (f" (median of {args.repeats} runs per grid; per run: "
                                            f"{', '.join(map(str, per_run))})")
    print(f"\n{verdict}  {args.size}x{args.size} {args.obstacles:.0%}, grid seeds "
          f"{_span(seeds)}: {args.method} cost <= LKH-3's in <= {args.time_limit:g} s on "
          f"{met} of {len(seeds)}{spread} (goal: {args.need})")
    print(f"load average (1 min) before {settings['load_average'][0]:.2f}, after {load[0]:.2f}; "
          "'bound' is the method's proven lower bound (the LP bound raised to the walks' parity)")
    return {"suite": "generalise", "settings": settings, "rows": rows, "met_per_run": per_run,
            "met": met, "verdict": verdict, "load_average_after": load}


def _median(counts: list[int]) -> int:
    """The median count, the lower one of the middle two for an even number of runs.

    >>> _median([5, 4, 4, 4, 4]), _median([6, 2]), _median([3])
    (4, 2, 3)
    """
    return sorted(counts)[(len(counts) - 1) // 2]


def _met(run: dict[str, Any], lkh: dict[str, Any] | None, limit: float) -> bool:
    """Within the limit, and a proven optimum (cost = bound, at most any walk's cost, LKH-3's
    too) or at most LKH-3's cost."""
    good = run["cost"] == run["bound"] or (lkh is not None and run["cost"] <= lkh["cost"])
    return good and run["time_s"] <= OVERRUN * limit


def _ours(settings: dict[str, Any]) -> list[list[dict[str, Any]]]:
    """The method on each grid (each solver seed in turn), one after the other, after a
    warm-up."""
    method, limit = settings["method"], settings["time_limit_s"]
    covplan.solve(random_problem(TINY, TINY, 0.15, seed=0), method, time_limit=0.5, seed=0)
    load_kernels()  # the k-opt trials of large grids, which the tiny grid does not reach
    out = []
    for seed in settings["seeds"]:
        problem = random_problem(settings["size"], settings["size"], settings["obstacles"],
                                 seed=seed)
        runs = []
        for solver_seed in settings["solver_seeds"]:
            t0 = time.perf_counter()
            result = covplan.solve(problem, method, time_limit=limit, seed=solver_seed)
            seconds = time.perf_counter() - t0
            runs.append({"solver_seed": solver_seed, "cells": problem.n_cells,
                         "cost": result.cost, "bound": result.lower_bound,
                         "time_s": round(seconds, 3), "status": str(result.status)})
            progress("generalise", f"grid seed {seed}, solver seed {solver_seed}: {method} "
                     f"{result.cost} (bound {result.lower_bound}) in {seconds:.2f} s")
        out.append(runs)
    return out


def _lkh(settings: dict[str, Any], jobs: int, cache: Path | None,
         cached_only: bool) -> list[dict[str, Any] | None]:
    """LKH-3 on each grid, ``jobs`` grids at a time in worker processes; results in ``cache``
    are reused (and new ones added to it), none run with ``cached_only``."""
    known = json.loads(cache.read_text()) if cache is not None and cache.exists() else {}
    keys = [f"{settings['size']}-{settings['obstacles']}-{seed}-{settings['lkh_runs']}"
            for seed in settings["seeds"]]
    tasks = [(settings["size"], settings["obstacles"], seed, settings["lkh_runs"])
             for seed, key in zip(settings["seeds"], keys, strict=True)
             if key not in known and not cached_only]
    if jobs <= 1:
        new = [_lkh_one(*task) for task in tasks]
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            new = list(pool.map(_lkh_one, *zip(*tasks, strict=True))) if tasks else []
    for task, result in zip(tasks, new, strict=True):
        known[f"{task[0]}-{task[1]}-{task[2]}-{task[3]}"] = result
    if cache is not None and new:
        cache.write_text(json.dumps(known, indent=1))
    return [known.get(key) for key in keys]


def _lkh_one(size: int, obstacles: float, seed: int, runs: int) -> dict[str, Any]:
    from covplan.peers import solve_peer

    problem = random_problem(size, size, obstacles, seed=seed)
    t0 = time.perf_counter()
    result = solve_peer(problem, "lkh3", runs=runs)
    seconds = time.perf_counter() - t0
    progress("generalise", f"grid seed {seed}: LKH-3 x{runs} {result.cost} in {seconds:.1f} s")
    return {"cost": result.cost, "time_s": round(seconds, 1)}


def _span(seeds: list[int]) -> str:
    contiguous = seeds == list(range(seeds[0], seeds[0] + len(seeds)))
    return f"{seeds[0]}-{seeds[-1]}" if contiguous and len(seeds) > 2 else ", ".join(
        map(str, seeds))


def _verdict(row: dict[str, Any]) -> str:
    met, runs = sum(row["met"]), len(row["met"])
    if runs > 1:
        return f"{met} of {runs}"
    if met:
        return "yes" if row["lkh3"] is not None else "yes (optimal)"
    return "no" if row["lkh3"] is not None else "no LKH-3 result"
