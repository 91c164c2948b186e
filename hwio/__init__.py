"""Hardware I/O of the radscan robot.

Drivers that take a pyserial URL or an open port: :class:`MotorBoard` (the Arduino stepper and
odometry board, framed binary link of :mod:`hwio.framing`) and :class:`URG` (the Hokuyo URG-04LX
laser, SCIP 2.0 in :mod:`hwio.scip`). Fake devices that speak the same
protocols over a pty or ``socket://`` live in :mod:`hwio.fakes`. :class:`Robot` is the one interface
of the whole robot, real or simulated (:class:`SimRobot`).
"""

from hwio.errors import (
    ChecksumError,
    DeviceStatusError,
    DeviceTimeoutError,
    HwioError,
    ProtocolError,
)
from hwio.framing import FrameDecoder, crc16_ccitt_false, decode_frame, encode_frame
from hwio.motorboard import MotorBoard
from hwio.robot import AnchorRange, OdometryReading, Robot, UwbFix
from hwio.sim import SimRobot  # noqa: E402,F401 - the simulated robot, beside the drivers
from hwio.urg import URG, Scan, SensorParameters

__all__ = [
    "AnchorRange",
    "ChecksumError",
    "DeviceStatusError",
    "DeviceTimeoutError",
    "FrameDecoder",
    "HwioError",
    "MotorBoard",
    "OdometryReading",
    "ProtocolError",
    "Robot",
    "Scan",
    "SensorParameters",
    "SimRobot",
    "URG",
    "UwbFix",
    "crc16_ccitt_false",
    "decode_frame",
    "encode_frame",
]
