"""Host side of the Arduino motor board: messages of the serial link and the :class:`MotorBoard`.

Frames are those of :mod:`hwio.framing`; this module fixes what goes inside them (little-endian
``struct`` layouts, the same in ``firmware/radscan_motor/messages.h``):

====  ===============  =============  ============================================================
type  name             direction      payload
====  ===============  =============  ============================================================
0x01  SET_SPEED        host -> board  ``<hh`` left, right wheel speed in steps/s
0x02  HEARTBEAT        host -> board  empty; answered with an ACK, does not feed the watchdog
0x03  VERSION_REQUEST  host -> board  empty; answered with an ACK, then a VERSION
0x80  ACK              board -> host  ``<BB`` sequence number acknowledged, :class:`AckStatus`
0x81  ODOMETRY         board -> host  ``<Iii`` board time ms, cumulative left, right steps
0x82  BATTERY          board -> host  ``<IHh`` board time ms, voltage mV, current mA
0x83  STATUS           board -> host  ``<IBB`` board time ms, flags (bit 0: watchdog stop), errors
0x84  GEIGER           board -> host  ``<II`` board time ms, cumulative Geiger-Muller counts
0x85  VERSION          board -> host  ``<BBBB`` protocol version, firmware major, minor, patch
====  ===============  =============  ============================================================

The board stops both wheels :data:`WATCHDOG_MS` after the last valid SET_SPEED (the 0.5 s of ROS
diff-drive controllers, HARDWARE.md) and streams ODOMETRY every 50 ms, BATTERY, STATUS and GEIGER
every second. Every command is acknowledged with its own sequence number, so the host knows which
command the board took and resends one whose ACK did not come back. VERSION_REQUEST (firmware 1.1.0
on) says which firmware runs: :meth:`MotorBoard.version`; firmware 1.0.0 answers it UNKNOWN_TYPE.
"""

from __future__ import annotations

import enum
import logging
import numbers
import struct
import time
from dataclasses import dataclass
from typing import Any

from hwio.errors import (
    ConfigError,
    ConfigTypeError,
    DeviceStatusError,
    DeviceTimeoutError,
    HwioError,
    ProtocolError,
)
from hwio.framing import Frame, FrameDecoder, encode_frame
from hwio.serialport import SerialLike, open_port

log = logging.getLogger(__name__)

WATCHDOG_MS = 497  # mirrors kWatchdogMs: a stop within 0.5 s, latency included
MAX_STEPS_PER_S = 4000
"""Largest wheel speed the board accepts, steps/s (about 6.3 m/s on the thesis wheels: never a limit
in practice, it only rejects garbage)."""
PROTOCOL_VERSION = 1
"""Version of the link's message set and layouts this module speaks, as the board reports it in
VERSION (``kProtocolVersion`` in messages.h)."""


class MsgType(enum.IntEnum):
    """Message types of the motor-board link."""

    SET_SPEED = 0x01
    HEARTBEAT = 0x02
    VERSION_REQUEST = 0x03
    ACK = 0x80
    ODOMETRY = 0x81
    BATTERY = 0x82
    STATUS = 0x83
    GEIGER = 0x84
    VERSION = 0x85


class AckStatus(enum.IntEnum):
    """Status byte of an ACK."""

    OK = 0
    BAD_LENGTH = 1
    UNKNOWN_TYPE = 2
    OUT_OF_RANGE = 3


_ACK_MEANING = {
    AckStatus.BAD_LENGTH: "payload length wrong for the message type",
    AckStatus.UNKNOWN_TYPE: "the board does not know this message type",
    AckStatus.OUT_OF_RANGE: f"a wheel speed is beyond +-{MAX_STEPS_PER_S} steps/s",
}


@dataclass(frozen=True)
class Ack:
    """The board took (or refused) the command with sequence number ``seq``."""

    seq: int
    status: AckStatus


@dataclass(frozen=True)
class Odometry:
    """Cumulative step counts at board time ``t_ms``; forward counts up on both wheels."""

    t_ms: int
    left_steps: int
    right_steps: int


@dataclass(frozen=True)
class Battery:
    """Battery voltage (mV) and current (mA) at board time ``t_ms``."""

    t_ms: int
    voltage_mv: int
    current_ma: int


@dataclass(frozen=True)
class BoardStatus:
    """Board heartbeat: ``watchdog_stopped`` is True while the wheels are held by the watchdog;
    ``rx_errors`` counts bad frames the board dropped (saturates at 255)."""

    t_ms: int
    watchdog_stopped: bool
    rx_errors: int


@dataclass(frozen=True)
class Geiger:
    """Cumulative Geiger-Muller counts at board time ``t_ms``."""

    t_ms: int
    counts: int


@dataclass(frozen=True)
class FirmwareVersion:
    """What the board's VERSION reports: the link's ``protocol`` version and the firmware's
    ``major.minor.patch`` (``str()`` gives the latter).

    Examples
    --------
    >>> str(FirmwareVersion(protocol=1, major=1, minor=1, patch=0))
    '1.1.0'
    """

    protocol: int
    major: int
    minor: int
    patch: int

    def __str__(self) -> str:
        return f"{self.major}.{self.minor}.{self.patch}"


Message = Ack | Odometry | Battery | BoardStatus | Geiger | FirmwareVersion

_LAYOUTS: dict[MsgType, tuple[struct.Struct, Any]] = {
    MsgType.ACK: (struct.Struct("<BB"), lambda s, st: Ack(s, AckStatus(st))),
    MsgType.ODOMETRY: (struct.Struct("<Iii"), Odometry),
    MsgType.BATTERY: (struct.Struct("<IHh"), Battery),
    MsgType.STATUS: (struct.Struct("<IBB"), lambda t, f, e: BoardStatus(t, bool(f & 1), e)),
    MsgType.GEIGER: (struct.Struct("<II"), Geiger),
    MsgType.VERSION: (struct.Struct("<BBBB"), FirmwareVersion),
}
_SPEED = struct.Struct("<hh")


def parse_message(frame: Frame) -> Message:
    """Turn a board-to-host frame into its message record.

    Raises
    ------
    ProtocolError
        On an unknown type, a payload of the wrong length or an unknown ACK status.

    Examples
    --------
    >>> parse_message(Frame(seq=3, msg_type=0x80, payload=bytes([9, 0])))
    Ack(seq=9, status=<AckStatus.OK: 0>)
    """
    try:
        layout, build = _LAYOUTS[MsgType(frame.msg_type)]
    except (ValueError, KeyError):
        raise ProtocolError(
            f"msg_type 0x{frame.msg_type:02x} is not a board-to-host message"
        ) from None
    if len(frame.payload) != layout.size:
        raise ProtocolError(
            f"{MsgType(frame.msg_type).name} payload must be {layout.size} bytes, "
            f"got {len(frame.payload)}"
        )
    try:
        return build(*layout.unpack(frame.payload))
    except ValueError as err:
        raise ProtocolError(f"{MsgType(frame.msg_type).name} payload invalid: {err}") from None


def check_steps(left_sps: int, right_sps: int) -> None:
    """Raise unless both wheel rates are whole steps/s within +-:data:`MAX_STEPS_PER_S`.

    Raises
    ------
    ConfigTypeError
        When a rate is not an integer (``10.7``, NaN, a string).
    ConfigError
        When a rate is beyond the limit.

    Examples
    --------
    >>> check_steps(16, -16)
    >>> check_steps(10.7, 0)
    Traceback (most recent call last):
    ...
    hwio.errors.ConfigTypeError: left_sps must be an integer number of steps/s, got 10.7
    """
    for name, value in (("left_sps", left_sps), ("right_sps", right_sps)):
        if not isinstance(value, numbers.Integral) or isinstance(value, bool):
            raise ConfigTypeError(f"{name} must be an integer number of steps/s, got {value!r}")
        if not -MAX_STEPS_PER_S <= value <= MAX_STEPS_PER_S:
            raise ConfigError(f"{name} must be within +-{MAX_STEPS_PER_S} steps/s, got {value}")


def speed_payload(left_sps: int, right_sps: int) -> bytes:
    """Payload of SET_SPEED, after :func:`check_steps`.

    Examples
    --------
    >>> speed_payload(16, -16).hex()
    '1000f0ff'
    """
    check_steps(left_sps, right_sps)
    return _SPEED.pack(int(left_sps), int(right_sps))


class MotorBoard:
    """The Arduino stepper/odometry board on a serial port.

    Parameters
    ----------
    port : str or serial-like
        A pyserial URL (``"/dev/ttyACM0"``, ``"socket://host:port"``) or an already-open port.
    baudrate : int
        Serial rate; the firmware uses 115200.
    ack_timeout_s : float
        How long to wait for the ACK of a command before sending it again.
    retries : int
        How many times a command is sent before :class:`DeviceTimeoutError`.

    Examples
    --------
    >>> from hwio.fakes import FakeMotorBoard
    >>> with FakeMotorBoard() as fake, MotorBoard(fake.url) as board:
    ...     board.set_speeds(100, 100).status.name
    'OK'
    """

    def __init__(
        self,
        port: str | SerialLike,
        *,
        baudrate: int = 115200,
        ack_timeout_s: float = 0.1,
        retries: int = 3,
    ) -> None:
        if ack_timeout_s <= 0:
            raise ConfigError(f"ack_timeout_s must be > 0, got {ack_timeout_s}")
        if retries < 1:
            raise ConfigError(f"retries must be >= 1, got {retries}")
        self._port = open_port(port, baudrate=baudrate, timeout=0.01)
        self._decoder = FrameDecoder()
        self._ack_timeout_s = ack_timeout_s
        self._retries = retries
        self._seq = 0
        self.odometry: Odometry | None = None
        """Newest odometry report."""
        self.battery: Battery | None = None
        """Newest battery report."""
        self.status: BoardStatus | None = None
        """Newest board status report."""
        self.geiger: Geiger | None = None
        """Newest Geiger count report."""
        self.version_info: FirmwareVersion | None = None
        """Newest VERSION report (None until :meth:`version` asked for one)."""
        self.lost_frames = 0
        """Board frames that never arrived whole, from gaps in the board's sequence numbers."""
        self._last_rx_seq: int | None = None

    def set_speeds(self, left_sps: int, right_sps: int) -> Ack:
        """Command the wheel speeds in steps/s and wait for the board's ACK.

        A rate that is not a whole number within +-:data:`MAX_STEPS_PER_S` is refused: the board
        is told to stop (best effort; the caller has lost control of its speeds) and the error is
        raised.

        Raises
        ------
        ConfigError
            When a rate breaks :func:`check_steps` (:class:`ConfigTypeError` for a non-integer).
        DeviceStatusError
            When the board refuses the command.
        DeviceTimeoutError
            When no ACK arrives after ``retries`` sends.
        """
        try:
            payload = speed_payload(left_sps, right_sps)
        except ConfigError:
            self._stop_after_refusal()
            raise
        return self._command(MsgType.SET_SPEED, payload)

    def _stop_after_refusal(self) -> None:
        try:
            self._command(MsgType.SET_SPEED, speed_payload(0, 0))
        except (HwioError, OSError) as err:
            log.warning("could not stop the wheels after refusing a speed: %s", err)

    def heartbeat(self) -> Ack:
        """Check the link: send a HEARTBEAT and wait for its ACK (the wheels keep their speed)."""
        return self._command(MsgType.HEARTBEAT, b"")

    def version(self, timeout_s: float = 1.0) -> FirmwareVersion:
        """Ask the board which firmware it runs: send VERSION_REQUEST, wait for its ACK (resent
        like any command) and then for the VERSION frame, up to ``timeout_s`` after the ACK.

        The answer is also kept in :attr:`version_info`.

        Raises
        ------
        ConfigError
            When ``timeout_s`` is not > 0.
        DeviceStatusError
            When the board refuses the request; status UNKNOWN_TYPE means firmware 1.0.0 (or
            older), which predates the version message.
        DeviceTimeoutError
            When no ACK arrives after ``retries`` sends, or no VERSION within ``timeout_s`` of it.

        Examples
        --------
        >>> from hwio.fakes import FakeMotorBoard
        >>> with FakeMotorBoard() as fake, MotorBoard(fake.url) as board:
        ...     str(board.version(timeout_s=5.0))
        '1.1.0'
        >>> with FakeMotorBoard(firmware_version=None) as fake, MotorBoard(fake.url) as board:
        ...     board.version()
        Traceback (most recent call last):
        ...
        hwio.errors.DeviceStatusError: 'VERSION_REQUEST' failed with status 'UNKNOWN_TYPE': ...
        """
        if not timeout_s > 0:
            raise ConfigError(f"timeout_s must be > 0, got {timeout_s}")
        before = self.version_info
        try:
            self._command(MsgType.VERSION_REQUEST, b"")
        except DeviceStatusError as err:
            if err.status != AckStatus.UNKNOWN_TYPE.name:
                raise
            raise DeviceStatusError(
                err.command,
                err.status,
                "the motor board does not know the version message: its firmware predates it "
                "(firmware 1.0.0 or older; update the board's firmware)",
            ) from None
        deadline = time.monotonic() + timeout_s
        # the VERSION frame may have come in the same read as the ACK: _wait_ack kept it
        while self.version_info is None or self.version_info is before:
            if time.monotonic() >= deadline:
                raise DeviceTimeoutError(
                    f"motor board acknowledged VERSION_REQUEST but sent no VERSION within "
                    f"{timeout_s} s: the frame was lost, or its firmware may predate the version "
                    f"message"
                )
            self.poll()
        return self.version_info

    def poll(self) -> list[Message]:
        """Read whatever the board sent, update the newest reports and return the messages."""
        data = self._port.read(self._port.in_waiting or 1)
        while self._port.in_waiting:
            data += self._port.read(self._port.in_waiting)
        return self._absorb(data)

    def wait_ready(self, timeout_s: float = 3.0) -> None:
        """Wait until the board sends a valid frame.

        Opening the port of an Arduino Uno resets it, and its bootloader runs for about 1.5 s
        before the sketch starts; commands sent meanwhile are lost. The board streams odometry
        every 50 ms once it runs, so the first frame says it is ready.
        """
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.poll():
                return
        raise DeviceTimeoutError(f"motor board sent no valid frame within {timeout_s} s")

    def wait_odometry(self, timeout_s: float = 0.2) -> Odometry:
        """Wait for an odometry report newer than the one held now and return it."""
        before = self.odometry
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.poll()
            if self.odometry is not None and self.odometry is not before:
                return self.odometry
        raise DeviceTimeoutError(f"no odometry report from the motor board within {timeout_s} s")

    def close(self) -> None:
        """Stop the wheels (best effort) and close the port."""
        try:
            self.set_speeds(0, 0)
        except (DeviceTimeoutError, DeviceStatusError, OSError) as err:
            log.warning("could not stop the wheels before closing: %s", err)
        self._port.close()

    def __enter__(self) -> MotorBoard:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _command(self, msg_type: MsgType, payload: bytes) -> Ack:
        self._seq = (self._seq + 1) & 0xFF
        frame = encode_frame(self._seq, msg_type, payload)
        for attempt in range(self._retries):
            self._port.write(frame)
            ack = self._wait_ack(self._seq)
            if ack is not None:
                if ack.status != AckStatus.OK:
                    raise DeviceStatusError(
                        msg_type.name, ack.status.name, _ACK_MEANING[ack.status]
                    )
                return ack
            log.info("no ACK for %s seq %d (try %d)", msg_type.name, self._seq, attempt + 1)
        raise DeviceTimeoutError(
            f"motor board sent no ACK for {msg_type.name} after {self._retries} tries "
            f"of {self._ack_timeout_s} s"
        )

    def _wait_ack(self, seq: int) -> Ack | None:
        deadline = time.monotonic() + self._ack_timeout_s
        while time.monotonic() < deadline:
            for msg in self.poll():
                if isinstance(msg, Ack) and msg.seq == seq:
                    return msg
        return None

    def _absorb(self, data: bytes) -> list[Message]:
        messages = []
        for frame in self._decoder.feed(data):
            self._count_gap(frame.seq)
            try:
                msg = parse_message(frame)
            except ProtocolError as err:
                log.warning("motor board frame ignored: %s", err)
                continue
            self._remember(msg)
            messages.append(msg)
        return messages

    @property
    def bad_frames(self) -> int:
        """Received frames dropped for bad COBS, length or CRC."""
        return self._decoder.errors

    def _count_gap(self, seq: int) -> None:
        if self._last_rx_seq is not None:
            self.lost_frames += (seq - self._last_rx_seq - 1) & 0xFF
        self._last_rx_seq = seq

    def _remember(self, msg: Message) -> None:
        if isinstance(msg, Odometry):
            self.odometry = msg
        elif isinstance(msg, Battery):
            self.battery = msg
        elif isinstance(msg, BoardStatus):
            self.status = msg
        elif isinstance(msg, Geiger):
            self.geiger = msg
        elif isinstance(msg, FirmwareVersion):
            self.version_info = msg
