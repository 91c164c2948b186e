"""``radscan serve``: the web app on uvicorn, with the mission runner and the survey database.

:func:`build_app` is the one place where the web app meets :class:`radscan.Mission`; the
``serve`` subcommand (:func:`add_arguments`, :func:`main`) prints the token once and runs uvicorn.
"""

from __future__ import annotations

import argparse
import logging
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from fastapi import FastAPI

from radscan.robotcli import RealScan, ready_to_scan
from radscan.robotconfig import load_robot_config
from radscan.web.app import PUSH_HZ, create_app
from radscan.web.auth import TOKEN_ENV, resolve_token, tls_files
from radscan.web.errors import WebConfigError
from radscan.web.session import MissionSession

DEFAULT_PORT = 8000

logger = logging.getLogger(__name__)


def build_app(
    token: str,
    *,
    sim: bool = True,
    db: str | Path | None = None,
    speedup: float = 1.0,
    scenario: str | Path | None = None,
    out: str | Path = "radscan-runs",
    seed: int | None = None,
    robot_factory: Callable[..., Any] | None = None,
    real: RealScan | None = None,
    log: str | Path | None = None,
) -> FastAPI:
    """The web app driving ``radscan.Mission`` on the simulated robot or the real one.

    Parameters
    ----------
    token : str
        The operator token.
    sim : bool
        Drive the simulated robot; False needs ``real``.
    db : path, optional
        The survey database (``radscan.SurveyDB``'s default location when omitted: the
        simulated scans' own for ``sim``).
    speedup : float
        Simulated seconds per wall-clock second.
    scenario : path or name, optional
        The default scenario (``radscan.load_scenario``): what ``{}`` starts, and the base a
        scenario from the page is laid over.
    out : path
        Each mission writes its report and measurements into a fresh folder below it.
    seed : int, optional
        Seed of the simulation.
    robot_factory : callable, optional
        ``radscan.Mission``'s ``robot_factory`` (the simulated thesis robot by default).
    real : radscan.robotcli.RealScan, optional
        The real robot, checked (``radscan.robotcli.ready_to_scan``): its factory drives every
        mission, in real time, measured with its tube.
    log : path, optional
        An ``.mcap`` file: each mission writes its MCAP log (:class:`radscan.mcaplog.McapLog`),
        the first to the first of ``log``, ``log-2.mcap``, ``log-3.mcap``, ... that does not
        exist yet, the next to the next free one (:func:`next_log_path`): no log replaces
        another.

    Examples
    --------
    >>> build_app("0123456789abcdef", speedup=0)
    Traceback (most recent call last):
    ...
    radscan.web.errors.WebConfigError: speedup: must be a positive number, got 0
    """
    if sim == (real is not None):
        raise WebConfigError("robot: serve either the simulated robot (--sim) or a configured "
                             "one (--robot FILE)")
    if not (math.isfinite(speedup) and speedup > 0):
        raise WebConfigError(f"speedup: must be a positive number, got {speedup!r}")
    from radscan import Mission, SurveyDB, load_scenario  # the mission runner, on top of it all
    from radscan.db import default_db_path

    loaded = load_scenario(scenario)
    default = loaded.data
    survey_db = SurveyDB(db or default_db_path(simulated=sim))
    if real is not None:
        robot_factory, speedup = real.robot_factory, 1.0
    room = {"room": room_view(loaded), "background": map_background(default)}

    def build(data: dict[str, Any], out_dir: Path, on_state: Callable[[Any], None]) -> Any:
        from radscan import department

        if real is None and department.is_department(data):  # its rooms one after the other
            return department.web_mission(data, out_dir, on_state, db=survey_db, seed=seed,
                                          speedup=speedup, state_period_s=speedup / PUSH_HZ)
        points = data.pop("waypoints", None)
        if points is not None:
            data = clicked_room(data, points, load_scenario(data).room.grid)
        measured = load_scenario(data) if real is None else real.measured(load_scenario(data))
        # one state per push period of wall-clock time, whatever the speed-up
        return Mission(measured, out_dir, db=survey_db, seed=seed, speedup=speedup,
                       on_state=on_state, state_period_s=speedup / PUSH_HZ,
                       robot_factory=robot_factory)

    def factory(data: dict[str, Any], out_dir: Path, on_state: Callable[[Any], None]) -> Any:
        mission = build(data, out_dir, on_state)
        if log is None:
            return mission
        simulated = real is None or real.config.simulated
        return LoggedMission(mission, next_log_path(Path(log)), simulated=simulated)

    def surveys() -> list[dict[str, Any]]:
        return [dict(s, report_html=str(Path(s["out_dir"]) / "report.html"))
                for s in reversed(survey_db.history())]

    return create_app(MissionSession(factory, Path(out), describe=describe), token, default,
                      surveys, room=room)


def next_log_path(path: Path) -> Path:
    """The first of ``path`` (``FILE.mcap``), ``FILE-2.mcap``, ``FILE-3.mcap``, ... that does
    not exist: a mission's log never replaces an earlier one.

    Examples
    --------
    >>> import tempfile
    >>> first = Path(tempfile.mkdtemp()) / "run.mcap"
    >>> next_log_path(first).name
    'run.mcap'
    >>> _ = first.write_bytes(b"")
    >>> next_log_path(first).name
    'run-2.mcap'
    """
    candidate, n = path, 1
    while candidate.exists():
        n += 1
        candidate = path.with_name(f"{path.stem}-{n}{path.suffix}")
    return candidate


class LoggedMission:
    """A mission of the web app (a :class:`radscan.Mission` or a department's) whose live states
    also go to an MCAP log (:class:`radscan.mcaplog.McapLog`), closed with the mission's report
    (its sources drawn) when the mission ends, however it ends.

    Parameters
    ----------
    mission : radscan.Mission or radscan.department.DepartmentMission
        The mission (its ``add_observer`` gets the log).
    path : Path
        The ``.mcap`` file.
    simulated : bool
        Whether the robot is simulated (the log's metadata says so).
    """

    def __init__(self, mission: Any, path: Path, *, simulated: bool) -> None:
        from radscan.mcaplog import McapLog

        self.mission = mission
        self.log = McapLog(path, mission.scenario, simulated=simulated)
        mission.add_observer(self.log)
        logger.info("mission %s logs to %s", mission.id, path)

    @property
    def scenario(self) -> Any:
        """The mission's scenario (what the page draws)."""
        return self.mission.scenario

    @property
    def id(self) -> str:
        """The mission's id."""
        return str(self.mission.id)

    def run(self) -> Any:
        """Run the mission to its end, then close the log."""
        report = None
        try:
            report = self.mission.run()
        finally:
            self.log.close(report)
        return report

    def pause(self) -> None:
        """Pause the mission."""
        self.mission.pause()

    def resume(self) -> None:
        """Resume it."""
        self.mission.resume()

    def abort(self) -> None:
        """Abort it (its log is closed when its run ends)."""
        self.mission.abort()

    def emergency_stop(self) -> None:
        """Stop its robot now."""
        self.mission.emergency_stop()


def describe(mission: Any) -> dict[str, Any]:
    """What the page shows of a ``radscan.Mission`` that stays fixed while it runs."""
    return {"room": room_view(mission.scenario), "name": mission.scenario.name,
            "trigger": mission.scenario.trigger, "mission_id": mission.id,
            "dose_scale": dose_scale(mission.scenario)}


def dose_scale(scenario: Any) -> dict[str, float]:
    """The ends of the page's dose colour scale: the detector's background (no colour) and what
    it reads with a trigger-level source beside a waypoint (full colour): half the smaller grid
    spacing away on the floor, at the detector's height.

    Examples
    --------
    >>> from radscan import load_scenario
    >>> scale = dose_scale(load_scenario(None))  # 0.15 uSv/h at 1 m, cells 0.67 m, h = 0.1 m
    >>> round(scale["low_usv_h"], 3), round(scale["distance_m"], 3), round(scale["high_usv_h"], 3)
    (0.1, 0.35, 1.327)
    """
    det, grid = scenario.detector, scenario.room.grid
    distance = math.hypot(min(grid.dx, grid.dy) / 2, det.height_m)
    return {"low_usv_h": det.background_usv_h, "distance_m": distance,
            "high_usv_h": det.background_usv_h + scenario.trigger / distance**2}


def room_view(scenario: Any) -> dict[str, Any]:
    """A scenario's room as the page draws it: the grid, its extent, start and goal."""
    room = scenario.room
    grid = room.grid
    return {"free": grid.free.tolist(), "dx": grid.dx, "dy": grid.dy, "origin": list(grid.origin),
            "bounds": list(room.bounds), "start": list(room.start), "goal": list(room.goal),
            "map": "map" in scenario.data["room"]}


MAP_PIXELS = 400
"""A ROS map is sent to the page thinned to at most this many pixels on its longer side."""


def map_background(scenario: dict[str, Any]) -> dict[str, Any] | None:
    """The free pixels of the scenario's ROS map, for the page's background (None without one).

    Rows are strings of ``1`` (free) and ``0`` (occupied or unknown), top row first, covering
    ``width_m`` x ``height_m`` from ``origin`` (the map's lower-left corner).
    """
    path = scenario.get("room", {}).get("map")
    if path is None:
        return None
    from covplan.maps import known_free, read_image, read_map_yaml

    meta = read_map_yaml(path)
    pixels, white = read_image(meta.image)
    free = known_free(pixels, white, meta)
    stride = max(1, math.ceil(max(free.shape) / MAP_PIXELS))
    rows = ["".join("1" if v else "0" for v in row) for row in free[::stride, ::stride]]
    return {"origin": list(meta.origin), "width_m": free.shape[1] * meta.resolution,
            "height_m": free.shape[0] * meta.resolution, "rows": rows}


def clicked_room(
    scenario: dict[str, Any], points: list[list[float]], grid: Any
) -> dict[str, Any]:
    """The scenario whose room keeps only the waypoints clicked on the page (Figure 3.2 B).

    Each point must lie within half a cell of a free waypoint of ``grid``; the survey covers the
    clicked waypoints only, from the first clicked to the last (every other cell counts as
    blocked, so the clicked ones must join up in 4-adjacent steps).

    Examples
    --------
    >>> import covplan
    >>> grid = covplan.Grid.from_room(2.0, 2.0, 0.5, 0.5)
    >>> room = clicked_room({"room": {"width_m": 2.0}}, [[0.5, 0.5], [1.0, 0.55]], grid)["room"]
    >>> room["start"], room["goal"], len(room["blocked"])
    ([0, 0], [0, 1], 7)
    """
    origin = np.asarray(grid.origin, dtype=float)
    step = np.array([grid.dx, grid.dy])
    cells: list[tuple[int, int]] = []
    for i, point in enumerate(points):
        row, col = grid.to_cell(point, clip=False)[0]
        near = np.abs(np.asarray(point) - (origin + step * (col, row))) <= step / 2
        if not (0 <= row < grid.shape[0] and 0 <= col < grid.shape[1] and near.all()
                and grid.free[row, col]):
            raise WebConfigError(
                f"waypoints[{i}]: {list(point)} is not within half a cell of a free waypoint"
            )
        if (row, col) not in cells:
            cells.append((int(row), int(col)))
    if len(cells) < 2:
        raise WebConfigError("waypoints: at least two different waypoints must be clicked")
    keep = set(cells)
    blocked = [[r, c] for r in range(grid.shape[0]) for c in range(grid.shape[1])
               if (r, c) not in keep]
    room = {**scenario["room"], "blocked": blocked, "start": list(cells[0]),
            "goal": list(cells[-1])}
    return {**scenario, "room": room}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``radscan serve``."""
    from radscan.mcaplog import log_path

    parser.add_argument("--sim", action="store_true", help="drive the simulated robot")
    parser.add_argument("--host", default="127.0.0.1",
                        help=f"address to listen on (default 127.0.0.1; others need {TOKEN_ENV})")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="TCP port (default 8000)")
    parser.add_argument("--db", metavar="PATH|URL",
                        help="survey database: a SQLite file or a postgresql:// URL")
    parser.add_argument("--speedup", type=float, default=1.0,
                        help="simulated seconds per second (default 1: real time)")
    parser.add_argument("--scenario", help="default scenario file or shipped name")
    parser.add_argument("--out", type=Path, default=Path("radscan-runs"),
                        help="folder that receives one sub-folder per scan")
    parser.add_argument("--seed", type=int, help="seed of the simulation")
    parser.add_argument("--log", type=log_path, metavar="FILE.mcap",
                        help="write each mission's MCAP log (poses, route, room, dose map, "
                        "counts, events) for Foxglove or Lichtblick: the first mission to "
                        "FILE.mcap, the next to FILE-2.mcap, FILE-3.mcap, ...; an existing "
                        "log is never replaced (the next free name is taken)")
    parser.add_argument("--robot", type=Path, metavar="FILE",
                        help="drive the real robot of this configuration (checked first)")
    parser.add_argument("--allow-stale-calibration", action="store_true",
                        help="serve with a calibration older than 12 months (reports say so)")
    parser.add_argument("--tls-cert", type=Path, help="TLS certificate (PEM) to serve HTTPS")
    parser.add_argument("--tls-key", type=Path, help="TLS private key (PEM)")
    parser.add_argument("--insecure-http", action="store_true",
                        help="plain HTTP on a non-loopback host (the token crosses in clear)")


def main(args: argparse.Namespace) -> int:
    """Run ``radscan serve`` with parsed ``args``; prints the page's address (and a new token)."""
    import uvicorn

    if not 0 < args.port < 65536:
        raise WebConfigError(f"port: must be in 1..65535, got {args.port}")
    if args.sim == (args.robot is not None):
        raise WebConfigError("robot: give --sim (the simulated robot) or --robot FILE (a "
                             "configured one), not both")
    token, generated = resolve_token(args.host)
    config = None if args.robot is None else load_robot_config(args.robot)
    cert = args.tls_cert if args.tls_cert or config is None else config.tls_cert
    key = args.tls_key if args.tls_key or config is None else config.tls_key
    tls = tls_files(args.host, cert, key, args.insecure_http)
    real = None if args.robot is None else ready_to_scan(args)
    app = build_app(token, sim=real is None, db=args.db, speedup=args.speedup,
                    scenario=args.scenario, out=args.out, seed=args.seed, real=real,
                    log=args.log)
    host = f"[{args.host}]" if ":" in args.host else args.host
    scheme = "http" if tls is None else "https"
    if generated:
        print(f"{TOKEN_ENV} not set; this run's token: {token}")
        print(f"open {scheme}://{host}:{args.port}/#token={token}", flush=True)
    else:
        print(f"open {scheme}://{host}:{args.port}/ and give the token from {TOKEN_ENV}",
              flush=True)
    # the operator's console shows refused requests, mission events and emergency stops
    logging.basicConfig(level=logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    uvicorn.run(app, host=args.host, port=args.port, log_level="info",
                ssl_certfile=None if tls is None else str(tls[0]),
                ssl_keyfile=None if tls is None else str(tls[1]))
    return 0
