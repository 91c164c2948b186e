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
import uuid
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from covplan.types import Seed
from radscan.assess import ScanReport
from radscan.core import Phase
from radscan.db import SurveyStore
from radscan.errors import MissionError, ScenarioError
from radscan.live import MissionState, Publisher
from radscan.records import MissionFolder
from radscan.robots import RobotFactory, sim_robot
from radscan.runner import Aborted, Controls, MissionRun, RunConfig
from radscan.scenario import Scenario, load_scenario

log = logging.getLogger(__name__)

__all__ = ["Mission", "MissionState", "Phase", "run_scan"]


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
    >>> m = Mission({"room": {"width_m": 2.0, "height_m": 1.5, "cell_m": 0.5},
    ...              "trigger": 0.15, "speed_mps": 0.2, "second_pass": False},
    ...             out_dir=tempfile.mkdtemp(), seed=1)
    >>> m.phase.value, m.cells_required, m.cells_covered
    ('plan', 6, 0)
    >>> report = m.run()
    >>> m.phase.value, report.coverage["cells_visited"], report.status
    ('done', 6, 'clean')
    >>> report.duration_s > report.data["survey"]["duration_s"]  # timed to the detection limit
    True
    """

    def __init__(self, scenario: Scenario | str | Path | dict[str, Any] | None = None,
                 out_dir: str | Path | None = None, *, db: SurveyStore | None = None,
                 seed: Seed = None, speedup: float | None = None,
                 on_state: Callable[[MissionState], None] | None = None,
                 robot_factory: RobotFactory | None = None, plan_time_s: float = 60.0,
                 state_period_s: float | None = None) -> None:
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        if "rooms" in self.scenario.data:  # one verdict over the whole map would hide the rooms'
            raise ScenarioError("the scenario lists rooms: survey it as a department "
                                "(radscan.department.run_department; radscan scan does)")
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
        self._controls = Controls(threading.Event(), threading.Event(), threading.Event())
        self._publisher = Publisher(self.state_period_s, on_state)
        self._db = db
        self._factory = robot_factory if robot_factory is not None else sim_robot
        self._started = False
        self._run = self._new_run(fresh=True)

    def _new_run(self, fresh: bool) -> MissionRun:
        config = RunConfig(self.id, self.seed, fresh, self.plan_time_s, self.state_period_s,
                           self.speedup, self._factory, self._db)
        return MissionRun(self.scenario, self.folder, config, self._controls, self._publisher)

    # --- public control -----------------------------------------------------------------------
    @classmethod
    def resume_from(cls, out_dir: str | Path, *, db: SurveyStore | None = None,
                    speedup: float | None = None,
                    on_state: Callable[[MissionState], None] | None = None,
                    robot_factory: RobotFactory | None = None,
                    measured: Callable[[Scenario], Scenario] | None = None) -> Mission:
        """The mission kept in ``out_dir``, ready to :meth:`run` on from its last checkpoint.

        ``measured`` gives the folder's scenario as the robot measures it (a real robot's: with
        its configured tube, :meth:`radscan.robotcli.RealScan.measured`); default as it is.

        Raises
        ------
        ResumeError
            ``out_dir`` holds no mission, or one that ended (aborted or failed ones are kept
            as they are), or one without a checkpoint.
        """
        data, info = MissionFolder(Path(out_dir)).check_resumable()
        scenario = load_scenario(data) if measured is None else measured(load_scenario(data))
        mission = cls(scenario, out_dir, db=db, seed=info["seed"], speedup=speedup,
                      on_state=on_state, robot_factory=robot_factory,
                      plan_time_s=info["plan_time_s"], state_period_s=info["state_period_s"])
        mission.id = info["id"]
        mission._run = mission._new_run(fresh=False)
        return mission

    @property
    def phase(self) -> Phase:
        """The current phase."""
        return self._run.p.phase

    def pause(self) -> None:
        """Stop the wheels and hold the plan's clock until :meth:`resume` (counting goes on)."""
        self._controls.paused.set()
        self._run.set_message("paused")

    def resume(self) -> None:
        """Drive on after :meth:`pause`."""
        self._controls.paused.clear()
        self._run.set_message("resumed")

    def abort(self) -> None:
        """End the mission: the robot stops, the measurements and a partial report are kept."""
        self._controls.abort.set()

    def emergency_stop(self) -> None:
        """Wheels to zero now (from any thread), then abort; no further command moves them."""
        self._controls.estop.set()
        self._controls.abort.set()
        self._run.stop_robot()

    def add_observer(self, observer: Callable[[MissionState], None]) -> None:
        """Call ``observer`` with every later :class:`MissionState`, as ``on_state`` is called
        (a log such as :class:`radscan.mcaplog.McapLog`)."""
        self._publisher.add_observer(observer)

    def state(self) -> MissionState | None:
        """The latest snapshot (None before the mission started)."""
        return self._publisher.latest()

    @property
    def cells_required(self) -> int:
        """Free cells reachable from the start on the known map."""
        return self._run.cells_required

    @property
    def cells_covered(self) -> int:
        """Required cells the robot has reached."""
        return self._run.cells_covered

    @property
    def report(self) -> ScanReport | None:
        """The report once the mission ended (None before)."""
        return self._run.report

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
        run = self._run
        with self.folder.run_log():
            run.open()
            try:
                while not run.p.phase.terminal:
                    run.step()
            except Aborted:
                run.stop_robot()
                run.finish(Phase.ABORTED)
            except BaseException as exc:
                run.stop_robot()
                run.p.message = f"failed: {type(exc).__name__}: {exc}"
                log.exception("mission %s failed", self.id)
                run.transition(Phase.FAILED)
                raise
            finally:
                if run.log_file is not None:
                    run.log_file.close()
        if self.report is None:
            raise MissionError(f"mission {self.id} ended {self.phase.value} without a report")
        return self.report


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
