"""Faults of the robot during a mission (simulator fault injection): each ends with a complete
survey and the right verdict, or with a recorded abort and no verdict; never a wrong verdict."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from hwio.sim import Fault
from radscan.mission import run_scan
from radscan.robots import sim_robot

SOURCE = {"x": 1.2, "y": 0.8, "strength": 0.3}


def _scan(scenario: dict[str, Any], out: Path, *faults: Fault) -> dict[str, Any]:
    def factory(s: Any, pose0: Any, rng: Any) -> Any:
        robot = sim_robot(s, pose0, rng)
        robot.faults = faults
        return robot

    return run_scan(scenario, out, seed=0, robot_factory=factory).to_dict()


@pytest.mark.parametrize("faults", [
    (Fault("uwb_outage", 8.0, 10.0),),  # 10 s without a fix: the EKF coasts on odometry
    (Fault("uwb_outliers", 8.0, 3.0), Fault("uwb_outliers", 20.0, 2.0)),  # bursts of spikes
    (Fault("board_reset", 10.0, 2.0),),  # the board restarts mid-scan, counts from 0
    (Fault("link_loss", 10.0, 5.0),),  # 5 s without commands: the board's watchdog stops it
], ids=["uwb-outage-10s", "outlier-bursts", "board-reset", "link-loss-5s"])
def test_the_survey_completes_with_the_right_verdict(tmp_path: Path, tiny: dict[str, Any],
                                                    faults: tuple[Fault, ...]) -> None:
    tiny["sources"] = [SOURCE]
    report = _scan(tiny, tmp_path, *faults)
    assert report["outcome"] == "done"
    assert report["verdict"]["status"] == "contaminated"
    assert report["coverage"]["cells_visited"] == report["coverage"]["cells_required"] == 9
    assert report["incidents"]["fault"] is None
    stalls = report["incidents"]["stalls_s"]
    if faults[0].kind in ("board_reset", "link_loss"):  # the runner waited, then went on
        (t0, t1), = stalls
        assert faults[0].start_s <= t0 < t1 <= faults[0].start_s + faults[0].duration_s + 1.0
    else:
        assert stalls == []


def test_a_board_reset_without_the_runner_would_have_lost_the_survey(tmp_path: Path,
                                                                    tiny: dict[str, Any]) -> None:
    # what the reactions are for: odometry re-synchronised after the restart (no jump of the
    # estimate) and the move's clock held while the wheels stood
    tiny["sources"] = [SOURCE]
    report = _scan(tiny, tmp_path, Fault("board_reset", 10.0, 2.0))
    assert "motor board restarted" in (tmp_path / "run.log").read_text()
    assert report["collisions"] == 0


@pytest.mark.parametrize("start", [0.0, 5.0])
def test_a_silent_tube_is_a_detector_fault_not_a_clean_room(tmp_path: Path, tiny: dict[str, Any],
                                                            start: float) -> None:
    tiny["sources"] = [SOURCE]
    report = _scan(tiny, tmp_path, Fault("gm_silent", start, 1000.0))
    assert report["outcome"] == "aborted"
    assert report["verdict"]["status"] == "undetermined"
    assert report["verdict"]["reason"].startswith("detector fault: no count for 30 s")
    assert report["incidents"]["fault"] == report["verdict"]["reason"]
    assert report["sources"] == []


def test_a_short_silence_is_no_fault(tmp_path: Path, tiny: dict[str, Any]) -> None:
    # 20 s of silence is less than the 30 s rule: the scan goes on to its verdict
    tiny["sources"] = [SOURCE]
    report = _scan(tiny, tmp_path, Fault("gm_silent", 5.0, 20.0))
    assert report["outcome"] == "done" and report["incidents"]["fault"] is None
