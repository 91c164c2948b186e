"""The real robot behind the :class:`~hwio.robot.Robot` interface: the Arduino motor board for the
wheels and odometry, the Pozyx tag for UWB fixes and ranges (thesis chapter 3), the Hokuyo URG-04LX
for the range ahead."""

from __future__ import annotations

import logging
import math
import time

from hwio.errors import ConfigError, DeviceTimeoutError, HwioError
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
from hwio.urg import URG, forward_clearance

log = logging.getLogger(__name__)

KEEPALIVE_S = 0.2
"""How often :meth:`HardwareRobot.sleep` repeats the last command, well inside the board's 0.5 s
watchdog, so a controller that sleeps between commands does not stop the wheels."""
TAG_SILENT_LIMIT = 20
"""Consecutive reads the Pozyx tag may time out or stay silent before :class:`HardwareRobot`
raises: 2 s at the thesis's 10 Hz. A tag that answers "no fix" (occlusion, too few anchors) is an
outage the EKF coasts through, however long; a tag that does not answer at all is a fault."""
UWB_PERIOD_S = 0.1
"""Least time between two position fixes :meth:`HardwareRobot.read_uwb` asks the tag for: the
thesis's 10 Hz, the simulated robot's rate, which the EKF is tuned on. Each fix is a dozen serial
exchanges with the tag; at the control loop's 25 Hz they were a third of the mission's CPU in
the hil benchmark."""
URG_HALF_WIDTH_M = 0.16
"""Half width of the corridor :meth:`HardwareRobot.forward_range` keeps clear: half the thesis
robot's 0.28 m body width (Table 3.1; the 0.255 m track width is narrower, between the wheels'
centres) plus a 2 cm margin."""
URG_HALF_ANGLE_RAD = math.radians(60.0)
"""Half of the front sector :meth:`HardwareRobot.forward_range` scans: +-60 degrees covers a
0.16 m half-width corridor from 9 cm ahead of the sensor on, inside the robot's 0.175 m half
length."""


class HardwareRobot(Robot):
    """The thesis robot: a :class:`MotorBoard` and, optionally, a :class:`Pozyx` tag and a
    Hokuyo :class:`~hwio.urg.URG` for the forward range.

    Parameters
    ----------
    board : MotorBoard
        The stepper/odometry board.
    tag : Pozyx or None
        The UWB tag; without one, :meth:`read_uwb` and :meth:`read_ranges` report nothing.
    track_width_m, wheel_diameter_m, steps_per_rev
        Geometry (thesis Table 3.1 by default).
    uwb_period_s : float
        Least time between two fixes asked of the tag (:data:`UWB_PERIOD_S`); a read sooner
        reports None, as a tag whose next fix has not arrived.
    tag_silent_limit : int
        Consecutive tag timeouts (see :data:`TAG_SILENT_LIMIT`) before :meth:`read_uwb` and
        :meth:`read_ranges` raise :class:`~hwio.errors.DeviceTimeoutError`.
    urg : URG or None
        The laser range finder, mounted at the robot centre facing the heading; its laser is
        switched on here and off by :meth:`close`, which also closes it. Without one,
        :meth:`forward_range` is None and the mission's obstacle stop is off.
    urg_half_width_m : float
        Half width of the corridor ahead that :meth:`forward_range` keeps clear
        (:data:`URG_HALF_WIDTH_M`: the body's half width plus a margin).
    urg_half_angle_rad : float
        Half of the front sector each :meth:`forward_range` scans (:data:`URG_HALF_ANGLE_RAD`).
    simulated : bool
        The devices are simulated hardware behind real ports (``radscan hil``), not a robot in a
        room: :attr:`simulated`, so that its surveys are reported as SIMULATED.

    Capabilities: :attr:`real_time` is True (:meth:`sleep` waits in wall-clock time);
    :meth:`take_collision` is always False, the thesis robot has no bumper; :attr:`true_pose` is
    None.

    A "no fix" from the tag is logged at INFO and reported as None; a timeout is logged at WARNING
    and counted in :attr:`tag_timeouts`; a non-finite or out-of-range wheel speed stops the wheels
    and raises :class:`~hwio.errors.ConfigError`.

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
        uwb_period_s: float = UWB_PERIOD_S,
        tag_silent_limit: int = TAG_SILENT_LIMIT,
        urg: URG | None = None,
        urg_half_width_m: float = URG_HALF_WIDTH_M,
        urg_half_angle_rad: float = URG_HALF_ANGLE_RAD,
        simulated: bool = False,
    ) -> None:
        for name, value in (
            ("track_width_m", track_width_m),
            ("wheel_diameter_m", wheel_diameter_m),
            ("steps_per_rev", steps_per_rev),
            ("tag_silent_limit", tag_silent_limit),
            ("urg_half_width_m", urg_half_width_m),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be a finite number > 0, got {value!r}")
        if not (math.isfinite(uwb_period_s) and uwb_period_s >= 0):
            raise ConfigError(f"uwb_period_s must be a finite number >= 0, got {uwb_period_s!r}")
        if not 0.0 < urg_half_angle_rad <= math.pi:
            raise ConfigError(f"urg_half_angle_rad must be in (0, pi], got {urg_half_angle_rad!r}")
        self.urg = urg
        self.urg_half_width_m = urg_half_width_m
        self._urg_steps: tuple[int, int] | None = None
        self._urg_reach_m = math.inf
        if urg is not None:
            self._urg_steps = urg.params.sector(urg_half_angle_rad)
            self._urg_reach_m = urg.params.dmax_mm / 1000.0
            urg.laser_on()
        self.uwb_period_s = uwb_period_s
        self._fix_asked = -math.inf
        self.tag_silent_limit = tag_silent_limit
        self.tag_timeouts = 0
        """Consecutive tag reads that timed out (0 after any answer)."""
        self.board = board
        self.tag = tag
        self.track_width_m = track_width_m
        self.wheel_diameter_m = wheel_diameter_m
        self.steps_per_rev = steps_per_rev
        self.simulated = simulated
        self._command = (0, 0)
        self._sent_at = time.monotonic()
        self._offset: float | None = None

    def steps_per_s(self, speed_mps: float) -> int:
        """Wheel surface speed in m/s as the nearest stepper rate in steps/s.

        Raises
        ------
        ConfigError
            When the speed is not finite or needs more than the board's limit.
        """
        if not math.isfinite(speed_mps):
            raise ConfigError(f"wheel speed must be finite, got {speed_mps!r}")
        rate = speed_mps * self.steps_per_rev / (math.pi * self.wheel_diameter_m)
        # checked before round(), which raises OverflowError on the inf of a huge speed;
        # |rate| <= MAX + 0.5 is exactly |round(rate)| <= MAX (4000.5 rounds to even)
        if abs(rate) > MAX_STEPS_PER_S + 0.5:
            raise ConfigError(
                f"wheel speed {speed_mps} m/s needs {rate:.0f} steps/s, over {MAX_STEPS_PER_S}"
            )
        return round(rate)

    def set_wheel_speeds(self, left_mps: float, right_mps: float) -> None:
        """Command the wheel speeds; a speed that is not finite or beyond the board's limit stops
        the wheels and raises :class:`~hwio.errors.ConfigError` (the caller lost control)."""
        try:
            command = (self.steps_per_s(left_mps), self.steps_per_s(right_mps))
        except ConfigError:
            self._command = (0, 0)
            self._send()
            raise
        self._command = command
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
        now = time.monotonic()
        if self.tag is None or now - self._fix_asked < self.uwb_period_s:
            return None
        self._fix_asked = now
        try:
            fix = self.tag.position()
        except HwioError as err:
            self._tag_failed(err, "no UWB fix")
            return None
        self.tag_timeouts = 0
        return fix

    def read_ranges(self) -> list[AnchorRange]:
        if self.tag is None:
            return []
        out = []
        for anchor in self.tag.anchors:
            try:
                reading = self.tag.range_to(anchor.anchor_id)
            except HwioError as err:
                self._tag_failed(err, f"no range to {anchor.anchor_id:#06x}")
                continue
            self.tag_timeouts = 0
            out.append(AnchorRange(self.time(), anchor.anchor_id, reading.range_m))
        return out

    def forward_range(self) -> float | None:
        """Distance ahead to the nearest obstacle in the robot's corridor, m: one scan (GD) of the
        front sector through :func:`~hwio.urg.forward_clearance`; ``math.inf`` when nothing is
        within the sensor's DMAX; None without a URG.

        The scan blocks for the sensor's next rotation (100 ms) and the transfer of the reply.

        Raises
        ------
        HwioError
            Any error of the URG (:class:`~hwio.errors.DeviceTimeoutError`,
            :class:`~hwio.errors.DeviceStatusError`, :class:`~hwio.errors.ChecksumError`, ...),
            let through on purpose: a failing sensor must not read as a clear way ahead, so the
            error ends the mission, which stops the wheels on an exception.
        """
        if self.urg is None or self._urg_steps is None:
            return None
        scan = self.urg.scan(*self._urg_steps)
        return forward_clearance(scan, self.urg_half_width_m, self._urg_reach_m)

    def time(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        """Wait ``seconds``, resending a moving command every :data:`KEEPALIVE_S` (the board's
        watchdog stops the wheels 0.5 s after the last one), then read what the board sent.

        The reports wait in the port's buffer meanwhile (the odometry stream is about 400 B/s):
        polling the port through the wait woke the process at every byte and every 10 ms read
        timeout, a sixth of the mission's CPU on the firmware board in the hil benchmark.
        """
        end = time.monotonic() + seconds
        while (now := time.monotonic()) < end:
            moving = self._command != (0, 0)
            if moving and now - self._sent_at >= KEEPALIVE_S:
                self._send()
                continue
            due = min(end, self._sent_at + KEEPALIVE_S) if moving else end
            time.sleep(max(0.0, due - now))
        self.board.poll()

    def close(self) -> None:
        """Stop the wheels and close the board; switch the URG's laser off (best effort: a failure
        is logged) and close it, whatever happened to the board."""
        try:
            try:
                self.stop()
            except DeviceTimeoutError as err:
                log.warning("could not stop the wheels: %s", err)
            self.board.close()
        finally:
            if self.urg is not None:
                try:
                    self.urg.laser_off()
                except (HwioError, OSError) as err:  # OSError: pyserial's port errors
                    log.warning("could not switch the URG's laser off: %s", err)
                finally:
                    self.urg.close()

    def _tag_failed(self, err: HwioError, what: str) -> None:
        """A missed fix or range under UWB occlusion is normal (the EKF coasts, logged at INFO);
        a silent tag is not: WARNING, and an error after ``tag_silent_limit`` in a row."""
        if not isinstance(err, DeviceTimeoutError):
            self.tag_timeouts = 0
            log.info("%s: %s", what, err)
            return
        self.tag_timeouts += 1
        log.warning("%s: %s (%d in a row)", what, err, self.tag_timeouts)
        if self.tag_timeouts >= self.tag_silent_limit:
            raise DeviceTimeoutError(
                f"Pozyx tag timed out {self.tag_timeouts} times in a row "
                f"(tag_silent_limit {self.tag_silent_limit}): {err}"
            ) from err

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
