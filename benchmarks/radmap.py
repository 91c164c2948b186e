"""radmap: source localisation, model order, clearance error rates, dose map, timed surveys.

Seeded rooms on the thesis survey (4 x 4 m room, serpentine over the 5 x 5 waypoint grid 0.67 m
apart at 0.05 m/s, SBM-20-like counter 2.9 cps per uSv/h, 190 us dead time, 0.1 uSv/h background,
0.1 m above the floor, 1 s counting intervals): sources placed uniformly 0.3 m or more from the
walls, counts simulated by ``radmap.simulate``, fitted by ``radmap.locate_sources``. Rooms use
seeds disjoint from the ones the design was tried on (exploration used 100-119, 1000-1079,
5000-5039); ``--seed`` moves them. Published figures are quoted beside ours, labelled as quoted.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

import covplan
import radmap
from benchmarks.common import pyplot, table, timed
from radscan.planning import later_pass, later_pass_cells

SPEED = 0.05
ROOM = (0.0, 4.0, 0.0, 4.0)
INNER = (0.3, 3.7, 0.3, 3.7)  # where the thesis survey can certify (0.3 m from walls)
QUOTED = [
    ("Zhang et al., Sensors 2025 25(15):4736, NaI + multi-kernel GP", "1 source: 10 cm; 2: 15 cm"),
    ("Lee et al. 2018, Compton camera on a ground robot", "0.2 m"),
    ("issue 15 reference fit on this survey (0.3 / 0.1 uSv/h)", "about 2 cm / 6 cm"),
    ("issue 15: certifiable within 0.3 m of the walls", "about 0.11 uSv/h at 1 m"),
]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rooms", type=int, default=30, help="rooms per single-source case")
    parser.add_argument("--seed", type=int, default=20000, help="first room seed")
    parser.add_argument("--quick", action="store_true", help="one room per case (smoke run)")
    parser.add_argument("--no-survey", action="store_true", help="skip the survey planning")
    parser.add_argument("--plot", type=Path, help="write the dose-map figure here (a folder)")


def thesis_route() -> np.ndarray:
    """The 5 x 5 serpentine of the thesis room (waypoints 0.67 .. 3.35 m)."""
    xs = 0.67 * np.arange(1, 6)
    pts = []
    for r in range(5):
        pts += [(x, xs[r]) for x in (xs if r % 2 == 0 else xs[::-1])]
    return np.array(pts)


def thesis_track(speed: float = SPEED) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    route = thesis_route()
    d = np.r_[0.0, np.cumsum(np.hypot(*np.diff(route, axis=0).T))]
    return d / speed, route[:, 0], route[:, 1]


def _sources(rng: np.random.Generator, strengths: list[float], min_sep: float = 0.0,
             box: tuple[float, float, float, float] = INNER) -> list[tuple[float, float, float]]:
    while True:
        pts = np.column_stack([rng.uniform(box[0], box[1], len(strengths)),
                               rng.uniform(box[2], box[3], len(strengths))])
        if len(pts) < 2 or min(np.hypot(*(p - q)) for p, q in
                               itertools.combinations(pts, 2)) >= min_sep:
            return [(float(x), float(y), s) for (x, y), s in zip(pts, strengths, strict=True)]


def _match(fit: radmap.SourceFit, truth: list[tuple[float, float, float]]) -> list[dict]:
    """Pair fitted and true sources by least total distance (all permutations; k <= 3)."""
    found = fit.sources
    best: tuple[float, list[tuple[int, int]]] = (math.inf, [])
    for perm in itertools.permutations(range(len(found)), min(len(found), len(truth))):
        pairs = list(zip(range(len(truth)), perm, strict=False))
        cost = sum(math.hypot(found[j].x - truth[i][0], found[j].y - truth[i][1])
                   for i, j in pairs)
        if cost < best[0]:
            best = (cost, pairs)
    out = []
    for i, j in best[1]:
        s, (x, y, strength) = found[j], truth[i]
        e = np.array([s.x - x, s.y - y])
        out.append({
            "truth": [x, y, strength], "fit": [s.x, s.y, s.strength],
            "pos_err_m": float(np.hypot(*e)), "strength_rel_err": abs(s.strength - strength)
            / strength,
            "in_ellipse": bool(e @ np.linalg.solve(s.cov[:2, :2], e) <= stats.chi2(2).ppf(0.95)),
        })
    return out


def localisation_case(name: str, strengths: list[float], rooms: int, seed: int,
                      det: radmap.Detector, min_sep: float = 0.0, naive: bool = False,
                      box: tuple[float, float, float, float] = INNER) -> dict[str, Any]:
    t, x, y = thesis_track()
    out: dict[str, Any] = {"name": name, "strengths": strengths, "rooms": []}
    for k in range(rooms):
        rng = np.random.default_rng(seed + k)
        truth = _sources(rng, strengths, min_sep, box)
        meas = radmap.simulate(truth, det, t, x, y, seed=rng)
        start = time.perf_counter()
        fit = radmap.locate_sources(meas, det, ROOM, max_sources=3, seed=seed + k)
        room = {"seed": seed + k, "fit_s": time.perf_counter() - start,
                "n_found": len(fit.sources), "pairs": _match(fit, truth), "truth": truth,
                "fit": fit.to_dict()}
        if naive:
            no_dt = radmap.Detector(det.cps_per_usv_h, 0.0, det.background_usv_h, det.height_m)
            nf = radmap.locate_sources(meas, no_dt, ROOM, max_sources=3, seed=seed + k)
            room["naive_pairs"] = _match(nf, truth)
        out["rooms"].append(room)
    pairs = [p for r in out["rooms"] for p in r["pairs"]]
    out["right_order"] = sum(r["n_found"] == len(strengths) for r in out["rooms"])
    out["median_pos_err_m"] = float(np.median([p["pos_err_m"] for p in pairs])) if pairs else None
    out["median_strength_err"] = (float(np.median([p["strength_rel_err"] for p in pairs]))
                                  if pairs else None)
    out["ellipse_coverage"] = float(np.mean([p["in_ellipse"] for p in pairs])) if pairs else None
    out["median_fit_s"] = float(np.median([r["fit_s"] for r in out["rooms"]]))
    if naive:
        npairs = [p for r in out["rooms"] for p in r["naive_pairs"]]
        out["median_strength_err_no_dead_time"] = float(
            np.median([p["strength_rel_err"] for p in npairs]))
        out["strength_bias"] = float(np.median(
            [p["fit"][2] / p["truth"][2] - 1 for p in pairs]))
        out["strength_bias_no_dead_time"] = float(np.median(
            [p["fit"][2] / p["truth"][2] - 1 for p in npairs]))
    return out


def clearance_case(rooms: int, seed: int, det: radmap.Detector, trigger: float) -> dict[str, Any]:
    t, x, y = thesis_track()
    out: dict[str, Any] = {"trigger": trigger, "bounds": INNER, "clean_rooms": [],
                           "trigger_rooms": []}
    for k in range(rooms):
        rng = np.random.default_rng(seed + k)
        for kind, truth in (("clean_rooms", []), ("trigger_rooms", _sources(rng, [trigger]))):
            meas = radmap.simulate(truth, det, t, x, y, seed=rng)
            start = time.perf_counter()
            v = radmap.clearance(meas, det, INNER, trigger, seed=seed + k)
            out[kind].append({"seed": seed + k, "truth": truth, "status": v.status,
                              "n_found": len(v.fit.sources), "s": time.perf_counter() - start,
                              "max_detection_limit": float(v.detection_limit.max())})
    for kind in ("clean_rooms", "trigger_rooms"):
        out[f"{kind}_clean"] = sum(r["status"] == "clean" for r in out[kind])
        out[f"{kind}_contaminated"] = sum(r["status"] == "contaminated" for r in out[kind])
    out["clean_rooms_with_a_source_found"] = sum(r["n_found"] > 0 for r in out["clean_rooms"])
    out["median_s"] = float(np.median([r["s"] for r in out["clean_rooms"]]))
    return out


def spill_case(rooms: int, seed: int, det: radmap.Detector) -> dict[str, Any]:
    """A spill: 0.4 uSv/h at 1 m spread evenly over a 0.4 m disc (25 points)."""
    t, x, y = thesis_track()
    out: dict[str, Any] = {"rooms": []}
    for k in range(rooms):
        rng = np.random.default_rng(seed + k)
        cx, cy = rng.uniform(0.8, 3.2, 2)
        ang, rad = rng.uniform(0, 2 * np.pi, 25), 0.2 * np.sqrt(rng.uniform(0, 1, 25))
        truth = [(cx + r * math.cos(a), cy + r * math.sin(a), 0.4 / 25)
                 for a, r in zip(ang, rad, strict=True)]
        meas = radmap.simulate(truth, det, t, x, y, seed=rng)
        lat = radmap.fit_lattice(meas, det, ROOM)
        w = lat.strength / max(lat.total_strength, 1e-12)
        point = radmap.locate_sources(meas, det, ROOM, seed=seed + k)
        out["rooms"].append({
            "centre": [cx, cy], "lattice_total": lat.total_strength,
            "lattice_centroid_err_m": float(np.hypot(w @ lat.x - cx, w @ lat.y - cy)),
            "lattice_s": lat.runtime_s, "status": lat.status,
            "point_sources": len(point.sources),
            "point_total": sum(s.strength for s in point.sources),
        })
    r = out["rooms"]
    out["median_total_err"] = float(np.median([abs(v["lattice_total"] - 0.4) / 0.4 for v in r]))
    out["median_centroid_err_m"] = float(np.median([v["lattice_centroid_err_m"] for v in r]))
    out["median_point_total_err"] = float(np.median([abs(v["point_total"] - 0.4) / 0.4
                                                     for v in r]))
    out["median_lattice_s"] = float(np.median([v["lattice_s"] for v in r]))
    return out


def survey_case(det: radmap.Detector, trigger: float, seed: int, checks: int) -> dict[str, Any]:
    """plan_survey for ``trigger`` with bounds 0.2 m from the walls, checked by simulation."""
    bounds = (0.2, 3.8, 0.2, 3.8)
    start = time.perf_counter()
    s = radmap.plan_survey(thesis_route(), det, bounds, trigger, n_sim=300, seed=seed)
    plan_s = time.perf_counter() - start
    out: dict[str, Any] = {"trigger": trigger, "bounds": bounds, "duration_s": s.duration_s,
                           "baseline_duration_s": s.baseline_duration_s,
                           "baseline_dwells": s.baseline_dwells,
                           "constant_duration_s": s.constant_duration_s,
                           "constant_speed_mps": s.constant_speed_mps,
                           "verified_margin": s.verified_margin,
                           "places_added": s.places_added,
                           "ratio": s.duration_s / s.baseline_duration_s,
                           "thesis_duration_s": float(thesis_track()[0][-1]),
                           "threshold": s.threshold, "plan_s": plan_s, "track": s.to_dict()}
    # counts per interval of at most 10 s, cut at the track's knots (pieces of <= 0.1 m)
    corners = [(bx, by) for bx in bounds[:2] for by in bounds[2:]]
    walls = [(2.0, bounds[2]), (2.0, bounds[3]), (bounds[0], 2.0), (bounds[1], 2.0)]
    caught = 0
    tries = 0
    for k in range(checks):
        rng = np.random.default_rng(seed + 1000 + k)
        for px, py in (corners + walls):
            meas = radmap.simulate([(px, py, trigger)], det, s.t, s.x, s.y, interval_s=10.0,
                                   seed=rng)
            fit = radmap.locate_sources(meas, det, bounds, max_sources=1, seed=k)
            caught += len(fit.sources) > 0
            tries += 1
    clean = 0
    for k in range(checks * 2):
        meas = radmap.simulate([], det, s.t, s.x, s.y, interval_s=10.0, seed=seed + 2000 + k)
        clean += radmap.clearance(meas, det, bounds, trigger, max_sources=1, seed=k,
                                  spacing_m=0.1).status == "clean"
    out.update(detected=caught, detect_tries=tries, clean_passed=clean, clean_tries=checks * 2)
    # adaptive second pass after the thesis survey of a clean room
    t, x, y = thesis_track()
    first = radmap.simulate([], det, t, x, y, seed=seed + 3000)
    v = radmap.clearance(first, det, bounds, trigger, max_sources=1, seed=seed, spacing_m=0.1)
    # the application's later pass on a grid of 0.5 m cells (radmap.second_pass's tiles before
    # it was merged into radscan.planning): the cells nearest the open places, walked cell to cell
    grid = covplan.Grid.from_room(width=4.0, height=4.0, dx=0.5, dy=0.5)
    cells = later_pass_cells(grid, grid.free, v.undetermined_x, v.undetermined_y)
    row, col = grid.to_cell((x[-1], y[-1]))[0]
    walk = later_pass(grid, cells, (int(row), int(col)), seed=seed)
    plan2 = radmap.plan_survey(grid.to_world(walk.path), det, bounds, trigger, n_sim=300,
                               seed=seed, places=(v.undetermined_x, v.undetermined_y))
    second = radmap.simulate([], det, plan2.t + t[-1], plan2.x, plan2.y, interval_s=10.0,
                             seed=seed + 3001)
    both = radmap.clearance(radmap.Measurements.concat(first, second), det, bounds, trigger,
                            max_sources=1, seed=seed, spacing_m=0.1)
    out["second_pass"] = {"first_status": v.status, "open_places": int((~v.cleared).sum()),
                          "cells": len(cells), "route_m": walk.length_m,
                          "route": walk.path.tolist(),
                          "duration_s": plan2.duration_s, "status_after": both.status,
                          "total_s": float(t[-1]) + plan2.duration_s}
    return out


def run(args: argparse.Namespace) -> dict[str, Any]:
    det = radmap.Detector(cps_per_usv_h=2.9, dead_time_s=190e-6, background_usv_h=0.1,
                          height_m=0.1)
    n = 1 if args.quick else args.rooms
    n10 = 1 if args.quick else 10
    seed = args.seed
    report: dict[str, Any] = {"detector": dataclasses.asdict(det),
                              "rooms_per_case": n, "quoted": QUOTED, "machine":
                              "shared 2-core machine; timings are medians and disturbed"}
    on_line = (0.67, 3.35, 2.01, 2.01)  # on the middle row of the serpentine
    cases = [
        ("1 x 0.3", [0.3], n, 0.0, False, INNER),
        ("2 x (0.3, 0.2), >= 1.2 m apart", [0.3, 0.2], n10, 1.2, False, INNER),
        ("1 x 5", [5.0], n10, 0.0, True, INNER),
        ("1 x 5 on the track (dead time)", [5.0], n10, 0.0, True, on_line),
        ("1 x 0.03", [0.03], n10, 0.0, False, INNER),
        ("1 x 0.1", [0.1], n10, 0.0, False, INNER),
        ("3 x (1, 0.5, 0.3), >= 1.0 m apart", [1.0, 0.5, 0.3], n10, 1.0, False, INNER),
        ("0 sources", [], n, 0.0, False, INNER),
    ]
    rows = []
    report["localisation"] = []
    for i, (name, strengths, rooms, sep, naive, box) in enumerate(cases):
        c = localisation_case(name, strengths, rooms, seed + 100 * i, det, sep, naive, box)
        report["localisation"].append(c)
        rows.append([name, rooms, f"{c['right_order']}/{rooms}",
                     None if c["median_pos_err_m"] is None else 100 * c["median_pos_err_m"],
                     None if c["median_strength_err"] is None else 100 * c["median_strength_err"],
                     None if c["ellipse_coverage"] is None else 100 * c["ellipse_coverage"],
                     c["median_fit_s"]])
    print(table(["case", "rooms", "right order", "median pos err cm", "median |dS|/S %",
                 "in 95% ellipse %", "fit s (median)"], rows))
    for dt in report["localisation"][2:4]:
        print(f"{dt['name']}: median strength bias {100 * dt['strength_bias']:+.1f} % with the "
              f"dead-time model, {100 * dt['strength_bias_no_dead_time']:+.1f} % without it")
    t, x, y = thesis_track()
    meas = radmap.simulate([(2.1, 1.7, 0.3)], det, t, x, y, seed=seed)
    repeats = 1 if args.quick else 7
    _, timing = timed(lambda: radmap.locate_sources(meas, det, ROOM), repeats=repeats)
    report["fit_time_s"] = {"intervals": len(meas), "repeats": repeats, **timing}
    print(f"locate_sources on {len(meas)} intervals: median {timing['median']:.3f} s "
          f"(min {timing['min']:.3f}, max {timing['max']:.3f}; {repeats} repeats)")
    cl = clearance_case(n, seed + 5000, det, 0.15)
    report["clearance"] = cl
    print(f"\nclearance, trigger 0.15, bounds 0.3 m from the walls: clean rooms "
          f"'clean' {cl['clean_rooms_clean']}/{n} (contaminated {cl['clean_rooms_contaminated']}); "
          f"rooms with a 0.15 source 'clean' {cl['trigger_rooms_clean']}/{n} "
          f"(contaminated {cl['trigger_rooms_contaminated']}); median {cl['median_s']:.2f} s")
    sp = spill_case(1 if args.quick else 10, seed + 6000, det)
    report["spill"] = sp
    print(f"spill 0.4 uSv/h over a 0.4 m disc, lattice fit: median total error "
          f"{100 * sp['median_total_err']:.1f} %, centroid {100 * sp['median_centroid_err_m']:.1f}"
          f" cm, {sp['median_lattice_s']:.2f} s; point fit total error "
          f"{100 * sp['median_point_total_err']:.1f} %")
    if not args.no_survey:
        sv = survey_case(det, 0.05, seed + 7000, 1 if args.quick else 5)
        report["survey"] = sv
        print(table(["survey (trigger 0.05, 0.2 m from walls)", "duration s"], [
            ["thesis 0.05 m/s (no guarantee)", sv["thesis_duration_s"]],
            [f"best constant speed {1000 * sv['constant_speed_mps']:.2f} mm/s, no stops",
             sv["constant_duration_s"]],
            [f"constant speed with {sv['baseline_dwells']} stops (baseline)",
             sv["baseline_duration_s"]],
            [f"planned (LP), {sv['ratio']:.2f} of baseline", sv["duration_s"]],
        ]))
        print(f"verified on a 4x finer lattice: least margin {sv['verified_margin']:.3f}, "
              f"{sv['places_added']} places added")
        print(f"check: wall/corner trigger sources detected {sv['detected']}/{sv['detect_tries']}"
              f", clean rooms 'clean' {sv['clean_passed']}/{sv['clean_tries']}; "
              f"planning {sv['plan_s']:.1f} s")
        p2 = sv["second_pass"]
        print(f"second pass after the thesis survey of a clean room: first verdict "
              f"{p2['first_status']} ({p2['open_places']} open places), {p2['cells']} cells, "
              f"route {p2['route_m']:.1f} m, planned {p2['duration_s']:.0f} s; verdict on both "
              f"passes {p2['status_after']} (total {p2['total_s']:.0f} s)")
    print("\nquoted (not measured here):")
    print(table(["source", "figure"], QUOTED))
    if args.plot is not None:
        plt = pyplot()
        args.plot.mkdir(parents=True, exist_ok=True)
        fit = radmap.locate_sources(meas, det, ROOM)
        ax = radmap.plot_dose_map(radmap.dose_map(fit, det, ROOM), meas, fit)
        ax.figure.savefig(args.plot / "radmap_dose.png", dpi=120)
        plt.close(ax.figure)
    return report
