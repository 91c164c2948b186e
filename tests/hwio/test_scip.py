"""SCIP 2.0 encoding and decoding: the worked examples of HARDWARE.md and hostile input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hwio.errors import ChecksumError, DeviceStatusError, HwioError, ProtocolError
from hwio.scip import (
    decode_block,
    decode_values,
    encode_block,
    encode_value,
    encode_values,
    line_is_valid,
    raise_for_status,
    split_reply,
    status_meaning,
    with_check,
)
from hwio.urg import URG_04LX, decode_scan
from tests.strategies import FAST

GD_EXAMPLE = b"GD0044004601\n00P\nm2@0?\n0CB1Dh00Ce\n\n"
PP_LINES = [
    b"MODL:URG-04LX(Hokuyo Automatic Co.,Ltd.);N",
    b"DMIN:20;4",
    b"DMAX:5600;_",
    b"ARES:1024;\\",
    b"AMIN:44;7",
    b"AMAX:725;o",
    b"AFRT:384;6",
    b"SCAN:600;e",
]


def test_worked_gd_example_decodes_to_stated_values() -> None:
    status, lines = split_reply(GD_EXAMPLE, "GD0044004601")
    assert status == "00"
    scan = decode_scan(lines, URG_04LX, start=44, cluster=1, chars=3)
    assert scan.timestamp_ms == 16_000_000
    assert scan.codes.tolist() == [1234, 5432, 19]
    assert scan.ranges_m[:2].tolist() == [1.234, 5.432]
    assert math.isnan(scan.ranges_m[2])  # 19 is an error code, below DMIN
    assert scan.steps.tolist() == [44, 45, 46]
    assert scan.angles_rad[0] == pytest.approx((44 - 384) * 2 * math.pi / 1024)


def test_pp_reply_lines_have_valid_check_chars() -> None:
    assert all(line_is_valid(line) for line in PP_LINES)
    bad = PP_LINES[1][:-1] + b"5"
    assert not line_is_valid(bad)


@pytest.mark.parametrize(
    ("value", "chars", "text"), [(1234, 2, b"CB"), (5432, 3, b"1Dh"), (16_000_000, 4, b"m2@0")]
)
def test_encoding_examples(value: int, chars: int, text: bytes) -> None:
    assert encode_value(value, chars) == text
    assert decode_values(text, chars).tolist() == [value]


@pytest.mark.parametrize("status", [b"00P", b"99b", b"01Q", b"02R", b"0Ee"])
def test_common_status_lines_are_valid(status: bytes) -> None:
    assert line_is_valid(status) and with_check(status[:2]) == status


@FAST
@given(
    st.integers(2, 4).flatmap(
        lambda c: st.tuples(st.just(c), st.lists(st.integers(0, (1 << 6 * c) - 1), max_size=800))
    )
)
def test_values_and_blocks_round_trip(case: tuple[int, list[int]]) -> None:
    chars, values = case
    text = encode_values(np.array(values, dtype=np.int64), chars)
    assert text == b"".join(encode_value(v, chars) for v in values)
    block = encode_block(text)
    assert all(len(line) <= 65 for line in block.split(b"\n"))
    assert decode_values(decode_block(block), chars).tolist() == values


@FAST
@given(
    st.lists(
        st.binary(min_size=1, max_size=90).map(lambda b: bytes(0x30 + x % 64 for x in b)),
        max_size=12,
    )
)
def test_blocks_with_any_line_lengths_decode(lines: list[bytes]) -> None:
    block = b"".join(with_check(line) + b"\n" for line in lines)
    assert decode_block(block).tobytes() == b"".join(lines)


@FAST
@given(st.binary(min_size=1, max_size=300), st.integers(2, 4))
def test_random_bytes_raise_protocol_error_or_decode(data: bytes, chars: int) -> None:
    try:
        decode_values(decode_block(data), chars)
    except ProtocolError:
        pass
    try:
        split_reply(data, "GD0044072500")
    except ProtocolError:
        pass


@FAST
@given(st.data())
def test_any_corrupted_data_char_is_caught(data: st.DataObject) -> None:
    values = data.draw(st.lists(st.integers(0, 4095), min_size=1, max_size=200), label="values")
    block = bytearray(encode_block(encode_values(np.array(values), 3)))
    positions = [i for i, b in enumerate(block) if b != 0x0A]
    i = data.draw(st.sampled_from(positions), label="index")
    block[i] = data.draw(st.integers(0x30, 0x6F).filter(lambda b: b != block[i]), label="byte")
    # one changed character always changes the 6-bit sum of its line
    with pytest.raises(ChecksumError, match="check character wrong on data line"):
        decode_block(bytes(block))


@FAST
@given(st.integers(1, len(GD_EXAMPLE) - 3))
def test_truncated_gd_reply_raises_protocol_error(cut: int) -> None:
    reply = GD_EXAMPLE[:cut].rstrip(b"\n") + b"\n\n"
    with pytest.raises(ProtocolError):
        _, lines = split_reply(reply, "GD0044004601")
        decode_scan(lines, URG_04LX, 44, 1, 3, expected=3)


def test_decode_errors_name_the_rule() -> None:
    with pytest.raises(ProtocolError, match="5 chars is not a whole number of 3-char values"):
        decode_values(b"00000", 3)
    with pytest.raises(ProtocolError, match="outside the SCIP range 0x30-0x6F"):
        decode_values(b"0 0", 3)
    with pytest.raises(ProtocolError, match="value must be in 0..4095 for 2 chars, got 4096"):
        encode_value(4096, 2)
    with pytest.raises(ProtocolError, match="data block must end in LF"):
        decode_block(b"0CB1")
    with pytest.raises(ProtocolError, match="line without payload and check character"):
        decode_block(b"\n")
    with pytest.raises(ProtocolError, match="must end in two LFs"):
        split_reply(b"GD\n00P\n", "GD")
    with pytest.raises(ProtocolError, match="echo 'GS0044004601' does not match"):
        split_reply(GD_EXAMPLE.replace(b"GD", b"GS"), "GD0044004601")
    with pytest.raises(ChecksumError, match="status line"):
        split_reply(b"BM\n00Q\n\n", "BM")
    _, lines = split_reply(GD_EXAMPLE, "GD0044004601")
    with pytest.raises(ProtocolError, match="scan holds 3 values, the request asked for 4"):
        decode_scan(lines, URG_04LX, 44, 1, 3, expected=4)
    with pytest.raises(ProtocolError, match="time-stamp line must be 4 chars"):
        decode_scan([b"m2@"], URG_04LX, 44, 1, 3)


@pytest.mark.parametrize(
    ("command", "status", "meaning"),
    [
        ("GD0044072500", "10", "laser is off"),
        ("GD0044072500", "04", "end step is out of range"),
        ("MD0044072500000", "07", "number of scans is not numeric"),
        ("MD0044072500000", "25", "continuous scanning stopped by a fault (code 25)"),
        ("GD0044072500", "60", "hardware fault (code 60)"),
        ("XX", "0E", "undefined command"),
        ("GD0044072500", "0G", "tag longer than 16 characters"),
        ("BM", "01", "laser malfunction"),
        ("GD0044072500", "ZZ", "status 'ZZ' is not documented"),
    ],
)
def test_every_status_says_what_it_means(command: str, status: str, meaning: str) -> None:
    assert meaning in status_meaning(command, status)
    with pytest.raises(
        DeviceStatusError, match=meaning.replace("(", r"\(").replace(")", r"\)")
    ) as err:
        raise_for_status(command, status)
    assert err.value.status == status and isinstance(err.value, HwioError)
