"""The real robot's commands: ``radscan check``, ``radscan calibrate`` and what
``radscan scan --robot`` does before the wheels move.

Exit codes as the rest of the command line: 0 when every check passed (or the calibration was
written), 2 with one line naming the cause otherwise (a bad configuration, a failed check).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from hwio.errors import HwioError
from radscan.errors import RobotConfigError

if TYPE_CHECKING:
    from radscan.robotconfig import RobotConfig
    from radscan.robots import RobotFactory
    from radscan.scenario import Scenario

EXIT_OK, EXIT_USAGE = 0, 2
#: Counting time of the tube check before a scan, s, as ``radscan check``'s: at a background
#: of 0.1 uSv/h a 2.9 cps/(uSv/h) tube gives no count in 10 s 5 % of the time, in 30 s 0.02 %.
SCAN_PREFLIGHT_COUNT_S = 30.0


@dataclasses.dataclass(frozen=True)
class RealScan:
    """Scans of the real robot, ready to start: its configuration, the calibration's warning
    (None when it holds), the default scenario measured with the configured tube and the
    robot's factory."""

    config: RobotConfig
    stale: str | None
    scenario: Scenario
    robot_factory: RobotFactory

    def measured(self, scenario: Scenario) -> Scenario:
        """Another scenario measured with the configured tube."""
        return with_tube(scenario, self.config, self.stale)


def ready_to_scan(args: argparse.Namespace) -> RealScan:
    """Load the robot configuration of ``scan --robot`` (or ``serve --robot``), refuse a stale
    calibration (unless ``--allow-stale-calibration``, then the report says so) and run the
    preflight; the wheels move only when every check passed.

    Raises
    ------
    RobotConfigError
        The cause in one line: a bad configuration, a stale calibration, a failed check.
    """
    from radscan.preflight import preflight
    from radscan.robotconfig import load_robot_config
    from radscan.robots import hardware_robot
    from radscan.scenario import load_scenario

    config = load_robot_config(args.robot)
    today = datetime.date.today()
    stale = config.calibration_problem(today)
    if stale is not None and not args.allow_stale_calibration:
        raise RobotConfigError(f"{config.path}: {stale}; calibrate the tube (radscan calibrate) "
                               f"or scan with --allow-stale-calibration")
    scenario = load_scenario(args.scenario)
    records = args.out or getattr(args, "resume", None) or Path("radscan-scans")
    checks = preflight(config, records=records, today=today, count_seconds=SCAN_PREFLIGHT_COUNT_S)
    print(f"preflight of {config.name}:")
    for check in checks:
        print("  " + check.line())
    failed = [c.name for c in checks if not c.passed and not (
        c.name == "calibration" and args.allow_stale_calibration)]
    if failed:
        raise RobotConfigError(f"{config.path}: preflight failed ({', '.join(failed)}): the "
                               f"wheels were not moved")
    return RealScan(config, stale, with_tube(scenario, config, stale), hardware_robot(config))


def with_tube(scenario: Scenario, config: RobotConfig, stale: str | None) -> Scenario:
    """``scenario`` measured with the configured tube: its detector and instrument record (with
    the warning of a calibration used past its date)."""
    tube = config.detector
    instrument = tube.record()
    if stale is not None:
        instrument["calibration_warning"] = f"{stale}: scanned with --allow-stale-calibration"
    return dataclasses.replace(scenario, detector=tube.detector(), instrument=instrument)


def add_check(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    check = sub.add_parser("check", help="preflight of the real robot before a survey")
    check.add_argument("--robot", type=Path, required=True, help="robot configuration (TOML)")
    check.add_argument("--seconds", type=float, default=30.0,
                       help="counting time of the GM tube check (default 30)")
    check.add_argument("--out", type=Path, default=Path("radscan-scans"),
                       help="where the survey records will go (its free disk is checked)")
    check.set_defaults(run=_check)


def add_calibrate(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    cal = sub.add_parser("calibrate", help="the GM tube's sensitivity from a known field")
    cal.add_argument("--robot", type=Path, required=True, help="robot configuration (TOML)")
    cal.add_argument("--reference-usv-h", type=float, required=True,
                     help="the reference field at the tube, uSv/h above the background")
    cal.add_argument("--seconds", type=float, default=300.0,
                     help="counting time (default 300)")
    cal.add_argument("--source", default="", help="what gave the field (written as reference)")
    cal.set_defaults(run=_calibrate)


def _check(args: argparse.Namespace) -> int:
    from radscan.preflight import preflight
    from radscan.robotconfig import load_robot_config

    config = load_robot_config(args.robot)
    print(f"radscan check: {config.name} ({args.robot})")
    checks = preflight(config, records=args.out, today=datetime.date.today(),
                       count_seconds=_seconds(args.seconds))
    for check in checks:
        print(check.line())
    failed = [c.name for c in checks if not c.passed]
    if failed:
        print(f"radscan: error: {len(failed)} check(s) failed: {', '.join(failed)}",
              file=sys.stderr)
        return EXIT_USAGE
    print("all checks passed: ready to survey")
    return EXIT_OK


def sensitivity(counts: int, seconds: float, reference_usv_h: float, background_usv_h: float,
                dead_time_s: float) -> tuple[float, float]:
    """The tube's sensitivity, cps per uSv/h, and its standard uncertainty, from ``counts``
    recorded over ``seconds`` in a field ``reference_usv_h`` above the background.

    The recorded rate is corrected for the non-paralysable dead time (Knoll, section 4.VII:
    ``n = m / (1 - m tau)``) and divided by the total field (reference plus background); the
    uncertainty is the counts' Poisson one carried through the correction.

    Examples
    --------
    >>> s, u = sensitivity(3000, 300.0, 3.3, 0.1, 190e-6)
    >>> round(s, 3), round(u, 3)
    (2.947, 0.054)
    """
    if counts <= 0 or seconds <= 0 or reference_usv_h <= 0:
        raise ValueError(f"a calibration needs counts, time and a field > 0, got {counts}, "
                         f"{seconds}, {reference_usv_h}")
    m = counts / seconds
    if m * dead_time_s >= 1:
        raise ValueError(f"{m:.0f} cps saturates a tube of {dead_time_s} s dead time")
    n = m / (1.0 - m * dead_time_s)
    field = reference_usv_h + background_usv_h
    dn_dm = 1.0 / (1.0 - m * dead_time_s) ** 2
    return n / field, dn_dm * math.sqrt(counts) / seconds / field


def _calibrate(args: argparse.Namespace) -> int:
    from hwio.motorboard import MotorBoard
    from radscan.preflight import BOARD_READY_S, read_counts
    from radscan.robotconfig import load_robot_config, write_calibration

    config = load_robot_config(args.robot)
    if not (math.isfinite(args.reference_usv_h) and args.reference_usv_h > 0):
        raise RobotConfigError(f"--reference-usv-h must be a positive dose rate, got "
                               f"{args.reference_usv_h}")
    seconds = _seconds(args.seconds)
    print(f"radscan calibrate: counting {seconds:.0f} s in {args.reference_usv_h} uSv/h "
          f"(plus {config.detector.background_usv_h} uSv/h background) ...")
    try:
        with MotorBoard(config.board_port) as board:
            board.wait_ready(BOARD_READY_S)
            counts, elapsed = read_counts(board, seconds)
    except HwioError as exc:
        raise RobotConfigError(f"{config.board_port}: {exc}") from None
    tube = config.detector
    try:
        s, u = sensitivity(counts, elapsed, args.reference_usv_h, tube.background_usv_h,
                           tube.dead_time_s)
    except ValueError as exc:
        raise RobotConfigError(f"calibration failed: {exc}") from None
    today = datetime.date.today()
    what = args.source or "reference field"
    reference = (f"{what}, {args.reference_usv_h} uSv/h: {counts} counts in {elapsed:.0f} s, "
                 f"{s:.3f} +- {u:.3f} cps per uSv/h")
    write_calibration(config, s, today, reference)
    print(f"sensitivity {s:.3f} +- {u:.3f} cps per uSv/h ({counts} counts in {elapsed:.0f} s; "
          f"was {tube.cps_per_usv_h}); written to {args.robot} with the date {today}")
    return EXIT_OK


def _seconds(value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise RobotConfigError(f"--seconds must be a positive number, got {value}")
    return value
