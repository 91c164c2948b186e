"""The radmap benchmark suite runs in its quick form and reports every case."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

from benchmarks import __main__ as cli


def test_quick_suite_runs(tmp_path: Path) -> None:
    path = tmp_path / "r.json"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli.main(["radmap", "--quick", "--no-survey", "--json", str(path)]) == 0
    report = json.loads(path.read_text())
    names = [c["name"] for c in report["localisation"]]
    assert "1 x 0.3" in names and "0 sources" in names
    assert "clearance, trigger 0.15" in out.getvalue()
    assert report["fit_time_s"]["intervals"] > 300
