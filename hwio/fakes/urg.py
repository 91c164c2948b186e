"""A fake Hokuyo URG-04LX speaking SCIP 2.0 over a pty or ``socket://``.

It serves scans of a simulated rectangular room with the robot's 25 cm circle in it (the thesis's
laser ground truth, 3.4.3) and can inject faults: wrong check characters, truncated replies, error
statuses and a silent sensor.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hwio.fakes.base import FakeDevice
from hwio.scip import encode_block, encode_value, encode_values, with_check
from hwio.urg import URG_04LX


def _status(code: str) -> bytes:
    return with_check(code.encode("ascii")) + b"\n"


def _info_line(key: str, value: str) -> bytes:
    body = f"{key}:{value}".encode("ascii")
    return body + b";" + bytes(((sum(body) & 0x3F) + 0x30,)) + b"\n"


@dataclass
class URGFaults:
    """Faults a :class:`FakeURG` injects into its replies.

    Attributes
    ----------
    silent : bool
        Answer nothing.
    bad_check : bool
        Corrupt the check character of the last line of each reply.
    truncate : bool
        Cut each reply in half (the two final LFs are still sent, so the host sees a short reply).
    status : dict of str to str
        Answer the command with these two letters with this status, e.g. ``{"GD": "55"}``.
    """

    silent: bool = False
    bad_check: bool = False
    truncate: bool = False
    status: dict[str, str] = field(default_factory=dict)


def _ray_distances(
    origin: np.ndarray,
    angles: np.ndarray,
    walls: np.ndarray,
    circles: list[tuple[float, float, float]],
) -> np.ndarray:
    """Distance along each ray to the nearest wall segment or circle; inf where none is hit."""
    d = np.column_stack((np.cos(angles), np.sin(angles)))  # (n, 2)
    p, q = walls[:, :2], walls[:, 2:]  # (m, 2) segment ends
    e = q - p
    w = p - origin
    denom = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / denom
        u = (w[None, :, 0] * d[:, None, 1] - w[None, :, 1] * d[:, None, 0]) / denom
    hit = (np.abs(denom) > 1e-12) & (t > 1e-9) & (u >= 0) & (u <= 1)
    best = np.where(hit, t, np.inf).min(axis=1)
    for cx, cy, r in circles:
        oc = origin - (cx, cy)
        b = d @ oc
        disc = b * b - (oc @ oc - r * r)
        tc = -b - np.sqrt(np.where(disc >= 0, disc, np.nan))
        best = np.where((disc >= 0) & (tc > 0) & (tc < best), tc, best)
    return best


class FakeURG(FakeDevice):
    """A simulated URG-04LX in a rectangular room.

    Parameters
    ----------
    room_m : (float, float)
        Room width and height; walls along x = 0, x = width, y = 0, y = height.
    sensor_pose : (float, float, float)
        Sensor x, y (metres) and heading (radians) in the room.
    robot_xy : (float, float) or None
        Centre of the robot's 25 cm circle, or None for an empty room.
    robot_radius_m : float
        Radius of the robot's circle.
    noise_m : float
        Standard deviation of the range noise.
    seed : int, Generator or None
        Seed of the range noise.
    transport : {"pty", "socket"}
        See :class:`~hwio.fakes.base.FakeDevice`.
    scan_period_s : float
        Time between continuous scans (100 ms on the real sensor).
    walls_m : sequence of (x0, y0, x1, y1) or None
        The wall segments, metres, in place of the rectangle of ``room_m``: a room of any shape,
        with the sides of the boxes in it.

    Attributes
    ----------
    sensor_pose : (float, float, float)
        As the parameter; rebind it while the fake runs to move the sensor (a sensor on a robot).
    faults : URGFaults
        Faults to inject; change them while the fake runs.
    laser_on : bool
        Laser state.

    Examples
    --------
    >>> fake = FakeURG(robot_xy=(1.0, 1.0), noise_m=0.0)
    >>> r = fake.ranges_mm(np.array([384]))  # straight ahead, towards the robot
    >>> int(r[0])
    1289
    """

    def __init__(
        self,
        room_m: tuple[float, float] = (4.0, 4.0),
        sensor_pose: tuple[float, float, float] = (0.0, 0.0, math.pi / 4),
        robot_xy: tuple[float, float] | None = (1.5, 1.5),
        robot_radius_m: float = 0.125,
        noise_m: float = 0.01,
        seed: int | np.random.Generator | None = 0,
        transport: str = "pty",
        scan_period_s: float = 0.1,
        walls_m: Sequence[tuple[float, float, float, float]] | None = None,
    ) -> None:
        super().__init__(transport)
        w, h = room_m
        self.walls = np.array([[0, 0, w, 0], [w, 0, w, h], [w, h, 0, h], [0, h, 0, 0]], float)
        if walls_m is not None:
            self.walls = np.array(walls_m, float).reshape(-1, 4)
        self.sensor_pose = sensor_pose
        self.robot_xy = robot_xy
        self.robot_radius_m = robot_radius_m
        self.noise_m = noise_m
        self.rng = np.random.default_rng(seed)
        self.scan_period_s = scan_period_s
        self.faults = URGFaults()
        self.laser_on = False
        self.received: list[str] = []
        """Every command line received, in order."""
        self._rx = b""
        self._stream: dict | None = None
        self._t0 = time.monotonic()
        self.params = URG_04LX

    def ranges_mm(self, steps: np.ndarray) -> np.ndarray:
        """The codes the sensor sends for ``steps``: mm, 0 beyond DMAX, 19 below DMIN."""
        x, y, heading = self.sensor_pose
        angles = heading + self.params.angle(steps)
        circles = [] if self.robot_xy is None else [(*self.robot_xy, self.robot_radius_m)]
        dist = _ray_distances(np.array([x, y]), angles, self.walls, circles)
        if self.noise_m > 0:
            dist = dist + self.rng.normal(0.0, self.noise_m, dist.shape)
        mm = np.round(dist * 1000.0)
        return np.where(
            mm > self.params.dmax_mm, 0, np.where(mm < self.params.dmin_mm, 19, mm)
        ).astype(np.int64)

    def on_bytes(self, data: bytes) -> bytes:
        self._rx += data.replace(b"\r", b"\n")
        out = b""
        while b"\n" in self._rx:
            line, self._rx = self._rx.split(b"\n", 1)
            if line:
                out += self._answer(line.decode("ascii", "replace"))
        return out

    def on_idle(self) -> bytes:
        s = self._stream
        if s is None or time.monotonic() < s["due"] or self.faults.silent:
            return b""
        s["due"] += self.scan_period_s
        left = s["left"]
        if left == 1:
            self._stream = None
        s["left"] = max(left - 1, 0)
        echo = s["command"][:13] + f"{s['left']:02d}" + s["tag"]
        return self._fault(
            echo[:2], echo.encode() + b"\n" + _status("99") + self._scan_body(s["command"])
        )

    # --- replies ---------------------------------------------------------------------------------
    def _answer(self, line: str) -> bytes:
        self.received.append(line)
        if self.faults.silent:
            return b""
        command, _, tag = line.partition(";")
        status, body = self._execute(command)
        return self._fault(command[:2], line.encode() + b"\n" + _status(status) + body)

    def _execute(self, command: str) -> tuple[str, bytes]:
        name = command[:2]
        if name in self.faults.status:
            return self.faults.status[name], b"\n"
        if command == "SCIP2.0":
            return "00", b"\n"
        handler = {
            "VV": self._vv,
            "PP": self._pp,
            "II": self._ii,
            "BM": self._bm,
            "QT": self._qt,
            "RS": self._qt,
        }.get(command)
        if handler is not None:
            return handler()
        if name in ("GD", "GS") and len(command) == 12:
            return self._gd(command)
        if name in ("MD", "MS") and len(command) == 15:
            return self._md(command)
        if name == "SS" and len(command) == 8:
            return ("00" if command[2:].isdigit() else "01"), b"\n"
        return "0E", b"\n"

    def _vv(self) -> tuple[str, bytes]:
        rows = [
            ("VEND", "Hokuyo Automatic Co.,Ltd."),
            ("PROD", "SOKUIKI Sensor URG-04LX"),
            ("FIRM", "3.4.03(17/Dec./2012)"),
            ("PROT", "SCIP 2.0"),
            ("SERI", "H1234567"),
        ]
        return "00", b"".join(_info_line(k, v) for k, v in rows) + b"\n"

    def _pp(self) -> tuple[str, bytes]:
        p = self.params
        rows = [
            ("MODL", p.model),
            ("DMIN", p.dmin_mm),
            ("DMAX", p.dmax_mm),
            ("ARES", p.ares),
            ("AMIN", p.amin),
            ("AMAX", p.amax),
            ("AFRT", p.afrt),
            ("SCAN", p.scan_rpm),
        ]
        return "00", b"".join(_info_line(k, str(v)) for k, v in rows) + b"\n"

    def _ii(self) -> tuple[str, bytes]:
        rows = [
            ("MODL", "URG-04LX"),
            ("LASR", "ON" if self.laser_on else "OFF"),
            ("SCSP", "600[rpm]"),
            ("MESM", "Measuring"),
            ("SBPS", "19200[bps]"),
            ("TIME", self._time_chars().decode()),
            ("STAT", "Sensor works well."),
        ]
        return "00", b"".join(_info_line(k, v) for k, v in rows) + b"\n"

    def _bm(self) -> tuple[str, bytes]:
        was_on, self.laser_on = self.laser_on, True
        return ("02" if was_on else "00"), b"\n"

    def _qt(self) -> tuple[str, bytes]:
        self.laser_on = False
        self._stream = None
        return "00", b"\n"

    def _check_scan_args(self, command: str) -> str | None:
        for code, field_ in (("01", command[2:6]), ("02", command[6:10]), ("03", command[10:12])):
            if not field_.isdigit():
                return code
        start, end = int(command[2:6]), int(command[6:10])
        if end > self.params.amax:
            return "04"
        if end < start:
            return "05"
        return None

    def _gd(self, command: str) -> tuple[str, bytes]:
        error = self._check_scan_args(command)
        if error is not None:
            return error, b"\n"
        if not self.laser_on:
            return "10", b"\n"
        return "00", self._scan_body(command)

    def _md(self, command: str) -> tuple[str, bytes]:
        error = self._check_scan_args(command)
        if error is None and not command[12].isdigit():
            error = "06"
        if error is None and not command[13:15].isdigit():
            error = "07"
        if error is not None:
            return error, b"\n"
        self.laser_on = True
        count = int(command[13:15])
        self._stream = {
            "command": command,
            "tag": "",
            "left": count,
            "due": time.monotonic() + self.scan_period_s,
        }
        return "00", b"\n"

    def _scan_body(self, command: str) -> bytes:
        start, end, cluster = int(command[2:6]), int(command[6:10]), max(int(command[10:12]), 1)
        steps = np.arange(start, end + 1, cluster) + (cluster - 1) / 2.0
        chars = 3 if command[1] == "D" else 2
        codes = np.minimum(self.ranges_mm(steps), (1 << 6 * chars) - 1)
        stamp = with_check(self._time_chars()) + b"\n"
        return stamp + encode_block(encode_values(codes, chars)) + b"\n"

    def _time_chars(self) -> bytes:
        return encode_value(int((time.monotonic() - self._t0) * 1000) & 0xFFFFFF, 4)

    def _fault(self, name: str, reply: bytes) -> bytes:
        if self.faults.bad_check:
            i = len(reply) - 3  # the check character of the last line before the final LFs
            reply = reply[:i] + bytes((0x30 + (reply[i] - 0x30 + 1) % 64,)) + reply[i + 1 :]
        if self.faults.truncate:
            reply = reply[: len(reply) // 2].rstrip(b"\n") + b"\n\n"
        return reply
