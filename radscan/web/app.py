"""The operator web app: the page, the JSON API and the live-state WebSocket (FastAPI).

Routes (all under ``/api`` need ``Authorization: Bearer <token>``, see :mod:`radscan.web.auth`):

- ``GET /``: the page (public: it holds no data; it asks for the token and then uses the API);
- ``GET /api/state``: the live state, ``pose`` as ``{"x", "y", "theta"}``;
- ``GET /api/scenario``: the default scenario (what ``{}`` starts); ``GET /api/room``: its room
  as the page draws it, with the ROS map's free pixels when it has one;
- ``POST /api/mission/start`` (a scenario, or ``{}`` for the default), ``/stop`` (abort: the
  measurements and a partial report stay on disk), ``/pause``, ``/resume``, ``/estop``;
- ``GET /api/mission/report``: the verdict and the sources of the current (or last) mission's
  report, 404 until it is written;
- ``GET /api/surveys`` and ``GET /api/surveys/{id}/report``: past surveys and their reports;
- ``WS /api/ws``: the live state pushed on every change: :data:`PUSH_HZ` per second from the
  mission, never two less than :data:`MIN_PUSH_GAP_S` apart.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections.abc import AsyncIterator, Callable
from importlib import resources
from pathlib import Path
from typing import Any

from fastapi import APIRouter, Depends, FastAPI, HTTPException, WebSocket, WebSocketDisconnect
from fastapi import Path as PathParam
from fastapi.responses import FileResponse, HTMLResponse, Response

from radscan.web.auth import SUBPROTOCOL, BearerAuth
from radscan.web.errors import MissionConflictError
from radscan.web.models import ScenarioIn
from radscan.web.session import MissionSession

logger = logging.getLogger(__name__)

PUSH_HZ = 10.0
"""Live states per second of wall-clock time that the mission is asked for."""

MIN_PUSH_GAP_S = 0.08
"""The hub's guard against a faster source: the mission's 0.04 s control period puts its states
80 or 120 ms apart, so a 100 ms gap would hold every other one back (and add latency)."""

KEEPALIVE_S = 2.0
"""A socket with nothing new gets the state again after this long (and a dead one is noticed)."""

PAGE_HEADERS = {
    "Cache-Control": "no-store",
    # the page loads nothing from elsewhere and may not be framed (no click-jacked e-stop)
    "Content-Security-Policy": "default-src 'none'; script-src 'unsafe-inline'; "
    "style-src 'unsafe-inline'; img-src data:; connect-src 'self'; frame-ancestors 'none'",
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
}

SurveyLister = Callable[[], list[dict[str, Any]]]
"""Returns the past surveys, newest first; each a dict with ``id`` and ``report_html`` (a path)."""


class Hub:
    """Pushes the session's state to every connected socket, encoded once per push.

    The mission's thread only sets an event (thread-safe, through the event loop); the hub then
    waits out the rest of :data:`MIN_PUSH_GAP_S`, reads the newest state and hands it to each
    client's one-slot queue, so a slow client only skips states and never holds up the others.
    """

    def __init__(self, session: MissionSession) -> None:
        self._session = session
        self._clients: set[asyncio.Queue[str]] = set()
        self._wake = asyncio.Event()
        self._loop = asyncio.get_running_loop()
        self._pending = False
        session.add_listener(self._notify)

    def close(self) -> None:
        self._session.remove_listener(self._notify)

    def _notify(self) -> None:  # mission thread
        if not self._pending:
            self._pending = True
            self._loop.call_soon_threadsafe(self._wake.set)

    def subscribe(self) -> asyncio.Queue[str]:
        queue: asyncio.Queue[str] = asyncio.Queue(maxsize=1)
        queue.put_nowait(self._session.state_json())
        self._clients.add(queue)
        return queue

    def unsubscribe(self, queue: asyncio.Queue[str]) -> None:
        self._clients.discard(queue)

    async def run(self) -> None:
        due = self._loop.time()  # the earliest time of the next push
        while True:
            await self._wake.wait()
            self._wake.clear()
            # the gap is waited out before reading the state, so what goes out is fresh
            await asyncio.sleep(max(0.0, due - self._loop.time()))
            self._pending = False
            due = self._loop.time() + MIN_PUSH_GAP_S
            text = self._session.state_json()
            for queue in self._clients:
                if queue.full():
                    queue.get_nowait()
                queue.put_nowait(text)


def create_app(
    session: MissionSession,
    token: str,
    default_scenario: dict[str, Any] | None = None,
    surveys: SurveyLister | None = None,
    room: dict[str, Any] | None = None,
) -> FastAPI:
    """The FastAPI application around ``session``.

    Parameters
    ----------
    session : MissionSession
        Runs the missions.
    token : str
        The operator token every ``/api`` route and the socket require.
    default_scenario : dict, optional
        What ``POST /api/mission/start`` with ``{}`` runs, and the base that a partial scenario
        from the page is laid over.
    surveys : callable, optional
        Lists past surveys (the survey database); none listed without it.
    room : dict, optional
        The default scenario's room as the page draws it before a mission (``room``) and its
        ROS map's free pixels (``background``), served by ``GET /api/room``.

    Examples
    --------
    >>> from fastapi.testclient import TestClient
    >>> app = create_app(MissionSession(lambda *a: None, Path(".")), token="0123456789abcdef")
    >>> TestClient(app).get("/api/state").status_code
    401
    """
    auth = BearerAuth(token)
    base = dict(default_scenario or {})
    list_surveys: SurveyLister = surveys if surveys is not None else list
    hub: list[Hub] = []

    @contextlib.asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        hub.append(Hub(session))
        task = asyncio.create_task(hub[0].run())
        try:
            yield
        finally:
            task.cancel()
            hub[0].close()
            await asyncio.to_thread(session.shutdown)

    app = FastAPI(title="radscan", lifespan=lifespan, docs_url=None, redoc_url=None)
    api = APIRouter(prefix="/api", dependencies=[Depends(auth)])

    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    def page() -> HTMLResponse:
        html = resources.files("radscan.web").joinpath("static/index.html").read_text("utf-8")
        return HTMLResponse(html, headers=PAGE_HEADERS)

    @api.get("/state")
    def get_state() -> Response:
        return Response(session.state_json(), media_type="application/json")

    @api.get("/scenario")
    def get_scenario() -> dict[str, Any]:
        return base

    @api.get("/room")
    def get_room() -> dict[str, Any]:
        return room or {"room": None, "background": None}

    @api.post("/mission/start")
    def start(body: ScenarioIn) -> dict[str, Any]:
        scenario = body.to_scenario(base)
        try:
            out_dir = session.start(scenario)
        except MissionConflictError as exc:
            raise HTTPException(status_code=409, detail=str(exc)) from exc
        except ValueError as exc:  # the mission's own validation of the scenario
            raise HTTPException(status_code=422, detail=str(exc)) from exc
        return {"status": "running", "out_dir": str(out_dir)}

    def control(action: Callable[[], None]) -> dict[str, Any]:
        try:
            action()
        except MissionConflictError as exc:
            raise HTTPException(status_code=409, detail=str(exc)) from exc
        return {"ok": True}

    @api.post("/mission/pause")
    def pause() -> dict[str, Any]:
        return control(session.pause)

    @api.post("/mission/resume")
    def resume() -> dict[str, Any]:
        return control(session.resume)

    @api.post("/mission/stop")
    def stop() -> dict[str, Any]:
        return control(session.abort)

    @api.post("/mission/estop")
    async def estop() -> dict[str, Any]:
        # async: runs on the event loop at once, never queued behind the thread pool
        return {"ok": True, "was_running": session.emergency_stop()}

    @api.get("/mission/report")
    def get_mission_report() -> dict[str, Any]:
        out_dir = session.state()["out_dir"]
        path = None if out_dir is None else Path(out_dir) / "report.json"
        if path is None or not path.is_file():
            raise HTTPException(status_code=404, detail="report: the mission has none yet")
        return report_summary(json.loads(path.read_text("utf-8")))

    @api.get("/surveys")
    def get_surveys() -> list[dict[str, Any]]:
        return [_public(s) for s in list_surveys()]

    @api.get("/surveys/{survey_id}/report")
    def get_report(
        survey_id: str = PathParam(pattern=r"^[A-Za-z0-9._-]{1,128}$"),  # noqa: B008
    ) -> FileResponse:
        for s in list_surveys():
            if str(s.get("id")) == survey_id and s.get("report_html"):
                path = Path(s["report_html"])
                if path.is_file():
                    return FileResponse(path, media_type="text/html")
        raise HTTPException(status_code=404, detail=f"survey_id: no report for {survey_id}")

    app.include_router(api)

    @app.websocket("/api/ws")
    async def live(websocket: WebSocket) -> None:
        if not auth.websocket_ok(websocket):
            await websocket.close(code=1008)  # before accept: the handshake gets HTTP 403
            return
        offered = SUBPROTOCOL in websocket.scope.get("subprotocols", [])
        await websocket.accept(subprotocol=SUBPROTOCOL if offered else None)
        queue = hub[0].subscribe()
        try:
            while True:
                try:
                    text = await asyncio.wait_for(queue.get(), KEEPALIVE_S)
                except TimeoutError:
                    text = session.state_json()
                await websocket.send_text(text)
        except (WebSocketDisconnect, RuntimeError):
            pass  # the page went away; the mission goes on
        finally:
            hub[0].unsubscribe(queue)

    return app


def report_summary(report: dict[str, Any]) -> dict[str, Any]:
    """What the page shows of a ``report.json``: the verdict, the sources, the trigger and
    whether the robot was simulated (no server paths, no measurements).

    Examples
    --------
    >>> report_summary({"verdict": {"status": "clean"}, "sources": []})["verdict"]
    {'status': 'clean', 'reason': None, 'undetermined': 0}
    """
    verdict = report.get("verdict") or {}
    keep = ("x", "y", "strength", "sigma_x", "sigma_y", "sigma_strength")
    return {"outcome": report.get("outcome"), "simulated": report.get("simulated"),
            "trigger": report.get("trigger"), "duration_s": report.get("duration_s"),
            "verdict": {"status": verdict.get("status"), "reason": verdict.get("reason"),
                        "undetermined": len(verdict.get("undetermined") or [])},
            "sources": [{k: s.get(k) for k in keep} for s in report.get("sources") or []]}


def _public(survey: dict[str, Any]) -> dict[str, Any]:
    """A survey record without server paths (the report is fetched by id)."""
    return {k: v for k, v in survey.items() if k not in {"report_html", "out_dir", "path"}}
