"""Map import: ROS map_server maps into waypoint grids (Grid.from_ros_map), timed.

The shipped ward (covplan/data/maps/ward.yaml: a 10 m x 8 m four-bed ward at 0.05 m per pixel,
drawn by scripts/draw_ward_map.py) read into grids of ``--cells`` metres for a robot of
``--radius`` metres: pixels, grid shape, free waypoints, and the import time (file reading,
inflation and the coarse grid; median, min and max of ``--repeats`` runs after a warm-up), and
the first import in a fresh interpreter (``--cold`` of them, covplan already imported: the call
also loads scipy.ndimage and PyYAML), which is what a program that reads one map pays.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
from functools import partial
from importlib import resources
from pathlib import Path
from typing import Any

import covplan
from benchmarks.common import progress, table, timed
from covplan.maps import read_image

WARD = Path(str(resources.files("covplan") / "data/maps/ward.yaml"))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=20, help="timed imports per grid")
    parser.add_argument("--cells", type=float, nargs="+", default=[0.5, 0.25, 0.67],
                        help="grid spacings, m")
    parser.add_argument("--radius", type=float, default=0.2, help="robot radius, m")
    parser.add_argument("--cold", type=int, default=5,
                        help="fresh interpreters timing their first import (0.5 m cells)")

# Run in a fresh interpreter: the first Grid.from_ros_map after `import covplan`, in seconds.
_COLD = """
import sys, time
import covplan
t0 = time.perf_counter()
covplan.Grid.from_ros_map(sys.argv[1], 0.5, float(sys.argv[2]))
print(time.perf_counter() - t0)
"""


def _cold_import_s(radius: float) -> float:
    out = subprocess.run([sys.executable, "-c", _COLD, str(WARD), str(radius)], check=True,
                         capture_output=True, text=True).stdout
    return float(out)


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
    cold = []
    for k in range(args.cold):
        progress("maps", f"first import in a fresh interpreter {k + 1}/{args.cold} ...")
        cold.append(_cold_import_s(args.radius))
    if cold:
        report["cold_first_import_s"] = {"median": statistics.median(cold), "min": min(cold),
                                         "max": max(cold), "runs": cold}
        rows.append([f"ward {pixels.shape[1]}x{pixels.shape[0]} px, first in a fresh process",
                     0.5, "-", "-", f"{statistics.median(cold) * 1e3:.2f} ({min(cold) * 1e3:.2f}-"
                     f"{max(cold) * 1e3:.2f})"])
    print(table(["map", "cell m", "grid", "free", "import ms median (min-max)"], rows))
    print(f"robot radius {args.radius} m; medians of {args.repeats} imports after a warm-up, and "
          f"of {len(cold)} first imports in fresh interpreters (they load scipy.ndimage and "
          "PyYAML), on this machine (shared, so noisy)")
    return report
