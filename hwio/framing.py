"""Binary framing of the motor-board serial link: COBS, length, sequence number, CRC-16.

A frame on the wire is ``COBS(raw) + b"\\x00"`` where ``raw`` is::

    len:u8  seq:u8  type:u8  payload[len]  crc:u16 little-endian

and ``crc`` is CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF, no reflection, no final
XOR; check value 0x29B1 for ``b"123456789"``) over ``len, seq, type, payload``. COBS removes every
zero byte from the frame, so 0x00 only ever marks a frame's end and a receiver that lost bytes on a
noisy cable resynchronises at the next zero (HARDWARE.md, "Arduino motor board link"). The firmware
implements the same bytes in ``firmware/radscan_motor/link.cpp``; both sides are checked against the
shared vectors in ``firmware/host/vectors.txt``.

Example
-------
>>> frame = encode_frame(seq=7, msg_type=0x01, payload=b"\\x10\\x00\\xf0\\xff")
>>> FrameDecoder().feed(frame)[0].payload
b'\\x10\\x00\\xf0\\xff'
"""

from __future__ import annotations

import binascii
from dataclasses import dataclass

from hwio.errors import ChecksumError, ProtocolError

MAX_PAYLOAD = 32
"""Largest payload in bytes; keeps the firmware's buffers small (the Uno has 2 KiB of RAM)."""
HEADER_SIZE = 3
CRC_SIZE = 2
MAX_RAW = HEADER_SIZE + MAX_PAYLOAD + CRC_SIZE
MAX_ENCODED = MAX_RAW + 1  # COBS adds one byte per 254; frames never reach 254 bytes


def crc16_ccitt_false(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE of ``data``: the standard library's ``binascii.crc_hqx`` (the same
    polynomial 0x1021, unreflected; CCITT-FALSE starts it at 0xFFFF), 10-50x faster than a Python
    table loop on 7-260 byte frames. ``crc`` continues a running CRC.

    Examples
    --------
    >>> hex(crc16_ccitt_false(b"123456789"))
    '0x29b1'
    >>> crc16_ccitt_false(b"6789", crc16_ccitt_false(b"12345")) == crc16_ccitt_false(b"123456789")
    True
    """
    return binascii.crc_hqx(data, crc)


def cobs_encode(data: bytes) -> bytes:
    """Consistent Overhead Byte Stuffing: ``data`` without any zero byte, one byte longer per 254.

    Examples
    --------
    >>> cobs_encode(b"\\x11\\x00\\x22").hex()
    '02110222'
    """
    out = bytearray()
    for block in data.split(b"\x00"):
        # a block longer than 254 bytes is cut into 254-byte runs that carry no implied zero
        while len(block) >= 254:
            out.append(255)
            out += block[:254]
            block = block[254:]
        out.append(len(block) + 1)
        out += block
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Invert :func:`cobs_encode`; raise :class:`ProtocolError` on a malformed block.

    Examples
    --------
    >>> cobs_decode(bytes.fromhex("02110222"))
    b'\\x11\\x00"'
    """
    zero = data.find(b"\x00")
    if zero >= 0:
        raise ProtocolError(f"COBS data must not contain 0x00, found one at byte {zero}")
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        end = i + code
        if end > n:
            raise ProtocolError(
                f"COBS block at byte {i} claims {code - 1} bytes, only {n - i - 1} left"
            )
        out += data[i + 1 : end]
        if code != 255 and end < n:
            out.append(0)
        i = end
    return bytes(out)


@dataclass(frozen=True)
class Frame:
    """One decoded frame: sequence number, message type and payload bytes."""

    seq: int
    msg_type: int
    payload: bytes


def encode_frame(seq: int, msg_type: int, payload: bytes = b"") -> bytes:
    """The wire bytes of one frame, delimiter included.

    Raises
    ------
    ProtocolError
        When ``seq`` or ``msg_type`` is not a byte or the payload exceeds :data:`MAX_PAYLOAD`.

    Examples
    --------
    >>> encode_frame(7, 0x01, bytes.fromhex("1000f0ff")).hex()
    '050407011005f0ff8e4400'
    """
    for name, value in (("seq", seq), ("msg_type", msg_type)):
        if not 0 <= value <= 255:
            raise ProtocolError(f"{name} must be in 0..255, got {value}")
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError(f"payload must be at most {MAX_PAYLOAD} bytes, got {len(payload)}")
    raw = bytes((len(payload), seq, msg_type)) + payload
    return cobs_encode(raw + crc16_ccitt_false(raw).to_bytes(2, "little")) + b"\x00"


def decode_frame(encoded: bytes) -> Frame:
    """Decode one COBS-encoded frame without its 0x00 delimiter.

    Raises
    ------
    ProtocolError
        When the frame is too short or long or its length byte disagrees with its size.
    ChecksumError
        When the CRC does not match.

    Examples
    --------
    >>> decode_frame(bytes.fromhex("050407011005f0ff8e44"))
    Frame(seq=7, msg_type=1, payload=b'\\x10\\x00\\xf0\\xff')
    """
    if len(encoded) > MAX_ENCODED:
        raise ProtocolError(
            f"frame must be at most {MAX_ENCODED} encoded bytes, got {len(encoded)}"
        )
    raw = cobs_decode(encoded)
    if len(raw) < HEADER_SIZE + CRC_SIZE:
        raise ProtocolError(f"frame must be at least 5 bytes after COBS, got {len(raw)}")
    if raw[0] != len(raw) - HEADER_SIZE - CRC_SIZE:
        raise ProtocolError(
            f"frame length byte says {raw[0]} payload bytes, frame holds {len(raw) - 5}"
        )
    body, crc = raw[:-CRC_SIZE], int.from_bytes(raw[-CRC_SIZE:], "little")
    expected = crc16_ccitt_false(body)
    if crc != expected:
        raise ChecksumError(f"frame CRC is 0x{crc:04x}, its bytes give 0x{expected:04x}")
    return Frame(seq=raw[1], msg_type=raw[2], payload=bytes(raw[3:-CRC_SIZE]))


class FrameDecoder:
    """Incremental decoder of a byte stream: bad frames are counted and skipped.

    Bytes accumulate until a 0x00; an over-long run is dropped up to the next 0x00, so garbage on
    the line costs at most the frame it hit and the one after it.

    Attributes
    ----------
    errors : int
        Frames dropped so far (bad COBS, length, CRC or overflow).
    last_error : HwioError or None
        Why the last frame was dropped.

    Examples
    --------
    >>> dec = FrameDecoder()
    >>> [f.seq for f in dec.feed(b"\\xff\\x13\\x00" + encode_frame(1, 2) + encode_frame(2, 2))]
    [1, 2]
    >>> dec.errors
    1
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._overflow = False
        self.errors = 0
        self.last_error: ProtocolError | None = None

    def feed(self, data: bytes) -> list[Frame]:
        """Consume ``data``; return the frames it completed, in order."""
        frames = []
        *complete, rest = bytes(data).split(b"\x00")
        for chunk in complete:
            self._buf += chunk
            frame = self._finish()
            if frame is not None:
                frames.append(frame)
        self._buf += rest
        if len(self._buf) > MAX_ENCODED:
            self._buf.clear()
            self._overflow = True
        return frames

    def _finish(self) -> Frame | None:
        encoded, overflow = bytes(self._buf), self._overflow
        self._buf.clear()
        self._overflow = False
        if not encoded and not overflow:
            return None  # back-to-back delimiters are idle fill, not an error
        try:
            if overflow or len(encoded) > MAX_ENCODED:
                raise ProtocolError(f"frame longer than {MAX_ENCODED} bytes dropped")
            return decode_frame(encoded)
        except ProtocolError as err:
            self.errors += 1
            self.last_error = err
            return None
