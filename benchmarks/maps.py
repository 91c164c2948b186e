"""Map import: ROS map_server maps into waypoint grids (Grid.from_ros_map), timed.

The shipped ward (covplan/data/maps/ward.yaml: a 10 m x 8 m four-bed ward at 0.05 m per pixel,
drawn by scripts/draw_ward_map.py) read into grids of ``--cells`` metres for a robot of
``--radius`` metres: pixels, grid shape, free waypoints, and the import time (file reading,
inflation and the coarse grid; median, min and max of ``--repeats`` runs after a warm-up).
"""

from __future__ import annotations

import argparse
from functools import partial
from importlib import resources
from pathlib import Path
from typing import Any

import covplan
from benchmarks.common import table, timed
from covplan.maps import read_image

WARD = Path(str(resources.files("covplan") / "data/maps/ward.yaml"))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=20, help="timed imports per grid")
    parser.add_argument("--cells", type=float, nargs="+", default=[0.5, 0.25, 0.67],
                        help="grid spacings, m")
    parser.add_argument("--radius", type=float, default=0.2, help="robot radius, m")


def run(args: argparse.Namespace) -> dict[str, Any]:
    pixels, _ = read_image(WARD.with_suffix(".pgm"))
    report: dict[str, Any] = {"suite": "maps", "map": str(WARD), "pixels": list(pixels.shape),
                              "radius_m": args.radius, "repeats": args.repeats, "imports": []}
    rows = []
    for cell in args.cells:
        grid, times = timed(partial(covplan.Grid.from_ros_map, WARD, cell, args.radius),
                            repeats=args.repeats)
        report["imports"].append({"cell_m": cell, "shape": list(grid.shape),
                                  "free": grid.n_free, "time_s": times,
                                  "free_mask": grid.free.astype(int).tolist()})
        rows.append([f"ward {pixels.shape[1]}x{pixels.shape[0]} px", cell,
                     f"{grid.shape[0]}x{grid.shape[1]}", grid.n_free,
                     f"{times['median'] * 1e3:.2f} ({times['min'] * 1e3:.2f}-"
                     f"{times['max'] * 1e3:.2f})"])
    print(table(["map", "cell m", "grid", "free", "import ms median (min-max)"], rows))
    print(f"robot radius {args.radius} m; medians of {args.repeats} imports after a warm-up, on "
          "this machine (shared, so noisy)")
    return report
