"""Adaptive timing in the mission (``"timing": "adaptive"``): the planned survey's route with the
pace set by the sequential test, the end once every place is cleared, the alarm at once, the
verdict, and a resumed mission that drives as the uninterrupted one."""

from __future__ import annotations

import copy
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from radscan import Mission, ScenarioError, assess, core, load_scenario, run_scan
from radscan.core import Drive, Geometry, Move, Trackers
from radscan.motion import Leg
from radscan.scenario import TIMINGS
from tests.radscan.conftest import TINY
from tests.radscan.test_core import GRID, _obs
from tests.radscan.test_resume import _rows
from trajopt.control import KanayamaTracker

#: A source at 1.5 times the tiny room's trigger.
SOURCE = {"x": 1.2, "y": 0.8, "strength": 1.5 * TINY["trigger"]}


def _adaptive(**changes: Any) -> dict[str, Any]:
    scenario = {**copy.deepcopy(TINY), "timing": "adaptive", **changes}
    return scenario


@pytest.fixture(scope="module")
def clean_pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], dict[str, Any]]:
    """The tiny clean room scanned with adaptive and with survey timing, the same seed."""
    root = tmp_path_factory.mktemp("clean")
    adaptive = run_scan(_adaptive(), root / "adaptive", seed=2).to_dict()
    survey = run_scan(_adaptive(timing="survey"), root / "survey", seed=2).to_dict()
    return adaptive, survey


def test_the_scenario_accepts_adaptive_timing() -> None:
    assert "adaptive" in TIMINGS
    assert load_scenario(_adaptive()).timing == "adaptive"
    with pytest.raises(ScenarioError, match="timing.*adaptive"):
        load_scenario(_adaptive(timing="fast"))


def test_a_clean_room_is_certified_clean_sooner_than_by_the_planned_survey(
        clean_pair: tuple[dict[str, Any], dict[str, Any]], tmp_path: Path) -> None:
    adaptive, survey = clean_pair
    assert survey["verdict"]["status"] == adaptive["verdict"]["status"] == "clean"
    assert adaptive["duration_s"] < 0.6 * survey["duration_s"]
    seq = adaptive["sequential"]
    assert seq["status"] == "clean" and seq["first_alarm_s"] is None
    assert seq["cleared"] == seq["places"] > 0 and seq["undecided_places"] == []
    assert (seq["beta"], seq["alpha_room"]) == (assess.SEQUENTIAL_BETA, assess.SEQUENTIAL_ALPHA)
    verdict = adaptive["verdict"]
    assert verdict["basis"] == "sequential test" and verdict["false_clean_rate"] == 0.05
    assert verdict["clearance_status"] in ("clean", "undetermined")  # the fixed verdict kept
    # the first pass follows the planned survey (its summary kept); with a later pass (over the
    # cells nearest places the first left undecided) the whole still ends before the plan's end
    assert adaptive["survey"]["duration_s"] == survey["survey"]["duration_s"]
    assert adaptive["duration_s"] < adaptive["survey"]["duration_s"]
    assert "sequential" not in survey


def test_the_report_states_the_sequential_basis(clean_pair: tuple[dict[str, Any],
                                                                   dict[str, Any]]) -> None:
    from radscan.report import render_html

    adaptive, survey = clean_pair
    page = render_html(adaptive)
    assert "sequential test" in page and "Ville" in page
    assert "Ville" not in render_html(survey)


def test_a_source_raises_the_alarm_at_once_and_the_room_is_contaminated(tmp_path: Path) -> None:
    states: list[Any] = []
    report = run_scan(_adaptive(sources=[SOURCE]), tmp_path, seed=2,
                      on_state=states.append).to_dict()
    seq = report["sequential"]
    assert report["verdict"]["status"] == "contaminated"
    assert "sequential test" in report["verdict"]["basis"]
    assert seq["status"] == "contaminated" and seq["alarmed"] > 0
    first = seq["first_alarm_s"]
    assert 0 < first < report["duration_s"]
    # an alarm place lies near the source
    assert min(np.hypot(x - SOURCE["x"], y - SOURCE["y"]) for x, y in seq["alarm_places"]) < 0.3
    # the live state carries it from the interval that raised it on
    alarmed = [s for s in states if s.sequential is not None and s.sequential["first_alarm_s"]]
    assert alarmed and alarmed[0].sequential["first_alarm_s"] == first
    assert alarmed[0].alarm and "alarm" in alarmed[0].message
    assert alarmed[0].t_s == pytest.approx(first, abs=TINY.get("interval_s", 1.0) + 0.1)
    assert all(s.sequential["first_alarm_s"] is None for s in states[:states.index(alarmed[0])]
               if s.sequential is not None)
    assert f"{first:.1f} s" in (tmp_path / "report.html").read_text()


@pytest.mark.parametrize("sources", [[], [SOURCE]], ids=["clean", "source"])
def test_a_resumed_adaptive_mission_drives_as_the_uninterrupted_one(
        tmp_path: Path, sources: list[dict[str, float]]) -> None:
    scenario = _adaptive(sources=sources)
    copies: list[Path] = []
    ref = tmp_path / "ref"

    def snapshot(state: Any) -> None:
        # a kill at this moment leaves the folder as it is now: copy it, resume the copy; at
        # three moments of the drive and just after the row that decided the room (certified
        # clean, or the first alarm), the hardest moment to resume at
        decided = state.sequential is not None and state.sequential["status"] != "undetermined"
        for name, now in (("decided", decided), (f"at{state.intervals}",
                                                 state.intervals in (3, 12, 25))):
            if now and not (tmp_path / name).exists():
                copies.append(Path(shutil.copytree(ref, tmp_path / name)))

    want = run_scan(scenario, ref, seed=4, on_state=snapshot).to_dict()
    rows = _rows(ref / "measurements.csv")
    assert sorted(c.name for c in copies) == ["at12", "at25", "at3", "decided"]
    for folder in copies:
        kept = len(_rows(folder / "measurements.csv"))
        # killed before the end (the row that certified the room clean may be the last)
        assert kept < len(rows) or (folder.name == "decided" and not sources)
        got = Mission.resume_from(folder).run().to_dict()
        assert _rows(folder / "measurements.csv") == rows, folder.name
        assert got["sequential"]["first_alarm_s"] == want["sequential"]["first_alarm_s"]
        for key in ("status", "cleared", "alarmed", "undecided", "intervals"):
            assert got["sequential"][key] == want["sequential"][key]
        assert got["verdict"]["status"] == want["verdict"]["status"]
        assert got["duration_s"] == want["duration_s"]


# --- the core's pace: pure functions of the progress and the observation ----------------------
def test_a_settled_stop_ends_and_a_settled_track_is_driven_at_the_top_speed() -> None:
    hold = Move("hold", t=np.array([0.0, 30.0]))
    track = Move("track", t=np.array([0.0, 20.0]), xy=np.array([[0.5, 0.5], [0.7, 0.5]]),
                 theta=np.zeros(2), speed=np.array([0.01, 0.01]), turn_rate=np.zeros(2))
    leg = Leg(1, np.array([[0, 0], [0, 1]]), np.array([[0.5, 0.5], [1.0, 0.5]]), [hold, track])
    adaptive = Geometry(GRID, 0.255, top_mps=0.05)
    for settled, geometry, move in ((False, adaptive, 0), (True, Geometry(GRID, 0.255), 0),
                                    (True, adaptive, 1)):
        d = Drive(visits=np.zeros(GRID.shape, dtype=np.int64), settled=settled)
        trackers = Trackers()
        core.drive_step(d, leg, _obs(0.0, 0.5), geometry, trackers)
        command, _ = core.drive_step(d, leg, _obs(0.04, 0.5), geometry, trackers)
        assert d.move == move  # only a settled robot under adaptive timing leaves the stop
        if move == 1:
            assert core.move_pace(d, track, geometry) == 5.0  # 0.05 / 0.01
            assert d.t_move == pytest.approx(5 * 0.04)
            # the planned tracking in the move's own time, five times faster
            tracker = KanayamaTracker()
            tracker.reset(track.reference())
            planned = tracker.command(np.array([0.5, 0.5, 0.0]), d.t_move)
            assert command == pytest.approx((5 * planned[0], 5 * planned[1]))
            assert 0.04 < sum(command) / 2 < 0.07  # about the top speed
        else:
            assert command == (0.0, 0.0)


def test_the_verdict_combines_both_tests_in_both_directions() -> None:
    test = assess.sequential_test(load_scenario(_adaptive()))
    test.state[:] = 1  # every place cleared
    assert assess.adaptive_verdict({"status": "undetermined"}, test)["status"] == "clean"
    # a source the fit located keeps the room shut whatever the sequential test says
    located = assess.adaptive_verdict({"status": "contaminated"}, test)
    assert (located["status"], located["basis"]) == ("contaminated", "clearance")
    test.state[0] = 0  # one place undecided: the fixed verdict's clean alone is no basis
    assert assess.adaptive_verdict({"status": "clean"}, test)["status"] == "undetermined"
    test.state[0] = 2  # an alarm
    alarmed = assess.adaptive_verdict({"status": "clean"}, test)
    assert (alarmed["status"], alarmed["basis"]) == ("contaminated", "sequential test")
