"""The mission runner: plan, drive, count, later passes, decide.

:class:`Mission` keeps the loop and the controls; the decisions are elsewhere, each a function
of values: :mod:`radscan.core` (the wheel command and the events of each control period, the
counting intervals), :mod:`radscan.planning` (the first pass, re-plans, later passes) and
:mod:`radscan.assess` (the verdict and the report). Its I/O goes through adapters: the robot
(:class:`hwio.Robot`, from ``robot_factory``), the folder (:class:`radscan.records.MissionFolder`),
the survey database (one injected :class:`radscan.db.SurveyStore`) and the live state
(:class:`radscan.live.Publisher`).

Phases: ``plan -> drive -> second_pass -> decide -> done`` (or ``aborted`` / ``failed``).
Each transition writes ``state.json``, and every counting interval a checkpoint, so
:meth:`Mission.resume_from` continues a mission killed at any moment from its last interval:
the rows after it are dropped and computed again, which with the simulated robot gives exactly
the rows an uninterrupted run writes.

Control from other threads (the web app): :meth:`Mission.pause`, :meth:`Mission.resume`,
:meth:`Mission.abort` (stops, keeps the measurements, writes a partial report),
:meth:`Mission.emergency_stop` (wheels to zero at once, then abort) and :meth:`Mission.state`.
"""

from __future__ import annotations

import logging
import math
import secrets
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

import hwio
from covplan.types import Seed
from localize import EkfPose
from radscan import assess, core, planning
from radscan.assess import ScanReport, VerdictCache
from radscan.core import Counting, Drive, Event, Observation, Phase, Plans, Progress
from radscan.db import SurveyStore
from radscan.errors import MissionError
from radscan.faults import CounterWatch
from radscan.files import MeasurementLog, Row, read_json
from radscan.live import MissionState, Publisher
from radscan.motion import Leg
from radscan.records import MissionFolder, utc_now
from radscan.robots import RobotFactory, sim_robot
from radscan.scenario import Scenario, load_scenario

log = logging.getLogger(__name__)

#: Control period of the drive, s (trajopt's closed loop default).
PERIOD_S = 0.04

__all__ = ["Mission", "MissionState", "Phase", "run_scan"]


class _Abort(Exception):
    """Raised inside the drive loop when :meth:`Mission.abort` was called."""


class Mission:
    """One scan of one room: build it, then :meth:`run` it (in this thread or another).

    Parameters
    ----------
    scenario : Scenario, path, dict or None
        What :func:`radscan.load_scenario` takes; None is the shipped thesis room.
    out_dir : str or Path, optional
        The mission's folder (created); ``radscan-scans/<UTC time>-<id>`` by default.
    db : SurveyStore, optional
        Where the survey's records go (a :class:`radscan.SurveyDB`); None keeps none. The
        mission does not close it.
    seed : int, numpy Generator or None
        Seeds the plan, the re-plans and the simulated robot; recorded, so a resumed mission
        draws the same numbers.
    speedup : float, optional
        Run a simulated robot this many times faster than real time; None: as fast as it
        computes (a real-time robot runs in real time whatever this says).
    on_state : callable, optional
        Called with a :class:`MissionState` every ``state_period_s`` of robot time and at each
        transition, from the thread that runs the mission.
    robot_factory : callable, optional
        ``factory(scenario, pose0, rng) -> hwio.Robot``; :func:`radscan.robots.sim_robot`
        by default. The robot must have a Geiger-Muller counter (``read_geiger``).
    plan_time_s : float
        Safety-net time limit of the coverage plan, s (the plan stops on a work limit first).
    state_period_s : float, optional
        Robot time between two ``on_state`` calls; the counting interval by default.

    Examples
    --------
    >>> import tempfile
    >>> m = Mission({"room": {"width_m": 1.5, "height_m": 1.0, "cell_m": 0.5},
    ...              "trigger": 0.15, "speed_mps": 0.2, "second_pass": False},
    ...             out_dir=tempfile.mkdtemp(), seed=1)
    >>> m.phase.value, m.cells_required, m.cells_covered
    ('plan', 2, 0)
    >>> report = m.run()
    >>> m.phase.value, report.coverage["cells_visited"], report.status
    ('done', 2, 'clean')
    >>> report.duration_s > report.data["survey"]["duration_s"]  # timed to the detection limit
    True
    """

    def __init__(self, scenario: Scenario | str | Path | dict[str, Any] | None = None,
                 out_dir: str | Path | None = None, *, db: SurveyStore | None = None,
                 seed: Seed = None, speedup: float | None = None,
                 on_state: Callable[[MissionState], None] | None = None,
                 robot_factory: RobotFactory | None = None, plan_time_s: float = 5.0,
                 state_period_s: float | None = None) -> None:
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        if isinstance(seed, np.random.Generator):
            seed = int(seed.integers(2**63))
        self.seed = secrets.randbits(63) if seed is None else int(seed)
        self.id = uuid.uuid4().hex[:12]
        if out_dir is None:
            stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
            out_dir = Path("radscan-scans") / f"{stamp}-{self.id}"
        self.out_dir = Path(out_dir)
        if speedup is not None and not (math.isfinite(speedup) and speedup > 0):
            raise MissionError(f"speedup must be a positive number or None, got {speedup!r}")
        if not (math.isfinite(plan_time_s) and plan_time_s > 0):
            raise MissionError(f"plan_time_s must be a positive number, got {plan_time_s!r}")
        self.speedup = speedup
        self.plan_time_s = float(plan_time_s)
        self.state_period_s = (self.scenario.interval_s if state_period_s is None
                               else float(state_period_s))
        self.folder = MissionFolder(self.out_dir)
        self.report: ScanReport | None = None
        self._db = db
        self._factory = robot_factory if robot_factory is not None else sim_robot
        self._publisher = Publisher(self.state_period_s, on_state)
        self._verdicts = VerdictCache()
        self._trackers = core.Trackers()
        self._started = False
        self._fresh = True
        self._paused, self._abort, self._estop = (threading.Event() for _ in range(3))
        self._robot_lock = threading.Lock()
        self._robot: hwio.Robot | None = None
        self._source = EkfPose()
        self._has_range = False
        self._log: MeasurementLog | None = None
        grid = self.scenario.room.grid
        self._p = Progress(rng=np.random.default_rng(self.seed),
                           drive=Drive(visits=np.zeros(grid.shape, dtype=np.int64)),
                           counting=Counting(), plans=Plans(),
                           live=core.LiveDoseMap(grid, self.scenario.detector.cps_per_usv_h))

    # --- public control -----------------------------------------------------------------------
    @classmethod
    def resume_from(cls, out_dir: str | Path, *, db: SurveyStore | None = None,
                    speedup: float | None = None,
                    on_state: Callable[[MissionState], None] | None = None,
                    robot_factory: RobotFactory | None = None) -> Mission:
        """The mission kept in ``out_dir``, ready to :meth:`run` on from its last checkpoint.

        Raises
        ------
        ResumeError
            ``out_dir`` holds no mission, or one that ended (aborted or failed ones are kept
            as they are), or one without a checkpoint.
        """
        scenario, info = MissionFolder(Path(out_dir)).check_resumable()
        mission = cls(scenario, out_dir, db=db, seed=info["seed"], speedup=speedup,
                      on_state=on_state, robot_factory=robot_factory,
                      plan_time_s=info["plan_time_s"], state_period_s=info["state_period_s"])
        mission.id = info["id"]
        mission._fresh = False
        return mission

    @property
    def phase(self) -> Phase:
        """The current phase."""
        return self._p.phase

    def pause(self) -> None:
        """Stop the wheels and hold the plan's clock until :meth:`resume` (counting goes on)."""
        self._paused.set()
        self._set_message("paused")

    def resume(self) -> None:
        """Drive on after :meth:`pause`."""
        self._paused.clear()
        self._set_message("resumed")

    def abort(self) -> None:
        """End the mission: the robot stops, the measurements and a partial report are kept."""
        self._abort.set()

    def emergency_stop(self) -> None:
        """Wheels to zero now (from any thread), then abort; no further command moves them."""
        self._estop.set()
        self._abort.set()
        self._robot_stop()

    def state(self) -> MissionState | None:
        """The latest snapshot (None before the mission started)."""
        return self._publisher.latest()

    @property
    def cells_required(self) -> int:
        """Free cells reachable from the start on the known map."""
        return int(self.scenario.room.problem.n_cells)

    @property
    def cells_covered(self) -> int:
        """Required cells the robot has reached."""
        visits = self._p.drive.visits
        return int(np.count_nonzero((visits > 0) & self.scenario.room.problem.cover_mask))

    # --- the state machine ----------------------------------------------------------------------
    def run(self) -> ScanReport:
        """Run (or, after :meth:`resume_from`, continue) the mission to its end.

        Returns
        -------
        ScanReport
            The report (also in ``report.json``); for an aborted mission the partial one.

        Raises
        ------
        MissionError
            When called twice. Any error of the robot or the libraries is re-raised after the
            mission was marked ``failed``.
        """
        if self._started:
            raise MissionError("a Mission runs once; make a new one (or resume_from its folder)")
        self._started = True
        self.out_dir.mkdir(parents=True, exist_ok=True)
        with self.folder.run_log():
            self._open()
            try:
                while not self._p.phase.terminal:
                    self._step_phase()
            except _Abort:
                self._robot_stop()
                self._finish(Phase.ABORTED)
            except BaseException as exc:
                self._robot_stop()
                self._p.message = f"failed: {type(exc).__name__}: {exc}"
                log.exception("mission %s failed", self.id)
                self._transition(Phase.FAILED)
                raise
            finally:
                if self._log is not None:
                    self._log.close()
        if self.report is None:
            raise MissionError(f"mission {self.id} ended {self.phase.value} without a report")
        return self.report

    def _step_phase(self) -> None:
        p = self._p
        if p.phase is Phase.PLAN:
            with self._timed("plan"):
                self._plan()
            self._transition(Phase.DRIVE)
        elif p.phase in (Phase.DRIVE, Phase.SECOND_PASS):
            with self._timed(p.phase.value):
                self._drive()
            with self._timed("assess"):  # the verdict so far: is another pass needed?
                leg = self._later_pass() if self.scenario.second_pass else None
            if leg is None:
                self._transition(Phase.DECIDE)
            else:
                self._add_leg(leg)
                self._transition(Phase.SECOND_PASS)
        elif p.phase is Phase.DECIDE:  # a fault in the last interval still aborts
            self._finish(Phase.DONE if p.counting.fault is None else Phase.ABORTED)

    # --- set-up ----------------------------------------------------------------------------------
    def _open(self) -> None:
        s, p, folder = self.scenario, self._p, self.folder
        if self._fresh or not folder.has_checkpoint():
            if self._fresh:
                folder.create(s.data, {"id": self.id, "seed": self.seed,
                                       "plan_time_s": self.plan_time_s,
                                       "state_period_s": self.state_period_s})
            self._log = folder.measurement_log()
            pose0 = planning.start_pose(s)
            self._robot = self._factory(s, pose0, np.random.default_rng(self.seed + 1))
            if self._robot.read_geiger() is None:
                raise MissionError("the robot has no Geiger-Muller counter (read_geiger is None)")
            self._source.reset(self._robot, pose0)
            p.t_start = p.drive.t_last = p.counting.next_boundary = self._robot.time()
            det = s.detector
            p.counting.silence = CounterWatch(det.cps_per_usv_h * det.background_usv_h)
        else:
            saved = folder.load_checkpoint()
            self._p, self._robot, self._source = saved["progress"], saved["robot"], saved["source"]
            p = self._p
            self._log = folder.measurement_log(keep=p.counting.rows)
            log.info("mission %s resumed in phase %s at robot time %.1f s: leg %d, move %d, "
                     "%d rows kept", self.id, p.phase.value, p.drive.t_last - p.t_start,
                     p.drive.leg, p.drive.move, p.counting.rows)
            if p.phase is Phase.DONE:
                self.report = ScanReport.from_dict(read_json(folder.path / "report.json"),
                                                   folder.path)
        self._has_range = self._robot.forward_range() is not None
        if not self._has_range:
            log.warning("mission %s: the robot has no forward range sensor; obstacles ahead are "
                        "not seen, only found when it runs into them", self.id)
        if self._db is not None:
            room = self._db.add_room(s.name, s.data["room"])
            self._db.add_survey(self.id, room, str(folder.path.resolve()), self.seed, s.data)
        self._wall0, self._sim0 = time.perf_counter(), self._robot.time()
        self._publish()

    @contextmanager
    def _timed(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self._p.wall[name] = self._p.wall.get(name, 0.0) + time.perf_counter() - t0

    # --- planning -------------------------------------------------------------------------------
    def _plan(self) -> None:
        p = self._p
        first = planning.first_pass(self.scenario, self._live_robot().track_width_m, p.rng,
                                    time_limit_s=self.plan_time_s)
        p.plans.plan, p.plans.survey = first.plan, first.survey
        p.plans.cruise_mps = first.cruise_mps
        p.drive.visits[self.scenario.room.start] += 1
        self._add_leg(first.leg)

    def _add_leg(self, leg: Leg) -> None:
        self.folder.save_leg(self._p.drive.legs, leg)
        self._p.drive.start_leg()

    def _current_leg(self) -> Leg:
        return self.folder.leg(self._p.drive.leg)

    def _replan(self, event: core.ObstacleAhead, pose: np.ndarray) -> None:
        p, s = self._p, self.scenario
        p.plans.blocked.append(event.cell)
        result = planning.around_obstacle(s, p.drive.visits, event.current, p.plans.blocked,
                                          p.rng)
        p.plans.unreachable = sorted(set(p.plans.unreachable) | set(result.unreachable))
        p.message = f"obstacle on cell {list(event.cell)}: re-planned {result.cost} waypoints"
        summary = {k: v for k, v in result.to_dict().items()
                   if k in ("cost", "lower_bound", "runtime_s")}
        p.plans.replans.append({"t_s": self._live_robot().time() - p.t_start,
                                "blocked": list(event.cell), "from": list(event.current),
                                **summary})
        log.info("%s from %s (bound %d, %d cells cut off)", p.message, event.current,
                 result.lower_bound, len(result.unreachable))
        self._add_leg(self._pass_leg(self._current_leg().pass_no, result.path, pose))

    def _pass_leg(self, pass_no: int, cells: np.ndarray, pose: np.ndarray) -> Leg:
        return planning.pass_leg(self.scenario, pass_no, cells, self._p.plans.blocked, pose,
                                 self._live_robot().track_width_m, self._p.plans.cruise_mps)

    def _later_pass(self) -> Leg | None:
        """The next pass over the cells nearest the undetermined places (None: none left, or
        the passes are used up)."""
        p, room = self._p, self.scenario.room
        pass_no = self._current_leg().pass_no + 1
        if pass_no > 1 + planning.MAX_EXTRA_PASSES:
            return None
        verdict = self._verdict()
        if verdict.status != "undetermined":
            return None
        grid = planning.known_grid(room.grid, p.plans.blocked)
        reachable = room.problem.cover_mask & grid.free
        cells = planning.later_pass_cells(grid, reachable, verdict.undetermined_x,
                                          verdict.undetermined_y)
        if not cells:
            return None
        p.plans.extra_passes.append([list(c) for c in cells])
        result = planning.later_pass(grid, cells, core.current_cell(p.drive, self._current_leg()),
                                     seed=p.rng)
        log.info("pass %d over %d undetermined cells: %d waypoints", pass_no, len(cells),
                 result.cost)
        return self._pass_leg(pass_no, result.path, self._source.pose(self._live_robot()))

    # --- driving --------------------------------------------------------------------------------
    def _drive(self) -> None:
        """Drive the current leg (and the legs re-plans put after it) to its end."""
        while not core.leg_done(self._p.drive, self._current_leg()):
            self._tick()
        self._record(self._source.pose(self._live_robot()))  # the counts since the last interval

    def _tick(self) -> None:
        """One control period: observe, decide, command, act on the events, wait."""
        if self._abort.is_set():
            raise _Abort
        p, robot = self._p, self._live_robot()
        now = robot.time()
        pose = self._source.pose(robot)
        if now >= p.counting.next_boundary - 1e-9:
            self._record(pose)
        if self._publisher.due(now):  # the live state between counting intervals
            self._publish()
        odo = robot.read_odometry()
        obs = Observation(t=now, pose=pose, steps=(odo.left_steps, odo.right_steps),
                          range_m=robot.forward_range() if self._has_range else None,
                          collided=robot.take_collision(), paused=self._paused.is_set())
        grid = self.scenario.room.grid
        geometry = core.Geometry(grid.dx, grid.dy, grid.origin, robot.track_width_m)
        command, events = core.drive_step(p.drive, self._current_leg(), obs, geometry,
                                          self._trackers)
        self._send(command)
        for event in events:
            self._on_event(event, pose)
        robot.sleep(PERIOD_S)
        self._pace()

    def _on_event(self, event: Event, pose: np.ndarray) -> None:
        if isinstance(event, core.ObstacleAhead):
            self._replan(event, pose)
        elif isinstance(event, core.StallChanged):
            log.warning("wheels %s at t = %.1f s", "stalled (motor board restarted or link down)"
                        if event.stalled else "turn again", event.t)
        else:
            log.debug("cell %s reached", event.cell)

    def _live_robot(self) -> hwio.Robot:
        if self._robot is None:
            raise MissionError("the mission has no robot before it runs")
        return self._robot

    def _send(self, command: core.Command) -> None:
        with self._robot_lock:
            if self._estop.is_set():
                command = (0.0, 0.0)
            self._live_robot().set_wheel_speeds(*command)
        self._p.drive.command = command

    def _robot_stop(self) -> None:
        with self._robot_lock:
            if self._robot is not None:
                self._robot.stop()
        self._p.drive.command = (0.0, 0.0)  # what the live state reports as v and w

    def _pace(self) -> None:
        robot = self._live_robot()
        if robot.real_time:
            return
        if self.speedup is None:
            if self._paused.is_set():  # a paused simulation waits in real time, not flat out
                time.sleep(PERIOD_S)
            return
        ahead = (robot.time() - self._sim0) / self.speedup - (time.perf_counter() - self._wall0)
        if ahead > 0:
            time.sleep(ahead)

    # --- counting -------------------------------------------------------------------------------
    def _record(self, pose: np.ndarray, final: bool = False) -> None:
        """Close the counting interval at the robot's time: a row on disk, then a checkpoint."""
        p, robot = self._p, self._live_robot()
        core.next_boundary(p.counting, robot.time(), self.scenario.interval_s)
        robot.read_ranges()  # the EKF fuses the fixes; the anchor ranges are let go
        xy = (float(pose[0]), float(pose[1]))
        interval = core.count_interval(p.counting, robot.read_geiger(), xy)
        if interval.restart is not None:
            log.warning("counter went back from %d to %d counts (restarted?): interval dropped",
                        *interval.restart)
        if interval.row is not None:
            self._store(interval.row, interval.fault)
        if not interval.accepted:
            return
        truth = robot.true_pose
        if truth is not None:
            p.truth.append((float(truth[0]), float(truth[1])))
        p.driven.append(xy)
        if not final:
            self._checkpoint()
        self._publish()

    def _store(self, row: Row, fault: str | None) -> None:
        p = self._p
        if self._log is not None:
            self._log.append(row)
        if self._db is not None:
            self._db.add_measurement(self.id, p.counting.rows - 1, row)
        if fault is not None:
            p.message = fault
            log.error("mission %s: %s; aborting", self.id, fault)
            self._abort.set()
        det = self.scenario.detector
        expected = det.cps_per_usv_h * det.background_usv_h * (row[1] - row[0])
        p.alarm = core.far_above(row[6], expected)
        p.live.add(row)

    def _verdict(self) -> Any:
        p = self._p
        return self._verdicts.get(p.counting.rows, lambda: assess.clearance(
            self.folder.measurements(), self.scenario, p.t_start))

    # --- transitions, live state ----------------------------------------------------------------
    def _transition(self, phase: Phase) -> None:
        p = self._p
        p.phase = phase
        log.info("mission %s: phase %s", self.id, phase.value)
        self.folder.write_state({"id": self.id, "phase": phase.value, "rows": p.counting.rows,
                                 "leg": p.drive.leg, "legs": p.drive.legs, "move": p.drive.move,
                                 "t_s": p.drive.t_last - p.t_start, "message": p.message})
        if phase is not Phase.FAILED:
            self._checkpoint()
        self._publish()

    def _checkpoint(self) -> None:
        self.folder.save_checkpoint({"progress": self._p, "robot": self._robot,
                                     "source": self._source})

    def _finish(self, outcome: Phase) -> None:
        """Fit, map, decide and write the report; then end in ``outcome`` (done or aborted)."""
        p, robot = self._p, self._live_robot()
        self._record(self._source.pose(robot), final=True)
        ok = p.counting.rows >= 2 and p.counting.fault is None
        facts = {"mission_id": self.id, "outcome": outcome.value, "seed": self.seed,
                 "started_at": self.folder.info()["created_at"], "finished_at": utc_now(),
                 "cells_required": self.cells_required, "cells_visited": self.cells_covered,
                 "robot": {"kind": type(robot).__name__, "range_sensor": self._has_range,
                           "real_time": robot.real_time},
                 "simulated": not robot.real_time}
        legs = [self.folder.leg(i) for i in range(p.drive.legs)]
        report = assess.build_report(self.scenario, p, legs, self._verdict() if ok else None,
                                     facts)
        self.report = assess.write_report(self.folder.path, report)
        if self._db is not None:
            self._db.add_verdict(self.id, outcome.value, self.report.status,
                                 self.scenario.trigger, len(self.report.sources), report)
        self._transition(outcome)

    def _set_message(self, message: str) -> None:
        self._p.message = message
        self._publish()

    def _publish(self) -> None:
        if self._robot is None:
            return
        t = self._robot.time()
        self._publisher.publish(t, self._snapshot(t))

    def _snapshot(self, t: float) -> MissionState:
        p, ekf = self._p, self._source.ekf
        pose, cov = ekf.x[:3], ekf.P[:2, :2]
        left, right = p.drive.command
        track = self._live_robot().track_width_m
        route = self._current_leg().waypoints.tolist() if p.drive.leg >= 0 else []
        return MissionState(
            id=self.id, phase=p.phase, paused=self._paused.is_set(), t_s=float(t - p.t_start),
            pose={"x": float(pose[0]), "y": float(pose[1]), "theta": float(pose[2])},
            cov=cov.tolist(), v=(left + right) / 2, w=(right - left) / track, route=route,
            driven=[list(xy) for xy in p.driven], cells_required=self.cells_required,
            cells_covered=self.cells_covered, blocked=[list(c) for c in p.plans.blocked],
            counts=p.counting.counts, count_rate_cps=p.counting.rate_cps,
            dose_map=p.live.to_dict(), alarm=p.alarm,
            verdict=self.report.status if self.report is not None else None, message=p.message)


def run_scan(scenario: Scenario | str | Path | dict[str, Any] | None = None,
             out_dir: str | Path | None = None, *, resume: str | Path | None = None,
             db: SurveyStore | None = None, seed: Seed = None, speedup: float | None = None,
             on_state: Callable[[MissionState], None] | None = None,
             robot_factory: RobotFactory | None = None) -> ScanReport:
    """Scan a room end to end and return the report: the one-call front door.

    ``resume`` continues the mission kept in that folder (``scenario``, ``out_dir`` and ``seed``
    then come from it); the other arguments are those of :class:`Mission`.

    Examples
    --------
    >>> import tempfile
    >>> report = run_scan({"room": {"width_m": 2.0, "height_m": 2.0, "cell_m": 0.5},
    ...                    "sources": [{"x": 1.2, "y": 0.8, "strength": 0.3}], "trigger": 0.15,
    ...                    "speed_mps": 0.2, "timing": "constant"}, tempfile.mkdtemp(), seed=0)
    >>> report.status, [round(s["x"], 1) for s in report.sources]
    ('contaminated', [1.2])
    >>> run_scan({"room": {"width_m": 1.5, "cell_m": 0.5}, "trigger": 0.15})
    Traceback (most recent call last):
    ...
    radscan.errors.ScenarioError: room must have a field 'height_m' (or name a 'map')
    """
    if resume is not None:
        mission = Mission.resume_from(resume, db=db, speedup=speedup, on_state=on_state,
                                      robot_factory=robot_factory)
    else:
        mission = Mission(scenario, out_dir, db=db, seed=seed, speedup=speedup,
                          on_state=on_state, robot_factory=robot_factory)
    return mission.run()
