"""A scan killed with SIGKILL at random moments resumes and ends as an uninterrupted scan does.

The killed scan runs as ``python -m radscan scan`` in a subprocess, is killed (``SIGKILL``) at a
random moment after each start, at least ten times, and is started again with ``--resume``. Before
each resume the rows on disk must be the first rows of the uninterrupted run (nothing lost,
nothing changed); at the end the measurements, the database rows and the verdict must be those of
the uninterrupted run.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from radscan import SurveyDB, run_scan
from radscan.files import HEADER, read_measurements

ROOT = Path(__file__).resolve().parents[2]
KILLS = 10
SPEEDUP = "8"  # slow enough that each start makes a row or two before its kill


def _rows(path: Path) -> list[str]:
    if not path.exists():
        return []
    text = path.read_text()
    assert text.startswith(HEADER) or text == ""
    return [ln for ln in text.splitlines(keepends=True)[1:] if ln.endswith("\n")]


def _start(args: list[str]) -> subprocess.Popen[bytes]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH",
                                                                                  "")]))
    return subprocess.Popen([sys.executable, "-m", "radscan", "scan", *args, "--quiet",
                             "--speedup", SPEEDUP], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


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
