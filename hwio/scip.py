"""SCIP 2.0, the protocol of the Hokuyo URG-04LX: check characters, the 6-bit character encoding,
data blocks, reply framing and the meaning of every status code (HARDWARE.md, "Hokuyo URG-04LX").

Decoding is vectorised with numpy: a whole data block is checked and decoded without a Python loop
over lines or values.

Examples
--------
>>> check_char(b"00")
80
>>> encode_value(5432, 3)
b'1Dh'
>>> decode_values(b"0CB1Dh00C", 3).tolist()
[1234, 5432, 19]
"""

from __future__ import annotations

import numpy as np

from hwio.errors import ChecksumError, DeviceStatusError, ProtocolError

LINE_PAYLOAD = 64
"""Payload characters per data line; the last line of a block is shorter."""

INVALID_COMMAND = {
    "0A": "invalid command (0A)",
    "0B": "invalid command (0B)",
    "0C": "parameters missing",
    "0D": "undefined command",
    "0E": "undefined command",
    "0F": "parameters missing",
    "0G": "tag longer than 16 characters",
    "0H": "tag holds invalid characters",
    "0I": "sensor is in firmware-update mode",
}
_SCAN = {
    "01": "start step is not numeric",
    "02": "end step is not numeric",
    "03": "cluster count is not numeric",
    "04": "end step is out of range",
    "05": "end step is smaller than start step",
    "10": "laser is off: switch it on with BM (laser_on) first",
}
_CONTINUOUS = {
    **{k: v for k, v in _SCAN.items() if k != "10"},
    "06": "scan interval is not numeric",
    "07": "number of scans is not numeric",
    "98": "scanning resumed after a hardware fault",
}
STATUS_MEANINGS: dict[str, dict[str, str]] = {
    "GD": _SCAN,
    "GS": _SCAN,
    "MD": _CONTINUOUS,
    "MS": _CONTINUOUS,
    "BM": {"01": "laser malfunction, cannot switch it on", "02": "laser is already on"},
    "SS": {
        "01": "bit rate is not numeric",
        "02": "bit rate is not supported",
        "03": "bit rate is already set",
    },
    "TM": {"01": "control code is not 0, 1 or 2", "02": "time-stamp mode already entered or left"},
}


def status_meaning(command: str, status: str) -> str:
    """What ``status`` means in reply to ``command`` (its two letters).

    Examples
    --------
    >>> status_meaning("GD", "10")
    'laser is off: switch it on with BM (laser_on) first'
    >>> status_meaning("MD", "55")
    'hardware fault (code 55)'
    """
    meaning = STATUS_MEANINGS.get(command[:2], {}).get(status) or INVALID_COMMAND.get(status)
    if meaning is not None:
        return meaning
    if status.isdigit():
        code = int(status)
        if command[:2] in ("MD", "MS") and 21 <= code <= 49:
            return f"continuous scanning stopped by a fault (code {code})"
        if 50 <= code <= 98:
            return f"hardware fault (code {code})"
    return f"status {status!r} is not documented"


def check_char(line: bytes) -> int:
    """The SCIP check character of ``line``: the 6-bit sum of its bytes plus 0x30."""
    return (sum(line) & 0x3F) + 0x30


def line_is_valid(line: bytes) -> bool:
    """True when the last byte of ``line`` is its check character (``line_is_valid(b"00P")``).

    ``KEY:value;X`` lines are accepted with the sum taken either up to the ``;`` (the documented
    form) or over the whole line before the check character (what some firmware sends).
    """
    if len(line) < 1:
        return False
    body, check = line[:-1], line[-1]
    if check == check_char(body):
        return True
    return body.endswith(b";") and check == check_char(body[:-1])


def with_check(line: bytes) -> bytes:
    """``line`` followed by its check character: ``with_check(b"99") == b"99b"``."""
    return line + bytes((check_char(line),))


def encode_value(value: int, chars: int) -> bytes:
    """Encode ``value`` in ``chars`` characters of 6 bits each, most significant first.

    Raises
    ------
    ProtocolError
        When ``value`` is negative or needs more than ``6 * chars`` bits.
    """
    if not 0 <= value < 1 << (6 * chars):
        raise ProtocolError(
            f"value must be in 0..{(1 << 6 * chars) - 1} for {chars} chars, got {value}"
        )
    return bytes(((value >> (6 * (chars - 1 - k))) & 0x3F) + 0x30 for k in range(chars))


def encode_values(values: np.ndarray, chars: int) -> bytes:
    """Vectorised :func:`encode_value` of an integer array.

    Examples
    --------
    >>> encode_values(np.array([1234, 5432]), 3)
    b'0CB1Dh'
    """
    v = np.asarray(values, dtype=np.int64)
    if v.size and (v.min() < 0 or v.max() >= 1 << (6 * chars)):
        raise ProtocolError(f"values must be in 0..{(1 << 6 * chars) - 1} for {chars} chars")
    shifts = 6 * np.arange(chars - 1, -1, -1)
    return (((v[:, None] >> shifts) & 0x3F) + 0x30).astype(np.uint8).tobytes()


def decode_value(text: bytes) -> int:
    """Decode one value (a time stamp, a single field) without numpy.

    Raises
    ------
    ProtocolError
        When a character is outside 0x30-0x6F.
    """
    value = 0
    for c in text:
        if not 0x30 <= c <= 0x6F:
            raise ProtocolError(f"character {chr(c)!r} is outside the SCIP range 0x30-0x6F")
        value = (value << 6) | (c - 0x30)
    return value


def decode_values(data: bytes | np.ndarray, chars: int) -> np.ndarray:
    """Decode a run of ``chars``-character values into an int64 array.

    Raises
    ------
    ProtocolError
        When the length is not a multiple of ``chars`` or a character is outside 0x30-0x6F.
    """
    a = np.frombuffer(data, dtype=np.uint8) if isinstance(data, bytes) else data
    if a.size % chars:
        raise ProtocolError(f"data of {a.size} chars is not a whole number of {chars}-char values")
    digits = (a - np.uint8(0x30)).reshape(-1, chars)  # uint8: characters below 0x30 wrap to > 0x3F
    if digits.size and digits.max() > 0x3F:
        raise ProtocolError("data holds a character outside the SCIP range 0x30-0x6F")
    out = digits[:, 0].astype(np.int64)
    for k in range(1, chars):
        out <<= 6
        out |= digits[:, k]
    return out


def encode_block(payload: bytes) -> bytes:
    """Split ``payload`` into data lines of 64 characters, each with its check character and LF.

    Examples
    --------
    >>> encode_block(b"0CB1Dh00C")
    b'0CB1Dh00Ce\\n'
    """
    lines = [payload[i : i + LINE_PAYLOAD] for i in range(0, len(payload), LINE_PAYLOAD)]
    return b"".join(with_check(line) + b"\n" for line in lines)


def decode_block(block: bytes) -> np.ndarray:
    """Verify and join the data lines of ``block`` (each ``payload check LF``) into one uint8 array.

    Raises
    ------
    ChecksumError
        Naming the first line whose check character is wrong.
    ProtocolError
        When the block does not end in LF or holds an empty line.

    Examples
    --------
    >>> decode_block(b"0CB1Dh00Ce\\n").tobytes()
    b'0CB1Dh00C'
    """
    if not block:
        return np.frombuffer(block, dtype=np.uint8)
    if not block.endswith(b"\n"):
        raise ProtocolError("data block must end in LF")
    width = LINE_PAYLOAD + 2
    full, rest = divmod(len(block), width)
    if block[width - 1 :: width] == b"\n" * full and block.count(b"\n") == full + (rest > 0):
        return _decode_fixed(block, full, rest)
    return _decode_any(block)


def _decode_fixed(block: bytes, full: int, rest: int) -> np.ndarray:
    """The usual layout: ``full`` lines of 64 characters, then a shorter one of ``rest`` bytes."""
    a = np.frombuffer(block, dtype=np.uint8)
    body = a[: full * (LINE_PAYLOAD + 2)].reshape(full, LINE_PAYLOAD + 2)
    bad = np.flatnonzero(
        (body[:, :LINE_PAYLOAD].sum(axis=1) & 0x3F) + 0x30 != body[:, LINE_PAYLOAD]
    )
    if bad.size:
        raise ChecksumError(
            f"check character wrong on data line {int(bad[0]) + 1} of {full + (rest > 0)}"
        )
    if rest == 0:
        return body[:, :LINE_PAYLOAD].ravel()
    last = block[-rest:-1]
    if len(last) < 2:
        raise ProtocolError("data block holds a line without payload and check character")
    if last[-1] != check_char(last[:-1]):
        raise ChecksumError(f"check character wrong on data line {full + 1} of {full + 1}")
    return np.concatenate((body[:, :LINE_PAYLOAD].ravel(), a[-rest:-2]))


def _decode_any(block: bytes) -> np.ndarray:
    """Any line lengths: find the LFs, check each line's sum with one ``reduceat``."""
    a = np.frombuffer(block, dtype=np.uint8)
    ends = np.flatnonzero(a == 0x0A)
    starts = np.empty_like(ends)
    starts[0] = 0
    starts[1:] = ends[:-1] + 1
    if (ends - starts).min() < 2:
        raise ProtocolError("data block holds a line without payload and check character")
    checks = a[ends - 1]
    # each line's sum holds its payload, its check character and its LF (0x0A)
    sums = np.add.reduceat(a, starts, dtype=np.int64) - checks - 0x0A
    bad = np.flatnonzero((sums & 0x3F) + 0x30 != checks)
    if bad.size:
        raise ChecksumError(f"check character wrong on data line {int(bad[0]) + 1} of {ends.size}")
    keep = np.ones(a.size, dtype=bool)
    keep[ends] = False
    keep[ends - 1] = False
    return a[keep]


def split_reply(reply: bytes, command: str) -> tuple[str, list[bytes]]:
    """Check the echo and status of one reply; return the status and the lines after it.

    ``reply`` is one whole reply up to and including its final two LFs. The status line's check
    character is verified; lines after it are returned without their LF (and unverified).

    Raises
    ------
    ProtocolError
        When the echo does not match ``command`` or the reply is malformed.
    ChecksumError
        When the status line's check character is wrong.

    Examples
    --------
    >>> split_reply(b"BM\\n00P\\n\\n", "BM")
    ('00', [])
    """
    if not reply.endswith(b"\n\n"):
        raise ProtocolError(f"reply to {command!r} must end in two LFs")
    lines = reply[:-2].split(b"\n")
    if len(lines) < 2:
        raise ProtocolError(f"reply to {command!r} has no status line")
    echo = lines[0].decode("ascii", "replace")
    if not _echo_matches(echo, command):
        raise ProtocolError(f"reply echo {echo!r} does not match command {command!r}")
    status_line = lines[1]
    if len(status_line) != 3:
        raise ProtocolError(f"status line of {command!r} must be 3 chars, got {status_line!r}")
    if not line_is_valid(status_line):
        raise ChecksumError(f"check character wrong on status line {status_line!r} of {command!r}")
    return status_line[:2].decode("ascii", "replace"), lines[2:]


def _echo_matches(echo: str, command: str) -> bool:
    if echo == command:
        return True
    # a continuous scan's echo carries the number of scans left in place of the requested count
    return command[:2] in ("MD", "MS") and echo[:13] == command[:13] and len(echo) == len(command)


def raise_for_status(command: str, status: str, ok: tuple[str, ...] = ("00",)) -> None:
    """Raise :class:`DeviceStatusError` with the documented meaning unless ``status`` is ok.

    Examples
    --------
    >>> raise_for_status("GD0044072500", "10")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    hwio.errors.DeviceStatusError: 'GD0044072500' failed with status '10': laser is off: ...
    """
    if status not in ok:
        raise DeviceStatusError(command, status, status_meaning(command, status))
