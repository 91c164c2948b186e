"""Smoke test of ``python -m benchmarks web`` on a tiny room: it runs, and its report holds what it
says (states of the drive seen by every watcher, a latency per state, whole scans that ended)."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from benchmarks import __main__ as cli

pytest.importorskip("uvicorn", reason="needs uvicorn (the web extra)")


def test_web_suite_on_a_tiny_room(tmp_path: Path) -> None:
    # constant speed: the drive starts at once instead of after timing the pass to the limit
    scenario = tmp_path / "tiny.json"
    scenario.write_text(json.dumps({"room": {"width_m": 2.0, "height_m": 2.0, "cell_m": 0.5},
                                    "trigger": 0.15, "speed_mps": 0.2, "timing": "constant",
                                    "second_pass": False}))
    path = tmp_path / "web.json"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert cli.main(["web", "--scenario", str(scenario), "--seconds", "2", "--speedup", "5",
                         "--fast-speedup", "100", "--repeats", "1", "--watchers", "2",
                         "--quiet", "--json", str(path)]) == 0
    report = json.loads(path.read_text())
    assert "slowdown with 2 watchers" in printed.getvalue()
    one, two = report["watched"]
    assert (one["watchers"], len(one["states"]), len(two["states"])) == (1, 1, 2)
    # what the figures are, not how large: their sizes depend on the machine's load
    for run in (one, two):
        assert min(run["states"]) >= 1  # every watcher saw the drive
        assert run["latency_s"]["n"] == sum(run["states"])
        latency = run["latency_s"]
        assert 0 <= latency["median"] <= latency["p95"] <= latency["max"]
        rate = run["rate_hz"]
        assert 0 < rate["min"] <= rate["median"] <= rate["max"]
        # the drive at speed-up 5 takes longer than the 2 s watched, so the stop finds it running
        assert run["estop_was_running"] and run["estop_robot_s"] > 0
    assert all(s["phase"] == "done" for runs in report["scans"].values() for s in runs)
