"""The UDP link between the ControlApp and the robot (thesis chapter 3: port 9808), authenticated.

Packet layout, version 2 (little-endian, 49 bytes plus the payload)::

    magic "RS" | version:u8 = 2 | type:u8 | auth:u8 | session:u64 | peer_session:u64 | seq:u32
    | send_time:f64 | payload | tag:16 bytes

``tag`` is HMAC-SHA256 (RFC 2104) under the link's pre-shared key over every byte before it,
truncated to its first 128 bits (NIST SP 800-107 allows truncation to 64 bits and more). ``auth`` is
1 on a keyed link; an unkeyed link (``key=None``) sends ``auth`` 0 and the HMAC under the empty key,
which only detects corruption, as a CRC would, and authenticates nothing: such a link binds to and
talks to loopback addresses only. Payloads:

====  =====================  ==================================================================
type  name                   payload
====  =====================  ==================================================================
1     :class:`WheelCommand`  ``<ff`` left, right wheel speed m/s (app -> robot)
2     :class:`RobotState`    ``<fffff8H`` x, y m, theta rad, v m/s, w rad/s, 8 distance-sensor
                             ranges mm (0xFFFF = none) (robot -> app)
3     heartbeat              empty, about 1 Hz, either way
====  =====================  ==================================================================

Version history: 1 was ``"RS" version type seq:u32 send_time:f64 payload crc16:u16`` (CRC-16/
CCITT-FALSE, no authentication, no sessions); a version 2 receiver drops it as too short.

Sessions and replay. Each end draws a random non-zero 64-bit ``session`` when it starts (per boot)
and numbers its packets ``seq`` 1, 2, ... within it; ``peer_session`` echoes the session of the
other end as last heard (0 before it heard any). A receiver accepts a packet only when

1. its tag verifies under the receiver's key (else dropped as ``"unkeyed"`` or ``"forged"``);
2. ``peer_session`` is the receiver's own session, so the packet was made for this boot of the
   receiver and cannot be a recording from before its restart (else ``"unsynced"`` when 0,
   ``"replayed"`` otherwise);
3. ``session`` is the peer's current session or a new one; sessions the peer used before in this
   boot are retired, so recordings of an earlier boot of the sender are refused (``"replayed"``);
4. ``seq`` is newer than the newest seen in that session (serial-number arithmetic, RFC 1982, so
   the counter may wrap; else ``"old"``: duplicated, reordered or replayed within the session);
5. its one-way delay (arrival time minus send time) is at most ``max_age_s`` above the smallest
   seen in the session, so no clock synchronisation is needed (else ``"stale"``).

Handshake: the robot answers a packet that is authentic but fails rule 2 with a heartbeat (the
"challenge") that carries its session and echoes the sender's; the app adopts that session and
from then on its packets pass. The robot obeys wheel commands only from packets that pass, sends
its states only to the address of the last such packet (the authenticated app), and stops the
wheels when no fresh command came for ``command_timeout_s``. A received command that is not finite
or beyond ``max_speed_mps`` stops the wheels too.
"""

from __future__ import annotations

import enum
import hmac
import ipaddress
import logging
import math
import numbers
import os
import secrets
import socket
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Self

from hwio.errors import (
    AuthenticationError,
    ChecksumError,
    ConfigError,
    ConfigTypeError,
    LinkError,
    ProtocolError,
)

log = logging.getLogger(__name__)

DEFAULT_PORT = 9808
MAGIC = b"RS"
VERSION = 2
TAG_SIZE = 16
MIN_KEY_BYTES = 16
KEY_ENV = "RADSCAN_LINK_KEY"
"""Environment variable that CLIs read the link key from (hex), when no key file is given."""
MAX_SPEED_MPS = 1.0
"""Default wheel-speed limit of the link, m/s: five times the thesis robot's 0.2 m/s, so it only
refuses garbage."""
_HEADER = struct.Struct("<2sBBBQQId")
_AUTH_OFFSET = 4
N_DISTANCES = 8
NO_DISTANCE = 0xFFFF
DROP_REASONS = ("corrupt", "unkeyed", "forged", "unsynced", "replayed", "old", "stale")


class PacketType(enum.IntEnum):
    """Packet types of the UDP link."""

    WHEEL_COMMAND = 1
    ROBOT_STATE = 2
    HEARTBEAT = 3


class AuthMode(enum.IntEnum):
    """The ``auth`` byte: how the tag was made."""

    NONE = 0
    HMAC_SHA256_128 = 1


@dataclass(frozen=True)
class WheelCommand:
    """Left and right wheel surface speeds in m/s."""

    left_mps: float
    right_mps: float

    _LAYOUT = struct.Struct("<ff")

    def pack(self) -> bytes:
        check_speeds(self.left_mps, self.right_mps, float("inf"))
        return self._LAYOUT.pack(self.left_mps, self.right_mps)

    @classmethod
    def unpack(cls, payload: bytes) -> WheelCommand:
        return cls(*cls._LAYOUT.unpack(payload))

    def is_safe(self, max_speed_mps: float) -> bool:
        """True when both speeds are finite and within ``+-max_speed_mps``."""
        return all(
            math.isfinite(v) and abs(v) <= max_speed_mps for v in (self.left_mps, self.right_mps)
        )


def check_speeds(left_mps: float, right_mps: float, max_speed_mps: float) -> None:
    """Raise :class:`ConfigError` unless both wheel speeds are finite and within the limit.

    Examples
    --------
    >>> check_speeds(0.1, -0.1, 1.0)
    >>> check_speeds(float("nan"), 0.0, 1.0)
    Traceback (most recent call last):
    ...
    hwio.errors.ConfigError: left_mps must be a finite speed within +-1.0 m/s, got nan
    """
    for name, value in (("left_mps", left_mps), ("right_mps", right_mps)):
        if not isinstance(value, numbers.Real) or isinstance(value, bool):
            raise ConfigTypeError(f"{name} must be a number in m/s, got {value!r}")
        if not (math.isfinite(value) and abs(value) <= max_speed_mps):
            # float32 on the wire: a finite float beyond its range would not pack either
            limit = "" if math.isinf(max_speed_mps) else f" within +-{max_speed_mps} m/s"
            raise ConfigError(f"{name} must be a finite speed{limit}, got {value!r}")
    if max(abs(left_mps), abs(right_mps)) > 3.4e38:
        raise ConfigError(f"wheel speeds must fit a float32, got {left_mps!r}, {right_mps!r}")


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
        try:
            return self._LAYOUT.pack(self.x, self.y, self.theta, self.v, self.w, *mm)
        except (OverflowError, struct.error) as err:
            raise ProtocolError(f"robot state does not fit its float32 fields: {err}") from None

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
    session: int = 0
    peer_session: int = 0


def _tag(key: bytes | None, body: bytes) -> bytes:
    return hmac.digest(key or b"", body, "sha256")[:TAG_SIZE]


def encode_packet(
    seq: int,
    send_time: float,
    message: WheelCommand | RobotState | None,
    *,
    session: int = 0,
    peer_session: int = 0,
    key: bytes | None = None,
) -> bytes:
    """The datagram of ``message`` (None: a heartbeat), tagged under ``key`` (None: unkeyed).

    Examples
    --------
    >>> data = encode_packet(1, 0.5, WheelCommand(0.1, -0.1), session=7, key=b"k" * 16)
    >>> decode_packet(data, key=b"k" * 16).message
    WheelCommand(left_mps=0.10000000149011612, right_mps=-0.10000000149011612)
    """
    if not 0 <= seq <= 0xFFFFFFFF:
        raise ProtocolError(f"seq must be in 0..2**32-1, got {seq}")
    for name, value in (("session", session), ("peer_session", peer_session)):
        if not 0 <= value < 2**64:
            raise ProtocolError(f"{name} must be in 0..2**64-1, got {value}")
    if message is None:
        msg_type, payload = PacketType.HEARTBEAT, b""
    elif isinstance(message, WheelCommand):
        msg_type, payload = PacketType.WHEEL_COMMAND, message.pack()
    else:
        msg_type, payload = PacketType.ROBOT_STATE, message.pack()
    auth = AuthMode.NONE if key is None else AuthMode.HMAC_SHA256_128
    header = _HEADER.pack(MAGIC, VERSION, msg_type, auth, session, peer_session, seq, send_time)
    body = header + payload
    return body + _tag(key, body)


def decode_packet(data: bytes, key: bytes | None = None) -> Packet:
    """Check the tag of one datagram under ``key`` (None: an unkeyed link) and decode it.

    Raises
    ------
    AuthenticationError
        When the packet's auth mode is not the receiver's (``reason`` "unkeyed") or, on a keyed
        link, its tag does not verify (``reason`` "forged").
    ChecksumError
        On an unkeyed link, when the tag does not match the bytes (corruption).
    ProtocolError
        On a short datagram, wrong magic, version, type or payload size.

    Examples
    --------
    >>> p = decode_packet(encode_packet(5, 1.5, None, session=9))
    >>> (p.msg_type.name, p.seq, p.session)
    ('HEARTBEAT', 5, 9)
    """
    size = _HEADER.size + TAG_SIZE
    if len(data) < size:
        raise ProtocolError(
            f"packet must be at least {size} bytes (version {VERSION} layout), got {len(data)}"
        )
    body, tag = data[:-TAG_SIZE], data[-TAG_SIZE:]
    want = AuthMode.NONE if key is None else AuthMode.HMAC_SHA256_128
    if not hmac.compare_digest(tag, _tag(key, body)):
        if body[_AUTH_OFFSET] != want:
            raise AuthenticationError(
                f"packet auth mode must be {int(want)} ({want.name}) on this link, "
                f"got {body[_AUTH_OFFSET]}",
                "unkeyed",
            )
        if key is not None:
            raise AuthenticationError("packet tag does not verify under the link key", "forged")
        raise ChecksumError("packet tag does not match its bytes (corrupted)")
    magic, version, raw_type, _, session, peer_session, seq, send_time = _HEADER.unpack_from(body)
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
    n = 0 if kind is None else kind._LAYOUT.size
    if len(payload) != n:
        raise ProtocolError(f"{msg_type.name} payload must be {n} bytes, got {len(payload)}")
    message = None if kind is None else kind.unpack(payload)
    return Packet(msg_type, seq, send_time, message, session, peer_session)


class PacketFilter:
    """Accepts only packets made for this boot, from the peer's current session, fresh and new.

    Parameters
    ----------
    max_age_s : float
        Largest one-way delay above the best seen in the session.
    session : int
        This end's own session; a packet must echo it in ``peer_session``.

    Attributes
    ----------
    dropped : dict of str to int
        Dropped packets by reason (:data:`DROP_REASONS`; the module docstring gives the rules).
    peer_session : int or None
        The peer's current session, None before the first accepted packet.
    """

    def __init__(self, max_age_s: float = 0.5, session: int = 0) -> None:
        if not (math.isfinite(max_age_s) and max_age_s > 0):
            raise ConfigError(f"max_age_s must be a finite number > 0, got {max_age_s!r}")
        self.max_age_s = max_age_s
        self.session = session
        self.peer_session: int | None = None
        self._retired: set[int] = set()  # only authentic sessions enter: tiny, bounded by boots
        self._last_seq: int | None = None
        self._min_delay = float("inf")
        self.dropped = dict.fromkeys(DROP_REASONS, 0)

    def check(self, packet: Packet, recv_time: float) -> str | None:
        """None when ``packet``, received at ``recv_time`` (receiver clock), is accepted; else the
        reason it is dropped (also counted in :attr:`dropped`)."""
        reason = self._reason(packet, recv_time)
        if reason is not None:
            self.dropped[reason] += 1
        return reason

    def _reason(self, packet: Packet, recv_time: float) -> str | None:
        if packet.peer_session != self.session:
            return "unsynced" if packet.peer_session == 0 else "replayed"
        if packet.session != self.peer_session:
            if packet.session in self._retired:
                return "replayed"
            if self.peer_session is not None:
                self._retired.add(self.peer_session)
            self.peer_session, self._last_seq, self._min_delay = packet.session, None, math.inf
        if self._last_seq is not None and not _newer(packet.seq, self._last_seq):
            return "old"
        delay = recv_time - packet.send_time
        self._min_delay = min(self._min_delay, delay)
        if delay - self._min_delay > self.max_age_s:
            return "stale"
        self._last_seq = packet.seq
        return None


def _newer(seq: int, last: int) -> bool:
    """Serial-number arithmetic (RFC 1982) on 32 bits: ``seq`` comes after ``last``."""
    return 0 < (seq - last) & 0xFFFFFFFF < 0x80000000


def load_key(path: str | os.PathLike[str] | None = None, *, env: str = KEY_ENV) -> bytes | None:
    """The link key for a CLI: from the key file ``path``, else from the environment, else None.

    Both hold the key as hexadecimal text (at least 32 digits; ``python -c "import secrets;
    print(secrets.token_hex(32))"`` makes one). A key file readable by group or others is used but
    logged as a warning.

    Raises
    ------
    ConfigError
        When the text is not hexadecimal or the key is shorter than 16 bytes.
    LinkError
        When the key file cannot be read.

    Examples
    --------
    >>> load_key(env="RADSCAN_NO_SUCH_VARIABLE") is None
    True
    """
    if path is not None:
        try:
            text, source = Path(path).read_text(), f"key file {os.fspath(path)!r}"
            if Path(path).stat().st_mode & 0o077:
                log.warning("%s is readable by group or others; chmod 600 it", source)
        except OSError as err:
            raise LinkError(f"cannot read the link key file {os.fspath(path)!r}: {err}") from err
    elif env in os.environ:
        text, source = os.environ[env], f"environment variable {env}"
    else:
        return None
    try:
        key = bytes.fromhex(text.strip())
    except ValueError:
        raise ConfigError(f"the link key in the {source} must be hexadecimal text") from None
    _check_key(key)
    return key


def _check_key(key: bytes | None) -> None:
    if key is None:
        return
    if not isinstance(key, bytes):
        raise ConfigTypeError(f"key must be bytes or None, got {type(key).__name__}")
    if len(key) < MIN_KEY_BYTES:
        raise ConfigError(f"key must hold at least {MIN_KEY_BYTES} bytes, got {len(key)}")


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and loopback IP addresses.

    Examples
    --------
    >>> is_loopback("127.0.0.1"), is_loopback("::1"), is_loopback("0.0.0.0")
    (True, True, False)
    """
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _check_address(name: str, address: tuple[str, int], key: bytes | None, port_min: int) -> None:
    host, port = address
    if not isinstance(host, str):
        raise ConfigTypeError(f"{name} host must be a str, got {type(host).__name__}")
    if not isinstance(port, int) or isinstance(port, bool):
        raise ConfigTypeError(f"{name} port must be an int, got {port!r}")
    if not port_min <= port <= 0xFFFF:
        raise ConfigError(f"{name} port must be in {port_min}..65535, got {port}")
    if key is None and not is_loopback(host):
        raise ConfigError(
            f"{name} host must be a loopback address when the link has no key "
            f"(give key= to use the network), got {host!r}"
        )


def _new_session() -> int:
    return secrets.randbits(64) or 1  # 0 means "not heard yet" in peer_session


class _Endpoint:
    def __init__(
        self,
        bind: tuple[str, int],
        key: bytes | None,
        clock: Callable[[], float],
        max_age_s: float,
        max_speed_mps: float,
    ) -> None:
        _check_key(key)
        _check_address("bind", bind, key, 0)
        if not (math.isfinite(max_speed_mps) and max_speed_mps > 0):
            raise ConfigError(f"max_speed_mps must be a finite number > 0, got {max_speed_mps!r}")
        self.session = _new_session()
        """This end's session for this run (per boot); a restart draws a new one."""
        self.filter = PacketFilter(max_age_s, self.session)
        self.max_speed_mps = max_speed_mps
        self.clock = clock
        self._key = key
        self._seq = 0
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind(bind)
        except OSError as err:
            self.sock.close()
            raise LinkError(f"cannot bind the UDP link to {bind[0]}:{bind[1]}: {err}") from err
        self.sock.setblocking(False)

    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port)."""
        host, port = self.sock.getsockname()[:2]
        return host, port

    @property
    def dropped(self) -> dict[str, int]:
        """Dropped packets by reason (:data:`DROP_REASONS`)."""
        return self.filter.dropped

    def send(
        self,
        message: WheelCommand | RobotState | None,
        to: tuple[str, int],
        peer_session: int | None = None,
    ) -> None:
        self._seq = (self._seq + 1) & 0xFFFFFFFF
        if peer_session is None:
            peer_session = self.filter.peer_session or 0
        data = encode_packet(
            self._seq,
            self.clock(),
            message,
            session=self.session,
            peer_session=peer_session,
            key=self._key,
        )
        self.sock.sendto(data, to)

    def receive(self) -> list[tuple[Packet, tuple[str, int]]]:
        """Every accepted packet waiting on the socket, in arrival order."""
        out: list[tuple[Packet, tuple[str, int]]] = []
        while True:
            try:
                data, addr = self.sock.recvfrom(2048)
            except BlockingIOError:
                return out
            try:
                packet = decode_packet(data, self._key)
            except AuthenticationError as err:
                self.filter.dropped[err.reason] += 1
                log.debug("dropped packet from %s: %s", addr, err)
                continue
            except ProtocolError as err:
                self.filter.dropped["corrupt"] += 1
                log.debug("dropped packet from %s: %s", addr, err)
                continue
            reason = self.filter.check(packet, self.clock())
            if reason is None:
                out.append((packet, addr))
            elif reason in ("unsynced", "replayed"):
                self._on_unsynced(packet, addr)

    def _on_unsynced(self, packet: Packet, addr: tuple[str, int]) -> None:
        """An authentic packet not made for this boot arrived (the robot answers it)."""

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RobotLink(_Endpoint):
    """The robot's side: obeys wheel commands of the authenticated app and reports its state to it.

    Parameters
    ----------
    host, port : str, int
        Where to listen; the thesis port 9808 by default (0 picks a free port). ``host`` defaults
        to every interface with a key and to 127.0.0.1 without one (an unkeyed link may only use
        loopback).
    key : bytes or None
        The pre-shared key (at least 16 bytes; :func:`load_key` reads one for a CLI).
    command_timeout_s : float
        The wheels stop when no fresh command arrived for this long (the watchdog).
    max_age_s : float
        Staleness limit of :class:`PacketFilter`.
    max_speed_mps : float
        A received command beyond this (or not finite) stops the wheels.
    clock : callable
        Monotonic seconds; injectable for tests.

    Examples
    --------
    >>> key = bytes(range(16))
    >>> robot = RobotLink(host="127.0.0.1", port=0, key=key)
    >>> app = AppLink(robot.address, host="127.0.0.1", key=key)
    >>> import time
    >>> app.heartbeat(); time.sleep(0.01); robot.poll()   # handshake: the robot answers
    WheelCommand(left_mps=0.0, right_mps=0.0)
    >>> time.sleep(0.01); app.poll(); app.synced
    True
    >>> app.send_command(0.1, 0.1); time.sleep(0.01); robot.poll()
    WheelCommand(left_mps=0.10000000149011612, right_mps=0.10000000149011612)
    >>> robot.close(); app.close()
    """

    def __init__(
        self,
        host: str | None = None,
        port: int = DEFAULT_PORT,
        *,
        key: bytes | None = None,
        command_timeout_s: float = 0.5,
        max_age_s: float = 0.5,
        max_speed_mps: float = MAX_SPEED_MPS,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not (math.isfinite(command_timeout_s) and command_timeout_s > 0):
            raise ConfigError(
                f"command_timeout_s must be a finite number > 0, got {command_timeout_s!r}"
            )
        if host is None:
            host = "127.0.0.1" if key is None else "0.0.0.0"
        super().__init__((host, port), key, clock, max_age_s, max_speed_mps)
        self.command_timeout_s = command_timeout_s
        self.command = WheelCommand(0.0, 0.0)
        """The command in force: zero speeds once the watchdog has fired."""
        self.app_address: tuple[str, int] | None = None
        """Where the last accepted packet came from; states go there."""
        self.refused_commands = 0
        """Accepted commands that were not finite or beyond ``max_speed_mps`` (obeyed as stop)."""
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
                self.command = self._safe(packet.message)
                self._last_command_time = self.clock()
        if self.stopped and self.command != WheelCommand(0.0, 0.0):
            log.warning("no fresh wheel command for %.2f s: stopping", self.command_timeout_s)
            self.command = WheelCommand(0.0, 0.0)
        return self.command

    def send_state(self, state: RobotState) -> bool:
        """Send ``state`` to the app; False when no authenticated app has been heard from yet."""
        if self.app_address is None:
            return False
        self.send(state, self.app_address)
        return True

    def _safe(self, command: WheelCommand) -> WheelCommand:
        if command.is_safe(self.max_speed_mps):
            return command
        self.refused_commands += 1
        log.warning(
            "wheel command %r is not finite or beyond +-%s m/s: stopping",
            command,
            self.max_speed_mps,
        )
        return WheelCommand(0.0, 0.0)

    def _on_unsynced(self, packet: Packet, addr: tuple[str, int]) -> None:
        # the challenge: no bigger than the packet that caused it, and it carries no state
        self.send(None, addr, peer_session=packet.session)


class AppLink(_Endpoint):
    """The ControlApp's side: sends wheel commands and heartbeats, receives robot states.

    Parameters
    ----------
    robot : (str, int)
        The robot's address, e.g. ``("192.168.1.20", 9808)`` (loopback only without a key).
    key : bytes or None
        The pre-shared key, the robot's.
    host, port : str, int
        Where to bind; all interfaces with a key and 127.0.0.1 without one by default.
    max_speed_mps : float
        :meth:`send_command` refuses speeds beyond this.

    The first packets only synchronise the sessions (the robot answers them with its own, see the
    module docstring); :attr:`synced` says when commands start to count.
    """

    def __init__(
        self,
        robot: tuple[str, int],
        *,
        key: bytes | None = None,
        host: str | None = None,
        port: int = 0,
        max_age_s: float = 0.5,
        max_speed_mps: float = MAX_SPEED_MPS,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        _check_key(key)
        _check_address("robot", robot, key, 1)
        if host is None:
            host = "127.0.0.1" if key is None else "0.0.0.0"
        super().__init__((host, port), key, clock, max_age_s, max_speed_mps)
        self.robot = robot
        self.state: RobotState | None = None
        """The newest robot state received."""

    @property
    def synced(self) -> bool:
        """True once the robot's session is known, so the robot obeys this app's commands."""
        return self.filter.peer_session is not None

    def send_command(self, left_mps: float, right_mps: float) -> None:
        """Send one wheel command; repeat faster than the robot's command timeout.

        Raises
        ------
        ConfigError
            When a speed is not finite or beyond ``max_speed_mps``; nothing is sent.
        """
        check_speeds(left_mps, right_mps, self.max_speed_mps)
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
