"""The ``radscan`` command line: ``scan``, ``history``, ``check``, ``calibrate``, ``hil`` and
``serve``.

Exit codes: 0 when the scan ended (whatever its verdict), 1 when it failed or was interrupted,
2 for bad input (a scenario, a ``--resume`` folder or an option), with one line saying why.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

from radscan import hil, robotcli
from radscan.errors import OutDirError, RadscanError, ResumeError

if TYPE_CHECKING:
    from radscan.assess import ScanReport

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2

#: Least wall time between two redraws of the progress line within a phase, seconds.
REFRESH_S = 0.1


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args))
    except RadscanError as exc:
        print(f"radscan: error: {exc}", file=sys.stderr)
        # bad input (a scenario, a configuration, a setting: the ValueErrors) is exit code 2
        return EXIT_USAGE if isinstance(exc, ValueError) else EXIT_FAILED


def _parser() -> argparse.ArgumentParser:
    from radscan import __version__
    from radscan.mcaplog import log_path

    parser = argparse.ArgumentParser(prog="radscan", description=(
        "Scan a room for radioactive contamination with the radscan robot (simulated by "
        "default) and write a clearance report."))
    parser.add_argument("--version", action="version", version=f"radscan {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    scan = sub.add_parser("scan", help="scan a room end to end and write its report")
    scan.add_argument("--scenario", help="scenario file (.json, .toml, .yaml) or shipped name "
                      "(default: thesis-room, the thesis room with a simulated F-18 spill)")
    scan.add_argument("--out", type=Path, help="output folder (default radscan-scans/<time>-<id>)")
    scan.add_argument("--seed", type=int, help="seed of the plan and the simulation")
    scan.add_argument("--db", metavar="PATH|URL", help="survey database: a SQLite file or a "
                      "postgresql:// URL (default: a file in the user's data folder)")
    scan.add_argument("--no-db", action="store_true", help="keep no database record")
    scan.add_argument("--speedup", type=_positive, help="simulated seconds per second "
                      "(default: as fast as it computes)")
    scan.add_argument("--resume", type=Path, metavar="DIR",
                      help="continue the mission kept in DIR after it was killed (a "
                      "department's: from the room it was in)")
    scan.add_argument("--quiet", action="store_true", help="no progress line")
    scan.add_argument("--log", type=log_path, metavar="FILE.mcap", help="also write the run "
                      "as an MCAP log (poses, route, room, dose map, counts, events) for "
                      "Foxglove or Lichtblick")
    scan.add_argument("--robot", type=Path, metavar="FILE", help="drive the real robot of this "
                      "configuration (radscan check first); the scenario gives the room only")
    scan.add_argument("--allow-stale-calibration", action="store_true",
                      help="scan with a calibration older than 12 months (the report says so)")
    scan.set_defaults(run=_scan)

    history = sub.add_parser("history", help="list the surveys of the database")
    history.add_argument("--db", metavar="PATH|URL", help="survey database: a SQLite file or "
                         "a postgresql:// URL (default: a file in the user's data folder)")
    history.add_argument("--json", action="store_true", help="print JSON")
    history.add_argument("--since", metavar="DATE", help="only surveys started on or after DATE "
                         "(YYYY-MM-DD, or an ISO date and time; UTC)")
    history.add_argument("--until", metavar="DATE", help="only surveys started before the end "
                         "of DATE (or before that ISO time)")
    history.add_argument("--export", type=Path, metavar="DIR", help="write the surveys as an "
                         "inspector's bundle into DIR: report.pdf each, surveys.csv, "
                         "measurements.csv")
    history.set_defaults(run=_history)

    robotcli.add_check(sub)
    robotcli.add_calibrate(sub)
    hil.add_hil(sub)

    serve = sub.add_parser("serve", help="the operator web app (needs the web extra)")
    try:
        from radscan.web import server
    except ImportError as exc:  # fastapi and uvicorn are the web extra
        missing = str(exc)
        serve.set_defaults(run=lambda _args: _no_web(missing))
    else:
        server.add_arguments(serve)
        serve.set_defaults(run=server.main)
    return parser


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def _no_web(reason: str) -> int:
    print(f"radscan: error: serve needs the web extra (pip install 'radscan[web]'): {reason}",
          file=sys.stderr)
    return EXIT_FAILED


def _scan(args: argparse.Namespace) -> int:
    from radscan.db import SurveyDB, default_db_path

    if args.out is not None:
        _refuse_earlier_survey(args.out)
    if args.resume is not None:  # before the preflight: a folder that cannot go on costs nothing
        _check_resume(args)
    real = robotcli.ready_to_scan(args) if args.robot is not None else None
    progress = None if args.quiet else _Progress()
    # a simulated scan's records never join the real robot's
    simulated = real is None or real.config.simulated
    db = None if args.no_db else SurveyDB(args.db or default_db_path(simulated=simulated))
    try:
        return _run_scan(args, db, progress, real)
    finally:
        if db is not None:
            db.close()


#: The files that mark a folder as holding a survey.
_SURVEY_FILES = ("mission.json", "report.json", "measurements.csv")


def _refuse_earlier_survey(out: Path) -> None:
    """Records are never overwritten: ``--out`` may not name a folder with a survey in it."""
    kept = [name for name in _SURVEY_FILES if (out / name).exists()]
    if kept:
        raise OutDirError(f"--out {str(out)!r} holds an earlier survey ({kept[0]}): records are "
                          f"never overwritten; choose another folder, or continue it with "
                          f"--resume {str(out)!r}")


def _check_resume(args: argparse.Namespace) -> None:
    """``--resume DIR`` takes the scenario, the folder and the seed from DIR, and the robot its
    mission drove: a real one (not in the checkpoint) from ``--robot``, a simulated one from the
    checkpoint."""
    from radscan.records import MissionFolder

    if args.scenario is not None or args.out is not None or args.seed is not None:
        raise ResumeError("--resume takes the scenario, the folder and the seed from DIR: "
                          "drop --scenario, --out and --seed")
    if _is_department_folder(args.resume):
        from radscan.department import DepartmentMission

        if args.robot is not None:
            raise ResumeError(f"--resume {str(args.resume)!r}: a department scan drives the "
                              f"simulated robot only: drop --robot")
        DepartmentMission.resume_from(args.resume)  # refused here if it cannot go on
        return
    folder = MissionFolder(args.resume)
    folder.check_resumable()
    kept, where = folder.robot_kept(), f"--resume {str(args.resume)!r}"
    if kept is False and args.robot is None:
        raise ResumeError(f"{where}: its mission drove a real robot, which is opened again from "
                          f"its configuration: give it with --robot FILE")
    if kept and args.robot is not None:
        raise ResumeError(f"{where}: its mission drove the simulated robot kept in its "
                          f"checkpoint: drop --robot")


def _run_scan(args: argparse.Namespace, db: Any, progress: Any,
              real: robotcli.RealScan | None) -> int:
    from radscan.mission import Mission

    if args.resume is not None and _is_department_folder(args.resume):
        from radscan.department import scan_cli

        return scan_cli(args, db, progress)
    if args.resume is not None:
        mission = Mission.resume_from(
            args.resume, db=db, speedup=args.speedup, on_state=progress,
            robot_factory=None if real is None else real.robot_factory,
            measured=None if real is None else real.measured)
    elif real is not None:
        mission = Mission(real.scenario, args.out, db=db, seed=args.seed, on_state=progress,
                          robot_factory=real.robot_factory)
    elif _is_department(args):
        from radscan.department import scan_cli

        return scan_cli(args, db, progress)
    else:
        mission = Mission(args.scenario, args.out, db=db, seed=args.seed, speedup=args.speedup,
                          on_state=progress)

    mcap_log = None
    if args.log is not None:
        from radscan.mcaplog import McapLog

        mcap_log = McapLog(args.log, mission.scenario,
                           simulated=real is None or real.config.simulated)
        mission.add_observer(mcap_log)

    def interrupt(signum: int, frame: FrameType | None) -> None:
        mission.abort()  # the loop stops the robot and writes the partial report

    previous = signal.signal(signal.SIGINT, interrupt)
    started = time.perf_counter()
    try:
        report = mission.run()
    except Exception as exc:
        if progress is not None:
            progress.close()
        print(f"radscan: error: the scan failed: {type(exc).__name__}: {exc} "
              f"(log: {mission.out_dir / 'run.log'})", file=sys.stderr)
        return EXIT_FAILED
    finally:
        signal.signal(signal.SIGINT, previous)
        if mcap_log is not None:
            mcap_log.close(mission.report)
    if progress is not None:
        progress.close()
    _print_summary(report, mission.out_dir, time.perf_counter() - started, args.quiet)
    return EXIT_OK if report.outcome == "done" else EXIT_FAILED


def _is_department(args: argparse.Namespace) -> bool:
    """Whether the scenario lists a map's rooms (:mod:`radscan.department`)."""
    from radscan.department import is_department

    return is_department(args.scenario)


def _is_department_folder(folder: Path) -> bool:
    """Whether ``folder`` holds a department mission (:mod:`radscan.department`)."""
    from radscan.department import MISSION_FILE

    return (folder / MISSION_FILE).is_file()


def _print_summary(scan: ScanReport, out_dir: Path, wall_s: float, quiet: bool) -> None:
    report = scan.data
    verdict = scan.status
    if not quiet:
        cov = report["coverage"]
        print(f"room: {report['room']['name']}")
        print(f"coverage: {cov['cells_visited']}/{cov['cells_required']} cells visited, "
              f"{len(cov['cells_blocked'])} found blocked; {report['measurements']['rows']} "
              f"counting intervals, {report['measurements']['counts']} counts")
        print(f"scan: {report['duration_s']:.0f} s of robot time in {wall_s:.1f} s")
        for i, s in enumerate(report["sources"], 1):
            print(f"source {i}: x = {s['x']:.3f} +- {s['sigma_x']:.3f} m, "
                  f"y = {s['y']:.3f} +- {s['sigma_y']:.3f} m, strength {s['strength']:.3f} "
                  f"+- {s['sigma_strength']:.3f} uSv/h at 1 m")
    outcome = "" if report["outcome"] == "done" else f" (scan {report['outcome']})"
    simulated = " [SIMULATED: no robot drove]" if report.get("simulated") else ""
    print(f"verdict: {verdict.upper()} at trigger {report['trigger']:g} uSv/h at 1 m{outcome}"
          f"{simulated}")
    print(f"report: {(out_dir / 'report.html').resolve()}")


class _Progress:
    """The live progress line (tqdm on stderr): phase, cells, times, counts."""

    def __init__(self) -> None:
        self._bar: Any = None  # made at the first state, so bad input prints no empty bar
        self._phase: Any = None
        self._shown = 0.0

    def __call__(self, state: Any) -> None:
        if self._bar is None:
            from tqdm import tqdm

            # disable=None: no bar where stderr is no terminal (a log file would get every frame)
            self._bar = tqdm(total=1, unit="cell", file=sys.stderr, dynamic_ncols=True,
                             disable=None, bar_format="{desc} {n_fmt}/{total_fmt} cells |{bar}| "
                                                      "[{elapsed}<{remaining}]{postfix}")
        bar = self._bar
        now = time.monotonic()
        if state.phase == self._phase and now - self._shown < REFRESH_S:
            return  # a fast simulation sends states far faster than anyone can read them
        self._phase, self._shown = state.phase, now
        bar.total = max(state.cells_required, 1)
        bar.n = state.cells_covered
        bar.set_description_str(f"{state.phase.value:<11}", refresh=False)
        bar.set_postfix_str(f"t={state.t_s:.0f} s, {state.counts} counts, "
                            f"{state.count_rate_cps:.1f} cps{' ALARM' if state.alarm else ''}",
                            refresh=False)
        bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _history(args: argparse.Namespace) -> int:
    from radscan.db import SurveyDB
    from radscan.export import parse_moment

    since = None if args.since is None else parse_moment(args.since, "--since")
    until = None if args.until is None else parse_moment(args.until, "--until", end=True)
    db = SurveyDB(args.db)
    try:
        if args.export is not None:
            return _export(db, args.export, since, until)
        rows = db.history(since, until)
    finally:
        db.close()
    if args.json:
        print(json.dumps(rows, indent=1))
        return EXIT_OK
    if not rows:
        print(f"no surveys in {db.where}")
        return EXIT_OK
    header = ("started (UTC)", "room", "robot", "outcome", "verdict", "sources", "rows", "id")
    kinds = {None: "-", True: "SIMULATED", False: "real"}
    table = [header] + [(r["started_at"], r["room"], kinds[r["simulated"]],
                         r["outcome"] or "open",
                         r["status"] or "-", str(r["sources"] if r["sources"] is not None else "-"),
                         str(r["measurements"]), r["id"]) for r in rows]
    widths = [max(len(row[i]) for row in table) for i in range(len(header))]
    for row in table:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip())
    return EXIT_OK


def _export(db: Any, out_dir: Path, since: Any, until: Any) -> int:
    from radscan.export import export_records

    done = export_records(db, out_dir, since, until)
    print(f"exported {done.surveys} surveys ({done.measurements} counting intervals) to "
          f"{out_dir}: {done.pdf_copied} report.pdf copied from their folders, "
          f"{done.pdf_printed} printed from the reports kept in the database, "
          f"{done.open_surveys} open (no report)")
    if done.pdf_missing:
        print(f"radscan: error: {done.pdf_missing} finished surveys have no PDF in the bundle "
              "(surveys.csv, pdf_source, says why)", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
