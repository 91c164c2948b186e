"""``radscan check``: the preflight a technician runs before a survey, one line per check.

The checks, in order: the motor board answers and reports its firmware version; its watchdog
stops the wheels (commanded to 0, so nothing moves: the board clears its stop flag on any
command and must set it again within 0.5 s of silence); the battery voltage; the Pozyx tag gives
fixes and ranges to every configured anchor; the fixes' scatter at rest; the Geiger-Muller tube's
counts over a window against the expected background (a dead tube fails; a field far above the
background is noted); the calibration date within 12 months; free disk for the records.

The judging functions take figures and return a :class:`Check` (no device); :func:`preflight`
opens the devices, measures and judges. A check that cannot run because an earlier one failed
(no board, no tag) fails with the reason.
"""

from __future__ import annotations

import datetime
import math
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from hwio.errors import DeviceTimeoutError, HwioError
from hwio.motorboard import MotorBoard
from radscan.robotconfig import RobotConfig

#: Lowest battery voltage to start a survey at, V (the board's 12 V pack, with reserve).
MIN_BATTERY_V = 11.0
#: Most RMS scatter of the tag's fixes at rest, m (the vendor states about 0.09 m mean error
#: with line of sight; a scatter above this means multipath or a misplaced anchor).
MAX_FIX_SCATTER_M = 0.15
#: Fixes taken at rest for the scatter.
FIXES_AT_REST = 20
#: A count this improbable under the expected background fails the tube check (each side).
COUNT_TAIL_P = 1e-3
#: Free disk the records need, bytes (a survey's folder is a few MB; the database grows slowly).
MIN_FREE_BYTES = 200 * 2**20
#: How long to wait for the board's first frame, s (an Uno's bootloader runs about 1.5 s).
BOARD_READY_S = 3.0
#: Watchdog: the board's 0.5 s and one report period, s of board time.
WATCHDOG_WAIT_S = 0.6


@dataclass(frozen=True)
class Check:
    """One line of the preflight: its name, whether it passed and the figure it rests on."""

    name: str
    passed: bool
    figure: str

    def line(self) -> str:
        return f"{self.name:<12} {'ok' if self.passed else 'FAIL':<5} {self.figure}"


# --- judging: figures in, a Check out -----------------------------------------------------------
def judge_battery(voltage_v: float) -> Check:
    """The battery holds at least :data:`MIN_BATTERY_V`.

    >>> judge_battery(12.1).line()
    'battery      ok    12.10 V (at least 11.0 V)'
    """
    return Check("battery", voltage_v >= MIN_BATTERY_V,
                 f"{voltage_v:.2f} V (at least {MIN_BATTERY_V} V)")


def judge_anchors(ranged: dict[int, float], configured: Sequence[int]) -> Check:
    """The tag ranged to every configured anchor (``ranged``: id -> metres).

    >>> judge_anchors({0x6817: 1.2, 0x683F: 2.5}, [0x6817, 0x683F, 0x6837]).line()
    'anchors      FAIL  2 of 3 anchors answer; missing 0x6837'
    """
    missing = [a for a in configured if a not in ranged]
    text = f"{len(configured) - len(missing)} of {len(configured)} anchors answer"
    if missing:
        text += "; missing " + ", ".join(f"{a:#06x}" for a in missing)
    else:
        text += " (" + ", ".join(f"{a:#06x} {ranged[a]:.2f} m" for a in configured) + ")"
    return Check("anchors", not missing and len(configured) >= 3, text)


def judge_scatter(fixes: Sequence[tuple[float, float]]) -> Check:
    """The fixes at rest scatter by at most :data:`MAX_FIX_SCATTER_M` (RMS about their mean)."""
    if len(fixes) < 2:
        return Check("fix scatter", False, f"{len(fixes)} fixes at rest (need 2 or more)")
    xy = np.asarray(fixes, dtype=float)
    rms = float(np.sqrt(((xy - xy.mean(axis=0)) ** 2).sum(axis=1).mean()))
    return Check("fix scatter", rms <= MAX_FIX_SCATTER_M,
                 f"{rms * 100:.1f} cm RMS over {len(fixes)} fixes (at most "
                 f"{MAX_FIX_SCATTER_M * 100:.0f} cm)")


def judge_counts(counts: int, seconds: float, expected_cps: float) -> Check:
    """The tube counts: improbably few under the background (at :data:`COUNT_TAIL_P`) fail it
    as dead or insensitive; improbably many pass with a note (a source nearby, which is what a
    survey looks for, or a noisy tube): they cannot make a contaminated room look clean.

    >>> judge_counts(0, 30.0, 0.29).line()  # doctest: +ELLIPSIS
    'gm tube      FAIL  0 counts in 30 s, expected 8.7 from the background: dead or ...'
    >>> judge_counts(9, 30.0, 0.29).passed
    True
    """
    mean = expected_cps * seconds
    text = f"{counts} counts in {seconds:.0f} s, expected {mean:.1f} from the background"
    if stats.poisson.cdf(counts, mean) < COUNT_TAIL_P:
        return Check("gm tube", False, text + ": dead or insensitive tube")
    if stats.poisson.sf(counts - 1, mean) < COUNT_TAIL_P:
        return Check("gm tube", True, text + ": far above it (a source nearby, or a noisy tube)")
    return Check("gm tube", True, text)


def judge_calibration(config: RobotConfig, today: datetime.date) -> Check:
    problem = config.calibration_problem(today)
    tube = config.detector
    if problem is not None:
        return Check("calibration", False, problem)
    return Check("calibration", True, f"{tube.model} {tube.serial}: {tube.calibrated}, "
                 f"{tube.cps_per_usv_h} cps per uSv/h")


def judge_disk(free_bytes: int, where: Path) -> Check:
    return Check("disk", free_bytes >= MIN_FREE_BYTES,
                 f"{free_bytes / 2**30:.1f} GiB free at {where} (at least "
                 f"{MIN_FREE_BYTES / 2**20:.0f} MiB)")


def _failed(name: str, why: str) -> Check:
    return Check(name, False, why)


# --- measuring ------------------------------------------------------------------------------------
def preflight(config: RobotConfig, *, records: Path, today: datetime.date,
              count_seconds: float = 30.0,
              open_tag: Callable[[RobotConfig], Any] | None = None) -> list[Check]:
    """Every check of the module's summary against the configured robot, in order.

    ``records`` is where the survey's records go (its disk is checked); ``open_tag`` opens the
    Pozyx tag (``hwio.Pozyx`` on the configured port by default; tests pass a fake's).
    """
    checks = []
    checks += _board_checks(config, count_seconds)
    checks += _tag_checks(config, open_tag or _open_pozyx)
    checks.append(judge_calibration(config, today))
    where = records if records.exists() else records.parent
    checks.append(judge_disk(shutil.disk_usage(where if where.exists() else Path.cwd()).free,
                             where))
    return checks


def _board_checks(config: RobotConfig, count_seconds: float) -> list[Check]:
    names = ("board", "watchdog", "battery", "gm tube")
    try:
        board = MotorBoard(config.board_port)
    except HwioError as exc:
        return [_failed("board", str(exc)), *(_failed(n, "no board") for n in names[1:])]
    try:
        board.wait_ready(BOARD_READY_S)
        version = board.version()
    except HwioError as exc:
        board.close()
        why = f"{config.board_port}: {exc} (not the motor board, or its firmware is not running)"
        return [_failed("board", why), *(_failed(n, "no board") for n in names[1:])]
    checks = [Check("board", True, f"{config.board_port}: firmware {version}")]
    try:
        checks.append(_watchdog(board))
        battery = _wait_for(lambda: board.battery, board)
        checks.append(_failed("battery", "no battery report from the board") if battery is None
                      else judge_battery(battery.voltage_mv / 1000.0))
        checks.append(_counts(board, config, count_seconds))
    except HwioError as exc:
        checks.append(_failed("board", f"{config.board_port} stopped answering: {exc}"))
    finally:
        board.close()
    return checks


def _board_now_s(board: MotorBoard) -> float:
    board.poll()
    return board.odometry.t_ms / 1000.0 if board.odometry is not None else 0.0


def _wait_for(report: Callable[[], Any], board: MotorBoard, after_s: float = -math.inf,
              timeout_s: float = 5.0) -> Any:
    """The board's newest ``report()`` (its battery, status or Geiger report) stamped after
    board time ``after_s``, waiting at most ``timeout_s`` of host time; None if none came."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        board.poll()
        got = report()
        if got is not None and got.t_ms / 1000.0 > after_s:
            return got
        time.sleep(0.005)
    return None


def _watchdog(board: MotorBoard) -> Check:
    board.set_speeds(0, 0)  # clears the board's stop flag without moving a wheel
    sent = _board_now_s(board)
    status = _wait_for(lambda: board.status, board, after_s=sent + WATCHDOG_WAIT_S)
    if status is None:
        return _failed("watchdog", "no status report from the board")
    waited = status.t_ms / 1000.0 - sent
    return Check("watchdog", status.watchdog_stopped,
                 f"wheels {'held' if status.watchdog_stopped else 'NOT held'} {waited:.1f} s "
                 f"after the last command (board stops them after 0.5 s)")


def _counts(board: MotorBoard, config: RobotConfig, seconds: float) -> Check:
    try:
        counts, elapsed = read_counts(board, seconds)
    except DeviceTimeoutError as exc:
        return _failed("gm tube", str(exc))
    tube = config.detector
    return judge_counts(counts, elapsed, tube.background_usv_h * tube.cps_per_usv_h)


def read_counts(board: MotorBoard, seconds: float) -> tuple[int, float]:
    """The tube's counts over at least ``seconds`` of board time, and that time, s, from the
    board's Geiger reports (one a second).

    Raises
    ------
    DeviceTimeoutError
        When the reports do not come.
    """
    first = _wait_for(lambda: board.geiger, board)
    if first is None:
        raise DeviceTimeoutError("no Geiger report from the board")
    last = _wait_for(lambda: board.geiger, board, after_s=first.t_ms / 1000.0 + seconds - 1e-3,
                     timeout_s=seconds + 5.0)
    if last is None:
        raise DeviceTimeoutError(f"the board's Geiger reports stopped within {seconds:.0f} s")
    return last.counts - first.counts, (last.t_ms - first.t_ms) / 1000.0


def _open_pozyx(config: RobotConfig) -> Any:
    from hwio.pozyx import Pozyx

    assert config.uwb_port is not None
    # a simulated robot's tag is a pty, which pypozyx cannot identify as a Pozyx
    return Pozyx(config.uwb_port, anchors=(), suppress_warnings=config.simulated)


def _tag_checks(config: RobotConfig, open_tag: Callable[[RobotConfig], Any]) -> list[Check]:
    from hwio.pozyx import Anchor

    if config.uwb_port is None:
        return [_failed("tag", "no [uwb] port configured: the robot cannot localise")]
    try:
        tag = open_tag(config)
        tag.configure_anchors([Anchor(a.id, a.x, a.y, a.z) for a in config.anchors])
        fixes = []
        for _ in range(FIXES_AT_REST):
            try:
                fix = tag.position()
            except HwioError:
                continue
            fixes.append((fix.x, fix.y))
        ranged = {}
        for a in config.anchors:
            try:
                ranged[a.id] = tag.range_to(a.id).range_m
            except HwioError:
                continue
    except HwioError as exc:
        return [_failed("tag", f"{config.uwb_port}: {exc}"), _failed("anchors", "no tag"),
                _failed("fix scatter", "no tag")]
    got = Check("tag", bool(fixes), f"{len(fixes)} of {FIXES_AT_REST} fixes at rest")
    return [got, judge_anchors(ranged, [a.id for a in config.anchors]), judge_scatter(fixes)]
