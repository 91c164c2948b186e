"""End-to-end missions on the tiny room: verdicts, coverage, re-planning, control, failures."""

from __future__ import annotations

import csv
import json
import os
import re
import threading
from contextlib import closing
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import hwio
from radscan import Mission, MissionError, Phase, ResumeError, run_scan
from radscan.files import read_measurements
from radscan.report import render_html
from radscan.robots import sim_robot


def _scan(scenario: dict[str, Any], out: Path, seed: int = 0, **kw: Any) -> dict[str, Any]:
    return run_scan(scenario, out, seed=seed, **kw).to_dict()


def test_source_is_found_and_every_cell_visited(tmp_path: Path, tiny: dict[str, Any]) -> None:
    tiny["sources"] = [{"x": 1.2, "y": 0.8, "strength": 0.3}]
    report = _scan(tiny, tmp_path)
    assert report["outcome"] == "done"
    assert report["verdict"]["status"] == "contaminated"
    (src,) = report["sources"]
    assert np.hypot(src["x"] - 1.2, src["y"] - 0.8) < 0.1
    assert report["coverage"]["cells_visited"] == report["coverage"]["cells_required"] == 9
    rows = read_measurements(tmp_path / "measurements.csv")
    assert len(rows) == report["measurements"]["rows"]
    np.testing.assert_array_equal(rows[1:, 0], rows[:-1, 1])  # intervals follow each other
    assert rows[:, 6].sum() == report["measurements"]["counts"]
    assert json.loads((tmp_path / "report.json").read_text()) == report
    page = (tmp_path / "report.html").read_text()
    assert "CONTAMINATED" in page and "<svg" in page
    assert "<script" not in page and "http://" not in page.replace("http://www.w3.org", "")
    assert "phase done" in (tmp_path / "run.log").read_text()
    _check_points(report, rows, tmp_path)


def _check_points(report: dict[str, Any], rows: np.ndarray, folder: Path) -> None:
    """The numbered measurement points: one per waypoint, every interval counted at exactly one
    of them, the same in places.csv, drawn on Fig. 1 and listed; the source's point not cleared."""
    points = report["points"]
    assert [q["point"] for q in points] == list(range(1, 10))  # the 9 cells' waypoints
    assert sum(q["counts"] for q in points) == rows[:, 6].sum()
    assert sum(q["seconds"] for q in points) == pytest.approx(rows[-1, 1] - rows[0, 0], abs=0.1)
    with open(folder / "places.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [int(r["point"]) for r in table] == [q["point"] for q in points]
    assert [int(r["counts"]) for r in table] == [q["counts"] for q in points]
    src = report["sources"][0]
    nearest = min(points, key=lambda q: np.hypot(q["x_m"] - src["x"], q["y_m"] - src["y"]))
    assert nearest["cleared"] is False
    assert nearest["usv_h"] > 3 * np.median([q["usv_h"] for q in points])
    page = (folder / "report.html").read_text()
    assert "Measurement points" in page and "fill='#c00'>" + str(nearest["point"]) in page


def test_empty_room_is_cleared(tmp_path: Path, tiny: dict[str, Any]) -> None:
    report = _scan(tiny, tmp_path)
    assert report["verdict"]["status"] == "clean"
    assert report["sources"] == []
    assert report["verdict"]["places_cleared"] == report["verdict"]["places"]
    assert "external field" not in render_html(report)
    # a field from beyond the east wall is drawn where it comes in: an arrow on that wall,
    # pointing into the room, with the dose rate it adds at the edge
    width = tiny["room"]["width_m"]
    report["external_field"] = [{"wall": "east", "x": width + 1.5, "y": 1.0, "strength": 5.3,
                                 "dose_at_wall_usv_h": 0.31}]
    page = render_html(report)
    assert "external field (east): 0.31 uSv/h at the edge" in page
    tip, *base = [tuple(map(float, p.split(","))) for p in re.search(
        r"<polygon points='([^']+)' fill='#e69500'", page)[1].split()]
    assert base[0][0] == base[1][0] > tip[0]  # the base on the east wall, the tip west of it


def test_survey_timed_to_the_detection_limit_clears_in_one_pass(tmp_path: Path,
                                                                 tiny: dict[str, Any]) -> None:
    tiny["timing"] = "survey"
    report = _scan(tiny, tmp_path)
    survey = report["survey"]
    assert survey["status"] == "optimal"
    # the plan optimises over timings that include the baseline's (constant speed, dwells at the
    # stops); in a room this small they can tie; the thesis's constant speed is far slower
    assert survey["duration_s"] <= survey["baseline_duration_s"] < survey["constant_duration_s"]
    assert report["duration_s"] >= survey["duration_s"]  # turns on the spot come on top
    assert report["verdict"]["status"] == "clean" and report["extra_passes"] == []
    assert report["coverage"]["cells_visited"] == 9


def test_unknown_obstacle_is_met_and_driven_around(tmp_path: Path, tiny: dict[str, Any]) -> None:
    tiny["room"]["hidden"] = [[1, 1]]
    tiny["second_pass"] = False
    report = _scan(tiny, tmp_path)
    assert report["coverage"]["cells_blocked"] == [[1, 1]]
    assert report["coverage"]["cells_visited"] == 8  # all but the hidden one
    assert report["collisions"] == 0
    (replan,) = report["replans"]
    assert replan["blocked"] == [1, 1]
    # the robot never drove over the obstacle's box (0.25 m wide, centred on (1.0, 1.0))
    truth = np.array(report["simulation"]["driven_true"])
    assert np.min(np.max(np.abs(truth - [1.0, 1.0]), axis=1)) > 0.125


def test_cells_that_are_not_square_are_all_visited(tmp_path: Path, tiny: dict[str, Any]) -> None:
    # the thesis ControlApp's Dx != Dy: a 2.0 x 1.6 m room with waypoints every 0.5 m along x and
    # 0.4 m along y, a source between them and an obstacle the robot does not know of
    tiny["room"] = {"width_m": 2.0, "height_m": 1.6, "cell_dx_m": 0.5, "cell_dy_m": 0.4,
                    "hidden": [[1, 1]]}
    tiny["sources"] = [{"x": 1.25, "y": 0.6, "strength": 0.3}]
    report = _scan(tiny, tmp_path)
    assert report["outcome"] == "done"
    assert report["coverage"]["cells_blocked"] == [[1, 1]]
    assert report["coverage"]["cells_required"] == 9
    assert report["coverage"]["cells_visited"] == 8  # every cell but the hidden obstacle's
    assert report["collisions"] == 0
    # the waypoints (0.5 + 0.5 c, 0.4 + 0.4 r) the robot passed lie on the dx x dy lattice
    truth = np.array(report["simulation"]["driven_true"])
    for row, col in [(r, c) for r in range(3) for c in range(3) if (r, c) != (1, 1)]:
        assert np.min(np.hypot(*(truth - [0.5 + 0.5 * col, 0.4 + 0.4 * row]).T)) < 0.12
    # the obstacle's box (0.25 dx by 0.25 dy each side of (1.0, 0.8)) was never driven over
    assert np.min(np.max(np.abs(truth - [1.0, 0.8]) / [0.125, 0.1], axis=1)) > 1
    assert report["verdict"]["status"] == "contaminated"


def test_same_seed_same_measurements(tmp_path: Path, tiny: dict[str, Any]) -> None:
    tiny["second_pass"] = False
    texts = [(_scan(tiny, tmp_path / str(i), seed=s), (tmp_path / str(i) / "measurements.csv")
              .read_text())[1] for i, s in enumerate((3, 3, 4))]
    assert texts[0] == texts[1] != texts[2]


def test_phases_in_order_and_live_state(tmp_path: Path, tiny: dict[str, Any]) -> None:
    tiny["sources"] = [{"x": 1.2, "y": 0.8, "strength": 0.3}]
    states: list[Any] = []
    report = _scan(tiny, tmp_path, on_state=states.append)
    # each stage's own seconds, the process's CPU beside the wall clock's
    assert set(report["cpu_s"]) == set(report["timing_s"]) == {"plan", "drive", "assess", "decide"}
    cores = os.cpu_count() or 1
    assert all(0 < report["cpu_s"][k] <= cores * report["timing_s"][k] + 0.05
               for k in report["cpu_s"])
    phases = [s.phase for s in states]
    firsts = [p for i, p in enumerate(phases) if i == 0 or phases[i - 1] != p]
    assert firsts == [Phase.PLAN, Phase.DRIVE, Phase.DECIDE, Phase.DONE]
    assert any(s.alarm for s in states)  # passing over the source
    last = states[-1]
    assert last.verdict == "contaminated" and last.cells_covered == 9
    assert set(last.to_dict()) >= {"pose", "cov", "v", "w", "route", "driven", "dose_map"}
    json.dumps(last.to_dict())
    assert np.array(last.cov).shape == (2, 2)


def test_pause_holds_the_robot_and_resume_drives_on(tmp_path: Path,
                                                     tiny: dict[str, Any]) -> None:
    tiny["second_pass"] = False
    paused: list[Any] = []
    mission: Mission

    def on_state(state: Any) -> None:
        if state.t_s > 5 and not paused and not state.paused:
            mission.pause()
            threading.Timer(0.3, mission.resume).start()
        if state.paused:
            paused.append(state)

    mission = Mission(tiny, tmp_path, seed=0, speedup=100.0, on_state=on_state,
                      state_period_s=0.2)
    report = mission.run().to_dict()
    assert len(paused) >= 3 and all(s.v == 0 and s.w == 0 for s in paused[1:])
    xy = np.array([[s.pose["x"], s.pose["y"]] for s in paused[1:]])
    assert np.ptp(xy, axis=0).max() < 0.02  # the estimate stands still (UWB jitter only)
    assert report["coverage"]["cells_visited"] == 9


def test_abort_keeps_measurements_and_a_partial_report(tmp_path: Path,
                                                        tiny: dict[str, Any]) -> None:
    mission: Mission

    def on_state(state: Any) -> None:
        if state.t_s > 10:
            mission.abort()

    mission = Mission(tiny, tmp_path, seed=0, on_state=on_state)
    report = mission.run().to_dict()
    assert mission.phase is Phase.ABORTED and report["outcome"] == "aborted"
    assert report["coverage"]["cells_visited"] < 9
    assert report["measurements"]["rows"] == len(read_measurements(tmp_path / "measurements.csv"))
    assert json.loads((tmp_path / "state.json").read_text())["phase"] == "aborted"
    with pytest.raises(ResumeError, match="ended aborted"):
        Mission.resume_from(tmp_path)


class RecordingRobot(hwio.SimRobot):
    """A simulated robot that remembers every wheel command after an emergency stop."""

    after_stop: list[tuple[float, float]] | None = None

    def stop(self) -> None:
        super().stop()
        self.after_stop = []

    def set_wheel_speeds(self, left_mps: float, right_mps: float) -> None:
        if self.after_stop is not None:
            self.after_stop.append((left_mps, right_mps))
        super().set_wheel_speeds(left_mps, right_mps)


def _recording(scenario: Any, pose0: Any, rng: Any) -> RecordingRobot:
    base = sim_robot(scenario, pose0, rng)
    robot = RecordingRobot(base.params, start=pose0, seed=rng, count_rate=base._count_rate)
    return robot


def test_emergency_stop_zeroes_the_wheels_and_aborts(tmp_path: Path, tiny: dict[str, Any]) -> None:
    mission: Mission

    def on_state(state: Any) -> None:
        if state.t_s > 6:
            mission.emergency_stop()

    robots: list[RecordingRobot] = []

    def factory(scenario: Any, pose0: Any, rng: Any) -> RecordingRobot:
        robots.append(_recording(scenario, pose0, rng))
        return robots[-1]

    mission = Mission(tiny, tmp_path, seed=0, on_state=on_state, robot_factory=factory)
    report = mission.run().to_dict()
    (robot,) = robots
    assert robot.after_stop is not None
    assert all(c == (0.0, 0.0) for c in robot.after_stop)
    assert report["outcome"] == "aborted"


class FailingRobot(hwio.SimRobot):
    def sleep(self, seconds: float) -> None:
        if self.time() > 3.0:
            raise hwio.HwioError("motor board stopped answering")
        super().sleep(seconds)


def test_a_robot_failure_marks_the_mission_failed(tmp_path: Path, tiny: dict[str, Any]) -> None:
    def factory(scenario: Any, pose0: Any, rng: Any) -> FailingRobot:
        return FailingRobot(start=pose0, seed=rng, count_rate=lambda x, y: 1.0)

    mission = Mission(tiny, tmp_path, seed=0, robot_factory=factory)
    with pytest.raises(hwio.HwioError, match="stopped answering"):
        mission.run()
    assert mission.phase is Phase.FAILED
    assert json.loads((tmp_path / "state.json").read_text())["phase"] == "failed"
    with pytest.raises(MissionError, match="runs once"):
        mission.run()


def test_a_robot_without_counter_is_refused(tmp_path: Path, tiny: dict[str, Any]) -> None:
    mission = Mission(tiny, tmp_path, seed=0,
                      robot_factory=lambda s, pose0, rng: hwio.SimRobot(start=pose0))
    with pytest.raises(MissionError, match="no Geiger-Muller counter"):
        mission.run()


def test_database_gets_the_survey(tmp_path: Path, tiny: dict[str, Any]) -> None:
    from radscan import SurveyDB

    with closing(SurveyDB(tmp_path / "s.sqlite")) as db:
        report = run_scan(tiny, tmp_path / "out", db=db, seed=0).to_dict()
    db = SurveyDB(tmp_path / "s.sqlite")
    (row,) = db.history()
    assert row["id"] == report["mission_id"] and row["status"] == report["verdict"]["status"]
    assert row["measurements"] == report["measurements"]["rows"]
    assert db.measurements(row["id"]) == [
        tuple(r[:6]) + (int(r[6]),) for r in read_measurements(tmp_path / "out" /
                                                                "measurements.csv").tolist()]


def test_bad_arguments(tmp_path: Path, tiny: dict[str, Any]) -> None:
    with pytest.raises(MissionError, match="speedup must be a positive number"):
        Mission(tiny, tmp_path, speedup=0.0)
    with pytest.raises(ResumeError, match="no mission.json"):
        Mission.resume_from(tmp_path / "nothing")
