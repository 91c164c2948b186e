"""Scale benchmark (issue 4): covplan from 16x16 to 200x200 grids, with LKH-3 and OR-Tools peers.

Cases: seeded random square grids with 15 % obstacles (16x16 to 200x200), a few with 0 % and
30 %, and floors of rooms with walls and doors (:func:`covplan.generators.room_problem`). For each
case: the free cells, the combinatorial bound and the LP-relaxation bound (timed); then for each
method -- ``auto``, ``lns``, ``exact`` (16x16 and 32x32 only), the thesis ``heuristic``, and where
the N^2 distance matrix fits, LKH-3 (``elkai``) and OR-Tools routing -- cost, proven bound, gap,
wall time and peak memory.

Every (case, method) runs in a fresh ``spawn`` process that imports the libraries, warms the
method up on a tiny grid (numba kernels compiled or loaded), then times the real runs: a median of
up to ``REPEATS`` runs on grids below 100x100 (``GOAL_REPEATS`` for the 48x48 3 s goal; only one
when the first run is longer than ``REPEAT_MAX_S``), run k with seed k, one run at 100x100 and
200x200; the run with the median cost is reported. The process's peak RSS
(``VmHWM``; ``ru_maxrss`` would include the parent's, see :func:`_rss_mib`) is read
after the timed runs; an extra untimed run under :mod:`tracemalloc` then
gives the peak Python allocation (skipped when the timed run took longer than ``TRACE_MAX_S``, to
keep the suite's wall time down, except on the largest grids where memory is the point). A worker
that only imports the libraries gives the baseline RSS. Every walk is validated again in the
parent process. The goals of issue 4 end the output as PASS/FAIL lines.
"""

from __future__ import annotations

import argparse
import importlib
import multiprocessing
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

import covplan
from benchmarks.common import missing, progress, table
from covplan.generators import random_problem, room_problem
from covplan.peers import REQUIRES
from covplan.solvers.kopt import load_kernels

REPEATS = 3
GOAL_REPEATS = 5  # the 48x48 3 s goal: a search that ends at a time limit varies run to run
REPEAT_MAX_S = 6.0  # a run this long (usually at its time limit) is not repeated
TRACE_MAX_S = 15.0  # longer runs get no tracemalloc re-run, except at TRACE_ALWAYS_CELLS
TRACE_ALWAYS_CELLS = 20000
PEER_MAX_CELLS = 2000  # the peers' N^2 matrix: 2000 cells is 4 M entries (and minutes of LKH-3)
EXACT_MAX_SIZE = 32
LKH_RUNS = 1
ROOM = {"room_size": 8, "door_width": 2}
TINY = 6  # side of the warm-up grid


@dataclass(frozen=True)
class Case:
    """One benchmark grid: ``kind`` is "random" (``obstacles`` the blocked share) or "rooms"."""

    kind: str
    size: int
    obstacles: float
    seed: int

    @property
    def name(self) -> str:
        if self.kind == "rooms":
            return f"rooms{self.size}-s{self.seed}"
        return f"r{self.size}-{round(self.obstacles * 100)}%-s{self.seed}"

    def problem(self) -> covplan.CoverageProblem:
        if self.kind == "rooms":
            return room_problem(self.size, self.size, seed=self.seed, **ROOM)
        return random_problem(self.size, self.size, self.obstacles, seed=self.seed)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true",
                        help="16x16 and 32x32 (15 %% obstacles) only, short limits, one run")
    parser.add_argument("--no-peers", action="store_true", help="skip LKH-3 and OR-Tools routing")
    parser.add_argument("--sizes", type=int, nargs="+", default=None,
                        help="grid sides to run (default 16 32 48 100 200; --quick: 16 32)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0],
                        help="generator seeds; each gives its own set of cases")


def run(args: argparse.Namespace) -> dict[str, Any]:
    settings = _settings(args)
    cases = _cases(settings)
    progress("scale", f"{len(cases)} cases: {', '.join(c.name for c in cases)}")
    baseline = _in_fresh_process({"baseline": True})
    progress("scale", f"baseline worker RSS (libraries imported): {baseline['rss_mib']:.1f} MiB")
    report: dict[str, Any] = {"suite": "scale", "settings": settings,
                              "baseline_rss_mib": baseline["rss_mib"], "cases": []}
    for case in cases:
        report["cases"].append(_run_case(case, settings))
    print(table(["case", "free", "comb bound", "LP bound", "LP s"],
                [_case_row(entry) for entry in report["cases"]]))
    print()
    print(table(["case", "method", "limit s", "cost", "bound", "gap", "optimal", "time s",
                 "runs", "matrix s", "RSS MiB", "RSS growth", "py peak MiB"],
                [row for entry in report["cases"] for row in _method_rows(entry)]))
    print(_notes(settings, baseline["rss_mib"]))
    report["goals"] = _goals(report["cases"])
    print()
    for goal in report["goals"]:
        print(f"{goal['verdict']:4}  {goal['goal']}: {goal['measured']}")
    return report


def _settings(args: argparse.Namespace) -> dict[str, Any]:
    """Every knob of the run, stored in the report."""
    quick = bool(args.quick)
    sizes = args.sizes or ([16, 32] if quick else [16, 32, 48, 100, 200])
    return {
        "quick": quick, "sizes": sorted(set(sizes)), "seeds": list(args.seeds),
        "peers": not args.no_peers,
        "time_limit_s": ({"small": 1.0, "large": 1.0} if quick
                         else {"small": 10.0, "large": 60.0}),  # large: 200x200 and up
        "exact_time_limit_s": {16: 1.0, 32: 1.0} if quick else {16: 10.0, 32: 60.0},
        "goal_auto_time_limit_s": 3.0,  # the 48x48 goal: auto run again with this limit
        "routing_time_limit_s": "same as auto's on the case",
        "lkh_runs": LKH_RUNS, "peer_max_cells": PEER_MAX_CELLS,
        "repeats": 1 if quick else REPEATS, "repeat_max_s": REPEAT_MAX_S,
        "trace_max_s": TRACE_MAX_S, "trace_always_cells": TRACE_ALWAYS_CELLS, "rooms": ROOM,
        "obstacles_extra": {16: [0.0, 0.3], 100: [0.0, 0.3]} if not quick else {},
    }


def _cases(settings: dict[str, Any]) -> list[Case]:
    cases = []
    for seed in settings["seeds"]:
        for size in settings["sizes"]:
            cases.append(Case("random", size, 0.15, seed))
            for share in settings["obstacles_extra"].get(size, []):
                cases.append(Case("random", size, share, seed))
            if size in (48, 100) and not settings["quick"]:
                cases.append(Case("rooms", size, 0.0, seed))
    return cases


def _run_case(case: Case, settings: dict[str, Any]) -> dict[str, Any]:
    problem = case.problem()
    t0 = time.perf_counter()
    comb = covplan.lower_bound(problem)
    comb_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    lp = covplan.lower_bound(problem, lp=True, time_limit=60.0)
    lp_s = time.perf_counter() - t0
    progress("scale", f"{case.name}: {problem.n_cells} cells, bounds {comb} (comb, "
            f"{comb_s:.3f} s), {lp} (LP, {lp_s:.2f} s)")
    entry: dict[str, Any] = {"case": {**asdict(case), "name": case.name},
                             "free_cells": problem.n_cells, "comb_bound": comb, "comb_s": comb_s,
                             "lp_bound": lp, "lp_s": lp_s, "methods": []}
    for task in _tasks(case, problem, settings):
        if task.get("not_installed"):
            entry["methods"].append({"label": task["label"],
                                     "not_installed": task["not_installed"]})
            progress("scale", f"{case.name} {task['label']}: {task['not_installed']}")
            continue
        out = _in_fresh_process(task)
        covplan.validate_path(problem, np.asarray(out["result"]["path"]))
        out["valid"] = True
        entry["methods"].append(out)
        result = out["result"]
        progress("scale", f"{case.name} {out['label']}: cost {result['cost']}, bound "
                 f"{result['lower_bound']}, gap {result['gap']:.2%}, "
                 f"{out['time_s']['median']:.2f} s, RSS {out['rss_peak_mib']:.0f} MiB")
    return entry


def _tasks(case: Case, problem: covplan.CoverageProblem,
           settings: dict[str, Any]) -> list[dict[str, Any]]:
    """The (method, options) runs of one case."""
    limit = settings["time_limit_s"]["small" if case.size < 200 else "large"]
    repeats = settings["repeats"] if case.size < 100 else 1
    base = {"case": asdict(case), "repeats": repeats, "cells": problem.n_cells}
    tasks = [{**base, "label": m, "method": m, "time_limit": limit} for m in ("auto", "lns")]
    if case.size == 48 and case.kind == "random" and not settings["quick"]:
        goal_limit = settings["goal_auto_time_limit_s"]
        goal = {**base, "repeats": GOAL_REPEATS, "time_limit": goal_limit}
        tasks.append({**goal, "label": f"auto@{goal_limit:g}s", "method": "auto"})
        # the same search in one thread (auto's lns searches wide windows in two threads here)
        tasks.append({**goal, "label": f"lns@{goal_limit:g}s 1 thread", "method": "lns",
                      "options": {"workers": 1}})
    if case.size <= EXACT_MAX_SIZE and case.size in settings["exact_time_limit_s"]:
        tasks.append({**base, "label": "exact", "method": "exact",
                      "time_limit": settings["exact_time_limit_s"][case.size]})
    tasks.append({**base, "label": "heuristic", "method": "heuristic", "time_limit": limit})
    if (settings["peers"] and problem.n_cells <= PEER_MAX_CELLS and case.kind == "random"
            and case.obstacles > 0):
        tasks.append({**base, "label": f"lkh3 runs={LKH_RUNS}", "peer": "lkh3",
                      "options": {"runs": LKH_RUNS}, "time_limit": None,
                      "not_installed": missing(REQUIRES["lkh3"])})
        tasks.append({**base, "label": f"ortools {limit:g}s", "peer": "ortools-routing",
                      "options": {"time_limit": limit}, "time_limit": limit})
    return tasks


def _in_fresh_process(task: dict[str, Any]) -> dict[str, Any]:
    """Run ``_worker(task)`` in a new spawned interpreter, so its peak RSS is its own."""
    with ProcessPoolExecutor(max_workers=1,
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        return pool.submit(_worker, task).result()


def _worker(task: dict[str, Any]) -> dict[str, Any]:
    """Import, warm up on a tiny grid, time the runs, read the peak RSS, trace one more run."""
    import tracemalloc

    for module in ("elkai", "highspy", "ortools.constraint_solver.pywrapcp"):
        if missing(module) is None:  # the baseline imports every library a run may use
            importlib.import_module(module)

    if task.get("baseline"):
        return {"rss_mib": _rss_mib()}
    problem = Case(**task["case"]).problem()
    _call(task, random_problem(TINY, TINY, 0.15, seed=0), warm_up=True)
    load_kernels()  # the k-opt trials of large grids, which the tiny grid does not reach
    rss_warm = _rss_mib()
    times, results = [], []
    for seed in range(task["repeats"]):
        t0 = time.perf_counter()
        results.append(_call(task, problem, seed=seed))
        times.append(time.perf_counter() - t0)
        if times[0] > REPEAT_MAX_S:
            break
    rss_peak = _rss_mib()
    if not results:
        raise ValueError(f"task {task['label']!r} asks for no repeats")
    costs = [r.cost for r in results]
    result = results[int(np.argsort(costs, kind="stable")[(len(costs) - 1) // 2])]  # median
    out: dict[str, Any] = {
        "label": task["label"], "method": task.get("method") or task["peer"],
        "peer": "peer" in task, "options": task.get("options", {}),
        "time_limit_s": task["time_limit"], "runs": len(times),
        "time_s": {"median": statistics.median(times), "min": min(times), "max": max(times)},
        "costs": costs,
        "rss_after_warmup_mib": rss_warm, "rss_peak_mib": rss_peak,
        "rss_growth_mib": rss_peak - rss_warm, "py_peak_mib": None, "matrix_s": None,
        "result": result.to_dict(),
    }
    if "peer" in task:
        from covplan.peers import distance_matrix

        distance_matrix.cache_clear()  # time a fresh build, not the peer's cached one
        t0 = time.perf_counter()
        distance_matrix(problem)
        out["matrix_s"] = time.perf_counter() - t0
    if times[0] <= TRACE_MAX_S or task["cells"] >= TRACE_ALWAYS_CELLS:
        tracemalloc.start()
        _call(task, problem)
        out["py_peak_mib"] = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    return out


def _call(task: dict[str, Any], problem: covplan.CoverageProblem, warm_up: bool = False,
          seed: int = 0) -> covplan.CoverageResult:
    if "peer" in task:
        from covplan.peers import solve_peer

        options = dict(task["options"])
        if warm_up and "time_limit" in options:
            options["time_limit"] = 0.1
        return solve_peer(problem, task["peer"], **options)
    limit = 0.5 if warm_up else task["time_limit"]
    return covplan.solve(problem, task["method"], time_limit=limit, seed=seed,
                         **task.get("options", {}))


def _rss_mib() -> float:
    """Peak RSS of this process, MiB: VmHWM of /proc/self/status. Not ``ru_maxrss``: a spawned
    child is forked before it execs, and Linux carries the parent's peak over into the child's
    ``ru_maxrss``, which then reads at least the (growing) benchmark parent's RSS."""
    with open("/proc/self/status") as status:
        line = next(v for v in status if v.startswith("VmHWM:"))
    return int(line.split()[1]) / 1024  # kB


def _case_row(entry: dict[str, Any]) -> list[Any]:
    return [entry["case"]["name"], entry["free_cells"], entry["comb_bound"], entry["lp_bound"],
            round(entry["lp_s"], 3)]


def _method_rows(entry: dict[str, Any]) -> list[list[Any]]:
    rows = []
    for m in entry["methods"]:
        if "not_installed" in m:
            rows.append([entry["case"]["name"], m["label"], "not installed", *["-"] * 10])
            continue
        r, t = m["result"], m["time_s"]
        spread = (f"{t['median']:.3g}" if m["runs"] == 1
                  else f"{t['median']:.3g} ({t['min']:.3g}-{t['max']:.3g})")
        costs = m.get("costs", [r["cost"]])
        cost = r["cost"] if len(costs) == 1 else f"{r['cost']} ({min(costs)}-{max(costs)})"
        rows.append([entry["case"]["name"], m["label"], m["time_limit_s"], cost,
                     r["lower_bound"], f"{r['gap']:.2%}", "yes" if r["optimal"] else "no", spread,
                     m["runs"], m["matrix_s"],
                     round(m["rss_peak_mib"], 1), round(m["rss_growth_mib"], 1),
                     None if m["py_peak_mib"] is None else round(m["py_peak_mib"], 1)])
    return rows


def _notes(settings: dict[str, Any], baseline: float) -> str:
    return (
        "Times are wall-clock seconds on this 2-core machine, shared with other developers (so "
        f"noisy): median (min-max) of up to {settings['repeats']} runs below 100x100 "
        f"({GOAL_REPEATS} for the 48x48 3 s goal; a run over {REPEAT_MAX_S:g} s is not repeated), "
        "one run at 100x100 and above; 'runs' says how many, run k with seed k. 'cost' is the "
        "median run's (min-max over the runs); that run's bound, gap and walk are reported, and "
        "the goals judge it. From 1000 cells lns (and auto, which uses it there) searches its wide "
        "windows in two threads, one per core of this machine; LKH-3 and OR-Tools run one "
        "thread; the 'lns@3s 1 thread' row is the same search in one. "
        "Each (case, method) ran in a fresh process after a warm-up on a 6x6 grid. 'bound' is the "
        "method's proven lower bound (LNS and auto include the LP bound they computed within "
        "their limit), gap = cost/bound - 1. LKH-3 (elkai) ran with runs="
        f"{LKH_RUNS}; OR-Tools routing used guided local search with auto's time limit. Peers "
        "build the N^2 shortest-path matrix: 'matrix s' is one build timed apart (their time "
        "includes it once: the solver and the expansion of its tour share it). "
        "RSS MiB = the worker's peak RSS; RSS growth = peak minus after the "
        f"warm-up; baseline worker (libraries imported only): {baseline:.1f} MiB. py peak = peak "
        "Python allocation (tracemalloc) in an extra untimed run ('-': skipped, the run is over "
        f"{TRACE_MAX_S:g} s). Peers skipped on the rooms, on 0 % grids and above "
        f"{PEER_MAX_CELLS} cells."
    )


def _find(cases: list[dict[str, Any]], kind: str, size: int, label: str) -> dict[str, Any] | None:
    for entry in cases:
        case = entry["case"]
        if case["kind"] == kind and case["size"] == size and case["obstacles"] == (
                0.15 if kind == "random" else 0.0):
            for m in entry["methods"]:
                if m["label"] == label and "result" in m:
                    return m
    return None


def _goals(cases: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Issue 4's goals on the first seed's 15 % random grids; times may overrun by 2 %
    (the time-limit check's granularity), and the measured figures are printed beside."""
    goals = []

    def add(goal: str, m: dict[str, Any] | None, ok: Any, measured: Any,
            seconds: float) -> None:
        """SKIP when the goal's run is missing or had a shorter time limit than the goal."""
        if m is None:
            verdict, text = "SKIP", "not run"
        elif m["time_limit_s"] is not None and m["time_limit_s"] < seconds:
            verdict, text = "SKIP", f"limit {m['time_limit_s']:g} s < {seconds:g} s: {measured()}"
        else:
            verdict, text = ("PASS" if ok() else "FAIL"), measured()
        goals.append({"goal": goal, "verdict": verdict, "measured": text})

    def fits(m: dict[str, Any], seconds: float) -> bool:
        return m["time_s"]["median"] <= 1.02 * seconds

    def said(m: dict[str, Any]) -> str:
        r = m["result"]
        return (f"{m['label']} cost {r['cost']}, bound {r['lower_bound']}, gap {r['gap']:.2%}, "
                f"{m['time_s']['median']:.2f} s")

    quick3 = _find(cases, "random", 48, "auto@3s")
    lkh = _find(cases, "random", 48, f"lkh3 runs={LKH_RUNS}")
    goal_48 = "48x48 15 %: auto cost <= LKH-3's in <= 3 s"
    if quick3 is None or lkh is None:
        add(goal_48, None, None, None, 3.0)
    else:
        q, k = quick3, lkh
        add(goal_48, q, lambda: q["result"]["cost"] <= k["result"]["cost"] and fits(q, 3.0),
            lambda: f"{said(q)}; LKH-3 cost {k['result']['cost']} in "
                    f"{k['time_s']['median']:.1f} s", 3.0)
    for size, gap, seconds in ((100, 0.01, 10.0), (200, 0.02, 60.0)):
        for label in ("auto", "lns"):
            m = _find(cases, "random", size, label)
            add(f"{size}x{size} 15 %: {label} gap <= {gap:.0%} in <= {seconds:g} s", m,
                lambda m=m, gap=gap, seconds=seconds: (m["result"]["gap"] <= gap
                                                       and fits(m, seconds)),
                lambda m=m: said(m), seconds)
    for size, seconds in ((16, 10.0), (32, 60.0)):
        m = _find(cases, "random", size, "exact")
        moon = " (moonshot)" if size == 32 else ""
        add(f"{size}x{size} 15 %: exact proves the optimum in <= {seconds:g} s{moon}", m,
            lambda m=m, seconds=seconds: m["result"]["optimal"] and fits(m, seconds),
            lambda m=m: said(m), seconds)
    return goals

