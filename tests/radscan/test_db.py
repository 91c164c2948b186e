"""The survey database keeps every record and never changes one."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from radscan import SurveyDB
from radscan.db import DatabaseError, default_db_path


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
