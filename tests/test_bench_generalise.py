"""Smoke test of the generalisation benchmark on two tiny grids: table, count and verdict."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from benchmarks import __main__ as cli
from benchmarks import generalise

pytest.importorskip("elkai")


def _run(tmp_path: Path, *extra: str) -> tuple[dict, str]:
    path = tmp_path / "generalise.json"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert cli.main(["generalise", "--quiet", "--size", "8", "--seeds", "3", "4",
                         "--lkh-runs", "1", "--time-limit", "0.5", "--json", str(path),
                         *extra]) == 0
    return json.loads(path.read_text()), printed.getvalue()


def test_count_and_verdict_follow_the_rows(tmp_path: Path) -> None:
    report, printed = _run(tmp_path, "--need", "3")
    assert [r["grid_seed"] for r in report["rows"]] == [3, 4]
    for row in report["rows"]:
        ours, lkh = row["ours"], row["lkh3"]
        assert ours["bound"] <= ours["cost"] and ours["bound"] <= lkh["cost"]
        assert row["met"] == ((ours["cost"] <= lkh["cost"] or ours["cost"] == ours["bound"])
                              and ours["time_s"] <= generalise.OVERRUN * 0.5)
    assert report["met"] == sum(r["met"] for r in report["rows"])
    assert report["verdict"] == "FAIL"  # 3 of 2 grids cannot be met
    assert f"on {report['met']} of 2 (goal: 3)" in printed


def test_tuning_and_held_out_seeds_are_disjoint() -> None:
    assert not set(generalise.TUNING_SEEDS) & set(generalise.HELD_OUT_SEEDS)
    assert len(generalise.HELD_OUT_SEEDS) == 10


def test_lkh_cache_is_reused_and_cached_only_runs_none(tmp_path: Path) -> None:
    cache = tmp_path / "lkh.json"
    first, _ = _run(tmp_path, "--lkh-cache", str(cache))
    assert sorted(json.loads(cache.read_text())) == ["8-0.15-3-1", "8-0.15-4-1"]
    again, _ = _run(tmp_path, "--lkh-cache", str(cache), "--cached-only")
    assert [r["lkh3"] for r in again["rows"]] == [r["lkh3"] for r in first["rows"]]
    other, _ = _run(tmp_path, "--lkh-cache", str(cache), "--cached-only", "--seeds", "5")
    (row,) = other["rows"]
    ours = row["ours"]
    assert row["lkh3"] is None  # met only by a proven optimum
    assert row["met"] == (ours["cost"] == ours["bound"] and ours["time_s"] <= 0.5 * 1.02)
