"""web: live-state rate and latency of `radscan serve`, and what watching browsers cost the scan.

The app of ``radscan serve --sim`` runs on uvicorn in this process; the watchers (each a WebSocket
client that parses every state, as the page does) run in a second process, so they compete for
the CPU as browsers on the same machine would. Figures:

- push rate per watcher (states/s) and latency, the wall-clock time from the moment the mission
  handed over the pose (the state's ``stamp``) to its arrival at the watcher, at real time
  (``--speedup 1``) for ``--seconds`` with 1 and 5 watchers;
- the emergency stop: wall time from sending ``POST /api/mission/estop`` to the simulated
  robot's ``stop()`` (the wheels commanded to zero), and to the reply;
- slowdown: whole scans of the shipped thesis room at ``--fast-speedup`` with 0 and 5 watchers,
  alternated, ``--repeats`` each; the figure is the ratio of the median wall durations.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import socket
import statistics
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

import hwio
from benchmarks.common import progress, table

TOKEN = "benchmark-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
STOPS: list[float] = []
"""``time.perf_counter()`` of each ``stop()`` of the benchmark's robots."""
RATE_GOAL_HZ = 10.0
LATENCY_GOAL_S = 0.100
SLOWDOWN_GOAL = 0.05


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=15.0,
                        help="wall seconds watched per real-time run")
    parser.add_argument("--speedup", type=float, default=1.0, help="speed-up of the watched runs")
    parser.add_argument("--fast-speedup", type=float, default=50.0,
                        help="speed-up of the whole scans timed with and without watchers")
    parser.add_argument("--repeats", type=int, default=5, help="whole scans per watcher count")
    parser.add_argument("--watchers", type=int, default=5, help="watchers of the loaded runs")
    parser.add_argument("--scenario", help="scenario file or shipped name (the thesis room)")


class _StopClockRobot(hwio.SimRobot):
    """The simulated robot, noting when it is told to stop."""

    def stop(self) -> None:
        STOPS.append(time.perf_counter())
        super().stop()


def _stop_clock_robot(*args: Any) -> hwio.SimRobot:
    from radscan.robots import sim_robot

    robot = sim_robot(*args)
    robot.__class__ = _StopClockRobot  # same state, one method more: stays picklable
    return robot


class Served:
    """The app of ``radscan serve --sim`` on uvicorn in a thread, on a free loopback port."""

    def __init__(self, root: Path, speedup: float, scenario: str | None) -> None:
        import uvicorn  # the web extra, imported only when this suite runs

        from radscan.web.server import build_app

        app = build_app(TOKEN, db=root / "surveys.sqlite", out=root / "runs", speedup=speedup,
                        scenario=scenario, seed=0, robot_factory=_stop_clock_robot)
        self._sock = socket.socket()
        self._sock.bind(("127.0.0.1", 0))
        self.port = self._sock.getsockname()[1]
        self._server = uvicorn.Server(uvicorn.Config(app, log_level="warning"))
        self._thread = threading.Thread(target=self._server.run,
                                        kwargs={"sockets": [self._sock]}, daemon=True)

    def __enter__(self) -> Served:
        import httpx

        self._thread.start()
        while not self._server.started:
            time.sleep(0.02)
        self.http = httpx.Client(base_url=f"http://127.0.0.1:{self.port}", headers=AUTH)
        return self

    def __exit__(self, *exc: object) -> None:
        self.http.close()
        self._server.should_exit = True
        self._thread.join(30)

    def state(self) -> dict[str, Any]:
        return self.http.get("/api/state").json()

    def wait_status(self, wanted: set[str], timeout_s: float) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        while (s := self.state())["status"] not in wanted:
            if time.monotonic() > deadline:
                raise TimeoutError(f"status {s['status']!r} after {timeout_s} s")
            time.sleep(0.02)
        return s


def _watch(port: int, count: int, seconds: float, ready: Any, out: Any) -> None:
    """Watcher process: ``count`` sockets for ``seconds``; sends, per socket, a row
    ``(received, stamp, seq, phase)`` per message."""
    import websockets
    from websockets.typing import Subprotocol

    async def one() -> list[tuple[float, float, int, str]]:
        rows = []
        async with websockets.connect(f"ws://127.0.0.1:{port}/api/ws",
                                      subprotocols=[Subprotocol("radscan"),
                                                    Subprotocol(f"bearer.{TOKEN}")]) as ws:
            ready.release()
            end = time.time() + seconds
            while (left := end - time.time()) > 0:
                try:
                    text = await asyncio.wait_for(ws.recv(), left)
                except TimeoutError:
                    break
                state = json.loads(text)
                rows.append((time.time(), state["stamp"], state["seq"], state.get("phase")))
        return rows

    async def all_of_them() -> list[list[tuple[float, float, int, str]]]:
        return list(await asyncio.gather(*(one() for _ in range(count))))

    out.put(asyncio.run(all_of_them()))


def _watchers(port: int, count: int, seconds: float) -> tuple[Any, Any]:
    ctx = multiprocessing.get_context("spawn")
    ready, out = ctx.Semaphore(0), ctx.Queue()
    proc = ctx.Process(target=_watch, args=(port, count, seconds, ready, out), daemon=True)
    proc.start()
    for _ in range(count):
        if not ready.acquire(timeout=60):
            raise TimeoutError("watchers did not connect")
    return proc, out


def watched_run(root: Path, watchers: int, seconds: float, speedup: float,
                scenario: str | None) -> dict[str, Any]:
    """Rate and latency seen by ``watchers`` sockets during ``seconds`` of a scan, then the
    emergency stop's reply time."""
    with Served(root, speedup, scenario) as srv:
        proc, out = _watchers(srv.port, watchers, seconds)
        srv.http.post("/api/mission/start", json={}).raise_for_status()
        streams = out.get(timeout=seconds + 60)
        proc.join(10)
        sent = time.perf_counter()
        reply = srv.http.post("/api/mission/estop").json()
        estop_s = time.perf_counter() - sent
        srv.wait_status({"finished", "failed"}, 60)
        robot_stop_s = min(t for t in STOPS if t >= sent) - sent
    live = [_driving(rows) for rows in streams]
    rates = [(len(r) - 1) / (r[-1][0] - r[0][0]) for r in live if len(r) > 2]
    latency = np.array([recv - stamp for rows in live for recv, stamp, _, _ in rows])
    return {
        "watchers": watchers,
        "states": [len(r) for r in live],
        "rate_hz": {"median": statistics.median(rates), "min": min(rates), "max": max(rates)},
        "latency_s": {"median": float(np.median(latency)), "p95": float(np.quantile(latency, 0.95)),
                      "max": float(latency.max()), "n": int(latency.size)},
        "estop_reply_s": estop_s,
        "estop_robot_s": robot_stop_s,
        "estop_was_running": reply["was_running"],
    }


def _driving(rows: list[tuple[float, float, int, str]]) -> list[tuple[float, float, int, str]]:
    """The first arrival of each state of the drive (the keep-alive repeats a state unchanged)."""
    seen: set[int] = set()
    out = []
    for row in rows:
        if row[3] == "drive" and row[2] not in seen:
            seen.add(row[2])
            out.append(row)
    return out


def scan_duration(root: Path, watchers: int, speedup: float,
                  scenario: str | None) -> dict[str, Any]:
    """Wall time of one whole scan of the default scenario with ``watchers`` watching."""
    with Served(root, speedup, scenario) as srv:
        proc = None
        if watchers:
            proc, out = _watchers(srv.port, watchers, 600.0)
        t0 = time.perf_counter()
        srv.http.post("/api/mission/start", json={}).raise_for_status()
        final = srv.wait_status({"finished", "failed"}, 600)
        wall = time.perf_counter() - t0
        if proc is not None:
            proc.terminate()
            proc.join(10)
    return {"watchers": watchers, "wall_s": wall, "status": final["status"],
            "mission_t_s": final.get("t_s"), "phase": final.get("phase")}


def _met(ok: bool) -> str:
    return "met" if ok else "MISSED"


def run(args: argparse.Namespace) -> dict[str, Any]:
    if args.repeats < 1 or args.seconds <= 0:
        raise SystemExit("--repeats must be >= 1 and --seconds > 0")
    with tempfile.TemporaryDirectory(prefix="radscan-bench-web-") as tmp:
        root = Path(tmp)
        watched = []
        for n in (1, args.watchers):
            progress("web", f"{n} watcher(s), {args.seconds:g} s at speed-up {args.speedup:g}")
            watched.append(watched_run(root / f"watch{n}", n, args.seconds, args.speedup,
                                       args.scenario))
        scans: dict[int, list[dict[str, Any]]] = {0: [], args.watchers: []}
        for i in range(args.repeats):  # alternated, so drift of the shared machine hits both
            for n in scans:
                progress("web", f"whole scan {i + 1}/{args.repeats} with {n} watcher(s)")
                scans[n].append(scan_duration(root / f"scan{n}-{i}", n, args.fast_speedup,
                                              args.scenario))
    walls = {n: [s["wall_s"] for s in runs] for n, runs in scans.items()}
    median = {n: statistics.median(w) for n, w in walls.items()}
    slowdown = median[args.watchers] / median[0] - 1.0
    rows = [[w["watchers"], w["rate_hz"]["median"], w["rate_hz"]["min"],
             1e3 * w["latency_s"]["median"], 1e3 * w["latency_s"]["p95"],
             1e3 * w["latency_s"]["max"], 1e3 * w["estop_robot_s"], 1e3 * w["estop_reply_s"]]
            for w in watched]
    print(f"live state at speed-up {args.speedup:g}, {args.seconds:g} s watched per run")
    print(table(["watchers", "rate Hz (median)", "rate min", "latency ms (median)", "p95 ms",
                 "max ms", "estop->robot ms", "estop reply ms"], rows))
    print(f"\nwhole scans at speed-up {args.fast_speedup:g}, {args.repeats} each")
    print(table(["watchers", "wall s", "min", "max", "ended"],
                [[n, median[n], min(w), max(w), ",".join(sorted({s["phase"] for s in scans[n]}))]
                 for n, w in walls.items()]))
    rate = min(w["rate_hz"]["median"] for w in watched)
    p95 = max(w["latency_s"]["p95"] for w in watched)
    print(f"\nrate {rate:.2f} Hz (goal {RATE_GOAL_HZ:g}): {_met(rate >= 0.95 * RATE_GOAL_HZ)}; "
          f"latency p95 {1e3 * p95:.1f} ms (goal <= {1e3 * LATENCY_GOAL_S:g}): "
          f"{_met(p95 <= LATENCY_GOAL_S)}; slowdown with {args.watchers} watchers "
          f"{100 * slowdown:+.1f} % (goal <= {100 * SLOWDOWN_GOAL:.0f} %): "
          f"{_met(slowdown <= SLOWDOWN_GOAL)}")
    return {
        "goals": {"rate_hz": RATE_GOAL_HZ, "latency_s": LATENCY_GOAL_S, "slowdown": SLOWDOWN_GOAL},
        "speedup": args.speedup, "seconds": args.seconds, "fast_speedup": args.fast_speedup,
        "watched": watched, "scans": {str(n): runs for n, runs in scans.items()},
        "slowdown": slowdown,
    }
