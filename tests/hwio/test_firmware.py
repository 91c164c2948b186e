"""The firmware's C++ (built with g++) against the Python side: same frames byte for byte, and the
board logic's watchdog, replies and reports. The same board scenarios also run against the Python
:class:`~hwio.fakes.FakeMotorBoard`, which mirrors board.cpp."""

from __future__ import annotations

import re
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hwio.fakes import FakeMotorBoard
from hwio.fakes.motorboard import FIRMWARE_VERSION
from hwio.framing import MAX_PAYLOAD, FrameDecoder, crc16_ccitt_false, encode_frame
from hwio.motorboard import (
    PROTOCOL_VERSION,
    WATCHDOG_MS,
    Ack,
    AckStatus,
    BoardStatus,
    FirmwareVersion,
    MsgType,
    Odometry,
    parse_message,
)
from tests.strategies import FAST, frames

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
Harness = Any  # the conftest's Harness: ask(), decode(), close()


def messages_h_constants() -> dict[str, int]:
    """``kName = value`` of firmware/radscan_motor/messages.h (enumerators and constants)."""
    text = (FIRMWARE / "radscan_motor" / "messages.h").read_text()
    pairs = re.findall(r"\b(k\w+) = (0x[0-9a-fA-F]+|\d+)\b", text)
    return {name: int(value, 0) for name, value in pairs}


def test_messages_h_has_the_python_message_types_and_version() -> None:
    consts = messages_h_constants()
    for msg_type in MsgType:
        name = "k" + msg_type.name.title().replace("_", "")  # VERSION_REQUEST -> kVersionRequest
        assert consts[name] == msg_type.value, name
    assert consts["kProtocolVersion"] == PROTOCOL_VERSION
    # the fake board reports what the firmware reports
    firmware = (consts["kFirmwareMajor"], consts["kFirmwareMinor"], consts["kFirmwarePatch"])
    assert firmware == FIRMWARE_VERSION == FakeMotorBoard().firmware_version
    assert firmware > (1, 0, 0)  # 1.0.0 was the firmware before VERSION existed


def read_vectors() -> list[tuple[int, int, bytes, bytes]]:
    rows = []
    for line in (FIRMWARE / "host" / "vectors.txt").read_text().splitlines():
        if line.startswith("#"):
            continue
        seq, msg_type, payload, wire = line.split()
        rows.append(
            (int(seq), int(msg_type), bytes.fromhex(payload.strip("-")), bytes.fromhex(wire))
        )
    return rows


VECTORS = read_vectors()


def test_vectors_file_covers_edge_cases() -> None:
    payloads = [v[2] for v in VECTORS]
    assert b"" in payloads and bytes(MAX_PAYLOAD) in payloads and b"\xff" * MAX_PAYLOAD in payloads


@pytest.mark.parametrize(("seq", "msg_type", "payload", "wire"), VECTORS)
def test_python_encodes_shared_vectors(
    seq: int, msg_type: int, payload: bytes, wire: bytes
) -> None:
    assert encode_frame(seq, msg_type, payload) == wire


def test_cpp_encodes_and_decodes_shared_vectors(harness: Harness) -> None:
    for seq, msg_type, payload, wire in VECTORS:
        assert harness.ask(f"E {seq} {msg_type} {payload.hex() or '-'}") == [f"F {wire.hex()}"]
        assert harness.decode(wire) == [f"R {seq} {msg_type} {payload.hex() or '-'}"]


def test_cpp_crc_check_value(harness: Harness) -> None:
    assert harness.ask("C 313233343536373839") == ["C 29b1"]


@FAST
@given(frames, st.binary(max_size=64))
def test_cpp_and_python_agree_on_random_frames(
    make_harness: Callable[[], Harness], frame: tuple[int, int, bytes], data: bytes
) -> None:
    h = make_harness()
    try:
        seq, msg_type, payload = frame
        assert h.ask(f"E {seq} {msg_type} {payload.hex() or '-'}") == [
            f"F {encode_frame(*frame).hex()}"
        ]
        assert h.ask(f"C {data.hex() or '-'}") == [f"C {crc16_ccitt_false(data):04x}"]
    finally:
        h.close()


@FAST
@given(st.lists(frames, min_size=1, max_size=6), st.binary(max_size=40), st.integers(0, 10**6))
def test_cpp_and_python_decoders_agree_on_noisy_streams(
    make_harness: Callable[[], Harness], items: list, noise: bytes, where: int
) -> None:
    wire = bytearray(b"".join(encode_frame(*f) for f in items))
    cut = where % (len(wire) + 1)
    stream = bytes(wire[:cut]) + noise + bytes(wire[cut:])
    py = FrameDecoder()
    expected = []
    for f in py.feed(stream):
        expected.append(f"R {f.seq} {f.msg_type} {f.payload.hex() or '-'}")
    h = make_harness()
    try:
        got = h.decode(stream)
    finally:
        h.close()
    assert [g for g in got if g != "X"] == expected
    assert got.count("X") == py.errors


# --- board logic: the same scenarios on the C++ Board and the Python fake ---


class CppBoard:
    def __init__(self, harness: Harness) -> None:
        self.h = harness

    def step(self, now: int, wire: bytes = b"") -> tuple[int, int, bool, list]:
        line = f"B {now} {wire.hex()}" if wire else f"T {now}"
        s, o = self.h.ask(line, replies=2)
        _, left, right, stopped = s.split()
        out = bytes.fromhex(o[2:].strip("-"))
        return (
            int(left),
            int(right),
            stopped == "1",
            [parse_message(f) for f in FrameDecoder().feed(out)],
        )


class PyBoard:
    def __init__(self) -> None:
        self.now = 0
        self.fake = FakeMotorBoard(clock_ms=lambda: self.now)

    def step(self, now: int, wire: bytes = b"") -> tuple[int, int, bool, list]:
        self.now = now
        out = (self.fake.on_bytes(wire) if wire else b"") + self.fake.on_idle()
        msgs = [parse_message(f) for f in FrameDecoder().feed(out)]
        return self.fake.left_sps, self.fake.right_sps, self.fake.watchdog_stopped, msgs


@pytest.fixture(params=["cpp", "python"])
def board(request: pytest.FixtureRequest) -> CppBoard | PyBoard:
    if request.param == "python":
        return PyBoard()
    return CppBoard(request.getfixturevalue("harness"))


def speed(seq: int, left: int, right: int) -> bytes:
    return encode_frame(seq, MsgType.SET_SPEED, struct.pack("<hh", left, right))


def acks(msgs: list) -> list[Ack]:
    return [m for m in msgs if isinstance(m, Ack)]


def test_board_watchdog_stops_wheels_after_last_command(board: CppBoard | PyBoard) -> None:
    left, right, stopped, msgs = board.step(10, speed(1, 120, -80))
    assert (left, right, stopped) == (120, -80, False)
    assert acks(msgs) == [Ack(1, AckStatus.OK)]
    assert board.step(10 + WATCHDOG_MS - 1)[:3] == (120, -80, False)
    assert board.step(10 + WATCHDOG_MS)[:3] == (0, 0, True)


def test_board_watchdog_is_fed_only_by_valid_speed_commands(board: CppBoard | PyBoard) -> None:
    board.step(0, speed(1, 50, 50))
    board.step(400, speed(2, 60, 60))  # feeds: the deadline moves to 400 + WATCHDOG_MS
    _, _, _, msgs = board.step(800, encode_frame(3, MsgType.HEARTBEAT))
    assert acks(msgs) == [Ack(3, AckStatus.OK)]
    corrupt = bytearray(speed(4, 70, 70))
    corrupt[3] ^= 0x40
    assert acks(board.step(850, bytes(corrupt))[3]) == []  # dropped, no ACK, no feed
    assert board.step(399 + WATCHDOG_MS)[:3] == (60, 60, False)
    assert board.step(400 + WATCHDOG_MS)[:3] == (0, 0, True)


def test_board_refuses_bad_commands_and_keeps_speeds(board: CppBoard | PyBoard) -> None:
    board.step(0, speed(1, 10, 20))
    cases = [
        (speed(2, 4001, 0), AckStatus.OUT_OF_RANGE),
        (encode_frame(3, MsgType.SET_SPEED, b"\x01\x02"), AckStatus.BAD_LENGTH),
        (encode_frame(4, 0x42, b""), AckStatus.UNKNOWN_TYPE),
        (encode_frame(5, MsgType.HEARTBEAT, b"x"), AckStatus.BAD_LENGTH),
        (encode_frame(6, MsgType.VERSION_REQUEST, b"\x00"), AckStatus.BAD_LENGTH),
    ]
    for wire, status in cases:
        left, right, _, msgs = board.step(1, wire)
        assert acks(msgs)[0].status == status
        assert (left, right) == (10, 20)
        assert not any(isinstance(m, FirmwareVersion) for m in msgs)


def test_board_answers_version_request_with_ack_then_version(board: CppBoard | PyBoard) -> None:
    expected = FirmwareVersion(PROTOCOL_VERSION, *FIRMWARE_VERSION)
    left, right, stopped, msgs = board.step(1, encode_frame(7, MsgType.VERSION_REQUEST))
    assert msgs == [Ack(7, AckStatus.OK), expected]  # in this order
    assert (left, right, stopped) == (0, 0, True)  # it moves nothing
    # the request does not feed the watchdog either
    board.step(10, speed(8, 30, 30))
    msgs = board.step(300, encode_frame(9, MsgType.VERSION_REQUEST))[3]
    assert [m for m in msgs if not isinstance(m, Odometry)] == [Ack(9, AckStatus.OK), expected]
    assert board.step(10 + WATCHDOG_MS)[:3] == (0, 0, True)


def test_board_reports_odometry_and_status(board: CppBoard | PyBoard) -> None:
    board.step(0)
    msgs = board.step(50)[3]
    assert [type(m) for m in msgs] == [Odometry] and msgs[0].t_ms == 50
    msgs = board.step(1000)[3]
    kinds = {type(m).__name__ for m in msgs}
    assert kinds == {"Odometry", "Battery", "BoardStatus", "Geiger"}
    status = next(m for m in msgs if isinstance(m, BoardStatus))
    assert status.watchdog_stopped


def test_cpp_board_watchdog_survives_millis_wrap(harness: Harness) -> None:
    board = CppBoard(harness)
    start = 2**32 - 100
    assert board.step(start, speed(1, 5, 5))[:3] == (5, 5, False)
    assert board.step((start + WATCHDOG_MS - 1) % 2**32)[:3] == (5, 5, False)
    assert board.step((start + WATCHDOG_MS) % 2**32)[:3] == (0, 0, True)


def test_cpp_board_reports_sensor_values(harness: Harness) -> None:
    harness.ask("P 1234 -567 11800 -250 42", replies=0)
    msgs = CppBoard(harness).step(1000)[3]
    assert Odometry(1000, 1234, -567) in msgs
    battery = next(m for m in msgs if type(m).__name__ == "Battery")
    assert (battery.voltage_mv, battery.current_ma) == (11800, -250)
    assert next(m for m in msgs if type(m).__name__ == "Geiger").counts == 42


events = st.lists(
    st.tuples(st.integers(1, 400), st.sampled_from(["cmd", "bad", "beat", "tick"])),
    min_size=1,
    max_size=25,
)


@FAST
@given(events)
def test_watchdog_model_on_both_boards(make_harness: Callable[[], Harness], script: list) -> None:
    # any mix of valid and corrupt commands, heartbeats and idle ticks: the wheels turn exactly
    # while the last valid SET_SPEED is less than WATCHDOG_MS old
    h = make_harness()
    try:
        for board in (CppBoard(h), PyBoard()):
            now, last_valid = 0, None
            for seq, (dt, kind) in enumerate(script, start=1):
                now += dt
                wire = {
                    "cmd": speed(seq & 0xFF, 100, 100),
                    "bad": speed(seq & 0xFF, 100, 100)[:-2] + b"\x00",
                    "beat": encode_frame(seq & 0xFF, MsgType.HEARTBEAT),
                    "tick": b"",
                }[kind]
                left, _, stopped, _ = board.step(now, wire)
                if kind == "cmd":
                    last_valid = now
                running = last_valid is not None and now - last_valid < WATCHDOG_MS
                assert (left == 100, stopped) == (running, not running)
    finally:
        h.close()
