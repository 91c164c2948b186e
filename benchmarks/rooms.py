"""rooms: verdicts in real nuclear-medicine rooms (uneven background, the patient next door, error
rates both ways) and memory and time against room area.

Verdict cases run on the thesis survey (4 x 4 m room, serpentine over the 5 x 5 waypoint grid at
0.05 m/s, SBM-20-like counter 2.9 cps per uSv/h, 0.1 m above the floor; bounds 0.3 m from the
walls, trigger 0.15 uSv/h at 1 m), counts simulated by ``radmap.simulate`` and judged by
``radmap.clearance``: each case once with the default model (background level chosen by the
order test, external sources beyond the walls) and once with today's former model (one constant
background, no external sources) as a second row. Room seeds start at ``--seed`` (30000 by
default; the design was tried on seeds 100-119). The size case plans (``radmap.plan_survey``)
and judges a clean room of each size in a child process and reads the child's peak resident
memory from the kernel (``os.wait4``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from typing import Any

import numpy as np

import radmap
from benchmarks.common import progress, table
from benchmarks.radmap import INNER, thesis_track

TRIGGER = 0.15
MODELS = {"default (spline + external)": {},
          "former (constant, no external)": {"background": "constant", "external_m": None}}
SIZES = ((4.0, 4.0), (8.0, 6.0), (10.0, 8.0), (20.0, 15.0))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rooms", type=int, default=40, help="rooms per case")
    parser.add_argument("--seed", type=int, default=30000, help="first room seed")
    parser.add_argument("--quick", action="store_true", help="two rooms per case, sizes 4x4 only")
    parser.add_argument("--cases", help="comma-separated cases (default: all)")
    parser.add_argument("--sizes", help="comma-separated WxH rooms for the size case, e.g. 10x8")
    parser.add_argument("--missions", type=int, default=0,
                        help="whole missions (later passes included) per mission case: a "
                             "source at 1.0x and 1.5x the trigger, the patient next door alone "
                             "and with a 0.3 spill (0: none)")
    parser.add_argument("--mission-cases", help="comma-separated mission cases (default: all "
                        "but clean)")
    parser.add_argument("--mission-timing", choices=("survey", "adaptive"), default="survey",
                        help="the missions' first-pass timing (default: survey)")
    parser.add_argument("--mission-speed", type=float, metavar="M_S",
                        help="the missions' speed_mps, the most the robot drives (default: the "
                        "thesis room's 0.05 m/s)")


def _profile(f: Any) -> radmap.BackgroundMap:
    """A background that varies along x over the 4 x 4 m room."""
    gx = np.linspace(0.0, 4.0, 161)
    return radmap.BackgroundMap(tuple(gx), (0.0, 4.0), (tuple(f(gx)),) * 2)


def _spill(rng: np.random.Generator, strength: float) -> list[tuple[float, float, float]]:
    """A source anywhere inside the bounds, corners and walls included."""
    return [(rng.uniform(INNER[0], INNER[1]), rng.uniform(INNER[2], INNER[3]), strength)]


#: An injected patient next door: 53 uSv/h at 1 m (370 MBq of F-18, AAPM TG-108), 1.5 m beyond
#: the east wall, a tenth through the wall; as the fit sees it, (x, y, dose at 1 m through it).
PATIENT_AT_1M, PATIENT_TRANSMISSION = 53.0, 0.1
PATIENT = (5.5, 2.0, PATIENT_AT_1M * PATIENT_TRANSMISSION)

#: case -> (background, truth from a room's generator, what the goal counts)
CASES: dict[str, tuple[Any, Any]] = {
    "uniform 0.10": (0.10, lambda rng: []),
    "step 0.10 / 0.16": (_profile(lambda x: np.where(x < 2.0, 0.10, 0.16)), lambda rng: []),
    "gradient 0.10 -> 0.16": (_profile(lambda x: 0.10 + 0.06 * x / 4.0), lambda rng: []),
    "0.5 m rise at a wall": (_profile(lambda x: 0.10 + 0.06 * np.exp(-(4.0 - x) / 0.5)),
                             lambda rng: []),
    "patient next door": (0.10, lambda rng: [PATIENT]),
    "step + 0.3 spill": (_profile(lambda x: np.where(x < 2.0, 0.10, 0.16)),
                         lambda rng: _spill(rng, 0.3)),
    "patient + 0.3 spill": (0.10, lambda rng: [PATIENT, *_spill(rng, 0.3)]),
    "spill at 1.0 x trigger": (0.10, lambda rng: _spill(rng, TRIGGER)),
    "spill at 1.5 x trigger": (0.10, lambda rng: _spill(rng, 1.5 * TRIGGER)),
}


def verdict_case(name: str, rooms: int, seed: int, model: dict[str, Any]) -> dict[str, Any]:
    background, truth_of = CASES[name]
    t, x, y = thesis_track()
    det = radmap.Detector()
    runs = []
    for k in range(rooms):
        rng = np.random.default_rng(seed + k)
        truth = truth_of(rng)
        meas = radmap.simulate(truth, det, t, x, y, seed=rng, background_usv_h=background)
        start = time.perf_counter()
        v = radmap.clearance(meas, det, INNER, TRIGGER, seed=seed + k, **model)
        inside = [s for s in truth if INNER[0] <= s[0] <= INNER[1] and INNER[2] <= s[1] <= INNER[3]]
        error = (min(float(np.hypot(f.x - inside[0][0], f.y - inside[0][1])) for f in v.fit.sources)
                 if inside and v.fit.sources else None)
        runs.append({"seed": seed + k, "truth": truth, "status": str(v.status),
                     "found": [[f.x, f.y, f.strength] for f in v.fit.sources],
                     "external": [e.to_dict() for e in v.fit.external],
                     "background_model": v.fit.background_model, "error_m": error,
                     "s": time.perf_counter() - start})
        progress("rooms", f"{name}: {k + 1}/{rooms}", transient=True)
    return {"case": name, "runs": runs, **_tally(runs)}


def _tally(runs: list[dict[str, Any]]) -> dict[str, Any]:
    return {
        "rooms": len(runs),
        "clean": sum(r["status"] == "clean" for r in runs),
        "contaminated": sum(r["status"] == "contaminated" for r in runs),
        "undetermined": sum(r["status"] == "undetermined" for r in runs),
        "source_inside": sum(bool(r["found"]) for r in runs),
        "external_east": sum(any(e["wall"] == "east" for e in r["external"]) for r in runs),
        "within_5cm": sum(r["error_m"] is not None and r["error_m"] <= 0.05 for r in runs),
        "median_s": float(np.median([r["s"] for r in runs])),
    }


_SIZE_CHILD = r"""
import json, sys, time
import numpy as np
import radmap
w, h = float(sys.argv[1]), float(sys.argv[2])
det = radmap.Detector()
bounds = (0.3, w - 0.3, 0.3, h - 0.3)
cols = np.arange(0.35, w - 0.3, 0.5)
route = [(x, y) for i, y in enumerate(np.arange(0.35, h - 0.3, 0.5))
         for x in (cols if i % 2 == 0 else cols[::-1])]
start = time.perf_counter()
survey = radmap.plan_survey(np.array(route), det, bounds, 0.15, seed=0)
plan_s = time.perf_counter() - start
meas = radmap.simulate([(w / 2 + 0.13, h / 2 + 0.07, 0.3)], det, survey.t, survey.x, survey.y,
                       seed=1)
start = time.perf_counter()
v = radmap.clearance(meas, det, bounds, 0.15, spacing_m=det.height_m, seed=0)
fit_s = time.perf_counter() - start
err = min((float(np.hypot(s.x - w / 2 - 0.13, s.y - h / 2 - 0.07)) for s in v.fit.sources),
          default=None)
print(json.dumps({"plan_s": plan_s, "decide_s": fit_s, "intervals": len(meas),
                  "survey_s": survey.duration_s, "status": str(v.status), "error_m": err}))
"""


def size_case(width: float, height: float) -> dict[str, Any]:
    """Plan and judge a ``width`` x ``height`` room in a child process; its peak memory."""
    child = subprocess.Popen([sys.executable, "-c", _SIZE_CHILD, str(width), str(height)],
                             stdout=subprocess.PIPE, text=True)
    try:
        out = child.stdout.read() if child.stdout else ""
        _, status, usage = os.wait4(child.pid, 0)
    except BaseException:  # interrupted (Ctrl-C, SIGTERM): the child is not left behind
        child.kill()
        child.wait()
        raise
    child.returncode = os.waitstatus_to_exitcode(status)
    row: dict[str, Any] = {"room": f"{width:g} x {height:g} m", "area_m2": width * height,
                           "peak_rss_mib": usage.ru_maxrss / 1024.0, "exit": child.returncode}
    if child.returncode == 0:
        row.update(json.loads(out.strip().splitlines()[-1]))
    return row


#: mission case -> the simulated truth from a room's generator (sources inside, dose at 1 m)
MISSION_CASES: dict[str, Any] = {
    "clean": lambda rng: [],
    "1.0 x trigger": lambda rng: _spill(rng, TRIGGER),
    "1.5 x trigger": lambda rng: _spill(rng, 1.5 * TRIGGER),
    "patient next door": lambda rng: [],
    "patient + 0.3 spill": lambda rng: _spill(rng, 0.3),
}


def mission_case(name: str, missions: int, seed: int, timing: str = "survey",
                 speed_mps: float | None = None) -> dict[str, Any]:
    """Whole missions (``radscan.run_scan``, the simulated robot, later passes as the mission
    plans them) of the shipped thesis room, its verdict over the bounds 0.3 m in from the walls,
    with the case's sources (the patient cases: 53 uSv/h at 1 m 1.5 m beyond the east wall, a
    tenth through), the first pass timed by ``timing`` (the scenario's ``"timing"``) and driven at
    most at ``speed_mps`` (None: the room's): each mission's verdict, passes, robot time, first
    alarm (adaptive timing) and found sources."""
    import tempfile

    from radscan import load_scenario, run_scan

    os.environ.setdefault("RADSCAN_PDF", "off")  # the browser's time is no part of a verdict
    thesis = load_scenario("thesis-room")
    speed = thesis.speed_mps if speed_mps is None else speed_mps
    base: dict[str, Any] = {**thesis.data, "speed_mps": speed}
    room = {**base["room"], "bounds": list(INNER)}
    patient = [{"x": PATIENT[0], "y": PATIENT[1], "strength": PATIENT_AT_1M,
                "transmission": PATIENT_TRANSMISSION}] if name.startswith("patient") else []
    runs = []
    for k in range(missions):
        rng = np.random.default_rng(seed + k)
        inside = MISSION_CASES[name](rng)
        sources = patient + [{"x": x, "y": y, "strength": q} for x, y, q in inside]
        progress("rooms", f"mission {name} {k + 1}/{missions}", transient=True)
        with tempfile.TemporaryDirectory() as out:
            report = run_scan(dict(base, room=room, sources=sources, timing=timing), out,
                              seed=seed + k).to_dict()
        found = [[f["x"], f["y"], f["strength"]] for f in report["sources"]]
        error = (min(float(np.hypot(f[0] - inside[0][0], f[1] - inside[0][1])) for f in found)
                 if inside and found else None)
        runs.append({"seed": seed + k, "truth": sources, "status": report["verdict"]["status"],
                     "found": found, "external": report.get("external_field", []),
                     "error_m": error, "passes": 1 + len(report["extra_passes"]),
                     "robot_s": report["duration_s"], "s": report["timing_s"].get("decide", 0.0),
                     "first_alarm_s": report.get("sequential", {}).get("first_alarm_s")})
    tally = _tally(runs)
    alarms = [r["first_alarm_s"] for r in runs if r["first_alarm_s"] is not None]
    return {"case": name, "timing": timing, "speed_mps": speed, "runs": runs, **tally,
            "mean_first_alarm_s": float(np.mean(alarms)) if alarms else None,
            "p90_robot_s": float(np.percentile([r["robot_s"] for r in runs], 90)) if runs else None,
            "median_passes": float(np.median([r["passes"] for r in runs])) if runs else None,
            "median_robot_s": float(np.median([r["robot_s"] for r in runs])) if runs else None}


def run(args: argparse.Namespace) -> dict[str, Any]:
    rooms = 2 if args.quick else args.rooms
    # an empty --cases or --sizes leaves that part out
    names = [n for n in args.cases.split(",") if n] if args.cases is not None else list(CASES)
    unknown = sorted(set(names) - set(CASES))
    if unknown:
        raise SystemExit(f"unknown case(s) {', '.join(unknown)}; known: {', '.join(CASES)}")
    results = [dict(verdict_case(name, rooms, args.seed, model), model=label)
               for name in names for label, model in MODELS.items()]
    if results:
        print(table(["case", "model", "rooms", "clean", "contam.", "undet.", "source inside",
                     "external east", "within 5 cm", "median s"],
                    [[r["case"], r["model"], r["rooms"], r["clean"], r["contaminated"],
                      r["undetermined"], r["source_inside"], r["external_east"], r["within_5cm"],
                      f"{r['median_s']:.2f}"] for r in results]))
    if args.sizes is not None:
        sizes = [tuple(float(v) for v in s.split("x")) for s in args.sizes.split(",") if s]
    else:
        sizes = list(SIZES[:1] if args.quick else SIZES)
    rows = []
    for w, h in sizes:
        progress("rooms", f"size {w:g} x {h:g} m ...")
        rows.append(size_case(w, h))
    if rows:
        print(table(["room", "area m2", "peak RSS MiB", "plan_survey s", "clearance s", "intervals",
                     "survey s", "verdict", "source error m"],
                    [[r["room"], r["area_m2"], f"{r['peak_rss_mib']:.0f}", _f(r.get("plan_s")),
                      _f(r.get("decide_s")), r.get("intervals", ""), _f(r.get("survey_s")),
                      r.get("status", f"exit {r['exit']}"), _f(r.get("error_m"), 3)]
                     for r in rows]))
    chosen = (args.mission_cases.split(",") if args.mission_cases is not None
              else [c for c in MISSION_CASES if c != "clean"])
    unknown = sorted(set(chosen) - set(MISSION_CASES))
    if unknown:
        raise SystemExit(f"unknown mission case(s) {', '.join(unknown)}; "
                         f"known: {', '.join(MISSION_CASES)}")
    missions = [mission_case(name, args.missions, args.seed, args.mission_timing,
                             args.mission_speed) for name in chosen if args.missions > 0]
    if missions:
        print(table(["mission case", "timing", "m/s", "missions", "clean", "contam.", "undet.",
                     "external east", "within 5 cm", "median passes", "median robot s",
                     "p90 robot s", "first alarm s"],
                    [[m["case"], m["timing"], m["speed_mps"], m["rooms"], m["clean"],
                      m["contaminated"], m["undetermined"], m["external_east"], m["within_5cm"],
                      m["median_passes"],
                      f"{m['median_robot_s']:.0f}", f"{m['p90_robot_s']:.0f}",
                      _f(m["mean_first_alarm_s"], 0)] for m in missions]))
    return {"suite": "rooms", "trigger": TRIGGER, "bounds": INNER, "seed": args.seed,
            "cases": results, "sizes": rows, "missions": missions}


def _f(value: Any, digits: int = 1) -> str:
    return "" if value is None else f"{value:.{digits}f}"
