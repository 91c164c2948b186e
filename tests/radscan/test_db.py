"""The survey database keeps every record and never changes one."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path
from typing import Any

import pytest

from radscan import SurveyDB
from radscan.cli import main
from radscan.db import SCHEMA_VERSION, DatabaseError, DatabaseUnavailable, default_db_path


def _filled(path: Path) -> SurveyDB:
    db = SurveyDB(path)
    room = db.add_room("room 3", {"width_m": 4.0})
    db.add_survey("a", room, out_dir="/tmp/a", seed=1, scenario={"trigger": 0.1})
    db.add_measurement("a", 0, (0.0, 1.0, 0.5, 0.5, 0.55, 0.5, 3))
    db.add_measurement("a", 1, (1.0, 2.0, 0.55, 0.5, 0.6, 0.5, 1))
    return db


def test_history_lists_surveys_with_their_verdicts(tmp_path: Path) -> None:
    db = _filled(tmp_path / "s.sqlite")
    db.add_survey("b", db.add_room("room 3", {"width_m": 4.0}), "/tmp/b", None, {})
    db.add_verdict("a", "done", "clean", trigger=0.1, sources=0, report={"x": 1})
    rows = db.history()
    assert [(r["id"], r["room"], r["status"], r["measurements"]) for r in rows] == [
        ("a", "room 3", "clean", 2), ("b", "room 3", None, 0)]
    assert db.measurements("a") == [(0.0, 1.0, 0.5, 0.5, 0.55, 0.5, 3),
                                     (1.0, 2.0, 0.55, 0.5, 0.6, 0.5, 1)]


def test_same_room_is_one_record(tmp_path: Path) -> None:
    db = SurveyDB(tmp_path / "s.sqlite")
    assert db.add_room("r", {"a": 1, "b": 2}) == db.add_room("r", {"b": 2, "a": 1})
    assert db.add_room("r", {"a": 1}) != db.add_room("r", {"a": 2})


def test_records_are_never_changed_or_deleted(tmp_path: Path) -> None:
    _filled(tmp_path / "s.sqlite").close()
    con = sqlite3.connect(tmp_path / "s.sqlite")
    for sql in ("UPDATE measurements SET counts = 0", "DELETE FROM measurements",
                "DELETE FROM surveys", "UPDATE rooms SET name = 'x'"):
        with pytest.raises(sqlite3.DatabaseError, match="survey records are kept"):
            con.execute(sql)
    assert con.execute("SELECT SUM(counts) FROM measurements").fetchone() == (4,)


def test_a_row_computed_again_is_stored_once_and_kept_as_first_written(tmp_path: Path) -> None:
    db = _filled(tmp_path / "s.sqlite")
    db.add_measurement("a", 1, (1.0, 2.0, 0.55, 0.5, 0.6, 0.5, 1))
    db.add_survey("a", 1, out_dir="/elsewhere", seed=2, scenario={})
    assert len(db.measurements("a")) == 2
    assert db.history()[0]["out_dir"] == "/tmp/a"


def test_survey_of_another_database_is_refused(tmp_path: Path) -> None:
    db = SurveyDB(tmp_path / "s.sqlite")
    with pytest.raises(DatabaseError, match="refused a record"):
        db.add_measurement("nobody", 0, (0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1))


def test_default_path_follows_xdg(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    assert default_db_path() == tmp_path / "radscan" / "surveys.sqlite"
    assert default_db_path(simulated=True) == tmp_path / "radscan" / "surveys-simulated.sqlite"


def test_unopenable_path(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("")
    with pytest.raises(DatabaseError, match="cannot be opened"):
        SurveyDB(tmp_path / "file" / "s.sqlite")


#: The schema radscan wrote before schema versions (its files are still about).
_UNVERSIONED = """
CREATE TABLE rooms (id INTEGER PRIMARY KEY, name TEXT NOT NULL, fingerprint TEXT NOT NULL UNIQUE,
    room_json TEXT NOT NULL, created_at TEXT NOT NULL);
CREATE TABLE surveys (id TEXT PRIMARY KEY, room_id INTEGER NOT NULL REFERENCES rooms(id),
    started_at TEXT NOT NULL, out_dir TEXT NOT NULL, seed INTEGER, version TEXT NOT NULL,
    scenario_json TEXT NOT NULL);
CREATE TABLE measurements (survey_id TEXT NOT NULL REFERENCES surveys(id), seq INTEGER NOT NULL,
    t0 REAL NOT NULL, t1 REAL NOT NULL, x0 REAL NOT NULL, y0 REAL NOT NULL, x1 REAL NOT NULL,
    y1 REAL NOT NULL, counts INTEGER NOT NULL, PRIMARY KEY (survey_id, seq));
CREATE TABLE verdicts (survey_id TEXT PRIMARY KEY REFERENCES surveys(id),
    finished_at TEXT NOT NULL, outcome TEXT NOT NULL, status TEXT NOT NULL, trigger REAL NOT NULL,
    sources INTEGER NOT NULL, report_json TEXT NOT NULL);
INSERT INTO rooms VALUES (1, 'old room', 'f', '{}', '2025-01-01T00:00:00+00:00');
INSERT INTO surveys VALUES ('old', 1, '2025-01-01T00:00:00+00:00', '/x', 1, '0.0.1', '{}');
INSERT INTO measurements VALUES ('old', 0, 0.0, 1.0, 0.5, 0.5, 0.5, 0.5, 7);
"""


def test_an_older_database_is_migrated_on_opening_and_keeps_its_records(tmp_path: Path) -> None:
    con = sqlite3.connect(tmp_path / "s.sqlite")
    con.executescript(_UNVERSIONED)
    con.close()
    db = SurveyDB(tmp_path / "s.sqlite")
    assert db.schema_version() == SCHEMA_VERSION
    rows = [(r["id"], r["room"], r["measurements"]) for r in db.history()]
    assert rows == [("old", "old room", 1)]
    db.close()
    con = sqlite3.connect(tmp_path / "s.sqlite")
    versions = [v for (v,) in con.execute("SELECT version FROM schema_version ORDER BY version")]
    assert versions == list(range(1, SCHEMA_VERSION + 1))
    with pytest.raises(sqlite3.DatabaseError, match="survey records are kept"):
        con.execute("DELETE FROM measurements")  # the migration kept the keep triggers
    with pytest.raises(sqlite3.DatabaseError, match="survey records are kept"):
        con.execute("DELETE FROM schema_version")
    SurveyDB(tmp_path / "s.sqlite").close()  # opening again migrates nothing
    assert con.execute("SELECT COUNT(*) FROM schema_version").fetchone() == (SCHEMA_VERSION,)


def test_a_database_of_a_newer_radscan_is_refused(tmp_path: Path) -> None:
    SurveyDB(tmp_path / "s.sqlite").close()
    con = sqlite3.connect(tmp_path / "s.sqlite")
    con.execute("INSERT INTO schema_version VALUES (?, 'later', '9.0')", (SCHEMA_VERSION + 1,))
    con.commit()
    with pytest.raises(DatabaseUnavailable, match=f"schema version {SCHEMA_VERSION + 1}, newer"):
        SurveyDB(tmp_path / "s.sqlite")


@pytest.mark.parametrize(("where", "message"), [
    ("sqlite:///s.sqlite", "unknown URL scheme 'sqlite://'"),
    ("mysql://radscan@db/records", "unknown URL scheme 'mysql://'"),
    (Path("postgresql://radscan@db/records"), "looks like a URL made into a path"),
])
def test_a_url_is_never_taken_as_a_path(where: Any, message: str, tmp_path: Path,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(DatabaseUnavailable, match=message):
        SurveyDB(where)
    assert list(tmp_path.iterdir()) == []  # no folder "sqlite:" or "postgresql:" made


def test_a_bad_db_is_one_line_and_exit_code_2(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "file").write_text("")
    for db in ("mysql://radscan@db/records", str(tmp_path / "file" / "s.sqlite")):
        assert main(["history", "--db", db]) == 2
        (line,) = capsys.readouterr().err.splitlines()
        assert line.startswith("radscan: error: db ")


def test_records_are_never_overwritten_by_a_new_scan(tmp_path: Path, tiny: dict[str, Any],
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    scenario = tmp_path / "room.json"
    scenario.write_text(json.dumps(tiny))
    out, db = tmp_path / "out", tmp_path / "s.sqlite"
    scan = ["scan", "--scenario", str(scenario), "--out", str(out), "--db", str(db), "--quiet"]
    assert main([*scan, "--seed", "0"]) == 0
    first = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    capsys.readouterr()
    assert main([*scan, "--seed", "1"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line == (f"radscan: error: --out {str(out)!r} holds an earlier survey (mission.json): "
                    "records are never overwritten; choose another folder, or continue it with "
                    f"--resume {str(out)!r}")
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == first
    assert len(SurveyDB(db).history()) == 1  # and no record of the refused scan
    # a folder a killed scan left (its rows, no report yet) is refused the same way
    (tmp_path / "killed").mkdir()
    (tmp_path / "killed" / "measurements.csv").write_text("t0,t1,x0,y0,x1,y1,counts\n")
    assert main([*scan[:3], "--out", str(tmp_path / "killed"), "--no-db"]) == 2
    assert "holds an earlier survey (measurements.csv)" in capsys.readouterr().err
