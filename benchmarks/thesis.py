"""Thesis planning benchmark: Tables 5.2-5.5 reproduced on the four thesis grids."""

from __future__ import annotations

import argparse
import sys
from typing import Any

import covplan
from benchmarks.common import table, timed

METHODS = ["heuristic", "exact"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per method (median)")
    parser.add_argument("--instances", nargs="*", default=None, help="subset of instance names")


def run(args: argparse.Namespace) -> dict[str, Any]:
    names = args.instances or covplan.instances()
    report: dict[str, Any] = {"suite": "thesis", "repeats": args.repeats, "instances": []}
    rows = []
    for name in names:
        print(f"[thesis] {name} ...", file=sys.stderr, flush=True)
        problem = covplan.load_instance(name)
        info = covplan.instance_info(name)
        entry: dict[str, Any] = {
            "name": name, "free_cells": problem.n_cells,
            "lower_bound": covplan.lower_bound(problem),
            "reconstructed": info["reconstructed"], "thesis": info["thesis"], "methods": {},
        }
        for method in METHODS:
            result, times = timed(lambda m=method, p=problem: covplan.solve(p, method=m, seed=0),
                                  repeats=args.repeats)
            entry["methods"][method] = {**result.to_dict(), "time_s": times}
        report["instances"].append(entry)
        heuristic, exact = entry["methods"]["heuristic"], entry["methods"]["exact"]
        rows.append([
            name + ("*" if info["reconstructed"] else ""), problem.n_cells, entry["lower_bound"],
            info["thesis"]["heuristic"], info["thesis"]["genetic"], heuristic["cost"],
            _ms(heuristic["time_s"]["median"]), exact["cost"], "yes" if exact["optimal"] else "no",
            f"{_ms(exact['time_s']['median'])} ({_ms(exact['time_s']['min'])}-"
            f"{_ms(exact['time_s']['max'])})",
        ])
    print(table(["grid", "free", "bound", "thesis heur", "thesis GA", "heuristic", "heur ms",
                 "exact", "proven", "exact ms median (min-max)"], rows))
    print("* layout reconstructed from the thesis's description (its figure did not survive); "
          f"times are medians of {args.repeats} warm runs on this machine")
    return report


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.2f}"
