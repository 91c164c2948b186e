"""Motor-board framing: CRC, COBS, frames, and the stream decoder on hostile input."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hwio.errors import ChecksumError, ProtocolError
from hwio.framing import (
    MAX_PAYLOAD,
    FrameDecoder,
    cobs_decode,
    cobs_encode,
    crc16_ccitt_false,
    decode_frame,
    encode_frame,
)
from tests.strategies import FAST, frames

payloads = st.binary(max_size=MAX_PAYLOAD)


def test_crc_check_value_of_ccitt_false() -> None:
    # the catalogue check value of CRC-16/CCITT-FALSE, independent of this implementation
    assert crc16_ccitt_false(b"123456789") == 0x29B1
    assert crc16_ccitt_false(b"") == 0xFFFF


@pytest.mark.parametrize(
    ("raw", "encoded"),
    [  # textbook COBS examples
        ("00", "0101"),
        ("0000", "010101"),
        ("11220033", "0311220233"),
        ("11000000", "0211010101"),
        ("", "01"),
    ],
)
def test_cobs_known_examples(raw: str, encoded: str) -> None:
    assert cobs_encode(bytes.fromhex(raw)).hex() == encoded
    assert cobs_decode(bytes.fromhex(encoded)).hex() == raw


@FAST
@given(st.binary(max_size=700))
def test_cobs_round_trip_and_no_zeros(data: bytes) -> None:
    enc = cobs_encode(data)
    assert b"\x00" not in enc
    assert len(enc) <= len(data) + 1 + len(data) // 254
    assert cobs_decode(enc) == data


@FAST
@given(frames)
def test_frame_round_trip(frame: tuple[int, int, bytes]) -> None:
    seq, msg_type, payload = frame
    wire = encode_frame(seq, msg_type, payload)
    assert wire.endswith(b"\x00") and wire.count(0) == 1
    got = decode_frame(wire[:-1])
    assert (got.seq, got.msg_type, got.payload) == frame


@FAST
@given(st.lists(frames, max_size=8))
def test_decoder_splits_a_stream_fed_in_any_chunks(items: list) -> None:
    wire = b"".join(encode_frame(*f) for f in items)
    dec = FrameDecoder()
    got = []
    for i in range(0, len(wire), 5):
        got += dec.feed(wire[i : i + 5])
    assert [(f.seq, f.msg_type, f.payload) for f in got] == items
    assert dec.errors == 0


@FAST
@given(st.binary(max_size=400))
def test_decoder_never_crashes_on_garbage(noise: bytes) -> None:
    dec = FrameDecoder()
    dec.feed(noise)
    # after garbage and one delimiter, the next frame always comes through intact
    frame = encode_frame(42, 0x81, b"odometry")
    got = dec.feed(b"\x00" + frame)
    assert got[-1].payload == b"odometry"


@FAST
@given(frames, st.data())
def test_single_corruption_is_detected(frame: tuple[int, int, bytes], data: st.DataObject) -> None:
    wire = bytearray(encode_frame(*frame))
    i = data.draw(st.integers(0, len(wire) - 2), label="index")
    wire[i] ^= data.draw(st.integers(1, 255), label="xor")
    dec = FrameDecoder()
    got = dec.feed(bytes(wire) + encode_frame(1, 2, b"next"))
    # a flipped byte may split the frame at a fake 0x00, but never yields a wrong frame
    assert [f.payload for f in got] == [b"next"]
    assert dec.errors >= 1


@FAST
@given(frames, st.data())
def test_lost_bytes_cost_at_most_two_frames(
    frame: tuple[int, int, bytes], data: st.DataObject
) -> None:
    # bytes lost at the end of a frame (its delimiter with them) merge it with the next frame;
    # the frame after that is decoded again
    wire = encode_frame(*frame)
    cut = data.draw(st.integers(1, len(wire) - 1), label="cut")
    dec = FrameDecoder()
    got = dec.feed(wire[:cut] + encode_frame(5, 6, b"lost") + encode_frame(6, 6, b"ok"))
    assert [f.payload for f in got] == [b"ok"]
    assert dec.errors == 1


def test_overlong_run_is_dropped_and_counted() -> None:
    dec = FrameDecoder()
    assert dec.feed(b"\x01" * 500) == []
    assert dec.feed(b"\x00" + encode_frame(3, 3))[0].seq == 3
    assert dec.errors == 1
    assert "longer than" in str(dec.last_error)


def test_idle_delimiters_are_not_errors() -> None:
    dec = FrameDecoder()
    assert dec.feed(b"\x00\x00\x00") == []
    assert dec.errors == 0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"seq": 256, "msg_type": 1}, r"seq must be in 0\.\.255, got 256"),
        ({"seq": 0, "msg_type": -1}, r"msg_type must be in 0\.\.255, got -1"),
        (
            {"seq": 0, "msg_type": 1, "payload": bytes(33)},
            "payload must be at most 32 bytes, got 33",
        ),
    ],
)
def test_encode_frame_rejects_bad_fields(kwargs: dict, match: str) -> None:
    with pytest.raises(ProtocolError, match=match):
        encode_frame(**kwargs)


def test_decode_frame_errors_name_the_rule() -> None:
    good = encode_frame(1, 2, b"abc")[:-1]
    with pytest.raises(ChecksumError, match="frame CRC is 0x"):
        decode_frame(cobs_encode(cobs_decode(good)[:-1] + b"\x55"))
    with pytest.raises(ProtocolError, match="length byte says 9 payload bytes, frame holds 3"):
        decode_frame(cobs_encode(b"\x09" + cobs_decode(good)[1:]))
    with pytest.raises(ProtocolError, match="at least 5 bytes after COBS, got 2"):
        decode_frame(cobs_encode(b"\x01\x02"))
    with pytest.raises(ProtocolError, match="claims 9 bytes, only 1 left"):
        cobs_decode(b"\x0a\x01")
    with pytest.raises(ProtocolError, match="must not contain 0x00, found one at byte 1"):
        cobs_decode(b"\x02\x00")
    with pytest.raises(ProtocolError, match="at most 38 encoded bytes, got 40"):
        decode_frame(b"\x01" * 40)
