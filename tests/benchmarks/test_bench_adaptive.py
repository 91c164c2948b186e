"""The adaptive benchmark runs in its quick form; its figures agree with what it re-checks."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

from benchmarks import __main__ as cli


def test_quick_adaptive_suite(tmp_path: Path) -> None:
    path = tmp_path / "r.json"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli.main(["adaptive", "--quick", "--quiet", "--json", str(path)]) == 0
    report = json.loads(path.read_text())
    assert "SPRT lower bound s" in out.getvalue() and "% of one core" in out.getvalue()
    assert [c["case"] for c in report["cases"]] == ["clean", "1.0 x trigger", "1.5 x trigger"]
    for case in report["cases"]:
        assert case["clean"] + case["contaminated"] + case["undetermined"] == case["rooms"] == 2
        for r in case["runs"]:
            # truncated at the planned survey's time; an alarm only inside the survey
            assert r["time_s"] <= case["planned_s"] + 1e-6
            assert r["first_alarm_s"] is None or r["first_alarm_s"] <= r["time_s"] + 1e-6
            assert (r["status"] == "clean") == (r["undecided"] == 0 and r["first_alarm_s"] is None)
    (bound,) = report["bounds"]
    assert bound["bound"]["status"] == "optimal" and bound["sprt_bound_s"] > 0
    assert 0 < report["wall"]["core_share"] < 1
