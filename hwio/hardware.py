"""The real robot behind the :class:`~hwio.robot.Robot` interface: the Arduino motor board for the
wheels and odometry, the Pozyx tag for UWB fixes and ranges (thesis chapter 3)."""

from __future__ import annotations

import logging
import math
import time

from hwio.errors import DeviceTimeoutError, HwioError
from hwio.motorboard import MAX_STEPS_PER_S, MotorBoard
from hwio.pozyx import Pozyx
from hwio.robot import (
    THESIS_STEPS_PER_REV,
    THESIS_TRACK_WIDTH_M,
    THESIS_WHEEL_DIAMETER_M,
    AnchorRange,
    GeigerReading,
    OdometryReading,
    Robot,
    UwbFix,
)

log = logging.getLogger(__name__)

KEEPALIVE_S = 0.2
"""How often :meth:`HardwareRobot.sleep` repeats the last command, well inside the board's 0.5 s
watchdog, so a controller that sleeps between commands does not stop the wheels."""


class HardwareRobot(Robot):
    """The thesis robot: a :class:`MotorBoard` and, optionally, a :class:`Pozyx` tag.

    Parameters
    ----------
    board : MotorBoard
        The stepper/odometry board.
    tag : Pozyx or None
        The UWB tag; without one, :meth:`read_uwb` and :meth:`read_ranges` report nothing.
    track_width_m, wheel_diameter_m, steps_per_rev
        Geometry (thesis Table 3.1 by default).

    Examples
    --------
    >>> from hwio.fakes import FakeMotorBoard
    >>> with FakeMotorBoard() as fake, HardwareRobot(MotorBoard(fake.url)) as robot:
    ...     robot.set_wheel_speeds(0.05, 0.05)
    ...     fake.left_sps
    32
    """

    def __init__(
        self,
        board: MotorBoard,
        tag: Pozyx | None = None,
        *,
        track_width_m: float = THESIS_TRACK_WIDTH_M,
        wheel_diameter_m: float = THESIS_WHEEL_DIAMETER_M,
        steps_per_rev: int = THESIS_STEPS_PER_REV,
    ) -> None:
        for name, value in (
            ("track_width_m", track_width_m),
            ("wheel_diameter_m", wheel_diameter_m),
            ("steps_per_rev", steps_per_rev),
        ):
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value}")
        self.board = board
        self.tag = tag
        self.track_width_m = track_width_m
        self.wheel_diameter_m = wheel_diameter_m
        self.steps_per_rev = steps_per_rev
        self._command = (0, 0)
        self._sent_at = time.monotonic()
        self._offset: float | None = None

    def steps_per_s(self, speed_mps: float) -> int:
        """Wheel surface speed in m/s as the nearest stepper rate in steps/s."""
        sps = round(speed_mps * self.steps_per_rev / (math.pi * self.wheel_diameter_m))
        if abs(sps) > MAX_STEPS_PER_S:
            raise ValueError(
                f"wheel speed {speed_mps} m/s needs {sps} steps/s, over {MAX_STEPS_PER_S}"
            )
        return sps

    def set_wheel_speeds(self, left_mps: float, right_mps: float) -> None:
        self._command = (self.steps_per_s(left_mps), self.steps_per_s(right_mps))
        self._send()

    def read_odometry(self) -> OdometryReading:
        """The newest step counts, time-stamped on :meth:`time`'s clock (not the board's)."""
        self.board.poll()
        odo = self.board.odometry or self.board.wait_odometry()
        return OdometryReading(self._host_time(odo.t_ms), odo.left_steps, odo.right_steps)

    def read_geiger(self) -> GeigerReading | None:
        """The board's newest GEIGER report on :meth:`time`'s clock, or None before the first."""
        self.board.poll()
        geiger = self.board.geiger
        if geiger is None:
            return None
        # the offset comes from the odometry stream; a GEIGER report may be up to its period old,
        # which must not look like a board restart
        board_s = geiger.t_ms / 1000.0
        t = board_s + self._offset if self._offset is not None else self._host_time(geiger.t_ms)
        return GeigerReading(t, geiger.counts)

    def read_uwb(self) -> UwbFix | None:
        if self.tag is None:
            return None
        try:
            return self.tag.position()
        except HwioError as err:  # a missed fix is normal under UWB occlusion; the EKF coasts
            log.info("no UWB fix: %s", err)
            return None

    def read_ranges(self) -> list[AnchorRange]:
        if self.tag is None:
            return []
        out = []
        for anchor in self.tag.anchors:
            try:
                reading = self.tag.range_to(anchor.anchor_id)
            except HwioError as err:
                log.info("no range to %#06x: %s", anchor.anchor_id, err)
                continue
            out.append(AnchorRange(self.time(), anchor.anchor_id, reading.range_m))
        return out

    def time(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (now := time.monotonic()) < end:
            if now - self._sent_at >= KEEPALIVE_S and self._command != (0, 0):
                self._send()
            self.board.poll()

    def close(self) -> None:
        try:
            self.stop()
        except DeviceTimeoutError as err:
            log.warning("could not stop the wheels: %s", err)
        self.board.close()

    def _host_time(self, board_ms: int) -> float:
        # offset = host time - board time, kept at its smallest (the least delayed report); a jump
        # up by more than a second means the board restarted its clock
        board_s = board_ms / 1000.0
        candidate = time.monotonic() - board_s
        if self._offset is None or candidate < self._offset or candidate > self._offset + 1.0:
            self._offset = candidate
        return board_s + self._offset

    def _send(self) -> None:
        self.board.set_speeds(*self._command)
        self._sent_at = time.monotonic()
