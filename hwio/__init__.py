"""Hardware I/O of the radscan robot.

Drivers take a pyserial URL or an already-open port:

- :class:`MotorBoard`: the Arduino stepper/odometry board, framed binary link (:mod:`hwio.framing`);
- :class:`URG`: the Hokuyo URG-04LX laser, SCIP 2.0 (:mod:`hwio.scip`);
- :class:`Pozyx`: the UWB tag over pypozyx (anchors of thesis Table 5.11), in metres;
- :class:`RobotLink` / :class:`AppLink`: the two ends of the UDP link robot <-> ControlApp.

Fake devices speaking the same protocols over a pty or ``socket://`` live in :mod:`hwio.fakes`.
:class:`Robot` is the one interface of the whole robot: :class:`HardwareRobot` (motor board and
Pozyx) and the simulated :class:`SimRobot` implement it; :meth:`Robot.read_geiger` gives the GM
counter's cumulative counts where there is one.
"""

from hwio.errors import (
    AuthenticationError,
    ChecksumError,
    ConfigError,
    ConfigTypeError,
    DeviceStatusError,
    DeviceTimeoutError,
    HwioError,
    LinkError,
    MissingDependencyError,
    ProtocolError,
)
from hwio.framing import FrameDecoder, crc16_ccitt_false, decode_frame, encode_frame
from hwio.hardware import HardwareRobot
from hwio.motorboard import MotorBoard
from hwio.pozyx import THESIS_ANCHORS, Anchor, Pozyx, PozyxError
from hwio.robot import AnchorRange, GeigerReading, OdometryReading, Robot, UwbFix
from hwio.sim import SimRobot  # noqa: E402,F401 - the simulated robot, beside the drivers
from hwio.udp import AppLink, RobotLink, RobotState, WheelCommand
from hwio.urg import URG, Scan, ScanStream, SensorParameters, forward_clearance

__all__ = [
    "AuthenticationError",
    "ConfigError",
    "ConfigTypeError",
    "LinkError",
    "MissingDependencyError",
    "THESIS_ANCHORS",
    "Anchor",
    "AppLink",
    "AnchorRange",
    "ChecksumError",
    "DeviceStatusError",
    "DeviceTimeoutError",
    "FrameDecoder",
    "GeigerReading",
    "HardwareRobot",
    "HwioError",
    "MotorBoard",
    "OdometryReading",
    "Pozyx",
    "PozyxError",
    "ProtocolError",
    "Robot",
    "RobotLink",
    "RobotState",
    "Scan",
    "ScanStream",
    "SensorParameters",
    "SimRobot",
    "URG",
    "UwbFix",
    "WheelCommand",
    "crc16_ccitt_false",
    "decode_frame",
    "encode_frame",
    "forward_clearance",
]
