"""The mission's core on its own: commands and events from observations, counting intervals;
and the robot interface's declared capabilities as the mission uses them."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import covplan
import hwio
from radscan import Mission, ScanReport, core, run_scan
from radscan.core import Counting, Drive, Geometry, Observation, ObstacleAhead, Trackers
from radscan.motion import TimeLaw, make_leg
from radscan.robots import sim_robot

GRID = covplan.Grid.from_room(2.0, 2.0, 0.5, 0.5)
GEOMETRY = Geometry(GRID, 0.255)


def _leg() -> Any:
    cells = np.array([[0, 0], [0, 1], [0, 2]])
    return make_leg(1, cells, GRID, np.array([0.5, 0.5, 0.0]), TimeLaw(0.1, 0.255))


def _obs(t: float, x: float, range_m: float | None = None, **kw: Any) -> Observation:
    return Observation(t=t, pose=np.array([x, 0.5, 0.0]), steps=(int(t * 100), int(t * 100)),
                       range_m=range_m, collided=kw.get("collided", False),
                       paused=kw.get("paused", False))


def test_the_same_observations_give_the_same_commands() -> None:
    leg = _leg()
    runs = []
    for _ in range(2):
        drive, trackers = Drive(visits=np.zeros(GRID.shape, dtype=np.int64)), Trackers()
        runs.append([core.drive_step(drive, leg, _obs(0.04 * k, 0.5 + 0.004 * k), GEOMETRY,
                                     trackers) for k in range(280)])
    assert runs[0] == runs[1]
    reached = [e.cell for _, events in runs[0] for e in events
               if isinstance(e, core.CellReached)]
    assert reached == [(0, 1), (0, 2)]


def test_an_obstacle_on_the_next_cell_stops_the_robot_and_says_where() -> None:
    leg = _leg()
    drive = Drive(visits=np.zeros(GRID.shape, dtype=np.int64))
    command, events = core.drive_step(drive, leg, _obs(0.0, 0.5, range_m=0.3), GEOMETRY,
                                      Trackers())
    assert command == (0.0, 0.0)
    assert events == [ObstacleAhead(cell=(0, 1), current=(0, 0))]
    # nothing ahead, or no sensor at all: it drives on
    for range_m in (np.inf, None):
        drive, trackers = Drive(visits=np.zeros(GRID.shape, dtype=np.int64)), Trackers()
        steps = [core.drive_step(drive, leg, _obs(0.04 * k, 0.5, range_m=range_m), GEOMETRY,
                                 trackers) for k in range(25)]
        assert all(events == [] for _, events in steps)
        assert steps[-1][0][0] > 0.0


def test_pause_holds_the_wheels_and_collisions_are_counted() -> None:
    drive = Drive(visits=np.zeros(GRID.shape, dtype=np.int64))
    command, _ = core.drive_step(drive, _leg(), _obs(0.0, 0.5, paused=True, collided=True),
                                 GEOMETRY, Trackers())
    assert command == (0.0, 0.0) and drive.collisions == 1


def test_counting_intervals_rows_restarts_and_silence() -> None:
    c = Counting(silence=core.CounterWatch(background_cps=0.29))
    assert core.count_interval(c, None, (0.0, 0.0)).accepted is False
    assert core.count_interval(c, hwio.GeigerReading(0.0, 10), (0.0, 0.0)).row is None
    first = core.count_interval(c, hwio.GeigerReading(1.0, 12), (0.1, 0.0))
    assert first.row == (0.0, 1.0, 0.0, 0.0, 0.1, 0.0, 2) and c.rows == 1 and c.counts == 2
    assert core.count_interval(c, hwio.GeigerReading(1.0, 13), (0.1, 0.0)).accepted is False
    restart = core.count_interval(c, hwio.GeigerReading(2.0, 1), (0.2, 0.0))
    assert restart.restart == (12, 1) and restart.row is None and c.rows == 1
    faults = [core.count_interval(c, hwio.GeigerReading(2.0 + 10 * k, 1), (0.2, 0.0)).fault
              for k in range(1, 5)]
    assert faults[:2] == [None, None] and faults[2] is not None and faults[2].startswith(
        "detector fault")


class NoRangeRobot(hwio.SimRobot):
    """The simulated robot without its forward range sensor (as a HardwareRobot without URG)."""

    def forward_range(self) -> None:  # type: ignore[override]
        return None


def test_a_robot_without_range_sensor_is_said_so_and_still_counts_its_collisions(
        tmp_path: Path, tiny: dict[str, Any], caplog: pytest.LogCaptureFixture) -> None:
    tiny["room"]["hidden"] = [[1, 1]]

    def factory(scenario: Any, pose0: Any, rng: Any) -> NoRangeRobot:
        base = sim_robot(scenario, pose0, rng)
        robot = NoRangeRobot(base.params, start=pose0, seed=rng, count_rate=base._count_rate)
        for box in base._obstacles:
            robot.add_obstacle(box)
        return robot

    with caplog.at_level(logging.WARNING, logger="radscan"):
        report = Mission(tiny, tmp_path, seed=0, robot_factory=factory).run()
    assert "no forward range sensor" in caplog.text
    assert report.data["robot"] == {"kind": "NoRangeRobot", "range_sensor": False,
                                    "real_time": False}
    assert report.data["collisions"] > 0  # it ran into the box it could not see
    assert report.coverage["cells_blocked"] == []


def test_run_scan_returns_a_typed_report_that_is_report_json(tmp_path: Path,
                                                             tiny: dict[str, Any]) -> None:
    report = run_scan(tiny, tmp_path, seed=0)
    assert isinstance(report, ScanReport)
    assert report.outcome == "done" and report.status == "clean" and report.sources == []
    assert report.to_dict() == ScanReport.from_dict(
        json.loads((tmp_path / "report.json").read_text()), tmp_path).data
    assert report.data["robot"]["range_sensor"] is True
    assert "simulation" in report.data  # a simulated survey says it is one
