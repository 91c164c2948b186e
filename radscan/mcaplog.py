"""The mission's MCAP log, to replay a run in Foxglove or Lichtblick: ``radscan scan --log FILE``.

:class:`McapLog` is one more observer of the mission's live state (:class:`radscan.MissionState`,
handed over by :class:`radscan.live.Publisher`); :func:`state_messages` decides what each new
state adds to the log, apart from the file. Every channel is JSON with a jsonschema schema named
after the Foxglove schema it follows, with Foxglove's field names (Lichtblick rejects schemaless
JSON channels and decodes base64 only where the schema says ``contentEncoding: "base64"``).

Topics (frame ``room``: the scenario's metres):

==================  =====================  ==============================================
``/robot/pose``     foxglove.PoseInFrame   the EKF pose at each state
``/robot/driven``   foxglove.PosesInFrame  the EKF positions of the counting intervals so
                                           far, at each phase change
``/room``           foxglove.SceneUpdate   the room's walls and its blocked cells
``/route``          foxglove.SceneUpdate   the leg being driven
``/dose_map``       foxglove.Grid          the live dose map, once per counting interval
``/counts``         foxglove.PointCloud    one point per counting interval: where, counts
``/events``         foxglove.Log           phases, messages, alarms, the verdict
``/sources``        foxglove.SceneUpdate   the sources of the report, at the end
==================  =====================  ==============================================

Log times are the robot's clock since the mission started (a simulated mission's clock is the
simulation's); the ``radscan`` metadata record says whether the robot was simulated. A
department's log holds its rooms' missions one after the other on the department's map and
clock (robot time since the first room's survey began, the drives between rooms included).
"""

from __future__ import annotations

import base64
import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, TYPE_CHECKING, Any

import numpy as np

from radscan.live import MissionState

if TYPE_CHECKING:
    from radscan.assess import ScanReport
    from radscan.scenario import Scenario

log = logging.getLogger(__name__)

FRAME = "room"

#: Foxglove's numeric types of packed fields (foxglove.NumericType).
UINT8, UINT32, FLOAT32 = 1, 5, 7

#: Foxglove's log levels (foxglove.LogLevel).
INFO, WARNING, ERROR = 2, 3, 4


# --- the schemas: Foxglove's field names, as jsonschema -----------------------------------------
def log_path(text: str) -> Path:
    """``--log FILE.mcap`` checked (an argparse type): a name ending in ``.mcap`` in a folder
    that exists.

    Examples
    --------
    >>> log_path("run.mcap").name
    'run.mcap'
    """
    import argparse

    path = Path(text)
    if path.suffix != ".mcap":
        raise argparse.ArgumentTypeError(f"must be a file name ending in .mcap, got {text!r}")
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"folder {str(path.parent)!r} does not exist")
    return path


def _obj(title: str | None, props: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {"type": "object", "properties": props, "required": list(props)}
    if title is not None:
        out["title"] = title
    return out


def _array(items: dict[str, Any]) -> dict[str, Any]:
    return {"type": "array", "items": items}


_NUMBER: dict[str, Any] = {"type": "number"}
_INDEX: dict[str, Any] = {"type": "integer", "minimum": 0}
_TIME = _obj("time", {"sec": _INDEX, "nsec": {"type": "integer", "minimum": 0,
                                              "maximum": 999_999_999}})
_VECTOR3 = _obj("foxglove.Vector3", {k: _NUMBER for k in "xyz"})
_POSE = _obj("foxglove.Pose", {"position": _VECTOR3,
                               "orientation": _obj("foxglove.Quaternion",
                                                   {k: _NUMBER for k in "xyzw"})})
_COLOR = _obj("foxglove.Color", {k: _NUMBER for k in "rgba"})
_BASE64: dict[str, Any] = {"type": "string", "contentEncoding": "base64"}
_PACKED_FIELD = _obj("foxglove.PackedElementField", {
    "name": {"type": "string"}, "offset": _INDEX,
    "type": {"title": "foxglove.NumericType", "enum": list(range(9))}})
_LINE = _obj("foxglove.LinePrimitive", {
    "type": {"title": "foxglove.LineType", "enum": [0, 1, 2]}, "pose": _POSE,
    "thickness": _NUMBER, "scale_invariant": {"type": "boolean"},
    "points": _array(_obj("foxglove.Point3", {k: _NUMBER for k in "xyz"})), "color": _COLOR,
    "colors": _array(_COLOR), "indices": _array(_INDEX)})
_SHAPE = {"pose": _POSE, "size": _VECTOR3, "color": _COLOR}
_TEXT = _obj("foxglove.TextPrimitive", {
    "pose": _POSE, "billboard": {"type": "boolean"}, "font_size": _NUMBER,
    "scale_invariant": {"type": "boolean"}, "color": _COLOR, "text": {"type": "string"}})
#: The primitive lists of a foxglove.SceneEntity this log fills; every entity carries all of
#: them (empty where unused), so no viewer trips over a missing list.
_PRIMITIVES: dict[str, dict[str, Any]] = {
    "arrows": {"type": "object"}, "cubes": _obj("foxglove.CubePrimitive", _SHAPE),
    "spheres": _obj("foxglove.SpherePrimitive", _SHAPE), "cylinders": {"type": "object"},
    "lines": _LINE, "triangles": {"type": "object"}, "texts": _TEXT, "models": {"type": "object"}}
_ENTITY = _obj("foxglove.SceneEntity", {
    "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
    "lifetime": _obj("duration", {"sec": {"type": "integer"}, "nsec": _INDEX}),
    "frame_locked": {"type": "boolean"},
    "metadata": _array(_obj("foxglove.KeyValuePair", {"key": {"type": "string"},
                                                      "value": {"type": "string"}})),
    **{name: _array(item) for name, item in _PRIMITIVES.items()}})

#: Schema name -> jsonschema of each channel's messages.
SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.PoseInFrame": _obj("foxglove.PoseInFrame", {
        "timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE}),
    "foxglove.PosesInFrame": _obj("foxglove.PosesInFrame", {
        "timestamp": _TIME, "frame_id": {"type": "string"}, "poses": _array(_POSE)}),
    "foxglove.Grid": _obj("foxglove.Grid", {
        "timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE,
        "column_count": _INDEX, "cell_size": _obj("foxglove.Vector2", {"x": _NUMBER, "y": _NUMBER}),
        "row_stride": _INDEX, "cell_stride": _INDEX, "fields": _array(_PACKED_FIELD),
        "data": _BASE64}),
    "foxglove.PointCloud": _obj("foxglove.PointCloud", {
        "timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE,
        "point_stride": _INDEX, "fields": _array(_PACKED_FIELD), "data": _BASE64}),
    "foxglove.SceneUpdate": _obj("foxglove.SceneUpdate", {
        "deletions": _array(_obj("foxglove.SceneEntityDeletion", {
            "timestamp": _TIME, "type": {"enum": [0, 1]}, "id": {"type": "string"}})),
        "entities": _array(_ENTITY)}),
    "foxglove.Log": _obj("foxglove.Log", {
        "timestamp": _TIME, "level": {"title": "foxglove.LogLevel", "enum": list(range(6))},
        "message": {"type": "string"}, "name": {"type": "string"}, "file": {"type": "string"},
        "line": _INDEX}),
}

#: Topic -> schema name.
CHANNELS: dict[str, str] = {
    "/robot/pose": "foxglove.PoseInFrame", "/robot/driven": "foxglove.PosesInFrame",
    "/room": "foxglove.SceneUpdate", "/route": "foxglove.SceneUpdate",
    "/dose_map": "foxglove.Grid", "/counts": "foxglove.PointCloud", "/events": "foxglove.Log",
    "/sources": "foxglove.SceneUpdate"}


# --- the values ---------------------------------------------------------------------------------
def to_ns(t_s: float) -> int:
    """Robot time ``t_s`` (s since the mission started) as MCAP's nanoseconds (never negative)."""
    return max(0, round(t_s * 1e9))


def _time(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def _pose(x: float, y: float, theta: float = 0.0, z: float = 0.0) -> dict[str, Any]:
    return {"position": {"x": x, "y": y, "z": z},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2),
                            "w": math.cos(theta / 2)}}


def _color(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def _packed(*fields: tuple[str, int, int]) -> list[dict[str, Any]]:
    return [{"name": name, "offset": offset, "type": kind} for name, offset, kind in fields]


def _entity(t_ns: int, entity_id: str, **primitives: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {"timestamp": _time(t_ns), "frame_id": FRAME, "id": entity_id,
                           "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False,
                           "metadata": []}
    out.update({name: primitives.get(name, []) for name in _PRIMITIVES})
    return out


def _line(points: list[list[float]], color: dict[str, float], loop: bool = False,
          z: float = 0.0) -> dict[str, Any]:
    return {"type": 1 if loop else 0, "pose": _pose(0.0, 0.0), "thickness": 0.02,
            "scale_invariant": False, "points": [{"x": p[0], "y": p[1], "z": z} for p in points],
            "color": color, "colors": [], "indices": []}


def _log(t_ns: int, level: int, message: str) -> dict[str, Any]:
    return {"timestamp": _time(t_ns), "level": level, "message": message,
            "name": "radscan.mission", "file": "", "line": 0}


@dataclass(frozen=True)
class RoomView:
    """What the log draws of the scenario's room: the grid of waypoints and the walls."""

    origin: tuple[float, float]
    dx: float
    dy: float
    shape: tuple[int, int]
    blocked: tuple[tuple[int, int], ...]  # known before the mission
    bounds: tuple[float, float, float, float]
    detector_height_m: float

    @classmethod
    def of(cls, scenario: Scenario) -> RoomView:
        grid = scenario.room.grid
        rows, cols = np.nonzero(~grid.free)
        return cls(origin=(float(grid.origin[0]), float(grid.origin[1])), dx=float(grid.dx),
                   dy=float(grid.dy), shape=(int(grid.shape[0]), int(grid.shape[1])),
                   blocked=tuple(zip(rows.tolist(), cols.tolist(), strict=True)),
                   bounds=scenario.room.bounds,
                   detector_height_m=float(scenario.detector.height_m))

    def cell_center(self, cell: tuple[int, int]) -> tuple[float, float]:
        return self.origin[0] + cell[1] * self.dx, self.origin[1] + cell[0] * self.dy


@dataclass
class Seen:
    """What the log has already written (so each state adds only what changed)."""

    first: bool = True
    phase: str = ""
    message: str = ""
    alarm: bool = False
    paused: bool = False
    verdict: str | None = None
    route: list[list[float]] = field(default_factory=list)
    blocked: list[list[int]] = field(default_factory=list)
    intervals: int = 0  # counting intervals closed so far
    counts: int = 0
    mission: str = ""  # the id of the mission whose states these are


Message = tuple[str, int, dict[str, Any]]
"""(topic, log time in ns, the JSON message)."""


def state_messages(room: RoomView, seen: Seen, state: MissionState) -> list[Message]:
    """The messages ``state`` adds to the log after the states ``seen`` summarises (updated).

    Examples
    --------
    >>> import tempfile
    >>> from radscan.mission import Mission
    >>> m = Mission({"room": {"width_m": 1.5, "height_m": 1.0, "cell_m": 0.5},
    ...              "trigger": 0.15, "second_pass": False}, out_dir=tempfile.mkdtemp(), seed=1)
    >>> states = []
    >>> m.add_observer(states.append)
    >>> _ = m.run()
    >>> room, seen = RoomView.of(m.scenario), Seen()
    >>> sorted({topic for s in states for topic, _, _ in state_messages(room, seen, s)})
    ['/counts', '/dose_map', '/events', '/robot/driven', '/robot/pose', '/room', '/route']
    """
    t = to_ns(state.t_s)
    out: list[Message] = [("/robot/pose", t, {
        "timestamp": _time(t), "frame_id": FRAME,
        "pose": _pose(state.pose["x"], state.pose["y"], state.pose["theta"])})]
    if seen.first or state.blocked != seen.blocked:
        out.append(("/room", t, _room_scene(room, state.blocked, t)))
    if state.route != seen.route:
        entity = _entity(t, "route", lines=[_line(state.route, _color(0.1, 0.4, 0.9))])
        out.append(("/route", t, {"deletions": [], "entities": [entity]}))
    if state.intervals > seen.intervals:
        if not seen.first:  # a resumed mission's earlier intervals are not this log's
            out.append(("/counts", t, _count_point(room, state, state.counts - seen.counts, t)))
        out.append(("/dose_map", t, _dose_grid(state.dose_map, t)))
    out.extend(("/events", t, _log(t, level, text))
               for level, text in _events(seen, state))
    if seen.first or state.phase.value != seen.phase:
        out.append(("/robot/driven", t, {
            "timestamp": _time(t), "frame_id": FRAME,
            "poses": [_pose(x, y) for x, y in state.driven]}))
    seen.first = False
    seen.phase, seen.message, seen.alarm = state.phase.value, state.message, state.alarm
    seen.paused, seen.verdict = state.paused, state.verdict
    seen.route, seen.blocked = state.route, state.blocked
    seen.intervals, seen.counts = state.intervals, state.counts
    seen.mission = state.id
    return out


def _events(seen: Seen, state: MissionState) -> list[tuple[int, str]]:
    events: list[tuple[int, str]] = []
    if state.phase.value != seen.phase:
        bad = state.phase.value in ("aborted", "failed")
        events.append((ERROR if bad else INFO, f"mission {state.id}: {state.phase.value}"))
    if state.message and state.message != seen.message:
        events.append((ERROR if state.message.startswith("failed") else INFO, state.message))
    if state.paused != seen.paused and not seen.first:
        events.append((INFO, "paused" if state.paused else "driving again"))
    if state.alarm and not seen.alarm:
        events.append((WARNING, f"alarm: {state.count_rate_cps:.1f} cps, far above background, "
                                f"at x = {state.pose['x']:.2f} m, y = {state.pose['y']:.2f} m"))
    if state.verdict is not None and state.verdict != seen.verdict:
        events.append((WARNING if state.verdict == "contaminated" else INFO,
                       f"verdict: {state.verdict}"))
    return events


def _room_scene(room: RoomView, found: list[list[int]], t: int) -> dict[str, Any]:
    x0, x1, y0, y1 = room.bounds
    walls = _entity(t, "walls", lines=[_line([[x0, y0], [x1, y0], [x1, y1], [x0, y1]],
                                             _color(0.2, 0.2, 0.2), loop=True)])
    cells = sorted({*room.blocked, *((int(r), int(c)) for r, c in found)})
    cubes = [{"pose": _pose(*room.cell_center(cell), z=0.05),
              "size": {"x": room.dx, "y": room.dy, "z": 0.1},
              "color": _color(0.3, 0.3, 0.3, 0.8)} for cell in cells]
    return {"deletions": [], "entities": [walls, _entity(t, "blocked", cubes=cubes)]}


def _dose_grid(dose_map: dict[str, Any], t: int) -> dict[str, Any]:
    """The live dose map (uSv/h, NaN where no interval yet) as a foxglove.Grid of float32."""
    values = np.array([[np.nan if v is None else v for v in row] for row in dose_map["values"]],
                      dtype="<f4")
    rows, cols = values.shape
    dx, dy = float(dose_map["dx"]), float(dose_map["dy"])
    # a cell's value is about its waypoint, so the grid's corner is half a cell before it
    x0, y0 = float(dose_map["origin"][0]) - dx / 2, float(dose_map["origin"][1]) - dy / 2
    return {"timestamp": _time(t), "frame_id": FRAME, "pose": _pose(x0, y0),
            "column_count": cols, "cell_size": {"x": dx, "y": dy}, "row_stride": 4 * cols,
            "cell_stride": 4, "fields": _packed(("dose_usv_h", 0, FLOAT32)),
            "data": base64.b64encode(values.tobytes()).decode("ascii")}


_COUNT_POINT = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("counts", "<u4"),
                         ("rate_cps", "<f4")])
_COUNT_FIELDS = _packed(("x", 0, FLOAT32), ("y", 4, FLOAT32), ("z", 8, FLOAT32),
                        ("counts", 12, UINT32), ("rate_cps", 16, FLOAT32))  # as _COUNT_POINT


def _count_point(room: RoomView, state: MissionState, counts: int, t: int) -> dict[str, Any]:
    """The last counting interval as one point: where it ended (the last of ``driven``), its
    counts and rate."""
    x, y = state.driven[-1]
    point = np.array([(x, y, room.detector_height_m, max(counts, 0), state.count_rate_cps)],
                     dtype=_COUNT_POINT)
    return {"timestamp": _time(t), "frame_id": FRAME, "pose": _pose(0.0, 0.0),
            "point_stride": _COUNT_POINT.itemsize, "fields": _COUNT_FIELDS,
            "data": base64.b64encode(point.tobytes()).decode("ascii")}


def source_scene(sources: list[dict[str, Any]], t: int) -> dict[str, Any]:
    """The report's sources: a sphere (2 sigma across, 10 cm at least) and a label each."""
    spheres, texts = [], []
    for i, s in enumerate(sources, 1):
        across = max(0.1, 4 * max(s.get("sigma_x", 0.0), s.get("sigma_y", 0.0)))
        spheres.append({"pose": _pose(s["x"], s["y"]), "size": {"x": across, "y": across,
                                                                "z": across},
                        "color": _color(0.9, 0.1, 0.1, 0.8)})
        texts.append({"pose": _pose(s["x"], s["y"], z=0.3), "billboard": True, "font_size": 14.0,
                      "scale_invariant": True, "color": _color(0.0, 0.0, 0.0),
                      "text": f"source {i}: x = {s['x']:.2f} m, y = {s['y']:.2f} m, "
                              f"{s['strength']:.2f} uSv/h at 1 m"})
    return {"deletions": [], "entities": [_entity(t, "sources", spheres=spheres, texts=texts)]}


# --- the file -----------------------------------------------------------------------------------
class McapLog:
    """Write a mission's live states to the MCAP file ``path``; call it with each state.

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file (replaced).
    scenario : Scenario
        The mission's scenario (the room drawn).
    simulated : bool
        Whether the robot is simulated (the ``radscan`` metadata record says so).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from radscan.mission import Mission
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> m = Mission({"room": {"width_m": 1.5, "height_m": 1.0, "cell_m": 0.5},
    ...              "trigger": 0.15, "second_pass": False}, out_dir=folder / "scan", seed=1)
    >>> with McapLog(folder / "run.mcap", m.scenario, simulated=True) as mcap_log:
    ...     m.add_observer(mcap_log)
    ...     mcap_log.close(m.run())
    >>> (folder / "run.mcap").stat().st_size > 0
    True
    """

    def __init__(self, path: str | Path, scenario: Scenario, *, simulated: bool) -> None:
        from mcap.writer import Writer

        self.path = Path(path)
        self._room = RoomView.of(scenario)
        self._seen = Seen()
        self._t_ns = 0
        self._stream: IO[bytes] | None = self.path.open("wb")
        self._writer = Writer(self._stream)
        self._writer.start(profile="", library="radscan")
        schema_ids = {name: self._writer.register_schema(
            name=name, encoding="jsonschema", data=json.dumps(schema).encode())
            for name, schema in SCHEMAS.items()}
        self._channels = {topic: self._writer.register_channel(
            topic=topic, message_encoding="json", schema_id=schema_ids[name])
            for topic, name in CHANNELS.items()}
        self._writer.add_metadata("radscan", {
            "scenario": scenario.name, "simulated": "true" if simulated else "false",
            "clock": "robot time since the mission started"})
        self._simulated = simulated

    def __call__(self, state: MissionState) -> None:
        """Log what ``state`` adds (the mission's observer)."""
        if self._stream is None:
            return  # closed: a state published after the end is not logged
        if self._seen.first:
            note = "simulated mission: no robot drove" if self._simulated else "real robot"
            self._write("/events", to_ns(state.t_s), _log(to_ns(state.t_s), INFO, note))
        elif state.id != self._seen.mission:
            # a department's next room: a mission of its own (its intervals and route count
            # from zero) on the same map, so the map is not drawn again
            self._seen = Seen(first=False)
        for topic, t, message in state_messages(self._room, self._seen, state):
            self._write(topic, t, message)

    def close(self, report: ScanReport | None = None) -> None:
        """Write the report's sources (if any) and the file's summary; closing twice is a no-op."""
        if self._stream is None:
            return
        if report is not None:
            self._write("/sources", self._t_ns, source_scene(report.sources, self._t_ns))
        self._writer.finish()
        self._stream.close()
        self._stream = None
        log.info("MCAP log written: %s (%d bytes)", self.path, self.path.stat().st_size)

    def _write(self, topic: str, t_ns: int, message: dict[str, Any]) -> None:
        self._t_ns = max(self._t_ns, t_ns)
        self._writer.add_message(self._channels[topic], log_time=t_ns, publish_time=t_ns,
                                 data=json.dumps(message, separators=(",", ":")).encode())

    def __enter__(self) -> McapLog:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
