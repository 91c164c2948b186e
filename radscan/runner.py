"""One run of a mission: the machinery :class:`radscan.Mission` drives phase by phase.

:class:`MissionRun` holds the run's progress (:class:`radscan.core.Progress`, what a checkpoint
restores) and its adapters (the robot, the folder, the survey store, the live state) and does
each phase's work: the plan, the drive (one control period at a time through
:func:`radscan.core.drive_step`), the counting intervals, the later passes and the report.

Adaptive timing (``"timing": "adaptive"``). The first pass is the planned survey's leg, route and
timing as :func:`radscan.planning.survey_plan` makes them; its pace follows the sequential test
(:class:`radmap.SequentialClearance`, kept in the progress, so a checkpoint holds it with the rows
it was fed). Every counting row is fed to it as it is stored; each control period, just after the
row of that period, the runner tells the core whether a place within
:data:`radscan.assess.PACE_REACH_M` of the robot is still undecided (:attr:`radscan.core.Drive
.settled`); where none is, the core drives the leg at the top speed and ends its stops
(:func:`radscan.core.move_pace`). The mechanism is a pace factor on the planned legs rather than
legs made anew: the legs on disk, the re-plans around obstacles and the report's route stay as
they are, and a resumed mission, given the same progress and the same robot, makes the same
decisions. Later passes keep their own time law (slower, a stop at each cell: they go where the
first left places undecided). The pass (any pass) ends in the control period whose row cleared
the last place: the room is certified clean. A row that makes a place cross the upper boundary
raises the alarm at once (logged, the live state's ``sequential.first_alarm_s``). Places left
undecided at the end of a pass, with no alarm, are revisited by the later passes (over the cells
nearest them), as many as the mission allows (:data:`radscan.planning.MAX_EXTRA_PASSES`); the
first pass is never longer than the planned survey's route. The verdict:
:func:`radscan.assess.adaptive_verdict`.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np

from localize import EkfPose
from radmap import Status
from radmap.sequential import SequentialClearance
from radscan import assess, core, live, planning
from radscan.assess import ScanReport, VerdictCache
from radscan.core import Counting, Drive, Event, Phase, Plans, Progress
from radscan.db import SurveyStore
from radscan.errors import MissionError, ResumeError
from radscan.faults import CounterWatch
from radscan.files import MeasurementLog, Row, read_json
from radscan.live import Publisher
from radscan.motion import Leg
from radscan.records import MissionFolder, utc_now
from radscan.robotio import RobotIO
from radscan.robots import RobotFactory, kept_in_checkpoint
from radscan.scenario import Scenario

log = logging.getLogger(__name__)

#: Control period of the drive, s (trajopt's closed loop default).
PERIOD_S = 0.04


class Aborted(Exception):
    """Raised inside the drive loop once the mission was told to abort."""


@dataclass(frozen=True)
class Controls:
    """The flags other threads set: pause, abort, emergency stop."""

    paused: threading.Event
    abort: threading.Event
    estop: threading.Event


@dataclass(frozen=True)
class RunConfig:
    """What a run is given: the mission's facts and its adapters' factories."""

    mission_id: str
    seed: int
    fresh: bool
    plan_time_s: float
    state_period_s: float
    speedup: float | None
    factory: RobotFactory
    db: SurveyStore | None


class MissionRun:
    """The run of ``scenario`` in ``folder`` (see the module's summary)."""

    def __init__(self, scenario: Scenario, folder: MissionFolder, config: RunConfig,
                 controls: Controls, publisher: Publisher) -> None:
        self.scenario, self.folder, self.config = scenario, folder, config
        self.id = config.mission_id
        self.report: ScanReport | None = None
        self.io: RobotIO | None = None
        self.log_file: MeasurementLog | None = None
        self._db = config.db
        self._controls = controls
        self._publisher = publisher
        self._verdicts = VerdictCache()
        self._trackers = core.Trackers()
        grid = scenario.room.grid
        self.p = Progress(rng=np.random.default_rng(config.seed),
                          drive=Drive(visits=np.zeros(grid.shape, dtype=np.int64)),
                          counting=Counting(), plans=Plans(),
                          live=core.LiveDoseMap(grid, scenario.detector.cps_per_usv_h))

    @property
    def cells_required(self) -> int:
        """Free cells reachable from the start on the known map."""
        return int(self.scenario.room.problem.n_cells)

    @property
    def cells_covered(self) -> int:
        """Required cells the robot has reached."""
        visits = self.p.drive.visits
        return int(np.count_nonzero((visits > 0) & self.scenario.room.problem.cover_mask))

    def step(self) -> None:
        p = self.p
        if p.phase is Phase.PLAN:
            with self._timed("plan"):
                self._plan()
            self.transition(Phase.DRIVE)
        elif p.phase in (Phase.DRIVE, Phase.SECOND_PASS):
            with self._timed(p.phase.value):
                self._drive()
            with self._timed("assess"):  # the verdict so far: is another pass needed?
                leg = self._later_pass() if self.scenario.second_pass else None
            if leg is None:
                self.transition(Phase.DECIDE)
            else:
                self._add_leg(leg)
                self.transition(Phase.SECOND_PASS)
        elif p.phase is Phase.DECIDE:  # a fault in the last interval still aborts
            self.finish(Phase.DONE if p.counting.fault is None else Phase.ABORTED)

    # --- set-up ----------------------------------------------------------------------------------
    def open(self) -> None:
        s, folder = self.scenario, self.folder
        if self.config.fresh or not folder.has_checkpoint():
            if self.config.fresh:
                folder.create(s.data, {"id": self.id, "seed": self.config.seed,
                                       "plan_time_s": self.config.plan_time_s,
                                       "state_period_s": self.config.state_period_s})
            self.log_file = folder.measurement_log()
            robot, source = self._new_robot()
        else:
            saved = folder.load_checkpoint()
            self.p, robot, source = saved["progress"], saved["robot"], saved["source"]
            if robot is None:
                robot = self._reopen_robot(source)
            p = self.p
            self.log_file = folder.measurement_log(keep=p.counting.rows)
            log.info("mission %s resumed in phase %s at robot time %.1f s: leg %d, move %d, "
                     "%d rows kept", self.id, p.phase.value, p.drive.t_last - p.t_start,
                     p.drive.leg, p.drive.move, p.counting.rows)
            if p.phase is Phase.DONE:
                self.report = ScanReport.from_dict(read_json(folder.path / "report.json"),
                                                   folder.path)
        self.io = RobotIO(robot, source, self._controls.estop, self.config.speedup)
        if not self.io.has_range:
            log.warning("mission %s: the robot has no forward range sensor; obstacles ahead are "
                        "not seen, only found when it runs into them", self.id)
        if self._db is not None:
            room = self._db.add_room(s.name, s.data["room"])
            self._db.add_survey(self.id, room, str(folder.path.resolve()), self.config.seed, s.data)
        self._publish()

    def _new_robot(self) -> tuple[Any, EkfPose]:
        s, p = self.scenario, self.p
        pose0 = planning.start_pose(s)
        robot = self.config.factory(s, pose0, np.random.default_rng(self.config.seed + 1))
        if robot.read_geiger() is None:
            raise MissionError("the robot has no Geiger-Muller counter (read_geiger is None)")
        source = EkfPose()
        source.reset(robot, pose0)
        p.t_start = p.drive.t_last = p.counting.next_boundary = robot.time()
        det = s.detector
        p.counting.silence = CounterWatch(det.cps_per_usv_h * det.background_usv_h)
        return robot, source

    def _reopen_robot(self, source: EkfPose) -> Any:
        """The robot on ports a checkpoint leaves out, opened again where it stands: the EKF
        takes the steps the wheels made since the checkpoint (as any update) and then starts
        afresh there, because predicting over the whole time away as if the robot drove all of
        it inflates its covariance until the fixes swing the heading. The time away is no drive
        time, as in a pause, and the counting interval the crash broke is dropped: where the
        robot was while nothing read its counter is not known."""
        p = self.p
        robot = self.config.factory(self.scenario, source.ekf.x[:3].copy(),
                                    np.random.default_rng(self.config.seed + 1))
        if kept_in_checkpoint(robot):  # a simulated robot would stand in for the real one
            robot.close()
            raise ResumeError(f"--resume {str(self.folder.path)!r}: its mission drove a robot on "
                              f"ports; resume it with that robot's factory (--robot FILE)")
        source.reset(robot, source.pose(robot).copy())
        p.drive.t_last, p.drive.command, p.counting.meas_t = robot.time(), (0.0, 0.0), None
        log.info("mission %s: the robot opened again after %d rows", self.id, p.counting.rows)
        return robot

    @contextmanager
    def _timed(self, name: str) -> Iterator[None]:
        t0, cpu0 = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            p = self.p
            p.wall[name] = p.wall.get(name, 0.0) + time.perf_counter() - t0
            p.cpu[name] = p.cpu.get(name, 0.0) + time.process_time() - cpu0

    # --- planning -------------------------------------------------------------------------------
    def _plan(self) -> None:
        p = self.p
        if self.scenario.timing == "adaptive":
            p.sequential = assess.sequential_test(self.scenario)
        first = planning.first_pass(self.scenario, self._robot_io().robot.track_width_m, p.rng,
                                    time_limit_s=self.config.plan_time_s)
        p.plans.plan, p.plans.survey = first.plan, first.survey
        p.plans.cruise_mps = first.cruise_mps
        p.drive.visits[self.scenario.room.start] += 1
        self._add_leg(first.leg)

    def _add_leg(self, leg: Leg) -> None:
        self.folder.save_leg(self.p.drive.legs, leg)
        self.p.drive.start_leg()

    def _current_leg(self) -> Leg:
        return self.folder.leg(self.p.drive.leg)

    def _replan(self, event: core.ObstacleAhead, pose: np.ndarray) -> None:
        p = self.p
        result = planning.around_obstacle(self.scenario, p.plans, p.drive.visits, event.cell,
                                          event.current, self._robot_io().time() - p.t_start,
                                          p.rng)
        p.message = f"obstacle on cell {list(event.cell)}: re-planned {result.cost} waypoints"
        self._add_leg(self._pass_leg(self._current_leg().pass_no, result.path, pose))

    def _pass_leg(self, pass_no: int, cells: np.ndarray, pose: np.ndarray) -> Leg:
        return planning.pass_leg(self.scenario, pass_no, cells, self.p.plans.blocked, pose,
                                 self._robot_io().robot.track_width_m, self.p.plans.cruise_mps)

    def _later_pass(self) -> Leg | None:
        """The next pass over the places left undetermined (None: none, or no passes left)."""
        p, leg = self.p, self._current_leg()
        if leg.pass_no + 1 > 1 + planning.MAX_EXTRA_PASSES:
            return None
        here = core.current_cell(p.drive, leg)
        test = p.sequential
        if test is None:
            result = planning.later_pass_walk(self.scenario, p.plans, self._verdict(), here,
                                              p.rng)
        elif test.status is Status.UNDETERMINED:  # no alarm and places left undecided
            open_ = test.undecided
            result = planning.open_places_walk(self.scenario, p.plans, test.x[open_],
                                               test.y[open_], here, p.rng)
        else:
            result = None
        if result is None:
            return None
        pose = self._robot_io().pose()
        return self._pass_leg(leg.pass_no + 1, result.path, pose)

    # --- driving --------------------------------------------------------------------------------
    def _drive(self) -> None:
        """Drive the current leg (and the legs re-plans put after it) to its end."""
        while not core.leg_done(self.p.drive, self._current_leg()):
            if not self._tick():
                io = self._robot_io()
                io.send((0.0, 0.0))
                self.p.drive.command = io.command
                log.info("mission %s: every place cleared by the sequential test at t = %.1f s; "
                         "the pass ends", self.id, io.time() - self.p.t_start)
                break
        self._record(self._robot_io().pose())  # the counts since the last interval

    def _tick(self) -> bool:
        """One control period: observe, decide, command, act on the events, wait; False (and
        nothing commanded) once the sequential test has cleared every place."""
        if self._controls.abort.is_set():
            raise Aborted
        p, io = self.p, self._robot_io()
        now = io.time()
        pose = io.pose()
        test = p.sequential
        if test is not None and test.status is Status.CLEAN:
            return False
        if now >= p.counting.next_boundary - 1e-9:
            self._record(pose)
        if test is not None:
            # decided after this period's row, as a resume from its checkpoint decides
            if test.status is Status.CLEAN:
                return False
            # later passes keep their own time law: they go where the first left places open
            p.drive.settled = (self._current_leg().pass_no == 1 and assess.sequential_settled(
                test, (float(pose[0]), float(pose[1]))))
        if self._publisher.due(now):  # the live state between counting intervals
            self._publish()
        paused = self._controls.paused.is_set()
        grid = self.scenario.room.grid
        geometry = core.Geometry(grid, io.robot.track_width_m,
                                 planning.top_speed(self.scenario, io.robot.track_width_m))
        command, events = core.drive_step(p.drive, self._current_leg(),
                                          io.observe(now, pose, paused), geometry, self._trackers)
        io.send(command)
        p.drive.command = io.command
        for event in events:
            self._on_event(event, pose)
        io.wait(PERIOD_S, paused)
        return True

    def _on_event(self, event: Event, pose: np.ndarray) -> None:
        if isinstance(event, core.ObstacleAhead):
            self._replan(event, pose)
        elif isinstance(event, core.StallChanged):
            log.warning("wheels %s at t = %.1f s", "stalled (motor board restarted or link down)"
                        if event.stalled else "turn again", event.t)
        else:
            log.debug("cell %s reached", event.cell)

    def _robot_io(self) -> RobotIO:
        if self.io is None:
            raise MissionError("the mission has no robot before it runs")
        return self.io

    def stop_robot(self) -> None:
        if self.io is not None:
            self.io.stop()
        self.p.drive.command = (0.0, 0.0)  # what the live state reports as v and w

    # --- counting -------------------------------------------------------------------------------
    def _record(self, pose: np.ndarray, final: bool = False) -> None:
        """Close the counting interval at the robot's time: a row on disk, then a checkpoint."""
        p, io = self.p, self._robot_io()
        core.next_boundary(p.counting, io.time(), self.scenario.interval_s)
        xy = (float(pose[0]), float(pose[1]))
        interval = core.count_interval(p.counting, io.read_counter(), xy)
        if interval.restart is not None:
            log.warning("counter went back from %d to %d counts (restarted?): interval dropped",
                        *interval.restart)
        if interval.row is not None:
            self._store(interval.row, interval.fault)
        if not interval.accepted:
            return
        truth = io.robot.true_pose
        if truth is not None:
            p.truth.append((float(truth[0]), float(truth[1])))
        p.driven.append(xy)
        if not final:
            self._checkpoint()
        self._publish()

    def _store(self, row: Row, fault: str | None) -> None:
        p = self.p
        if self.log_file is not None:
            self.log_file.append(row)
        if self._db is not None:
            self._db.add_measurement(self.id, p.counting.rows - 1, row)
        if fault is not None:
            p.message = fault
            log.error("mission %s: %s; aborting", self.id, fault)
            self._controls.abort.set()
        det = self.scenario.detector
        expected = det.cps_per_usv_h * det.background_usv_h * (row[1] - row[0])
        p.alarm = core.far_above(row[6], expected)
        p.live.add(row)
        if p.sequential is not None:
            self._sequential(p.sequential, row)

    def _sequential(self, test: SequentialClearance, row: Row) -> None:
        """Feed the row to the sequential test; its first alarm is raised at once."""
        p = self.p
        first = test.first_alarm_s is None
        step = assess.sequential_add(test, row, p.t_start)
        if step.alarmed.size:
            p.alarm = True
        if first and test.first_alarm_s is not None:
            k = int(step.alarmed[0])
            p.message = (f"alarm: a source of the trigger or more near ({test.x[k]:.2f}, "
                         f"{test.y[k]:.2f}) m (sequential test) at t = "
                         f"{test.first_alarm_s:.1f} s")
            log.warning("mission %s: %s", self.id, p.message)

    def _verdict(self) -> Any:
        p = self.p
        return self._verdicts.get(p.counting.rows, lambda: assess.clearance(
            self.folder.measurements(), self.scenario, p.t_start))

    # --- transitions, live state ----------------------------------------------------------------
    def transition(self, phase: Phase) -> None:
        p = self.p
        p.phase = phase
        log.info("mission %s: phase %s", self.id, phase.value)
        self.folder.write_state({"id": self.id, "phase": phase.value, "rows": p.counting.rows,
                                 "leg": p.drive.leg, "legs": p.drive.legs, "move": p.drive.move,
                                 "t_s": p.drive.t_last - p.t_start, "message": p.message})
        if phase is not Phase.FAILED:
            self._checkpoint()
        self._publish()

    def _checkpoint(self) -> None:
        io = self._robot_io()
        robot = io.robot if kept_in_checkpoint(io.robot) else None  # else reopened on resume
        self.folder.save_checkpoint({"progress": self.p, "robot": robot, "source": io.source})

    def finish(self, outcome: Phase) -> None:
        """Fit, map, decide and write the report; then end in ``outcome`` (done or aborted)."""
        p, io = self.p, self._robot_io()
        if p.phase is not Phase.DECIDE:  # aborted: the counts up to the stop are kept
            self._record(io.pose(), final=True)
        # else the survey ended with the row its last pass closed: a real robot counts on while
        # the decision to take no more passes is computed, and a row of those seconds would make
        # the verdict rest on counts that decision never saw (it could turn undetermined with
        # no pass left to settle it)
        ok = p.counting.rows >= 2 and p.counting.fault is None
        facts = {"mission_id": self.id, "outcome": outcome.value, "seed": self.config.seed,
                 "started_at": self.folder.info()["created_at"], "finished_at": utc_now(),
                 "cells_required": self.cells_required, "cells_visited": self.cells_covered,
                 "robot": io.capabilities(), "simulated": io.robot.simulated}
        legs = [self.folder.leg(i) for i in range(p.drive.legs)]
        report = assess.build_report(self.scenario, p, legs, self._verdict() if ok else None,
                                     facts, self.folder.measurements() if ok else None)
        self.report = assess.write_report(self.folder.path, report)
        if self._db is not None:
            self._db.add_verdict(self.id, outcome.value, self.report.status,
                                 self.scenario.trigger, len(self.report.sources), report)
        self.transition(outcome)

    def set_message(self, message: str) -> None:
        self.p.message = message
        self._publish()

    def _publish(self) -> None:
        if self.io is None:
            return
        p, io = self.p, self.io
        t = io.time()
        route = self._current_leg().waypoints.tolist() if p.drive.leg >= 0 else []
        ekf = io.source.ekf
        self._publisher.publish(t, live.snapshot(
            self.id, p, t, pose=ekf.x[:3], cov=ekf.P[:2, :2], paused=self._controls.paused.is_set(),
            track_width_m=io.robot.track_width_m, route=route,
            cells=(self.cells_required, self.cells_covered),
            verdict=self.report.status if self.report is not None else None))
