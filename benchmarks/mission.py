"""Mission benchmark: whole scans (radscan) of the thesis room and of seeded rooms.

Three parts:

1. **The default scan** (``radscan scan`` on the shipped thesis room with its simulated F-18
   spill) run as a fresh process: once with empty numba compile caches (``NUMBA_CACHE_DIR`` a new
   folder: a fresh install), then ``--repeats`` times warm; wall time of the process, per-phase
   wall times from the report (plan: route and survey timing; drive; later passes; assess: the
   verdict after each pass; decide: the report), cells visited, the found source's distance
   from the spill.
2. **Seeded rooms** (``--rooms`` of each size: 4 x 4 m and 8 x 6 m, 0.5 m cells, 1-3 blocked
   blocks, every other room holding one source of 1-3 times the trigger anywhere on the free
   floor): verdict right (contaminated with a source, clean without), undetermined or wrong, with
   the Clopper-Pearson 95 % interval of the share right, and the located source's distance.
3. **Thesis constant speed against the planned survey** on the thesis room without a source, one
   pass each: the thesis drive (spline at 0.05 m/s) and the pass timed by ``radmap.plan_survey``:
   robot time, places where a trigger-level source is excluded, verdict; plus the constant speed
   radmap computes for the same guarantee (``baseline``, not driven).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from benchmarks.common import progress, table

ROOT = Path(__file__).resolve().parents[1]
SIZES = {"4x4": (4.0, 4.0), "8x6": (8.0, 6.0)}
CELL_M = 0.5
TRIGGER = 0.15


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=5, help="warm default scans (median)")
    parser.add_argument("--rooms", type=int, default=10, help="seeded rooms per size")
    parser.add_argument("--first-seed", type=int, default=0, help="seed of the first room")
    parser.add_argument("--sizes", nargs="+", default=list(SIZES), choices=list(SIZES),
                        help="room sizes of part 2")
    parser.add_argument("--speed", type=float, default=0.1,
                        help="top speed of the seeded rooms' scans, m/s (the thesis robot's "
                             "wheels allow 0.2)")
    parser.add_argument("--skip-default", action="store_true", help="leave out part 1")
    parser.add_argument("--skip-thesis", action="store_true", help="leave out part 3")


def run(args: argparse.Namespace) -> dict[str, Any]:
    report: dict[str, Any] = {"suite": "mission"}
    if not args.skip_default:
        report["default_scan"] = _default_scans(args.repeats)
        _print_default(report["default_scan"])
    report["rooms"] = _seeded_rooms(range(args.first_seed, args.first_seed + args.rooms),
                                    args.sizes, args.speed)
    _print_rooms(report["rooms"])
    if not args.skip_thesis:
        report["thesis_vs_planned"] = _thesis_vs_planned()
        _print_thesis(report["thesis_vs_planned"])
    return report


# --- part 1 ---------------------------------------------------------------------------------------
def _scan_process(out: Path, cache: Path) -> tuple[float, float, dict[str, Any], str]:
    """Wall and CPU seconds (user + system) of one ``radscan scan`` process, its report, stdout."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache),
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    cpu0, t0 = os.times(), time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "radscan", "scan", "--out", str(out), "--seed",
                          "0", "--no-db", "--quiet"], cwd=ROOT, env=env, capture_output=True,
                         text=True, check=True)
    wall, cpu1 = time.perf_counter() - t0, os.times()
    cpu = (cpu1.children_user - cpu0.children_user) + (cpu1.children_system
                                                       - cpu0.children_system)
    return wall, cpu, json.loads((out / "report.json").read_text()), run.stdout


def _default_scans(repeats: int) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        progress("mission", "default scan, cold compile caches ...")
        cold_wall, cold_cpu, cold, stdout = _scan_process(tmp / "cold", tmp / "numba-cache")
        runs = []
        for i in range(repeats):
            progress("mission", f"default scan, warm {i + 1}/{repeats} ...", transient=True)
            runs.append(_scan_process(tmp / f"warm{i}", tmp / "numba-cache"))
    walls, cpus, reports = [r[0] for r in runs], [r[1] for r in runs], [r[2] for r in runs]
    spill = cold["simulation"]["sources"][0]
    errors = [math.hypot(r["sources"][0]["x"] - spill["x"], r["sources"][0]["y"] - spill["y"])
              if r["sources"] else math.inf for r in reports]
    return {
        "cold_wall_s": cold_wall, "cold_cpu_s": cold_cpu, "cold_timing_s": cold["timing_s"],
        "stdout": stdout,
        "warm_wall_s": {"median": statistics.median(walls), "min": min(walls), "max": max(walls)},
        "warm_cpu_s": {"median": statistics.median(cpus), "min": min(cpus), "max": max(cpus)},
        "warm_timing_s": {k: statistics.median(r["timing_s"].get(k, 0.0) for r in reports)
                          for k in reports[0]["timing_s"]},
        "verdicts": [r["verdict"]["status"] for r in reports],
        "cells": [(r["coverage"]["cells_visited"], r["coverage"]["cells_required"])
                  for r in reports],
        "source_error_m": errors, "robot_time_s": reports[0]["duration_s"],
        "sources": [r["sources"] for r in reports],
    }


def _print_default(d: dict[str, Any]) -> None:
    print("default scan (thesis room, simulated F-18 spill), fresh process each, seed 0:")
    rows = [["cold (empty numba cache)", d["cold_wall_s"], d["cold_cpu_s"],
             *_phases(d["cold_timing_s"])],
            [f"warm (median of {len(d['verdicts'])})", d["warm_wall_s"]["median"],
             d["warm_cpu_s"]["median"], *_phases(d["warm_timing_s"])]]
    print(table(["run", "wall s", "CPU s", "plan s", "drive s", "later passes s", "assess s",
                 "decide s"], rows))
    w = d["warm_wall_s"]
    print(f"warm wall min {w['min']:.1f} s, max {w['max']:.1f} s; robot time "
          f"{d['robot_time_s']:.0f} s; cells {d['cells'][0][0]}/{d['cells'][0][1]}; "
          f"verdicts {sorted(set(d['verdicts']))}; spill located within "
          f"{max(d['source_error_m']) * 100:.1f} cm (largest of the warm runs)\n")


def _phases(timing: dict[str, float]) -> list[float]:
    return [timing.get(k, 0.0) for k in ("plan", "drive", "second_pass", "assess", "decide")]


# --- part 2 ---------------------------------------------------------------------------------------
def seeded_room(size: str, seed: int, speed: float) -> dict[str, Any]:
    """The scenario of seeded room ``seed`` of ``size``: blocked blocks, one source every other
    seed (1-3 times the trigger, on the free floor), the corners free as start and goal."""
    rng = np.random.default_rng(seed)
    width, height = SIZES[size]
    rows, cols = int(height / CELL_M) - 1, int(width / CELL_M) - 1
    free = np.ones((rows, cols), dtype=bool)
    for _ in range(rng.integers(1, 4)):
        h, w = rng.integers(1, 3), rng.integers(1, 4)
        r, c = rng.integers(1, rows - h), rng.integers(1, cols - w)
        free[r:r + h, c:c + w] = False
    import covplan

    grid = covplan.Grid(free, CELL_M, CELL_M, (CELL_M, CELL_M))
    if not covplan.graph.reachable_mask(free, (0, 0))[rows - 1, cols - 1] or \
            (free & ~covplan.graph.reachable_mask(free, (0, 0))).any():
        return seeded_room(size, seed + 1000, speed)  # a block cut the room: draw again
    scenario: dict[str, Any] = {
        "name": f"seeded {size} #{seed}",
        "room": {"width_m": width, "height_m": height, "cell_m": CELL_M,
                 "blocked": [[int(r), int(c)] for r, c in np.argwhere(~free)],
                 "start": [0, 0], "goal": [rows - 1, cols - 1]},
        "trigger": TRIGGER, "speed_mps": speed, "isotope": "F-18", "sources": [],
    }
    if seed % 2 == 0:
        while True:  # uniform on the floor outside the blocked cells' squares
            x, y = rng.uniform(0.1, width - 0.1), rng.uniform(0.1, height - 0.1)
            row, col = grid.to_cell((x, y), clip=False)[0]
            cell = (int(row), int(col))
            if not grid.contains(cell) or grid.is_free(cell):
                break
        scenario["sources"] = [{"x": round(float(x), 3), "y": round(float(y), 3),
                                "strength": round(float(rng.uniform(1, 3) * TRIGGER), 3)}]
    return scenario


def _seeded_rooms(seeds: range, sizes: list[str], speed: float) -> list[dict[str, Any]]:
    from radscan import run_scan

    out = []
    with tempfile.TemporaryDirectory() as folder:
        for size in sizes:
            for seed in seeds:
                progress("mission", f"room {size} seed {seed} ...", transient=True)
                scenario = seeded_room(size, seed, speed)
                t0 = time.perf_counter()
                report = run_scan(scenario, Path(folder) / f"{size}-{seed}", seed=seed).data
                wall = time.perf_counter() - t0
                truth = scenario["sources"]
                status = report["verdict"]["status"]
                want = "contaminated" if truth else "clean"
                error = None
                if truth and report["sources"]:
                    error = min(math.hypot(s["x"] - truth[0]["x"], s["y"] - truth[0]["y"])
                                for s in report["sources"])
                out.append({"size": size, "seed": seed, "truth": truth, "status": status,
                            "right": status == want, "wrong": status not in (want,
                                                                                "undetermined"),
                            "found": report["sources"], "error_m": error, "wall_s": wall,
                            "timing_s": report["timing_s"], "robot_s": report["duration_s"],
                            "cells": [report["coverage"]["cells_visited"],
                                      report["coverage"]["cells_required"]],
                            "extra_passes": len(report["extra_passes"])})
    return out


def _interval(k: int, n: int) -> tuple[float, float]:
    """Clopper-Pearson 95 % interval of a share k / n."""
    lo = 0.0 if k == 0 else float(stats.beta.ppf(0.025, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(0.975, k + 1, n - k))
    return lo, hi


def _print_rooms(rooms: list[dict[str, Any]]) -> None:
    print("seeded rooms (0.5 m cells, blocked blocks; source 1-3 x trigger every other room):")
    rows = []
    groups = sorted({(r["size"], bool(r["truth"])) for r in rooms})
    for size, has in [*groups, ("all", None)]:
        sel = [r for r in rooms if (size == "all" or r["size"] == size)
               and (has is None or bool(r["truth"]) == has)]
        if not sel:
            continue
        k, n = sum(r["right"] for r in sel), len(sel)
        lo, hi = _interval(k, n)
        errors = [r["error_m"] for r in sel if r["error_m"] is not None]
        rows.append([size, "-" if has is None else ("source" if has else "none"), n, k,
                     sum(r["status"] == "undetermined" for r in sel),
                     sum(r["wrong"] for r in sel), f"{k / n:.0%} ({lo:.0%}-{hi:.0%})",
                     max(errors) * 100 if errors else None,
                     sum(e <= 0.10 for e in errors) if errors else None,
                     statistics.median(r["wall_s"] for r in sel),
                     statistics.median(r["robot_s"] for r in sel)])
    print(table(["size", "truth", "rooms", "right", "undet.", "wrong", "right (95 % CI)",
                 "max err cm", "<=10 cm", "wall s", "robot s"], rows))
    print()


# --- part 3 ---------------------------------------------------------------------------------------
def _thesis_vs_planned() -> dict[str, Any]:
    from radscan import load_scenario, run_scan

    base = load_scenario().data | {"sources": [], "second_pass": False}
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as folder:
        for timing in ("constant", "survey"):
            progress("mission", f"thesis room, {timing} timing ...", transient=True)
            report = run_scan(base | {"timing": timing}, Path(folder) / timing, seed=0).data
            v = report["verdict"]
            out[timing] = {"robot_s": report["duration_s"], "status": v["status"],
                           "places_cleared": v["places_cleared"], "places": v["places"],
                           "max_detection_limit": v["max_detection_limit"],
                           "survey": report["survey"]}
    return out


def _print_thesis(d: dict[str, Any]) -> None:
    print("thesis room without a source, one pass: thesis constant speed against the survey "
          "timed to the detection limit (trigger 0.15 uSv/h at 1 m):")
    survey = d["survey"]["survey"]
    rows = [[name, r["robot_s"], f"{r['places_cleared']}/{r['places']}",
             r["max_detection_limit"], r["status"]]
            for name, r in (("thesis: spline at 0.05 m/s", d["constant"]),
                            ("radmap.plan_survey timing", d["survey"]))]
    rows.append([f"constant {survey['constant_speed_mps']:.4f} m/s, same guarantee (not driven)",
                 survey["constant_duration_s"], "-", None, "-"])
    rows.append([f"constant speed + {survey['baseline_dwells']} stops, same guarantee "
                 "(not driven)", survey["baseline_duration_s"], "-", None, "-"])
    print(table(["drive", "robot s", "places cleared", "max S_D", "verdict"], rows))
