"""department: the shipped department (four rooms off a corridor, one F-18 source of 0.3 uSv/h
at 1 m in uptake 1) surveyed in one mission, seed after seed.

Per seed: every room's verdict (right when the source's room is contaminated and no other is;
clean or undetermined both count as right for a room without a source, as issue 32 states), the
distance of the found source from the true one, the planning time (the department's order and
drives, and each room's coverage plan and survey timing, the wall seconds the rooms' reports
record for their "plan" phase), and the robot time (surveys and drives between rooms). Once,
``--separate`` also surveys each room on its own (the same map room, start and goal the room's
first and last free waypoint, the robot placed in it) and compares the robot times. The
simulated robot; about a minute of wall time per room on one free core. No report.pdf is
printed (``RADSCAN_PDF=off`` unless set): the browser's time is no part of what is measured.

Results (2026-12-22, seeds 0-9, ``--seeds 1 --separate``, then ``--seeds 3 --seed 1``, then
``--seeds 6 --seed 4``, at a load of 1-3 on 2 cores): every room's verdict right on all 10 seeds
(uptake 1 contaminated, the source 0.6-1.8 cm off; injection room and hot lab clean; uptake 2,
2 m from the source, clean on 7 and undetermined on seeds 1, 3 and 9); robot time 6809-9195 s,
of which 387 s the corridor; the order and the drives planned in 0.03-0.11 s, but the rooms'
survey plans (``radmap.plan_survey``, the default ``"timing": "survey"``) took 5-38 s each and
26-71 s for the four (the 2 s goal for the whole ward is met only with ``"timing":
"constant"``: about 1 s from loading to the last room's walk); seed 0's department scan 8277 s
against 6604 s for the four rooms surveyed alone, 1.25x (goal 3x).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import tempfile
import time
from typing import Any

from benchmarks.common import progress, table

TRUE_ROOM = "uptake 1"
#: Timings of the ward's plan (a median of at least 5, as the suite's timings are).
PLAN_REPEATS = 5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", type=int, default=2, help="department scans (seeds)")
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    parser.add_argument("--separate", action="store_true",
                        help="also survey each room on its own once (seed --seed)")


def run(args: argparse.Namespace) -> dict[str, Any]:
    os.environ.setdefault("RADSCAN_PDF", "off")
    from radscan.department import _RoomRobot, load_department, plan_department, room_data
    from radscan.mission import Mission

    # the ward's own plan (what is planned before the robot moves: the rooms' checks, their
    # order and the drives); each room's survey is planned at that room's start, as a single
    # room's mission plans at its own
    plan_times = []
    for _ in range(PLAN_REPEATS):
        t0 = time.perf_counter()
        dept = load_department("department")
        plan = plan_department(dept)
        plan_times.append(time.perf_counter() - t0)
    plan_s = statistics.median(plan_times)
    print(f"the ward's plan (load, checks, order and drives): median {plan_s:.3f} s, "
          f"{min(plan_times):.3f}-{max(plan_times):.3f} s over {PLAN_REPEATS} runs (goal 2 s)")
    truth = dept.scenario.sources[0]
    rows, results = [], []
    for seed in range(args.seed, args.seed + args.seeds):
        from radscan.department import run_department

        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as scan_dir:
            report = run_department(dept, scan_dir, seed=seed).data
        wall = time.perf_counter() - t0
        right, err = True, math.nan
        for room in report["rooms"]:
            status = room["verdict"]["status"]
            if room["name"] == TRUE_ROOM:
                right &= status == "contaminated"
                if room["sources"]:
                    s = room["sources"][0]
                    err = math.hypot(s["x"] - truth.x, s["y"] - truth.y)
            else:
                right &= status != "contaminated"
        room_plan = [r.get("plan_wall_s", math.nan) for r in report["rooms"]]
        entry = {"seed": seed, "verdicts": {r["name"]: r["verdict"]["status"]
                                            for r in report["rooms"]},
                 "all_right": right, "source_error_m": err, "robot_s": report["duration_s"],
                 "survey_s": report["survey_s"], "transit_s": report["transit_s"],
                 "department_plan_s": report["plan"]["runtime_s"], "room_plan_s": room_plan,
                 "wall_s": wall}
        results.append(entry)
        rows.append([seed, "/".join(v[:5] for v in entry["verdicts"].values()), right,
                     err * 100, report["duration_s"], report["transit_s"],
                     report["plan"]["runtime_s"], sum(room_plan), wall])
        progress("department", f"seed {seed}: {entry['verdicts']}, right {right}, source "
                 f"error {err * 100:.1f} cm, {report['duration_s']:.0f} s robot "
                 f"({report['transit_s']:.0f} s corridor), plans {sum(room_plan):.1f} s + "
                 f"{report['plan']['runtime_s']:.3f} s, {wall:.0f} s wall")
    print(table(["seed", "verdicts (in order)", "all right", "src err cm", "robot s",
                 "corridor s", "dept plan s", "rooms plan s", "wall s"], rows))
    out: dict[str, Any] = {"plan_department_s": plan_s, "plan_department_runs_s": plan_times,
                           "scans": results}
    if args.separate:
        separate: list[dict[str, Any]] = []
        for k, door in zip(plan.order, plan.doors, strict=True):
            data = room_data(dept, k, door)
            del data["room"]["start"], data["room"]["goal"]  # the room's own first/last cell
            with tempfile.TemporaryDirectory() as folder:
                rep = Mission(data, folder, seed=args.seed,
                              robot_factory=_RoomRobot(dept.rooms[k].cells)).run()
            separate.append({"room": dept.rooms[k].name, "robot_s": rep.duration_s,
                             "status": rep.status,
                             "plan_wall_s": rep.data.get("timing_s", {}).get("plan", math.nan)})
            progress("department", f"{dept.rooms[k].name} alone: {rep.duration_s:.0f} s robot, "
                     f"plan {separate[-1]['plan_wall_s']:.1f} s")
        total = sum(r["robot_s"] for r in separate)
        first = results[0]["robot_s"] if results else math.nan
        in_dept = results[0]["room_plan_s"] if results else [math.nan] * len(separate)
        print(table(["room alone", "robot s", "verdict", "plan s alone", "plan s in dept"],
                    [[r["room"], r["robot_s"], r["status"], r["plan_wall_s"], p]
                     for r, p in zip(separate, in_dept, strict=True)]))
        print(f"department scan (seed {args.seed}) {first:.0f} s robot against {total:.0f} s "
              f"for the rooms surveyed alone: {first / total:.2f}x (goal <= 3x)")
        out["separate"] = separate
        out["ratio"] = first / total
    return out
