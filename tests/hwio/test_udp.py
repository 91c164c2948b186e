"""The UDP link on loopback (127.0.0.1 only): layouts, authentication, sessions and replay, loss,
duplication, reordering, staleness, speed checks and the robot-side watchdog."""

from __future__ import annotations

import math
import os
import socket
import struct
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hwio.errors import (
    AuthenticationError,
    ChecksumError,
    ConfigError,
    HwioError,
    LinkError,
    ProtocolError,
)
from hwio.udp import (
    DEFAULT_PORT,
    KEY_ENV,
    AppLink,
    Packet,
    PacketFilter,
    PacketType,
    RobotLink,
    RobotState,
    WheelCommand,
    _tag,
    decode_packet,
    encode_packet,
    load_key,
)
from tests.strategies import FAST

f32 = st.floats(-100, 100, width=32)
KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def deliver() -> None:
    time.sleep(0.02)  # loopback delivery


def handshake(robot: RobotLink, app: AppLink) -> None:
    app.heartbeat()
    deliver()
    robot.poll()  # answers with its session
    deliver()
    app.poll()
    assert app.synced
    app.heartbeat()  # now made for the robot's boot: the robot learns the app's address
    deliver()
    robot.poll()
    assert robot.app_address == app.address


@pytest.fixture()
def link() -> Iterator[tuple[RobotLink, AppLink, Clock]]:
    clock = Clock()
    robot = RobotLink(host="127.0.0.1", port=0, key=KEY, clock=clock)
    app = AppLink(robot.address, host="127.0.0.1", key=KEY, clock=clock)
    handshake(robot, app)
    yield robot, app, clock
    robot.close()
    app.close()


def settle(robot: RobotLink) -> WheelCommand:
    deliver()
    return robot.poll()


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def test_default_port_is_the_thesis_port() -> None:
    assert DEFAULT_PORT == 9808


@FAST
@given(st.integers(0, 2**32 - 1), st.floats(0, 1e6), f32, f32, st.sampled_from([None, KEY]))
def test_command_round_trip(seq: int, t: float, left: float, right: float, key: bytes) -> None:
    data = encode_packet(seq, t, WheelCommand(left, right), session=5, peer_session=6, key=key)
    p = decode_packet(data, key)
    assert p == Packet(PacketType.WHEEL_COMMAND, seq, t, WheelCommand(left, right), 5, 6)


@FAST
@given(f32, f32, f32, st.lists(st.integers(0, 65534).map(lambda mm: mm / 1000.0), max_size=8))
def test_state_round_trip(x: float, y: float, th: float, dist: list[float]) -> None:
    data = encode_packet(3, 1.0, RobotState(x, y, th, 0.0, 0.0, tuple(dist)), key=KEY)
    p = decode_packet(data, KEY)
    assert isinstance(p.message, RobotState)
    assert (p.message.x, p.message.y, p.message.theta) == (x, y, th)
    assert p.message.distances_m[: len(dist)] == pytest.approx(dist)
    assert all(math.isnan(d) for d in p.message.distances_m[len(dist) :])


def test_layout_is_fixed_little_endian_version_2() -> None:
    data = encode_packet(
        0x01020304, 0.0, WheelCommand(0.0, 0.0), session=0x1122, peer_session=0x33, key=KEY
    )
    assert data[:2] == b"RS" and data[2] == 2 and data[3] == 1 and data[4] == 1
    assert data[5:13] == (0x1122).to_bytes(8, "little")
    assert data[13:21] == (0x33).to_bytes(8, "little")
    assert data[21:25] == bytes([4, 3, 2, 1])
    assert len(data) == 33 + 8 + 16
    assert data[-16:] == _tag(KEY, data[:-16])
    assert len(encode_packet(1, 0.0, None)) == 49
    assert encode_packet(1, 0.0, None)[4] == 0  # unkeyed


@FAST
@given(st.binary(max_size=80), st.sampled_from([None, KEY]))
def test_random_datagrams_raise_protocol_error(data: bytes, key: bytes | None) -> None:
    with pytest.raises(ProtocolError):
        decode_packet(data, key)


@FAST
@given(st.data())
def test_any_flipped_bit_is_caught(data: st.DataObject) -> None:
    key = data.draw(st.sampled_from([None, KEY]))
    packet = bytearray(encode_packet(7, 2.5, WheelCommand(0.2, 0.1), session=3, key=key))
    i = data.draw(st.integers(0, len(packet) - 1))
    packet[i] ^= 1 << data.draw(st.integers(0, 7))
    expected = AuthenticationError if key is not None or i == 4 else ChecksumError
    with pytest.raises(expected):
        decode_packet(bytes(packet), key)


def test_authentication_errors_name_the_rule() -> None:
    keyed = encode_packet(1, 0.0, WheelCommand(0.1, 0.1), key=KEY)
    unkeyed = encode_packet(1, 0.0, WheelCommand(0.1, 0.1))
    with pytest.raises(AuthenticationError, match="auth mode must be 1 .* got 0") as err:
        decode_packet(unkeyed, KEY)
    assert err.value.reason == "unkeyed"
    with pytest.raises(AuthenticationError, match="auth mode must be 0 .* got 1"):
        decode_packet(keyed, None)
    with pytest.raises(AuthenticationError, match="does not verify under the link key") as err:
        decode_packet(encode_packet(1, 0.0, None, key=OTHER_KEY), KEY)
    assert err.value.reason == "forged"


def test_decode_errors_name_the_rule() -> None:
    with pytest.raises(ProtocolError, match=r"at least 49 bytes \(version 2 layout\), got 3"):
        decode_packet(b"abc")
    # a version 1 packet (26 bytes) is refused as too short
    with pytest.raises(ProtocolError, match="at least 49 bytes"):
        decode_packet(b"RS\x01\x01" + bytes(22))

    def sealed(body: bytes) -> bytes:
        return body + _tag(KEY, body)

    good = encode_packet(1, 0.0, None, key=KEY)[:-16]
    with pytest.raises(ProtocolError, match="magic must be b'RS', got b'XX'"):
        decode_packet(sealed(b"XX" + good[2:]), KEY)
    with pytest.raises(ProtocolError, match="version must be 2, got 9"):
        decode_packet(sealed(good[:2] + b"\x09" + good[3:]), KEY)
    with pytest.raises(ProtocolError, match="packet type 7 is unknown"):
        decode_packet(sealed(good[:3] + b"\x07" + good[4:]), KEY)
    with pytest.raises(ProtocolError, match="HEARTBEAT payload must be 0 bytes, got 1"):
        decode_packet(sealed(good + b"x"), KEY)
    with pytest.raises(ProtocolError, match="distances_m must hold at most 8 ranges, got 9"):
        RobotState(0, 0, 0, distances_m=(1.0,) * 9).pack()
    with pytest.raises(ProtocolError, match="distance must be in 0..65.534 m or NaN, got -1"):
        RobotState(0, 0, 0, distances_m=(-1.0,)).pack()
    with pytest.raises(ConfigError, match="max_age_s must be a finite number > 0"):
        PacketFilter(max_age_s=0)
    with pytest.raises(ConfigError, match="command_timeout_s must be a finite number > 0"):
        RobotLink(host="127.0.0.1", port=0, command_timeout_s=-1)


def hb(seq: int, session: int = 1, peer: int = 99, t: float = 0.0) -> Packet:
    return Packet(PacketType.HEARTBEAT, seq, t, None, session, peer)


def test_filter_serial_arithmetic_survives_wrap() -> None:
    f = PacketFilter(session=99)
    assert f.check(hb(2**32 - 1), 0.0) is None
    assert f.check(hb(0), 0.0) is None
    assert f.check(hb(2**32 - 1), 0.0) == "old"


def test_filter_drops_packets_delayed_beyond_max_age() -> None:
    f = PacketFilter(max_age_s=0.5, session=99)
    assert f.check(hb(1, t=10.0), 1010.0) is None  # best delay 1000 s
    assert f.check(hb(2, t=10.1), 1010.5) is None  # 0.4 s late: fresh
    assert f.check(hb(3, t=10.2), 1010.8) == "stale"  # 0.6 s late
    assert f.dropped["stale"] == 1 and sum(f.dropped.values()) == 1


def test_filter_sessions_echo_and_retirement() -> None:
    f = PacketFilter(session=99)
    assert f.check(hb(1, peer=0), 0.0) == "unsynced"  # sender has not heard us yet
    assert f.check(hb(1, peer=98), 0.0) == "replayed"  # made for another boot of ours
    assert f.check(hb(5, session=1), 0.0) is None and f.peer_session == 1
    assert f.check(hb(1, session=2), 0.0) is None and f.peer_session == 2  # the peer restarted
    assert f.check(hb(6, session=1), 0.0) == "replayed"  # its old boot is retired
    assert f.check(hb(2, session=2), 0.0) is None
    assert f.dropped == {
        "corrupt": 0,
        "unkeyed": 0,
        "forged": 0,
        "unsynced": 1,
        "replayed": 2,
        "old": 0,
        "stale": 0,
    }


@FAST
@given(st.lists(st.integers(1, 60), max_size=80))
def test_filter_accepts_a_strictly_increasing_subsequence(arrivals: list[int]) -> None:
    # any arrival order with losses and duplicates: what passes is strictly increasing and
    # holds every packet newer than all before it
    f = PacketFilter(session=99)
    accepted = [s for s in arrivals if f.check(hb(s), 0.0) is None]
    records = [s for i, s in enumerate(arrivals) if all(s > p for p in arrivals[:i])]
    assert accepted == records
    assert sum(f.dropped.values()) == len(arrivals) - len(accepted)


def raw(
    app: AppLink, robot: RobotLink, seq: int, message: WheelCommand | None, **kw: object
) -> bytes:
    fields: dict = {"session": app.session, "peer_session": robot.session, "key": KEY}
    fields.update(kw)
    return encode_packet(seq, app.clock(), message, **fields)


def test_loss_duplication_and_reordering_on_loopback(link: tuple) -> None:
    robot, app, clock = link
    base = app._seq
    sent = {s: raw(app, robot, base + s, WheelCommand(s / 10, -s / 10)) for s in range(1, 9)}
    # seq 3 and 6 lost, 5 duplicated, 2 arrives after 4, 8 after 7, plus one corrupt datagram
    for s in [1, 4, 2, 5, 5, 7, 8]:
        app.sock.sendto(sent[s], robot.address)
    app.sock.sendto(sent[8][:-1] + b"\x00", robot.address)
    deliver()
    got = [p.seq - base for p, _ in robot.receive()]
    assert got == [1, 4, 5, 7, 8]
    assert robot.dropped["old"] == 2 and robot.dropped["forged"] == 1


def test_forged_unkeyed_and_garbage_packets_are_dropped_and_counted(link: tuple) -> None:
    robot, app, clock = link
    forger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    forger.bind(("127.0.0.1", 0))
    try:
        cmd = WheelCommand(0.2, 0.2)
        forger.sendto(raw(app, robot, 10**6, cmd, key=OTHER_KEY), robot.address)  # wrong key
        forger.sendto(raw(app, robot, 10**6 + 1, cmd, key=None), robot.address)  # no key
        forger.sendto(b"RS\x02\x01\x01" + bytes(60), robot.address)  # garbage claiming a tag
        forger.sendto(b"RS", robot.address)  # too short
        assert settle(robot) == WheelCommand(0.0, 0.0)
        assert (robot.dropped["forged"], robot.dropped["unkeyed"]) == (2, 1)
        assert robot.dropped["corrupt"] == 1
        # the robot answers only the authenticated app: the forger got nothing back
        assert robot.app_address == app.address
        robot.send_state(RobotState(1.0, 2.0, 0.5))
        forger.settimeout(0.05)
        with pytest.raises(TimeoutError):
            forger.recvfrom(2048)
    finally:
        forger.close()


def test_replays_in_session_and_across_restarts_are_dropped(link: tuple) -> None:
    robot, app, clock = link
    recorder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    recorder.bind(("127.0.0.1", 0))
    try:
        app.robot = recorder.getsockname()  # the attacker records the app's traffic
        app.send_command(0.2, 0.2)
        deliver()
        recorded, _ = recorder.recvfrom(2048)
    finally:
        recorder.close()
    app.robot = robot.address
    app.sock.sendto(recorded, robot.address)
    assert settle(robot) == WheelCommand(pytest.approx(0.2), pytest.approx(0.2))
    app.sock.sendto(recorded, robot.address)  # the same packet again: old
    settle(robot)
    assert robot.dropped["old"] == 1
    # the robot restarts on the same port: the recording is for its old boot
    address = robot.address
    robot.close()
    robot2 = RobotLink(*address, key=KEY, clock=clock)
    try:
        app.sock.sendto(recorded, robot2.address)
        assert settle(robot2) == WheelCommand(0.0, 0.0) and robot2.dropped["replayed"] == 1
        # the app re-synchronises with the new boot through the robot's challenge
        deliver()
        app.poll()
        app.send_command(0.1, 0.1)
        assert settle(robot2).left_mps == pytest.approx(0.1)
        # the app restarts: recordings of its earlier boot are refused from then on
        app2 = AppLink(robot2.address, host="127.0.0.1", key=KEY, clock=clock)
        try:
            handshake(robot2, app2)
            app2.send_command(0.05, 0.05)
            assert settle(robot2).left_mps == pytest.approx(0.05)
            app.send_command(0.2, 0.2)  # the old app (its session retired) is not obeyed
            assert settle(robot2).left_mps == pytest.approx(0.05)
            assert robot2.dropped["replayed"] == 2
        finally:
            app2.close()
    finally:
        robot2.close()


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


def test_robot_state_reaches_the_app_that_commands() -> None:
    robot = RobotLink(port=0, key=KEY)
    app = AppLink(("127.0.0.1", robot.address[1]), host="127.0.0.1", key=KEY)
    try:
        assert not robot.send_state(RobotState(1.0, 2.0, 0.5))  # no app heard from yet
        handshake(robot, app)
        robot.send_state(RobotState(1.0, 2.0, 0.5, 0.05, 0.0, (0.3,)))
        robot.send_state(RobotState(1.5, 2.0, 0.5))
        deliver()
        state = app.poll()
        assert state is not None and (state.x, state.y) == (1.5, 2.0)
    finally:
        robot.close()
        app.close()


def test_unkeyed_link_works_on_loopback_only() -> None:
    with RobotLink(port=0) as robot, AppLink(robot.address) as app:
        assert robot.address[0] == "127.0.0.1" and app.address[0] == "127.0.0.1"
        handshake(robot, app)
        app.send_command(0.1, 0.0)
        assert settle(robot).left_mps == pytest.approx(0.1)
    with pytest.raises(
        ConfigError,
        match="bind host must be a loopback address when the link has no key .* got '0.0.0.0'",
    ):
        RobotLink(host="0.0.0.0", port=0)
    with pytest.raises(ConfigError, match="robot host must be a loopback address .* '10.0.0.2'"):
        AppLink(("10.0.0.2", 9808))
    with pytest.raises(ConfigError, match="key must hold at least 16 bytes, got 3"):
        RobotLink(port=0, key=b"abc")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"port": -1}, "bind port must be in 0..65535, got -1"),
        ({"port": 70000}, "bind port must be in 0..65535, got 70000"),
        ({"port": "9808"}, "bind port must be an int, got '9808'"),
    ],
)
def test_bad_ports_fail_clearly_without_leaking_a_socket(kwargs: dict, message: str) -> None:
    before = open_fds()
    with pytest.raises(ConfigError, match=message):
        RobotLink(host="127.0.0.1", **kwargs)
    assert open_fds() == before


def test_port_in_use_is_a_link_error_without_leak() -> None:
    with RobotLink(port=0) as robot:
        before = open_fds()
        with pytest.raises(LinkError, match="cannot bind the UDP link to 127.0.0.1") as err:
            RobotLink(port=robot.address[1])
        assert isinstance(err.value, OSError) and isinstance(err.value, HwioError)
        assert open_fds() == before


def test_send_command_refuses_non_finite_and_out_of_range_speeds(link: tuple) -> None:
    robot, app, _ = link
    with pytest.raises(
        ConfigError,
        match="left_mps must be a finite speed within "
        r"\+-1.0 m/s, got nan",
    ):
        app.send_command(math.nan, math.inf)
    with pytest.raises(ConfigError, match="right_mps must be a finite speed .* got inf"):
        app.send_command(0.0, math.inf)
    with pytest.raises(ConfigError, match="right_mps .* got -1.5"):
        app.send_command(0.0, -1.5)
    with pytest.raises(ConfigError, match="left_mps must be a number in m/s, got '1'"):
        app.send_command("1", 0.0)
    assert settle(robot) == WheelCommand(0.0, 0.0)  # nothing was sent


SPEEDS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.floats(-2.0, 2.0), st.integers(-3, 3)
)


@settings(
    max_examples=40, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(SPEEDS, SPEEDS)
def test_fuzz_send_command_sends_only_valid_speeds(link: tuple, left: float, right: float) -> None:
    robot, app, clock = link
    clock.t += 1.0  # lets the watchdog fire between examples
    valid = all(math.isfinite(v) and abs(v) <= 1.0 for v in (left, right))
    if valid:
        app.send_command(left, right)
        got = settle(robot)
        assert (got.left_mps, got.right_mps) == pytest.approx((left, right), rel=1e-6, abs=1e-6)
    else:
        with pytest.raises(ConfigError):
            app.send_command(left, right)
        assert settle(robot) == WheelCommand(0.0, 0.0)


@settings(
    max_examples=40, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.binary(min_size=8, max_size=8))
def test_fuzz_received_commands_are_safe_or_zero(link: tuple, payload: bytes) -> None:
    # an authentic packet with any 8 payload bytes (NaN, inf, 3e38 as float32) moves the wheels
    # only within the limit
    robot, app, clock = link
    clock.t += 1.0  # lets the watchdog fire between examples
    left, right = struct.unpack("<ff", payload)
    app._seq += 1
    data = bytearray(raw(app, robot, app._seq, WheelCommand(0.0, 0.0)))
    data[33:41] = payload  # the payload follows the 33-byte header
    data[-16:] = _tag(KEY, bytes(data[:-16]))
    refused = robot.refused_commands
    app.sock.sendto(bytes(data), robot.address)
    got = settle(robot)
    assert math.isfinite(got.left_mps) and abs(got.left_mps) <= robot.max_speed_mps
    assert math.isfinite(got.right_mps) and abs(got.right_mps) <= robot.max_speed_mps
    ok = all(math.isfinite(v) and abs(v) <= 1.0 for v in (left, right))
    assert robot.refused_commands == refused + (not ok)
    if ok:
        assert (got.left_mps, got.right_mps) == (left, right)


def test_load_key_from_file_and_environment(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(KEY_ENV, raising=False)
    assert load_key() is None
    monkeypatch.setenv(KEY_ENV, KEY.hex())
    assert load_key() == KEY
    path = tmp_path / "link.key"
    path.write_text(OTHER_KEY.hex() + "\n")
    path.chmod(0o600)
    assert load_key(path) == OTHER_KEY  # the file wins over the environment
    path.write_text("not hex")
    with pytest.raises(ConfigError, match="link key in the key file .* must be hexadecimal"):
        load_key(path)
    monkeypatch.setenv(KEY_ENV, "abcd")
    with pytest.raises(ConfigError, match="key must hold at least 16 bytes, got 2"):
        load_key()
    with pytest.raises(LinkError, match="cannot read the link key file"):
        load_key(tmp_path / "missing.key")
