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
  median, min and max seconds; then again with their folders back (each its own report.json and
  report.pdf), so that every PDF is copied. Goal: at most 30 s for 100 surveys (every PDF
  printed). The load average before each export and the CPU seconds it used (this process and
  every process under it: the browser and its driver, sampled from /proc) are recorded beside
  it: the figure is wall time on a machine other work may share, and the CPU seconds say what
  it costs with the machine to itself.

At ``--speedup 5`` each mission writes for about 7 s of wall time, long against the second or
two between the two processes' starts, so their writes overlap.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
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
        SurveyDB(owner).close()  # the owner creates the schema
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
class _TreeCpu:
    """CPU seconds of this process and of every process under it (the browser's and its
    driver's, which are not all reaped by their parents, so ``RUSAGE_CHILDREN`` misses some),
    sampled from ``/proc`` every ``period_s`` while the block runs; a process that lives less
    than that between two samples is missed."""

    def __init__(self, period_s: float = 0.2) -> None:
        self.period_s = period_s
        self.seen: dict[int, float] = {}
        self.total_s = 0.0
        self._stop = threading.Event()

    def __enter__(self) -> _TreeCpu:
        self._own0 = time.process_time()
        self._thread = threading.Thread(target=self._sample_until_stopped, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        self._sample()
        self.total_s = time.process_time() - self._own0 + sum(self.seen.values())

    def _sample_until_stopped(self) -> None:
        while not self._stop.wait(self.period_s):
            self._sample()

    def _sample(self) -> None:
        hz = os.sysconf("SC_CLK_TCK")
        stats: dict[int, tuple[int, float]] = {}
        for entry in os.listdir("/proc"):
            if not entry.isdigit():
                continue
            try:
                text = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            fields = text[text.rindex(")") + 2:].split()
            stats[int(entry)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / hz)
        tree, grown = {os.getpid()}, True
        while grown:
            grown = False
            for pid, (parent, _) in stats.items():
                if parent in tree and pid not in tree:
                    tree.add(pid)
                    grown = True
        for pid in tree - {os.getpid()}:
            self.seen[pid] = max(self.seen.get(pid, 0.0), stats[pid][1])


def _export(work: Path, surveys: int, repeats: int) -> dict[str, Any]:
    db = _fill_store(work, surveys)
    cases = {"printed": _time_exports(db, work / "printed", repeats)}
    # the same surveys with their folders back, each holding its own report.pdf (the one the
    # first export printed) and report.json: every PDF is then copied
    first = work / "printed" / "bundle-0"
    for line in _read_csv(first / "surveys.csv"):
        folder = work / "gone" / line["survey_id"]
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "report.json").write_text(json.dumps({"mission_id": line["survey_id"]}))
        shutil.copyfile(first / line["report_pdf"], folder / "report.pdf")
    cases["copied"] = _time_exports(db, work / "copied", repeats)
    db.close()
    print(table(("surveys", "PDFs", "rows", "median (s)", "min (s)", "max (s)", "CPU s (median)",
                 "load avg before each"),
                [(str(surveys), f"{c['pdfs']} {name}", str(c["rows"]), f"{c['median_s']:.1f}",
                  f"{c['min_s']:.1f}", f"{c['max_s']:.1f}", f"{c['cpu_median_s']:.1f}",
                  ", ".join(f"{x:.1f}" for x in c["load_before"])) for name, c in cases.items()]))
    printed = cases["printed"]
    # the goal is for 100 surveys: a smaller export says nothing of it
    ok = printed["median_s"] <= EXPORT_GOAL_S and printed["pdfs"] == surveys >= 100
    verdict = "met" if ok else "NOT met" if surveys >= 100 else "not judged (fewer than 100)"
    print(f"export of {surveys} surveys, every PDF printed: median {printed['median_s']:.1f} s "
          f"(goal {EXPORT_GOAL_S:.0f} s for 100) {verdict}; with their folders (PDFs copied): "
          f"median {cases['copied']['median_s']:.1f} s")
    return {"surveys": surveys, "cases": cases, "goal_s": EXPORT_GOAL_S, "goal_met": ok}


def _fill_store(work: Path, surveys: int) -> Any:
    """A SQLite store of ``surveys`` finished surveys, through its API: each the rows and the
    report of one real scan of the tiny room under its own id, its folder gone."""
    from radscan import SurveyDB, run_scan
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
    return db


def _time_exports(db: Any, where: Path, repeats: int) -> dict[str, Any]:
    """``repeats`` exports of everything in ``db`` into new folders under ``where``, timed."""
    from radscan.export import export_records

    times, cpu, load, summary = [], [], [], None
    for r in range(repeats):
        progress("records", f"export {r + 1}/{repeats} into {where.name}", transient=True)
        load.append(os.getloadavg()[0])
        with _TreeCpu() as used:
            t0 = time.perf_counter()
            summary = export_records(db, where / f"bundle-{r}")
            times.append(time.perf_counter() - t0)
        cpu.append(used.total_s)
        if summary.pdf_missing:
            raise RuntimeError(f"{summary.pdf_missing} PDFs missing from {where / f'bundle-{r}'}")
    assert summary is not None
    return {"times_s": times, "median_s": statistics.median(times), "min_s": min(times),
            "max_s": max(times), "cpu_s": cpu, "cpu_median_s": statistics.median(cpu),
            "load_before": load, "rows": summary.measurements,
            "pdfs": summary.pdf_printed + summary.pdf_copied, "bundles": str(where)}


def _read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))
