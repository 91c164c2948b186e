"""The mission runner: plan, drive, count, second pass, decide; a small explicit state machine.

Phases (:class:`Phase`), in order::

    plan -> drive -> second_pass -> decide -> done
                 (any phase) -> aborted | failed

* ``plan``: the coverage walk of the known map (``covplan.solve``, method ``auto``) and its time
  law (:func:`radscan.assess.survey_timing`, to the detection limit where radmap is there).
* ``drive``: the walk is driven on a :class:`hwio.Robot` with the Kanayama tracker closed around
  the EKF (odometry and UWB). Every ``interval_s`` the Geiger-Muller counts are read and a row
  ``t0,t1,x0,y0,x1,y1,counts`` tagged with the EKF poses goes to ``measurements.csv`` and the
  database at once. An obstacle seen ahead on the next cell stops the robot, the cell is marked
  blocked and the rest is re-planned (``covplan.replan``) from the last cell reached.
* ``second_pass``: the places the first pass left undetermined are visited again, slower.
* ``decide``: source fit, dose map and clearance verdict (:mod:`radmap`), ``report.json`` and
  ``report.html``, the verdict in the database.

Each transition writes ``state.json``, and every counting interval a checkpoint (the robot, the
estimator and the runner's progress, pickled), so :meth:`Mission.resume_from` continues a mission
killed at any moment from its last interval: the rows after it are dropped and computed again,
which with the simulated robot gives exactly the rows an uninterrupted run writes.

Control from other threads (the web app): :meth:`Mission.pause`, :meth:`Mission.resume`,
:meth:`Mission.abort` (stops, keeps the measurements, writes a partial report),
:meth:`Mission.emergency_stop` (wheels to zero at once, then abort), :meth:`Mission.state` (a
:class:`MissionState` snapshot) and the ``on_state`` callback (called with a snapshot every
``state_period_s`` of robot time and at each transition, from the mission's thread).
"""

from __future__ import annotations

import enum
import logging
import math
import pickle
import secrets
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

import covplan
import hwio
from covplan.types import Seed
from localize import EkfPose
from radscan import assess
from radscan.db import SurveyDB
from radscan.errors import MissionError, ResumeError
from radscan.faults import CounterWatch, StallWatch
from radscan.files import MeasurementLog, Row, read_json, write_atomic, write_json
from radscan.motion import Leg, Move, make_leg, timed_leg
from radscan.robots import RobotFactory, sim_robot
from radscan.scenario import Cell, Scenario, load_scenario
from trajopt.control import KanayamaTracker
from trajopt.path import wrap

log = logging.getLogger(__name__)

Array = NDArray[np.float64]

#: Control period of the drive, s (trajopt's closed loop default).
PERIOD_S = 0.04
#: A cell counts as reached when the EKF position comes this close to it, times the smaller of
#: the grid's spacings (dx, dy).
REACH = 0.3
#: An obstacle closer ahead than this, times the grid's spacing along the heading, on the next
#: cell stops the robot.
DETECT = 0.8
#: Turn-in-place gain (1/s), fastest and slowest turn rate (rad/s), done within (rad).
TURN_GAIN, TURN_MAX, TURN_MIN, TURN_TOL = 2.0, 0.6, 0.1, 0.02
#: Libraries whose log lines go into the run's log.
LOGGERS = ("radscan", "covplan", "trajopt", "localize", "hwio", "radmap")


class Phase(str, enum.Enum):
    """Where a mission is; the last three end it."""

    PLAN = "plan"
    DRIVE = "drive"
    SECOND_PASS = "second_pass"
    DECIDE = "decide"
    DONE = "done"
    ABORTED = "aborted"
    FAILED = "failed"

    @property
    def terminal(self) -> bool:
        return self in (Phase.DONE, Phase.ABORTED, Phase.FAILED)


@dataclass(frozen=True)
class MissionState:
    """A snapshot of a running mission (what the web app shows).

    Attributes
    ----------
    id, phase, paused : str, Phase, bool
    t_s : float
        Robot time since the mission started, s.
    pose : dict
        EKF pose ``{"x", "y", "theta"}`` (m, rad); ``cov`` its 2x2 position covariance (m^2).
    v, w : float
        Commanded body speed (m/s) and turn rate (rad/s).
    route : list of [x, y]
        Waypoints of the leg being driven; ``driven`` the EKF positions at each counting interval.
    cells_required, cells_covered : int
    blocked : list of [row, col]
        Cells found blocked while driving.
    counts, count_rate_cps : int, float
        Counts so far and the rate of the last interval.
    dose_map : dict
        Coarse live map: mean dose rate (uSv/h, background included, no dead-time correction) of
        the intervals nearest each cell, ``None`` where none yet: ``{"origin", "dx", "dy",
        "values"}`` with ``values[row][col]``.
    alarm : bool
        The last interval's counts lie far above background (p < 0.001 under Poisson).
    verdict : str or None
        The clearance status once decided.
    message : str
        What the runner did last (a re-plan, a pause, an error).
    """

    id: str
    phase: Phase
    paused: bool
    t_s: float
    pose: dict[str, float]
    cov: list[list[float]]
    v: float
    w: float
    route: list[list[float]]
    driven: list[list[float]]
    cells_required: int
    cells_covered: int
    blocked: list[list[int]]
    counts: int
    count_rate_cps: float
    dose_map: dict[str, Any]
    alarm: bool
    verdict: str | None
    message: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (the phase as its string)."""
        out = dict(self.__dict__)
        out["phase"] = self.phase.value
        return out


@dataclass
class _Progress:
    """Everything the runner changes while it drives: what a checkpoint restores."""

    rng: np.random.Generator
    visits: NDArray[np.int64]
    phase: Phase = Phase.PLAN
    legs: int = 0  # legs made (files legs/NNN.pkl)
    leg: int = -1  # the leg being driven
    move: int = 0
    t_move: float = 0.0
    next_cell: int = 1
    t_start: float = 0.0
    t_last: float = 0.0  # robot time of the last control period
    blocked: list[Cell] = field(default_factory=list)
    unreachable: list[Cell] = field(default_factory=list)
    meas_t: float | None = None
    meas_xy: tuple[float, float] = (0.0, 0.0)
    meas_counts: int = 0
    next_boundary: float = 0.0
    rows: int = 0
    counts: int = 0
    rate_cps: float = 0.0
    alarm: bool = False
    driven: list[tuple[float, float]] = field(default_factory=list)
    truth: list[tuple[float, float]] = field(default_factory=list)
    map_counts: NDArray[np.float64] | None = None
    map_seconds: NDArray[np.float64] | None = None
    command: tuple[float, float] = (0.0, 0.0)
    collisions: int = 0
    wall: dict[str, float] = field(default_factory=dict)
    plan: dict[str, Any] = field(default_factory=dict)
    survey: dict[str, Any] = field(default_factory=dict)  # radmap.plan_survey's summary
    cruise_mps: float | None = None  # speed of re-planned first-pass legs
    extra_passes: list[list[list[int]]] = field(default_factory=list)  # cells of passes 2, 3..
    replans: list[dict[str, Any]] = field(default_factory=list)
    message: str = ""
    stall: StallWatch = field(default_factory=StallWatch)  # the wheels stopped (board, link)
    silence: CounterWatch | None = None  # the counter stays at zero (a broken tube)
    fault: str | None = None  # why the mission aborted on a robot fault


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
    db : SurveyDB, path, None or False
        The survey database (a path, or None for :func:`radscan.db.default_db_path`); False
        keeps no database.
    seed : int, numpy Generator or None
        Seeds the plan, the re-plans and the simulated robot; recorded, so a resumed mission
        draws the same numbers.
    speedup : float, optional
        Run the simulated robot this many times faster than real time; None: as fast as it
        computes (a real robot runs in real time whatever this says).
    on_state : callable, optional
        Called with a :class:`MissionState` every ``state_period_s`` of robot time and at each
        transition, from the thread that runs the mission.
    robot_factory : callable, optional
        ``factory(scenario, pose0, rng) -> hwio.Robot``; :func:`radscan.robots.sim_robot`
        by default. The robot must have a Geiger-Muller counter (``read_geiger``).
    plan_time_s : float
        Time limit of the coverage plan, s.
    state_period_s : float, optional
        Robot time between two ``on_state`` calls; the counting interval by default.

    Examples
    --------
    >>> import tempfile
    >>> m = Mission({"room": {"width_m": 1.5, "height_m": 1.0, "cell_m": 0.5},
    ...              "trigger": 0.15, "speed_mps": 0.2, "second_pass": False},
    ...             out_dir=tempfile.mkdtemp(), db=False, seed=1)
    >>> m.phase.value, m.cells_required, m.cells_covered
    ('plan', 2, 0)
    >>> report = m.run()
    >>> m.phase.value, report["coverage"]["cells_visited"], report["verdict"]["status"]
    ('done', 2, 'clean')
    >>> report["duration_s"] > report["survey"]["duration_s"]  # timed to the detection limit
    True
    """

    _robot: hwio.Robot  # made by the factory (or restored) when the mission starts
    _source: EkfPose

    def __init__(self, scenario: Scenario | str | Path | dict[str, Any] | None = None,
                 out_dir: str | Path | None = None, *,
                 db: SurveyDB | str | Path | None | bool = None,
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
        self.on_state = on_state
        self._factory = robot_factory if robot_factory is not None else sim_robot
        self._db_arg = db
        self._started = False
        self._fresh = True
        self._checkpoints = True
        self._paused = threading.Event()
        self._abort = threading.Event()
        self._estop = threading.Event()
        self._robot_lock = threading.Lock()
        self._state_lock = threading.Lock()
        self._snapshot: MissionState | None = None
        self._state_slot = -1  # robot time // state_period_s of the last on_state call
        self._cache: tuple[int, int, Any] = (-1, -1, None)
        self._legs: dict[int, Leg] = {}
        self.report: dict[str, Any] | None = None
        self._verdict: tuple[int, Any] | None = None  # (rows, verdict): assess.clearance's cache
        grid = self.scenario.room.grid
        self._p = _Progress(rng=np.random.default_rng(self.seed),
                            visits=np.zeros(grid.shape, dtype=np.int64))

    # --- public control -----------------------------------------------------------------------
    @classmethod
    def resume_from(cls, out_dir: str | Path, *, db: SurveyDB | str | Path | None | bool = None,
                    speedup: float | None = None,
                    on_state: Callable[[MissionState], None] | None = None,
                    robot_factory: RobotFactory | None = None) -> Mission:
        """The mission kept in ``out_dir``, ready to :meth:`run` on from its last checkpoint.

        Raises
        ------
        ResumeError
            ``out_dir`` holds no mission, or one that ended (aborted or failed ones are kept
            as they are).
        """
        folder = Path(out_dir)
        if not (folder / "mission.json").is_file():
            raise ResumeError(f"--resume {str(folder)!r}: no mission.json, no mission to resume")
        info = read_json(folder / "mission.json")
        mission = cls(read_json(folder / "scenario.json"), folder, db=db, seed=info["seed"],
                      speedup=speedup, on_state=on_state, robot_factory=robot_factory,
                      plan_time_s=info["plan_time_s"], state_period_s=info["state_period_s"])
        mission.id = info["id"]
        mission._fresh = False
        state = read_json(folder / "state.json") if (folder / "state.json").is_file() else {}
        phase = Phase(state.get("phase", "plan"))
        if phase in (Phase.ABORTED, Phase.FAILED):
            raise ResumeError(f"--resume {str(folder)!r}: the mission ended {phase.value}")
        if phase is not Phase.PLAN and not (folder / "checkpoint.pkl").is_file():
            raise ResumeError(f"--resume {str(folder)!r}: no checkpoint (its robot does not "
                              "pickle), so it cannot go on")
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
        with self._robot_lock:
            robot = getattr(self, "_robot", None)
            if robot is not None:
                robot.stop()

    def state(self) -> MissionState | None:
        """The latest snapshot (None before the mission started)."""
        with self._state_lock:
            return self._snapshot

    # --- the state machine ----------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        """Run (or, after :meth:`resume_from`, continue) the mission to its end.

        Returns
        -------
        dict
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
        with self._run_log():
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
                self._close()
        assert self.report is not None  # noqa: S101 - set by _finish on both ends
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
                leg = self._second_pass_leg() if self.scenario.second_pass else None
            if leg is None:
                self._transition(Phase.DECIDE)
            else:
                self._add_leg(leg)
                self._transition(Phase.SECOND_PASS)
        elif p.phase is Phase.DECIDE:  # a fault in the last interval still aborts
            self._finish(Phase.DONE if p.fault is None else Phase.ABORTED)

    # --- set-up and tear-down -------------------------------------------------------------------
    def _open(self) -> None:
        s, folder = self.scenario, self.out_dir
        self._db = self._open_db()
        checkpoint = folder / "checkpoint.pkl"
        if self._fresh or not checkpoint.is_file():
            if self._fresh:
                write_json(folder / "scenario.json", s.data)
                write_json(folder / "mission.json", {
                    "id": self.id, "seed": self.seed, "plan_time_s": self.plan_time_s,
                    "state_period_s": self.state_period_s,
                    "created_at": datetime.now(timezone.utc).isoformat(timespec="seconds")})
            self._log = MeasurementLog(folder / "measurements.csv")
            self._robot = self._factory(s, self._pose0(), np.random.default_rng(self.seed + 1))
            if self._robot.read_geiger() is None:
                raise MissionError("the robot has no Geiger-Muller counter (read_geiger is None)")
            self._source = EkfPose()
            self._source.reset(self._robot, self._pose0())
            self._p.t_start = self._p.t_last = self._robot.time()
            self._p.next_boundary = self._p.t_start
            det = s.detector
            self._p.silence = CounterWatch(det["cps_per_usv_h"] * det["background_usv_h"])
        else:
            saved = pickle.loads(checkpoint.read_bytes())
            self._p, self._robot, self._source = saved["progress"], saved["robot"], saved["source"]
            self._log = MeasurementLog(folder / "measurements.csv", keep=self._p.rows)
            log.info("mission %s resumed in phase %s after %d rows", self.id,
                     self._p.phase.value, self._p.rows)
            if self._p.phase is Phase.DONE:
                self.report = read_json(folder / "report.json")
        if self._db is not None:
            room = self._db.add_room(s.name, s.data["room"])
            self._db.add_survey(self.id, room, str(folder.resolve()), self.seed, s.data)
        self._wall0, self._sim0 = time.perf_counter(), self._robot.time()
        self._publish()

    def _open_db(self) -> SurveyDB | None:
        arg = self._db_arg
        if arg is False:
            return None
        if isinstance(arg, SurveyDB):
            return arg
        return SurveyDB(None if arg is None or arg is True else arg)

    def _close(self) -> None:
        self._log.close()
        if self._db is not None and not isinstance(self._db_arg, SurveyDB):
            self._db.close()

    @contextmanager
    def _run_log(self) -> Iterator[None]:
        handler = logging.FileHandler(self.out_dir / "run.log", encoding="utf-8")
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        handler.setLevel(logging.INFO)
        loggers = [logging.getLogger(name) for name in LOGGERS]
        old = [lg.level for lg in loggers]
        for lg in loggers:
            lg.addHandler(handler)
            if lg.getEffectiveLevel() > logging.INFO:
                lg.setLevel(logging.INFO)
        try:
            yield
        finally:
            for lg, level in zip(loggers, old, strict=True):
                lg.removeHandler(handler)
                lg.setLevel(level)
            handler.close()

    @contextmanager
    def _timed(self, name: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self._p.wall[name] = self._p.wall.get(name, 0.0) + time.perf_counter() - t0

    def _pose0(self) -> Array:
        room = self.scenario.room
        start = room.grid.to_world([room.start])[0]
        return np.array([start[0], start[1], 0.0])

    # --- transitions ----------------------------------------------------------------------------
    def _transition(self, phase: Phase) -> None:
        self._p.phase = phase
        log.info("mission %s: phase %s", self.id, phase.value)
        write_json(self.out_dir / "state.json", {
            "id": self.id, "phase": phase.value, "rows": self._p.rows,
            "leg": self._p.leg, "legs": self._p.legs, "message": self._p.message,
            "updated_at": datetime.now(timezone.utc).isoformat(timespec="seconds")})
        if phase is not Phase.FAILED:
            self._checkpoint()
        self._publish()

    def _checkpoint(self) -> None:
        if not self._checkpoints:
            return
        try:
            data = pickle.dumps({"progress": self._p, "robot": self._robot,
                                 "source": self._source})
        except (pickle.PicklingError, AttributeError, TypeError) as exc:
            # a real robot's ports do not pickle: the mission runs on, but cannot be resumed
            log.warning("no checkpoints: the robot does not pickle (%s); this mission cannot "
                        "be resumed", exc)
            self._checkpoints = False
            (self.out_dir / "checkpoint.pkl").unlink(missing_ok=True)
            return
        write_atomic(self.out_dir / "checkpoint.pkl", data, sync=False)

    def _finish(self, outcome: Phase) -> None:
        """Fit, map, decide and write the report; then end in ``outcome`` (done or aborted)."""
        self._record(self._source.pose(self._robot), final=True)
        self.report = assess.write_report(self, outcome)
        if self._db is not None:
            self._db.add_verdict(self.id, outcome.value, self.report["verdict"]["status"],
                                 self.scenario.trigger, len(self.report["sources"]), self.report)
        self._transition(outcome)

    # --- planning -------------------------------------------------------------------------------
    def _known_grid(self) -> covplan.Grid:
        grid = self.scenario.room.grid
        free = grid.free.copy()
        for cell in self._p.blocked:
            free[cell] = False
        return covplan.Grid(free, dx=grid.dx, dy=grid.dy, origin=grid.origin)

    def _plan(self) -> None:
        problem = self.scenario.room.problem
        result = covplan.solve(problem, method="auto", time_limit=self.plan_time_s,
                               seed=self._p.rng)
        self._p.plan = {k: v for k, v in result.to_dict().items() if k != "path"}
        self._p.plan["cells_required"] = int(problem.n_cells)
        log.info("plan: %d waypoints for %d cells (bound %d, %s) in %.3f s", result.cost,
                 problem.n_cells, result.lower_bound, result.status.value, result.runtime_s)
        self._p.visits[problem.start] += 1
        if self.scenario.timing == "survey" and len(result.path) > 1:
            survey = assess.plan_survey(self, result.path)
            self._p.survey = {k: v for k, v in survey.to_dict().items() if k not in "txy"}
            self._p.cruise_mps = float(np.median(survey.piece_speed_mps))
            log.info("survey timed to the detection limit: %.0f s (constant speed: %.0f s)",
                     survey.duration_s, survey.baseline_duration_s)
            xy = np.column_stack([survey.x, survey.y])
            law = assess.survey_timing(self.scenario, 1, self._robot.track_width_m)
            self._add_leg(timed_leg(1, result.path, self._known_grid(), self._pose0(), survey.t,
                                    xy, law))
        else:
            self._add_leg(self._leg(1, result.path, self._pose0()))

    def _leg(self, pass_no: int, cells: NDArray[np.int64], pose: Array) -> Leg:
        law = assess.survey_timing(self.scenario, pass_no, self._robot.track_width_m,
                                   self._p.cruise_mps)
        return make_leg(pass_no, cells, self._known_grid(), pose, law)

    def _add_leg(self, leg: Leg) -> None:
        p = self._p
        legs = self.out_dir / "legs"
        legs.mkdir(exist_ok=True)
        write_atomic(legs / f"{p.legs:03d}.pkl", pickle.dumps(leg))
        self._legs[p.legs] = leg
        p.leg, p.legs, p.move, p.t_move, p.next_cell = p.legs, p.legs + 1, 0, 0.0, 1

    def _current_leg(self) -> Leg:
        return self._leg_file(self._p.leg)

    def _leg_file(self, n: int) -> Leg:
        if n not in self._legs:
            self._legs[n] = pickle.loads((self.out_dir / "legs" / f"{n:03d}.pkl").read_bytes())
        return self._legs[n]

    def _replan(self, leg: Leg, pose: Array) -> None:
        p = self._p
        cell = (int(leg.cells[p.next_cell, 0]), int(leg.cells[p.next_cell, 1]))
        current = (int(leg.cells[p.next_cell - 1, 0]), int(leg.cells[p.next_cell - 1, 1]))
        p.blocked.append(cell)
        problem = covplan.CoverageProblem(self.scenario.room.grid, current, self.scenario.room.goal,
                                          skip_unreachable=True)
        result = covplan.replan(problem, p.visits, current, p.blocked, seed=p.rng)
        p.unreachable = sorted(set(p.unreachable) | set(result.unreachable))
        p.message = f"obstacle on cell {list(cell)}: re-planned {result.cost} waypoints"
        p.replans.append({"t_s": self._robot.time() - p.t_start, "blocked": list(cell),
                          "from": list(current), **{k: v for k, v in result.to_dict().items()
                                                    if k in ("cost", "lower_bound", "runtime_s")}})
        log.info("%s from %s (bound %d, %d cells cut off)", p.message, current,
                 result.lower_bound, len(result.unreachable))
        self._add_leg(self._leg(leg.pass_no, result.path, pose))

    def _second_pass_leg(self) -> Leg | None:
        """The next pass over the cells nearest the undetermined places (None: none left, or
        the passes are used up)."""
        pass_no = self._current_leg().pass_no + 1
        if pass_no > 1 + assess.MAX_EXTRA_PASSES:
            return None
        cells = assess.undetermined_cells(self)
        if not cells:
            return None
        self._p.extra_passes.append([list(c) for c in cells])
        grid = self._known_grid()
        here = self._current_cell()
        # the second pass covers just these cells: everything else counts as visited
        visited = grid.free.copy()
        for cell in cells:
            visited[cell] = False
        # end at the undetermined cell farthest from here: no walk back
        goal = max(cells, key=lambda c: (abs(c[0] - here[0]) + abs(c[1] - here[1]), c))
        problem = covplan.CoverageProblem(grid, here, goal, skip_unreachable=True)
        result = covplan.replan(problem, visited, here, seed=self._p.rng)
        log.info("pass %d over %d undetermined cells: %d waypoints", pass_no, len(cells),
                 result.cost)
        return self._leg(pass_no, result.path, self._source.pose(self._robot))

    def _current_cell(self) -> Cell:
        leg = self._current_leg()
        cell = leg.cells[max(self._p.next_cell - 1, 0)]
        return (int(cell[0]), int(cell[1]))

    # --- driving --------------------------------------------------------------------------------
    def _drive(self) -> None:
        """Drive the current leg (and the legs re-plans put after it) to its end."""
        while self._p.move < len(self._current_leg().moves):
            self._tick()
        self._record(self._source.pose(self._robot))  # the counts since the last interval

    def _tick(self) -> None:
        """One control period: pose, counts, command, wait."""
        if self._abort.is_set():
            raise _Abort
        p, robot = self._p, self._robot
        now = robot.time()
        pose = self._source.pose(robot)
        if now >= p.next_boundary - 1e-9:
            self._record(pose)
        if self._slot(now) > self._state_slot:  # the live state between counting intervals
            self._publish()
        dt, p.t_last = now - p.t_last, now
        odo = robot.read_odometry()
        was_stalled = p.stall.stalled
        stalled = p.stall.update(now, p.command, (odo.left_steps, odo.right_steps))
        if stalled != was_stalled:
            log.warning("wheels %s at t = %.1f s", "stalled (motor board restarted or link down)"
                        if stalled else "turn again", now)
        if self._paused.is_set():
            command = (0.0, 0.0)
        else:
            if not stalled:  # a stalled robot holds its move's clock and is commanded on
                p.t_move += dt
            command = self._command(pose)
        self._send(command)
        robot.sleep(PERIOD_S)
        self._pace()

    def _command(self, pose: Array) -> tuple[float, float]:
        """Wheel speeds for this period; moves on to the next move when one is done."""
        p = self._p
        leg = self._current_leg()
        while p.move < len(leg.moves):
            move = leg.moves[p.move]
            if move.kind == "rotate":
                error = wrap(move.heading - float(pose[2]))
                if abs(error) > TURN_TOL:
                    w = math.copysign(min(TURN_MAX, max(TURN_MIN, TURN_GAIN * abs(error))), error)
                    half = w * self._robot.track_width_m / 2.0
                    return (-half, half)
            elif move.kind == "hold":
                if p.t_move < move.t[-1]:
                    return (0.0, 0.0)
            else:
                if move.route and self._on_route(leg, pose):
                    return (0.0, 0.0)  # re-planned: the next period drives the new leg
                controller = self._controller(move)
                command = controller.command(pose, p.t_move)
                if not controller.finished:
                    return command
            p.move, p.t_move = p.move + 1, 0.0
        return (0.0, 0.0)

    def _controller(self, move: Move) -> KanayamaTracker:
        # the Kanayama tracker depends on its reference and the time only: made anew per move
        # (and after a resume) it commands exactly what the one before would have
        key = (self._p.leg, self._p.move)
        if self._cache[:2] != key:
            controller = KanayamaTracker()
            controller.reset(move.reference())
            self._cache = (*key, controller)
        return self._cache[2]  # type: ignore[no-any-return]

    def _on_route(self, leg: Leg, pose: Array) -> bool:
        """Mark cells reached; re-plan (and return True) if an obstacle blocks the next one."""
        p = self._p
        grid = self.scenario.room.grid
        reach = REACH * min(grid.dx, grid.dy)
        while p.next_cell < len(leg.cells) and \
                math.dist(pose[:2], leg.waypoints[p.next_cell]) < reach:
            p.visits[tuple(leg.cells[p.next_cell])] += 1
            p.next_cell += 1
        if getattr(self._robot, "collided", False):
            p.collisions += 1
            self._robot.collided = False  # type: ignore[attr-defined,union-attr]
        forward_range = getattr(self._robot, "forward_range", None)
        if forward_range is None or p.next_cell >= len(leg.cells):
            return False
        distance = forward_range()
        heading = np.array([math.cos(pose[2]), math.sin(pose[2])])
        step = float(np.abs(heading) @ (grid.dx, grid.dy))  # the spacing the robot drives along
        if distance > DETECT * step:
            return False
        hit = pose[:2] + (distance + 0.05 * step) * heading
        cell = np.rint((hit - grid.origin) / (grid.dx, grid.dy))[::-1]
        if not np.array_equal(cell, leg.cells[p.next_cell]):
            return False  # something beside the route (a known obstacle, a wall)
        self._send((0.0, 0.0))
        self._replan(leg, pose)
        return True

    def _send(self, command: tuple[float, float]) -> None:
        with self._robot_lock:
            if self._estop.is_set():
                command = (0.0, 0.0)
            self._robot.set_wheel_speeds(*command)
        self._p.command = command

    def _robot_stop(self) -> None:
        robot = getattr(self, "_robot", None)
        if robot is not None:
            with self._robot_lock:
                robot.stop()
            self._p.command = (0.0, 0.0)  # what the live state reports as v and w

    def _pace(self) -> None:
        if isinstance(self._robot, hwio.HardwareRobot):
            return
        if self.speedup is None:
            if self._paused.is_set():  # a paused simulation waits in real time, not flat out
                time.sleep(PERIOD_S)
            return
        ahead = (self._robot.time() - self._sim0) / self.speedup - (time.perf_counter()
                                                                    - self._wall0)
        if ahead > 0:
            time.sleep(ahead)

    # --- counting -------------------------------------------------------------------------------
    def _record(self, pose: Array, final: bool = False) -> None:
        """Close the counting interval at the robot's time: a row on disk, then a checkpoint."""
        p, robot = self._p, self._robot
        interval = self.scenario.interval_s
        while p.next_boundary <= robot.time() + 1e-9:
            p.next_boundary += interval
        robot.read_ranges()  # the EKF fuses the fixes; the anchor ranges are let go
        reading = robot.read_geiger()
        if reading is None:
            return  # no reading: the interval goes on until the next one
        xy = (float(pose[0]), float(pose[1]))
        if p.meas_t is not None and reading.counts < p.meas_counts:
            log.warning("counter went back from %d to %d counts (restarted?): interval dropped",
                        p.meas_counts, reading.counts)
        elif p.meas_t is not None and reading.t_s > p.meas_t:
            row: Row = (p.meas_t, reading.t_s, *p.meas_xy, *xy, reading.counts - p.meas_counts)
            self._store(row)
        elif p.meas_t is not None:
            return
        p.meas_t, p.meas_xy, p.meas_counts = reading.t_s, xy, reading.counts
        true_pose = getattr(robot, "true_pose", None)
        if true_pose is not None:
            p.truth.append((float(true_pose[0]), float(true_pose[1])))
        p.driven.append(xy)
        if not final:
            self._checkpoint()
        self._publish()

    def _store(self, row: Row) -> None:
        p = self._p
        self._log.append(row)
        if self._db is not None:
            self._db.add_measurement(self.id, p.rows, row)
        p.rows += 1
        seconds, counts = row[1] - row[0], row[6]
        fault = None if p.silence is None or p.fault is not None else p.silence.add(seconds, counts)
        if fault is not None:
            p.fault = p.message = fault
            log.error("mission %s: %s; aborting", self.id, fault)
            self._abort.set()
        p.counts += counts
        p.rate_cps = counts / seconds
        det = self.scenario.detector
        expected = det["cps_per_usv_h"] * det["background_usv_h"] * seconds
        p.alarm = assess.far_above(counts, expected)
        grid = self.scenario.room.grid
        if p.map_counts is None or p.map_seconds is None:
            p.map_counts, p.map_seconds = np.zeros(grid.shape), np.zeros(grid.shape)
        mid = np.array([(row[2] + row[4]) / 2, (row[3] + row[5]) / 2])
        rc = np.rint((mid - grid.origin) / (grid.dx, grid.dy))[::-1].astype(int)
        rc = np.clip(rc, 0, np.array(grid.shape) - 1)
        p.map_counts[rc[0], rc[1]] += counts
        p.map_seconds[rc[0], rc[1]] += seconds

    # --- live state -----------------------------------------------------------------------------
    def _set_message(self, message: str) -> None:
        self._p.message = message
        self._publish()

    def _publish(self) -> None:
        if getattr(self, "_robot", None) is None:
            return
        snapshot = self._make_snapshot()
        self._state_slot = self._slot(self._robot.time())
        with self._state_lock:
            self._snapshot = snapshot
        if self.on_state is not None:
            self.on_state(snapshot)

    def _slot(self, t: float) -> int:
        # one state per slot of state_period_s on the robot's clock: the control period does
        # not divide it, and a time-since-last rule would drift to the next tick each time
        return math.floor(t / self.state_period_s + 1e-9)

    def _make_snapshot(self) -> MissionState:
        p, grid = self._p, self.scenario.room.grid
        ekf = getattr(self._source, "ekf", None)
        pose = self._source.ekf.x[:3] if ekf is not None else np.zeros(3)
        cov = ekf.P[:2, :2] if ekf is not None else np.zeros((2, 2))
        left, right = p.command
        route = self._current_leg().waypoints.tolist() if p.leg >= 0 else []
        values: list[list[float | None]] | None = None
        if p.map_counts is not None and p.map_seconds is not None:
            with np.errstate(invalid="ignore", divide="ignore"):
                dose = p.map_counts / p.map_seconds / self.scenario.detector["cps_per_usv_h"]
            values = [[None if not np.isfinite(v) else float(v) for v in row] for row in dose]
        return MissionState(
            id=self.id, phase=p.phase, paused=self._paused.is_set(),
            t_s=float(self._robot.time() - p.t_start),
            pose={"x": float(pose[0]), "y": float(pose[1]), "theta": float(pose[2])},
            cov=cov.tolist(), v=(left + right) / 2,
            w=(right - left) / self._robot.track_width_m, route=route,
            driven=[list(xy) for xy in p.driven], cells_required=self.cells_required,
            cells_covered=self.cells_covered, blocked=[list(c) for c in p.blocked],
            counts=p.counts, count_rate_cps=p.rate_cps,
            dose_map={"origin": list(grid.origin), "dx": grid.dx, "dy": grid.dy,
                      "values": values},
            alarm=p.alarm, verdict=(self.report or {}).get("verdict", {}).get("status"),
            message=p.message)

    @property
    def cells_required(self) -> int:
        """Free cells reachable from the start on the known map."""
        return int(self.scenario.room.problem.n_cells)

    @property
    def cells_covered(self) -> int:
        """Required cells the robot has reached."""
        return int(np.count_nonzero((self._p.visits > 0) & self.scenario.room.problem.cover_mask))


def run_scan(scenario: Scenario | str | Path | dict[str, Any] | None = None,
             out_dir: str | Path | None = None, *, resume: str | Path | None = None,
             db: SurveyDB | str | Path | None | bool = None, seed: Seed = None,
             speedup: float | None = None,
             on_state: Callable[[MissionState], None] | None = None,
             robot_factory: RobotFactory | None = None) -> dict[str, Any]:
    """Scan a room end to end and return the report: the one-call front door.

    ``resume`` continues the mission kept in that folder (``scenario``, ``out_dir`` and ``seed``
    then come from it); the other arguments are those of :class:`Mission`.

    Examples
    --------
    >>> import tempfile
    >>> report = run_scan({"room": {"width_m": 2.0, "height_m": 2.0, "cell_m": 0.5},
    ...                    "sources": [{"x": 1.2, "y": 0.8, "strength": 0.3}], "trigger": 0.15,
    ...                    "speed_mps": 0.2, "timing": "constant"}, tempfile.mkdtemp(),
    ...                   db=False, seed=0)
    >>> report["verdict"]["status"], [round(s["x"], 1) for s in report["sources"]]
    ('contaminated', [1.2])
    >>> run_scan({"room": {"width_m": 1.5, "cell_m": 0.5}, "trigger": 0.15}, db=False)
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
