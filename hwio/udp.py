"""The UDP link between the ControlApp and the robot (thesis chapter 3: port 9808).

Every datagram is one packet with a fixed little-endian layout::

    magic "RS" | version:u8 | type:u8 | seq:u32 | send_time:f64 | payload | crc:u16

``send_time`` is the sender's monotonic clock in seconds and ``crc`` is CRC-16/CCITT-FALSE (as on
the motor-board link) over everything before it. Payloads:

====  =====================  ==================================================================
type  name                   payload
====  =====================  ==================================================================
1     :class:`WheelCommand`  ``<ff`` left, right wheel speed m/s (app -> robot)
2     :class:`RobotState`    ``<fffff8H`` x, y m, theta rad, v m/s, w rad/s, 8 distance-sensor
                             ranges mm (0xFFFF = none) (robot -> app)
3     heartbeat              empty, about 1 Hz, either way
====  =====================  ==================================================================

Receivers drop duplicated and reordered packets (sequence number not newer than the newest seen,
in serial-number arithmetic so the counter may wrap) and stale ones: packets whose one-way delay is
more than ``max_age_s`` above the smallest delay seen, measured as arrival time minus send time, so
no clock synchronisation is needed. The robot side stops the wheels when no fresh command has come
for ``command_timeout_s``.
"""

from __future__ import annotations

import enum
import logging
import socket
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from hwio.errors import ChecksumError, ProtocolError
from hwio.framing import crc16_ccitt_false

log = logging.getLogger(__name__)

DEFAULT_PORT = 9808
MAGIC = b"RS"
VERSION = 1
_HEADER = struct.Struct("<2sBBId")
_CRC = struct.Struct("<H")
N_DISTANCES = 8
NO_DISTANCE = 0xFFFF


class PacketType(enum.IntEnum):
    """Packet types of the UDP link."""

    WHEEL_COMMAND = 1
    ROBOT_STATE = 2
    HEARTBEAT = 3


@dataclass(frozen=True)
class WheelCommand:
    """Left and right wheel surface speeds in m/s."""

    left_mps: float
    right_mps: float

    _LAYOUT = struct.Struct("<ff")

    def pack(self) -> bytes:
        return self._LAYOUT.pack(self.left_mps, self.right_mps)

    @classmethod
    def unpack(cls, payload: bytes) -> WheelCommand:
        return cls(*cls._LAYOUT.unpack(payload))


@dataclass(frozen=True)
class RobotState:
    """Pose, speeds and distance-sensor ranges the robot reports.

    ``distances_m`` holds up to 8 ranges in metres; missing ones are sent as 0xFFFF and come back
    as NaN.
    """

    x: float
    y: float
    theta: float
    v: float = 0.0
    w: float = 0.0
    distances_m: tuple[float, ...] = field(default=())

    _LAYOUT = struct.Struct(f"<fffff{N_DISTANCES}H")

    def pack(self) -> bytes:
        if len(self.distances_m) > N_DISTANCES:
            raise ProtocolError(
                f"distances_m must hold at most {N_DISTANCES} ranges, got {len(self.distances_m)}"
            )
        mm = [_to_mm(d) for d in self.distances_m]
        mm += [NO_DISTANCE] * (N_DISTANCES - len(mm))
        return self._LAYOUT.pack(self.x, self.y, self.theta, self.v, self.w, *mm)

    @classmethod
    def unpack(cls, payload: bytes) -> RobotState:
        x, y, theta, v, w, *mm = cls._LAYOUT.unpack(payload)
        dist = tuple(float("nan") if d == NO_DISTANCE else d / 1000.0 for d in mm)
        return cls(x, y, theta, v, w, dist)


def _to_mm(d: float) -> int:
    if d != d:  # NaN: no reading
        return NO_DISTANCE
    if not 0.0 <= d < NO_DISTANCE / 1000.0:
        raise ProtocolError(f"distance must be in 0..65.534 m or NaN, got {d}")
    return round(d * 1000.0)


_PAYLOADS: dict[PacketType, type[WheelCommand] | type[RobotState] | None] = {
    PacketType.WHEEL_COMMAND: WheelCommand,
    PacketType.ROBOT_STATE: RobotState,
    PacketType.HEARTBEAT: None,
}


@dataclass(frozen=True)
class Packet:
    """One decoded packet; ``message`` is None for a heartbeat."""

    msg_type: PacketType
    seq: int
    send_time: float
    message: WheelCommand | RobotState | None


def encode_packet(seq: int, send_time: float, message: WheelCommand | RobotState | None) -> bytes:
    """The datagram of ``message`` (None: a heartbeat).

    Examples
    --------
    >>> data = encode_packet(1, 0.5, WheelCommand(0.1, -0.1))
    >>> decode_packet(data).message
    WheelCommand(left_mps=0.10000000149011612, right_mps=-0.10000000149011612)
    """
    if not 0 <= seq <= 0xFFFFFFFF:
        raise ProtocolError(f"seq must be in 0..2**32-1, got {seq}")
    if message is None:
        msg_type, payload = PacketType.HEARTBEAT, b""
    elif isinstance(message, WheelCommand):
        msg_type, payload = PacketType.WHEEL_COMMAND, message.pack()
    else:
        msg_type, payload = PacketType.ROBOT_STATE, message.pack()
    body = _HEADER.pack(MAGIC, VERSION, msg_type, seq, send_time) + payload
    return body + _CRC.pack(crc16_ccitt_false(body))


def decode_packet(data: bytes) -> Packet:
    """Decode one datagram.

    Raises
    ------
    ProtocolError
        On a short datagram, wrong magic, version, type or payload size.
    ChecksumError
        When the CRC does not match.

    Examples
    --------
    >>> decode_packet(encode_packet(5, 1.5, None))
    Packet(msg_type=<PacketType.HEARTBEAT: 3>, seq=5, send_time=1.5, message=None)
    """
    if len(data) < _HEADER.size + _CRC.size:
        raise ProtocolError(
            f"packet must be at least {_HEADER.size + _CRC.size} bytes, got {len(data)}"
        )
    body, (crc,) = data[: -_CRC.size], _CRC.unpack(data[-_CRC.size :])
    if crc != crc16_ccitt_false(body):
        raise ChecksumError(
            f"packet CRC is 0x{crc:04x}, its bytes give 0x{crc16_ccitt_false(body):04x}"
        )
    magic, version, raw_type, seq, send_time = _HEADER.unpack_from(body)
    if magic != MAGIC:
        raise ProtocolError(f"packet magic must be {MAGIC!r}, got {magic!r}")
    if version != VERSION:
        raise ProtocolError(f"packet version must be {VERSION}, got {version}")
    try:
        msg_type = PacketType(raw_type)
    except ValueError:
        raise ProtocolError(f"packet type {raw_type} is unknown") from None
    payload = body[_HEADER.size :]
    kind = _PAYLOADS[msg_type]
    size = 0 if kind is None else kind._LAYOUT.size
    if len(payload) != size:
        raise ProtocolError(f"{msg_type.name} payload must be {size} bytes, got {len(payload)}")
    return Packet(msg_type, seq, send_time, None if kind is None else kind.unpack(payload))


class PacketFilter:
    """Accepts only fresh packets: newer sequence number and a one-way delay near the best seen.

    Attributes
    ----------
    dropped : dict of str to int
        Dropped packets by reason: ``"corrupt"``, ``"old"`` (duplicated or reordered), ``"stale"``.
    """

    def __init__(self, max_age_s: float = 0.5) -> None:
        if max_age_s <= 0:
            raise ValueError(f"max_age_s must be > 0, got {max_age_s}")
        self.max_age_s = max_age_s
        self._last_seq: int | None = None
        self._min_delay = float("inf")
        self.dropped = {"corrupt": 0, "old": 0, "stale": 0}

    def accept(self, packet: Packet, recv_time: float) -> bool:
        """True when ``packet``, received at ``recv_time`` (receiver clock), is fresh."""
        if self._last_seq is not None and not _newer(packet.seq, self._last_seq):
            self.dropped["old"] += 1
            return False
        delay = recv_time - packet.send_time
        self._min_delay = min(self._min_delay, delay)
        if delay - self._min_delay > self.max_age_s:
            self.dropped["stale"] += 1
            return False
        self._last_seq = packet.seq
        return True


def _newer(seq: int, last: int) -> bool:
    """Serial-number arithmetic (RFC 1982) on 32 bits: ``seq`` comes after ``last``."""
    return 0 < (seq - last) & 0xFFFFFFFF < 0x80000000


class _Endpoint:
    def __init__(self, bind: tuple[str, int], clock: Callable[[], float], max_age_s: float) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind)
        self.sock.setblocking(False)
        self.clock = clock
        self.filter = PacketFilter(max_age_s)
        self._seq = 0

    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port)."""
        host, port = self.sock.getsockname()[:2]
        return host, port

    def send(self, message: WheelCommand | RobotState | None, to: tuple[str, int]) -> None:
        self._seq = (self._seq + 1) & 0xFFFFFFFF
        self.sock.sendto(encode_packet(self._seq, self.clock(), message), to)

    def receive(self) -> list[tuple[Packet, tuple[str, int]]]:
        """Every fresh packet waiting on the socket, in arrival order."""
        out: list[tuple[Packet, tuple[str, int]]] = []
        while True:
            try:
                data, addr = self.sock.recvfrom(2048)
            except BlockingIOError:
                return out
            try:
                packet = decode_packet(data)
            except ProtocolError as err:
                self.filter.dropped["corrupt"] += 1
                log.debug("dropped packet from %s: %s", addr, err)
                continue
            if self.filter.accept(packet, self.clock()):
                out.append((packet, addr))

    def close(self) -> None:
        self.sock.close()


class RobotLink(_Endpoint):
    """The robot's side: receives wheel commands, reports its state to the app that commands it.

    Parameters
    ----------
    host, port : str, int
        Where to listen; the thesis port 9808 by default (0 picks a free port).
    command_timeout_s : float
        The wheels stop when no fresh command arrived for this long (the watchdog).
    max_age_s : float
        Staleness limit of :class:`PacketFilter`.
    clock : callable
        Monotonic seconds; injectable for tests.

    Examples
    --------
    >>> robot = RobotLink(host="127.0.0.1", port=0)
    >>> app = AppLink(robot.address)
    >>> app.send_command(0.1, 0.1)
    >>> import time; time.sleep(0.01)
    >>> robot.poll()
    WheelCommand(left_mps=0.10000000149011612, right_mps=0.10000000149011612)
    >>> robot.close(); app.close()
    """

    def __init__(
        self,
        host: str = "0.0.0.0",
        port: int = DEFAULT_PORT,
        *,
        command_timeout_s: float = 0.5,
        max_age_s: float = 0.5,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if command_timeout_s <= 0:
            raise ValueError(f"command_timeout_s must be > 0, got {command_timeout_s}")
        super().__init__((host, port), clock, max_age_s)
        self.command_timeout_s = command_timeout_s
        self.command = WheelCommand(0.0, 0.0)
        """The command in force: zero speeds once the watchdog has fired."""
        self.app_address: tuple[str, int] | None = None
        """Where the last fresh packet came from; states go there."""
        self._last_command_time: float | None = None

    @property
    def stopped(self) -> bool:
        """True while the watchdog holds the wheels (no fresh command within the timeout)."""
        t = self._last_command_time
        return t is None or self.clock() - t >= self.command_timeout_s

    def poll(self) -> WheelCommand:
        """Read waiting packets and return the wheel command in force (zero when stale)."""
        for packet, addr in self.receive():
            self.app_address = addr
            if isinstance(packet.message, WheelCommand):
                self.command = packet.message
                self._last_command_time = self.clock()
        if self.stopped and self.command != WheelCommand(0.0, 0.0):
            log.warning("no fresh wheel command for %.2f s: stopping", self.command_timeout_s)
            self.command = WheelCommand(0.0, 0.0)
        return self.command

    def send_state(self, state: RobotState) -> bool:
        """Send ``state`` to the app; False when no app has been heard from yet."""
        if self.app_address is None:
            return False
        self.send(state, self.app_address)
        return True


class AppLink(_Endpoint):
    """The ControlApp's side: sends wheel commands and heartbeats, receives robot states.

    Parameters
    ----------
    robot : (str, int)
        The robot's address, e.g. ``("192.168.1.20", 9808)``.
    """

    def __init__(
        self,
        robot: tuple[str, int],
        *,
        host: str = "0.0.0.0",
        port: int = 0,
        max_age_s: float = 0.5,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__((host, port), clock, max_age_s)
        self.robot = robot
        self.state: RobotState | None = None
        """The newest robot state received."""

    def send_command(self, left_mps: float, right_mps: float) -> None:
        """Send one wheel command; repeat faster than the robot's command timeout."""
        self.send(WheelCommand(left_mps, right_mps), self.robot)

    def heartbeat(self) -> None:
        """Send a heartbeat (keeps the robot's reply address known; does not feed its watchdog)."""
        self.send(None, self.robot)

    def poll(self) -> RobotState | None:
        """Read waiting packets; return the newest robot state (None before the first)."""
        for packet, _ in self.receive():
            if isinstance(packet.message, RobotState):
                self.state = packet.message
        return self.state
