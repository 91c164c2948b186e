"""A department in one mission (radscan.department): the rooms' checks, the order and drives
between them, and a small department surveyed end to end."""

from __future__ import annotations

import copy
import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from radscan.cli import main
from radscan.department import (
    DepartmentMission,
    load_department,
    plan_department,
    room_data,
    run_department,
)
from radscan.errors import ScenarioError
from radscan.scenario import load_scenario


@pytest.fixture
def dept() -> dict[str, Any]:
    """The shipped department scenario as a dict (map path made absolute)."""
    return copy.deepcopy(load_department("department").data)


def _small(data: dict[str, Any]) -> dict[str, Any]:
    """Two rooms of four waypoints each (corners of the injection room and uptake 1, by their
    doors), at constant speed, a strong source in one: a department scanned in half a minute."""
    data["rooms"] = [
        {"name": "left", "polygon": [[1.5, 2.0], [2.5, 2.0], [2.5, 3.0], [1.5, 3.0]]},
        {"name": "right", "polygon": [[5.0, 2.0], [6.0, 2.0], [6.0, 3.0], [5.0, 3.0]],
         "trigger": 0.2},
    ]
    data.update(timing="constant", second_pass=False, speed_mps=0.05,
                sources=[{"x": 5.5, "y": 2.5, "strength": 3.0}])
    return data


def test_shipped_department_rooms_are_disjoint_and_reached() -> None:
    d = load_department("department")
    assert len(d.rooms) >= 4
    masks = np.array([r.cells for r in d.rooms])
    assert (masks.sum(axis=0) <= 1).all()  # no waypoint in two rooms
    assert all(r.cells.sum() >= 20 and r.doors for r in d.rooms)
    plan = plan_department(d)
    assert sorted(plan.order) == list(range(len(d.rooms)))
    grid = d.scenario.room.grid
    at = d.scenario.room.start
    for k, door, walk in zip(plan.order, plan.doors, plan.transits, strict=True):
        assert tuple(walk[0]) == at and tuple(walk[-1]) == door
        assert d.rooms[k].cells[door]
        steps = np.abs(np.diff(walk, axis=0)).sum(axis=1)
        assert (steps == 1).all() and all(grid.free[tuple(c)] for c in walk)
        # the drive lies in the corridor: only its ends, the doors, are in rooms
        assert not masks[:, walk[1:-1, 0], walk[1:-1, 1]].any()
        at = door
    assert all(t > 0 for t in plan.transit_s)


def test_room_scenario_is_the_room_alone(dept: dict[str, Any]) -> None:
    d = load_department(dept)
    plan = plan_department(d)
    k = plan.order[1]
    s = load_scenario(room_data(d, k, plan.doors[1]))
    assert (s.room.grid.free == d.rooms[k].cells).all()
    assert s.room.bounds == d.rooms[k].bounds
    assert s.room.start == s.room.goal == plan.doors[1]
    assert s.trigger == d.rooms[k].trigger


@pytest.mark.parametrize(("change", "message"), [
    (lambda r: r[0]["polygon"].__setitem__(2, [30.0, 5.0]),
     "rooms[0] 'injection room': polygon corner [30, 5] lies outside the map"),
    (lambda r: r[1]["polygon"].__setitem__(0, [3.0, 2.0]),
     "rooms[0] 'injection room' and rooms[1] 'uptake 1' overlap"),
    (lambda r: r.append({"name": "wall", "polygon": [[3.5, 2.0], [3.65, 2.0], [3.65, 5.0]]}),
     "rooms[4] 'wall': no free waypoint"),
    (lambda r: r[2].__setitem__("name", "uptake 1"), "'uptake 1' is given twice"),
    (lambda r: r[0].__setitem__("trigger", -1), "trigger must be a positive number"),
    (lambda r: r[0].__setitem__("polygon", [[0, 0], [1, 1]]), "at least 3 [x, y] corners"),
])
def test_bad_rooms_are_refused(dept: dict[str, Any], change: Any, message: str) -> None:
    change(dept["rooms"])
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[").replace("(", r"\(")):
        load_department(dept)


def test_rooms_need_a_map() -> None:
    with pytest.raises(ScenarioError, match="rooms need a map room"):
        load_department({"room": {"width_m": 2.0, "height_m": 2.0, "cell_m": 0.5},
                         "trigger": 0.1, "rooms": []})


def test_cli_bad_rooms_exit_2_and_write_nothing(dept: dict[str, Any], tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    dept["rooms"][1]["polygon"][0] = [3.0, 2.0]
    scenario = tmp_path / "dept.json"
    scenario.write_text(json.dumps(dept))
    out = tmp_path / "out"
    code = main(["scan", "--scenario", str(scenario), "--out", str(out), "--no-db", "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "overlap" in err[0]
    assert not out.exists()


def test_small_department_end_to_end(dept: dict[str, Any], tmp_path: Path,
                                     caplog: pytest.LogCaptureFixture) -> None:
    heard: list[Any] = []
    mission = DepartmentMission(_small(dept), tmp_path / "out", seed=4,
                                on_alarm=lambda alarm: heard.append(mission.rooms_status()))
    with caplog.at_level(logging.ERROR, logger="radscan.department"):
        report = mission.run()
    # the alarm comes as soon as the contaminated room ends, the status of each room with it
    assert heard == [[{"name": "left", "status": "undetermined"},
                      {"name": "right", "status": "contaminated"}]]
    data = json.loads((tmp_path / "out" / "report.json").read_text())
    assert data == report.data
    rooms = {r["name"]: r for r in data["rooms"]}
    assert set(rooms) == {"left", "right"}
    assert rooms["right"]["verdict"]["status"] == "contaminated"
    assert rooms["left"]["verdict"]["status"] != "contaminated"
    assert rooms["right"]["trigger"] == 0.2
    (src,) = rooms["right"]["sources"]
    assert abs(src["x"] - 5.5) < 0.2 and abs(src["y"] - 2.5) < 0.2
    assert data["verdict"]["status"] == "contaminated" and data["outcome"] == "done"
    assert [a["room"] for a in data["alarms"]] == ["right"]
    assert rooms["left"]["verdict"]["status"] == "undetermined"  # seeded: 4 waypoints in 46 s
    assert "ALARM: right is contaminated" in caplog.text
    for r in data["rooms"]:
        assert {"verdict", "sources", "coverage"} <= set(r)
        assert r["coverage"]["cells_visited"] == r["coverage"]["cells_required"] == 4
        room_report = json.loads((tmp_path / "out" / r["folder"] / "report.json").read_text())
        assert room_report["verdict"] == r["verdict"]  # each room's record is its own mission's
    robot = sum(r["duration_s"] + r["transit_in"]["duration_s"] for r in data["rooms"])
    assert data["duration_s"] == pytest.approx(robot)
    page = (tmp_path / "out" / "report.html").read_text()
    assert page.index("<h2>Summary</h2>") < page.index("1. left") < page.index("2. right")
    if rooms["left"]["verdict"]["status"] == "undetermined":  # its places are named
        x, y = rooms["left"]["verdict"]["undetermined"][0]
        assert f"({x:.2f}, {y:.2f})" in page


def test_a_department_scan_logs_every_room_on_one_clock(dept: dict[str, Any],
                                                       tmp_path: Path) -> None:
    """``scan --log`` of a department: each room's counting intervals, on the department's
    robot time (the rooms before and the drives between rooms counted), and the sources."""
    import base64
    import csv

    from tests.radscan.test_mcaplog import read_mcap

    scenario = tmp_path / "dept.json"
    scenario.write_text(json.dumps(_small(dept)))
    path = tmp_path / "run.mcap"
    assert main(["scan", "--scenario", str(scenario), "--out", str(tmp_path / "out"),
                 "--seed", "4", "--no-db", "--quiet", "--log", str(path)]) == 0
    data = json.loads((tmp_path / "out" / "report.json").read_text())
    schemas, messages = read_mcap(path)
    assert schemas["/counts"] == "foxglove.PointCloud"
    dtype = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("counts", "<u4"),
                      ("rate_cps", "<f4")])
    logged = [(t / 1e9, int(np.frombuffer(base64.b64decode(m["data"]), dtype=dtype)["counts"][0]))
              for topic, t, m in messages if topic == "/counts"]
    expected, begun = [], 0.0
    for r in data["rooms"]:
        begun += r["transit_in"]["duration_s"]
        with (tmp_path / "out" / r["folder"] / "measurements.csv").open() as f:
            expected += [(begun + float(row["t1"]), int(row["counts"]))
                         for row in csv.DictReader(f)]
        begun += r["duration_s"]
    assert [c for _, c in logged] == [c for _, c in expected] and len(expected) > 8
    assert [t for t, _ in logged] == pytest.approx([t for t, _ in expected], abs=0.05)
    events = [m["message"] for topic, _, m in messages if topic == "/events"]
    assert [e for e in events if e.startswith("verdict: ")] == [
        f"verdict: {r['verdict']['status']}" for r in data["rooms"]]
    (sources,) = [m for topic, _, m in messages if topic == "/sources"]
    assert len(sources["entities"][0]["spheres"]) == len(data["sources"]) == 1


def test_department_out_dir_is_not_overwritten(dept: dict[str, Any], tmp_path: Path) -> None:
    (tmp_path / "report.json").write_text("{}")
    from radscan.errors import OutDirError

    with pytest.raises(OutDirError, match="never overwritten"):
        run_department(_small(dept), tmp_path, seed=0)


def test_a_plain_mission_refuses_a_department(dept: dict[str, Any], tmp_path: Path) -> None:
    from radscan.mission import Mission

    with pytest.raises(ScenarioError, match="survey it as a department"):
        Mission(dept, tmp_path / "out")


def test_the_web_page_runs_a_department_with_each_rooms_status(dept: dict[str, Any],
                                                              tmp_path: Path) -> None:
    pytest.importorskip("fastapi", reason="needs the web extra")
    from fastapi.testclient import TestClient

    from radscan.web.server import build_app
    from tests.radscan.test_web_api import wait_for

    token = "test-token-0123456789"
    auth = {"Authorization": f"Bearer {token}"}
    scenario = tmp_path / "dept.json"
    scenario.write_text(json.dumps(_small(dept)))
    app = build_app(token, db=tmp_path / "s.sqlite", out=tmp_path / "runs", speedup=200.0,
                    scenario=scenario, seed=4)
    with TestClient(app) as client:
        def state() -> dict[str, Any]:
            return client.get("/api/state", headers=auth).json()

        assert client.post("/api/mission/start", json={}, headers=auth).status_code == 200
        seen: list[list[dict[str, str]]] = []

        def finished() -> bool:
            now = state()
            if now.get("rooms"):
                seen.append(now["rooms"])
            return bool(now["status"] != "running")

        wait_for(finished, 300)
        final = state()
        assert final["status"] == "finished"
        assert {"name": "left", "status": "surveying"} in seen[0]  # live, room by room
        assert final["rooms"][0] == {"name": "left", "status": "undetermined"}
        report = client.get("/api/mission/report", headers=auth).json()
        assert report["verdict"]["status"] == "contaminated"


@pytest.mark.browser
def test_the_operator_page_lists_each_rooms_status(dept: dict[str, Any], tmp_path: Path) -> None:
    sync_api = pytest.importorskip("playwright.sync_api", reason="needs playwright (dev extra)")
    pytest.importorskip("uvicorn", reason="needs uvicorn (the web extra)")
    import shutil

    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("Debian's chromium is not installed")
    from radscan.web.server import build_app
    from tests.radscan.serving import served

    token = "browser-test-token-0123"
    scenario = tmp_path / "dept.json"
    scenario.write_text(json.dumps(_small(dept)))
    app = build_app(token, db=tmp_path / "s.sqlite", out=tmp_path / "runs", speedup=50.0,
                    scenario=scenario, seed=4)
    with served(app) as port, sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        page.goto(f"http://127.0.0.1:{port}/#token={token}")
        page.wait_for_selector("#link.ok", timeout=10_000)
        page.click("#start")
        page.wait_for_function("() => /left: surveying/.test(document.querySelector('#live')"
                               ".innerText)", timeout=120_000)
        assert "right: waiting" in page.inner_text("#live")
        page.wait_for_function("() => /right: contaminated/.test(document.querySelector("
                               "'#live').innerText)", timeout=240_000)
        assert "left: undetermined" in page.inner_text("#live")
        browser.close()


def test_the_ward_maps_room_file_is_one_room() -> None:
    from importlib import resources

    ward = resources.files("covplan") / "data/maps/ward.yaml"
    d = load_department({"room": {"map": str(ward), "cell_m": 0.5}, "trigger": 0.15,
                         "rooms": "ward-rooms.json"})
    (room,) = d.rooms
    grid = d.scenario.room.grid
    outside = np.argwhere(grid.free & ~room.cells)
    # every free waypoint but the bit of corridor the lidar saw through the door is the ward's
    assert room.name == "four-bed ward" and room.cells.sum() > 100
    assert len(outside) > 0 and (grid.to_world(outside)[:, 1] < 0.15).all()
    assert plan_department(d).order == (0,)


def test_the_plan_figure_draws_the_maps_walls_under_the_rooms_and_drives() -> None:
    import re

    from covplan.maps import known_free, read_image, read_map_yaml
    from radscan.department import PLAN_WIDTH_PX, _plan_svg

    d = load_department("department")
    plan = plan_department(d)
    grid = d.scenario.room.grid
    rooms = [{"name": d.rooms[k].name, "order": n, "polygon": [list(p) for p in d.rooms[k].polygon],
              "bounds": list(d.rooms[k].bounds), "verdict": {"status": "clean"},
              "transit_in": {"xy": grid.to_world(walk).tolist()}}
             for n, (k, walk) in enumerate(zip(plan.order, plan.transits, strict=True), 1)]
    svg = _plan_svg({"room": {"map": d.data["room"]["map"], "bounds": [0, 1, 0, 1]},
                     "rooms": rooms})
    meta = read_map_yaml(d.data["room"]["map"])
    pixels, white = read_image(meta.image)
    solid = ~known_free(pixels, white, meta)
    # every pixel the map does not call free is in the walls' path, once
    (path,) = re.findall(r"<path d='([^']*)' fill='#555'", svg)
    widths = [float(w) for w in re.findall(r"h(\d+\.\d+)v", path)]
    pixel_px = PLAN_WIDTH_PX / solid.shape[1]
    assert sum(widths) / pixel_px == pytest.approx(solid.sum(), rel=1e-3)
    assert len(widths) == sum(np.count_nonzero(np.diff(np.r_[0, row.astype(int), 0]) == 1)
                              for row in solid)
    # the walls first, under the rooms; a numbered door disc per room; the map's extent
    assert svg.index("<path") < svg.index("<polygon") < svg.index("<polyline")
    for n, room in enumerate(rooms, 1):
        assert f">{n}</text>" in svg and room["name"] in svg
    assert "x -0.5 to 14.5 m, y -0.5 to 6.5 m" in svg


def test_a_department_scan_killed_in_a_room_resumes_from_that_room(
        dept: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Killed (SIGKILL) while surveying its second room, ``scan --resume DIR`` keeps the first
    room's report, goes on in the second from its checkpoint and ends as the uninterrupted
    department scan does."""
    import os
    import signal
    import subprocess
    import sys

    from tests.radscan.test_resume import _rows
    from tests.radscan.test_web_api import wait_for

    data = _small(dept)
    reference = run_department(copy.deepcopy(data), tmp_path / "ref", seed=4).data
    scenario = tmp_path / "dept.json"
    scenario.write_text(json.dumps(data))
    out = tmp_path / "killed"
    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=str(root), RADSCAN_PDF="off")
    proc = subprocess.Popen([sys.executable, "-m", "radscan", "scan", "--scenario",
                             str(scenario), "--out", str(out), "--seed", "4", "--no-db",
                             "--quiet", "--speedup", "8"], cwd=root, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    second = out / "rooms" / "02-right"
    try:  # killed once the second room has a checkpoint and two counting intervals
        wait_for(lambda: proc.poll() is not None or (
            (second / "checkpoint.pkl").exists() and len(_rows(second / "measurements.csv")) >= 2),
            240)
        assert proc.poll() is None, "the scan ended before it could be killed; slow it down"
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    assert not (out / "report.json").exists() and not (second / "report.json").exists()
    first_report = (out / "rooms" / "01-left" / "report.json").read_bytes()
    kept = _rows(second / "measurements.csv")
    want = _rows(tmp_path / "ref" / "rooms" / "02-right" / "measurements.csv")
    assert kept == want[:len(kept)] and len(kept) < len(want)

    assert main(["scan", "--resume", str(out), "--no-db", "--quiet"]) == 0
    assert (out / "rooms" / "01-left" / "report.json").read_bytes() == first_report  # kept
    assert _rows(second / "measurements.csv") == want  # nothing lost, nothing twice
    data_out = json.loads((out / "report.json").read_text())
    assert [(r["name"], r["verdict"]["status"], r["sources"]) for r in data_out["rooms"]] == [
        (r["name"], r["verdict"]["status"], r["sources"]) for r in reference["rooms"]]
    assert data_out["duration_s"] == pytest.approx(reference["duration_s"])
    assert [a["room"] for a in data_out["alarms"]] == ["right"]
    # a department scan that ended is not resumed
    capsys.readouterr()
    assert main(["scan", "--resume", str(out), "--no-db", "--quiet"]) == 2
    assert "the department scan ended" in capsys.readouterr().err
