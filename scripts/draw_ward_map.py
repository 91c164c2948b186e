"""Draw the shipped ROS map of a hospital ward: covplan/data/maps/ward.{pgm,yaml}.

A 10 m x 8 m four-bed ward as a SLAM run with a 2-D lidar would leave it (0.05 m per pixel,
map_saver's values: free 254, occupied 0, unknown 205): 15 cm outer walls with a 1.2 m double
door, unknown space outside; four beds against the top wall and two against the bottom wall, seen
by the lidar as their frames with unknown inside; bedside cabinets, a sink counter, a pillar, a
visitor chair whose four legs show as dots, and a few speckles of sensor noise.

Run from the repository root: ``python scripts/draw_ward_map.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

RESOLUTION = 0.05  # m per pixel
ORIGIN = (-0.5, -0.5)  # lower-left corner of the image, m
SIZE = (11.0, 9.0)  # image extent (x, y), m: the 10 x 8 m ward and a margin of unknown space
FREE, OCCUPIED, UNKNOWN = 254, 0, 205
OUT = Path(__file__).resolve().parent.parent / "covplan" / "data" / "maps"


class Canvas:
    """Pixels indexed by world rectangles (m); image row 0 is the top (largest y)."""

    def __init__(self) -> None:
        self.cols, self.rows = (round(s / RESOLUTION) for s in SIZE)
        self.pixels = np.full((self.rows, self.cols), UNKNOWN, dtype=np.uint8)

    def fill(self, x0: float, y0: float, x1: float, y1: float, value: int) -> None:
        c0, c1 = (round((x - ORIGIN[0]) / RESOLUTION) for x in (x0, x1))
        r0, r1 = (self.rows - round((y - ORIGIN[1]) / RESOLUTION) for y in (y1, y0))
        self.pixels[max(r0, 0):r1, max(c0, 0):c1] = value

    def outline(self, x0: float, y0: float, x1: float, y1: float, inside: int = UNKNOWN) -> None:
        """A piece of furniture: a one-pixel frame with ``inside`` within (the lidar sees no
        further than the frame)."""
        self.fill(x0, y0, x1, y1, OCCUPIED)
        self.fill(x0 + RESOLUTION, y0 + RESOLUTION, x1 - RESOLUTION, y1 - RESOLUTION, inside)


def draw() -> np.ndarray:
    canvas = Canvas()
    wall = 0.15
    canvas.fill(0.0, 0.0, 10.0, 8.0, OCCUPIED)  # outer walls ...
    canvas.fill(wall, wall, 10.0 - wall, 8.0 - wall, FREE)  # ... around the floor
    canvas.fill(4.4, 0.0, 5.6, wall, FREE)  # the double door in the bottom wall
    canvas.fill(4.4, -0.5, 5.6, 0.0, FREE)  # the bit of corridor the lidar saw through it
    for x in (0.6, 3.0, 5.4, 7.8):  # four beds, heads to the top wall, 1.0 x 2.1 m
        canvas.outline(x, 8.0 - wall - 2.1, x + 1.0, 8.0 - wall)
        canvas.fill(x + 1.1, 8.0 - wall - 0.5, x + 1.55, 8.0 - wall, OCCUPIED)  # bedside cabinet
    for x in (6.4, 8.4):  # two beds, heads to the bottom wall
        canvas.outline(x, wall, x + 1.0, wall + 2.1)
    canvas.fill(wall, 0.6, 0.75, 2.2, OCCUPIED)  # sink counter on the left wall
    canvas.fill(4.8, 3.7, 5.2, 4.1, OCCUPIED)  # structural pillar
    for dx, dy in ((0, 0), (0.45, 0), (0, 0.45), (0.45, 0.45)):  # visitor chair: its legs
        canvas.fill(2.0 + dx, 3.0 + dy, 2.05 + dx, 3.05 + dy, OCCUPIED)
    rng = np.random.default_rng(20)
    floor = np.argwhere(canvas.pixels == FREE)
    for r, c in floor[rng.choice(len(floor), size=6, replace=False)]:  # lidar speckle
        canvas.pixels[r, c] = OCCUPIED
    return canvas.pixels


def main() -> None:
    pixels = draw()
    OUT.mkdir(parents=True, exist_ok=True)
    rows, cols = pixels.shape
    (OUT / "ward.pgm").write_bytes(b"P5\n# radscan ward map, scripts/draw_ward_map.py\n"
                                   + b"%d %d\n255\n" % (cols, rows) + pixels.tobytes())
    (OUT / "ward.yaml").write_text(
        f"image: ward.pgm\nresolution: {RESOLUTION}\norigin: [{ORIGIN[0]}, {ORIGIN[1]}, 0.0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n")
    print(f"wrote {OUT / 'ward.pgm'} ({cols} x {rows} px) and ward.yaml")


if __name__ == "__main__":
    main()
