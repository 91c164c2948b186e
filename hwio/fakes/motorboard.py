"""A fake Arduino motor board: the firmware's ``Board`` logic (firmware/radscan_motor/board.cpp)
re-done in Python behind a pty or socket, so :class:`hwio.MotorBoard` can be tested end to end."""

from __future__ import annotations

import struct
from collections.abc import Callable

from hwio.fakes.base import FakeDevice, monotonic_ms
from hwio.framing import Frame, FrameDecoder, encode_frame
from hwio.motorboard import MAX_STEPS_PER_S, PROTOCOL_VERSION, WATCHDOG_MS, AckStatus, MsgType

ODOMETRY_PERIOD_MS = 50
SLOW_PERIOD_MS = 1000
FIRMWARE_VERSION = (1, 1, 0)
"""(major, minor, patch) the fake reports by default: the firmware's kFirmwareMajor, kFirmwareMinor
and kFirmwarePatch (firmware/radscan_motor/messages.h)."""


class FakeMotorBoard(FakeDevice):
    """Speaks the motor-board protocol, integrates the commanded speeds into step counts, and stops
    the wheels :data:`~hwio.motorboard.WATCHDOG_MS` after the last valid SET_SPEED.

    Parameters
    ----------
    transport : {"pty", "socket"}
        See :class:`~hwio.fakes.base.FakeDevice`.
    clock_ms : callable, optional
        Board time in ms; the monotonic clock by default.
    drop_acks : int
        Faults: swallow this many ACKs before answering (tests the host's resend).
    firmware_version : (int, int, int) or None
        (major, minor, patch) answered to VERSION_REQUEST; None emulates firmware 1.0.0, which
        predates the message and answers it with an ACK UNKNOWN_TYPE.

    Attributes
    ----------
    left_sps, right_sps : int
        Wheel speeds the board drives now.
    watchdog_stopped : bool
        True while the watchdog holds the wheels.
    battery_mv, battery_ma, geiger_counts : int
        Values reported in BATTERY and GEIGER.
    firmware_version : (int, int, int) or None
        As the parameter; settable (under :attr:`lock`) while the fake runs.
    protocol_version : int
        The protocol version reported in VERSION (:data:`~hwio.motorboard.PROTOCOL_VERSION`).

    Examples
    --------
    >>> with FakeMotorBoard() as fake:
    ...     fake.url.startswith("/dev/")
    True
    """

    def __init__(
        self,
        transport: str = "pty",
        clock_ms: Callable[[], int] = monotonic_ms,
        drop_acks: int = 0,
        firmware_version: tuple[int, int, int] | None = FIRMWARE_VERSION,
    ) -> None:
        super().__init__(transport)
        self._clock_ms = clock_ms
        self._decoder = FrameDecoder()
        self.drop_acks = drop_acks
        self.left_sps = 0
        self.right_sps = 0
        self.watchdog_stopped = True
        self.battery_mv = 12000
        self.battery_ma = 350
        self.geiger_counts = 0
        self.firmware_version = firmware_version
        self.protocol_version = PROTOCOL_VERSION
        self.commands: list[Frame] = []
        """Every valid frame received, in order."""
        self._steps = [0.0, 0.0]
        self._tx_seq = 0
        start = clock_ms()
        self._last_command = self._last_odometry = self._last_slow = self._last_t = start

    def on_bytes(self, data: bytes) -> bytes:
        now = self._clock_ms()
        self._integrate(now)
        return b"".join(self._handle(f, now) for f in self._decoder.feed(data))

    def on_idle(self) -> bytes:
        now = self._clock_ms()
        self._integrate(now)
        if not self.watchdog_stopped and now - self._last_command >= WATCHDOG_MS:
            self.left_sps = self.right_sps = 0
            self.watchdog_stopped = True
        slow = now - self._last_slow >= SLOW_PERIOD_MS
        if not slow and now - self._last_odometry < ODOMETRY_PERIOD_MS:
            return b""
        return self._reports(now, slow)

    @property
    def steps(self) -> tuple[int, int]:
        """Cumulative (left, right) steps driven."""
        return int(self._steps[0]), int(self._steps[1])

    def _integrate(self, now: int) -> None:
        dt = (now - self._last_t) / 1000.0
        self._steps[0] += self.left_sps * dt
        self._steps[1] += self.right_sps * dt
        self._last_t = now

    def _handle(self, frame: Frame, now: int) -> bytes:
        self.commands.append(frame)
        status = self._apply(frame, now)
        if self.drop_acks > 0:
            self.drop_acks -= 1
            out = b""
        else:
            out = self._send(MsgType.ACK, bytes((frame.seq, status)))
        version = self.firmware_version
        if frame.msg_type == MsgType.VERSION_REQUEST and status == AckStatus.OK and version:
            out += self._send(MsgType.VERSION, bytes((self.protocol_version, *version)))
        return out

    def _apply(self, frame: Frame, now: int) -> AckStatus:
        if frame.msg_type == MsgType.HEARTBEAT or (
            frame.msg_type == MsgType.VERSION_REQUEST and self.firmware_version is not None
        ):
            return AckStatus.OK if not frame.payload else AckStatus.BAD_LENGTH
        if frame.msg_type != MsgType.SET_SPEED:
            return AckStatus.UNKNOWN_TYPE
        if len(frame.payload) != 4:
            return AckStatus.BAD_LENGTH
        left, right = struct.unpack("<hh", frame.payload)
        if max(abs(left), abs(right)) > MAX_STEPS_PER_S:
            return AckStatus.OUT_OF_RANGE
        self.left_sps, self.right_sps = left, right
        self.watchdog_stopped = False
        self._last_command = now
        return AckStatus.OK

    def _reports(self, now: int, slow: bool) -> bytes:
        t = now & 0xFFFFFFFF
        left, right = self.steps
        out = self._send(MsgType.ODOMETRY, struct.pack("<Iii", t, left, right))
        self._last_odometry = now
        if slow:
            self._last_slow = now
            errors = min(self._decoder.errors, 255)
            out += self._send(
                MsgType.BATTERY, struct.pack("<IHh", t, self.battery_mv, self.battery_ma)
            )
            out += self._send(
                MsgType.STATUS, struct.pack("<IBB", t, int(self.watchdog_stopped), errors)
            )
            out += self._send(MsgType.GEIGER, struct.pack("<II", t, self.geiger_counts))
        return out

    def _send(self, msg_type: MsgType, payload: bytes) -> bytes:
        frame = encode_frame(self._tx_seq, msg_type, payload)
        self._tx_seq = (self._tx_seq + 1) & 0xFF
        return frame
