"""The rooms benchmark's cases are the rooms the issue describes, and its tallies add up."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import numpy as np

from benchmarks import __main__ as cli
from benchmarks import rooms


def test_the_patient_lies_beyond_the_east_wall_and_spills_inside() -> None:
    x, y, strength = rooms.PATIENT
    assert x > 4.0 and strength == 53 * 0.1  # a tenth of 53 uSv/h at 1 m through the wall
    rng = np.random.default_rng(0)
    for _ in range(20):
        ((sx, sy, s),) = rooms._spill(rng, 0.3)
        assert rooms.INNER[0] <= sx <= rooms.INNER[1] and rooms.INNER[2] <= sy <= rooms.INNER[3]


def test_one_room_per_case_tallies(tmp_path: Path) -> None:
    path = tmp_path / "r.json"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli.main(["rooms", "--rooms", "1", "--cases", "patient next door,uniform 0.10",
                         "--sizes", "", "--json", str(path)]) == 0
    report = json.loads(path.read_text())
    assert [(c["case"], c["model"].split()[0]) for c in report["cases"]] == [
        ("patient next door", "default"), ("patient next door", "former"),
        ("uniform 0.10", "default"), ("uniform 0.10", "former")]
    for case in report["cases"]:
        assert case["clean"] + case["contaminated"] + case["undetermined"] == case["rooms"] == 1
    assert report["sizes"] == [] and report["missions"] == []
    assert "external east" in out.getvalue()


def test_a_mission_next_to_the_patient_is_tallied_with_its_passes() -> None:
    case = rooms.mission_case("patient next door", 1, seed=7)
    (run,) = case["runs"]
    assert case["clean"] + case["contaminated"] + case["undetermined"] == case["rooms"] == 1
    assert run["truth"] == [{"x": 5.5, "y": 2.0, "strength": 53.0, "transmission": 0.1}]
    assert run["error_m"] is None and run["passes"] >= 1 and run["robot_s"] > 0
    assert case["median_passes"] == run["passes"]
    # the field through the east wall is named as such, never taken for a source inside
    assert case["external_east"] == 1 and run["found"] == []


def test_an_adaptive_mission_over_a_spill_is_tallied_with_its_first_alarm() -> None:
    case = rooms.mission_case("1.5 x trigger", 1, seed=7, timing="adaptive")
    (run,) = case["runs"]
    assert case["timing"] == "adaptive" and case["rooms"] == 1 and case["speed_mps"] == 0.05
    assert run["status"] == "contaminated" and run["error_m"] is not None
    # the sequential test's alarm comes during the mission, and is the mean of one run
    assert 0 < run["first_alarm_s"] < run["robot_s"]
    assert case["mean_first_alarm_s"] == run["first_alarm_s"]
    assert case["p90_robot_s"] == case["median_robot_s"] == run["robot_s"]
