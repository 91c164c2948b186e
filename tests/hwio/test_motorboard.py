"""MotorBoard against the fake board over a pty and a socket, and its message parsing."""

from __future__ import annotations

import pytest
import serial
from hypothesis import given, settings
from hypothesis import strategies as st

from hwio import MotorBoard
from hwio.errors import (
    ConfigError,
    ConfigTypeError,
    DeviceStatusError,
    DeviceTimeoutError,
    HwioError,
    LinkError,
    ProtocolError,
)
from hwio.fakes import FakeMotorBoard
from hwio.fakes.motorboard import FIRMWARE_VERSION
from hwio.framing import Frame, encode_frame
from hwio.motorboard import (
    PROTOCOL_VERSION,
    Ack,
    AckStatus,
    FirmwareVersion,
    MsgType,
    Odometry,
    parse_message,
    speed_payload,
)


@pytest.mark.parametrize("transport", ["pty", "socket"])
def test_speeds_odometry_and_watchdog_end_to_end(transport: str) -> None:
    # the board's clock is the test's: what the board does in a given time does not depend on
    # how fast this machine runs (the host's timeouts are only hang guards here)
    board_ms = [0]
    with (
        FakeMotorBoard(transport=transport, clock_ms=lambda: board_ms[0]) as fake,
        MotorBoard(fake.url, ack_timeout_s=5.0) as board,
    ):
        board_ms[0] = 50  # the first odometry period ends
        board.wait_ready(timeout_s=30.0)
        assert board.set_speeds(200, -100) == Ack(1, AckStatus.OK)
        assert (fake.left_sps, fake.right_sps) == (200, -100)
        board_ms[0] = 100
        first = board.wait_odometry(timeout_s=30.0)
        board_ms[0] = 250
        later = board.wait_odometry(timeout_s=30.0)
        assert (first.t_ms, later.t_ms) == (100, 250)
        # 0.15 s at 200 and -100 steps/s
        assert (later.left_steps - first.left_steps, later.right_steps - first.right_steps) == (
            30, -15)
        assert not fake.watchdog_stopped
        board_ms[0] = 250 + 500  # no command for the watchdog's 0.5 s
        board.wait_odometry(timeout_s=30.0)  # the board has run its loop at that time
        assert fake.watchdog_stopped and (fake.left_sps, fake.right_sps) == (0, 0)
        assert board.heartbeat().seq == 2
        assert board.lost_frames == 0 and board.bad_frames == 0


def test_lost_ack_is_resent_with_the_same_sequence_number() -> None:
    # the first ACK is lost, so the first try waits out its timeout; the resend's ACK comes at
    # once, and the timeout is long enough that a busy machine does not lose it too
    with FakeMotorBoard(drop_acks=1) as fake, MotorBoard(fake.url, ack_timeout_s=0.5) as board:
        assert board.set_speeds(10, 10).seq == 1
        sent = [f.seq for f in fake.commands if f.msg_type == MsgType.SET_SPEED]
        assert len(sent) >= 2 and set(sent) == {1}  # resent, same number: the board sees a repeat


class RefusingBoard(FakeMotorBoard):
    """A board whose firmware has a lower speed limit than the host assumes."""

    def _apply(self, frame: Frame, now: int) -> AckStatus:
        return AckStatus.OUT_OF_RANGE if frame.msg_type == MsgType.SET_SPEED else AckStatus.OK


def test_refused_command_raises_device_status_error() -> None:
    with RefusingBoard() as fake, MotorBoard(fake.url, ack_timeout_s=0.5) as board:
        with pytest.raises(
            DeviceStatusError, match="'SET_SPEED' failed with status 'OUT_OF_RANGE'"
        ):
            board.set_speeds(100, 100)
        assert board.heartbeat().status == AckStatus.OK


def test_silent_board_times_out() -> None:
    with FakeMotorBoard(drop_acks=10**6) as fake:
        board = MotorBoard(fake.url, ack_timeout_s=0.02, retries=2)
        with pytest.raises(DeviceTimeoutError, match="no ACK for SET_SPEED after 2 tries"):
            board.set_speeds(1, 1)
    with pytest.raises(DeviceTimeoutError, match="no odometry report from the motor board within"):
        MotorBoard("loop://").wait_odometry(timeout_s=0.05)
    with pytest.raises(DeviceTimeoutError, match="sent no valid frame within 0.05 s"):
        MotorBoard("loop://").wait_ready(timeout_s=0.05)


@pytest.mark.parametrize("transport", ["pty", "socket"])
def test_version_is_read_and_kept(transport: str) -> None:
    # generous ACK and VERSION waits: they only bound a hang, a busy machine never fails them
    with (
        FakeMotorBoard(transport=transport) as fake,
        MotorBoard(fake.url, ack_timeout_s=5.0) as board,
    ):
        assert board.version_info is None
        version = board.version(timeout_s=30.0)
        assert version == FirmwareVersion(PROTOCOL_VERSION, *FIRMWARE_VERSION)
        assert (str(version), FIRMWARE_VERSION) == ("1.1.0", (1, 1, 0))
        assert board.version_info is version
        with fake.lock:
            fake.firmware_version = (2, 0, 7)
        newer = board.version(timeout_s=30.0)
        assert (str(newer), board.version_info) == ("2.0.7", newer)
        requests = [f for f in fake.commands if f.msg_type == MsgType.VERSION_REQUEST]
        assert [f.payload for f in requests] == [b"", b""]
        assert board.lost_frames == 0 and board.bad_frames == 0


def test_old_firmware_without_the_version_message_gives_a_clear_error() -> None:
    # firmware 1.0.0 answers VERSION_REQUEST like any type it does not know
    with (
        FakeMotorBoard(firmware_version=None) as fake,
        MotorBoard(fake.url, ack_timeout_s=5.0) as board,
    ):
        with pytest.raises(DeviceStatusError, match="predates") as err:
            board.version(timeout_s=30.0)
        assert (err.value.command, err.value.status) == ("VERSION_REQUEST", "UNKNOWN_TYPE")
        assert "motor board" in str(err.value) and "1.0.0" in str(err.value)
        assert board.version_info is None
        assert board.heartbeat().status == AckStatus.OK  # the link is fine, only the message is new


class VersionLosingBoard(FakeMotorBoard):
    """A board that acknowledges VERSION_REQUEST but whose VERSION frame never arrives."""

    def _send(self, msg_type: MsgType, payload: bytes) -> bytes:
        return b"" if msg_type == MsgType.VERSION else super()._send(msg_type, payload)


def test_missing_version_frame_times_out_naming_the_board() -> None:
    with VersionLosingBoard() as fake, MotorBoard(fake.url, ack_timeout_s=5.0) as board:
        with pytest.raises(
            DeviceTimeoutError, match="motor board .* no VERSION within 0.05 s.*may predate"
        ):
            board.version(timeout_s=0.05)
        assert board.version_info is None
        with pytest.raises(ConfigError, match="timeout_s must be > 0, got 0"):
            board.version(timeout_s=0)


def test_gaps_and_garbage_are_counted() -> None:
    port = serial.serial_for_url("loop://", timeout=0.01)
    odo = encode_frame(0, MsgType.ODOMETRY, b"\x05\0\0\0\1\0\0\0\2\0\0\0")
    later = encode_frame(4, MsgType.ODOMETRY, b"\x09\0\0\0\3\0\0\0\4\0\0\0")
    port.write(odo + b"\x13\x37\x00" + later)
    board = MotorBoard(port)
    board.poll()
    assert board.odometry == Odometry(9, 3, 4)
    assert board.lost_frames == 3  # seq 1, 2, 3 never came
    assert board.bad_frames == 1


@settings(max_examples=40)
@given(st.binary(max_size=300))
def test_random_bytes_from_the_board_never_break_the_host(noise: bytes) -> None:
    port = serial.serial_for_url("loop://", timeout=0.01)
    port.write(noise + b"\x00" + encode_frame(9, MsgType.ODOMETRY, bytes(12)))
    board = MotorBoard(port)
    board.poll()
    assert board.odometry == Odometry(0, 0, 0)


def test_parse_message_errors() -> None:
    with pytest.raises(ProtocolError, match="msg_type 0x01 is not a board-to-host message"):
        parse_message(Frame(0, 0x01, b""))
    with pytest.raises(ProtocolError, match="ODOMETRY payload must be 12 bytes, got 3"):
        parse_message(Frame(0, 0x81, b"abc"))
    with pytest.raises(ProtocolError, match="ACK payload invalid"):
        parse_message(Frame(0, 0x80, b"\x01\x09"))
    with pytest.raises(ProtocolError, match="VERSION payload must be 4 bytes, got 3"):
        parse_message(Frame(0, 0x85, b"\x01\x01\x01"))
    with pytest.raises(ProtocolError, match="msg_type 0x03 is not a board-to-host message"):
        parse_message(Frame(0, 0x03, b""))
    assert parse_message(Frame(0, 0x85, bytes([1, 1, 1, 0]))) == FirmwareVersion(1, 1, 1, 0)


def test_speed_and_constructor_validation() -> None:
    with pytest.raises(ConfigError, match=r"right_sps must be within \+-4000 steps/s, got -4001"):
        speed_payload(0, -4001)
    with pytest.raises(ConfigTypeError, match="left_sps must be an integer number of steps/s"):
        speed_payload(True, 0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="ack_timeout_s must be > 0, got 0"):
        MotorBoard("loop://", ack_timeout_s=0)
    with pytest.raises(ValueError, match="retries must be >= 1, got 0"):
        MotorBoard("loop://", retries=0)
    with pytest.raises(TypeError, match="port must be a pyserial URL or a serial-like object"):
        MotorBoard(42)  # type: ignore[arg-type]


def test_missing_port_is_a_link_error() -> None:
    with pytest.raises(LinkError, match="cannot open serial port '/dev/ttyRADSCAN_NONE'") as err:
        MotorBoard("/dev/ttyRADSCAN_NONE")
    assert isinstance(err.value, HwioError) and isinstance(err.value, OSError)
    assert not isinstance(err.value, serial.SerialException)


def test_non_integer_speed_is_refused_and_stops_the_wheels() -> None:
    with FakeMotorBoard() as fake, MotorBoard(fake.url) as board:
        board.set_speeds(100, 100)
        with pytest.raises(
            ConfigTypeError, match="left_sps must be an integer number of steps/s, got 10.7"
        ):
            board.set_speeds(10.7, 0)  # type: ignore[arg-type]
        assert (fake.left_sps, fake.right_sps) == (0, 0)
        board.set_speeds(100, 100)
        with pytest.raises(ConfigError, match="right_sps must be within .* got 5000"):
            board.set_speeds(0, 5000)
        assert (fake.left_sps, fake.right_sps) == (0, 0)


@settings(max_examples=30)
@given(
    st.one_of(st.integers(-6000, 6000), st.floats(allow_nan=True, allow_infinity=True)),
    st.one_of(st.integers(-6000, 6000), st.floats(-5000, 5000)),
)
def test_fuzz_set_speeds_moves_the_board_only_within_its_limit(left: object, right: object) -> None:
    with FakeMotorBoard() as fake, MotorBoard(fake.url) as board:
        board.set_speeds(7, 7)
        ok = all(isinstance(v, int) and abs(v) <= 4000 for v in (left, right))
        if ok:
            board.set_speeds(left, right)  # type: ignore[arg-type]
            assert (fake.left_sps, fake.right_sps) == (left, right)
        else:
            with pytest.raises(ConfigError):
                board.set_speeds(left, right)  # type: ignore[arg-type]
            assert (fake.left_sps, fake.right_sps) == (0, 0)
