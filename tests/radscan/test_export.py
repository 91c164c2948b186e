"""``radscan history --export DIR``: the inspector's bundle of the records in a date range."""

from __future__ import annotations

import csv
import json
import shutil
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pytest

from radscan import SurveyDB, run_scan
from radscan.cli import main
from radscan.export import SURVEY_COLUMNS, ExportError, parse_moment
from radscan.files import read_measurements
from radscan.pdf import chromium

needs_pdf = pytest.mark.skipif(
    chromium() is None or shutil.which("pdftotext") is None,
    reason="Debian's chromium or poppler-utils is not installed (make browser-deps)")
OLD = "2025-03-01T10:00:00+00:00"


def _csv(path: Path) -> list[dict[str, str]]:
    with open(path, encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


@dataclass(frozen=True)
class Kept:
    """The records of :func:`records`: the database and the folder the scans were made in."""

    db: SurveyDB
    root: Path


@pytest.fixture(scope="module")
def records(tmp_path_factory: pytest.TempPathFactory) -> Kept:
    """A database with: survey A (its folder and report.pdf kept), survey B (its folder gone),
    survey C (its folder overwritten by A: the folder's PDF is not C's), an open survey and
    one of last year; all through the store's API or real scans."""
    from tests.radscan.conftest import TINY

    root = tmp_path_factory.mktemp("records")
    db = SurveyDB(root / "s.sqlite")
    tiny = {**TINY, "sources": [{"x": 1.2, "y": 0.8, "strength": 0.3}],
            "surveyor": "A. Physicist",
            "instrument": {"model": "GM-10", "serial": "S/N 42", "calibrated": "2026-06-01"}}
    with pytest.MonkeyPatch.context() as mp:
        mp.delenv("RADSCAN_PDF", raising=False)
        run_scan(tiny, root / "a", db=db, seed=0)
        mp.setenv("RADSCAN_PDF", "off")
        b = run_scan(tiny, root / "b", db=db, seed=1)
        shutil.rmtree(root / "b")
        room = db.add_room("tiny room", tiny["room"])
        db.add_survey("c-survey", room, str(root / "a"), 2, tiny)
        db.add_verdict("c-survey", "done", "clean", 0.15, 0, {**b.data, "mission_id": "c-survey"})
        db.add_survey("open-survey", room, str(root / "gone"), 3, tiny)
        db.add_measurement("open-survey", 0, (0.0, 1.0, 0.5, 0.5, 0.6, 0.5, 2))
        mp.setattr("radscan.db._now", lambda: OLD)
        db.add_survey("last-year", room, str(root / "gone"), 4, tiny)
    return Kept(db, root)


@pytest.mark.browser
@needs_pdf
def test_the_bundle_of_a_date_range(records: Kept, tmp_path: Path,
                                    monkeypatch: pytest.MonkeyPatch,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.delenv("RADSCAN_PDF", raising=False)
    bundle = tmp_path / "bundle"
    db, root = str(records.db.path), records.root
    today = datetime.now(timezone.utc).date().isoformat()
    assert main(["history", "--db", db, "--export", str(bundle), "--since", "2026-01-01",
                 "--until", today]) == 0
    (line,) = capsys.readouterr().out.splitlines()
    assert line == (f"exported 4 surveys ({_rows(records.db) + 1} counting intervals) to {bundle}: "
                    "1 report.pdf copied from their folders, 2 printed from the reports kept in "
                    "the database, 1 open (no report)")
    surveys = {s["survey_id"]: s for s in _csv(bundle / "surveys.csv")}
    assert list(_csv(bundle / "surveys.csv")[0]) == list(SURVEY_COLUMNS)
    assert "last-year" not in surveys  # outside the range
    a_id = json.loads((root / "a" / "report.json").read_text())["mission_id"]
    a = surveys[a_id]
    assert (a["verdict"], a["room"], a["instrument_model"], a["instrument_serial"],
            a["calibrated"], a["surveyor"], a["robot"]) == (
        "contaminated", "tiny room", "GM-10", "S/N 42", "2026-06-01", "A. Physicist",
        "simulated")
    assert a["pdf_source"] == f"copied from {root / 'a'}"
    assert (bundle / a["report_pdf"]).read_bytes() == (root / "a" / "report.pdf").read_bytes()
    assert surveys["c-survey"]["pdf_source"] == "printed from the report kept in the database"
    assert surveys["open-survey"]["robot"] == "open" and surveys["open-survey"]["report_pdf"] == ""
    printed = [s for s in surveys.values() if s["pdf_source"].startswith("printed")]
    assert len(printed) == 2
    from tests.radscan.test_pdf import pdf_pages

    for s in printed:
        pages = pdf_pages(bundle / s["report_pdf"])
        assert len(pages) <= 3 and f"mission {s['survey_id']}" in pages[0]
        assert pages[0].startswith("SIMULATED SURVEY") and "page 1 of" in pages[0]
    # measurements.csv: every row of every survey in the range, as the database holds them
    rows = _csv(bundle / "measurements.csv")
    assert len(rows) == int(sum(int(s["measurements"]) for s in surveys.values()))
    mine = np.array([[float(r[c]) for c in ("t0", "t1", "x0", "y0", "x1", "y1", "counts")]
                     for r in rows if r["survey_id"] == a_id])
    np.testing.assert_array_equal(mine, read_measurements(root / "a" / "measurements.csv"))
    # an export is never written over
    assert main(["history", "--db", db, "--export", str(bundle)]) == 2
    assert "holds an earlier export" in capsys.readouterr().err


def _rows(db: SurveyDB) -> int:
    """Rows of the scans A, B and C (C's report is B's: the database holds no rows for C)."""
    return sum(r["measurements"] for r in db.history() if r["id"] != "open-survey"
               and r["started_at"] != OLD)


@pytest.mark.browser
@needs_pdf  # survey A's own PDF, made while the browser was there
def test_without_a_browser_the_csvs_are_written_and_the_gap_is_said(
        records: Kept, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr("radscan.pdf.chromium", lambda: None)
    monkeypatch.delenv("RADSCAN_PDF", raising=False)
    bundle = tmp_path / "bundle"
    assert main(["history", "--db", str(records.db.path), "--export", str(bundle)]) == 1
    assert capsys.readouterr().err.startswith("radscan: error: 2 finished surveys have no PDF")
    surveys = {s["survey_id"]: s for s in _csv(bundle / "surveys.csv")}
    assert len(surveys) == 5
    assert surveys["c-survey"]["pdf_source"] == ("none: no Chromium installed (Debian's "
                                                 "chromium package)")
    assert sorted(p.name for p in (bundle / "reports").iterdir()) == [
        next(s["report_pdf"] for s in surveys.values() if s["pdf_source"].startswith("copied"))
        .removeprefix("reports/")]


def test_dates(tmp_path: Path, capsys: pytest.CaptureFixture[str],
               monkeypatch: pytest.MonkeyPatch) -> None:
    assert parse_moment("2025-03-01", "--until", end=True) == datetime(2025, 3, 2,
                                                                       tzinfo=timezone.utc)
    with pytest.raises(ExportError, match="--since must be a date .* got 'March'"):
        parse_moment("March", "--since")
    store = SurveyDB(tmp_path / "s.sqlite")
    room = store.add_room("r", {})
    store.add_survey("now", room, "/gone", 0, {})
    monkeypatch.setattr("radscan.db._now", lambda: OLD)
    store.add_survey("last-year", room, "/gone", 1, {})
    db = str(store.path)
    assert main(["history", "--db", db, "--since", "1st of March"]) == 2
    assert "--since must be a date" in capsys.readouterr().err
    assert main(["history", "--db", db, "--until", "2025-03-01", "--json"]) == 0
    assert [r["id"] for r in json.loads(capsys.readouterr().out)] == ["last-year"]
    assert main(["history", "--db", db, "--since", "2025-03-02", "--json"]) == 0
    assert [r["id"] for r in json.loads(capsys.readouterr().out)] == ["now"]
    assert main(["history", "--db", db, "--export", str(tmp_path / "x"), "--since",
                 "2026-02-01", "--until", "2026-01-01"]) == 2
    assert "must be before --until" in capsys.readouterr().err
