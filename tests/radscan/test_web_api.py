"""The web app's HTTP API and socket through FastAPI's TestClient, on a scripted stand-in mission.

The stand-in drives a point along a straight line in small wall-clock steps and honours pause,
resume, abort and emergency stop the way ``radscan.Mission`` does, so these tests check the
server (auth, validation, state, control, socket) fast and without the robot's physics; the
browser tests run the real mission.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from radscan.web import MissionSession, create_app
from radscan.web.auth import resolve_token
from radscan.web.errors import WebConfigError
from radscan.web.server import clicked_room, map_background

TOKEN = "test-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


class LineMission:
    """Moves x by 0.01 m per 5 ms step until x = 1; writes measurements.csv as it goes."""

    def __init__(self, scenario: dict[str, Any], out_dir: Path, on_state: Any) -> None:
        self.scenario, self.out_dir, self.on_state = scenario, out_dir, on_state
        self.x = 0.0
        self.wheels_stopped = False
        self.parked = threading.Event()
        """Set while the run waits for a resume: no step can happen until then."""
        self._go = threading.Event()
        self._go.set()
        self._halt = threading.Event()

    def run(self) -> None:
        self.out_dir.mkdir(parents=True)
        rows = []
        while self.x < 1.0 and not self._halt.is_set():
            if not self._go.is_set():
                self.parked.set()
            self._go.wait()
            self.parked.clear()
            if self._halt.is_set():
                break
            self.x += 0.01
            rows.append(f"{self.x:.2f}")
            (self.out_dir / "measurements.csv").write_text("\n".join(rows))
            self.on_state({"pose": {"x": self.x, "y": 0.5, "theta": 0.0}, "phase": "drive"})
            time.sleep(0.005)
        partial = "true" if self.x < 1.0 else "false"
        (self.out_dir / "report.json").write_text(f'{{"partial": {partial}}}')

    def pause(self) -> None:
        self._go.clear()

    def resume(self) -> None:
        self._go.set()

    def abort(self) -> None:
        self._halt.set()
        self._go.set()

    def emergency_stop(self) -> None:
        self.wheels_stopped = True
        self.abort()


@pytest.fixture
def made(tmp_path: Path) -> list[LineMission]:
    return []


@pytest.fixture
def client(tmp_path: Path, made: list[LineMission]) -> Any:
    def factory(scenario: dict[str, Any], out_dir: Path, on_state: Any) -> LineMission:
        made.append(LineMission(scenario, out_dir, on_state))
        return made[-1]

    session = MissionSession(factory, tmp_path / "runs",
                             describe=lambda m: {"room": {"bounds": (0, 1, 0, 1)}})
    report = tmp_path / "report.html"
    report.write_text("<html>report 7</html>")
    surveys = [{"id": "m-7", "status": "clean", "out_dir": "/srv", "report_html": str(report)}]
    app = create_app(session, TOKEN, default_scenario={"trigger": 0.15}, surveys=lambda: surveys)
    with TestClient(app) as c:
        c.session = session  # type: ignore[attr-defined]
        yield c


def wait_for(predicate: Any, hang_s: float = 60.0) -> None:
    """Poll until ``predicate()``; ``hang_s`` only ends a run that would otherwise hang.

    The conditions need a small fraction of it on any machine, so no result depends on the
    machine's speed.
    """
    deadline = time.monotonic() + hang_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"condition not reached within {hang_s} s: the test hangs")
        time.sleep(0.01)


def test_page_is_served_without_token_and_loads_nothing_from_the_network(client: Any) -> None:
    page = client.get("/")
    assert page.status_code == 200 and "<canvas" in page.text
    assert "http://" not in page.text and "https://" not in page.text
    assert "default-src 'none'" in page.headers["content-security-policy"]


def test_every_api_route_refuses_without_the_right_token(
    client: Any, caplog: pytest.LogCaptureFixture
) -> None:
    paths = client.app.openapi()["paths"]  # every HTTP route, so a new one cannot be missed
    routes = [(method.upper(), path.replace("{survey_id}", "m-7"))
              for path, methods in paths.items() for method in methods]
    assert len(routes) == 11 and all(path.startswith("/api/") for _, path in routes)
    for method, path in routes:
        with caplog.at_level(logging.WARNING, logger="radscan.web.auth"):
            caplog.clear()
            missing = client.request(method, path, json={})
            wrong = client.request(method, path, json={}, headers={"Authorization": "Bearer no"})
        assert missing.status_code == 401 and wrong.status_code == 401, path
        assert missing.headers["www-authenticate"] == "Bearer"
        assert sum(f"refused {method} {path}" in r.getMessage() for r in caplog.records) == 2
    assert client.session.state()["status"] == "idle"  # nothing started or changed


def test_start_runs_default_scenario_and_state_follows_the_pose(
    client: Any, made: list[LineMission]
) -> None:
    assert client.get("/api/state", headers=AUTH).json()["pose"] is None
    assert client.get("/api/scenario", headers=AUTH).json() == {"trigger": 0.15}
    started = client.post("/api/mission/start", json={}, headers=AUTH)
    assert started.status_code == 200
    assert made[0].scenario == {"trigger": 0.15}
    wait_for(lambda: client.session.state()["status"] == "finished")
    state = client.get("/api/state", headers=AUTH).json()
    assert state["pose"]["x"] == pytest.approx(1.0)
    assert set(state["pose"]) == {"x", "y", "theta"}
    assert state["room"] == {"bounds": [0, 1, 0, 1]}  # the mission's fixed facts, as JSON
    assert (Path(started.json()["out_dir"]) / "report.json").read_text() == '{"partial": false}'


def test_partial_scenario_is_laid_over_the_default(client: Any, made: list[LineMission]) -> None:
    body = {"room": {"width_m": 4, "height_m": 3, "dx_m": 0.5, "dy_m": 0.5, "start": [0, 0]},
            "waypoints": [[0.5, 0.5], [1.5, 0.5]]}
    assert client.post("/api/mission/start", json=body, headers=AUTH).status_code == 200
    assert made[0].scenario == {
        "trigger": 0.15,
        "room": {"width_m": 4.0, "height_m": 3.0, "cell_dx_m": 0.5, "cell_dy_m": 0.5,
                 "blocked": [], "hidden": [], "start": [0, 0]},
        "waypoints": [[0.5, 0.5], [1.5, 0.5]],
    }


@pytest.mark.parametrize(
    ("body", "field"),
    [({"trigger": -1}, "trigger"), ({"room": {"width_m": 4}}, "height_m"),
     ({"room": {"width_m": 4, "height_m": 4, "map": "/etc/passwd"}}, "map"),
     ({"waypoints": [[0, 0]]}, "waypoints"), ({"sources": [{"x": 1, "y": 1}]}, "strength"),
     ({"trigger": "NaN"}, "trigger"), ({"speed": 3}, "speed"),
     ({"room": {"width_m": 4, "height_m": 4, "dx_m": 0.5}}, "both dx_m and dy_m"),
     ({"room": {"width_m": 4, "height_m": 4, "cell_m": 0.5, "dy_m": 0.6}}, "both dx_m and dy_m"),
     ({"room": {"width_m": 4, "height_m": 4, "dx_m": 0.5, "dy_m": 0.01}}, "dy_m"),
     ({"room": {"width_m": 4, "height_m": 4}}, "cell_m")],
)
def test_bad_scenarios_are_refused_naming_the_field(client: Any, body: Any, field: str) -> None:
    reply = client.post("/api/mission/start", json=body, headers=AUTH)
    assert reply.status_code == 422
    assert field in str(reply.json()["detail"])
    assert client.session.state()["status"] == "idle"


def test_pause_resume_and_a_second_start_conflicts(client: Any, made: list[LineMission]) -> None:
    client.post("/api/mission/start", json={}, headers=AUTH)
    assert client.post("/api/mission/start", json={}, headers=AUTH).status_code == 409
    assert client.post("/api/mission/pause", headers=AUTH).status_code == 200
    wait_for(made[0].parked.is_set)
    x = made[0].x
    time.sleep(0.1)  # the time a running mission takes 20 steps in
    assert made[0].x == x  # paused: no step
    assert client.post("/api/mission/resume", headers=AUTH).status_code == 200
    wait_for(lambda: made[0].x > x)


def test_stop_aborts_and_leaves_measurements_and_partial_report(
    client: Any, made: list[LineMission]
) -> None:
    out_dir = Path(client.post("/api/mission/start", json={}, headers=AUTH).json()["out_dir"])
    wait_for(lambda: made and made[0].x > 0.1)
    assert client.post("/api/mission/stop", headers=AUTH).status_code == 200
    wait_for(lambda: client.session.state()["status"] == "finished")
    assert made[0].x < 1.0
    assert (out_dir / "measurements.csv").read_text().count("\n") >= 9
    assert (out_dir / "report.json").read_text() == '{"partial": true}'


def test_control_without_mission_conflicts_but_estop_is_never_refused(client: Any) -> None:
    for action in ("pause", "resume", "stop"):
        reply = client.post(f"/api/mission/{action}", headers=AUTH)
        assert reply.status_code == 409 and "none is running" in reply.json()["detail"]
    reply = client.post("/api/mission/estop", headers=AUTH)
    assert reply.json() == {"ok": True, "was_running": False}


def test_estop_reaches_the_mission_before_the_reply(client: Any, made: list[LineMission]) -> None:
    client.post("/api/mission/start", json={}, headers=AUTH)
    wait_for(lambda: made[0].x > 0.05)
    assert not made[0].wheels_stopped
    reply = client.post("/api/mission/estop", headers=AUTH)
    assert reply.json() == {"ok": True, "was_running": True}
    assert made[0].wheels_stopped
    wait_for(lambda: client.session.state()["status"] == "finished")


def test_socket_needs_the_token(client: Any) -> None:
    with pytest.raises(WebSocketDisconnect) as refused, client.websocket_connect("/api/ws"):
        pass
    assert refused.value.code == 1008
    with pytest.raises(WebSocketDisconnect), client.websocket_connect(
        "/api/ws", subprotocols=["radscan", "bearer.wrong-token-0123456"]
    ):
        pass


def test_socket_pushes_states_and_closing_it_does_not_stop_the_scan(
    client: Any, made: list[LineMission]
) -> None:
    with client.websocket_connect("/api/ws", subprotocols=["radscan", f"bearer.{TOKEN}"]) as ws:
        assert ws.accepted_subprotocol == "radscan"
        assert ws.receive_json()["status"] == "idle"
        client.post("/api/mission/start", json={}, headers=AUTH)
        seen = [ws.receive_json() for _ in range(3)]
    assert all(s["pose"] is None or s["pose"]["y"] == 0.5 for s in seen)
    assert [s["seq"] for s in seen] == sorted(s["seq"] for s in seen)
    x = made[0].x
    wait_for(lambda: client.session.state()["status"] == "finished")
    assert made[0].x == pytest.approx(1.0) and made[0].x > x


def test_socket_accepts_the_header_too(client: Any) -> None:
    with client.websocket_connect("/api/ws", headers=AUTH) as ws:
        assert ws.receive_json()["status"] == "idle"


def test_surveys_list_hides_server_paths_and_serves_reports(client: Any) -> None:
    assert client.get("/api/surveys", headers=AUTH).json() == [{"id": "m-7", "status": "clean"}]
    assert client.get("/api/surveys/m-7/report", headers=AUTH).text == "<html>report 7</html>"
    assert client.get("/api/surveys/m-8/report", headers=AUTH).status_code == 404
    assert client.get("/api/surveys/..%2Fetc/report", headers=AUTH).status_code in (404, 422)


def test_token_rules() -> None:
    token, generated = resolve_token("127.0.0.1", {})
    assert generated and len(token) >= 16
    with pytest.raises(WebConfigError, match="host: '192.168.1.5' is not a loopback"):
        resolve_token("192.168.1.5", {})
    assert resolve_token("192.168.1.5", {"RADSCAN_TOKEN": TOKEN}) == (TOKEN, False)
    with pytest.raises(WebConfigError, match="token: must be 16 to 256"):
        resolve_token("127.0.0.1", {"RADSCAN_TOKEN": "short"})


def test_map_background_covers_the_map_at_its_scale() -> None:
    from importlib import resources

    ward = resources.files("covplan") / "data/maps/ward.yaml"
    back = map_background({"room": {"map": str(ward), "cell_m": 0.5}})
    assert back is not None and map_background({"room": {"width_m": 4}}) is None
    assert back["origin"] == [-0.5, -0.5]
    assert (back["width_m"], back["height_m"]) == pytest.approx((220 * 0.05, 180 * 0.05))
    assert len(back["rows"]) == 180 and {len(r) for r in back["rows"]} == {220}
    assert {"0", "1"} == set("".join(back["rows"]))


def test_clicked_waypoints_must_sit_on_free_waypoints() -> None:
    import covplan

    grid = covplan.Grid.from_ascii("...\n.#.\n...", dx=0.5, dy=0.5, origin=(0.5, 0.5))
    room = clicked_room({"room": {}}, [[0.5, 0.5], [1.0, 0.5], [1.5, 0.5], [1.0, 0.5]], grid)
    assert (room["room"]["start"], room["room"]["goal"]) == ([0, 0], [0, 2])
    assert sorted(map(tuple, room["room"]["blocked"])) == [(1, 0), (1, 1), (1, 2), (2, 0),
                                                           (2, 1), (2, 2)]
    with pytest.raises(WebConfigError, match=r"waypoints\[1\]: \[1.0, 1.0\] is not within"):
        clicked_room({"room": {}}, [[0.5, 0.5], [1.0, 1.0]], grid)  # the blocked centre
    with pytest.raises(WebConfigError, match=r"waypoints\[0\]: \[0.2, 0.5\] is not within"):
        clicked_room({"room": {}}, [[0.2, 0.5], [1.0, 0.5]], grid)  # off the grid
    with pytest.raises(WebConfigError, match="at least two different"):
        clicked_room({"room": {}}, [[0.5, 0.5], [0.55, 0.5]], grid)


def test_serve_refuses_a_bad_host_port_or_robot_before_listening(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import argparse

    from radscan.web import server

    parser = argparse.ArgumentParser()
    server.add_arguments(parser)
    monkeypatch.delenv("RADSCAN_TOKEN", raising=False)
    with pytest.raises(WebConfigError, match="host: '10.0.0.7' is not a loopback address"):
        server.main(parser.parse_args(["--sim", "--host", "10.0.0.7"]))
    with pytest.raises(WebConfigError, match="port: must be in 1..65535, got 70000"):
        server.main(parser.parse_args(["--sim", "--port", "70000"]))
    with pytest.raises(WebConfigError, match=r"robot: give --sim .* or --robot FILE"):
        server.main(parser.parse_args([]))


def test_the_real_mission_pauses_and_an_abort_leaves_measurements_and_a_partial_report(
    tmp_path: Path,
) -> None:
    import json

    from radscan.web.server import build_app

    scenario = tmp_path / "room.json"
    scenario.write_text(json.dumps({"room": {"width_m": 3.0, "height_m": 3.0, "cell_m": 0.5},
                                    "trigger": 0.15, "speed_mps": 0.2}))
    app = build_app(TOKEN, db=tmp_path / "s.sqlite", out=tmp_path / "runs", speedup=20.0,
                    scenario=scenario, seed=0)
    with TestClient(app) as client:
        def state() -> dict[str, Any]:
            return client.get("/api/state", headers=AUTH).json()

        assert client.post("/api/mission/start", json={}, headers=AUTH).status_code == 200
        wait_for(lambda: state().get("phase") == "drive" and state()["t_s"] > 3)
        assert client.post("/api/mission/pause", headers=AUTH).status_code == 200
        wait_for(lambda: state()["paused"] and state()["v"] == 0)
        held = state()["pose"]
        time.sleep(0.5)  # 10 s of robot time: driving, 2 m; paused, the UWB fixes jitter the EKF
        now = state()["pose"]
        assert math.dist((now["x"], now["y"]), (held["x"], held["y"])) < 0.05
        assert client.post("/api/mission/resume", headers=AUTH).status_code == 200
        assert client.post("/api/mission/stop", headers=AUTH).status_code == 200
        wait_for(lambda: state()["status"] == "finished")
        final = state()
        assert final["phase"] == "aborted"
        out_dir = Path(final["out_dir"])
        rows = (out_dir / "measurements.csv").read_text().strip().splitlines()
        assert rows[0] == "t0,t1,x0,y0,x1,y1,counts" and len(rows) > 3
        report = json.loads((out_dir / "report.json").read_text())
        assert report["outcome"] == "aborted"
        assert report["coverage"]["cells_visited"] < report["coverage"]["cells_required"]
        (survey,) = client.get("/api/surveys", headers=AUTH).json()
        assert survey["id"] == final["mission_id"] and survey["outcome"] == "aborted"
        assert "out_dir" not in survey
        page = client.get(f"/api/surveys/{survey['id']}/report", headers=AUTH)
        assert page.status_code == 200 and final["mission_id"] in page.text


def test_a_scan_from_a_grid_with_dx_unlike_dy_runs_the_real_mission(tmp_path: Path) -> None:
    import json

    from radscan.web.server import build_app

    scenario = tmp_path / "room.json"
    scenario.write_text(json.dumps({"room": {"width_m": 2.0, "height_m": 2.0, "cell_m": 0.5},
                                    "trigger": 0.15, "speed_mps": 0.2, "timing": "constant"}))
    app = build_app(TOKEN, db=tmp_path / "s.sqlite", out=tmp_path / "runs", speedup=100.0,
                    scenario=scenario, seed=0)
    body = {"room": {"width_m": 2.0, "height_m": 1.6, "dx_m": 0.5, "dy_m": 0.4}}
    with TestClient(app) as client:
        def state() -> dict[str, Any]:
            return client.get("/api/state", headers=AUTH).json()

        assert client.get("/api/mission/report", headers=AUTH).status_code == 404  # none yet
        assert client.post("/api/mission/start", json=body, headers=AUTH).status_code == 200
        wait_for(lambda: state()["status"] == "finished", 120)
        final = state()
        room = final["room"]
        assert (room["dx"], room["dy"], room["origin"]) == (0.5, 0.4, [0.5, 0.4])
        assert room["bounds"] == [0.0, 2.0, 0.0, 1.6]
        report = json.loads((Path(final["out_dir"]) / "report.json").read_text())
        assert report["outcome"] == "done"
        assert report["coverage"]["cells_visited"] == report["coverage"]["cells_required"] == 9
        # the page's verdict banner and sources come from the report, without server paths
        summary = client.get("/api/mission/report", headers=AUTH).json()
        assert summary["verdict"]["status"] == report["verdict"]["status"]
        assert ([(s["x"], s["y"], s["strength"]) for s in summary["sources"]]
                == [(s["x"], s["y"], s["strength"]) for s in report["sources"]])
        assert summary["simulated"] is True and "out_dir" not in json.dumps(summary)
        # the colour scale: the default detector's background (0.1 uSv/h) to what it reads, 0.1 m
        # up, from a trigger-level source half the smaller spacing (0.4 m) away on the floor
        background, height = 0.1, 0.1
        scale = final["dose_scale"]
        assert scale["low_usv_h"] == pytest.approx(background)
        assert scale["high_usv_h"] == pytest.approx(background + 0.15 / (0.2**2 + height**2))


def test_serve_log_writes_each_missions_mcap_log_and_replaces_none(tmp_path: Path) -> None:
    import base64
    import csv
    import json

    import numpy as np

    from radscan.web.server import build_app
    from tests.radscan.test_mcaplog import read_mcap

    scenario = tmp_path / "room.json"
    scenario.write_text(json.dumps({"room": {"width_m": 2.0, "height_m": 2.0, "cell_m": 0.5},
                                    "trigger": 0.15, "speed_mps": 0.2, "timing": "constant",
                                    "second_pass": False,
                                    "sources": [{"x": 1.4, "y": 0.6, "strength": 0.3}]}))
    earlier = tmp_path / "run.mcap"
    earlier.write_bytes(b"an earlier server's log")
    app = build_app(TOKEN, db=tmp_path / "s.sqlite", out=tmp_path / "runs", speedup=100.0,
                    scenario=scenario, seed=0, log=earlier)
    folders = []
    with TestClient(app) as client:
        def state() -> dict[str, Any]:
            return client.get("/api/state", headers=AUTH).json()

        for _ in range(2):
            assert client.post("/api/mission/start", json={}, headers=AUTH).status_code == 200
            wait_for(lambda: state()["status"] == "finished", 120)
            folders.append(Path(state()["out_dir"]))
    assert earlier.read_bytes() == b"an earlier server's log"
    assert not (tmp_path / "run-4.mcap").exists()
    dtype = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("counts", "<u4"),
                      ("rate_cps", "<f4")])
    for name, folder in zip(["run-2.mcap", "run-3.mcap"], folders, strict=True):
        schemas, messages = read_mcap(tmp_path / name)
        assert set(schemas.values()) <= {"foxglove.PoseInFrame", "foxglove.PosesInFrame",
                                         "foxglove.SceneUpdate", "foxglove.Grid",
                                         "foxglove.PointCloud", "foxglove.Log"}
        with (folder / "measurements.csv").open() as f:
            rows = list(csv.DictReader(f))
        counts = [int(np.frombuffer(base64.b64decode(m["data"]), dtype=dtype)["counts"][0])
                  for topic, _, m in messages if topic == "/counts"]
        assert counts == [int(r["counts"]) for r in rows] and len(rows) > 3  # this mission's
        report = json.loads((folder / "report.json").read_text())
        events = [m["message"] for topic, _, m in messages if topic == "/events"]
        assert f"verdict: {report['verdict']['status']}" in events
        assert any(e == f"mission {report['mission_id']}: done" for e in events)
        (sources,) = [m for topic, _, m in messages if topic == "/sources"]
        assert len(sources["entities"][0]["spheres"]) == len(report["sources"])


def test_serve_log_must_be_an_mcap_file_in_a_folder_that_exists(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from radscan.cli import main

    for name in ("run.json", "no-such-folder/run.mcap"):
        with pytest.raises(SystemExit) as exc:
            main(["serve", "--sim", "--log", str(tmp_path / name)])
        assert exc.value.code == 2
        assert "--log" in capsys.readouterr().err
