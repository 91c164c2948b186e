"""The MCAP log of ``radscan scan --log``: read back with the ``mcap`` reader, every channel a
Foxglove schema with Foxglove's field names, every message valid against its jsonschema."""

from __future__ import annotations

import base64
import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from radscan.cli import main

jsonschema = pytest.importorskip("jsonschema")
reader = pytest.importorskip("mcap.reader")

#: The top-level fields of the Foxglove schemas the log uses, as Foxglove's schema definitions
#: spell them (written out here, apart from radscan.mcaplog, so a misspelt field fails).
FOXGLOVE_FIELDS: dict[str, set[str]] = {
    "foxglove.PoseInFrame": {"timestamp", "frame_id", "pose"},
    "foxglove.PosesInFrame": {"timestamp", "frame_id", "poses"},
    "foxglove.Grid": {"timestamp", "frame_id", "pose", "column_count", "cell_size", "row_stride",
                      "cell_stride", "fields", "data"},
    "foxglove.PointCloud": {"timestamp", "frame_id", "pose", "point_stride", "fields", "data"},
    "foxglove.SceneUpdate": {"deletions", "entities"},
    "foxglove.Log": {"timestamp", "level", "message", "name", "file", "line"},
}
SCENE_ENTITY_FIELDS = {"timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata",
                       "arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts",
                       "models"}
BINARY = {"foxglove.Grid", "foxglove.PointCloud"}  # their `data` is base64 in JSON


def read_mcap(path: Path) -> tuple[dict[str, str], list[tuple[str, int, dict[str, Any]]]]:
    """An MCAP file read back with the mcap reader: each topic's schema name, and the
    messages (topic, log time in ns, the JSON message) in the file's order."""
    with path.open("rb") as f:
        mcap = reader.make_reader(f)
        summary = mcap.get_summary()
        assert summary is not None
        schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        messages = [(channel.topic, msg.log_time, json.loads(msg.data))
                    for _, channel, msg in mcap.iter_messages(log_time_order=False)]
    return schemas, messages


@pytest.fixture(scope="module")
def logged(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """One small scan with a source, logged: the MCAP file's channels and messages, the
    report and the measurements."""
    tmp = tmp_path_factory.mktemp("mcap")
    scenario = {"name": "tiny room", "room": {"width_m": 2.0, "height_m": 2.0, "cell_m": 0.5},
                "trigger": 0.15, "speed_mps": 0.2, "timing": "constant",
                "second_pass": False, "sources": [{"x": 1.4, "y": 0.6, "strength": 0.3}]}
    (tmp / "s.json").write_text(json.dumps(scenario))
    path = tmp / "run.mcap"
    assert main(["scan", "--scenario", str(tmp / "s.json"), "--out", str(tmp / "out"),
                 "--seed", "3", "--no-db", "--quiet", "--log", str(path)]) == 0
    with path.open("rb") as f:
        mcap = reader.make_reader(f)
        summary = mcap.get_summary()
        channels = {c.topic: (c, summary.schemas[c.schema_id])
                    for c in summary.channels.values()}
        messages = [(channel.topic, msg.log_time, json.loads(msg.data))
                    for _, channel, msg in mcap.iter_messages(log_time_order=False)]
        metadata = {m.name: m.metadata for m in mcap.iter_metadata()}
    with (tmp / "out" / "measurements.csv").open() as f:
        rows = list(csv.DictReader(f))
    return {"channels": channels, "messages": messages, "metadata": metadata,
            "report": json.loads((tmp / "out" / "report.json").read_text()), "rows": rows}


def test_every_channel_is_json_with_a_foxglove_jsonschema(logged: dict[str, Any]) -> None:
    channels = logged["channels"]
    assert set(channels) == {"/robot/pose", "/robot/driven", "/room", "/route", "/dose_map",
                             "/counts", "/events", "/sources"}
    for topic, (channel, schema) in channels.items():
        assert schema.name in FOXGLOVE_FIELDS, topic
        assert (schema.encoding, channel.message_encoding) == ("jsonschema", "json"), topic
        spec = json.loads(schema.data)
        assert spec["title"] == schema.name
        if schema.name in BINARY:  # Lichtblick decodes base64 only where the schema says so
            assert spec["properties"]["data"]["contentEncoding"] == "base64"


def test_every_message_validates_and_uses_foxglove_field_names(logged: dict[str, Any]) -> None:
    channels = logged["channels"]
    seen = set()
    for topic, _, message in logged["messages"]:
        schema = channels[topic][1]
        jsonschema.validate(message, json.loads(schema.data))
        assert set(message) <= FOXGLOVE_FIELDS[schema.name], topic
        for entity in message.get("entities", []):
            assert set(entity) <= SCENE_ENTITY_FIELDS, topic
        seen.add(topic)
    assert seen == set(channels)  # every channel has a message


def test_the_counts_and_times_are_the_missions(logged: dict[str, Any]) -> None:
    """The /counts points hold each counting interval's counts where it ended, at its robot time."""
    counts, times = [], []
    for topic, t_ns, message in logged["messages"]:
        if topic == "/counts":
            point = np.frombuffer(base64.b64decode(message["data"]), dtype=np.dtype(
                [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("counts", "<u4"),
                 ("rate_cps", "<f4")]))
            assert message["point_stride"] == point.dtype.itemsize
            counts.append(int(point["counts"][0]))
            times.append(t_ns / 1e9)
    rows = logged["rows"]
    assert counts == [int(r["counts"]) for r in rows]
    assert times == pytest.approx([float(r["t1"]) for r in rows], abs=0.05)
    assert sum(counts) == logged["report"]["measurements"]["counts"]


def test_the_dose_map_grid_decodes_to_the_rooms_cells(logged: dict[str, Any]) -> None:
    grids = [m for topic, _, m in logged["messages"] if topic == "/dose_map"]
    last = grids[-1]
    values = np.frombuffer(base64.b64decode(last["data"]), dtype="<f4")
    shape = logged["report"]["room"]["grid_shape"]
    assert values.size == shape[0] * shape[1] == last["column_count"] * shape[0]
    assert last["row_stride"] == 4 * last["column_count"]
    # every cell the robot counted in has a dose rate: none of the 9 cells is left empty
    assert np.isfinite(values).all() and (values > 0).all()
    assert len(grids) == len(logged["rows"])  # once per counting interval, not per state


def test_events_sources_and_metadata(logged: dict[str, Any]) -> None:
    report = logged["report"]
    events = [m["message"] for topic, _, m in logged["messages"] if topic == "/events"]
    assert events[0] == "simulated mission: no robot drove"
    assert f"verdict: {report['verdict']['status']}" in events
    assert any(e.endswith(": done") for e in events)
    texts = [t["text"] for topic, _, m in logged["messages"] if topic == "/sources"
             for e in m["entities"] for t in e["texts"]]
    assert len(texts) == len(report["sources"]) >= 1
    s = report["sources"][0]
    assert f"x = {s['x']:.2f} m, y = {s['y']:.2f} m" in texts[0]
    assert logged["metadata"]["radscan"]["simulated"] == "true"


@pytest.mark.parametrize("name", ["run.json", "no-such-folder/run.mcap"])
def test_a_bad_log_path_is_exit_code_2(tmp_path: Path, name: str,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["scan", "--no-db", "--log", str(tmp_path / name)])
    assert exc.value.code == 2
    assert "--log" in capsys.readouterr().err


def _state(**changes: Any) -> Any:
    """A hand-made live state of a 2 x 2 waypoint room (what the publisher would hand over)."""
    from radscan.core import Phase
    from radscan.live import MissionState

    fields: dict[str, Any] = dict(
        id="m1", phase=Phase.DRIVE, paused=False, t_s=0.0,
        pose={"x": 0.5, "y": 0.5, "theta": 0.0}, cov=[[1e-4, 0.0], [0.0, 1e-4]], v=0.1, w=0.0,
        route=[[0.5, 0.5], [1.0, 0.5]], driven=[], cells_required=4, cells_covered=1,
        blocked=[], counts=0, count_rate_cps=0.0, intervals=0,
        dose_map={"origin": [0.5, 0.5], "dx": 0.5, "dy": 0.5,
                  "values": [[None, None], [None, None]]},
        alarm=False, verdict=None, message="")
    fields.update(changes)
    return MissionState(**fields)


def _topics(messages: list[Any]) -> list[str]:
    return [topic for topic, _, _ in messages]


def test_each_state_adds_only_what_changed() -> None:
    from radscan.mcaplog import RoomView, Seen, state_messages

    room = RoomView(origin=(0.5, 0.5), dx=0.5, dy=0.5, shape=(2, 2), blocked=(),
                    bounds=(0.0, 1.5, 0.0, 1.5), detector_height_m=0.1)
    seen = Seen()
    first = state_messages(room, seen, _state())
    assert set(_topics(first)) == {"/robot/pose", "/room", "/route", "/events", "/robot/driven"}
    # the same state again: only the pose
    assert _topics(state_messages(room, seen, _state(t_s=0.5))) == ["/robot/pose"]
    # an interval closed: its point (7 counts) and the dose map; an alarm is one warning
    dose = {"origin": [0.5, 0.5], "dx": 0.5, "dy": 0.5, "values": [[2.4, None], [None, None]]}
    hot = _state(t_s=1.0, driven=[[0.5, 0.5], [0.6, 0.5]], counts=7, count_rate_cps=7.0,
                 intervals=1, dose_map=dose, alarm=True)
    out = state_messages(room, seen, hot)
    assert _topics(out) == ["/robot/pose", "/counts", "/dose_map", "/events"]
    point = np.frombuffer(base64.b64decode(out[1][2]["data"]), dtype="<f4")
    assert point[:3].tolist() == pytest.approx([0.6, 0.5, 0.1])
    assert np.frombuffer(base64.b64decode(out[1][2]["data"])[12:16], dtype="<u4")[0] == 7
    assert out[3][2]["level"] == 3 and out[3][2]["message"].startswith("alarm")
    assert out[0][1] == 1_000_000_000  # log time: the robot's 1.0 s
    # the alarm goes on: no second warning; a blocked cell found redraws the room
    again = state_messages(room, seen, _state(t_s=1.5, driven=hot.driven, counts=7,
                                              intervals=1, dose_map=dose, alarm=True,
                                              blocked=[[1, 1]]))
    assert _topics(again) == ["/robot/pose", "/room"]
    cubes = again[1][2]["entities"][1]["cubes"]
    assert [c["pose"]["position"]["x"] for c in cubes] == [1.0]


def test_a_resumed_missions_earlier_intervals_are_not_logged_as_new() -> None:
    from radscan.mcaplog import RoomView, Seen, state_messages

    room = RoomView(origin=(0.5, 0.5), dx=0.5, dy=0.5, shape=(2, 2), blocked=(),
                    bounds=(0.0, 1.5, 0.0, 1.5), detector_height_m=0.1)
    seen = Seen()
    resumed = _state(t_s=30.0, driven=[[0.5, 0.5]] * 31, counts=40, intervals=30)
    topics = _topics(state_messages(room, seen, resumed))
    assert "/counts" not in topics and "/dose_map" in topics
    later = _state(t_s=31.0, driven=[[0.5, 0.5]] * 32, counts=43, intervals=31)
    out = state_messages(room, seen, later)
    (counts,) = [m for topic, _, m in out if topic == "/counts"]
    assert np.frombuffer(base64.b64decode(counts["data"])[12:16], dtype="<u4")[0] == 3
