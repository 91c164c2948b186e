"""The one mission the server runs at a time, in its own thread, and its latest live state.

The mission runs in a thread of its own, not in a request or a socket, so closing the page or
losing the socket never stops a scan; only the operator's pause, abort or emergency stop (or the
server shutting down, which aborts) does. The mission hands each new state to :meth:`_on_state`,
which only stores a reference and wakes the listeners (the socket hub): the robot's loop never
waits for the network, and the state is turned into JSON at most at the push rate, once for all
clients.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from radscan.web.errors import MissionConflictError

logger = logging.getLogger(__name__)

MAX_PATH_POINTS = 600
"""The driven path is thinned to at most this many points per pushed state (the page draws it)."""


class MissionLike(Protocol):
    """What the server needs of a mission (``radscan.Mission`` implements it)."""

    def run(self) -> object: ...

    def pause(self) -> None: ...

    def resume(self) -> None: ...

    def abort(self) -> None: ...

    def emergency_stop(self) -> None: ...


MissionFactory = Callable[[dict[str, Any], Path, Callable[[Any], None]], MissionLike]
"""``factory(scenario, out_dir, on_state)`` builds a mission that calls ``on_state(snapshot)``
and writes into ``out_dir`` (which it creates)."""

Describe = Callable[[MissionLike], dict[str, Any]]
"""What stays fixed during a mission (its room, say), sent with every state."""


class MissionSession:
    """Runs one mission at a time and keeps its latest state for the API and the socket.

    Parameters
    ----------
    factory : MissionFactory
        Builds the mission for a scenario.
    out_root : Path
        Each mission writes into a fresh folder below it.
    describe : callable, optional
        ``describe(mission)``: JSON-ready facts fixed for the mission, merged into its states.
    """

    def __init__(
        self, factory: MissionFactory, out_root: Path, describe: Describe | None = None
    ) -> None:
        self._factory = factory
        self._describe = describe
        self._info: dict[str, Any] = {}
        self._out_root = Path(out_root)
        self._lock = threading.Lock()
        self._mission: MissionLike | None = None
        self._thread: threading.Thread | None = None
        self._status = "idle"
        self._error: str | None = None
        self._out_dir: Path | None = None
        self._snapshot: Any = None
        self._stamp = 0.0
        self._seq = 0
        self._json_seq = -1
        self._json = ""
        self._listeners: list[Callable[[], None]] = []

    # -- the mission's side -------------------------------------------------------------------
    def _on_state(self, snapshot: Any) -> None:
        with self._lock:
            self._snapshot = snapshot
            self._stamp = time.time()
            self._seq += 1
            listeners = list(self._listeners)
        for wake in listeners:
            wake()

    def _run(self, mission: MissionLike) -> None:
        try:
            mission.run()
            status, error = "finished", None
        except Exception as exc:  # the operator must see why it stopped, the server keeps going
            logger.exception("mission failed")
            status, error = "failed", f"{type(exc).__name__}: {exc}"
        with self._lock:
            self._status, self._error = status, error
            self._seq += 1
            listeners = list(self._listeners)
        for wake in listeners:
            wake()

    # -- the server's side --------------------------------------------------------------------
    def add_listener(self, wake: Callable[[], None]) -> None:
        """Call ``wake()`` (from the mission's thread) whenever the state changes."""
        with self._lock:
            self._listeners.append(wake)

    def remove_listener(self, wake: Callable[[], None]) -> None:
        """Stop calling ``wake`` (its event loop is closing)."""
        with self._lock:
            self._listeners.remove(wake)

    def start(self, scenario: dict[str, Any]) -> Path:
        """Start a mission on ``scenario``; returns its output folder.

        Raises :class:`MissionConflictError` while another one runs.
        """
        with self._lock:
            if self._status == "running":
                raise MissionConflictError("mission: one is running; stop it first")
            out_dir = self._out_root / time.strftime("scan-%Y%m%d-%H%M%S")
            suffix = 1
            while out_dir.exists():
                suffix += 1
                out_dir = self._out_root / time.strftime(f"scan-%Y%m%d-%H%M%S-{suffix}")
            mission = self._factory(scenario, out_dir, self._on_state)
            info = {} if self._describe is None else _plain(self._describe(mission))
            self._mission, self._out_dir, self._info = mission, out_dir, info
            self._status, self._error, self._snapshot = "running", None, None
            self._seq += 1
            self._thread = threading.Thread(
                target=self._run, args=(mission,), name="radscan-mission", daemon=True
            )
            self._thread.start()
        logger.info("mission started, writing to %s", out_dir)
        return out_dir

    def _running(self, action: str) -> MissionLike:
        with self._lock:
            if self._status != "running" or self._mission is None:
                raise MissionConflictError(f"mission: cannot {action}, none is running")
            return self._mission

    def pause(self) -> None:
        """Pause the running mission (the robot stops and waits)."""
        self._running("pause").pause()

    def resume(self) -> None:
        """Resume a paused mission."""
        self._running("resume").resume()

    def abort(self) -> None:
        """Abort the running mission; it leaves its measurements and a partial report on disk."""
        self._running("abort").abort()
        logger.info("mission aborted by the operator")

    def emergency_stop(self) -> bool:
        """Stop the robot now; returns whether a mission was running. Never refused."""
        with self._lock:
            mission = self._mission if self._status == "running" else None
        if mission is None:
            return False
        mission.emergency_stop()
        logger.warning("emergency stop")
        return True

    def shutdown(self, timeout_s: float = 5.0) -> None:
        """Abort a running mission and wait up to ``timeout_s`` for its thread (server exit)."""
        with self._lock:
            mission = self._mission if self._status == "running" else None
            thread = self._thread
        if mission is not None:
            mission.abort()
        if thread is not None:
            thread.join(timeout_s)

    def state(self) -> dict[str, Any]:
        """The latest state as a JSON-ready dict (see :func:`encode_snapshot`)."""
        with self._lock:
            seq, stamp, snapshot = self._seq, self._stamp, self._snapshot
            status, error, out_dir = self._status, self._error, self._out_dir
            info = self._info
        state = {
            **info,
            "seq": seq,
            "stamp": stamp,
            "status": status,
            "error": error,
            "out_dir": None if out_dir is None else str(out_dir),
        }
        state.update(encode_snapshot(snapshot))
        return state

    def state_json(self) -> str:
        """:meth:`state` as JSON text, encoded once per state change whoever asks."""
        seq = self._seq
        if seq != self._json_seq:
            self._json, self._json_seq = json.dumps(self.state(), separators=(",", ":")), seq
        return self._json


_IDLE = {"pose": None}


def encode_snapshot(snapshot: Any) -> dict[str, Any]:
    """A mission's live snapshot (dataclass or mapping) as JSON-ready values.

    numpy arrays become lists, non-finite floats ``None``, and the driven path is thinned to
    :data:`MAX_PATH_POINTS` points (its last point kept).

    Examples
    --------
    >>> encode_snapshot({"pose": {"x": 1.0, "y": 2.0, "theta": 0.5}, "cov": np.eye(2)})["cov"]
    [[1.0, 0.0], [0.0, 1.0]]
    """
    if snapshot is None:
        return dict(_IDLE)
    if dataclasses.is_dataclass(snapshot) and not isinstance(snapshot, type):
        fields = {f.name: getattr(snapshot, f.name) for f in dataclasses.fields(snapshot)}
    elif isinstance(snapshot, Mapping):
        fields = dict(snapshot)
    else:
        raise TypeError(
            f"snapshot: must be a dataclass or a mapping, got {type(snapshot).__name__}"
        )
    if fields.get("driven") is not None:
        fields["driven"] = _thin(np.asarray(fields["driven"], dtype=float))
    return {key: _plain(value) for key, value in fields.items()}


def _thin(points: np.ndarray) -> np.ndarray:
    if len(points) <= MAX_PATH_POINTS:
        return points
    keep = np.linspace(0, len(points) - 1, MAX_PATH_POINTS).round().astype(int)
    return points[keep]


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return _plain(value.item())
    if isinstance(value, float):
        return value if np.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _plain(dataclasses.asdict(value))
    if hasattr(value, "value") and hasattr(value, "name"):  # enums: their value
        return _plain(value.value)
    return value
