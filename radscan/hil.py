"""``radscan hil``: the thesis hardware simulated behind real serial ports (ptys), so that the
real robot's commands (``check``, ``scan --robot``, ``serve --robot``) run without a robot.

One world model (:func:`advance`), updated on the board's clock each time the motor board
integrates its wheels (every 5 ms or so, and before each command): the pose, from the whole steps
the board made, on the exact arc of the thesis's differential drive (:mod:`hwio.robot`; a move
pushing the body deeper into a wall or a box is refused: the wheels slip); the scenario's walls,
blocked cells and hidden obstacles (boxes as :func:`radscan.robots.obstacle_box` lays them); the
sources' field (:func:`radmap.count_rate_function`, as :func:`radscan.robots.sim_robot` uses it),
the tube's pulses a seeded Poisson process of its true rate, thinned by its dead time.
It feeds the motor board (:mod:`radscan.hilboard`: ``fake``, hwio's Python board, whose GEIGER
reports carry the world's counts; ``firmware``, the real ATmega328P image on simavr, whose D9 gets
Poisson pulses at the true rate at the pose, counted by the firmware itself), a FakePozyx at the
pose (the thesis's mean error and covariance, eq. 3.8-3.10; Table 5.11's anchors moved around the
room) and a FakeURG on the robot centre facing its heading. :meth:`Hil.write_config` writes the
configuration of the ptys, ``[robot] simulated = true`` (its surveys are SIMULATED). The robot
starts on the scenario's start pose.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import radmap
from hwio.fakes import FakePozyx, FakeURG
from hwio.pozyx import THESIS_ANCHORS, Anchor
from hwio.robot import THESIS_STEPS_PER_REV, THESIS_TRACK_WIDTH_M, THESIS_WHEEL_DIAMETER_M
from hwio.sim import THESIS_UWB_BIAS_M, THESIS_UWB_COV_M2, SimParams
from radscan.errors import RadscanError
from radscan.hilboard import FakeBoard, FirmwareBoard, firmware_build
from radscan.planning import start_pose
from radscan.robots import obstacle_box
from radscan.scenario import Scenario, load_scenario

Box = tuple[float, float, float, float]
Bounds = tuple[float, float, float, float]
#: The room Table 5.11's anchors were laid around, (xmin, xmax, ymin, ymax), metres.
THESIS_ROOM: Bounds = (0.0, 4.0, 0.0, 4.0)
#: Standard deviation of a Pozyx anchor range, m (as the simulated robot's).
RANGE_STD_M = SimParams().range_std_m
#: Standard deviation of a URG range, m (the URG-04LX's +-10 mm below 1 m).
URG_NOISE_M = 0.01


class HilError(RadscanError, ValueError):
    """A ``radscan hil`` argument breaks a rule; the message names it."""


@dataclass(frozen=True)
class WorldModel:
    """What stays fixed: the robot's geometry, the room (``bounds``: xmin, xmax, ymin, ymax) and
    ``count_rate(x, y, t)``, the true count rate (counts/s) at ``(x, y)`` at board time ``t``."""

    track_width_m: float
    step_m: float
    bounds: Bounds
    boxes: tuple[Box, ...]
    body_radius_m: float
    count_rate: Callable[[float, float, float], float]
    dead_time_s: float


@dataclass(frozen=True)
class WorldState:
    """The world at board time ``t_s``: the true pose, the board's step counts it comes from, the
    tube's counts, the moves refused (hits), the tube's exposure (true counts expected so far),
    the exposure of its next pulse (NaN: not drawn yet) and the end of its last dead time."""

    x: float
    y: float
    theta: float
    steps: tuple[int, int]
    t_s: float
    counts: int = 0
    collisions: int = 0
    exposure: float = 0.0
    next_pulse: float = math.nan
    dead_until: float = -math.inf


def drive(pose: tuple[float, float, float], dl: float, dr: float,
          track_width_m: float) -> tuple[float, float, float]:
    """The pose after the left and right wheels rolled ``dl`` and ``dr`` metres at constant rates:
    the exact arc (eq. 3.4-3.6 integrated), heading not wrapped.

    Examples
    --------
    >>> drive((0.0, 0.0, 0.0), 0.1, 0.1, 0.255)
    (0.1, 0.0, 0.0)
    >>> drive((0.0, 0.0, 0.0), -0.1, 0.1, 0.2)  # on the spot
    (0.0, 0.0, 1.0)
    """
    x, y, theta = pose
    ds, dth = (dl + dr) / 2.0, (dr - dl) / track_width_m
    chord = ds if abs(dth) < 1e-12 else 2.0 * ds / dth * math.sin(dth / 2.0)
    mid = theta + dth / 2.0
    return (x + chord * math.cos(mid), y + chord * math.sin(mid), theta + dth)


def clearance(model: WorldModel, x: float, y: float) -> float:
    """Gap between the body circle at ``(x, y)`` and the nearest wall or box, m (< 0: overlap)."""
    xmin, xmax, ymin, ymax = model.bounds
    nearest = min(x - xmin, xmax - x, y - ymin, ymax - y)
    for bx0, by0, bx1, by1 in model.boxes:
        nearest = min(nearest, math.hypot(max(bx0 - x, 0.0, x - bx1), max(by0 - y, 0.0, y - by1)))
    return nearest - model.body_radius_m


def advance(model: WorldModel, state: WorldState, steps: tuple[int, int], t_s: float,
            rng: np.random.Generator) -> WorldState:
    """The world at board time ``t_s`` once the board's step counts are ``steps``: the pose on the
    arc of the steps made since ``state`` (refused when it pushes the body deeper into a wall or
    a box) and the tube's counts of the interval at the true rate there. Pure but for ``rng``.

    Examples
    --------
    >>> model = WorldModel(0.255, math.pi * 0.1 / 200, (0.0, 4.0, 0.0, 4.0), (), 0.224,
    ...                    lambda x, y, t: 10.0, 0.0)
    >>> s = advance(model, WorldState(1.0, 1.0, 0.0, (0, 0), 0.0), (200, 200), 1.0,
    ...             np.random.default_rng(0))
    >>> round(s.x, 6), s.y, s.steps, 0 < s.counts < 30
    (1.314159, 1.0, (200, 200), True)
    """
    dl = (steps[0] - state.steps[0]) * model.step_m
    dr = (steps[1] - state.steps[1]) * model.step_m
    x, y, theta = drive((state.x, state.y, state.theta), dl, dr, model.track_width_m)
    collisions = state.collisions
    if (x, y) != (state.x, state.y):
        now = clearance(model, x, y)
        if now < 0.0 and now < clearance(model, state.x, state.y):
            x, y, theta, collisions = state.x, state.y, state.theta, collisions + 1
    theta = math.remainder(theta, 2.0 * math.pi)
    dt = max(t_s - state.t_s, 0.0)
    n = model.count_rate(x, y, t_s) if dt > 0.0 else 0.0
    # pulses of a Poisson process of rate n (one each time the exposure, n integrated, passes the
    # next Exp(1) step), counted unless within the last count's dead time (non-paralysable)
    counts, dead, exposure = state.counts, state.dead_until, state.exposure + n * dt
    pulse = (state.exposure + rng.exponential() if math.isnan(state.next_pulse)
             else state.next_pulse)
    while n > 0.0 and pulse <= exposure:
        at = state.t_s + (pulse - state.exposure) / n
        if at >= dead:
            counts, dead = counts + 1, at + model.dead_time_s
        pulse += rng.exponential()
    return WorldState(x, y, theta, steps, state.t_s + dt, counts, collisions, exposure, pulse,
                      dead)


def world_model(scenario: Scenario) -> WorldModel:
    """The thesis robot in the scenario's room: its walls, its blocked and hidden cells as boxes
    and its sources seen by its detector.

    Examples
    --------
    >>> from radscan.scenario import load_scenario
    >>> model = world_model(load_scenario())
    >>> model.bounds, round(model.count_rate(2.0, 2.0, 0.0), 2) > 0
    ((0.0, 4.0, 0.0, 4.0), True)
    """
    grid, det = scenario.room.grid, scenario.detector
    blocked = [(int(r), int(c)) for r, c in np.argwhere(~grid.free)]
    decay = radmap.Decay(scenario.isotope) if scenario.isotope in radmap.HALF_LIFE_S else None
    rate = scenario.truth_rate(decay)
    now = [0.0]  # board time, the sources' clock: they decay from the hil's start
    rate.clock = lambda: now[0]

    def field(x: float, y: float, t: float) -> float:
        now[0] = t
        return float(rate(x, y))

    return WorldModel(
        THESIS_TRACK_WIDTH_M, math.pi * THESIS_WHEEL_DIAMETER_M / THESIS_STEPS_PER_REV,
        scenario.room.bounds,
        tuple(obstacle_box(scenario, c) for c in [*blocked, *scenario.room.hidden]),
        SimParams().body_radius_m, field, det.dead_time_s)


def walls(model: WorldModel) -> list[Box]:
    """The segments ``(x0, y0, x1, y1)`` the URG sees: the room's walls, each box's sides."""
    segments: list[Box] = []
    for x0, x1, y0, y1 in [model.bounds] + [(b[0], b[2], b[1], b[3]) for b in model.boxes]:
        segments += [(x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)]
    return segments


def anchors_around(bounds: Bounds) -> tuple[Anchor, ...]:
    """Table 5.11's anchors as they stand around the thesis's 4 m room, moved to stand likewise
    around the room of ``bounds`` (and spread out for a room larger than 4 m).

    Examples
    --------
    >>> [(a.x, a.y) for a in anchors_around((0.0, 4.0, 0.0, 4.0))][:2]
    [(-0.5, 0.3), (4.0, 0.0)]
    >>> [(a.x, a.y) for a in anchors_around((0.0, 1.5, 0.0, 1.5))][:2]
    [(-1.75, -0.95), (2.75, -1.25)]
    """
    xmin, xmax, ymin, ymax = bounds
    tx0, tx1, ty0, ty1 = THESIS_ROOM
    scale = max(1.0, (xmax - xmin) / (tx1 - tx0), (ymax - ymin) / (ty1 - ty0))
    dx, dy = (xmin + xmax - (tx0 + tx1) * scale) / 2.0, (ymin + ymax - (ty0 + ty1) * scale) / 2.0
    return tuple(Anchor(a.anchor_id, round(a.x * scale + dx, 4), round(a.y * scale + dy, 4), a.z)
                 for a in THESIS_ANCHORS)


class Hil:
    """The thesis hardware of ``scenario`` behind three ptys (see the module's summary); use it
    as a context manager, or :meth:`start` and :meth:`stop`.

    Parameters
    ----------
    scenario : Scenario
        The room, its obstacles and its sources: the truth the devices see.
    seed : int, Generator or None
        Seeds :attr:`rng` (the counts), the tag's noise and the URG's noise.
    time_scale : float
        Board ms per host ms: the whole world runs on the board's clock, so tests of ``radscan
        check`` count faster; a mission needs 1 (the host stamps the odometry with host time).
        The firmware's simulation runs at most that fast (slower on a machine too busy for it).
    board : {"fake", "firmware"}
        hwio's Python board, or the firmware image on simavr (built first if needed:
        :class:`~radscan.hilboard.BoardError` where the tools are missing).

    Attributes
    ----------
    board, tag, urg
        The motor board (:class:`~radscan.hilboard.FakeBoard` or
        :class:`~radscan.hilboard.FirmwareBoard`), the fake Pozyx tag and URG; their ``url`` is
        the pty once started.
    state : WorldState
        The world now, rebound by the board's thread at each update (from :attr:`rng`'s draws).
    anchors : tuple of hwio.pozyx.Anchor
        The anchors of the written configuration (:func:`anchors_around`).

    Examples
    --------
    >>> from radscan.scenario import load_scenario
    >>> with Hil(load_scenario(), seed=1) as hil:
    ...     hil.board.url.startswith("/dev/")
    True
    """

    def __init__(self, scenario: Scenario, *, seed: int | np.random.Generator | None = None,
                 time_scale: float = 1.0, board: str = "fake") -> None:
        if not (math.isfinite(time_scale) and time_scale > 0):
            raise HilError(f"time_scale must be a positive number, got {time_scale!r}")
        if board not in ("fake", "firmware"):
            raise HilError(f"board must be 'fake' or 'firmware', got {board!r}")
        self.scenario, self.model = scenario, world_model(scenario)
        self.rng, tag_rng, urg_rng = np.random.default_rng(seed).spawn(3)
        t0 = time.monotonic()
        self._clock_ms: Callable[[], int] = lambda: int(
            (time.monotonic() - t0) * 1000.0 * time_scale)
        x, y, theta = (float(v) for v in start_pose(scenario))
        t0_s = self._clock_ms() / 1000.0 if board == "fake" else 0.0  # simavr starts at 0
        self.state = WorldState(x, y, theta, (0, 0), t0_s)
        self.anchors = anchors_around(scenario.room.bounds)
        self.tag = FakePozyx(position_m=(x, y, 0.0), noise_m=RANGE_STD_M, seed=tag_rng,
                             bias_m=THESIS_UWB_BIAS_M, cov_m2=THESIS_UWB_COV_M2)
        self.urg = FakeURG(sensor_pose=(x, y, theta), robot_xy=None, noise_m=URG_NOISE_M,
                           seed=urg_rng, walls_m=walls(self.model))
        self.board: FakeBoard | FirmwareBoard
        if board == "fake":
            self.board = FakeBoard(clock_ms=self._clock_ms)
            self.board.world = self._advance
        else:  # the harness draws the pulses: the world model moves the robot and gives the rate
            self._still_tube = dataclasses.replace(self.model, count_rate=lambda x, y, t: 0.0)
            self.board = FirmwareBoard(self._advance_firmware, firmware_build(),
                                       seed=int(self.rng.integers(2**63)),
                                       dead_time_s=self.model.dead_time_s, speed=time_scale)
        self._devices = (self.board, self.tag, self.urg)

    def _move(self, model: WorldModel, steps: tuple[int, int], t_s: float) -> WorldState:
        """The world of ``model`` at board time ``t_s``; the tag and the URG follow the pose."""
        state = advance(model, self.state, steps, t_s, self.rng)
        self.tag.position_m = (state.x, state.y, 0.0)
        self.urg.sensor_pose = (state.x, state.y, state.theta)
        return state

    def _advance(self, steps: tuple[int, int], now_ms: int) -> int:
        """The fake board's hook (in its thread): the world at ``now_ms``; the counts to report."""
        self.state = self._move(self.model, steps, now_ms / 1000.0)
        return self.state.counts

    def _advance_firmware(self, steps: tuple[int, int], t_s: float, pulses: int) -> float:
        """The firmware board's hook (in its reader thread): the pose at ``t_s`` with the pulses
        the harness drove so far; the true count rate there, for the pulses from now on."""
        state = self._move(self._still_tube, steps, t_s)
        self.state = dataclasses.replace(state, counts=pulses)
        return self.model.count_rate(state.x, state.y, t_s)

    def board_error(self) -> str | None:
        """Why the firmware board stopped running (None: it runs, or the board is the fake)."""
        return self.board.error if isinstance(self.board, FirmwareBoard) else None

    def start(self) -> Hil:
        """Open the three ptys and serve them, each in a daemon thread."""
        try:
            for device in self._devices:
                device.start()
        except BaseException:
            self.stop()
            raise
        return self

    def stop(self) -> None:
        """Stop serving and close the ptys."""
        for device in (d for d in self._devices if d.url):
            device.stop()

    def __enter__(self) -> Hil:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def config_text(self, today: datetime.date | None = None) -> str:
        """The robot configuration (TOML) of the running hil: its ptys, its anchors and the
        scenario's detector as a tube calibrated ``today``."""
        det, day = self.scenario.detector, today or datetime.date.today()
        anchors = ",\n".join(f"    {{ id = {a.anchor_id:#06x}, x = {a.x!r}, y = {a.y!r}, "
                             f"z = {a.z!r} }}" for a in self.anchors)
        return f"""\
# Written by `radscan hil` on {day}: the thesis robot simulated behind these ptys while the hil
# runs, in the scenario {json.dumps(self.scenario.name)}. Its surveys are SIMULATED, no records.

[robot]
name = "radscan-hil"
simulated = true
track_width_m = {THESIS_TRACK_WIDTH_M!r}
wheel_diameter_m = {THESIS_WHEEL_DIAMETER_M!r}
steps_per_rev = {THESIS_STEPS_PER_REV}

[board]
port = {json.dumps(self.board.url)}

[uwb]
port = {json.dumps(self.tag.url)}
anchors = [
{anchors},
]

[detector]
model = "simulated"
serial = "hil"
cps_per_usv_h = {det.cps_per_usv_h!r}
dead_time_s = {det.dead_time_s!r}
background_usv_h = {det.background_usv_h!r}
height_m = {det.height_m!r}
calibrated = {day.isoformat()}
reference = "the scenario's detector, simulated by radscan hil"

[range]
kind = "urg"
port = {json.dumps(self.urg.url)}
"""

    def write_config(self, path: str | Path) -> Path:
        """Write :meth:`config_text` to ``path`` and return it (:class:`HilError`: it cannot)."""
        path = Path(path)
        try:
            path.write_text(self.config_text())
        except OSError as exc:
            raise HilError(f"--write-config {path}: cannot write it ({exc.strerror})") from None
        return path


def add_hil(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    hil = sub.add_parser("hil", help="the thesis hardware simulated behind serial ports (ptys)")
    hil.add_argument("--scenario", required=True, help="scenario file or shipped name")
    hil.add_argument("--write-config", type=Path, required=True, metavar="FILE",
                     help="robot configuration (TOML) to write, naming the ptys")
    hil.add_argument("--board", choices=("fake", "firmware"), default="fake",
                     help="fake: hwio's Python motor board (default); firmware: the real "
                          "ATmega328P image on simavr (a source checkout, `make firmware-deps`)")
    hil.add_argument("--seed", type=int, help="seed of the counts and the sensors' noise")
    hil.set_defaults(run=_run)


def _run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    stop = threading.Event()  # SIGINT and SIGTERM end it cleanly: the ptys closed, exit 0
    previous: dict[int, Any] = {s: signal.signal(s, lambda signum, frame: stop.set())
                                for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with Hil(scenario, seed=args.seed, board=args.board) as hil:
            path = hil.write_config(args.write_config)
            print(f"robot configuration: {path.resolve()}")
            print(f"hil running ({args.board} board): Ctrl-C to stop", flush=True)
            while not stop.wait(0.2):
                if (error := hil.board_error()) is not None:
                    raise HilError(f"--board {args.board}: {error}")
            state = hil.state
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    print(f"hil stopped at {state.t_s:.1f} s: pose ({state.x:.3f}, {state.y:.3f}, "
          f"{state.theta:.3f}), {state.counts} counts, {state.collisions} collisions")
    return 0

