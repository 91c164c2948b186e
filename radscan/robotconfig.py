"""The real robot's configuration: one TOML file that names its ports, anchors and tube.

Sections (DESIGN.md, "The real robot"): ``[robot]`` (name, geometry, ``simulated``: simulated
hardware behind real ports, as ``radscan hil`` writes, default false), ``[board]`` (port),
``[uwb]`` (port, anchors: id, x, y, z), ``[detector]`` (model, serial, cps_per_usv_h,
dead_time_s, calibrated = date, reference), ``[range]`` (optional forward sensor: kind, port),
``[link]`` (key_file), ``[web]`` (tls_cert, tls_key). Every field is checked and unknown keys
are refused, with one line that names the file and the field. Relative paths are taken from the
file's folder. The documented example ships as ``radscan/data/robot.example.toml``.

A survey's instrument record needs the tube's model, serial number and calibration date
(10 CFR 35.2070); 10 CFR 35.61 asks for a calibration at least every 12 months, which
:meth:`RobotConfig.calibration_problem` checks.

Examples
--------
>>> config = load_robot_config(EXAMPLE)
>>> config.name, config.board_port, len(config.anchors), config.detector.model
('radscan-1', '/dev/ttyACM0', 4, 'SBM-20')
>>> config.calibration_problem(datetime.date(2026, 12, 22))
>>> config.calibration_problem(datetime.date(2027, 9, 1))
'detector.calibrated 2026-06-15 is 443 days old (at most 365: 10 CFR 35.61)'
"""

from __future__ import annotations

import datetime
import math
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import tomllib

import radmap
from hwio.robot import THESIS_STEPS_PER_REV, THESIS_TRACK_WIDTH_M, THESIS_WHEEL_DIAMETER_M
from radscan.errors import RobotConfigError
from radscan.fields import Fields

EXAMPLE = Path(str(resources.files("radscan") / "data" / "robot.example.toml"))
"""The documented example configuration (the thesis robot, Table 5.11's anchors)."""

#: Longest a calibration holds, days (10 CFR 35.61: at least every 12 months).
CALIBRATION_VALID_DAYS = 365
RANGE_KINDS = ("none", "urg")
_SECTIONS = {"robot", "board", "uwb", "detector", "range", "link", "web"}
_DETECTOR = {"model", "serial", "cps_per_usv_h", "dead_time_s", "calibrated", "reference",
             "background_usv_h", "height_m"}


@dataclass(frozen=True)
class AnchorConfig:
    """A Pozyx anchor: its network id and position, metres."""

    id: int
    x: float
    y: float
    z: float


@dataclass(frozen=True)
class TubeConfig:
    """The Geiger-Muller tube and its calibration (None: never calibrated)."""

    model: str
    serial: str
    cps_per_usv_h: float
    dead_time_s: float
    calibrated: datetime.date | None
    reference: str
    background_usv_h: float
    height_m: float

    def detector(self) -> radmap.Detector:
        """The tube as radmap's counter model."""
        return radmap.Detector(cps_per_usv_h=self.cps_per_usv_h, dead_time_s=self.dead_time_s,
                               background_usv_h=self.background_usv_h, height_m=self.height_m)

    def record(self) -> dict[str, Any]:
        """The instrument record a survey keeps."""
        return {"model": self.model, "serial": self.serial,
                "calibrated": None if self.calibrated is None else self.calibrated.isoformat(),
                "reference": self.reference, "cps_per_usv_h": self.cps_per_usv_h,
                "dead_time_s": self.dead_time_s}


@dataclass(frozen=True)
class RobotConfig:
    """A robot configuration file, checked (see the module's summary)."""

    path: Path
    name: str
    track_width_m: float
    wheel_diameter_m: float
    steps_per_rev: int
    board_port: str
    uwb_port: str | None
    anchors: tuple[AnchorConfig, ...]
    detector: TubeConfig
    range_kind: str
    range_port: str | None
    link_key_file: Path | None
    tls_cert: Path | None
    tls_key: Path | None
    simulated: bool = False
    """The devices are simulated hardware (``radscan hil``): its surveys are SIMULATED."""

    def calibration_problem(self, today: datetime.date) -> str | None:
        """Why the tube's calibration does not hold on ``today`` (None when it does)."""
        calibrated = self.detector.calibrated
        if calibrated is None:
            return "detector.calibrated is missing: the tube was never calibrated"
        age = (today - calibrated).days
        if age < 0:
            return f"detector.calibrated {calibrated} lies in the future"
        if age > CALIBRATION_VALID_DAYS:
            return (f"detector.calibrated {calibrated} is {age} days old (at most "
                    f"{CALIBRATION_VALID_DAYS}: 10 CFR 35.61)")
        return None


def load_robot_config(path: str | Path) -> RobotConfig:
    """Read and check the robot configuration at ``path``.

    Raises
    ------
    RobotConfigError
        One line naming the file and the field, for a missing or unreadable file, bad TOML, an
        unknown key or a field that breaks its rule.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise RobotConfigError(f"{path}: cannot read the robot configuration "
                               f"({exc.strerror or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise RobotConfigError(f"{path}: not valid TOML ({exc})") from None
    f = Fields(lambda message: RobotConfigError(f"{path}: {message}"))
    f.known(data, _SECTIONS, "the file")
    for needed in ("board", "detector"):
        if needed not in data:
            raise f.error(f"[{needed}] is missing")
    robot, board = _section(f, data, "robot"), _section(f, data, "board")
    uwb, rng = _section(f, data, "uwb"), _section(f, data, "range")
    link, web = _section(f, data, "link"), _section(f, data, "web")
    f.known(robot, {"name", "track_width_m", "wheel_diameter_m", "steps_per_rev", "simulated"},
            "[robot]")
    f.known(board, {"port"}, "[board]")
    f.known(uwb, {"port", "anchors"}, "[uwb]")
    f.known(rng, {"kind", "port"}, "[range]")
    f.known(link, {"key_file"}, "[link]")
    f.known(web, {"tls_cert", "tls_key"}, "[web]")
    kind = f.choice(rng.get("kind", "none"), "range.kind", RANGE_KINDS)
    if kind != "none" and "port" not in rng:
        raise f.error(f"range.port is missing (range.kind is {kind!r})")
    tls = [_file(f, path, web, key, "web") for key in ("tls_cert", "tls_key")]
    if (tls[0] is None) != (tls[1] is None):
        raise f.error("web.tls_cert and web.tls_key go together: give both or neither")
    return RobotConfig(
        path=path, name=f.text(robot.get("name", "radscan"), "robot.name"),
        track_width_m=f.number(robot.get("track_width_m", THESIS_TRACK_WIDTH_M),
                               "robot.track_width_m", positive=True),
        wheel_diameter_m=f.number(robot.get("wheel_diameter_m", THESIS_WHEEL_DIAMETER_M),
                                  "robot.wheel_diameter_m", positive=True),
        steps_per_rev=_integer(f, robot.get("steps_per_rev", THESIS_STEPS_PER_REV),
                               "robot.steps_per_rev"),
        board_port=_port(f, board, "board"),
        uwb_port=_port(f, uwb, "uwb") if "port" in uwb else None,
        anchors=_anchors(f, uwb.get("anchors", [])),
        detector=_tube(f, _section(f, data, "detector")),
        range_kind=kind, range_port=_port(f, rng, "range") if kind != "none" else None,
        link_key_file=_file(f, path, link, "key_file", "link"),
        tls_cert=tls[0], tls_key=tls[1],
        simulated=f.flag(robot.get("simulated", False), "robot.simulated"))


def _section(f: Fields, data: dict[str, Any], name: str) -> dict[str, Any]:
    return f.mapping(data.get(name, {}), f"[{name}]")


def _integer(f: Fields, value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise f.error(f"{name} must be a positive integer, got {value!r}")
    return value


def _port(f: Fields, section: dict[str, Any], name: str) -> str:
    if "port" not in section:
        raise f.error(f"{name}.port is missing")
    port = f.text(section["port"], f"{name}.port")
    if not port.strip():
        raise f.error(f"{name}.port is empty")
    return port


def _file(f: Fields, path: Path, section: dict[str, Any], key: str, name: str) -> Path | None:
    if key not in section:
        return None
    given = Path(f.text(section[key], f"{name}.{key}"))
    return given if given.is_absolute() else path.parent / given


def _anchors(f: Fields, value: Any) -> tuple[AnchorConfig, ...]:
    anchors = []
    for k, item in enumerate(f.sequence(value, "uwb.anchors")):
        where = f"uwb.anchors[{k}]"
        item = f.mapping(item, where)
        f.known(item, {"id", "x", "y", "z"}, where)
        for key in ("id", "x", "y"):
            if key not in item:
                raise f.error(f"{where}.{key} is missing")
        anchor_id = item["id"]
        if isinstance(anchor_id, bool) or not isinstance(anchor_id, int) or not (
                0 < anchor_id <= 0xFFFF):
            raise f.error(f"{where}.id must be a 16-bit network id (e.g. 0x6817), "
                          f"got {anchor_id!r}")
        anchors.append(AnchorConfig(anchor_id, *(f.number(item.get(key, 0.0), f"{where}.{key}",
                                                           signed=True) for key in "xyz")))
    ids = [a.id for a in anchors]
    if len(set(ids)) != len(ids):
        raise f.error(f"uwb.anchors has the same id twice: {[hex(i) for i in ids]}")
    return tuple(anchors)


def _tube(f: Fields, tube: dict[str, Any]) -> TubeConfig:
    f.known(tube, _DETECTOR, "[detector]")
    model = f.text(tube.get("model", ""), "detector.model")
    preset = radmap.PRESETS.get(model, radmap.Detector())
    if "cps_per_usv_h" not in tube and model not in radmap.PRESETS:
        raise f.error(f"detector.cps_per_usv_h is missing and detector.model {model!r} is not "
                      f"one of the presets {sorted(radmap.PRESETS)}")
    calibrated = tube.get("calibrated")
    if calibrated is not None and (isinstance(calibrated, datetime.datetime)
                                   or not isinstance(calibrated, datetime.date)):
        raise f.error(f"detector.calibrated must be a date (calibrated = 2026-06-15), got "
                      f"{calibrated!r}")
    return TubeConfig(
        model=model, serial=f.text(tube.get("serial", ""), "detector.serial"),
        cps_per_usv_h=f.number(tube.get("cps_per_usv_h", preset.cps_per_usv_h),
                               "detector.cps_per_usv_h", positive=True),
        dead_time_s=f.number(tube.get("dead_time_s", preset.dead_time_s), "detector.dead_time_s"),
        calibrated=calibrated, reference=f.text(tube.get("reference", ""), "detector.reference"),
        background_usv_h=f.number(tube.get("background_usv_h", preset.background_usv_h),
                                  "detector.background_usv_h"),
        height_m=f.number(tube.get("height_m", preset.height_m), "detector.height_m",
                          positive=True))


def write_calibration(config: RobotConfig, cps_per_usv_h: float, on: datetime.date,
                      reference: str) -> RobotConfig:
    """Write a new sensitivity, calibration date and reference into the configuration's
    ``[detector]`` table, keeping every other line and comment; returns the file read again.

    Examples
    --------
    >>> import shutil, tempfile
    >>> path = Path(tempfile.mkdtemp()) / "robot.toml"
    >>> _ = shutil.copy(EXAMPLE, path)
    >>> new = write_calibration(load_robot_config(path), 3.1, datetime.date(2026, 12, 22),
    ...                         "Cs-137 check source, 10.0 uSv/h")
    >>> new.detector.cps_per_usv_h, str(new.detector.calibrated)
    (3.1, '2026-12-22')
    """
    if not (math.isfinite(cps_per_usv_h) and cps_per_usv_h > 0):
        raise RobotConfigError(f"{config.path}: a sensitivity must be positive, got "
                               f"{cps_per_usv_h!r}")
    lines = config.path.read_text().splitlines()
    values = {"cps_per_usv_h": repr(round(cps_per_usv_h, 4)), "calibrated": on.isoformat(),
              "reference": _toml_string(reference)}
    start = next(i for i, line in enumerate(lines) if re.match(r"\s*\[detector\]", line))
    end = next((i for i in range(start + 1, len(lines)) if lines[i].lstrip().startswith("[")),
               len(lines))
    for i in range(start + 1, end):
        # key = value   # comment: the value replaced, the comment kept
        line = re.match(r"(\s*([A-Za-z_]+)\s*=\s*)(\"[^\"]*\"|[^#]*?)(\s*#.*)?$", lines[i])
        if line and line.group(2) in values:
            lines[i] = line.group(1) + values.pop(line.group(2)) + (line.group(4) or "")
    lines[end:end] = [f"{key} = {value}" for key, value in values.items()]
    config.path.write_text("\n".join(lines) + "\n")
    return load_robot_config(config.path)


def _toml_string(text: str) -> str:
    """``text`` as a one-line TOML basic string."""
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    return '"' + " ".join(escaped.splitlines()) + '"'

