"""The survey database: rooms, surveys, measurements and verdicts, in SQLite or PostgreSQL.

:class:`SurveyDB` is the one front door: ``SurveyDB(path)`` opens (or creates) a SQLite file,
the default for one robot; ``SurveyDB("postgresql://user:pw@host/db")`` a hospital's
PostgreSQL server (psycopg 3, :mod:`radscan.dbpg`), where several robots keep their records. A
text that names a URL scheme is never taken as a file name.

Both keep the same schema and the same guarantees. Clearance records are kept for years, so
nothing is ever changed or deleted: on every table a trigger refuses ``UPDATE`` and ``DELETE``
(and on PostgreSQL ``TRUNCATE``), and each record is one ``INSERT`` committed on its own. A
survey is keyed by the mission's id, so a resumed mission adds to the same survey, and a
measurement by ``(survey, seq)``: a row a resumed mission computes again is not stored twice
(``ON CONFLICT DO NOTHING``). Several missions may write at once (SQLite in WAL mode; a
PostgreSQL connection each). The schema has a version, kept in ``schema_version``: opening a
database brings it to :data:`SCHEMA_VERSION` in one transaction, and one written by a newer
radscan is refused.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import sqlite3
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Protocol

from radscan.dbbase import Backend, DatabaseError, DatabaseUnavailable, Dialect, is_url, redact

log = logging.getLogger(__name__)

_TABLES = ("rooms", "surveys", "measurements", "verdicts", "schema_version")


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


# --- the schema, shared by both dialects ----------------------------------------------------------
def _migrations(d: Dialect) -> list[list[str]]:
    """The statements of each schema version, in order: version ``k + 1`` is entry ``k``."""
    tables = [
        f"CREATE TABLE IF NOT EXISTS rooms (id {d.identity}, name TEXT NOT NULL, "
        "fingerprint TEXT NOT NULL UNIQUE, room_json TEXT NOT NULL, created_at TEXT NOT NULL)",
        "CREATE TABLE IF NOT EXISTS surveys (id TEXT PRIMARY KEY, room_id BIGINT NOT NULL "
        "REFERENCES rooms(id), started_at TEXT NOT NULL, out_dir TEXT NOT NULL, seed BIGINT, "
        "version TEXT NOT NULL, scenario_json TEXT NOT NULL)",
        "CREATE TABLE IF NOT EXISTS measurements (survey_id TEXT NOT NULL REFERENCES surveys(id), "
        "seq INTEGER NOT NULL, t0 DOUBLE PRECISION NOT NULL, t1 DOUBLE PRECISION NOT NULL, "
        "x0 DOUBLE PRECISION NOT NULL, y0 DOUBLE PRECISION NOT NULL, "
        "x1 DOUBLE PRECISION NOT NULL, y1 DOUBLE PRECISION NOT NULL, counts INTEGER NOT NULL, "
        "PRIMARY KEY (survey_id, seq))",
        "CREATE TABLE IF NOT EXISTS verdicts (survey_id TEXT PRIMARY KEY REFERENCES surveys(id), "
        "finished_at TEXT NOT NULL, outcome TEXT NOT NULL, status TEXT NOT NULL, "
        "trigger DOUBLE PRECISION NOT NULL, sources INTEGER NOT NULL, report_json TEXT NOT NULL)",
    ]
    keep = [sql.format(table=t) for t in _TABLES for sql in d.keep_triggers]
    return [
        tables + keep,  # 1: the records and their keep triggers
        # 2: the export and the history select surveys by date
        ["CREATE INDEX IF NOT EXISTS surveys_started_at ON surveys (started_at)"],
    ]


#: The schema version this radscan writes.
SCHEMA_VERSION = 2

_VERSION_TABLE = ("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER PRIMARY KEY, "
                  "applied_at TEXT NOT NULL, radscan TEXT NOT NULL)")

_HISTORY = (
    "SELECT s.id, r.name, s.started_at, v.finished_at, v.outcome, v.status, v.trigger, "
    "v.sources, s.out_dir, s.seed, "
    "(SELECT COUNT(*) FROM measurements m WHERE m.survey_id = s.id), "
    "CASE WHEN v.report_json IS NULL THEN NULL ELSE {simulated} END{extra} "
    "FROM surveys s JOIN rooms r ON r.id = s.room_id "
    "LEFT JOIN verdicts v ON v.survey_id = s.id{where} ORDER BY s.started_at, {tiebreak}")
_HISTORY_KEYS = ("id", "room", "started_at", "finished_at", "outcome", "status", "trigger",
                 "sources", "out_dir", "seed", "measurements")


# --- SQLite --------------------------------------------------------------------------------------
SQLITE = Dialect(
    name="sqlite",
    identity="INTEGER PRIMARY KEY",
    keep_triggers=tuple(
        f"CREATE TRIGGER IF NOT EXISTS keep_{{table}}_{op.lower()} BEFORE {op} ON {{table}} "
        f"BEGIN SELECT RAISE(ABORT, 'survey records are kept: no {op} on {{table}}'); END"
        for op in ("UPDATE", "DELETE")),
    simulated=("json_extract(v.report_json, '$.simulated') IS 1 "
               "OR json_extract(v.report_json, '$.simulation') IS NOT NULL"),
    tiebreak="s.rowid",
)


class _SQLite:
    """A SQLite file (WAL mode; one connection in autocommit mode)."""

    dialect = SQLITE

    def __init__(self, path: Path) -> None:
        self.where = str(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._con = sqlite3.connect(path, check_same_thread=False, isolation_level=None,
                                        timeout=30.0)
            self._con.execute("PRAGMA journal_mode=WAL")
            self._con.execute("PRAGMA synchronous=NORMAL")
            self._con.execute("PRAGMA foreign_keys=ON")
        except (sqlite3.Error, OSError) as exc:
            raise DatabaseUnavailable(f"db {self.where!r} cannot be opened: {exc}") from None

    def run(self, sql: str, args: Sequence[Any] = ()) -> list[tuple[Any, ...]]:
        return self._con.execute(sql, tuple(args)).fetchall()

    @contextmanager
    def transaction(self) -> Iterator[None]:
        self._con.execute("BEGIN IMMEDIATE")  # the write lock: one migration at a time
        try:
            yield
        except BaseException:
            self._con.execute("ROLLBACK")
            raise
        self._con.execute("COMMIT")

    def has_table(self, name: str) -> bool:
        return bool(self.run("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?",
                             (name,)))

    def close(self) -> None:
        self._con.close()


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


def _open_backend(where: str | Path) -> Backend:
    if is_url(where):
        scheme = str(where).split("://", 1)[0].lower()
        if scheme not in ("postgresql", "postgres"):
            raise DatabaseUnavailable(f"db {redact(str(where))!r}: unknown URL scheme "
                                      f"{scheme + '://'!r} (a SQLite file's path or a "
                                      "postgresql:// URL)")
        from radscan.dbpg import PostgreSQL

        return PostgreSQL(str(where))
    if str(where).lower().startswith(("postgresql:", "postgres:")):
        # Path("postgresql://h/db") is "postgresql:/h/db": a URL that went through a Path
        raise DatabaseUnavailable(f"db {str(where)!r} looks like a URL made into a path; "
                                  "pass the URL as text")
    return _SQLite(Path(where))


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class SurveyDB:
    """The survey database at ``where``: a SQLite file (created with its folder when missing)
    or a ``postgresql://`` URL; its schema brought to :data:`SCHEMA_VERSION` on opening.

    Safe to share between threads (one connection behind a lock).

    Parameters
    ----------
    where : str or Path, optional
        The SQLite file, or a PostgreSQL URL (text); :func:`default_db_path` by default.

    Raises
    ------
    DatabaseUnavailable
        The file cannot be opened, the URL is bad, the server does not answer or refuses the
        credentials, or the schema is newer than this radscan's, or needs a migration the role
        may not make.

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
    >>> db.schema_version()
    2
    """

    def __init__(self, where: str | Path | None = None) -> None:
        self._db = _open_backend(where if where is not None else default_db_path())
        self.where = self._db.where
        self.path = None if is_url(self.where) else Path(self.where)
        self._lock = threading.Lock()
        try:
            self._migrate()
        except BaseException:
            self._db.close()
            raise

    def close(self) -> None:
        """Close the connection."""
        with self._lock:
            self._db.close()

    def _run(self, sql: str, args: Sequence[Any] = ()) -> list[tuple[Any, ...]]:
        with self._lock:
            return self._db.run(sql, args)

    # --- the schema -----------------------------------------------------------------------------
    def schema_version(self) -> int:
        """The schema version the database is at (0: none yet)."""
        if not self._db.has_table("schema_version"):
            return 0
        (row,) = self._run("SELECT MAX(version) FROM schema_version")
        return int(row[0] or 0)

    def _migrate(self) -> None:
        if self.schema_version() == SCHEMA_VERSION:
            return  # the usual case; a role that may only read and add gets this far too
        with self._lock, self._db.transaction():
            self._db.run(_VERSION_TABLE)
            (row,) = self._db.run("SELECT MAX(version) FROM schema_version")
            current = int(row[0] or 0)  # read again: another mission may have migrated
            if current > SCHEMA_VERSION:
                raise DatabaseUnavailable(
                    f"db {self.where!r} has schema version {current}, newer than this radscan's "
                    f"{SCHEMA_VERSION}: upgrade radscan")
            from radscan.version import __version__

            for version, statements in enumerate(_migrations(self._db.dialect), start=1):
                if version <= current:
                    continue
                for sql in statements:
                    self._db.run(sql)
                self._db.run("INSERT INTO schema_version VALUES (?, ?, ?)",
                             (version, _now(), __version__))
                log.info("db %s: schema migrated to version %d", self.where, version)

    # --- records --------------------------------------------------------------------------------
    def _write(self, sql: str, args: Sequence[Any]) -> list[tuple[Any, ...]]:
        try:
            return self._run(sql, args)
        except DatabaseError:
            raise
        except Exception as exc:  # sqlite3.Error or psycopg.Error, the backend's own
            message = " ".join(str(exc).split())
            raise DatabaseError(f"db {self.where!r} refused a record: {message}") from None

    def add_room(self, name: str, room: dict[str, Any]) -> int:
        """The id of the room described by ``room`` (a JSON-ready dict), added when new."""
        text = json.dumps(room, sort_keys=True)
        fingerprint = hashlib.sha256(text.encode()).hexdigest()
        self._write("INSERT INTO rooms (name, fingerprint, room_json, created_at) "
                    "VALUES (?, ?, ?, ?) ON CONFLICT DO NOTHING", (name, fingerprint, text, _now()))
        (row,) = self._write("SELECT id FROM rooms WHERE fingerprint = ?", (fingerprint,))
        return int(row[0])

    def add_survey(self, survey_id: str, room_id: int, out_dir: str, seed: int | None,
                   scenario: dict[str, Any]) -> None:
        """Record a survey's start (kept as it is when the survey already exists)."""
        from radscan.version import __version__

        self._write("INSERT INTO surveys (id, room_id, started_at, out_dir, seed, version, "
                    "scenario_json) VALUES (?, ?, ?, ?, ?, ?, ?) ON CONFLICT DO NOTHING",
                    (survey_id, room_id, _now(), out_dir, seed, __version__,
                     json.dumps(scenario, sort_keys=True)))

    def add_measurement(self, survey_id: str, seq: int,
                        row: tuple[float, float, float, float, float, float, int]) -> None:
        """Add counting interval ``seq`` = ``(t0, t1, x0, y0, x1, y1, counts)`` of a survey."""
        values = (*(float(v) for v in row[:6]), int(row[6]))
        self._write("INSERT INTO measurements VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?) "
                    "ON CONFLICT DO NOTHING", (survey_id, seq, *values))

    def add_verdict(self, survey_id: str, outcome: str, status: str, trigger: float,
                    sources: int, report: dict[str, Any]) -> None:
        """Record how a survey ended (``outcome``: done or aborted) and its verdict."""
        self._write("INSERT INTO verdicts VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (survey_id, _now(), outcome, status, float(trigger), int(sources),
                     json.dumps(report, sort_keys=True)))

    # --- reading --------------------------------------------------------------------------------
    def history(self, since: datetime | None = None,
                until: datetime | None = None) -> list[dict[str, Any]]:
        """Every survey (or those started in ``[since, until)``), oldest first, with its room,
        verdict (None while open) and row count."""
        return self._surveys(since, until)

    def records(self, since: datetime | None = None,
                until: datetime | None = None) -> list[dict[str, Any]]:
        """The surveys started in ``[since, until)`` (either open), oldest first: the rows of
        :meth:`history` with the survey's ``scenario`` and its ``report`` (None while open)."""
        return self._surveys(since, until, full=True)

    def _surveys(self, since: datetime | None = None, until: datetime | None = None,
                 full: bool = False) -> list[dict[str, Any]]:
        where, args = [], []
        for op, moment in ((">=", since), ("<", until)):
            if moment is not None:
                where.append(f"s.started_at {op} ?")
                args.append(moment.astimezone(timezone.utc).isoformat(timespec="seconds"))
        d = self._db.dialect
        sql = _HISTORY.format(simulated=d.simulated, tiebreak=d.tiebreak,
                              extra=", s.scenario_json, v.report_json" if full else "",
                              where=" WHERE " + " AND ".join(where) if where else "")
        rows = []
        for row in self._run(sql, args):
            n = len(_HISTORY_KEYS)
            entry = dict(zip(_HISTORY_KEYS, row[:n], strict=True))
            # real or simulated is known from the verdict's report (None while a survey is open)
            entry["simulated"] = None if row[n] is None else bool(row[n])
            if full:
                entry["scenario"] = json.loads(row[n + 1])
                entry["report"] = None if row[n + 2] is None else json.loads(row[n + 2])
            rows.append(entry)
        return rows

    def measurements(self, survey_id: str) -> list[tuple[Any, ...]]:
        """The counting intervals of a survey in order: ``(t0, t1, x0, y0, x1, y1, counts)``."""
        return self._run("SELECT t0, t1, x0, y0, x1, y1, counts FROM measurements "
                         "WHERE survey_id = ? ORDER BY seq", (survey_id,))
