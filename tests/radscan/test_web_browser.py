"""The page in Debian's Chromium (Playwright), on `radscan serve`'s app with the real mission.

A scan started from the page moves the robot on the canvas, the emergency stop stops it and says
so, closing the page does not, and the API refuses the page without the token; a wrong token is
named as such. A finished scan's verdict is a banner with its sources, drawn on the plan, and the
dose colours run from the background to a trigger-level reading. A screenshot of the page
mid-scan is saved (to ``$RADSCAN_WEBAPP_SCREENSHOT`` as well when set: the README's picture).
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

playwright = pytest.importorskip("playwright.sync_api", reason="needs playwright (dev extra)")
uvicorn = pytest.importorskip("uvicorn", reason="needs uvicorn (the web extra)")
CHROMIUM = shutil.which("chromium")
pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed"),
]

from radscan.web.server import build_app  # noqa: E402
from tests.radscan.serving import served  # noqa: E402

TOKEN = "browser-test-token-0123"
SPEEDUP = 25.0  # the thesis room's scan in about 20 s of wall-clock time


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    root = tmp_path_factory.mktemp("serve")
    app = build_app(TOKEN, db=root / "surveys.sqlite", out=root / "runs", speedup=SPEEDUP, seed=0)
    with served(app) as port:
        yield {"url": f"http://127.0.0.1:{port}", "root": root}


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with playwright.sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield chromium
        chromium.close()


def open_page(browser: Any, url: str, problems: list[str]) -> Any:
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    page.on("console", lambda m: m.type == "error" and problems.append(m.text))
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.goto(url)
    return page


def robot_on_canvas(page: Any) -> tuple[float, float] | None:
    drawn = page.eval_on_selector("#room", "e => e.dataset.robot || null")
    return None if drawn is None else tuple(map(float, drawn.split(",")))


def state(page: Any) -> dict[str, Any]:
    return page.evaluate(
        "t => fetch('/api/state', {headers: {Authorization: 'Bearer ' + t}}).then(r => r.json())",
        TOKEN,
    )


def wait_for_cells(page: Any, n: int) -> None:
    """Until the page says the robot reached ``n`` waypoints."""
    page.wait_for_function(
        "n => Number(document.querySelector('#live').innerText"
        ".match(/waypoints reached\\s+(\\d+)/)[1]) >= n",
        arg=n, timeout=60_000,
    )


def test_scan_from_the_page_moves_the_robot_and_the_emergency_stop_stops_it(
    server: dict[str, Any], browser: Any, tmp_path: Path
) -> None:
    problems: list[str] = []
    page = open_page(browser, f"{server['url']}/#token={TOKEN}", problems)
    page.wait_for_selector("#link.ok", timeout=10_000)  # the socket is live
    assert "token=" not in page.url  # the token left the address bar
    page.click("#start")
    page.wait_for_function("() => document.querySelector('#room').dataset.robot", timeout=120_000)
    first = robot_on_canvas(page)

    # early in the drive, so that the scan still runs when the page comes back on a slow machine
    wait_for_cells(page, 2)
    t_closed = state(page)["t_s"]
    page.close()  # the operator goes away: the scan goes on
    time.sleep(0.5)
    page = open_page(browser, f"{server['url']}/#token={TOKEN}", problems)
    page.wait_for_selector("#link.ok", timeout=10_000)
    again = state(page)
    assert again["status"] == "running" and again["t_s"] > t_closed

    wait_for_cells(page, 9)
    moved = robot_on_canvas(page)
    assert first is not None and moved is not None
    assert abs(moved[0] - first[0]) + abs(moved[1] - first[1]) > 50  # pixels on the canvas
    shot = tmp_path / "webapp.png"
    page.screenshot(path=str(shot), full_page=True)
    if os.environ.get("RADSCAN_WEBAPP_SCREENSHOT"):
        shutil.copy(shot, os.environ["RADSCAN_WEBAPP_SCREENSHOT"])
    assert shot.stat().st_size > 10_000

    page.click("#estop")
    # the mission aborts: the robot stopped, a partial report written, the page shows it
    # (generous: on a cold numba cache the report's first fit compiles its kernels)
    page.wait_for_selector("#phase[data-phase=aborted]", timeout=120_000)
    # the page says the robot stopped, in so many words, once the robot reports zero speed
    page.wait_for_selector("#estopresult[data-phase=stopped]", timeout=10_000)
    assert "ROBOT STOPPED" in page.inner_text("#estopresult")
    stopped = state(page)
    assert stopped["status"] == "finished" and stopped["v"] == 0 and stopped["w"] == 0
    out_dir = Path(stopped["out_dir"])
    assert (out_dir / "measurements.csv").read_text().count("\n") > 10
    assert (out_dir / "report.json").is_file()
    at_stop = robot_on_canvas(page)
    time.sleep(1.0)  # 25 s of simulated time: the robot would have moved over 1 m
    assert robot_on_canvas(page) == at_stop

    # the banner gives the partial report's verdict and says the scan stopped early
    report = json.loads((out_dir / "report.json").read_text())
    page.wait_for_selector(f"#verdict[data-status={report['verdict']['status']}]", timeout=10_000)
    assert "SCAN STOPPED BEFORE THE END" in page.inner_text("#verdict")

    # the aborted survey is in the list, and its report opens from the page
    page.wait_for_selector(f"#surveys button[data-id='{stopped['mission_id']}']", timeout=10_000)
    with page.expect_popup() as popup:
        page.click(f"#surveys button[data-id='{stopped['mission_id']}']")
    popup.value.wait_for_load_state()
    assert stopped["mission_id"] in popup.value.content()
    assert problems == []


def test_the_api_refuses_a_page_without_the_token(server: dict[str, Any], browser: Any) -> None:
    page = browser.new_page()
    page.goto(f"{server['url']}/")
    assert page.is_visible("#login")  # the page asks for the token
    codes = page.evaluate(
        """async () => [
            (await fetch('/api/mission/start', {method: 'POST', body: '{}',
                headers: {'Content-Type': 'application/json'}})).status,
            (await fetch('/api/state',
                {headers: {Authorization: 'Bearer wrong-token-012345'}})).status,
            await new Promise(done => { const ws = new WebSocket(
                location.origin.replace('http', 'ws') + '/api/ws', ['radscan', 'bearer.wrong']);
                ws.onopen = () => done('open'); ws.onerror = () => done('refused'); })]"""
    )
    assert codes == [401, 401, "refused"]


def test_a_wrong_token_is_named_and_the_rule_is_stated(server: dict[str, Any],
                                                       browser: Any) -> None:
    problems: list[str] = []
    page = open_page(browser, f"{server['url']}/#token=not-the-token-0123456", problems)
    page.wait_for_selector("#tokenerror", state="visible", timeout=10_000)
    assert "refused this token" in page.inner_text("#tokenerror")
    assert page.inner_text("#link") == "token refused"
    assert "16 to 256 characters" in page.inner_text("#login")
    page.fill("#token", TOKEN)  # the right one then connects
    page.click("#loginform button")
    page.wait_for_selector("#link.ok", timeout=10_000)
    assert page.is_hidden("#login")
    # the emergency stop with no scan running says that, not that a robot stopped
    assert state(page)["status"] != "running"
    page.click("#estop")
    page.wait_for_selector("#estopresult[data-phase=none]", timeout=10_000)
    assert "no scan was running" in page.inner_text("#estopresult")
    # the page's refused requests are the only console errors
    assert all("401" in p or "403" in p for p in problems), problems


def test_the_verdict_banner_the_sources_on_the_plan_and_the_colour_scale(
    server: dict[str, Any], browser: Any
) -> None:
    problems: list[str] = []
    page = open_page(browser, f"{server['url']}/#token={TOKEN}", problems)
    page.wait_for_selector("#link.ok", timeout=10_000)
    scan = {"room": {"width_m": 2.0, "height_m": 2.0, "cell_m": 0.5}, "speed_mps": 0.2,
            "second_pass": False, "sources": [{"x": 1.3, "y": 0.8, "strength": 0.3}]}
    started = page.evaluate(
        """([t, body]) => fetch('/api/mission/start', {method: 'POST', body: JSON.stringify(body),
            headers: {'Content-Type': 'application/json', Authorization: 'Bearer ' + t}})
            .then(r => r.status)""", [TOKEN, scan])
    assert started == 200
    page.wait_for_selector("#verdict[data-status=running]", timeout=10_000)
    page.wait_for_selector(
        "#verdict:is([data-status=clean], [data-status=contaminated], [data-status=undetermined])",
        timeout=120_000)
    final = state(page)
    report = json.loads((Path(final["out_dir"]) / "report.json").read_text())
    banner = page.inner_text("#verdict")
    assert page.get_attribute("#verdict", "data-status") == report["verdict"]["status"]
    assert report["verdict"]["status"].upper() in banner and "SIMULATED" in banner
    assert report["sources"], "the 0.3 uSv/h source was not found"
    drawn = json.loads(page.eval_on_selector("#room", "e => e.dataset.sources"))
    for (x, y), source in zip(drawn, report["sources"], strict=True):
        assert f"x = {source['x']:.2f} m, y = {source['y']:.2f} m" in banner
        assert (x, y) == (source["x"], source["y"])
    # the legend's ends: the background, and a trigger-level source 0.25 m away at 0.1 m up
    legend = page.eval_on_selector("#doselegend", "e => [+e.dataset.low, +e.dataset.high]")
    assert legend == pytest.approx([0.1, 0.1 + 0.15 / (0.25**2 + 0.1**2)])
    # a background-level cell is all but colourless; full colour only at the trigger's level
    alphas = page.evaluate(
        """s => [s.low_usv_h, s.high_usv_h]
            .map(v => +doseColour(v, s).match(/([\\d.]+)\\)$/)[1])""", final["dose_scale"])
    assert alphas[0] < 0.1 and alphas[1] > 0.8
    assert problems == []
