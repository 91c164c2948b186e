"""Smoke test of ``python -m benchmarks web`` on a tiny room: it runs, and its report holds what it
says (states of the drive seen by every watcher, a latency per state, whole scans that ended)."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from benchmarks import __main__ as cli

pytest.importorskip("radmap")
pytest.importorskip("uvicorn")


def test_web_suite_on_a_tiny_room(tmp_path: Path) -> None:
    scenario = tmp_path / "tiny.json"
    scenario.write_text(json.dumps({"room": {"width_m": 2.0, "height_m": 2.0, "cell_m": 0.5},
                                    "trigger": 0.15, "speed_mps": 0.2, "second_pass": False}))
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
    for run in (one, two):
        assert min(run["states"]) >= 5  # 2 s of the drive at 10 states a second, some planning
        assert run["latency_s"]["n"] == sum(run["states"])
        assert 0 <= run["latency_s"]["median"] <= run["latency_s"]["max"] < 2.0
        assert run["estop_was_running"] and 0 < run["estop_robot_s"] < 1.0
    assert all(s["phase"] == "done" for runs in report["scans"].values() for s in runs)
