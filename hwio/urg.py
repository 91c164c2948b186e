"""Driver of the Hokuyo URG-04LX laser range finder over SCIP 2.0 (pure pyserial).

The driver switches the sensor to SCIP 2.0, reads its parameters (PP) for the step geometry, takes
single scans (GD/GS) and continuous scans (MD/MS), and turns every error status into a
:class:`~hwio.errors.DeviceStatusError` that says what it means. Check characters are verified on
every line. The thesis uses the URG-04LX as the ground truth of the localisation tests (3.4.3).

Example
-------
>>> from hwio.fakes import FakeURG
>>> with FakeURG() as fake, URG(fake.url) as urg:
...     urg.laser_on()
...     scan = urg.scan()
>>> scan.ranges_m.shape
(682,)
"""

from __future__ import annotations

import functools
import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from hwio.errors import ConfigError, DeviceTimeoutError, HwioError, ProtocolError
from hwio.scip import (
    decode_block,
    decode_value,
    decode_values,
    line_is_valid,
    raise_for_status,
    split_reply,
)
from hwio.serialport import SerialLike, open_port

log = logging.getLogger(__name__)

BIT_RATES = (19200, 38400, 115200, 250000, 500000, 750000)
"""Bit rates SS accepts."""
ENCODINGS = {"D": 3, "S": 2}
"""Scan encodings: 'D' three characters (18 bits), 'S' two characters (12 bits, at most 4095 mm)."""


@dataclass(frozen=True)
class SensorParameters:
    """The PP record: model, range limits (mm) and step geometry."""

    model: str
    dmin_mm: int
    dmax_mm: int
    ares: int
    amin: int
    amax: int
    afrt: int
    scan_rpm: int

    def angle(self, step: np.ndarray | float) -> np.ndarray:
        """Beam angle in radians of ``step``: ``(step - AFRT) * 2 pi / ARES``, 0 straight ahead."""
        return (np.asarray(step, dtype=float) - self.afrt) * (2.0 * math.pi / self.ares)

    def sector(self, half_angle_rad: float) -> tuple[int, int]:
        """The first and last step of the sector ``-half_angle_rad..+half_angle_rad`` around
        straight ahead (AFRT), widened to whole steps and clipped to AMIN..AMAX: the ``start`` and
        ``end`` of :meth:`URG.scan`.

        Raises
        ------
        ConfigError
            When ``half_angle_rad`` is not in (0, pi].

        Examples
        --------
        >>> URG_04LX.sector(math.radians(60))
        (213, 555)
        >>> URG_04LX.sector(math.pi)  # more than the sensor sees: its whole field
        (44, 725)
        """
        if not 0.0 < half_angle_rad <= math.pi:  # also refuses NaN
            raise ConfigError(f"half_angle_rad must be in (0, pi], got {half_angle_rad!r}")
        half = math.ceil(half_angle_rad * self.ares / (2.0 * math.pi) - 1e-9)
        return max(self.amin, self.afrt - half), min(self.amax, self.afrt + half)


URG_04LX = SensorParameters(
    "URG-04LX(Hokuyo Automatic Co.,Ltd.)", 20, 5600, 1024, 44, 725, 384, 600
)
"""The PP values of an URG-04LX (HARDWARE.md)."""


@dataclass(frozen=True)
class VersionInfo:
    """The VV record."""

    vendor: str
    product: str
    firmware: str
    protocol: str
    serial: str


@dataclass(frozen=True)
class SensorState:
    """The II record."""

    model: str
    laser: str
    scan_speed: str
    measure_mode: str
    bit_rate: str
    time: int
    status: str


@dataclass(frozen=True)
class Scan:
    """One scan.

    Attributes
    ----------
    timestamp_ms : int
        The sensor's 24-bit millisecond clock at the scan (wraps after about 4.66 h).
    steps : ndarray of int
        First step of each value's cluster.
    angles_rad : ndarray of float
        Angle of each value's beam (the cluster's centre), 0 straight ahead, counter-clockwise.
    ranges_m : ndarray of float
        Distances in metres; NaN where the sensor sent an error code (below DMIN).
    codes : ndarray of int
        The raw values as sent (millimetres or error codes).
    """

    timestamp_ms: int
    steps: np.ndarray = field(repr=False)
    angles_rad: np.ndarray = field(repr=False)
    ranges_m: np.ndarray = field(repr=False)
    codes: np.ndarray = field(repr=False)

    def points(self) -> np.ndarray:
        """Valid returns as an (n, 2) array of x, y in metres in the sensor frame."""
        ok = ~np.isnan(self.ranges_m)
        r, a = self.ranges_m[ok], self.angles_rad[ok]
        return np.column_stack((r * np.cos(a), r * np.sin(a)))


def forward_clearance(scan: Scan, half_width_m: float, reach_m: float) -> float:
    """Distance ahead to the nearest return in the corridor a body ``2 * half_width_m`` wide sweeps
    driving straight on, in metres.

    The sensor is taken to sit at the robot centre facing its heading. A valid return at ``x, y``
    in the sensor frame counts when ``x > 0`` and ``|y| <= half_width_m``; the result is the
    smallest such ``x`` (the distance along the heading, which the mission compares with the step
    to the next cell, not the beam's range), or ``math.inf`` when no counted return has
    ``x <= reach_m``. Error codes (NaN ranges) and non-finite ranges are ignored: they are no
    obstacle the sensor saw.

    Only the beams of ``scan`` are looked at: a corridor point at ``x`` needs a beam at least
    ``atan(half_width_m / x)`` off the heading, so a scan of +-60 degrees covers the corridor from
    ``x = half_width_m / tan(60 deg)`` on (9 cm for a 16 cm half width, inside the robot's body).

    Raises
    ------
    ConfigError
        When ``half_width_m`` is negative or ``reach_m`` is not > 0 (NaN included).

    Examples
    --------
    >>> angles = np.radians([-30.0, 0.0, 30.0])
    >>> scan = Scan(0, np.arange(3), angles, np.array([0.4, 2.0, np.nan]),
    ...             np.array([400, 2000, 0]))
    >>> round(forward_clearance(scan, half_width_m=0.25, reach_m=5.0), 4)  # -30 deg: y = -0.2
    0.3464
    >>> forward_clearance(scan, half_width_m=0.1, reach_m=5.0)  # only the beam straight ahead
    2.0
    >>> forward_clearance(scan, half_width_m=0.1, reach_m=1.5)
    inf
    """
    if not half_width_m >= 0.0:
        raise ConfigError(f"half_width_m must be >= 0, got {half_width_m!r}")
    if not reach_m > 0.0:
        raise ConfigError(f"reach_m must be > 0, got {reach_m!r}")
    with np.errstate(invalid="ignore"):  # inf * sin(0) in points() is NaN, dropped below
        pts = scan.points()
    x, y = pts[:, 0], pts[:, 1]
    inside = np.isfinite(x) & np.isfinite(y) & (x > 0.0) & (np.abs(y) <= half_width_m)
    inside &= x <= reach_m
    return float(x[inside].min()) if inside.any() else math.inf


def decode_scan(
    lines: list[bytes],
    params: SensorParameters,
    start: int,
    cluster: int,
    chars: int,
    expected: int | None = None,
) -> Scan:
    """Decode the time-stamp line and data lines of a GD/GS/MD/MS reply (after the status line).

    Raises
    ------
    ChecksumError, ProtocolError
        On a bad check character, a malformed line or a value count that does not match the request.
    """
    if not lines or len(lines[0]) != 5 or not line_is_valid(lines[0]):
        raise ProtocolError(
            f"time-stamp line must be 4 chars and a valid check char, got {lines[:1]}"
        )
    timestamp = decode_value(lines[0][:4])
    payload = decode_block(b"\n".join(lines[1:]) + b"\n" if len(lines) > 1 else b"")
    codes = decode_values(payload, chars)
    if expected is not None and codes.size != expected:
        raise ProtocolError(f"scan holds {codes.size} values, the request asked for {expected}")
    steps, angles = _geometry(params, start, cluster, codes.size)
    ranges = codes / 1000.0
    ranges[codes < params.dmin_mm] = np.nan
    return Scan(timestamp, steps, angles, ranges, codes)


@functools.lru_cache(maxsize=64)
def _geometry(
    params: SensorParameters, start: int, cluster: int, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """Steps and beam angles of a scan; the same for every scan of a stream, so computed once."""
    steps = start + cluster * np.arange(n)
    angles = params.angle(steps + (cluster - 1) / 2.0)
    steps.flags.writeable = False  # shared between scans
    angles.flags.writeable = False
    return steps, angles


class ScanStream:
    """The scans of a continuous MD/MS request, one per ``next()``; :meth:`close` stops the sensor.

    Examples
    --------
    >>> from hwio.fakes import FakeURG
    >>> with FakeURG() as fake, URG(fake.url) as urg, urg.scans() as stream:
    ...     first, second = next(stream), next(stream)
    >>> second.timestamp_ms > first.timestamp_ms
    True
    """

    def __init__(self, urg: URG, command: str, layout: tuple[int, int, int], count: int) -> None:
        self._urg = urg
        self._command = command
        self._start, self._cluster, self._chars = layout
        start, end = int(command[2:6]), int(command[6:10])
        self._expected = -(-(end - start + 1) // self._cluster)
        self._left = count if count else None
        self.closed = False

    def __iter__(self) -> ScanStream:
        return self

    def __next__(self) -> Scan:
        if self.closed:
            raise StopIteration
        status, lines = split_reply(self._urg._read_reply(), self._command)
        raise_for_status(self._command, status, ok=("99",))
        scan = decode_scan(
            lines, self._urg.params, self._start, self._cluster, self._chars, self._expected
        )
        if self._left is not None:
            self._left -= 1
            self.closed = self._left == 0  # the sensor stops by itself after the last one
        return scan

    def close(self) -> None:
        """Stop scanning (QT) unless the stream has ended; safe to call twice."""
        if not self.closed:
            self.closed = True
            self._urg._stop_stream()

    def __enter__(self) -> ScanStream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class URG:
    """A Hokuyo URG-04LX on a serial port (or ``socket://`` URL), speaking SCIP 2.0.

    Parameters
    ----------
    port : str or serial-like
        A pyserial URL or an already-open port.
    baudrate : int
        Serial rate; ignored over USB.
    timeout_s : float
        How long to wait for a whole reply before :class:`DeviceTimeoutError`.
    """

    def __init__(
        self, port: str | SerialLike, *, baudrate: int = 19200, timeout_s: float = 1.0
    ) -> None:
        if timeout_s <= 0:
            raise ConfigError(f"timeout_s must be > 0, got {timeout_s}")
        self._port = open_port(port, baudrate=baudrate, timeout=0.01)
        self._timeout_s = timeout_s
        self._buf = bytearray()
        self._port.write(b"SCIP2.0\n")
        self._drain(0.1)  # the reply of a sensor already in SCIP 2.0 is not documented: ignore it
        try:
            self.params = self.parameters()
            """The sensor's PP record, read on connection."""
        except HwioError:
            if isinstance(port, str):  # we opened it, so we close it
                self._port.close()
            raise

    # --- information -----------------------------------------------------------------------------
    def parameters(self) -> SensorParameters:
        """Read PP: model, range limits and step geometry."""
        d = self._info("PP")
        return SensorParameters(
            d["MODL"],
            *(int(d[k]) for k in ("DMIN", "DMAX", "ARES", "AMIN", "AMAX", "AFRT", "SCAN")),
        )

    def version(self) -> VersionInfo:
        """Read VV: vendor, product, firmware, protocol and serial number."""
        d = self._info("VV")
        return VersionInfo(d["VEND"], d["PROD"], d["FIRM"], d["PROT"], d["SERI"])

    def state(self) -> SensorState:
        """Read II: model, laser state, speeds, the sensor's time and its status."""
        d = self._info("II")
        return SensorState(
            d["MODL"],
            d["LASR"],
            d["SCSP"],
            d["MESM"],
            d["SBPS"],
            decode_value(d["TIME"].encode("ascii")),
            d["STAT"],
        )

    # --- control ---------------------------------------------------------------------------------
    def laser_on(self) -> None:
        """BM: switch the laser on (no error when it is already on)."""
        self._simple("BM", ok=("00", "02"))

    def laser_off(self) -> None:
        """QT: switch the laser off (and stop continuous scanning)."""
        self._simple("QT")

    def reset(self) -> None:
        """RS: reset the sensor's settings and switch the laser off."""
        self._simple("RS")

    def set_bit_rate(self, bps: int) -> None:
        """SS: change the serial bit rate (RS-232 models; USB ignores it). Reopen the port at the
        new rate afterwards."""
        if bps not in BIT_RATES:
            raise ConfigError(f"bps must be one of {BIT_RATES}, got {bps}")
        self._simple(f"SS{bps:06d}", ok=("00", "03"))  # 03: already at that rate

    # --- scans -----------------------------------------------------------------------------------
    def scan(
        self,
        start: int | None = None,
        end: int | None = None,
        cluster: int = 1,
        encoding: str = "D",
    ) -> Scan:
        """Take one scan (GD, or GS with ``encoding="S"``) of steps ``start..end``.

        The laser must be on (:meth:`laser_on`); ``start`` and ``end`` default to AMIN and AMAX.

        Raises
        ------
        DeviceStatusError
            With the meaning of the status, e.g. status 10 when the laser is off.
        """
        start, end, chars = self._check_range(start, end, cluster, encoding)
        command = f"G{encoding}{start:04d}{end:04d}{cluster:02d}"
        status, lines = split_reply(self._ask(command), command)
        raise_for_status(command, status)
        return decode_scan(
            lines, self.params, start, cluster, chars, -(-(end - start + 1) // cluster)
        )

    def scans(
        self,
        start: int | None = None,
        end: int | None = None,
        cluster: int = 1,
        encoding: str = "D",
        interval: int = 0,
        count: int = 0,
    ) -> ScanStream:
        """Continuous scanning (MD/MS): an iterator of scans as they arrive.

        ``count=0`` scans until stopped: use the stream in a ``with`` block (or call its
        ``close()``), which sends QT and reads the sensor quiet. ``interval`` skips that many scans
        between two sent ones.

        Raises
        ------
        DeviceStatusError
            On an error status in the first reply or in any scan.
        """
        start, end, chars = self._check_range(start, end, cluster, encoding)
        if not 0 <= interval <= 9:
            raise ConfigError(f"interval must be in 0..9, got {interval}")
        if not 0 <= count <= 99:
            raise ConfigError(f"count must be in 0..99 (0 = until stopped), got {count}")
        command = f"M{encoding}{start:04d}{end:04d}{cluster:02d}{interval}{count:02d}"
        status, _ = split_reply(self._ask(command), command)
        raise_for_status(command, status)
        return ScanStream(self, command, (start, cluster, chars), count)

    def close(self) -> None:
        """Close the port."""
        self._port.close()

    def __enter__(self) -> URG:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- internals -------------------------------------------------------------------------------
    def _stop_stream(self) -> None:
        self._port.write(b"QT\n")
        self._await(b"QT\n")  # a scan may still arrive before the QT echo

    def _check_range(
        self, start: int | None, end: int | None, cluster: int, encoding: str
    ) -> tuple[int, int, int]:
        p = self.params
        start = p.amin if start is None else start
        end = p.amax if end is None else end
        if encoding not in ENCODINGS:
            raise ConfigError(f"encoding must be one of {sorted(ENCODINGS)}, got {encoding!r}")
        if not p.amin <= start <= end <= p.amax:
            raise ConfigError(
                f"steps must satisfy {p.amin} <= start <= end <= {p.amax}, got {start}..{end}"
            )
        if not 1 <= cluster <= 99:
            raise ConfigError(f"cluster must be in 1..99, got {cluster}")
        return start, end, ENCODINGS[encoding]

    def _info(self, command: str) -> dict[str, str]:
        status, lines = split_reply(self._ask(command), command)
        raise_for_status(command, status)
        out = {}
        for line in lines:
            if not line_is_valid(line):
                raise ProtocolError(f"check character wrong on {command} line {line!r}")
            key, sep, value = line[:-1].decode("ascii", "replace").partition(":")
            if not sep:
                raise ProtocolError(f"{command} line {line!r} is not KEY:value")
            out[key] = value.removesuffix(";")
        return out

    def _simple(self, command: str, ok: tuple[str, ...] = ("00",)) -> None:
        status, _ = split_reply(self._ask(command), command)
        raise_for_status(command, status, ok)

    def _ask(self, command: str) -> bytes:
        self._buf.clear()
        self._port.write(command.encode("ascii") + b"\n")
        return self._await(command.encode("ascii") + b"\n")

    def _await(self, echo: bytes) -> bytes:
        """The reply that starts with ``echo``, within one timeout from now in all: replies to
        other commands (the SCIP2.0 switch, scans before QT) are skipped, but a stream of them
        must not hold the call open (each used to restart the deadline)."""
        deadline = time.monotonic() + self._timeout_s
        while True:
            reply = self._read_reply(deadline)
            if reply.startswith(echo):
                return reply
            log.debug("skipping a reply to another command: %r", reply[:20])

    def _read_reply(self, deadline: float | None = None) -> bytes:
        if deadline is None:
            deadline = time.monotonic() + self._timeout_s
        while True:
            end = self._buf.find(b"\n\n")
            if end >= 0:
                reply = bytes(self._buf[: end + 2])
                del self._buf[: end + 2]
                return reply
            if time.monotonic() > deadline:
                got = bytes(self._buf[:40])
                raise DeviceTimeoutError(
                    f"URG sent no whole reply within {self._timeout_s} s (got {got!r})"
                )
            self._buf += self._port.read(self._port.in_waiting or 1)

    def _drain(self, quiet_s: float) -> None:
        deadline = time.monotonic() + quiet_s
        while time.monotonic() < deadline:
            self._port.read(self._port.in_waiting or 1)
        self._buf.clear()
