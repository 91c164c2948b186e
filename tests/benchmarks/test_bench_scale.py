"""Smoke test of the scale benchmark: the smallest quick setting, report structure, valid walks."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

import covplan
from benchmarks import __main__ as cli
from benchmarks import scale


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, str]:
    path = tmp_path_factory.mktemp("scale") / "scale.json"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert cli.main(["scale", "--quick", "--sizes", "16", "--json", str(path)]) == 0
    return json.loads(path.read_text()), printed.getvalue()


def test_report_holds_every_method_with_valid_walks(quick_report: tuple[dict, str]) -> None:
    report, _ = quick_report
    assert report["settings"]["quick"] and report["settings"]["sizes"] == [16]
    assert report["baseline_rss_mib"] > 0
    (entry,) = report["cases"]
    problem = scale.Case(**{k: entry["case"][k] for k in ("kind", "size", "obstacles", "seed")}
                         ).problem()
    assert entry["free_cells"] == problem.n_cells
    assert entry["comb_bound"] <= entry["lp_bound"]
    labels = [m["label"] for m in entry["methods"]]
    assert labels == ["auto", "lns", "exact", "heuristic", "lkh3 runs=1", "ortools 1s"]
    for m in entry["methods"]:
        result = m["result"]
        covplan.validate_path(problem, np.asarray(result["path"]))
        assert result["cost"] == len(result["path"]) >= result["lower_bound"]
        assert len(m["costs"]) == m["runs"] and result["cost"] == sorted(m["costs"])[
            (m["runs"] - 1) // 2]  # the median run is the one reported
        assert result["lower_bound"] >= entry["comb_bound"]
        assert m["time_s"]["min"] <= m["time_s"]["median"] <= m["time_s"]["max"]
        assert m["rss_peak_mib"] >= m["rss_after_warmup_mib"] > 0
        assert m["py_peak_mib"] > 0
        assert (m["matrix_s"] is not None) == m["peer"]


def test_quick_limits_skip_the_goals_and_print_the_table(quick_report: tuple[dict, str]) -> None:
    report, printed = quick_report
    verdicts = {g["goal"]: g["verdict"] for g in report["goals"]}
    assert set(verdicts.values()) == {"SKIP"}  # 1 s limits and a single size judge no goal
    assert any("exact proves" in goal for goal in verdicts)
    assert "r16-15%-s0" in printed and "RSS growth" in printed and "SKIP" in printed


def test_goal_verdict_follows_the_figures() -> None:
    def method(label: str, gap: float, seconds: float, limit: float) -> dict:
        return {"label": label, "time_limit_s": limit, "time_s": {"median": seconds},
                "result": {"cost": 101, "lower_bound": 100, "gap": gap, "optimal": gap == 0}}

    def case(size: int, *methods: dict) -> dict:
        return {"case": {"kind": "random", "size": size, "obstacles": 0.15},
                "methods": list(methods)}

    goals = scale._goals([case(100, method("auto", 0.005, 9.9, 10.0),
                                   method("lns", 0.02, 9.9, 10.0)),
                          case(16, method("exact", 0.0, 12.0, 20.0))])
    # order: 48 auto vs LKH-3, 100 auto, 100 lns, 200 auto, 200 lns, 16 exact, 32 exact
    assert [g["verdict"] for g in goals] == ["SKIP", "PASS", "FAIL", "SKIP", "SKIP", "FAIL",
                                             "SKIP"]
