"""Hardware I/O (work in progress).

This package will hold the drivers for the Arduino motor board, the Pozyx UWB tag, the Hokuyo
URG-04LX laser (SCIP 2.0) and the UDP link to the ControlApp, one ``Robot`` interface, the simulated
robot, and fake devices that stand in for the hardware in tests.
"""

from hwio.sim import SimRobot  # noqa: E402,F401 - the simulated robot, beside the drivers
