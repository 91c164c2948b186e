"""A scan killed with SIGKILL at random moments resumes and ends as an uninterrupted scan does.

The killed scan runs as ``python -m radscan scan`` in a subprocess, is killed (``SIGKILL``) at a
random moment after each start, at least ten times, and is started again with ``--resume``. Before
each resume the rows on disk must be the first rows of the uninterrupted run (nothing lost,
nothing changed); at the end the measurements, the database rows and the verdict must be those of
the uninterrupted run.

A real robot's mission (``scan --robot``) keeps no robot in its checkpoint: killed mid-drive over
``radscan hil``, it resumes with ``--robot``, its ports opened again from the configuration.
"""

from __future__ import annotations

import copy
import json
import math
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from radscan import SurveyDB, run_scan
from radscan.cli import main
from radscan.files import HEADER, read_measurements
from radscan.records import MissionFolder
from tests.radscan.conftest import TINY
from tests.radscan.test_hil import SOURCE, _room, _start_hil, _stop_hil

ROOT = Path(__file__).resolve().parents[2]
KILLS = 10
SPEEDUP = "8"  # slow enough that each start makes a row or two before its kill


def _rows(path: Path) -> list[str]:
    if not path.exists():
        return []
    text = path.read_text()
    assert text.startswith(HEADER) or text == ""
    return [ln for ln in text.splitlines(keepends=True)[1:] if ln.endswith("\n")]


def _start(args: list[str], speedup: str | None = SPEEDUP) -> subprocess.Popen[bytes]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH",
                                                                                  "")]))
    pace = [] if speedup is None else ["--speedup", speedup]
    return subprocess.Popen([sys.executable, "-m", "radscan", "scan", *args, "--quiet", *pace],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def test_sigkill_at_random_moments_loses_and_duplicates_nothing(tmp_path: Path,
                                                                tiny: dict[str, Any]) -> None:
    tiny["sources"] = [{"x": 1.2, "y": 0.8, "strength": 0.3}]
    scenario = tmp_path / "room.json"
    scenario.write_text(json.dumps(tiny))
    reference = run_scan(tiny, tmp_path / "ref", seed=7).to_dict()
    want = _rows(tmp_path / "ref" / "measurements.csv")

    out, db = tmp_path / "killed", tmp_path / "s.sqlite"
    rng = random.Random(1)
    first = ["--scenario", str(scenario), "--out", str(out), "--seed", "7", "--db", str(db)]
    proc = _start(first)
    kills = 0
    deadline = time.monotonic() + 240
    while True:
        # kill at a random moment: after a random number of new rows (0: maybe before the first)
        # and a random extra delay, unless the scan ends first
        before, wait_rows = len(_rows(out / "measurements.csv")), rng.randint(0, 2)
        extra = rng.uniform(0.0, 0.3)
        while proc.poll() is None and len(_rows(out / "measurements.csv")) < before + wait_rows:
            assert time.monotonic() < deadline, "the scan made no progress"
            time.sleep(0.01)
        time.sleep(extra)
        if proc.poll() is not None or kills == KILLS + 2:
            break
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        kills += 1
        got = _rows(out / "measurements.csv")
        assert got == want[:len(got)], f"rows on disk differ after kill {kills}"
        # killed before the mission was written down, nothing started: the scan starts anew
        started = (out / "mission.json").exists()
        proc = _start(["--resume", str(out), "--db", str(db)] if started else first)
    stdout, stderr = proc.communicate()
    assert proc.returncode == 0, stderr.decode()
    assert kills >= KILLS, f"the scan ended after {kills} kills; slow it down"
    assert _rows(out / "measurements.csv") == want
    report = json.loads((out / "report.json").read_text())
    assert report["verdict"]["status"] == reference["verdict"]["status"] == "contaminated"
    assert report["sources"] == reference["sources"]
    assert stdout.decode().startswith("verdict: CONTAMINATED")
    survey = SurveyDB(db)
    (row,) = survey.history()
    assert row["status"] == "contaminated"
    rows = read_measurements(out / "measurements.csv").tolist()
    assert survey.measurements(row["id"]) == [tuple(r[:6]) + (int(r[6]),) for r in rows]


# --- a real robot's mission: the robot is opened again from its configuration -----------------
@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder of a finished simulated mission of the tiny room (copy it to change it)."""
    out = tmp_path_factory.mktemp("finished") / "done"
    run_scan(copy.deepcopy(TINY), out, seed=3)
    return out


def test_a_real_robots_mission_resumes_only_with_its_configuration(
        tmp_path: Path, finished: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = Path(shutil.copytree(finished, tmp_path / "done"))
    folder = MissionFolder(out)
    assert folder.robot_kept() is True  # a simulated robot is in its checkpoint
    # a checkpoint as a real robot's is written: everything but the robot on ports
    folder.save_checkpoint({**folder.load_checkpoint(), "robot": None})
    assert folder.robot_kept() is False
    assert main(["scan", "--resume", str(out), "--no-db"]) == 2
    assert "drove a real robot, which is opened again from its configuration: give it with " \
           "--robot FILE" in capsys.readouterr().err


def test_a_simulated_mission_resumes_without_a_robot_configuration(
        tmp_path: Path, finished: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # refused before the configuration is read (there is none) and before any preflight
    assert main(["scan", "--resume", str(finished), "--robot", str(tmp_path / "none.toml")]) == 2
    assert "drove the simulated robot kept in its checkpoint: drop --robot" in \
        capsys.readouterr().err


def _wait_rows(path: Path, rows: int, proc: subprocess.Popen[bytes], seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while len(_rows(path)) < rows:
        assert proc.poll() is None, "the scan ended before it was killed"
        assert time.monotonic() < deadline, "the scan made no progress"
        time.sleep(0.2)


@pytest.mark.slow
def test_a_real_robots_mission_killed_mid_drive_resumes_over_the_hil(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # at a constant 0.1 m/s (not timed to the detection limit): a short drive
    room = {**_room([SOURCE]), "timing": "constant", "speed_mps": 0.1}
    hil, config = _start_hil(tmp_path, room, seed=5)
    out = tmp_path / "scan"
    try:
        scan = _start(["--robot", str(config), "--scenario", str(tmp_path / "room.json"),
                       "--out", str(out), "--no-db", "--seed", "1"], speedup=None)
        _wait_rows(out / "measurements.csv", 8, scan, seconds=180)  # 30 s preflight first
        scan.send_signal(signal.SIGKILL)  # a crash mid-drive: the wheels stop on the watchdog
        scan.wait()
        before = _rows(out / "measurements.csv")
        assert MissionFolder(out).state()["phase"] == "drive"
        assert MissionFolder(out).robot_kept() is False  # the ports were not pickled
        rc = main(["scan", "--robot", str(config), "--resume", str(out), "--no-db", "--quiet"])
    finally:
        stopped = _stop_hil(hil, signal.SIGINT)
    captured = capsys.readouterr()
    assert rc == 0, captured.out + captured.err
    report = json.loads((out / "report.json").read_text())
    assert report["outcome"] == "done" and report["simulated"] is True
    assert report["robot"]["kind"] == "HardwareRobot"
    cov = report["coverage"]
    assert cov["cells_visited"] == cov["cells_required"] == 4
    assert report["verdict"]["status"] == "contaminated"
    assert min(math.dist((s["x"], s["y"]), (SOURCE["x"], SOURCE["y"]))
               for s in report["sources"]) < 0.15
    # the rows before the crash are kept as they were; the interval the crash broke is dropped
    # (the next row starts after the robot was opened again), none is counted twice
    after = _rows(out / "measurements.csv")
    assert after[:len(before)] == before and len(after) > len(before)
    last_end = float(before[-1].split(",")[1])
    first_start = float(after[len(before)].split(",")[0])
    assert first_start > last_end
    assert "the robot opened again after" in (out / "run.log").read_text()
    assert "0 collisions" in stopped
