"""``radscan history --export DIR``: the records of a date range as an inspector's bundle.

The bundle (a new folder; one that holds an earlier export is refused):

* ``surveys.csv``: one line per survey started in the range, oldest first: when, room, outcome,
  verdict, trigger, sources, instrument (model, serial), calibration date, surveyor, whether a
  simulated or a real robot made it, its number of counting intervals and its PDF;
* ``measurements.csv``: every counting interval of those surveys (``survey_id, seq`` and the
  columns of a mission's ``measurements.csv``), from the database;
* ``reports/<start>-<id>.pdf``: each finished survey's ``report.pdf``, copied from its mission
  folder when that folder still holds this survey's PDF, else printed anew from the report kept
  in the database (the same page: :func:`radscan.report.render_html`); ``surveys.csv`` says
  which (``pdf_source``). A survey still open (no verdict) has no report and so no PDF.

Everything comes from the database; the mission folders only lend their PDFs.
"""

from __future__ import annotations

import csv
import json
import logging
import shutil
from dataclasses import dataclass
from datetime import date, datetime, timedelta, timezone
from pathlib import Path
from typing import Any

from radscan.db import SurveyDB
from radscan.errors import RadscanError
from radscan.files import COLUMNS, format_row, write_atomic

log = logging.getLogger(__name__)

SURVEY_COLUMNS = ("survey_id", "started_at", "finished_at", "room", "outcome", "verdict",
                  "trigger_usv_h_at_1m", "sources", "instrument_model", "instrument_serial",
                  "calibrated", "surveyor", "robot", "measurements", "report_pdf", "pdf_source")


class ExportError(RadscanError, ValueError):
    """An export cannot be made as asked (a bad date, a folder that holds an export)."""


@dataclass(frozen=True)
class ExportSummary:
    """What an export wrote."""

    out_dir: Path
    surveys: int
    measurements: int
    pdf_copied: int
    pdf_printed: int
    pdf_missing: int  # finished surveys whose PDF could be neither copied nor printed
    open_surveys: int  # no verdict, so no report


def parse_moment(text: str, field: str, end: bool = False) -> datetime:
    """A ``--since``/``--until`` value: a date (``2026-12-01``: that day's start, or with
    ``end`` the next day's, so the day is in the range) or an ISO date and time (UTC unless it
    says otherwise).

    Examples
    --------
    >>> parse_moment("2026-12-01", "--until", end=True).isoformat()
    '2026-12-02T00:00:00+00:00'
    >>> parse_moment("2026-12-01T08:30", "--since").isoformat()
    '2026-12-01T08:30:00+00:00'
    """
    try:
        if len(text) == 10:
            day = date.fromisoformat(text) + timedelta(days=1 if end else 0)
            return datetime(day.year, day.month, day.day, tzinfo=timezone.utc)
        moment = datetime.fromisoformat(text)
    except ValueError:
        raise ExportError(f"{field} must be a date (YYYY-MM-DD) or an ISO date and time, got "
                          f"{text!r}") from None
    return moment if moment.tzinfo is not None else moment.replace(tzinfo=timezone.utc)


def export_records(db: SurveyDB, out_dir: Path, since: datetime | None = None,
                   until: datetime | None = None) -> ExportSummary:
    """Write the bundle of the surveys started in ``[since, until)`` into ``out_dir``.

    Raises
    ------
    ExportError
        ``since`` is not before ``until``, or ``out_dir`` holds an earlier export.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> tmp = pathlib.Path(tempfile.mkdtemp())
    >>> db = SurveyDB(tmp / "s.sqlite")
    >>> db.add_survey("m-1", db.add_room("room 3", {}), "/gone", 0, {"surveyor": "A. B."})
    >>> export_records(db, tmp / "bundle").surveys
    1
    """
    if since is not None and until is not None and since >= until:
        raise ExportError(f"--since ({since.isoformat()}) must be before --until "
                          f"({until.isoformat()})")
    if (out_dir / "surveys.csv").exists():
        raise ExportError(f"--export {str(out_dir)!r} holds an earlier export (surveys.csv): "
                          "choose a new folder")
    reports = out_dir / "reports"
    reports.mkdir(parents=True, exist_ok=True)
    surveys = db.records(since, until)
    sources = _pdfs(surveys, reports)
    rows = 0
    with open(out_dir / "measurements.csv", "w", encoding="utf-8", newline="") as f:
        f.write("survey_id,seq," + ",".join(COLUMNS) + "\n")
        for s in surveys:
            for seq, row in enumerate(db.measurements(s["id"])):
                f.write(f"{s['id']},{seq},{format_row(row)}")
                rows += 1
    with open(out_dir / "surveys.csv", "w", encoding="utf-8", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(SURVEY_COLUMNS)
        for s in surveys:
            writer.writerow(_survey_line(s, *sources[s["id"]]))
    kinds = [kind for _, kind in sources.values()]
    summary = ExportSummary(out_dir, len(surveys), rows,
                            sum(k.startswith("copied") for k in kinds),
                            sum(k.startswith("printed") for k in kinds),
                            sum(k.startswith("none: ") and "open" not in k for k in kinds),
                            sum(s["report"] is None for s in surveys))
    log.info("exported %d surveys (%d rows) to %s", summary.surveys, rows, out_dir)
    return summary


def _pdf_name(survey: dict[str, Any]) -> str:
    stamp = datetime.fromisoformat(survey["started_at"]).strftime("%Y%m%dT%H%M%SZ")
    return f"{stamp}-{survey['id']}.pdf"


def _pdfs(surveys: list[dict[str, Any]], reports: Path) -> dict[str, tuple[str, str]]:
    """Each survey's PDF in ``reports``: its file name ("" for none) and where it came from."""
    from radscan.pdf import print_pdfs
    from radscan.report import pdf_job, render_html

    found: dict[str, tuple[str, str]] = {}
    jobs, printing = [], []
    for s in surveys:
        name, own = _pdf_name(s), _folder_pdf(s)
        if s["report"] is None:
            found[s["id"]] = ("", "none: the survey is open (no verdict, so no report)")
        elif own is not None:
            shutil.copyfile(own, reports / name)
            found[s["id"]] = (name, f"copied from {s['out_dir']}")
        else:  # the folder is gone, or holds something else: the stored report, printed
            page = reports / (name + ".html")
            write_atomic(page, render_html(s["report"]).encode())
            jobs.append(pdf_job(s["report"], page, reports / name))
            printing.append(s["id"])
    for survey_id, outcome in zip(printing, print_pdfs(jobs), strict=True):
        outcome_html = outcome.pdf.with_name(outcome.pdf.name + ".html")
        outcome_html.unlink(missing_ok=True)
        found[survey_id] = ((outcome.pdf.name, "printed from the report kept in the database")
                            if outcome.written else ("", f"none: {outcome.reason}"))
    return found


def _folder_pdf(survey: dict[str, Any]) -> Path | None:
    """The survey's own ``report.pdf`` in its mission folder, if that folder still holds it."""
    folder = Path(survey["out_dir"])
    try:
        report = json.loads((folder / "report.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    pdf = folder / "report.pdf"
    # a folder another mission wrote over is not this survey's
    return pdf if report.get("mission_id") == survey["id"] and pdf.is_file() else None


def _survey_line(s: dict[str, Any], pdf: str, pdf_source: str) -> list[Any]:
    facts = s["report"] if s["report"] is not None else s["scenario"]
    instrument = facts.get("instrument", {}) or {}
    robot = {None: "open", True: "simulated", False: "real"}[s["simulated"]]
    return [s["id"], s["started_at"], s["finished_at"] or "", s["room"], s["outcome"] or "open",
            s["status"] or "", s["trigger"] if s["trigger"] is not None else "",
            s["sources"] if s["sources"] is not None else "", instrument.get("model", ""),
            instrument.get("serial", ""), instrument.get("calibrated", ""),
            facts.get("surveyor", ""), robot, s["measurements"],
            f"reports/{pdf}" if pdf else "", pdf_source]
