"""Scenario loading: the shipped default, files of each format, and bad input naming its field."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import covplan
import radscan
from radscan import ScenarioError, load_scenario
from radscan.scenario import shipped_scenarios


def test_default_is_the_thesis_room_with_an_f18_spill() -> None:
    s = load_scenario()
    assert s.room.grid.shape == (5, 5)
    assert s.room.grid.to_world([(0, 0)]).tolist() == [[0.67, 0.67]]
    assert s.isotope == "F-18"
    assert [(src.x, src.y, src.strength) for src in s.sources] == [(2.95, 1.15, 0.3)]
    assert s.room.bounds == (0.0, 4.0, 0.0, 4.0)
    assert "thesis-room" in shipped_scenarios()


def test_json_toml_and_yaml_give_the_same_scenario(tmp_path: Path, tiny: dict[str, Any]) -> None:
    tiny["room"]["blocked"] = [[1, 1]]
    (tmp_path / "s.json").write_text(json.dumps(tiny))
    (tmp_path / "s.toml").write_text(
        'name = "tiny room"\ntrigger = 0.15\nspeed_mps = 0.2\n'
        "[room]\nwidth_m = 2.0\nheight_m = 2.0\ncell_m = 0.5\nblocked = [[1, 1]]\n")
    (tmp_path / "s.yaml").write_text(
        "name: tiny room\ntrigger: 0.15\nspeed_mps: 0.2\n"
        "room: {width_m: 2.0, height_m: 2.0, cell_m: 0.5, blocked: [[1, 1]]}\n")
    grids = [load_scenario(tmp_path / f"s.{ext}").room.grid for ext in ("json", "toml", "yaml")]
    assert grids[0] == grids[1] == grids[2]
    assert not grids[0].free[1, 1] and grids[0].n_free == 8


def test_start_and_goal_default_to_the_first_and_last_free_cell(tiny: dict[str, Any]) -> None:
    tiny["room"]["blocked"] = [[0, 0], [2, 2]]
    room = load_scenario(tiny).room
    assert (room.start, room.goal) == ((0, 1), (2, 1))


def test_ros_map_room(tmp_path: Path) -> None:
    from importlib import resources

    ward = Path(str(resources.files("covplan") / "data/maps/ward.yaml"))
    s = load_scenario({"room": {"map": str(ward), "cell_m": 0.5, "robot_radius_m": 0.2},
                       "trigger": 0.1})
    assert s.room.grid.shape == (18, 22)
    xmin, xmax, ymin, ymax = s.room.bounds
    assert (xmin, ymin) == (-0.5, -0.5) and xmax == pytest.approx(10.5)


def test_rectangle_takes_the_bounds_the_verdict_speaks_for(tiny: dict[str, Any]) -> None:
    tiny["room"] = {"width_m": 4.0, "height_m": 3.0, "cell_m": 0.5, "bounds": [0.3, 3.7, 0.3, 2.7]}
    room = load_scenario(tiny).room
    assert room.bounds == (0.3, 3.7, 0.3, 2.7)
    assert room.grid == covplan.Grid.from_room(4.0, 3.0, 0.5, 0.5)  # the route is the room's
    tiny["room"]["bounds"] = [0.3, 4.2, 0.3, 2.7]
    with pytest.raises(ScenarioError, match=r"room.bounds must lie inside the 4 x 3 m room"):
        load_scenario(tiny)
    tiny["room"]["bounds"] = [0.3, 0.2, 0.3, 2.7]
    with pytest.raises(ScenarioError, match=r"room.bounds must be \[xmin, xmax, ymin, ymax\]"):
        load_scenario(tiny)


def test_rectangle_with_dx_and_dy_lays_cells_that_are_not_square(tiny: dict[str, Any]) -> None:
    # the thesis ControlApp's grid (Dx, Dy), covplan.Grid.from_room(width, height, dx, dy)
    tiny["room"] = {"width_m": 3.0, "height_m": 2.0, "cell_dx_m": 0.5, "cell_dy_m": 0.4}
    room = load_scenario(tiny).room
    assert room.grid == covplan.Grid.from_room(3.0, 2.0, 0.5, 0.4)
    assert room.grid.shape == (4, 5) and (room.grid.dx, room.grid.dy) == (0.5, 0.4)
    assert room.bounds == (0.0, 3.0, 0.0, 2.0)
    np.testing.assert_allclose(room.grid.to_world([room.goal]), [[2.5, 1.6]])
    # the same spacing both ways is the same room as cell_m
    tiny["room"] = {"width_m": 3.0, "height_m": 2.0, "cell_dx_m": 0.5, "cell_dy_m": 0.5}
    square = load_scenario(tiny).room
    tiny["room"] = {"width_m": 3.0, "height_m": 2.0, "cell_m": 0.5}
    assert square == load_scenario(tiny).room


def _rect(**spacing: Any) -> dict[str, Any]:
    return {"room": {"width_m": 4, "height_m": 3, **spacing}, "trigger": 0.1}


BAD_SPACING = [
    (_rect(), "room must have a field 'cell_m' (or 'cell_dx_m' and 'cell_dy_m'"),
    (_rect(cell_dx_m=0.5), "room.cell_dx_m needs room.cell_dy_m too"),
    (_rect(cell_dy_m=0.5), "room.cell_dy_m needs room.cell_dx_m too"),
    (_rect(cell_m=0.5, cell_dx_m=0.5, cell_dy_m=0.5), "room.cell_m excludes room.cell_dx_m"),
    (_rect(cell_m=0.5, cell_dy_m=0.5), "room.cell_m excludes room.cell_dy_m"),
    (_rect(cell_dx_m=0, cell_dy_m=0.5), "room.cell_dx_m must be a positive number, got 0"),
    (_rect(cell_dx_m=0.5, cell_dy_m="wide"),
     "room.cell_dy_m must be a positive number, got 'wide'"),
    (_rect(cell_dx_m=4, cell_dy_m=0.5),
     "room.cell_dx_m must be less than the room's width (4 m) to hold a waypoint, got 4"),
    (_rect(cell_dx_m=0.5, cell_dy_m=3.5),
     "room.cell_dy_m must be less than the room's height (3 m) to hold a waypoint, got 3.5"),
    ({"room": {"map": "ward.yaml", "cell_dx_m": 0.5, "cell_dy_m": 0.4}, "trigger": 0.1},
     "room has unknown field(s) cell_dx_m, cell_dy_m"),
]


BAD = BAD_SPACING + [
    ({"trigger": 0.1}, "scenario must have a field 'room'"),
    ({"room": {"width_m": 4, "height_m": 4, "cell_m": 0.5}}, "field 'trigger'"),
    ({"room": {"height_m": 4, "cell_m": 0.5}, "trigger": 0.1}, "room must have a field 'width_m'"),
    ({"room": {"width_m": -4, "height_m": 4, "cell_m": 0.5}, "trigger": 0.1},
     "room.width_m must be a positive number, got -4"),
    ({"room": {"width_m": 4, "height_m": 4, "cell_m": 0}, "trigger": 0.1},
     "room.cell_m must be a positive number, got 0"),
    ({"room": {"width_m": 4, "height_m": 4, "cell_m": 5}, "trigger": 0.1},
     "room.cell_m must be less than the room's smaller side (4 m) to hold a waypoint, got 5"),
    ({"room": {"width_m": 4, "height_m": 4, "cell_m": 0.5, "start": [3, 3], "blocked": [[3, 3]]},
      "trigger": 0.1}, "room.start [3, 3] is a blocked cell"),
    ({"room": {"width_m": 4, "height_m": 4, "cell_m": 0.5, "goal": [9, 0]}, "trigger": 0.1},
     "room.goal [9, 0] lies outside the room's (7, 7) grid"),
    ({"room": {"width_m": 4, "height_m": 4, "cell_m": 0.5, "blocked": [[1]]}, "trigger": 0.1},
     "room.blocked[0] must be a [row, col] pair of integers, got [1]"),
    ({"room": {"width_m": 4, "height_m": 4, "cell_m": 0.5, "hidden": [[0, 0]]}, "trigger": 0.1},
     "room.hidden may not hold the start or the goal"),
    ({"room": {"width_m": 4, "height_m": 4, "cell_m": 0.5, "widht_m": 4}, "trigger": 0.1},
     "room has unknown field(s) widht_m"),
    ({"room": {"width_m": 4, "height_m": 4, "cell_m": 0.5}, "trigger": -0.1},
     "trigger must be a positive number, got -0.1"),
    ({"room": {"width_m": 4, "height_m": 4, "cell_m": 0.5}, "trigger": 0.1,
      "sources": [{"x": 1, "y": 1}]}, "sources[0] must have a field 'strength'"),
    ({"room": {"width_m": 4, "height_m": 4, "cell_m": 0.5}, "trigger": 0.1,
      "detector": {"height_m": "low"}}, "detector.height_m must be a positive number, got 'low'"),
    ({"room": {"map": "nowhere.yaml", "cell_m": 0.5}, "trigger": 0.1},
     "room.map: the map file"),
    ({"room": {"width_m": 4, "height_m": 4, "cell_m": 0.5, "blocked": [[3, c] for c in range(7)]},
      "trigger": 0.1}, "room.goal"),
]


@pytest.mark.parametrize(("data", "message"), BAD)
def test_bad_scenarios_name_their_field(data: dict[str, Any], message: str) -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario(data)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "missing.json")
    (tmp_path / "broken.json").write_text("{room: ")
    with pytest.raises(ScenarioError, match="does not parse"):
        load_scenario(tmp_path / "broken.json")
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(ScenarioError, match="must hold an object, got list"):
        load_scenario(tmp_path / "list.json")
    with pytest.raises(ScenarioError, match="neither a file nor a shipped scenario"):
        load_scenario("no-such-room")


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10, 10) | st.floats(-10, 10) | st.text(max_size=4),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner,
                                                                max_size=3),
    max_leaves=8,
)
room_fields = st.fixed_dictionaries({}, optional={
    "width_m": json_values | st.floats(0.1, 6), "height_m": json_values | st.floats(0.1, 6),
    "cell_m": json_values | st.floats(0.05, 2), "cell_dx_m": json_values | st.floats(0.05, 2),
    "cell_dy_m": json_values | st.floats(0.05, 2), "blocked": json_values,
    "start": json_values | st.lists(st.integers(0, 4), min_size=2, max_size=2),
    "goal": json_values, "hidden": json_values})


@settings(max_examples=150)
@given(room=room_fields | json_values, trigger=json_values | st.floats(0.01, 1),
       extra=st.dictionaries(st.sampled_from(["sources", "detector", "speed_mps", "name"]),
                             json_values, max_size=2))
def test_any_input_loads_or_raises_scenario_error(room: Any, trigger: Any,
                                                  extra: dict[str, Any]) -> None:
    try:
        s = load_scenario({"room": room, "trigger": trigger, **extra})
    except ScenarioError as exc:
        assert str(exc)
        return
    # what loads is a usable room: its start and goal are free and waypoints lie inside it
    grid = s.room.grid
    assert grid.is_free(s.room.start) and grid.is_free(s.room.goal)
    xmin, xmax, ymin, ymax = s.room.bounds
    xy = grid.to_world([(r, c) for r in range(grid.shape[0]) for c in range(grid.shape[1])])
    assert (xy[:, 0] > xmin).all() and (xy[:, 0] < xmax).all()
    assert (xy[:, 1] > ymin).all() and (xy[:, 1] < ymax).all()
    assert s.trigger > 0 and isinstance(radscan.load_scenario(s.data), radscan.Scenario)
