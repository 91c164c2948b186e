"""A department in one mission: every room of a map surveyed to its own verdict.

A scenario with a map room may list the department's rooms (``"rooms"``: a list, or the map's
room file, a JSON file of that list beside the map, ``"rooms": "department-rooms.json"``)::

    "rooms": [{"name": "uptake 1", "polygon": [[3.65, 2.0], [7.0, 2.0], [7.0, 5.85],
                                               [3.65, 5.85]], "trigger": 0.15}, ...]

(map coordinates, metres; ``trigger`` optional, the scenario's by default). :func:`load_department`
checks them: a polygon with a corner outside the map, two rooms that overlap, a room without a free
waypoint or one the robot cannot reach from the start is a :class:`radscan.ScenarioError`.

:func:`plan_department` chooses the order of the rooms (all orders tried up to
:data:`EXACT_ORDER_ROOMS` rooms, else nearest first) and the drives between them: the shortest
walk through the doors on the map's waypoint grid (covplan's breadth-first search), entering and
leaving each room by the same door cell. Each room is then surveyed by an ordinary
:class:`radscan.Mission` on the map with every waypoint outside the room blocked and the room's
bounding box as the floor its verdict speaks for, its own trigger and its own folder
(``rooms/NN-name``, its own record in the survey database), so the measurements of a room's
survey are that room's. The drives between rooms lie in the corridor and count towards no room's
verdict: they are timed (the thesis spline at the scenario's speed, :func:`radscan.motion.make_leg`)
but not driven by the simulated robot, which stands at the room's door when its survey starts. A
contaminated room raises the alarm at once (logged, and in the department's ``alarms``) and the
mission goes on to the next room.

The department's ``report.json`` holds ``rooms`` (each with its ``verdict``, ``sources``,
``coverage`` and robot time) and the department's overall ``verdict``: contaminated when any room
is, else undetermined when any room is, else clean; ``report.html`` opens with the summary table
and has one section per room, each linking its room's full report.
"""

from __future__ import annotations

import copy
import dataclasses
import html
import itertools
import json
import logging
import re
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

import covplan
from covplan.graph import GridGraph, bfs
from covplan.types import Cell, Seed
from radscan.assess import ScanReport
from radscan.db import SurveyStore
from radscan.errors import OutDirError, ResumeError, ScenarioError
from radscan.files import read_json, write_atomic, write_json
from radscan.live import MissionState
from radscan.motion import TimeLaw, make_leg
from radscan.records import utc_now
from radscan.scenario import Scenario, load_scenario

log = logging.getLogger(__name__)

__all__ = ["Department", "DepartmentPlan", "DepartmentRoom", "is_department", "load_department",
           "plan_department", "run_department"]

#: Up to this many rooms every order is tried; beyond, nearest room first.
EXACT_ORDER_ROOMS = 7
#: Raster step of the overlap check, m (the shipped maps' resolution).
OVERLAP_STEP_M = 0.05
#: The simulated robot of a room's survey meets the map's obstacles this many waypoints around
#: the room (see _RoomRobot).
NEAR_ROOM_CELLS = 2
#: Track width the drives between rooms are timed for: the thesis robot's, m.
TRACK_WIDTH_M = 0.255
#: The department mission's own record in its folder, beside ``department.json`` (the scenario):
#: its seed, when it started and the alarms raised so far (what a resume needs of it).
MISSION_FILE = "department-mission.json"
_ROOM_KEYS = {"name", "polygon", "trigger"}


@dataclass(frozen=True)
class DepartmentRoom:
    """One room of a department: its name, floor polygon (m), trigger, the map's waypoints
    inside it (a mask of the map's grid), its door cells (room cells next to free cells outside
    it) and its bounding box (xmin, xmax, ymin, ymax)."""

    name: str
    polygon: tuple[tuple[float, float], ...]
    trigger: float
    cells: NDArray[np.bool_]
    doors: tuple[Cell, ...]
    bounds: tuple[float, float, float, float]


@dataclass(frozen=True)
class Department:
    """A checked department scenario: the whole map's :class:`radscan.scenario.Scenario` (start,
    detector, truth), its rooms, and the scenario as JSON (``rooms`` a list)."""

    scenario: Scenario
    rooms: tuple[DepartmentRoom, ...]
    data: dict[str, Any]


@dataclass(frozen=True)
class DepartmentPlan:
    """The rooms' order (indices into :attr:`Department.rooms`), the door cell each is entered
    and left by, the walk (cells) from the robot's place to each door, each walk's timed length,
    and the planning time (s)."""

    order: tuple[int, ...]
    doors: tuple[Cell, ...]
    transits: tuple[NDArray[np.int64], ...]
    transit_s: tuple[float, ...]
    transit_m: tuple[float, ...]
    runtime_s: float = 0.0


def is_department(scenario: str | Path | dict[str, Any] | None) -> bool:
    """Whether ``scenario`` (what :func:`radscan.load_scenario` takes) lists rooms.

    Examples
    --------
    >>> is_department("department"), is_department("thesis-room")
    (True, False)
    """
    return "rooms" in _data(scenario)[0]


def load_department(scenario: str | Path | dict[str, Any] | None) -> Department:
    """Load and check a department scenario (see the module's summary).

    Raises
    ------
    ScenarioError
        The scenario breaks a rule of :func:`radscan.load_scenario`, or a room's: no map, a
        polygon with fewer than 3 corners or a corner outside the map, overlapping rooms, a room
        without a free waypoint or none the robot reaches from the start.

    Examples
    --------
    >>> d = load_department("department")
    >>> [r.name for r in d.rooms]
    ['injection room', 'uptake 1', 'uptake 2', 'hot lab']
    >>> bad = copy.deepcopy(d.data)
    >>> bad["rooms"][1]["polygon"][0] = [1.0, 3.0]
    >>> try:
    ...     load_department(bad)
    ... except ScenarioError as exc:
    ...     print(exc)
    rooms[0] 'injection room' and rooms[1] 'uptake 1' overlap (at x = 3.28, y = 2.62 m)
    """
    data, base = _data(scenario)
    if "rooms" not in data:
        raise ScenarioError("a department scenario must have a field 'rooms'")
    if not isinstance(data.get("room"), dict) or "map" not in data["room"]:
        raise ScenarioError("rooms need a map room (room.map): a department's rooms are drawn "
                            "on its map")
    s = load_scenario(_resolved(data, base))
    data["room"]["map"] = s.data["room"]["map"]
    if isinstance(data["rooms"], str):  # the map's room file, beside the map
        data["rooms"] = _rooms_file(data["rooms"], Path(data["room"]["map"]).parent)
    grid = s.room.grid
    rooms_in = data["rooms"]
    if not isinstance(rooms_in, list) or not rooms_in:
        raise ScenarioError(f"rooms must be a non-empty list of rooms, got {rooms_in!r}")
    rooms = [_room(r, f"rooms[{i}]", s) for i, r in enumerate(rooms_in)]
    names = [r.name for r in rooms]
    for name in names:
        if names.count(name) > 1:
            raise ScenarioError(f"rooms: each room needs its own name, {name!r} is given twice")
    _check_overlap(rooms)
    reach = GridGraph.from_mask(grid.free).bfs_distances(_index(grid, s.room.start))
    index = GridGraph.from_mask(grid.free).index
    for i, r in enumerate(rooms):
        if not (reach[index[r.cells]] >= 0).any():
            raise ScenarioError(f"rooms[{i}] {r.name!r}: no waypoint of it is reached from the "
                                f"start {list(s.room.start)} (a closed door?)")
    return Department(s, tuple(rooms), data)


def plan_department(dept: Department) -> DepartmentPlan:
    """The rooms' order and the walks between them (see the module's summary).

    Examples
    --------
    >>> plan = plan_department(load_department("department"))
    >>> plan.order, [len(t) for t in plan.transits]
    ((0, 1, 2, 3), [6, 12, 12, 12])
    """
    started = time.perf_counter()
    s = dept.scenario
    grid = s.room.grid
    graph = GridGraph.from_mask(grid.free)
    here = s.room.start
    distances: dict[Cell, NDArray[np.int64]] = {}

    def dist(a: Cell, b: Cell) -> int:
        if a not in distances:
            distances[a] = graph.bfs_distances(int(graph.index[a]))
        d = int(distances[a][graph.index[b]])
        return d if d >= 0 else 10**9

    def entry(at: Cell, room: DepartmentRoom) -> Cell:
        return min(room.doors, key=lambda door: (dist(at, door), door))

    def cost(order: tuple[int, ...]) -> int:
        total, at = 0, here
        for k in order:
            door = entry(at, dept.rooms[k])
            total, at = total + dist(at, door), door
        return total

    n = len(dept.rooms)
    if n <= EXACT_ORDER_ROOMS:
        order = min(itertools.permutations(range(n)), key=lambda o: (cost(o), o))
    else:
        left, at, greedy = set(range(n)), here, []
        while left:
            k = min(left, key=lambda j: (dist(at, entry(at, dept.rooms[j])), j))
            greedy.append(k)
            at = entry(at, dept.rooms[k])
            left.remove(k)
        order = tuple(greedy)
    doors, transits, seconds, metres = [], [], [], []
    at = here
    law = TimeLaw(s.speed_mps, TRACK_WIDTH_M)
    for k in order:
        door = entry(at, dept.rooms[k])
        walk = _walk(graph, at, door)
        x, y = grid.to_world([at])[0]
        leg = make_leg(0, walk, grid, np.array([x, y, 0.0]), law)
        doors.append(door)
        transits.append(walk)
        seconds.append(leg.duration_s if len(walk) > 1 else 0.0)
        xy = grid.to_world(walk)
        metres.append(float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(walk) > 1 else 0.0)
        at = door
    return DepartmentPlan(tuple(order), tuple(doors), tuple(transits), tuple(seconds),
                          tuple(metres), time.perf_counter() - started)


def room_data(dept: Department, k: int, door: Cell) -> dict[str, Any]:
    """The scenario (as JSON) of room ``k``'s survey entered by ``door``: the map with every
    waypoint outside the room blocked, the room's bounding box as its floor, its own trigger."""
    room = dept.rooms[k]
    grid = dept.scenario.room.grid
    data = {key: copy.deepcopy(v) for key, v in dept.data.items() if key != "rooms"}
    base = data["room"]
    hidden = [c for c in base.get("hidden", []) if room.cells[tuple(c)] and tuple(c) != door]
    data["name"] = f"{data.get('name', 'department')}: {room.name}"
    data["trigger"] = room.trigger
    data["room"] = {"map": base["map"], "cell_m": base["cell_m"],
                    **({"robot_radius_m": base["robot_radius_m"]}
                       if "robot_radius_m" in base else {}),
                    "blocked": [[int(r), int(c)] for r, c in
                                np.argwhere(grid.free & ~room.cells)],
                    "hidden": hidden, "start": list(door), "goal": list(door),
                    "bounds": list(room.bounds)}
    return data


class DepartmentMission:
    """Every room of a department, one after the other: build it, then :meth:`run` it.

    Parameters are those of :class:`radscan.Mission`, and ``on_alarm``, called with the alarm
    (``room``, ``at``, ``sources``) as soon as a room's survey ends contaminated. Each room's
    survey gets the seed ``seed + k`` (k its place in the order) and the folder
    ``out_dir/rooms/NN-name``.

    Examples
    --------
    >>> import tempfile
    >>> d = load_department("department")
    >>> m = DepartmentMission(d, tempfile.mkdtemp(), seed=0)
    >>> [d.rooms[k].name for k in m.plan.order][:2]
    ['injection room', 'uptake 1']
    """

    def __init__(self, department: Department | str | Path | dict[str, Any] | None,
                 out_dir: str | Path, *, db: SurveyStore | None = None, seed: Seed = None,
                 speedup: float | None = None,
                 on_state: Callable[[MissionState], None] | None = None,
                 on_alarm: Callable[[dict[str, Any]], None] | None = None,
                 state_period_s: float | None = None) -> None:
        self.department = (department if isinstance(department, Department)
                           else load_department(department))
        if isinstance(seed, np.random.Generator):
            seed = int(seed.integers(2**62))
        self.seed = secrets.randbits(62) if seed is None else int(seed)
        self.out_dir = Path(out_dir)
        if (self.out_dir / "report.json").exists():
            raise OutDirError(f"out_dir {str(self.out_dir)!r} holds an earlier survey "
                              f"(report.json): records are never overwritten")
        self.plan = plan_department(self.department)
        self._db, self._speedup, self._on_state = db, speedup, on_state
        self._on_alarm = on_alarm
        self._state_period_s = state_period_s
        self._abort = threading.Event()
        self._current: Any = None
        self._status: dict[str, str] = {}
        self.alarms: list[dict[str, Any]] = []
        self._observers: list[Callable[[MissionState], None]] = []
        self._started_at: str | None = None  # set by resume_from: the run goes on

    @classmethod
    def resume_from(cls, out_dir: str | Path, **kwargs: Any) -> DepartmentMission:
        """The department mission kept in ``out_dir`` (killed before its report), ready to
        :meth:`run` on: the rooms surveyed keep their reports, the room it was in goes on from
        its last checkpoint (:meth:`radscan.Mission.resume_from`), the rooms after it are
        surveyed as planned. ``kwargs`` are the constructor's but the seed (the folder's).

        Raises
        ------
        ResumeError
            ``out_dir`` holds no department mission, or one that ended (its report written).
        """
        path = Path(out_dir)
        where = f"--resume {str(path)!r}"
        if not (path / MISSION_FILE).is_file() or not (path / "department.json").is_file():
            raise ResumeError(f"{where}: no {MISSION_FILE}, no department mission to resume")
        if (path / "report.json").is_file():
            raise ResumeError(f"{where}: the department scan ended (report.json is written)")
        kept = read_json(path / MISSION_FILE)
        mission = cls(read_json(path / "department.json"), path, seed=kept["seed"], **kwargs)
        mission._started_at = kept["started_at"]
        mission.alarms = list(kept["alarms"])
        return mission

    def add_observer(self, observer: Callable[[MissionState], None]) -> None:
        """Call ``observer`` with every later state of each room's survey, as
        :meth:`radscan.Mission.add_observer` does, its ``t_s`` the department's robot time (the
        rooms surveyed before and the drives between rooms counted): a log such as
        :class:`radscan.mcaplog.McapLog` of the whole department."""
        self._observers.append(observer)

    @property
    def scenario(self) -> Scenario:
        """The whole map's scenario (what an operator's page draws)."""
        return self.department.scenario

    @property
    def id(self) -> str:
        """The department mission's id: its seed and its folder's name."""
        return f"department-{self.out_dir.name}"

    def abort(self) -> None:
        """Abort the room being surveyed (its partial report kept) and survey no further."""
        self._abort.set()
        if self._current is not None:
            self._current.abort()

    def emergency_stop(self) -> None:
        """Wheels to zero now (the room being surveyed), then abort; no further room."""
        self._abort.set()
        if self._current is not None:
            self._current.emergency_stop()

    def pause(self) -> None:
        """Pause the room being surveyed (:meth:`radscan.Mission.pause`)."""
        if self._current is not None:
            self._current.pause()

    def resume(self) -> None:
        """Drive on after :meth:`pause`."""
        if self._current is not None:
            self._current.resume()

    def rooms_status(self) -> list[dict[str, str]]:
        """Each room in the planned order with its status: ``"waiting"``, ``"surveying"`` or
        its verdict (``"not surveyed"`` after an abort), for an operator's display.

        Examples
        --------
        >>> import tempfile
        >>> m = DepartmentMission("department", tempfile.mkdtemp(), seed=0)
        >>> m.rooms_status()[0]
        {'name': 'injection room', 'status': 'waiting'}
        """
        return [{"name": self.department.rooms[k].name,
                 "status": self._status.get(self.department.rooms[k].name, "waiting")}
                for k in self.plan.order]

    def run(self) -> ScanReport:
        """Survey every room in the planned order; write and return the department's report."""
        d = self.department
        if self._started_at is None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            write_json(self.out_dir / "department.json", d.data)
            self._started_at = utc_now()
            self._keep()
        started_at = self._started_at
        results: list[dict[str, Any]] = []
        room_reports: dict[str, dict[str, Any]] = {}
        elapsed_s = 0.0  # the department's robot time when the room's survey begins
        for n, (k, door) in enumerate(zip(self.plan.order, self.plan.doors, strict=True), 1):
            room = d.rooms[k]
            folder = self.out_dir / "rooms" / f"{n:02d}-{_slug(room.name)}"
            entry = {"name": room.name, "order": n, "folder": str(folder.relative_to(self.out_dir)),
                     "trigger": room.trigger, "door": list(door),
                     "transit_in": {"cells": self.plan.transits[n - 1].tolist(),
                                    "xy": d.scenario.room.grid.to_world(
                                        self.plan.transits[n - 1]).round(3).tolist(),
                                    "duration_s": self.plan.transit_s[n - 1],
                                    "length_m": self.plan.transit_m[n - 1]},
                     "bounds": list(room.bounds), "polygon": [list(p) for p in room.polygon]}
            if self._abort.is_set():
                entry.update(outcome="not surveyed", duration_s=0.0, sources=[], coverage={},
                             verdict={"status": "undetermined",
                                      "reason": "not surveyed: the department scan was aborted"})
                results.append(entry)
                self._status[room.name] = "not surveyed"
                continue
            elapsed_s += self.plan.transit_s[n - 1]
            report = _surveyed(folder)
            if report is None:
                log.info("department: room %d of %d, %s, entered by door cell %s after %.0f s "
                         "of corridor", n, len(d.rooms), room.name, list(door),
                         self.plan.transit_s[n - 1])
                self._current = self._room_mission(k, n, door, folder)
                for observer in self._observers:
                    self._current.add_observer(_shifted(observer, elapsed_s))
                if self._abort.is_set():
                    self._current.abort()
                self._status[room.name] = "surveying"
                report = self._current.run()
                last = self._current.state()
                self._status[room.name] = report.status
                if self._on_state is not None and last is not None:  # the room's verdict, live
                    self._on_state(last)
            else:
                log.info("department: room %d of %d, %s, surveyed before the resume: %s", n,
                         len(d.rooms), room.name, report.status)
                self._status[room.name] = report.status
            elapsed_s += report.duration_s
            entry.update(mission_id=report.data["mission_id"], outcome=report.outcome,
                         duration_s=report.duration_s, verdict=report.verdict,
                         sources=report.sources, coverage=report.coverage,
                         external_field=report.data.get("external_field", []),
                         plan_wall_s=report.data.get("timing_s", {}).get("plan"))
            room_reports[room.name] = report.data
            if report.status == "contaminated" and all(a["room"] != room.name
                                                         for a in self.alarms):
                alarm = {"room": room.name, "at": utc_now(), "sources": report.sources}
                self.alarms.append(alarm)
                self._keep()
                log.error("ALARM: %s is contaminated (%d source(s), strongest %.3f uSv/h at 1 "
                          "m); the survey goes on to the next room", room.name,
                          len(report.sources), max(s["strength"] for s in report.sources))
                if self._on_alarm is not None:
                    self._on_alarm(alarm)
            results.append(entry)
        data = self._report(results, started_at)
        page = render_department_html(data, room_reports)
        write_atomic(self.out_dir / "report.html", page.encode())
        write_json(self.out_dir / "report.json", data)
        return ScanReport.from_dict(data, self.out_dir)

    def _keep(self) -> None:
        """Write down what a resume needs of the department mission (:data:`MISSION_FILE`)."""
        write_json(self.out_dir / MISSION_FILE, {"seed": self.seed,
                                                 "started_at": self._started_at,
                                                 "alarms": self.alarms})

    def _room_mission(self, k: int, n: int, door: Cell, folder: Path) -> Any:
        """Room ``k``'s survey (``n``-th in the order): a new mission, or the one kept in
        ``folder`` when a resume finds it there unfinished."""
        from radscan.mission import Mission

        room = self.department.rooms[k]
        common: dict[str, Any] = dict(db=self._db, speedup=self._speedup,
                                      on_state=self._on_state,
                                      robot_factory=_RoomRobot(room.cells))
        if (folder / "mission.json").is_file():
            log.info("department: %s goes on from its checkpoint", room.name)
            return Mission.resume_from(folder, **common)
        return Mission(room_data(self.department, k, door), folder, seed=self.seed + n,
                       state_period_s=self._state_period_s, **common)

    def _report(self, rooms: list[dict[str, Any]], started_at: str) -> dict[str, Any]:
        d = self.department
        statuses = [r["verdict"]["status"] for r in rooms]
        if "contaminated" in statuses:
            status, reason = "contaminated", "contaminated: " + ", ".join(
                r["name"] for r in rooms if r["verdict"]["status"] == "contaminated")
        elif "undetermined" in statuses:
            status, reason = "undetermined", "undetermined: " + ", ".join(
                r["name"] for r in rooms if r["verdict"]["status"] == "undetermined")
        else:
            status, reason = "clean", "every room clean"
        outcomes = {r["outcome"] for r in rooms}
        survey_s = sum(r["duration_s"] for r in rooms)
        transit_s = sum(r["transit_in"]["duration_s"] for r in rooms)
        simulated = True  # the department runs the simulated robot only (see the summary)
        return {
            "title": "SIMULATED department clearance survey" if simulated
            else "Department clearance survey",
            "kind": "department", "simulated": simulated, "department": d.scenario.name,
            "room": {"name": d.scenario.name, "map": d.data["room"]["map"],
                     "bounds": list(d.scenario.room.bounds)},
            "outcome": "done" if outcomes == {"done"} else "aborted", "seed": self.seed,
            "mission_id": "department-" + "-".join(r.get("mission_id", "none")[:4] for r in rooms),
            "started_at": started_at, "finished_at": utc_now(),
            "verdict": {"status": status, "reason": reason},
            "trigger": d.scenario.trigger,
            "sources": [{**s, "room": r["name"]} for r in rooms for s in r["sources"]],
            "coverage": {key: sum(r["coverage"].get(key, 0) for r in rooms)
                         for key in ("cells_required", "cells_visited")},
            "duration_s": survey_s + transit_s,
            "survey_s": survey_s, "transit_s": transit_s,
            "plan": {"order": [d.rooms[k].name for k in self.plan.order],
                     "runtime_s": self.plan.runtime_s,
                     "transit_m": sum(self.plan.transit_m)},
            "alarms": self.alarms, "rooms": rooms,
        }


def _surveyed(folder: Path) -> ScanReport | None:
    """The report of a room surveyed before a resume (None: not surveyed to its end)."""
    path = folder / "report.json"
    return ScanReport.from_dict(read_json(path), folder) if path.is_file() else None


def _shifted(observer: Callable[[MissionState], None],
             offset_s: float) -> Callable[[MissionState], None]:
    """``observer`` handed each state with ``offset_s`` added to its robot time."""
    def shifted(state: MissionState) -> None:
        observer(dataclasses.replace(state, t_s=state.t_s + offset_s))

    return shifted


class _RoomRobot:
    """The simulated robot of one room's survey (:func:`radscan.robots.sim_robot`) with the
    obstacles of the map's blocked waypoints within :data:`NEAR_ROOM_CELLS` of the room only:
    the survey's plan keeps the robot on the room's waypoints, so the walls and rooms beyond
    cannot touch it, and the simulated range sensor tests every obstacle every control period
    (with the whole map's ~400 blocked waypoints that was 3/4 of a room's drive time)."""

    def __init__(self, cells: NDArray[np.bool_]) -> None:
        size = 2 * NEAR_ROOM_CELLS + 1
        self.near = ndimage.binary_dilation(cells, structure=np.ones((size, size), dtype=bool))

    def __call__(self, scenario: Scenario, pose0: NDArray[np.float64],
                 rng: np.random.Generator) -> Any:
        from radscan.robots import sim_robot

        grid = scenario.room.grid
        seen = covplan.Grid(grid.free | ~self.near, dx=grid.dx, dy=grid.dy, origin=grid.origin)
        return sim_robot(dataclasses.replace(
            scenario, room=dataclasses.replace(scenario.room, grid=seen)), pose0, rng)


def web_mission(data: dict[str, Any], out_dir: Path, on_state: Callable[[Any], None],
                **kwargs: Any) -> DepartmentMission:
    """The department mission an operator's web page runs (``radscan serve``): each live state
    of the room being surveyed (:class:`radscan.live.MissionState`'s fields) with ``rooms``,
    every room's status (:meth:`DepartmentMission.rooms_status`)."""
    holder: list[DepartmentMission] = []

    def with_rooms(snapshot: Any) -> None:
        fields = {f.name: getattr(snapshot, f.name) for f in dataclasses.fields(snapshot)}
        on_state({**fields, "rooms": holder[0].rooms_status() if holder else []})

    mission = DepartmentMission(data, out_dir, on_state=with_rooms, **kwargs)
    holder.append(mission)
    return mission


def run_department(scenario: Department | str | Path | dict[str, Any] | None, out_dir: str | Path,
                   **kwargs: Any) -> ScanReport:
    """Plan and survey a department end to end (:class:`DepartmentMission`'s arguments).

    Examples
    --------
    >>> import tempfile
    >>> d = load_department("department")  # one corner of the injection room, 4 waypoints
    >>> d.data["rooms"] = [{"name": "corner", "polygon": [[1.5, 2], [2.5, 2], [2.5, 3], [1.5, 3]]}]
    >>> d.data.update(timing="constant", second_pass=False, speed_mps=0.2, sources=[])
    >>> report = run_department(d.data, tempfile.mkdtemp(), seed=1)
    >>> [r["name"] for r in report.data["rooms"]], report.outcome
    (['corner'], 'done')
    """
    return DepartmentMission(scenario, out_dir, **kwargs).run()


def render_department_html(report: dict[str, Any],
                           room_reports: dict[str, dict[str, Any]] | None = None) -> str:
    """The department's report page: the summary table (room, verdict, sources, time) and
    the plan of the department with each room's verdict, then one section per room (its dose
    map and route, sources and external field as in the room's own report, drawn from
    ``room_reports``, each room's ``report.json`` by name) linking its full report.

    Examples
    --------
    >>> page = render_department_html({
    ...     "title": "t", "department": "d", "started_at": "", "finished_at": "",
    ...     "outcome": "done", "verdict": {"status": "clean", "reason": "every room clean"},
    ...     "alarms": [], "duration_s": 10.0, "survey_s": 8.0, "transit_s": 2.0,
    ...     "plan": {"transit_m": 1.0}, "room": {"bounds": [0, 2, 0, 1]},
    ...     "rooms": [{"name": "a", "order": 1, "folder": "rooms/01-a", "trigger": 0.15,
    ...                "verdict": {"status": "clean"}, "sources": [], "coverage": {},
    ...                "duration_s": 8.0, "bounds": [0, 1, 0, 1],
    ...                "polygon": [[0, 0], [1, 0], [1, 1], [0, 1]],
    ...                "transit_in": {"cells": [], "length_m": 1.0, "duration_s": 2.0}}]})
    >>> page.index("Summary") < page.index("1. a: CLEAN")
    True
    """
    from radscan import report as page

    e = html.escape
    room_reports = room_reports or {}
    rows = []
    for r in report["rooms"]:
        status = r["verdict"]["status"]
        colour = page._VERDICT_COLOURS.get(status, "#444")
        sources = "; ".join(f"({s['x']:.2f}, {s['y']:.2f}) m, {s['strength']:.3f} uSv/h at 1 m"
                            for s in r["sources"]) or "none"
        rows.append(f"<tr><td>{e(r['name'])}</td><td style='color:{colour}'><b>"
                    f"{e(status.upper())}</b></td><td>{e(sources)}</td>"
                    f"<td>{r['duration_s']:.0f} s</td></tr>")
    sections = []
    for r in report["rooms"]:
        v = r["verdict"]
        link = f"{r['folder']}/report.html"
        cov = r["coverage"]
        places = v.get("undetermined") or []
        undetermined = (f"{len(places)} of {v.get('places', '?')}: " + ", ".join(
            f"({x:.2f}, {y:.2f})" for x, y in places[:8]) + (" ..." if len(places) > 8 else "")
            + " m") if places else "none"
        full = room_reports.get(r["name"])
        figures = ("" if full is None or "dose_map" not in full else
                   "<div class='figs'>" + page._figure(full, "dose") + "</div>"
                   + page._sources_table(full) + page._external_table(full))
        sections.append(
            f"<section><h2>{r['order']}. {e(r['name'])}: {e(v['status'].upper())}</h2>"
            f"<p>{e(v.get('reason', ''))}</p><table>"
            f"<tr><th>trigger</th><td>{r['trigger']:g} uSv/h at 1 m</td></tr>"
            f"<tr><th>floor</th><td>x {r['bounds'][0]:.2f} to {r['bounds'][1]:.2f} m, "
            f"y {r['bounds'][2]:.2f} to {r['bounds'][3]:.2f} m</td></tr>"
            f"<tr><th>waypoints visited</th><td>{cov.get('cells_visited', 0)} of "
            f"{cov.get('cells_required', 0)}</td></tr>"
            f"<tr><th>places left undetermined</th><td>{e(undetermined)}</td></tr>"
            f"<tr><th>survey time</th><td>{r['duration_s']:.0f} s (robot)</td></tr>"
            f"<tr><th>drive to its door</th><td>{r['transit_in']['length_m']:.1f} m, "
            f"{r['transit_in']['duration_s']:.0f} s</td></tr></table>{figures}"
            f"<p><a href='{e(link)}'>The room's full report</a> ({e(r['folder'])}).</p>"
            "</section>")
    status = report["verdict"]["status"]
    colour = page._VERDICT_COLOURS.get(status, "#444")
    alarms = "".join(f"<p style='color:#b3261e'><b>ALARM</b>: {e(a['room'])} contaminated "
                     f"({e(a['at'])})</p>" for a in report["alarms"])
    return "\n".join([
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{e(report['title'])}: {e(report['department'])}</title>",
        f"<style>{page._CSS}</style></head><body>", page._simulated_banner(report),
        f"<h1>{e(report['title'])}</h1><p class='sub'>{e(report['department'])} &middot; "
        f"{e(report['started_at'])} to {e(report['finished_at'])} &middot; "
        f"{e(report['outcome'])}</p>",
        f"<div class='verdict' style='border-color:{colour}'><span style='background:{colour}'>"
        f"{e(status.upper())}</span><p>{e(report['verdict']['reason'])}</p></div>", alarms,
        "<h2>Summary</h2><table><tr><th>room</th><th>verdict</th><th>sources</th>"
        "<th>time</th></tr>", *rows, "</table>",
        f"<p>Robot time {report['duration_s']:.0f} s: {report['survey_s']:.0f} s surveying, "
        f"{report['transit_s']:.0f} s driving between rooms ({report['plan']['transit_m']:.1f} m, "
        "not counted towards any room's verdict).</p>", _plan_svg(report), *sections,
        "</body></html>"])


#: Width of the department's plan figure, px (a ward is wider than one room's figure).
PLAN_WIDTH_PX = 720


def _plan_svg(report: dict[str, Any]) -> str:
    """The department's plan: the map's walls (what is not free on the map, as covplan reads
    it), each room's floor coloured by its verdict with its place in the order, name and
    verdict, the drives between the rooms dashed from the start to each room's door, axes in
    metres."""
    from radscan import report as page

    walls = _map_walls(report["room"].get("map"))
    xmin, xmax, ymin, ymax = (walls[1] if walls is not None
                              else [float(v) for v in report["room"]["bounds"]])
    width = PLAN_WIDTH_PX
    scale = width / max(xmax - xmin, 1e-9)
    height = (ymax - ymin) * scale
    left = page._MARGIN_LEFT

    def at(x: float, y: float) -> tuple[float, float]:
        return left + (x - xmin) * scale, (ymax - y) * scale

    def px(x: float, y: float) -> str:
        u, v = at(x, y)
        return f"{u:.1f},{v:.1f}"

    e = html.escape
    items = [f"<svg xmlns='http://www.w3.org/2000/svg' width='{width + left}' "
             f"height='{height + page._MARGIN_BOTTOM:.0f}' viewBox='0 0 {width + left} "
             f"{height + page._MARGIN_BOTTOM:.0f}' role='img' font-family='sans-serif'>",
             f"<rect x='{left}' width='{width}' height='{height:.0f}' fill='#fff'/>"]
    if walls is not None:
        items.append(_walls_path(walls[0], walls[1], at))
    for r in report["rooms"]:
        colour = page._VERDICT_COLOURS.get(r["verdict"]["status"], "#444")
        points = " ".join(px(x, y) for x, y in r["polygon"])
        items.append(f"<polygon points='{points}' fill='{colour}' fill-opacity='0.25' "
                     f"stroke='{colour}' stroke-width='2'/>")
    halo = "stroke='#fff' stroke-width='3' paint-order='stroke'"
    for r in report["rooms"]:
        walk = r["transit_in"].get("xy")
        if walk and len(walk) > 1:
            items.append(f"<polyline points='{' '.join(px(x, y) for x, y in walk)}' "
                         "fill='none' stroke='#1f4e9c' stroke-width='1.5' "
                         "stroke-dasharray='5 3'/>")
    for r in report["rooms"]:
        status = r["verdict"]["status"]
        colour = page._VERDICT_COLOURS.get(status, "#444")
        u, v = at((r["bounds"][0] + r["bounds"][1]) / 2, (r["bounds"][2] + r["bounds"][3]) / 2)
        items.append(f"<text x='{u:.1f}' y='{v - 4:.1f}' text-anchor='middle' font-size='12' "
                     f"{halo}><tspan font-weight='bold'>{r['order']}.</tspan> "
                     f"{e(r['name'])}</text>"
                     f"<text x='{u:.1f}' y='{v + 11:.1f}' text-anchor='middle' font-size='11' "
                     f"font-weight='bold' fill='{colour}' {halo}>{e(status.upper())}</text>")
        walk = r["transit_in"].get("xy")
        if walk:  # the door the room is entered and left by, numbered in the order
            du, dv = at(*walk[-1])
            items.append(f"<circle cx='{du:.1f}' cy='{dv:.1f}' r='7' fill='#1f4e9c'/>"
                         f"<text x='{du:.1f}' y='{dv + 3.5:.1f}' text-anchor='middle' "
                         f"font-size='10' fill='#fff'>{r['order']}</text>")
    first = next((r["transit_in"]["xy"][0] for r in report["rooms"]
                  if r["transit_in"].get("xy")), None)
    if first is not None:
        su, sv = at(*first)
        items.append(f"<rect x='{su - 6:.1f}' y='{sv - 6:.1f}' width='12' height='12' "
                     f"fill='#222'/><text x='{su + 9:.1f}' y='{sv + 4:.1f}' font-size='11' "
                     f"{halo}>start</text>")
    items += page._axes(xmin, xmax, ymin, ymax, lambda x, y: at(x, y), height, width)
    items.append("</svg>")
    return ("<figure>" + "".join(items) + f"<figcaption>The department's map, x {xmin:.1f} to "
            f"{xmax:.1f} m, y {ymin:.1f} to {ymax:.1f} m (walls and what the map does not "
            "know dark): each room coloured by its verdict and numbered in the order surveyed; "
            "dashed, the drives from the start (black square) to each room's door (blue "
            "disc).</figcaption></figure>")


def _map_walls(path: str | None) -> tuple[NDArray[np.bool_], list[float]] | None:
    """The map's pixels that are not free (top row first) and its extent (xmin, xmax, ymin,
    ymax, m), as covplan reads a ROS map; None without a map that can be read."""
    if path is None:
        return None
    from covplan.maps import known_free, read_image, read_map_yaml

    try:
        meta = read_map_yaml(path)
        pixels, white = read_image(meta.image)
    except (OSError, ValueError) as exc:  # the figure without its walls, the report still made
        log.warning("department plan: the map %r cannot be read (%s); drawn without walls",
                    path, exc)
        return None
    free = known_free(pixels, white, meta)
    x0, y0 = meta.origin
    extent = [x0, x0 + free.shape[1] * meta.resolution, y0, y0 + free.shape[0] * meta.resolution]
    return ~free, extent


def _walls_path(solid: NDArray[np.bool_], extent: list[float],
                at: Callable[[float, float], tuple[float, float]]) -> str:
    """``solid`` pixels (top row first, covering ``extent``: xmin, xmax, ymin, ymax) as one SVG
    path of runs along each row."""
    rows, cols = solid.shape
    left, top = at(extent[0], extent[3])
    right, bottom = at(extent[1], extent[2])
    pw, ph = (right - left) / cols, (bottom - top) / rows  # a pixel's size in px
    parts = []
    for i in range(rows):
        line = np.concatenate([[False], solid[i], [False]])
        edges = np.flatnonzero(line[1:] != line[:-1])
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            parts.append(f"M{left + a * pw:.1f} {top + i * ph:.1f}h{(b - a) * pw:.1f}"
                         f"v{ph:.2f}h{-(b - a) * pw:.1f}z")
    return f"<path d='{''.join(parts)}' fill='#555' shape-rendering='crispEdges'/>"


# --- checks -------------------------------------------------------------------------------------
def _data(scenario: str | Path | dict[str, Any] | None) -> tuple[dict[str, Any], Path]:
    from radscan import scenario as sc

    if isinstance(scenario, dict):
        return copy.deepcopy(scenario), Path.cwd()
    if scenario is None:
        return sc._shipped(sc.DEFAULT_SCENARIO), Path.cwd()
    path = Path(scenario)
    if not path.suffix and not path.exists():
        from importlib import resources

        return sc._shipped(str(scenario)), Path(str(resources.files("radscan") / "data"))
    return sc._read(path), path.resolve().parent


def _resolved(data: dict[str, Any], base: Path) -> dict[str, Any]:
    """``data`` with its map's path made absolute (load_scenario takes a dict from the cwd)."""
    out = copy.deepcopy(data)
    path = Path(str(out["room"]["map"]))
    out["room"]["map"] = str(path if path.is_absolute() else (base / path).resolve())
    return out


def _rooms_file(name: str, base: Path) -> Any:
    path = Path(name) if Path(name).is_absolute() else base / name
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"rooms: the room file {str(path)!r} cannot be read: {exc}") from None


def _room(value: Any, name: str, s: Scenario) -> DepartmentRoom:
    if not isinstance(value, dict):
        raise ScenarioError(f"{name} must be an object with 'name' and 'polygon', got {value!r}")
    unknown = sorted(set(value) - _ROOM_KEYS)
    if unknown:
        raise ScenarioError(f"{name} has an unknown field {unknown[0]!r} (known: "
                            f"{', '.join(sorted(_ROOM_KEYS))})")
    if not isinstance(value.get("name"), str) or not value["name"].strip():
        raise ScenarioError(f"{name}.name must be a non-empty string, got {value.get('name')!r}")
    label = f"{name} {value['name']!r}"
    poly = value.get("polygon")
    if not (isinstance(poly, list) and len(poly) >= 3 and all(
            isinstance(p, list) and len(p) == 2 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
                for v in p) for p in poly)):
        raise ScenarioError(f"{label}: polygon must be a list of at least 3 [x, y] corners in "
                            f"metres, got {poly!r}")
    trigger = value.get("trigger", s.trigger)
    if isinstance(trigger, bool) or not isinstance(trigger, (int, float)) or not trigger > 0:
        raise ScenarioError(f"{label}: trigger must be a positive number (uSv/h at 1 m), "
                            f"got {trigger!r}")
    xmin, xmax, ymin, ymax = s.room.bounds
    for x, y in poly:
        if not (xmin <= x <= xmax and ymin <= y <= ymax):
            raise ScenarioError(f"{label}: polygon corner [{x:g}, {y:g}] lies outside the map "
                                f"(x {xmin:g} to {xmax:g}, y {ymin:g} to {ymax:g} m)")
    corners = np.array(poly, dtype=float)
    grid = s.room.grid
    rr, cc = np.indices(grid.shape)
    centres = grid.to_world(np.column_stack([rr.ravel(), cc.ravel()]))
    cells = inside(corners, centres).reshape(grid.shape) & grid.free
    if not cells.any():
        raise ScenarioError(f"{label}: no free waypoint of the map's {grid.dx:g} m grid lies in "
                            f"its polygon (the robot cannot stand in it)")
    graph_free = grid.free
    doors = []
    for r, c in np.argwhere(cells):
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            rn, cn = r + dr, c + dc
            if (0 <= rn < grid.shape[0] and 0 <= cn < grid.shape[1] and graph_free[rn, cn]
                    and not cells[rn, cn]):
                doors.append((int(r), int(c)))
                break
    if not doors:
        raise ScenarioError(f"{label}: no waypoint of it has a free neighbour outside it (no "
                            f"door the robot can drive through)")
    bounds = (float(corners[:, 0].min()), float(corners[:, 0].max()),
              float(corners[:, 1].min()), float(corners[:, 1].max()))
    return DepartmentRoom(value["name"], tuple((float(x), float(y)) for x, y in poly),
                          float(trigger), cells, tuple(doors), bounds)


def inside(polygon: NDArray[np.float64], points: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Which ``points`` (n, 2) lie inside ``polygon`` (k, 2) (even-odd rule).

    Examples
    --------
    >>> square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    >>> inside(square, np.array([[0.5, 0.5], [1.5, 0.5]])).tolist()
    [True, False]
    """
    x, y = points[:, 0], points[:, 1]
    result = np.zeros(len(points), dtype=bool)
    for (x0, y0), (x1, y1) in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        crosses = (y0 > y) != (y1 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
        result ^= crosses & (x < xc)
    return result


def _check_overlap(rooms: list[DepartmentRoom]) -> None:
    """Two rooms overlap when a point of a raster every :data:`OVERLAP_STEP_M` lies in both
    (rooms sharing only an edge do not)."""
    for (i, a), (j, b) in itertools.combinations(enumerate(rooms), 2):
        x0, x1 = max(a.bounds[0], b.bounds[0]), min(a.bounds[1], b.bounds[1])
        y0, y1 = max(a.bounds[2], b.bounds[2]), min(a.bounds[3], b.bounds[3])
        if x0 >= x1 or y0 >= y1:
            continue
        gx, gy = np.meshgrid(np.arange(x0 + OVERLAP_STEP_M / 2, x1, OVERLAP_STEP_M),
                             np.arange(y0 + OVERLAP_STEP_M / 2, y1, OVERLAP_STEP_M))
        pts = np.column_stack([gx.ravel(), gy.ravel()])
        both = (inside(np.array(a.polygon), pts) & inside(np.array(b.polygon), pts)
                if len(pts) else np.zeros(0, dtype=bool))
        if both.any():
            x, y = pts[np.argmax(both)]
            raise ScenarioError(f"rooms[{i}] {a.name!r} and rooms[{j}] {b.name!r} overlap "
                                f"(at x = {x:.2f}, y = {y:.2f} m)")


def _index(grid: covplan.Grid, cell: Cell) -> int:
    return int(GridGraph.from_mask(grid.free).index[cell])


def _walk(graph: GridGraph, a: Cell, b: Cell) -> NDArray[np.int64]:
    """The shortest 4-connected walk of cells from ``a`` to ``b`` (covplan's search)."""
    n = len(graph.cells)
    dist = np.full(n, -1, dtype=np.int64)
    parent = np.full(n, -1, dtype=np.int64)
    order = np.zeros(n, dtype=np.int64)
    stop = np.zeros(n, dtype=np.bool_)
    src, dst = int(graph.index[a]), int(graph.index[b])
    if src == dst:
        return np.array([a], dtype=np.int64)
    stop[dst] = True
    bfs(graph.neighbor, src, stop, dist, parent, order)
    path = [dst]
    while path[-1] != src:
        path.append(int(parent[path[-1]]))
    return graph.cells[path[::-1]].astype(np.int64)


def _slug(name: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", name.lower()).strip("-") or "room"



def scan_cli(args: Any, db: SurveyStore | None, progress: Any) -> int:
    """``radscan scan`` of a department scenario (the simulated robot): exit 0 when every
    room's survey ended, 1 otherwise; bad input raises before any record is written."""
    import signal
    import sys

    def alarm(event: dict[str, Any]) -> None:
        print(f"ALARM: {event['room']} is contaminated ({len(event['sources'])} source(s)); "
              f"the survey goes on", file=sys.stderr, flush=True)

    if args.resume is not None:
        mission = DepartmentMission.resume_from(args.resume, db=db, speedup=args.speedup,
                                                on_state=progress, on_alarm=alarm)
    else:
        mission = DepartmentMission(args.scenario, args.out or _default_out(), db=db,
                                    seed=args.seed, speedup=args.speedup, on_state=progress,
                                    on_alarm=alarm)
    mcap_log = None
    if args.log is not None:
        from radscan.mcaplog import McapLog

        mcap_log = McapLog(args.log, mission.scenario, simulated=True)
        mission.add_observer(mcap_log)
    previous = signal.signal(signal.SIGINT, lambda signum, frame: mission.abort())
    report = None
    try:
        report = mission.run()
    finally:
        signal.signal(signal.SIGINT, previous)
        if mcap_log is not None:
            mcap_log.close(report)
        if progress is not None:
            progress.close()
    data = report.data
    out = sys.stdout
    print(f"department: {data['department']}", file=out)
    for r in data["rooms"]:
        found = ", ".join(f"({s['x']:.3f}, {s['y']:.3f}) m {s['strength']:.3f} uSv/h at 1 m"
                          for s in r["sources"]) or "no source"
        print(f"  {r['order']}. {r['name']}: {r['verdict']['status'].upper()}, {found}, "
              f"{r['duration_s']:.0f} s", file=out)
    print(f"scan: {data['duration_s']:.0f} s of robot time ({data['transit_s']:.0f} s between "
          f"rooms)", file=out)
    print(f"verdict: {report.status.upper()} ({data['verdict']['reason']}) [SIMULATED: no "
          f"robot drove]", file=out)
    print(f"report: {(mission.out_dir / 'report.html').resolve()}", file=out)
    return 0 if report.outcome == "done" else 1


def _default_out() -> Path:
    from datetime import datetime, timezone

    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    return Path("radscan-scans") / f"{stamp}-department"
