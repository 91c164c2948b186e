"""records: survey records on PostgreSQL (missions writing at once) and the inspector's export.

Figures:

- concurrent writers: ``--rounds`` rounds, each two ``radscan scan --db postgresql://...``
  processes started together (the tiny room with a source, ``--speedup`` simulated seconds per
  second, no PDF) on one throwaway PostgreSQL server (:class:`radscan.pgserver.TempPostgres`,
  127.0.0.1), writing as the application's role (SELECT and INSERT only). Per mission: the rows
  of its ``measurements.csv`` against the database's rows of that survey, lost (in the CSV, not
  in the database), duplicated (more in the database) and differing counted; and whether
  ``radscan history --db URL --json`` lists both missions. Goal: no row lost or duplicated.
- export: ``--surveys`` surveys made through :class:`radscan.SurveyDB`'s API (the counting
  intervals and report of one real scan of the tiny room, each under its own mission id; their
  folders gone, so every ``report.pdf`` is printed anew from the stored report: the slow case),
  exported ``--repeats`` times into new folders with :func:`radscan.export.export_records`;
  median, min and max seconds. Goal: at most 30 s for 100 surveys. The load average before
  each export and the CPU seconds it used (this process and its reaped children: the browser
  and its driver) are recorded beside it: the figure is wall time on a machine other work may
  share, and the CPU seconds say what it costs with the machine to itself.

At ``--speedup 5`` each mission writes for about 7 s of wall time, long against the second or
two between the two processes' starts, so their writes overlap.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import progress, table

EXPORT_GOAL_S = 30.0
TINY: dict[str, Any] = {
    "name": "tiny room", "room": {"width_m": 2.0, "height_m": 2.0, "cell_m": 0.5},
    "trigger": 0.15, "speed_mps": 0.2, "timing": "constant",
    "sources": [{"x": 1.2, "y": 0.8, "strength": 0.3}], "surveyor": "A. Physicist"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rounds", type=int, default=10, help="rounds of two missions at once")
    parser.add_argument("--speedup", type=float, default=5.0,
                        help="simulated seconds per second of the concurrent missions")
    parser.add_argument("--surveys", type=int, default=100, help="surveys exported")
    parser.add_argument("--repeats", type=int, default=5, help="exports timed")
    parser.add_argument("--skip-concurrent", action="store_true",
                        help="only the export (no PostgreSQL server needed)")


def run(args: argparse.Namespace) -> dict[str, Any]:
    work = Path(tempfile.mkdtemp(prefix="radscan-bench-records-"))
    report: dict[str, Any] = {"work_dir": str(work)}
    if not args.skip_concurrent:
        report["concurrent"] = _concurrent(work, args.rounds, args.speedup)
    report["export"] = _export(work, args.surveys, args.repeats)
    return report


# --- missions writing at once ---------------------------------------------------------------------
def _concurrent(work: Path, rounds: int, speedup: float) -> dict[str, Any]:
    from radscan import SurveyDB
    from radscan.dbpg import grant_writer
    from radscan.pgserver import TempPostgres

    scenario = work / "tiny.json"
    scenario.write_text(json.dumps(TINY))
    results: list[dict[str, Any]] = []
    with TempPostgres() as pg:
        owner = pg.add_database("records", owner="radscan_owner", password="owner-pw")
        pg.add_role("radscan_app", "app-pw")
        grant_writer(owner, "radscan_app")
        url = pg.url("radscan_app", "app-pw", "records")
        db = SurveyDB(url)
        for r in range(rounds):
            progress("records", f"round {r + 1}/{rounds}: two missions at once", transient=True)
            outs = [work / f"round{r:02d}-mission{k}" for k in range(2)]
            wall = _scan_at_once(url, scenario, outs, speedup, seed=2 * r)
            listed = {e["out_dir"] for e in _history_json(url)}
            for out in outs:
                results.append({"round": r, "out_dir": str(out), **_compare(db, out),
                                "round_wall_s": wall, "listed": str(out.resolve()) in listed})
        db.close()
    lost = sum(m["lost"] for m in results)
    duplicated = sum(m["duplicated"] for m in results)
    differing = sum(m["differing"] for m in results)
    rows = [(str(m["round"]), Path(m["out_dir"]).name, str(m["csv_rows"]), str(m["db_rows"]),
             str(m["lost"]), str(m["duplicated"]), str(m["differing"]),
             "yes" if m["listed"] else "NO", f"{m['round_wall_s']:.1f}") for m in results]
    print(table(("round", "mission", "csv rows", "db rows", "lost", "dup", "differ", "listed",
                 "round wall (s)"), rows))
    ok = lost == 0 and duplicated == 0 and differing == 0 and all(m["listed"] for m in results)
    print(f"concurrent writers: {len(results)} missions in {rounds} rounds, "
          f"{sum(m['csv_rows'] for m in results)} rows: {lost} lost, {duplicated} duplicated, "
          f"{differing} differing; goal (none, all listed) {'met' if ok else 'NOT met'}")
    return {"missions": results, "lost": lost, "duplicated": duplicated, "differing": differing,
            "goal_met": ok}


def _scan_at_once(url: str, scenario: Path, outs: list[Path], speedup: float,
                  seed: int) -> float:
    """Start one ``radscan scan`` per folder, then wait for all; the round's wall time, s."""
    env = {**os.environ, "RADSCAN_PDF": "off"}
    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-m", "radscan", "scan", "--scenario",
                               str(scenario), "--out", str(out), "--db", url, "--seed",
                               str(seed + k), "--speedup", str(speedup), "--quiet"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for k, out in enumerate(outs)]
    for proc in procs:
        _, stderr = proc.communicate(timeout=600)
        if proc.returncode != 0:
            raise RuntimeError(f"radscan scan failed ({proc.returncode}): {stderr.strip()}")
    return time.perf_counter() - t0


def _history_json(url: str) -> list[dict[str, Any]]:
    done = subprocess.run([sys.executable, "-m", "radscan", "history", "--db", url, "--json"],
                          capture_output=True, text=True, check=True, timeout=300)
    return json.loads(done.stdout)  # type: ignore[no-any-return]


def _compare(db: Any, out: Path) -> dict[str, int]:
    """One mission's CSV rows against the database's rows of its survey."""
    from radscan.files import read_measurements

    survey_id = json.loads((out / "mission.json").read_text())["id"]
    stored = np.array(db.measurements(survey_id), dtype=float).reshape(-1, 7)
    written = read_measurements(out / "measurements.csv")
    common = min(len(stored), len(written))
    differing = int(np.count_nonzero(np.any(stored[:common] != written[:common], axis=1)))
    return {"csv_rows": len(written), "db_rows": len(stored),
            "lost": max(len(written) - len(stored), 0),
            "duplicated": max(len(stored) - len(written), 0), "differing": differing}


# --- export ---------------------------------------------------------------------------------------
def _cpu_s() -> float:
    """CPU seconds of this process and of its children that ended."""
    me, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(
        resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + children.ru_utime + children.ru_stime


def _export(work: Path, surveys: int, repeats: int) -> dict[str, Any]:
    from radscan import SurveyDB, run_scan
    from radscan.export import export_records
    from radscan.files import read_measurements

    os.environ["RADSCAN_PDF"] = "off"  # the model scan needs no PDF; the export prints them
    try:
        scan = run_scan(TINY, work / "model-scan", seed=0)
    finally:
        del os.environ["RADSCAN_PDF"]
    rows = read_measurements(work / "model-scan" / "measurements.csv")
    db = SurveyDB(work / "export.sqlite")
    room = db.add_room(TINY["name"], TINY["room"])
    for k in range(surveys):
        survey_id = f"bench-{k:04d}"
        db.add_survey(survey_id, room, str(work / "gone" / survey_id), k, TINY)
        for seq, row in enumerate(rows):
            t0, t1, x0, y0, x1, y1 = (float(v) for v in row[:6])
            db.add_measurement(survey_id, seq, (t0, t1, x0, y0, x1, y1, int(row[6])))
        db.add_verdict(survey_id, "done", scan.status, TINY["trigger"], len(scan.sources),
                       {**scan.data, "mission_id": survey_id})
    times, summaries = [], []
    for r in range(repeats):
        progress("records", f"export {r + 1}/{repeats} of {surveys} surveys", transient=True)
        load, cpu0 = os.getloadavg()[0], _cpu_s()
        t0 = time.perf_counter()
        summary = export_records(db, work / f"bundle-{r}")
        times.append(time.perf_counter() - t0)
        summaries.append({"printed": summary.pdf_printed, "missing": summary.pdf_missing,
                          "rows": summary.measurements, "load_before": load,
                          "cpu_s": _cpu_s() - cpu0})
    db.close()
    median = statistics.median(times)
    print(table(("surveys", "PDFs printed", "rows", "median (s)", "min (s)", "max (s)",
                 "CPU s (median)", "load avg before each"),
                [(str(surveys), str(summaries[0]["printed"]), str(summaries[0]["rows"]),
                  f"{median:.1f}", f"{min(times):.1f}", f"{max(times):.1f}",
                  f"{statistics.median(s['cpu_s'] for s in summaries):.1f}",
                  ", ".join(f"{s['load_before']:.1f}" for s in summaries))]))
    ok = median <= EXPORT_GOAL_S and all(s["missing"] == 0 for s in summaries)
    print(f"export of {surveys} surveys: median {median:.1f} s (goal {EXPORT_GOAL_S:.0f} s) "
          f"{'met' if ok else 'NOT met'}")
    return {"surveys": surveys, "times_s": times, "median_s": median, "min_s": min(times),
            "max_s": max(times), "runs": summaries, "goal_s": EXPORT_GOAL_S, "goal_met": ok,
            "bundles": [str(work / f"bundle-{r}") for r in range(repeats)]}
