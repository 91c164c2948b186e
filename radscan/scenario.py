"""Scenarios: the room, the detector, the trigger and, for simulation, the hidden truth.

A scenario is a JSON (or TOML, or YAML) object; every field is checked when it is loaded, and a bad
one raises :class:`ScenarioError` naming the field, the rule and the value seen::

    {"name": "room 3",
     "room": {"width_m": 4.0, "height_m": 4.0, "cell_m": 0.5, "blocked": [[3, 3]],
              "start": [0, 0], "goal": [6, 6], "hidden": [[2, 4]]},
     "detector": {"cps_per_usv_h": 2.9, "dead_time_s": 0.00019, "background_usv_h": 0.1,
                  "height_m": 0.1},
     "sources": [{"x": 2.95, "y": 1.15, "strength": 0.3}],
     "trigger": 0.15,
     "isotope": "F-18", "speed_mps": 0.05, "interval_s": 1.0, "second_pass": true,
     "timing": "survey",
     "surveyor": "", "instrument": {"model": "...", "serial": "...", "calibrated": "2026-01-01"}}

``room`` is either a rectangle (``width_m``, ``height_m``, ``cell_m``: waypoints every ``cell_m``
strictly inside the walls, as the thesis ControlApp lays them, :meth:`covplan.Grid.from_room`; or,
instead of ``cell_m``, both ``cell_dx_m`` along the width and ``cell_dy_m`` along the height, the
ControlApp's Dx and Dy, for cells that are not square) or a ROS map_server map
(``"map": "room.yaml"`` relative to the scenario file, ``cell_m`` and optionally
``robot_radius_m``). Either may take ``bounds`` ``[xmin, xmax, ymin, ymax]``, the floor the
verdict speaks for (default: the whole room or map; a rectangle's lie inside its walls).
``rooms`` (a map's rooms, for a department) is read by :mod:`radscan.department`. ``blocked``
lists known blocked ``[row, col]`` cells; ``hidden`` lists cells blocked by obstacles the robot
does not know of (the simulated robot meets them and re-plans);
``start`` and ``goal`` default to the first and last free cell. ``sources`` (floor points with their
dose rate at 1 m, uSv/h) are what the simulated counter sees; the real robot ignores them. A source
may lie beyond the room's walls (the patient next door) with ``transmission``, the share of its dose
the wall lets through (0 to 1, default 1). ``background_map`` (``{"x": [...], "y": [...], "usv_h":
[[...], ...]}``, rows along y, bilinear) makes the simulated background uneven (else it is the
detector's constant). Only ``room`` and ``trigger`` are required.
"""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

import covplan
import radmap
from covplan.types import Cell
from radscan.errors import ScenarioError
from radscan.fields import Fields

#: The thesis robot's cruise speed (section 5.3), m/s.
DEFAULT_SPEED_MPS = 0.05
#: Radius of the thesis robot's body circle (half its diagonal, hwio.sim.SimParams), m.
DEFAULT_ROBOT_RADIUS_M = 0.224
#: Detector of the design contract: a small GM tube 0.1 m above the floor.
DEFAULT_DETECTOR = {"cps_per_usv_h": 2.9, "dead_time_s": 0.00019, "background_usv_h": 0.1,
                    "height_m": 0.1}
DEFAULT_SCENARIO = "thesis-room"

_TOP = {"name", "room", "detector", "sources", "trigger", "isotope", "speed_mps", "interval_s",
        "second_pass", "surveyor", "instrument", "timing", "background_map", "rooms"}
TIMINGS = ("survey", "constant", "adaptive")
_ROOM_RECT = {"width_m", "height_m", "cell_m", "cell_dx_m", "cell_dy_m", "blocked", "hidden",
              "start", "goal", "bounds"}
_ROOM_MAP = {"map", "cell_m", "robot_radius_m", "blocked", "hidden", "start", "goal", "bounds"}
_INSTRUMENT = {"model", "serial", "calibrated", "calibration_factor"}

_F = Fields(ScenarioError)

@dataclass(frozen=True)
class Source:
    """A point source on the floor at ``(x, y)`` metres giving ``strength`` uSv/h at 1 m."""

    x: float
    y: float
    strength: float
    transmission: float = 1.0


@dataclass(frozen=True)
class Room:
    """The room as the planner sees it.

    Attributes
    ----------
    grid : covplan.Grid
        Waypoints with the known blocked cells.
    start, goal : (row, col)
    hidden : tuple of (row, col)
        Cells blocked by obstacles the robot does not know of (simulation).
    bounds : (xmin, xmax, ymin, ymax)
        The floor area the clearance verdict speaks for, metres.
    """

    grid: covplan.Grid
    start: Cell
    goal: Cell
    hidden: tuple[Cell, ...]
    bounds: tuple[float, float, float, float]

    @property
    def problem(self) -> covplan.CoverageProblem:
        """The coverage problem of the known map."""
        return covplan.CoverageProblem(self.grid, self.start, self.goal, skip_unreachable=True)


@dataclass(frozen=True)
class Scenario:
    """A checked scenario; build it with :func:`load_scenario`.

    Attributes
    ----------
    name : str
    room : Room
    detector : radmap.Detector
        The counter the verdict is computed for.
    sources : tuple of Source
        The simulated truth.
    background_map : radmap.BackgroundMap or None
        The simulated truth's uneven background (None: the detector's constant).
    trigger : float
        Source strength (uSv/h at 1 m) the verdict is about.
    isotope : str
    speed_mps, interval_s : float
        Cruise speed of the robot and length of a counting interval.
    second_pass : bool
        Revisit the places left undetermined by the first pass.
    timing : {"survey", "constant", "adaptive"}
        The first pass's time law: ``"survey"`` (the default) drives straight lines between the
        cells at the speeds :func:`radmap.plan_survey` chooses to reach the detection limit
        (``speed_mps`` the most); ``"constant"`` drives the thesis spline at ``speed_mps``;
        ``"adaptive"`` drives the survey's route and timing but sets the pace from the counts
        (:class:`radmap.SequentialClearance`; :mod:`radscan.runner`): top speed and no stop
        where the places near the robot are decided, an end once every place is cleared.
    surveyor : str
    instrument : dict
    data : dict
        The scenario as JSON (map path made absolute): what ``--resume`` reloads.
    """

    name: str
    room: Room
    detector: radmap.Detector
    sources: tuple[Source, ...]
    trigger: float
    isotope: str
    speed_mps: float
    interval_s: float
    second_pass: bool
    timing: str
    surveyor: str
    instrument: dict[str, Any]
    data: dict[str, Any]
    background_map: radmap.BackgroundMap | None = None

    def truth_rate(self, decay: radmap.Decay | None) -> radmap.CountRate:
        """The true count rate the simulated counter sees: the sources through their walls
        and the background (the map, or the detector's constant)."""
        return radmap.count_rate_function(
            [(s.x, s.y, s.strength * s.transmission) for s in self.sources], self.detector,
            background_usv_h=self.background_map, decay=decay)


def load_scenario(scenario: str | Path | dict[str, Any] | None = None) -> Scenario:
    """Load and check a scenario: a file (``.json``, ``.toml``, ``.yaml``), a dict, or None.

    Parameters
    ----------
    scenario : path, dict or None
        None loads the shipped default (the thesis room with a simulated F-18 spill); a string
        without a suffix names a shipped scenario (``"thesis-room"``).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        A file that does not exist or does not parse, or a field that breaks its rule; the
        message names the field.

    Examples
    --------
    >>> s = load_scenario()
    >>> s.room.grid.shape, s.trigger, s.sources[0].strength
    ((5, 5), 0.15, 0.3)
    >>> load_scenario({"room": {"width_m": -4, "height_m": 4, "cell_m": 0.5}, "trigger": 0.1})
    Traceback (most recent call last):
    ...
    radscan.errors.ScenarioError: room.width_m must be a positive number, got -4
    """
    base = Path.cwd()
    if scenario is None:
        scenario = DEFAULT_SCENARIO
    if isinstance(scenario, dict):
        data = copy.deepcopy(scenario)
    else:
        path = Path(scenario)
        if not path.suffix and not path.exists():
            data = _shipped(str(scenario))
            base = Path(str(resources.files("radscan") / "data"))  # its map, beside it
        else:
            data = _read(path)
            base = path.resolve().parent
    return _parse(data, base)


def shipped_scenarios() -> list[str]:
    """Names of the scenarios that ship with radscan.

    Examples
    --------
    >>> "thesis-room" in shipped_scenarios()
    True
    """
    folder = resources.files("radscan") / "data"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


def _shipped(name: str) -> dict[str, Any]:
    if name not in shipped_scenarios():
        raise ScenarioError(
            f"scenario {name!r} is neither a file nor a shipped scenario "
            f"({', '.join(shipped_scenarios())})"
        )
    return dict(json.loads((resources.files("radscan") / "data" / f"{name}.json").read_text()))


def _read(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise ScenarioError(f"scenario file {str(path)!r} does not exist")
    text = path.read_text(encoding="utf-8")
    try:
        if path.suffix == ".toml":
            data: Any = tomllib.loads(text)
        elif path.suffix in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(text)
        else:
            data = json.loads(text)
    except (ValueError, ImportError) as exc:  # json, toml and yaml errors are ValueErrors
        raise ScenarioError(f"scenario file {str(path)!r} does not parse: {exc}") from None
    except Exception as exc:  # yaml.YAMLError is no ValueError
        raise ScenarioError(f"scenario file {str(path)!r} does not parse: {exc}") from None
    if not isinstance(data, dict):
        raise ScenarioError(
            f"scenario file {str(path)!r} must hold an object, got {type(data).__name__}"
        )
    return data


def _parse(data: dict[str, Any], base: Path) -> Scenario:
    _F.known(data, _TOP, "scenario")
    if "room" not in data:
        raise ScenarioError("scenario must have a field 'room'")
    if "trigger" not in data:
        raise ScenarioError("scenario must have a field 'trigger' (uSv/h at 1 m)")
    room = _room(_F.mapping(data["room"], "room"), base, data)
    detector = dict(DEFAULT_DETECTOR)
    given = _F.mapping(data.get("detector", {}), "detector")
    _F.known(given, set(DEFAULT_DETECTOR), "detector")
    for key, value in given.items():
        detector[key] = _F.number(value, f"detector.{key}",
                                positive=key in ("cps_per_usv_h", "height_m"))
    sources = tuple(_source(s, f"sources[{i}]") for i, s in
                    enumerate(_F.sequence(data.get("sources", []), "sources")))
    instrument = _F.mapping(data.get("instrument", {}), "instrument")
    _F.known(instrument, _INSTRUMENT, "instrument")
    return Scenario(
        name=_F.text(data.get("name", "unnamed room"), "name"),
        room=room,
        detector=radmap.Detector(
            cps_per_usv_h=detector["cps_per_usv_h"], dead_time_s=detector["dead_time_s"],
            background_usv_h=detector["background_usv_h"], height_m=detector["height_m"]),
        sources=sources,
        background_map=_background_map(data.get("background_map")),
        trigger=_F.number(data["trigger"], "trigger", positive=True),
        isotope=_F.text(data.get("isotope", "not stated"), "isotope"),
        speed_mps=_F.number(data.get("speed_mps", DEFAULT_SPEED_MPS), "speed_mps", positive=True),
        interval_s=_F.number(data.get("interval_s", 1.0), "interval_s", positive=True),
        second_pass=_F.flag(data.get("second_pass", True), "second_pass"),
        timing=_F.choice(data.get("timing", "survey"), "timing", TIMINGS),
        surveyor=_F.text(data.get("surveyor", ""), "surveyor"),
        instrument=instrument,
        data=data,
    )


def _room(room: dict[str, Any], base: Path, data: dict[str, Any]) -> Room:
    if "map" in room:
        _F.known(room, _ROOM_MAP, "room")
        grid = _map_grid(room, base)
        data["room"]["map"] = str(_map_path(room, base))
        half_x, half_y = grid.dx / 2, grid.dy / 2
        x0, y0 = grid.origin
        bounds = (x0 - half_x, x0 + grid.shape[1] * grid.dx - half_x,
                  y0 - half_y, y0 + grid.shape[0] * grid.dy - half_y)
        if "bounds" in room:  # one room of a department's map (radscan.department)
            bounds = _bounds(room["bounds"])
    else:
        _F.known(room, _ROOM_RECT, "room")
        for key in ("width_m", "height_m"):
            if key not in room:
                raise ScenarioError(f"room must have a field {key!r} (or name a 'map')")
        width = _F.number(room["width_m"], "room.width_m", positive=True)
        height = _F.number(room["height_m"], "room.height_m", positive=True)
        dx, dy = _spacing(room, width, height)
        try:
            grid = covplan.Grid.from_room(width, height, dx, dy)
        except covplan.InvalidGridError as exc:
            raise ScenarioError(f"room: {exc}") from None
        bounds = (0.0, width, 0.0, height)
        if "bounds" in room:  # the floor a physicist signs for, e.g. 0.3 m in from the walls
            bounds = _bounds(room["bounds"])
            if not (0.0 <= bounds[0] and bounds[1] <= width and 0.0 <= bounds[2]
                    and bounds[3] <= height):
                raise ScenarioError(f"room.bounds must lie inside the {width:g} x {height:g} m "
                                    f"room, got {room['bounds']!r}")
    blocked = _cells(room.get("blocked", []), "room.blocked", grid)
    free = grid.free.copy()
    for cell_rc in blocked:
        free[cell_rc] = False
    grid = covplan.Grid(free, dx=grid.dx, dy=grid.dy, origin=grid.origin)
    if not free.any():
        raise ScenarioError("room.blocked must leave at least one free cell")
    free_cells = [(int(r), int(c)) for r, c in np.argwhere(free)]
    start = _free_cell(room.get("start", list(free_cells[0])), "room.start", grid)
    goal = _free_cell(room.get("goal", list(free_cells[-1])), "room.goal", grid)
    try:
        covplan.CoverageProblem(grid, start, goal, skip_unreachable=True)
    except covplan.InvalidProblemError as exc:
        raise ScenarioError(f"room.goal: {exc}") from None
    hidden = _cells(room.get("hidden", []), "room.hidden", grid)
    for cell_rc in hidden:
        if cell_rc in (start, goal):
            raise ScenarioError(f"room.hidden may not hold the start or the goal, got {cell_rc}")
    return Room(grid=grid, start=start, goal=goal, hidden=tuple(hidden), bounds=bounds)


def _bounds(value: Any) -> tuple[float, float, float, float]:
    seq = _F.sequence(value, "room.bounds")
    nums = [_F.number(v, "room.bounds[]", signed=True) for v in seq]
    if len(nums) != 4 or not (nums[0] < nums[1] and nums[2] < nums[3]):
        raise ScenarioError(f"room.bounds must be [xmin, xmax, ymin, ymax] with xmin < xmax and "
                            f"ymin < ymax, got {value!r}")
    return nums[0], nums[1], nums[2], nums[3]


def _spacing(room: dict[str, Any], width: float, height: float) -> tuple[float, float]:
    """The rectangle's waypoint spacing (dx, dy): ``cell_m`` both ways, or ``cell_dx_m`` along
    the width and ``cell_dy_m`` along the height (the thesis ControlApp's Dx and Dy)."""
    pair = [key for key in ("cell_dx_m", "cell_dy_m") if key in room]
    if "cell_m" in room:
        if pair:
            raise ScenarioError(f"room.cell_m excludes room.{pair[0]}: give either cell_m or "
                                f"both cell_dx_m and cell_dy_m, got both cell_m and {pair[0]}")
        cell = _F.number(room["cell_m"], "room.cell_m", positive=True)
        if cell >= min(width, height):
            raise ScenarioError(f"room.cell_m must be less than the room's smaller side "
                                f"({min(width, height):g} m) to hold a waypoint, got {cell:g}")
        return cell, cell
    if len(pair) == 1:
        other = "cell_dy_m" if pair[0] == "cell_dx_m" else "cell_dx_m"
        raise ScenarioError(f"room.{pair[0]} needs room.{other} too (give both, or cell_m)")
    if not pair:
        raise ScenarioError("room must have a field 'cell_m' (or 'cell_dx_m' and 'cell_dy_m', "
                            "or name a 'map')")
    dx = _F.number(room["cell_dx_m"], "room.cell_dx_m", positive=True)
    dy = _F.number(room["cell_dy_m"], "room.cell_dy_m", positive=True)
    for name, step, side, along in (("cell_dx_m", dx, width, "width"),
                                    ("cell_dy_m", dy, height, "height")):
        if step >= side:
            raise ScenarioError(f"room.{name} must be less than the room's {along} ({side:g} m) "
                                f"to hold a waypoint, got {step:g}")
    return dx, dy


def _map_path(room: dict[str, Any], base: Path) -> Path:
    path = Path(_F.text(room["map"], "room.map"))
    return path if path.is_absolute() else (base / path).resolve()


def _map_grid(room: dict[str, Any], base: Path) -> covplan.Grid:
    path = _map_path(room, base)
    if not path.is_file():
        raise ScenarioError(f"room.map: the map file {str(path)!r} does not exist")
    if "cell_m" not in room:
        raise ScenarioError("room must have a field 'cell_m' with its 'map'")
    cell = _F.number(room["cell_m"], "room.cell_m", positive=True)
    radius = _F.number(room.get("robot_radius_m", DEFAULT_ROBOT_RADIUS_M), "room.robot_radius_m")
    try:
        return covplan.Grid.from_ros_map(path, cell_m=cell, robot_radius_m=radius)
    except (ValueError, OSError) as exc:
        raise ScenarioError(f"room.map {str(path)!r}: {exc}") from None


def _source(value: Any, name: str) -> Source:
    obj = _F.mapping(value, name)
    _F.known(obj, {"x", "y", "strength", "transmission"}, name)
    for key in ("x", "y", "strength"):
        if key not in obj:
            raise ScenarioError(f"{name} must have a field {key!r}")
    transmission = _F.number(obj.get("transmission", 1.0), f"{name}.transmission")
    if transmission > 1:
        raise ScenarioError(f"{name}.transmission must lie in [0, 1] (the share of the dose "
                            f"the wall lets through), got {transmission!r}")
    return Source(_F.number(obj["x"], f"{name}.x", signed=True),
                  _F.number(obj["y"], f"{name}.y", signed=True),
                  _F.number(obj["strength"], f"{name}.strength", positive=True), transmission)


def _background_map(value: Any) -> radmap.BackgroundMap | None:
    if value is None:
        return None
    obj = _F.mapping(value, "background_map")
    _F.known(obj, {"x", "y", "usv_h"}, "background_map")
    try:
        x = tuple(float(v) for v in _F.sequence(obj.get("x"), "background_map.x"))
        y = tuple(float(v) for v in _F.sequence(obj.get("y"), "background_map.y"))
        rows = tuple(tuple(float(v) for v in _F.sequence(row, "background_map.usv_h[]"))
                     for row in _F.sequence(obj.get("usv_h"), "background_map.usv_h"))
        return radmap.BackgroundMap(x, y, rows)
    except (TypeError, ValueError) as exc:  # radmap.InputError is a ValueError
        raise ScenarioError(f"background_map: {exc}") from None


def _cell(value: Any, name: str, grid: covplan.Grid) -> Cell:
    if not (isinstance(value, (list, tuple)) and len(value) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) for v in value)):
        raise ScenarioError(f"{name} must be a [row, col] pair of integers, got {value!r}")
    cell = (int(value[0]), int(value[1]))
    if not grid.contains(cell):
        raise ScenarioError(f"{name} {list(cell)} lies outside the room's {grid.shape} grid")
    return cell


def _cells(value: Any, name: str, grid: covplan.Grid) -> list[Cell]:
    return [_cell(v, f"{name}[{i}]", grid) for i, v in enumerate(_F.sequence(value, name))]


def _free_cell(value: Any, name: str, grid: covplan.Grid) -> Cell:
    cell = _cell(value, name, grid)
    if not grid.is_free(cell):
        raise ScenarioError(f"{name} {list(cell)} is a blocked cell")
    return cell
