"""The UDP link on loopback (127.0.0.1 only): layouts, loss, duplication, reordering, staleness and
the robot-side watchdog."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hwio.errors import ChecksumError, ProtocolError
from hwio.udp import (
    DEFAULT_PORT,
    AppLink,
    Packet,
    PacketFilter,
    PacketType,
    RobotLink,
    RobotState,
    WheelCommand,
    decode_packet,
    encode_packet,
)

FAST = settings(max_examples=60, deadline=None)
f32 = st.floats(-100, 100, width=32)


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture()
def link() -> Iterator[tuple[RobotLink, AppLink, Clock]]:
    clock = Clock()
    robot = RobotLink(host="127.0.0.1", port=0, clock=clock)
    app = AppLink(robot.address, host="127.0.0.1", clock=clock)
    yield robot, app, clock
    robot.close()
    app.close()


def settle(robot: RobotLink) -> WheelCommand:
    time.sleep(0.02)  # loopback delivery
    return robot.poll()


def test_default_port_is_the_thesis_port() -> None:
    assert DEFAULT_PORT == 9808


@FAST
@given(st.integers(0, 2**32 - 1), st.floats(0, 1e6), f32, f32)
def test_command_round_trip(seq: int, t: float, left: float, right: float) -> None:
    p = decode_packet(encode_packet(seq, t, WheelCommand(left, right)))
    assert p == Packet(PacketType.WHEEL_COMMAND, seq, t, WheelCommand(left, right))


@FAST
@given(f32, f32, f32, st.lists(st.integers(0, 65534).map(lambda mm: mm / 1000.0), max_size=8))
def test_state_round_trip(x: float, y: float, th: float, dist: list[float]) -> None:
    p = decode_packet(encode_packet(3, 1.0, RobotState(x, y, th, 0.0, 0.0, tuple(dist))))
    assert isinstance(p.message, RobotState)
    assert (p.message.x, p.message.y, p.message.theta) == (x, y, th)
    assert p.message.distances_m[: len(dist)] == pytest.approx(dist)
    assert all(math.isnan(d) for d in p.message.distances_m[len(dist) :])


def test_layout_is_fixed_little_endian() -> None:
    data = encode_packet(0x01020304, 0.0, WheelCommand(0.0, 0.0))
    assert data[:2] == b"RS" and data[2] == 1 and data[3] == 1
    assert data[4:8] == bytes([4, 3, 2, 1])
    assert len(data) == 16 + 8 + 2
    assert len(encode_packet(1, 0.0, None)) == 18


@FAST
@given(st.binary(max_size=80))
def test_random_datagrams_raise_protocol_error(data: bytes) -> None:
    with pytest.raises(ProtocolError):
        decode_packet(data)


@FAST
@given(st.data())
def test_any_flipped_bit_is_caught(data: st.DataObject) -> None:
    packet = bytearray(encode_packet(7, 2.5, WheelCommand(0.2, 0.1)))
    i = data.draw(st.integers(0, len(packet) - 1))
    packet[i] ^= 1 << data.draw(st.integers(0, 7))
    with pytest.raises(ChecksumError):
        decode_packet(bytes(packet))


def test_decode_errors_name_the_rule() -> None:
    with pytest.raises(ProtocolError, match="at least 18 bytes, got 3"):
        decode_packet(b"abc")
    from hwio.framing import crc16_ccitt_false

    def sealed(body: bytes) -> bytes:
        return body + crc16_ccitt_false(body).to_bytes(2, "little")

    good = encode_packet(1, 0.0, None)[:-2]
    with pytest.raises(ProtocolError, match="magic must be b'RS', got b'XX'"):
        decode_packet(sealed(b"XX" + good[2:]))
    with pytest.raises(ProtocolError, match="version must be 1, got 9"):
        decode_packet(sealed(good[:2] + b"\x09" + good[3:]))
    with pytest.raises(ProtocolError, match="packet type 7 is unknown"):
        decode_packet(sealed(good[:3] + b"\x07" + good[4:]))
    with pytest.raises(ProtocolError, match="HEARTBEAT payload must be 0 bytes, got 1"):
        decode_packet(sealed(good + b"x"))
    with pytest.raises(ProtocolError, match="distances_m must hold at most 8 ranges, got 9"):
        RobotState(0, 0, 0, distances_m=(1.0,) * 9).pack()
    with pytest.raises(ProtocolError, match="distance must be in 0..65.534 m or NaN, got -1"):
        RobotState(0, 0, 0, distances_m=(-1.0,)).pack()
    with pytest.raises(ValueError, match="max_age_s must be > 0"):
        PacketFilter(max_age_s=0)
    with pytest.raises(ValueError, match="command_timeout_s must be > 0"):
        RobotLink(host="127.0.0.1", port=0, command_timeout_s=-1)


def test_filter_serial_arithmetic_survives_wrap() -> None:
    f = PacketFilter()
    assert f.accept(Packet(PacketType.HEARTBEAT, 2**32 - 1, 0.0, None), 0.0)
    assert f.accept(Packet(PacketType.HEARTBEAT, 0, 0.0, None), 0.0)
    assert not f.accept(Packet(PacketType.HEARTBEAT, 2**32 - 1, 0.0, None), 0.0)


def test_filter_drops_packets_delayed_beyond_max_age() -> None:
    f = PacketFilter(max_age_s=0.5)
    assert f.accept(Packet(PacketType.HEARTBEAT, 1, 10.0, None), 1010.0)  # best delay 1000 s
    assert f.accept(Packet(PacketType.HEARTBEAT, 2, 10.1, None), 1010.5)  # 0.4 s late: fresh
    assert not f.accept(Packet(PacketType.HEARTBEAT, 3, 10.2, None), 1010.8)  # 0.6 s late
    assert f.dropped == {"corrupt": 0, "old": 0, "stale": 1}


def test_loss_duplication_and_reordering_on_loopback(link: tuple) -> None:
    robot, app, clock = link
    sent = {
        seq: encode_packet(seq, clock(), WheelCommand(seq / 10, -seq / 10)) for seq in range(1, 9)
    }
    # seq 3 and 6 lost, 5 duplicated, 2 arrives after 4, 8 after 7, plus one corrupt datagram
    order = [1, 4, 2, 5, 5, 7, 8]
    for seq in order:
        app.sock.sendto(sent[seq], robot.address)
    app.sock.sendto(sent[8][:-1] + b"\x00", robot.address)
    time.sleep(0.05)
    got = [p.seq for p, _ in robot.receive()]
    assert got == [1, 4, 5, 7, 8]
    assert robot.filter.dropped == {"corrupt": 1, "old": 2, "stale": 0}


def test_robot_watchdog_stops_wheels_when_commands_go_stale(link: tuple) -> None:
    robot, app, clock = link
    assert robot.stopped and robot.poll() == WheelCommand(0.0, 0.0)
    app.send_command(0.2, 0.1)
    assert settle(robot) == WheelCommand(pytest.approx(0.2), pytest.approx(0.1))
    clock.t += 0.3
    app.heartbeat()  # heartbeats do not feed the watchdog
    assert settle(robot).left_mps == pytest.approx(0.2)
    clock.t += 0.2
    assert robot.poll() == WheelCommand(0.0, 0.0) and robot.stopped
    app.send_command(0.05, 0.05)
    assert settle(robot).left_mps == pytest.approx(0.05) and not robot.stopped


def test_robot_state_reaches_the_app_that_commands(link: tuple) -> None:
    robot, app, _ = link
    assert not robot.send_state(RobotState(1.0, 2.0, 0.5))  # no app heard from yet
    app.heartbeat()
    settle(robot)
    assert robot.app_address == app.address
    robot.send_state(RobotState(1.0, 2.0, 0.5, 0.05, 0.0, (0.3,)))
    robot.send_state(RobotState(1.5, 2.0, 0.5))
    time.sleep(0.02)
    state = app.poll()
    assert state is not None and (state.x, state.y) == (1.5, 2.0)


@FAST
@given(st.lists(st.integers(1, 60), max_size=80))
def test_filter_accepts_a_strictly_increasing_subsequence(arrivals: list[int]) -> None:
    # any arrival order with losses and duplicates: what passes is strictly increasing and
    # holds every packet newer than all before it
    f = PacketFilter()
    accepted = [s for s in arrivals if f.accept(Packet(PacketType.HEARTBEAT, s, 0.0, None), 0.0)]
    records = [s for i, s in enumerate(arrivals) if all(s > p for p in arrivals[:i])]
    assert accepted == records
    assert sum(f.dropped.values()) == len(arrivals) - len(accepted)
