"""The survey records on a real PostgreSQL server (started for the session by the ``postgres``
fixture: Debian's initdb and pg_ctl in a temporary folder, on 127.0.0.1)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from radscan import SurveyDB
from radscan.cli import main
from radscan.db import SCHEMA_VERSION, DatabaseUnavailable
from radscan.files import read_measurements
from tests.radscan.conftest import Records

psycopg = pytest.importorskip("psycopg", reason="needs psycopg (the postgres extra)")


def _history(url: str) -> list[dict[str, Any]]:
    db = SurveyDB(url)
    try:
        return db.history()
    finally:
        db.close()


def test_the_same_records_and_guarantees_as_sqlite(postgres: Records) -> None:
    db = SurveyDB(postgres.app_url)
    assert db.schema_version() == SCHEMA_VERSION
    room = db.add_room("pg room", {"width_m": 4.0, "b": [1, 2]})
    assert db.add_room("pg room", {"b": [1, 2], "width_m": 4.0}) == room
    db.add_survey("pg-a", room, out_dir="/tmp/pg-a", seed=2**62 + 3, scenario={"trigger": 0.1})
    db.add_survey("pg-a", room, out_dir="/elsewhere", seed=1, scenario={})  # kept as first
    rows = [(0.1, 1.1, 0.5, 0.5, 0.55, 0.5, 3), (1.1, 2.1, 0.55, 0.5, 0.6, 1 / 3, 1)]
    for seq, row in enumerate(rows):
        db.add_measurement("pg-a", seq, row)
    db.add_measurement("pg-a", 1, rows[1])  # computed again by a resumed mission: stored once
    db.add_verdict("pg-a", "done", "clean", trigger=0.1, sources=0, report={"simulated": True})
    (entry,) = [r for r in db.history() if r["id"] == "pg-a"]
    assert (entry["out_dir"], entry["seed"], entry["status"], entry["measurements"],
            entry["simulated"]) == ("/tmp/pg-a", 2**62 + 3, "clean", 2, True)
    assert db.measurements("pg-a") == rows  # doubles, exactly as given
    with pytest.raises(Exception, match="refused a record"):
        db.add_measurement("no such survey", 0, rows[0])
    db.close()


def test_the_applications_role_may_not_change_a_record(postgres: Records) -> None:
    db = SurveyDB(postgres.app_url)
    db.add_survey("pg-keep", db.add_room("keep", {}), "/tmp/k", 0, {})
    db.add_measurement("pg-keep", 0, (0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 5))
    db.close()
    changes = ("UPDATE measurements SET counts = 0", "DELETE FROM measurements",
               "DELETE FROM surveys", "UPDATE rooms SET name = 'x'", "TRUNCATE verdicts",
               "DELETE FROM schema_version")
    with psycopg.connect(postgres.app_url, autocommit=True) as con:
        for sql in changes:  # no privilege: the server refuses before the trigger
            with pytest.raises(psycopg.errors.InsufficientPrivilege):
                con.execute(sql)
    with psycopg.connect(postgres.owner_url, autocommit=True) as con:
        for sql in changes:  # the owner may, but the keep trigger refuses
            with pytest.raises(psycopg.errors.RaiseException, match="survey records are kept"):
                con.execute(sql)
        (total,) = con.execute("SELECT SUM(counts) FROM measurements "
                               "WHERE survey_id = 'pg-keep'").fetchone()
    assert total == 5


def test_a_bad_url_no_server_or_wrong_credentials_is_one_line_and_exit_2(
        postgres: Records, tmp_path: Path, tiny: dict[str, Any],
        capsys: pytest.CaptureFixture[str]) -> None:
    scenario = tmp_path / "room.json"
    scenario.write_text(json.dumps(tiny))
    port = postgres.server.port
    before = len(_history(postgres.app_url))
    bad = {f"postgresql://radscan_app:wrong@127.0.0.1:{port}/records":
           'password authentication failed for user "radscan_app"',
           "postgresql://radscan_app:app-pw@127.0.0.1:1/records": "Connection refused",
           "postgresql://radscan_app@127.0.0.1:port/records": "invalid integer value"}
    for k, (url, reason) in enumerate(bad.items()):
        out = tmp_path / f"out{k}"
        assert main(["scan", "--scenario", str(scenario), "--out", str(out), "--db", url,
                     "--quiet"]) == 2
        (line,) = capsys.readouterr().err.splitlines()
        assert line.startswith("radscan: error: db 'postgresql://radscan_app") and reason in line
        assert "wrong" not in line  # the password is never shown
        assert not out.exists()  # nothing started
    assert len(_history(postgres.app_url)) == before  # and no half-written record


def test_a_role_that_may_not_migrate_the_schema_is_told_so(postgres: Records) -> None:
    postgres.server.add_database("fresh", owner="fresh_owner", password="f-pw")
    url = postgres.server.url("radscan_app", "app-pw", "fresh")
    with pytest.raises(DatabaseUnavailable, match="cannot be migrated by this role.*permission "
                                                  "denied.*run radscan once as the tables' owner"):
        SurveyDB(url)


def test_missions_opening_a_new_database_at_once_migrate_it_once(postgres: Records) -> None:
    url = postgres.server.add_database("racing", owner="racing_owner", password="r-pw")
    errors: list[BaseException] = []

    def open_db() -> None:
        try:
            SurveyDB(url).close()
        except BaseException as exc:  # noqa: BLE001  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=open_db) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    with psycopg.connect(url) as con:
        versions = [v for (v,) in con.execute("SELECT version FROM schema_version ORDER BY 1")]
    assert versions == list(range(1, SCHEMA_VERSION + 1))


def scan_at_once(url: str, scenario: Path, outs: list[Path], speedup: float = 20.0) -> None:
    """``radscan scan --db URL`` in one process per folder, all started before any is waited
    for; each must succeed."""
    env = {**os.environ, "RADSCAN_PDF": "off"}
    procs = [subprocess.Popen([sys.executable, "-m", "radscan", "scan", "--scenario",
                               str(scenario), "--out", str(out), "--db", url, "--seed", str(k),
                               "--speedup", str(speedup), "--quiet"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for k, out in enumerate(outs)]
    for proc in procs:
        stdout, stderr = proc.communicate(timeout=300)
        assert proc.returncode == 0, stderr


def rows_match_csv(db: SurveyDB, out: Path) -> int:
    """The survey's rows in the database are its measurements.csv, each once: their number."""
    survey_id = json.loads((out / "mission.json").read_text())["id"]
    stored = np.array(db.measurements(survey_id), dtype=float).reshape(-1, 7)
    written = read_measurements(out / "measurements.csv")
    assert stored.shape == written.shape  # none lost, none twice
    np.testing.assert_array_equal(stored, written)
    return int(stored.shape[0])


@pytest.mark.slow
def test_two_missions_writing_at_once_lose_and_duplicate_no_row(
        postgres: Records, tmp_path: Path, tiny: dict[str, Any],
        capsys: pytest.CaptureFixture[str]) -> None:
    # one round here (two CLI processes at once, about 20 s on 2 cores); the goal's ten rounds
    # are `python -m benchmarks records`
    tiny["sources"] = [{"x": 1.2, "y": 0.8, "strength": 0.3}]
    scenario = tmp_path / "room.json"
    scenario.write_text(json.dumps(tiny))
    db = SurveyDB(postgres.app_url)
    outs = [tmp_path / f"mission{k}" for k in range(2)]
    scan_at_once(postgres.app_url, scenario, outs)
    assert all(rows_match_csv(db, out) > 10 for out in outs)
    db.close()
    assert main(["history", "--db", postgres.app_url, "--json"]) == 0
    listed = {r["out_dir"]: r for r in json.loads(capsys.readouterr().out)}
    for out in outs:
        entry = listed[str(out.resolve())]
        assert entry["status"] == "contaminated" and entry["simulated"] is True
