"""Thesis planning benchmark: Tables 5.2-5.5 reproduced on the four thesis grids.

For each grid: the thesis's heuristic and GA figures; our heuristic and exact solver (median of
``--repeats`` timed runs after a warm-up); our genetic algorithm at the thesis parameters (Table
5.1) and its memetic variant (``local_search=True``), one run per seed over ``--seeds`` seeds,
after an untimed warm-up run that also loads the numba kernels; and the library peers of
:mod:`covplan.peers` (OR-Tools routing, LKH-3 via elkai, CP-SAT circuit), run side by side in the
same process, each walk validated. ``--plot DIR`` draws the GA convergence (like the thesis's
Figures 5.3, 5.5, 5.7, 5.9) and every method's path.
"""

from __future__ import annotations

import argparse
import statistics
import time
from functools import partial
from pathlib import Path
from typing import Any

import covplan
from benchmarks.common import missing, progress, pyplot, table, timed
from covplan.peers import REQUIRES, solve_peer

METHODS = ["heuristic", "exact"]
GENETIC = {"genetic": {}, "genetic+ls": {"local_search": True}}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per method (median)")
    parser.add_argument("--instances", nargs="*", default=None, help="subset of instance names")
    parser.add_argument("--seeds", type=int, default=20, help="GA runs (seeds 0..N-1) per grid")
    parser.add_argument("--routing-time", type=float, default=1.0,
                        help="OR-Tools routing time limit, s (guided local search uses it all)")
    parser.add_argument("--cpsat-time", type=float, default=30.0, help="CP-SAT time limit, s")
    parser.add_argument("--lkh-runs", type=int, default=10, help="LKH-3 runs per solve")
    parser.add_argument("--no-peers", action="store_true", help="skip the library peers")
    parser.add_argument("--plot", type=Path, help="write convergence and path figures here")


def run(args: argparse.Namespace) -> dict[str, Any]:
    names = args.instances or covplan.instances()
    report: dict[str, Any] = {"suite": "thesis", "repeats": args.repeats, "seeds": args.seeds,
                              "instances": []}
    if args.plot is not None and pyplot() is None:  # pyplot() printed why
        args.plot = None
    rows, long_rows = [], []
    for name in names:
        progress("thesis", f"{name} ...")
        problem = covplan.load_instance(name)
        info = covplan.instance_info(name)
        entry: dict[str, Any] = {
            "name": name, "free_cells": problem.n_cells,
            "lower_bound": covplan.lower_bound(problem),
            "reconstructed": info["reconstructed"], "thesis": info["thesis"], "methods": {},
            "peers": {},
        }
        for method in METHODS:
            result, times = timed(partial(covplan.solve, problem, method=method, seed=0),
                                  repeats=args.repeats)
            entry["methods"][method] = {**result.to_dict(), "time_s": times}
            progress("thesis", f"{name} {method}: cost {result.cost}, {_ms(times['median'])} ms")
        for label, options in GENETIC.items():
            entry["methods"][label] = _genetic(name, problem, args.seeds, options)
        if not args.no_peers:
            entry["peers"] = _peers(name, problem, args)
        report["instances"].append(entry)
        rows.append(_summary_row(name, problem, info, entry))
        long_rows.extend(_method_rows(name, info, entry))
        if args.plot is not None:
            _plot(args.plot, name, problem, entry)
    print(table(["grid", "free", "bound", "thesis heur", "thesis GA", "heuristic", "heur ms",
                 "exact", "proven", "exact ms median (min-max)"], rows))
    print()
    print(table(["grid", "method", "cost", "bound", "gap", "optimal", "time median (min-max)",
                 "vs thesis time"], long_rows))
    print("* layout reconstructed from the thesis's description (its figure did not survive). "
          "cost of the GA rows is best/median/worst over the seeds, gap and 'optimal' count of "
          "the median and of the runs that met the bound. Times are wall-clock on this machine "
          f"(shared, so noisy): medians of {args.repeats} warm runs, of one run per seed for the "
          "GA (numba kernels compiled and loaded before timing); thesis times are the author's "
          "(Lazarus/Pascal).")
    notes = {f"{peer}: {data['not_installed']}" for entry in report["instances"]
             for peer, data in entry["peers"].items() if "not_installed" in data}
    for note in sorted(notes):
        print(note)
    if args.plot is not None:
        print(f"plots written to {args.plot}")
    return report


def warm_up(problem: covplan.CoverageProblem, options: dict[str, Any]) -> None:
    """Compile (or load from numba's cache) every kernel the timed GA runs use.

    A plain run may meet the bound in its initial population and stop before the generation
    kernel is ever called; the timed seed that first needs it would then pay the compile time
    inside its time limit. So the warm-up runs two generations whatever it finds.
    """
    covplan.solve(problem, method="genetic", seed=0, iterations=2, stop_at_bound=False,
                  **options)


def _genetic(name: str, problem: covplan.CoverageProblem, seeds: int,
             options: dict[str, Any]) -> dict[str, Any]:
    """One run per seed; cost spread, runs at the bound, time spread, and every run's path."""
    warm_up(problem, options)
    runs, times = [], []
    label = "genetic+ls" if options else "genetic"
    for seed in range(seeds):
        t0 = time.perf_counter()
        result = covplan.solve(problem, method="genetic", seed=seed, **options)
        times.append(time.perf_counter() - t0)
        runs.append({**result.to_dict(), "seed": seed})
        progress("thesis", f"{name} {label} seed {seed + 1}/{seeds}: cost {result.cost}, "
                 f"{_ms(times[-1])} ms", transient=True)
    costs = [r["cost"] for r in runs]
    summary = {
        "options": options,
        "cost": {"best": min(costs), "median": statistics.median(costs), "worst": max(costs)},
        "lower_bound": max(r["lower_bound"] for r in runs),
        "optimal_runs": sum(r["optimal"] for r in runs),
        "time_s": {"median": statistics.median(times), "min": min(times), "max": max(times)},
        "runs": runs,
    }
    progress("thesis", f"{name} {label}: cost best/median/worst {min(costs)}/"
             f"{statistics.median(costs):g}/{max(costs)}, at the bound in "
             f"{summary['optimal_runs']}/{seeds}, median {_ms(summary['time_s']['median'])} ms")
    return summary


def _peers(name: str, problem: covplan.CoverageProblem,
           args: argparse.Namespace) -> dict[str, Any]:
    options = {"ortools-routing": {"time_limit": args.routing_time},
               "lkh3": {"runs": args.lkh_runs},
               "cpsat-circuit": {"time_limit": args.cpsat_time}}
    out: dict[str, Any] = {}
    for peer, kwargs in options.items():
        note = missing(REQUIRES[peer])
        if note is not None:
            out[peer] = {"not_installed": note}
            progress("thesis", f"{name} {peer}: {note}")
            continue
        progress("thesis", f"{name} {peer} ...")
        result, times = timed(partial(solve_peer, problem, peer, **kwargs), repeats=args.repeats)
        out[peer] = {**result.to_dict(), "options": kwargs, "time_s": times}
        progress("thesis", f"{name} {peer}: cost {result.cost}, {_ms(times['median'])} ms")
    return out


def _summary_row(name: str, problem: covplan.CoverageProblem, info: dict[str, Any],
                 entry: dict[str, Any]) -> list[Any]:
    heuristic, exact = entry["methods"]["heuristic"], entry["methods"]["exact"]
    return [
        name + ("*" if info["reconstructed"] else ""), problem.n_cells, entry["lower_bound"],
        info["thesis"]["heuristic"], info["thesis"]["genetic"], heuristic["cost"],
        _ms(heuristic["time_s"]["median"]), exact["cost"], "yes" if exact["optimal"] else "no",
        f"{_ms(exact['time_s']['median'])} ({_ms(exact['time_s']['min'])}-"
        f"{_ms(exact['time_s']['max'])})",
    ]


def _method_rows(name: str, info: dict[str, Any], entry: dict[str, Any]) -> list[list[Any]]:
    """One row per method: the thesis's two, ours, and the peers."""
    grid = name + ("*" if info["reconstructed"] else "")
    bound = entry["lower_bound"]
    thesis = info["thesis"]
    rows: list[list[Any]] = [
        [grid, "thesis heuristic", thesis["heuristic"], "-", _gap(thesis["heuristic"], bound),
         "-", _time(thesis["heuristic_s"]), "-"],
        [grid, "thesis GA", thesis["genetic"], "-", _gap(thesis["genetic"], bound), "-",
         _time(thesis["genetic_s"]), "-"],
    ]
    for label, data in [*entry["methods"].items(), *entry["peers"].items()]:
        if "not_installed" in data:
            rows.append([grid, label, "not installed", "-", "-", "-", "-", "-"])
            continue
        times = data["time_s"]
        spread = f"{_time(times['median'])} ({_time(times['min'])}-{_time(times['max'])})"
        if "runs" in data:
            c = data["cost"]
            cost = f"{c['best']}/{c['median']:g}/{c['worst']}"
            optimal = f"{data['optimal_runs']}/{len(data['runs'])}"
            gap = _gap(c["median"], bound)
            thesis_time = thesis["genetic_s"] if label == "genetic" else None
        else:
            cost, gap = data["cost"], _gap(data["cost"], bound)
            optimal = "yes" if data["optimal"] else "no"
            thesis_time = thesis["heuristic_s"] if label == "heuristic" else None
        speed = f"{thesis_time / times['median']:.0f}x faster" if thesis_time else "-"
        rows.append([grid, label, cost, data["lower_bound"], gap, optimal, spread, speed])
    return rows


def _plot(folder: Path, name: str, problem: covplan.CoverageProblem,
          entry: dict[str, Any]) -> None:
    """The GA convergence of the median-cost seed and the path of every method."""
    import numpy as np

    plt = pyplot()

    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, colour in (("genetic", "tab:blue"), ("genetic+ls", "tab:purple")):
        runs = sorted(entry["methods"][label]["runs"], key=lambda r: (r["cost"], r["seed"]))
        run = runs[len(runs) // 2]
        best = run["info"]["best_cost"]
        it = range(len(best))
        ax.plot(it, best, "-o", ms=3, c=colour,
                label=f"{label} best (seed {run['seed']})")
        ax.plot(it, run["info"]["mean_cost"], ":", c=colour, label=f"{label} mean")
    ax.axhline(entry["methods"]["heuristic"]["cost"], c="tab:orange", label="heuristic")
    ax.axhline(entry["methods"]["exact"]["cost"], c="k", ls="--", label="optimum (proven)")
    ax.axhline(entry["thesis"]["genetic"], c="tab:red", ls="-.", label="thesis GA")
    ax.set_xlabel("iteration")
    ax.set_ylabel("waypoints visited")
    ax.set_title(f"{name}: GA convergence (thesis parameters, Table 5.1)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(folder / f"{name}-convergence.png", dpi=120)
    plt.close(fig)
    picked = {m: d for m, d in entry["methods"].items() if "runs" not in d}
    for label in GENETIC:  # the median-cost run of each GA
        runs = sorted(entry["methods"][label]["runs"], key=lambda r: (r["cost"], r["seed"]))
        picked[label] = runs[len(runs) // 2]
    picked.update({p: d for p, d in entry["peers"].items() if "not_installed" not in d})
    for label, data in picked.items():
        result = covplan.CoverageResult(
            problem=problem, path=np.asarray(data["path"]), lower_bound=data["lower_bound"],
            status=covplan.Status(data["status"]),
            runtime_s=data["runtime_s"], method=label)
        ax = covplan.plot(result)
        ax.figure.savefig(folder / f"{name}-{label}.png", dpi=110, bbox_inches="tight")
        plt.close(ax.figure)


def _gap(cost: float, bound: int) -> str:
    return f"{(cost - bound) / bound:.1%}"


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.2f}"


def _time(seconds: float) -> str:
    return f"{seconds * 1e3:.3g} ms" if seconds < 1.0 else f"{seconds:.4g} s"
