"""The ``radscan`` command line: scan, history, and one clear line per bad input (exit code 2)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from radscan.cli import main

ROOT = Path(__file__).resolve().parents[2]


def _write(path: Path, data: dict[str, Any]) -> Path:
    path.write_text(json.dumps(data))
    return path


def test_scan_then_history(tmp_path: Path, tiny: dict[str, Any],
                           capsys: pytest.CaptureFixture[str]) -> None:
    tiny["sources"] = [{"x": 1.2, "y": 0.8, "strength": 0.3}]
    scenario = _write(tmp_path / "room.json", tiny)
    db = tmp_path / "s.sqlite"
    code = main(["scan", "--scenario", str(scenario), "--out", str(tmp_path / "out"),
                 "--seed", "0", "--db", str(db), "--quiet"])
    out = capsys.readouterr().out.splitlines()
    assert code == 0
    assert out == ["verdict: CONTAMINATED at trigger 0.15 uSv/h at 1 m [SIMULATED: no robot "
                   "drove]",
                   f"report: {(tmp_path / 'out' / 'report.html').resolve()}"]
    assert main(["history", "--db", str(db), "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["status"] == "contaminated" and row["room"] == "tiny room" and row["simulated"]
    assert main(["history", "--db", str(db)]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].split()[:4] == ["started", "(UTC)", "room", "robot"]
    assert "contaminated" in table[1] and "SIMULATED" in table[1]


def test_a_simulated_scan_never_joins_the_real_records(
        tmp_path: Path, tiny: dict[str, Any], monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    scenario = _write(tmp_path / "room.json", tiny)
    assert main(["scan", "--scenario", str(scenario), "--out", str(tmp_path / "out"),
                 "--seed", "0", "--quiet"]) == 0
    assert (tmp_path / "data" / "radscan" / "surveys-simulated.sqlite").exists()
    assert not (tmp_path / "data" / "radscan" / "surveys.sqlite").exists()
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["simulated"] is True and report["title"].startswith("SIMULATED")
    page = (tmp_path / "out" / "report.html").read_text()
    assert "SIMULATED SURVEY: no robot drove" in page
    assert "Signature:" not in page and "a simulated survey is not signed" in page


BAD = [
    ({"trigger": 0.1}, "scenario must have a field 'room'"),
    ({"room": {"width_m": -1, "height_m": 2, "cell_m": 0.5}, "trigger": 0.1},
     "room.width_m must be a positive number, got -1"),
    ({"room": {"width_m": 2, "height_m": 2, "cell_m": 0.5, "start": [1, 1],
               "blocked": [[1, 1]]}, "trigger": 0.1}, "room.start [1, 1] is a blocked cell"),
    ({"room": {"map": "missing.yaml", "cell_m": 0.5}, "trigger": 0.1}, "does not exist"),
]


@pytest.mark.parametrize(("data", "message"), BAD)
def test_bad_scenario_is_one_line_and_exit_code_2(tmp_path: Path, data: dict[str, Any],
                                                  message: str,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    scenario = _write(tmp_path / "bad.json", data)
    code = main(["scan", "--scenario", str(scenario), "--out", str(tmp_path / "o"), "--no-db"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("radscan: error: ") and message in err
    assert not (tmp_path / "o").exists()


def test_resume_of_nothing_and_mixed_options(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scan", "--resume", str(tmp_path), "--no-db"]) == 2
    assert "no mission.json" in capsys.readouterr().err
    assert main(["scan", "--resume", str(tmp_path), "--seed", "1", "--no-db"]) == 2
    assert "drop --scenario, --out and --seed" in capsys.readouterr().err


def test_the_installed_command_exits_2_on_a_missing_file(tmp_path: Path) -> None:
    run = subprocess.run([sys.executable, "-m", "radscan", "scan", "--scenario",
                          str(tmp_path / "nope.json"), "--no-db"], capture_output=True,
                         text=True, cwd=ROOT, timeout=60)
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        f"radscan: error: scenario file {str(tmp_path / 'nope.json')!r} does not exist"]
