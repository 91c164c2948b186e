"""Validated request bodies of the web API (pydantic): what the page may send, and nothing else.

The scenario follows the scenario file of ``radscan scan`` (:mod:`radscan.scenario`), with two
limits for input that comes over the network: a page can neither name files on the server (no
``room.map``; a ROS map comes from the server's own ``--scenario``) nor ask for an unbounded room.
The grid may be given as the thesis ControlApp does, ``dx_m`` and ``dy_m`` (they become the
scenario's ``cell_dx_m`` and ``cell_dy_m``; they may differ). ``waypoints`` holds points clicked on
the page (thesis Figure 3.2 B), in metres; :func:`radscan.web.server.build_app` turns them into
the cells to survey.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

Cell = tuple[Annotated[int, Field(ge=0, le=999)], Annotated[int, Field(ge=0, le=999)]]
Metres = Annotated[float, Field(ge=-1000, le=1000)]
Point = tuple[Metres, Metres]


#: The page's names of the grid spacing (the ControlApp's Dx, Dy) as the scenario spells them.
_SCENARIO_NAMES = {"dx_m": "cell_dx_m", "dy_m": "cell_dy_m"}


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class RoomIn(_Strict):
    """The room: its size and the grid spacing (``cell_m``, or ``dx_m`` and ``dy_m``), in metres."""

    width_m: float = Field(gt=0, le=100)
    height_m: float = Field(gt=0, le=100)
    cell_m: float | None = Field(default=None, ge=0.05, le=10)
    dx_m: float | None = Field(default=None, ge=0.05, le=10)
    dy_m: float | None = Field(default=None, ge=0.05, le=10)
    blocked: list[Cell] = Field(default_factory=list, max_length=10_000)
    hidden: list[Cell] = Field(default_factory=list, max_length=10_000)
    start: Cell | None = None
    goal: Cell | None = None

    @model_validator(mode="after")
    def _one_spacing(self) -> RoomIn:
        if self.dx_m is None and self.dy_m is None:
            if self.cell_m is None:
                raise ValueError("room.cell_m (or room.dx_m and room.dy_m) is required")
            return self
        if self.cell_m is not None or self.dx_m is None or self.dy_m is None:
            raise ValueError("room: give either cell_m or both dx_m and dy_m")
        return self


class DetectorIn(_Strict):
    """The GM counter (see ``radmap.Detector``)."""

    cps_per_usv_h: float = Field(gt=0, le=1e6)
    dead_time_s: float = Field(ge=0, le=0.01)
    background_usv_h: float = Field(ge=0, le=1e3)
    height_m: float = Field(ge=0, le=5)


class SourceIn(_Strict):
    """A point source on the floor (simulation truth): position in m, strength in uSv/h at 1 m."""

    x: float = Field(ge=-1000, le=1000)
    y: float = Field(ge=-1000, le=1000)
    strength: float = Field(ge=0, le=1e4)


class ScenarioIn(_Strict):
    """``POST /api/mission/start``: a scenario, or ``{}`` for the server's default one."""

    name: str | None = Field(default=None, max_length=200)
    room: RoomIn | None = None
    detector: DetectorIn | None = None
    sources: list[SourceIn] | None = Field(default=None, max_length=100)
    trigger: float | None = Field(default=None, gt=0, le=1e4)
    isotope: str | None = Field(default=None, max_length=50)
    speed_mps: float | None = Field(default=None, gt=0, le=1.0)
    interval_s: float | None = Field(default=None, ge=0.1, le=60)
    second_pass: bool | None = None
    surveyor: str | None = Field(default=None, max_length=200)
    waypoints: list[Point] | None = Field(default=None, min_length=2, max_length=2000)

    def to_scenario(self, default: dict[str, Any]) -> dict[str, Any]:
        """The scenario dict for the mission: the fields given here over ``default``'s."""
        given = self.model_dump(exclude_none=True)
        if "room" in given:
            given["room"] = {_SCENARIO_NAMES.get(k, k): _lists(v)
                             for k, v in given["room"].items()}
        if "waypoints" in given:
            given["waypoints"] = _lists(given["waypoints"])
        return {**default, **given}


def _lists(value: Any) -> Any:
    """Tuples (how pydantic returns cells and points) as JSON-style lists."""
    if isinstance(value, list | tuple):
        return [_lists(v) for v in value]
    return value
