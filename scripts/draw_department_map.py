"""Draw the shipped ROS map of a nuclear-medicine department and its rooms.

Writes ``covplan/data/maps/department.{pgm,yaml}`` and ``department-rooms.json``: a 14 m x 6 m
block as a SLAM run with a 2-D lidar would leave it (0.05 m per pixel, map_saver's values: free
254, occupied 0, unknown 205): 15 cm walls, a corridor 1.7 m wide along the bottom and four rooms
above it (injection room, uptake 1, uptake 2, hot lab), each 3.35 m x 3.85 m with a 1 m door to
the corridor; a couch in each uptake room seen as its frame with unknown inside, a trolley in
the injection room and a lead bench in the hot lab. The map is a cleaned one (no lidar speckle,
unlike the ward's): a speckle blocks a whole waypoint of a 0.5 m grid, and the department's
point is its rooms and doors. The room file holds each room's
floor polygon in map coordinates (metres), as a department scenario's ``rooms`` takes it.

The drawing primitives are ``draw_ward_map.py``'s :class:`Canvas`.

Run from the repository root: ``python scripts/draw_department_map.py``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import draw_ward_map as ward  # noqa: E402 - the sibling script's canvas

WALL = 0.15
WIDTH, HEIGHT = 14.0, 6.0  # the block's outer walls, m
CORRIDOR_TOP = 1.85  # the corridor's floor is WALL..CORRIDOR_TOP; its wall up to 2.0
ROOM_WALLS = (3.5, 7.0, 10.5)  # left edges of the partitions between rooms
#: name, floor x-range, door centre x (on a waypoint column of the 0.5 m grid: -0.25 + 0.5 k)
ROOMS = (("injection room", WALL, 3.5, 1.75), ("uptake 1", 3.65, 7.0, 5.25),
         ("uptake 2", 7.15, 10.5, 8.75), ("hot lab", 10.65, WIDTH - WALL, 12.25))
DOOR_M = 1.0


def draw() -> np.ndarray:
    ward.SIZE = (WIDTH + 1.0, HEIGHT + 1.0)
    canvas = ward.Canvas()
    fill, FREE, OCC = canvas.fill, ward.FREE, ward.OCCUPIED
    fill(0.0, 0.0, WIDTH, HEIGHT, OCC)
    fill(WALL, WALL, WIDTH - WALL, HEIGHT - WALL, FREE)
    fill(WALL, CORRIDOR_TOP, WIDTH - WALL, CORRIDOR_TOP + WALL, OCC)  # the corridor's wall
    for x in ROOM_WALLS:
        fill(x, CORRIDOR_TOP, x + WALL, HEIGHT, OCC)
    for _, _, _, door in ROOMS:
        fill(door - DOOR_M / 2, CORRIDOR_TOP, door + DOOR_M / 2, CORRIDOR_TOP + WALL, FREE)
    fill(0.0, 0.6, WALL, 1.5, FREE)  # the corridor's open end to the west ...
    fill(-0.5, 0.6, 0.0, 1.5, FREE)  # ... and the bit of it the lidar saw
    for x1 in (7.0, 10.5):  # a couch in each uptake room in the top right corner, 0.7 x 1.9 m
        canvas.outline(x1 - 0.7, HEIGHT - WALL - 1.9, x1, HEIGHT - WALL)
    fill(WIDTH - WALL - 0.5, 3.6, WIDTH - WALL, HEIGHT - WALL, OCC)  # the hot lab's lead bench
    fill(WALL, HEIGHT - WALL - 0.5, 0.7, HEIGHT - WALL, OCC)  # the injection room's trolley
    return canvas.pixels


def rooms() -> list[dict[str, object]]:
    """The rooms' floor polygons (inside the walls), m."""
    top = HEIGHT - WALL
    bottom = CORRIDOR_TOP + WALL
    return [{"name": name, "polygon": [[x0, bottom], [x1, bottom], [x1, top], [x0, top]]}
            for name, x0, x1, _ in ROOMS]


def main() -> None:
    pixels = draw()
    out = ward.OUT
    out.mkdir(parents=True, exist_ok=True)
    rows, cols = pixels.shape
    (out / "department.pgm").write_bytes(
        b"P5\n# radscan department map, scripts/draw_department_map.py\n"
        + b"%d %d\n255\n" % (cols, rows) + pixels.tobytes())
    (out / "department.yaml").write_text(
        f"image: department.pgm\nresolution: {ward.RESOLUTION}\n"
        f"origin: [{ward.ORIGIN[0]}, {ward.ORIGIN[1]}, 0.0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n")
    (out / "department-rooms.json").write_text(json.dumps(rooms(), indent=1) + "\n")
    print(f"wrote {out / 'department.pgm'} ({cols} x {rows} px), department.yaml and "
          f"department-rooms.json")


if __name__ == "__main__":
    main()
