"""Smoke test of the generalisation benchmark on two tiny grids: table, count and verdict."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

import covplan
from benchmarks import __main__ as cli
from benchmarks import generalise
from covplan.generators import random_problem

pytest.importorskip("elkai", reason="needs elkai, the LKH-3 peer (the bench extra)")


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
        (ours,), lkh = row["runs"], row["lkh3"]
        assert ours["bound"] <= ours["cost"] and ours["bound"] <= lkh["cost"]
        assert row["met"] == [(ours["cost"] <= lkh["cost"] or ours["cost"] == ours["bound"])
                              and ours["time_s"] <= generalise.OVERRUN * 0.5]
    assert report["met"] == sum(r["met"][0] for r in report["rows"])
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
    (ours,) = row["runs"]
    assert row["lkh3"] is None  # met only by a proven optimum
    assert row["met"] == [ours["cost"] == ours["bound"] and ours["time_s"] <= 0.5 * 1.02]


def test_repeats_judge_the_median_count(tmp_path: Path) -> None:
    report, printed = _run(tmp_path, "--repeats", "3", "--need", "1")
    assert report["settings"]["solver_seeds"] == [0, 1, 2]
    assert all(len(row["runs"]) == len(row["met"]) == 3 for row in report["rows"])
    per_run = [sum(row["met"][k] for row in report["rows"]) for k in range(3)]
    assert report["met_per_run"] == per_run
    assert report["met"] == sorted(per_run)[1]
    assert report["verdict"] == ("PASS" if report["met"] >= 1 else "FAIL")
    assert f"median of 3 runs per grid; per run: {', '.join(map(str, per_run))}" in printed


def test_repeats_must_be_positive(tmp_path: Path) -> None:
    with pytest.raises(SystemExit, match="--repeats must be at least 1, got 0"):
        _run(tmp_path, "--repeats", "0")


def test_kept_lkh_results_are_walk_costs_above_the_bound() -> None:
    kept = json.loads((Path(generalise.__file__).parent / "data"
                       / "generalise-lkh3.json").read_text())
    for key, result in kept.items():
        size, obstacles, seed, _ = key.split("-")
        problem = random_problem(int(size), int(size), float(obstacles), seed=int(seed))
        bound = covplan.lower_bound(problem, lp=True)  # raised to the parity of every walk
        assert result["cost"] >= bound and (result["cost"] - bound) % 2 == 0, key
    held_out = {int(key.split("-")[2]) for key in kept if key.endswith("-10")}
    tuning = {int(key.split("-")[2]) for key in kept if key.endswith("-1")}
    assert held_out == set(generalise.HELD_OUT_SEEDS) - {108}  # lns proves 108's optimum
    assert tuning == set(generalise.TUNING_SEEDS)
