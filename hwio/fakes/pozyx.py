"""A fake Pozyx UWB tag speaking pypozyx's serial register protocol over a pty.

Wire format (HARDWARE.md, "Pozyx UWB"): ASCII lines ending in CR, lower-case hex, registers
little-endian. ``R,<addr>,<n>`` reads n bytes (reply ``D,<hex>``), ``W,<addr>,<hex>`` writes (no
reply), ``F,<addr>,<params hex>,<n+1>`` calls a function (reply ``D,`` + status byte + n bytes).
Replies end in CR LF, as pypozyx strips two characters. The fake implements the registers and
functions that anchor set-up, ranging and positioning use; the real pypozyx runs against it.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import numpy as np

from hwio.errors import ConfigError
from hwio.fakes.base import FakeDevice, monotonic_ms

WHO_AM_I, FIRMWARE_VERSION, HARDWARE_VERSION, ERROR_CODE, INTERRUPT_STATUS = (
    0x00,
    0x01,
    0x02,
    0x04,
    0x05,
)
POSITIONING_ALGORITHM, POSITION_X, POSITION_Z = 0x16, 0x30, 0x38
DO_RANGING, DO_POSITIONING, CLEAR_DEVICES, ADD_DEVICE, GET_DEVICE_RANGE_INFO = (
    0xB5,
    0xB6,
    0xC3,
    0xC4,
    0xC7,
)
INT_ERR, INT_POS, INT_FUNC = 0x01, 0x02, 0x10
ERROR_NOT_ENOUGH_ANCHORS, ERROR_ANCHOR_NOT_FOUND, ERROR_FUNC_PARAM = 0x0A, 0x0E, 0x0D
DIMENSION_2_5D = 1


class FakePozyx(FakeDevice):
    """A Pozyx tag at ``position_m`` (metres) that ranges to the anchors it is told about.

    Parameters
    ----------
    position_m : (float, float, float)
        True tag position.
    noise_m : float
        Standard deviation of range noise, and of position noise (per axis) unless ``cov_m2``.
    seed : int, Generator or None
        Seed of the noise.
    firmware : int
        Firmware version reported; 0x11 or lower keeps pypozyx on its plain positioning path.
    bias_m : (float, float)
        Mean error of a position fix, x and y (the thesis's eq. 3.8-3.9: (-0.074, -0.013)).
    cov_m2 : 2x2 nested sequence or None
        Covariance of a fix's noise (eq. 3.10's R), instead of the isotropic ``noise_m``.

    Attributes
    ----------
    position_m : (float, float, float)
        The true tag position; rebind it while the fake runs to move the tag.
    anchors : dict of int to (float, float, float)
        Anchor positions in metres, as added through ADD_DEVICE.
    silent : bool
        Fault: answer nothing.
    fail_ranging : bool
        Fault: ranging raises the error interrupt with error 0x11 (ranging error).
    out_of_sight : set of int
        Fault: anchors the tag cannot reach (ranging to them fails with error 0x11, and they do
        not count towards a fix).

    Examples
    --------
    >>> fake = FakePozyx(position_m=(1.0, 2.0, 0.0))
    >>> fake.on_bytes(b"R,00,1\\r")
    b'D,43\\r\\n'
    """

    def __init__(
        self,
        position_m: tuple[float, float, float] = (2.0, 2.0, 0.0),
        noise_m: float = 0.0,
        seed: int | np.random.Generator | None = 0,
        firmware: int = 0x11,
        bias_m: tuple[float, float] = (0.0, 0.0),
        cov_m2: Sequence[Sequence[float]] | None = None,
    ) -> None:
        super().__init__("pty")
        self.position_m = position_m
        self.noise_m = noise_m
        self.bias_m = bias_m
        self._chol: np.ndarray | None = None
        if cov_m2 is not None:
            cov = np.asarray(cov_m2, dtype=float)
            if cov.shape != (2, 2) or not np.allclose(cov, cov.T) or min(
                    np.linalg.eigvalsh(cov)) <= 0:
                raise ConfigError(f"cov_m2 must be a symmetric positive definite 2x2 matrix, "
                                  f"got {cov.tolist()}")
            self._chol = np.linalg.cholesky(cov)
        self.rng = np.random.default_rng(seed)
        self.regs = bytearray(256)
        self.regs[WHO_AM_I], self.regs[FIRMWARE_VERSION], self.regs[HARDWARE_VERSION] = (
            0x43,
            firmware,
            0x23,
        )
        self.anchors: dict[int, tuple[float, float, float]] = {}
        self.silent = False
        self.fail_ranging = False
        self.out_of_sight: set[int] = set()
        self._ranges: dict[int, tuple[int, int, int]] = {}
        self._rx = b""

    def on_bytes(self, data: bytes) -> bytes:
        self._rx += data
        out = b""
        while b"\r" in self._rx:
            line, self._rx = self._rx.split(b"\r", 1)
            reply = self._line(line.decode("ascii", "replace").strip())
            if reply is not None and not self.silent:
                out += f"D,{reply}\r\n".encode()
        return out

    def _line(self, line: str) -> str | None:
        kind, *args = line.split(",")
        if kind == "R" and len(args) == 2:
            addr, n = int(args[0], 16), int(args[1])
            value = bytes(self.regs[addr : addr + n])
            if addr <= INTERRUPT_STATUS < addr + n:
                self.regs[INTERRUPT_STATUS] = 0  # reading the interrupt status clears it
            return value.hex()
        if kind == "W" and len(args) == 2:
            addr, value = int(args[0], 16), bytes.fromhex(args[1])
            self.regs[addr : addr + len(value)] = value
            return None
        if kind == "F" and len(args) == 3:
            addr, params, n = int(args[0], 16), bytes.fromhex(args[1]), int(args[2])
            status, data = self._function(addr, params)
            return (bytes((status,)) + data.ljust(n - 1, b"\0")[: n - 1]).hex()
        return ""  # not understood: an empty data line, which pypozyx reads as a failure

    def _function(self, addr: int, params: bytes) -> tuple[int, bytes]:
        if addr == CLEAR_DEVICES:
            self.anchors.clear()
            return 1, b""
        if addr == ADD_DEVICE and len(params) == 15:
            anchor_id, _flag, x, y, z = struct.unpack("<HBiii", params)
            self.anchors[anchor_id] = (x / 1000, y / 1000, z / 1000)
            return 1, b""
        if addr == DO_RANGING and len(params) == 2:
            self._do_ranging(struct.unpack("<H", params)[0])
            return 1, b""
        if addr == GET_DEVICE_RANGE_INFO and len(params) == 2:
            info = self._ranges.get(struct.unpack("<H", params)[0])
            return (0, b"") if info is None else (1, struct.pack("<IIh", *info))
        if addr == DO_POSITIONING:
            self._do_positioning()
            return 1, b""
        self.regs[ERROR_CODE] = ERROR_FUNC_PARAM
        return 0, b""

    def _interrupt(self, flags: int, error: int = 0) -> None:
        self.regs[INTERRUPT_STATUS] |= flags
        if error:
            self.regs[INTERRUPT_STATUS] |= INT_ERR
            self.regs[ERROR_CODE] = error

    def _do_ranging(self, anchor_id: int) -> None:
        if self.fail_ranging or anchor_id in self.out_of_sight:
            self._interrupt(INT_FUNC, error=0x11)
            return
        if anchor_id not in self.anchors:
            self._interrupt(INT_FUNC, error=ERROR_ANCHOR_NOT_FOUND)
            return
        true = math.dist(self.position_m, self.anchors[anchor_id])
        mm = max(0, round((true + self.rng.normal(0, self.noise_m)) * 1000))
        rss = -79 - int(20 * math.log10(max(true, 0.1)))
        self._ranges[anchor_id] = (monotonic_ms() & 0xFFFFFFFF, mm, rss)
        self._interrupt(INT_FUNC)

    def _do_positioning(self) -> None:
        if len(set(self.anchors) - self.out_of_sight) < 3:
            self._interrupt(INT_POS, error=ERROR_NOT_ENOUGH_ANCHORS)
            return
        if self._chol is None:
            noise = self.rng.normal(0, self.noise_m, 2)
        else:
            noise = self._chol @ self.rng.standard_normal(2)
        x, y = np.asarray(self.position_m[:2]) + noise + self.bias_m
        dimension = self.regs[POSITIONING_ALGORITHM] >> 4
        if dimension == DIMENSION_2_5D:  # the height the host wrote at POSITION_Z
            z_mm = struct.unpack_from("<i", self.regs, POSITION_Z)[0]
        else:
            z_mm = 0
        self.regs[POSITION_X : POSITION_X + 12] = struct.pack(
            "<iii", round(x * 1000), round(y * 1000), z_mm
        )
        self._interrupt(INT_POS)
