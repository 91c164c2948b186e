"""Rooms from ROS map_server maps and floor-plan images (covplan.maps)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import covplan
from covplan.maps import coarse_grid, read_image

FREE, OCCUPIED, UNKNOWN = 254, 0, 205
RES = 0.05


def write_map(folder: Path, pixels: np.ndarray, name: str = "room", origin=(0.0, 0.0),
              **fields: object) -> Path:
    """A map_server map (P5 PGM + YAML) of ``pixels`` (top row first)."""
    rows, cols = pixels.shape
    (folder / f"{name}.pgm").write_bytes(b"P5\n%d %d\n255\n" % (cols, rows)
                                         + pixels.astype(np.uint8).tobytes())
    lines = [f"image: {name}.pgm", f"resolution: {RES}", f"origin: [{origin[0]}, {origin[1]}, 0]"]
    lines += [f"{key}: {value}" for key, value in fields.items()]
    yaml_path = folder / f"{name}.yaml"
    yaml_path.write_text("\n".join(lines) + "\n")
    return yaml_path


def walled_room(width_px: int = 60, height_px: int = 40, wall_px: int = 2) -> np.ndarray:
    pixels = np.full((height_px, width_px), OCCUPIED, dtype=np.uint8)
    pixels[wall_px:-wall_px, wall_px:-wall_px] = FREE
    return pixels


def test_a_walled_room_keeps_the_waypoints_the_robot_can_reach(tmp_path: Path) -> None:
    # 3 m x 2 m with 10 cm walls; 0.5 m cells: waypoints at 0.25, 0.75, ... from the origin
    grid = covplan.Grid.from_ros_map(write_map(tmp_path, walled_room(), origin=(2.0, -1.0)),
                                     cell_m=0.5, robot_radius_m=0.2)
    assert grid.shape == (4, 6) and grid.dx == grid.dy == 0.5
    # the pixels of the outer ring's waypoints lie 3 or 4 pixels (0.15-0.2 m) from a wall pixel
    assert grid.to_ascii() == "######\n#....#\n#....#\n######"
    assert grid.to_world([(1, 1)]).tolist() == [[2.75, -0.25]]  # the map's metres
    smaller = covplan.Grid.from_ros_map(tmp_path / "room.yaml", cell_m=0.5, robot_radius_m=0.1)
    assert smaller.n_free == 24


def test_unknown_space_is_blocked_and_free_space_is_not(tmp_path: Path) -> None:
    pixels = walled_room()
    pixels[10:30, 30:58] = UNKNOWN  # the right half was never seen
    grid = covplan.Grid.from_ros_map(write_map(tmp_path, pixels), 0.5, 0.1)
    seen = covplan.Grid.from_ros_map(write_map(tmp_path, walled_room(), name="seen"), 0.5, 0.1)
    assert seen.n_free == 24
    assert not grid.free[1:3, 3:].any() and grid.free[1:3, :3].all()


def test_negate_and_modes_read_the_same_room(tmp_path: Path) -> None:
    pixels = walled_room()
    pixels[20:24, 20:24] = OCCUPIED
    pixels[5:9, 40:44] = UNKNOWN
    plain = covplan.Grid.from_ros_map(write_map(tmp_path, pixels, name="a"), 0.5, 0.1)
    negated = covplan.Grid.from_ros_map(
        write_map(tmp_path, 255 - pixels, name="b", negate=1), 0.5, 0.1)
    raw = np.select([pixels == FREE, pixels == OCCUPIED], [0, 100], 255)
    raw_grid = covplan.Grid.from_ros_map(write_map(tmp_path, raw, name="c", mode="raw"),
                                         0.5, 0.1)
    scale = covplan.Grid.from_ros_map(write_map(tmp_path, pixels, name="d", mode="scale"),
                                      0.5, 0.1)
    assert plain == negated == raw_grid == scale
    assert 0 < plain.n_free < 24


def test_thresholds_decide_what_counts_as_free(tmp_path: Path) -> None:
    pixels = walled_room()
    pixels[2:-2, 2:-2] = 160  # occupancy 1 - 160/255 = 0.37: free only above free_thresh 0.4
    with pytest.raises(covplan.InvalidGridError, match="no 0.5 m cell"):
        covplan.Grid.from_ros_map(write_map(tmp_path, pixels, name="a"), 0.5, 0.1)
    loose = write_map(tmp_path, pixels, name="b", free_thresh=0.4, occupied_thresh=0.9)
    assert covplan.Grid.from_ros_map(loose, 0.5, 0.1).n_free == 24


def test_a_wall_thinner_than_a_cell_still_separates_the_waypoints(tmp_path: Path) -> None:
    pixels = walled_room(width_px=80, height_px=40)
    pixels[2:-2, 40] = OCCUPIED  # a 5 cm partition at x = 2.0-2.05 m, between x 1.75 and 2.25
    grid = covplan.Grid.from_ros_map(write_map(tmp_path, pixels), 0.5, 0.05)
    assert not (grid.free[:, 3] & grid.free[:, 4]).any()
    assert grid.free[:, 2].any() and grid.free[:, 5].any()


@settings(max_examples=25)
@given(seed=st.integers(0, 2**16), radius=st.sampled_from([0.0, 0.1, 0.2, 0.3]),
       cell=st.sampled_from([0.3, 0.5]))
def test_every_free_waypoint_and_step_clears_the_obstacles(seed: int, radius: float,
                                                           cell: float) -> None:
    rng = np.random.default_rng(seed)
    free = np.ones((50, 64), dtype=bool)
    for _ in range(6):  # random boxes and single speckles
        r, c = rng.integers(0, 50), rng.integers(0, 64)
        free[r:r + rng.integers(1, 8), c:c + rng.integers(1, 8)] = False
    try:
        cells, origin = coarse_grid(free, RES, (0.0, 0.0), cell, radius)
        grid = covplan.Grid(cells, dx=cell, dy=cell, origin=origin)
    except covplan.InvalidGridError:
        return
    rows, cols = free.shape
    blocked = np.argwhere(~free)
    reach = radius / RES  # in pixels, as distances between pixel centres are measured

    def clear(x: float, y: float) -> bool:  # the robot at the centre of the pixel holding (x, y)
        col, row = int(np.floor(x / RES + 1e-9)), rows - 1 - int(np.floor(y / RES + 1e-9))
        # beyond the edge is unknown: the nearest such pixel is one pixel out
        inside = min(col + 1, row + 1, cols - col, rows - row) > reach
        return inside and bool(np.all(np.hypot(blocked[:, 0] - row, blocked[:, 1] - col) > reach))

    for r, c in np.argwhere(grid.free):
        x, y = grid.to_world([(r, c)])[0]
        assert clear(x, y)
        for nr, nc in ((r + 1, c), (r, c + 1)):
            if grid.is_free((nr, nc)):
                nx, ny = grid.to_world([(nr, nc)])[0]
                assert all(clear(x + t * (nx - x), y + t * (ny - y))
                           for t in np.linspace(0, 1, 21))


def test_write_back_round_trips_and_draws_the_route(tmp_path: Path) -> None:
    grid = covplan.Grid.from_ascii("..#.\n....\n#...", dx=0.4, dy=0.4, origin=(1.0, 2.0))
    assert covplan.Grid.from_ros_map(grid.to_ros_map(tmp_path / "g.yaml"), 0.4, 0.0) == grid
    result = covplan.solve(covplan.CoverageProblem(grid, (0, 1), (2, 3)), method="exact")
    yaml_path = grid.to_ros_map(tmp_path / "route.yaml", path=result.path, resolution=0.02)
    assert "mode: scale" in yaml_path.read_text()
    pixels, _ = read_image(tmp_path / "route.pgm")
    assert pixels.shape == (60, 80)
    # every waypoint of the walk is on the grey line, no blocked cell is
    for x, y in grid.to_world(result.path):
        col, row = int((x - 0.8) / 0.02), 59 - int((y - 1.8) / 0.02)
        assert pixels[row, col] == 128
    assert (pixels == 0).sum() == 2 * 20 * 20


def test_png_and_pgm_text_read_as_the_binary_pgm(tmp_path: Path) -> None:
    pixels = walled_room()
    pixels[12:20, 12:20] = OCCUPIED
    p5 = covplan.Grid.from_image(_pgm(tmp_path / "p5.pgm", pixels), RES, 0.5, 0.1)
    text = "P2\n# comment\n60 40\n255\n" + " ".join(map(str, pixels.ravel()))
    (tmp_path / "p2.pgm").write_text(text)
    assert covplan.Grid.from_image(tmp_path / "p2.pgm", RES, 0.5, 0.1) == p5
    wide = (pixels.astype(np.uint16) * 257).astype(">u2")  # 16 bit
    (tmp_path / "p16.pgm").write_bytes(b"P5 60 40 65535\n" + wide.tobytes())
    assert covplan.Grid.from_image(tmp_path / "p16.pgm", RES, 0.5, 0.1) == p5
    image = pytest.importorskip("PIL.Image", reason="needs pillow (the maps extra)")
    rgba = np.dstack([pixels, pixels, pixels, np.full_like(pixels, 255)])
    rgba[30:36, 40:46, 3] = 0  # transparent: unknown in scale mode only
    image.fromarray(rgba).save(tmp_path / "room.png")
    assert covplan.Grid.from_image(tmp_path / "room.png", RES, 0.5, 0.1) == p5
    scale = tmp_path / "scale.yaml"
    scale.write_text(f"image: room.png\nresolution: {RES}\norigin: [0, 0, 0]\nmode: scale\n")
    assert covplan.Grid.from_ros_map(scale, 0.5, 0.1).n_free == p5.n_free - 1


def _pgm(path: Path, pixels: np.ndarray) -> Path:
    rows, cols = pixels.shape
    path.write_bytes(b"P5\n%d %d\n255\n" % (cols, rows) + pixels.astype(np.uint8).tobytes())
    return path


def test_the_shipped_ward_plans_in_map_metres() -> None:
    ward = resources.files("covplan") / "data/maps/ward.yaml"
    grid = covplan.Grid.from_ros_map(ward, cell_m=0.5, robot_radius_m=0.2)
    xy = grid.to_world(np.argwhere(grid.free))
    # every waypoint lies on the floor of the 10 x 8 m ward or in the doorway below it
    assert xy[:, 0].min() > 0.15 + 0.2 and xy[:, 0].max() < 9.85 - 0.2
    assert xy[:, 1].max() < 7.85 - 0.2 and xy[:, 1].min() > -0.5 + 0.2
    cells = np.argwhere(grid.free)
    problem = covplan.CoverageProblem(grid, tuple(cells[0]), tuple(cells[-1]),
                                      skip_unreachable=True)
    assert problem.n_cells > 120
    covplan.validate_path(problem, covplan.solve(problem, method="heuristic").path)


@pytest.mark.parametrize(("fields", "message"), [
    ({"origin": "[0, 0, 0.5]"}, "origin yaw .* must be 0"),
    ({"mode": "fancy"}, "mode must be one of"),
    ({"free_thresh": 0.7}, "free_thresh < occupied_thresh"),
])
def test_bad_yaml_fields_name_the_rule(tmp_path: Path, fields: dict, message: str) -> None:
    yaml_path = write_map(tmp_path, walled_room())
    text = yaml_path.read_text()
    if "origin" in fields:
        text = text.replace("origin: [0.0, 0.0, 0]", f"origin: {fields.pop('origin')}")
    yaml_path.write_text(text + "".join(f"{k}: {v}\n" for k, v in fields.items()))
    with pytest.raises(covplan.InvalidGridError, match=message):
        covplan.Grid.from_ros_map(yaml_path, 0.5, 0.1)


def test_bad_arguments_name_the_argument(tmp_path: Path) -> None:
    yaml_path = write_map(tmp_path, walled_room())
    with pytest.raises(covplan.InvalidGridError, match="cell_m must fit in the map"):
        covplan.Grid.from_ros_map(yaml_path, 5.0, 0.1)
    with pytest.raises(covplan.InvalidGridError, match="robot_radius_m must be"):
        covplan.Grid.from_ros_map(yaml_path, 0.5, -0.1)
    (tmp_path / "x.yaml").write_text("resolution: 0.05\n")
    with pytest.raises(covplan.InvalidGridError, match="must give 'image'"):
        covplan.Grid.from_ros_map(tmp_path / "x.yaml", 0.5, 0.1)
    (tmp_path / "bad.pgm").write_bytes(b"P5\n60 40\n255\n" + bytes(10))
    with pytest.raises(covplan.InvalidGridError, match="must hold 60 x 40 pixels"):
        covplan.Grid.from_image(tmp_path / "bad.pgm", RES, 0.5, 0.1)
