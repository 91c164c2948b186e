"""Smoke tests of the benchmark CLI: each quick suite runs, prints its table, and writes a JSON
report whose figures agree with what it re-checks (paths valid, costs consistent)."""

from __future__ import annotations

import contextlib
import io
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import covplan
from benchmarks import __main__ as cli
from hwio.fakes.avr import missing_tools


def run_suite(tmp_path: Path, *argv: str) -> tuple[dict, str]:
    path = tmp_path / "report.json"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert cli.main([*argv, "--json", str(path)]) == 0
    return json.loads(path.read_text()), printed.getvalue()


def test_every_suite_is_listed() -> None:
    assert {"thesis", "scale", "replan", "trajopt", "control", "localize", "hwio",
            "firmware"} <= set(cli.suite_names())


def test_graph_suite_checks_its_pairs(tmp_path: Path) -> None:
    report, printed = run_suite(tmp_path, "graph", "--sizes", "8", "--repeats", "1",
                                "--searches", "3")
    assert "scipy.ndimage.label (used)" in printed
    (case,) = report["cases"]
    assert case["distance_rows"]["sources"] == case["cells"]


def test_thesis_suite_on_the_5x5_room(tmp_path: Path) -> None:
    report, printed = run_suite(tmp_path, "thesis", "--instances", "thesis-5x5", "--seeds", "2",
                                "--repeats", "1", "--no-peers")
    assert "thesis-5x5" in printed
    (entry,) = report["instances"]
    problem = covplan.load_instance("thesis-5x5")
    exact = entry["methods"]["exact"]
    assert exact["cost"] == 25 and exact["optimal"]
    covplan.validate_path(problem, np.array(exact["path"]))


def test_hwio_suite(tmp_path: Path) -> None:
    report, printed = run_suite(tmp_path, "hwio", "--repeats", "5", "--batch", "5")
    assert "GD full (682 steps)" in printed
    assert json.dumps(report)  # every figure serialisable


@pytest.mark.firmware
@pytest.mark.skipif(bool(missing_tools()), reason="AVR toolchain missing: make firmware-deps")
def test_firmware_suite(tmp_path: Path) -> None:
    report, printed = run_suite(tmp_path, "firmware", "--watchdog-runs", "1", "--seconds", "0.2")
    assert report["flash_bytes"] <= report["flash_max"]
    (stop,) = report["watchdog"]
    assert stop["last_step_ms"] <= stop["drivers_off_ms"] <= 500.0
    for rate in report["step_rates"]:
        assert np.allclose(rate["counted"], rate["commanded"], rtol=2e-3)


def test_replan_suite(tmp_path: Path) -> None:
    report, printed = run_suite(tmp_path, "replan", "--seeds", "1", "--repeats", "1",
                                "--plan-time", "0.5")
    assert "random 8x8" in printed and "thesis" in printed
    for runs in report["layouts"].values():
        for run in runs:
            for strategy in ("fast", "thesis"):
                drive = run["strategies"][strategy]
                assert drive["driven"] >= run["hindsight_bound"]
                assert all(c >= b for c, b in zip(drive["costs"], drive["bounds"], strict=True))


def test_maps_suite(tmp_path: Path) -> None:
    report, printed = run_suite(tmp_path, "maps", "--repeats", "1", "--cells", "0.5", "--cold", "1")
    (entry,) = report["imports"]
    assert "ward 220x180 px" in printed and entry["shape"] == [18, 22]
    assert sum(map(sum, entry["free_mask"])) == entry["free"]
    assert 0 < report["cold_first_import_s"]["median"] == report["cold_first_import_s"]["runs"][0]


def test_thesis_suite_marks_missing_peers_and_plots(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "elkai", None)  # import fails as if not installed
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    # CP-SAT's default limit is only a safety net: it proves the 5x5 optimum in well under a second
    report, printed = run_suite(tmp_path, "thesis", "--instances", "thesis-5x5", "--seeds", "1",
                                "--repeats", "1", "--routing-time", "0.1",
                                "--plot", str(tmp_path / "plots"))
    assert "plots skipped: matplotlib not installed" in printed
    assert not (tmp_path / "plots").exists()
    peers = report["instances"][0]["peers"]
    assert peers["lkh3"] == {"not_installed": "elkai not installed (pip install 'radscan[bench]')"}
    assert peers["cpsat-circuit"]["cost"] == 25
    lkh_row = next(line for line in printed.splitlines() if " lkh3 " in line)
    assert "not installed" in lkh_row


def test_firmware_suite_outside_a_checkout_says_so(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    from hwio.fakes import avr

    monkeypatch.setattr(avr, "FIRMWARE", tmp_path / "firmware")  # as in an installed wheel
    with pytest.raises(SystemExit, match="firmware: needs a source checkout of radscan"):
        cli.main(["firmware"])


def test_quiet_silences_progress(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run_suite(tmp_path, "hwio", "--repeats", "5", "--batch", "1", "--quiet")
    assert capsys.readouterr().err == ""
    run_suite(tmp_path, "hwio", "--repeats", "5", "--batch", "1")
    assert "[hwio] GD full (682 steps) ..." in capsys.readouterr().err


def test_mismatch_suite_one_seed(tmp_path: Path) -> None:
    report, printed = run_suite(tmp_path, "mismatch", "--seeds", "1", "--scenarios", "bias")
    rows = {s["source"]: s for s in report["summary"]}
    assert set(rows) == {"shipped", "robust", "robust, no calibration"}
    # the shipped filter subtracts the wrong mean error; the calibrated one finds it
    assert rows["robust"]["error_median"] < rows["shipped"]["error_median"]
    assert rows["shipped"]["covariance_scale_needed"] > 5  # over-confident about the bias
    assert "robust, no calibration" in printed


def test_localize_gauss_newton_agrees_with_least_squares() -> None:
    from benchmarks.localize import least_squares_side_by_side

    rows, figures = least_squares_side_by_side(n=20)
    assert [row[0] for row in rows] == ["multilaterate", "fit_circle"]
    for name in ("multilaterate", "fit_circle"):
        assert figures[name]["max_abs_difference"] < 1e-5  # same optimum, LM's default tolerances


def test_soak_suite_short(tmp_path: Path) -> None:
    report, printed = run_suite(tmp_path, "soak", "--minutes", "1")
    assert report["outcome"] == "done"
    assert report["coverage"]["cells_visited"] == report["coverage"]["cells_required"]
    assert report["rss_mib"]["peak"] >= report["rss_mib"]["end"] > 0
    assert "RSS end MiB" in printed
