"""The survey database: rooms, surveys, measurements and verdicts in one SQLite file.

Clearance records are kept for years, so nothing in it is ever changed or deleted: every table has
triggers that refuse ``UPDATE`` and ``DELETE``, and a record is added in its own transaction (WAL
mode). A survey is keyed by the mission's id, so a resumed mission adds to the same survey, and a
measurement by ``(survey, seq)``: the row a resumed mission computes again is not stored twice.
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import threading
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Protocol

from radscan.errors import RadscanError

_SCHEMA = """
CREATE TABLE IF NOT EXISTS rooms (
    id INTEGER PRIMARY KEY, name TEXT NOT NULL, fingerprint TEXT NOT NULL UNIQUE,
    room_json TEXT NOT NULL, created_at TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS surveys (
    id TEXT PRIMARY KEY, room_id INTEGER NOT NULL REFERENCES rooms(id), started_at TEXT NOT NULL,
    out_dir TEXT NOT NULL, seed INTEGER, version TEXT NOT NULL, scenario_json TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS measurements (
    survey_id TEXT NOT NULL REFERENCES surveys(id), seq INTEGER NOT NULL,
    t0 REAL NOT NULL, t1 REAL NOT NULL, x0 REAL NOT NULL, y0 REAL NOT NULL,
    x1 REAL NOT NULL, y1 REAL NOT NULL, counts INTEGER NOT NULL, PRIMARY KEY (survey_id, seq));
CREATE TABLE IF NOT EXISTS verdicts (
    survey_id TEXT PRIMARY KEY REFERENCES surveys(id), finished_at TEXT NOT NULL,
    outcome TEXT NOT NULL, status TEXT NOT NULL, trigger REAL NOT NULL, sources INTEGER NOT NULL,
    report_json TEXT NOT NULL);
"""
_TABLES = ("rooms", "surveys", "measurements", "verdicts")


class DatabaseError(RadscanError, RuntimeError):
    """The survey database cannot be opened or refuses a record."""


class SurveyStore(Protocol):
    """What a mission writes its records to (:class:`SurveyDB` is one): rooms, surveys,
    measurements and verdicts, each added once and never changed."""

    def add_room(self, name: str, room: dict[str, Any]) -> int: ...

    def add_survey(self, survey_id: str, room_id: int, out_dir: str, seed: int | None,
                   scenario: dict[str, Any]) -> None: ...

    def add_measurement(self, survey_id: str, seq: int,
                        row: tuple[float, float, float, float, float, float, int]) -> None: ...

    def add_verdict(self, survey_id: str, outcome: str, status: str, trigger: float,
                    sources: int, report: dict[str, Any]) -> None: ...


def default_db_path(simulated: bool = False) -> Path:
    """``$XDG_DATA_HOME/radscan/surveys.sqlite`` (``~/.local/share`` when unset), and beside it
    ``surveys-simulated.sqlite`` for simulated scans, so that they never join the real records.

    Examples
    --------
    >>> default_db_path().name, default_db_path(simulated=True).name
    ('surveys.sqlite', 'surveys-simulated.sqlite')
    """
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    name = "surveys-simulated.sqlite" if simulated else "surveys.sqlite"
    return Path(base) / "radscan" / name


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class SurveyDB:
    """The survey database at ``path`` (created with its folder when missing).

    Safe to share between threads (one connection behind a lock).

    Parameters
    ----------
    path : str or Path, optional
        The SQLite file; :func:`default_db_path` by default.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> db = SurveyDB(pathlib.Path(tempfile.mkdtemp()) / "s.sqlite")
    >>> room = db.add_room("room 3", {"width_m": 4.0})
    >>> db.add_survey("m-1", room, out_dir="/tmp/m-1", seed=0, scenario={"trigger": 0.1})
    >>> db.add_measurement("m-1", 0, (0.0, 1.0, 0.5, 0.5, 0.55, 0.5, 3))
    >>> db.add_verdict("m-1", "done", "clean", trigger=0.1, sources=0, report={})
    >>> [(s["id"], s["status"], s["measurements"]) for s in db.history()]
    [('m-1', 'clean', 1)]
    """

    def __init__(self, path: str | Path | None = None) -> None:
        self.path = Path(path) if path is not None else default_db_path()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._con = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
            self._con.execute("PRAGMA journal_mode=WAL")
            self._con.execute("PRAGMA synchronous=NORMAL")
            self._con.execute("PRAGMA foreign_keys=ON")
            self._con.executescript(_SCHEMA + "".join(
                f"CREATE TRIGGER IF NOT EXISTS keep_{t}_{op.lower()} BEFORE {op} ON {t} "
                f"BEGIN SELECT RAISE(ABORT, 'survey records are kept: no {op} on {t}'); END;"
                for t in _TABLES for op in ("UPDATE", "DELETE")))
        except (sqlite3.Error, OSError) as exc:
            raise DatabaseError(f"db {str(self.path)!r} cannot be opened: {exc}") from None
        self._lock = threading.Lock()

    def close(self) -> None:
        """Close the connection."""
        with self._lock:
            self._con.close()

    def _write(self, sql: str, args: tuple[Any, ...]) -> sqlite3.Cursor:
        with self._lock:
            try:
                return self._con.execute(sql, args)
            except sqlite3.Error as exc:
                raise DatabaseError(f"db {str(self.path)!r} refused a record: {exc}") from None

    def add_room(self, name: str, room: dict[str, Any]) -> int:
        """The id of the room described by ``room`` (a JSON-ready dict), added when new."""
        text = json.dumps(room, sort_keys=True)
        fingerprint = hashlib.sha256(text.encode()).hexdigest()
        self._write("INSERT OR IGNORE INTO rooms (name, fingerprint, room_json, created_at) "
                    "VALUES (?, ?, ?, ?)", (name, fingerprint, text, _now()))
        row = self._write("SELECT id FROM rooms WHERE fingerprint = ?", (fingerprint,)).fetchone()
        return int(row[0])

    def add_survey(self, survey_id: str, room_id: int, out_dir: str, seed: int | None,
                   scenario: dict[str, Any]) -> None:
        """Record a survey's start (kept as it is when the survey already exists)."""
        from radscan.version import __version__

        self._write("INSERT OR IGNORE INTO surveys (id, room_id, started_at, out_dir, seed, "
                    "version, scenario_json) VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (survey_id, room_id, _now(), out_dir, seed, __version__,
                     json.dumps(scenario, sort_keys=True)))

    def add_measurement(self, survey_id: str, seq: int,
                        row: tuple[float, float, float, float, float, float, int]) -> None:
        """Add counting interval ``seq`` = ``(t0, t1, x0, y0, x1, y1, counts)`` of a survey."""
        self._write("INSERT OR IGNORE INTO measurements VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (survey_id, seq, *row))

    def add_verdict(self, survey_id: str, outcome: str, status: str, trigger: float,
                    sources: int, report: dict[str, Any]) -> None:
        """Record how a survey ended (``outcome``: done or aborted) and its verdict."""
        self._write("INSERT INTO verdicts VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (survey_id, _now(), outcome, status, trigger, sources,
                     json.dumps(report, sort_keys=True)))

    def history(self) -> list[dict[str, Any]]:
        """Every survey, oldest first, with its room, verdict (None while open) and row count."""
        rows = self._write(
            "SELECT s.id, r.name, s.started_at, v.finished_at, v.outcome, v.status, v.trigger, "
            "v.sources, s.out_dir, s.seed, "
            "(SELECT COUNT(*) FROM measurements m WHERE m.survey_id = s.id), "
            "CASE WHEN v.report_json IS NULL THEN NULL "
            "ELSE json_extract(v.report_json, '$.simulated') IS 1 "
            "OR json_extract(v.report_json, '$.simulation') IS NOT NULL END "
            "FROM surveys s JOIN rooms r ON r.id = s.room_id "
            "LEFT JOIN verdicts v ON v.survey_id = s.id ORDER BY s.started_at, s.rowid", ()
        ).fetchall()
        keys = ("id", "room", "started_at", "finished_at", "outcome", "status", "trigger",
                "sources", "out_dir", "seed", "measurements")
        # real or simulated is known from the verdict's report (None while a survey is open)
        return [{**dict(zip(keys, row[:-1], strict=True)),
                 "simulated": None if row[-1] is None else bool(row[-1])} for row in rows]

    def measurements(self, survey_id: str) -> list[tuple[Any, ...]]:
        """The counting intervals of a survey in order: ``(t0, t1, x0, y0, x1, y1, counts)``."""
        return self._write("SELECT t0, t1, x0, y0, x1, y1, counts FROM measurements "
                           "WHERE survey_id = ? ORDER BY seq", (survey_id,)).fetchall()
