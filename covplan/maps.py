"""Rooms from occupancy maps: ROS ``map_server`` maps (YAML + PGM/PNG) and floor-plan images.

A map is a picture of the floor at ``resolution`` metres per pixel whose lower-left corner lies at
``origin`` (metres, in the map's frame). Each pixel is classified as in ROS ``map_server`` /
Nav2 ``map_io`` (https://wiki.ros.org/map_server, section "Value Interpretation"): its shade
``s`` in [0, 1] (colour channels averaged) gives the occupancy ``p = 1 - s`` (``p = s`` with
``negate``); ``p > occupied_thresh`` is occupied, ``p < free_thresh`` free, anything between
unknown. In ``scale`` mode a pixel that is not fully opaque is unknown; in ``raw`` mode the pixel
value itself is the occupancy in percent (0..100, anything above is unknown, ``negate`` is
ignored), as in Nav2.

The coarse grid of waypoints (one every ``cell_m``, at the centres of ``cell_m`` squares laid from
the map's origin) keeps a waypoint free only when the robot, a disc of ``robot_radius_m``, can
stand there: unknown pixels count as blocked, and so does every pixel whose centre lies within
``robot_radius_m`` of the centre of a blocked pixel or of the map's edge (the inscribed-radius
rule of Nav2's inflation layer). A free waypoint is also kept only when the straight half-way
segment to each free neighbour is clear, so every 4-adjacent step of a walk over the grid is a
drive the robot can make, even past a wall thinner than a cell.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from covplan.errors import InvalidGridError

MODES = ("trinary", "scale", "raw")

# What ROS's map_saver writes for each class (free, occupied, unknown), kept for the write-back.
_FREE_PIXEL, _OCCUPIED_PIXEL, _ROUTE_PIXEL = 254, 0, 128


@dataclass(frozen=True)
class MapMeta:
    """The fields of a ``map_server`` YAML file that the import uses (defaults as ROS's)."""

    image: Path
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)
    negate: bool = False
    occupied_thresh: float = 0.65
    free_thresh: float = 0.196
    mode: str = "trinary"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise InvalidGridError(f"resolution must be a positive number of metres per pixel, "
                                   f"got {self.resolution!r}")
        if not 0.0 <= self.free_thresh < self.occupied_thresh <= 1.0:
            raise InvalidGridError(
                f"thresholds must satisfy 0 <= free_thresh < occupied_thresh <= 1, got "
                f"free_thresh={self.free_thresh!r}, occupied_thresh={self.occupied_thresh!r}")
        if self.mode not in MODES:
            raise InvalidGridError(f"mode must be one of {MODES}, got {self.mode!r}")


def read_map_yaml(yaml_path: str | Path) -> MapMeta:
    """Read a ``map_server`` YAML file; ``image`` is taken relative to the file's folder.

    Examples
    --------
    >>> from importlib import resources
    >>> meta = read_map_yaml(resources.files("covplan") / "data/maps/ward.yaml")
    >>> meta.resolution, meta.origin, meta.mode
    (0.05, (-0.5, -0.5), 'trinary')
    """
    import yaml  # PyYAML: a core dependency, imported here to keep `import covplan` light

    path = Path(yaml_path)
    fields = yaml.safe_load(path.read_text())
    if not isinstance(fields, dict):
        raise InvalidGridError(f"yaml_path must name a map_server YAML mapping, {path} holds "
                               f"{type(fields).__name__}")
    for key in ("image", "resolution"):
        if key not in fields:
            raise InvalidGridError(f"yaml_path {path} must give {key!r}, it gives "
                                   f"{sorted(fields)}")
    origin = list(fields.get("origin", [0.0, 0.0, 0.0]))
    if len(origin) not in (2, 3) or not all(isinstance(v, (int, float)) for v in origin):
        raise InvalidGridError(f"origin in {path} must be [x, y, yaw], got {origin!r}")
    if len(origin) == 3 and origin[2] != 0:
        raise InvalidGridError(f"origin yaw in {path} must be 0 (a grid's axes are the map's), "
                               f"got {origin[2]!r}")
    return MapMeta(
        image=path.parent / str(fields["image"]), resolution=float(fields["resolution"]),
        origin=(float(origin[0]), float(origin[1])), negate=bool(fields.get("negate", 0)),
        occupied_thresh=float(fields.get("occupied_thresh", 0.65)),
        free_thresh=float(fields.get("free_thresh", 0.196)),
        mode=str(fields.get("mode", "trinary")))


def read_image(path: str | Path) -> tuple[NDArray[Any], int]:
    """Pixels of a map image (top row first) and the value of full white.

    PGM (P5 binary and P2 text, 8 or 16 bit) is read with numpy alone; any other format (PNG, ...)
    needs Pillow (``pip install 'radscan[maps]'``). Colour images keep their channels (last axis).

    Examples
    --------
    >>> from importlib import resources
    >>> pixels, white = read_image(resources.files("covplan") / "data/maps/ward.pgm")
    >>> pixels.shape, white
    ((180, 220), 255)
    """
    path = Path(path)
    data = path.read_bytes()
    if data[:2] in (b"P5", b"P2"):
        return _read_pgm(path, data)
    try:
        from PIL import Image
    except ImportError as error:
        raise InvalidGridError(f"reading {path.suffix or 'this'} map images needs Pillow "
                               f"(pip install 'radscan[maps]'); PGM needs nothing: {path}"
                               ) from error
    with Image.open(path) as image:
        # a palette image is expanded to colours (and alpha, if the palette has one)
        pixels = np.asarray(image.convert("RGBA") if image.mode == "P" else image)
    white = 1 if pixels.dtype == np.bool_ else 255 if pixels.dtype == np.uint8 else 65535
    return pixels.astype(np.int64), white


def _read_pgm(path: Path, data: bytes) -> tuple[NDArray[Any], int]:
    # Header: magic, width, height, maxval, separated by whitespace and '#' comments (netpbm spec).
    header = re.compile(rb"(P[25])(?:\s+|#[^\n]*\n)+(\d+)(?:\s+|#[^\n]*\n)+(\d+)"
                        rb"(?:\s+|#[^\n]*\n)+(\d+)\s")
    match = header.match(data)
    if match is None:
        raise InvalidGridError(f"path {path} must be a PGM image with a P5/P2 header")
    width, height, white = (int(g) for g in match.groups()[1:])
    body = data[match.end():]
    if match.group(1) == b"P2":
        pixels = np.array(body.split(), dtype=np.int64)
    else:
        dtype = np.dtype(">u2") if white > 255 else np.dtype(np.uint8)
        pixels = np.frombuffer(body, dtype=dtype, count=min(len(body) // dtype.itemsize,
                                                            width * height))
    if pixels.size != width * height:
        raise InvalidGridError(f"path {path} must hold {width} x {height} pixels, it holds "
                               f"{pixels.size}")
    return pixels.reshape(height, width).astype(np.int64), white


def known_free(pixels: ArrayLike, white: int, meta: MapMeta) -> NDArray[np.bool_]:
    """Pixels that the map says are free (occupied, unknown and in-between are not).

    Examples
    --------
    >>> meta = MapMeta(image=Path("x.pgm"), resolution=0.05)
    >>> known_free([[254, 205, 0]], 255, meta).tolist()
    [[True, False, False]]
    """
    values = np.asarray(pixels)
    alpha = None
    if values.ndim == 3:  # colour channels last; RGBA or LA carry alpha as the last channel
        if values.shape[2] in (2, 4):
            alpha, values = values[..., -1], values[..., :-1]
        values = values.mean(axis=2)
    shade = values / white
    if meta.mode == "raw":
        percent = np.rint(shade * 255)
        return (percent <= 100) & (percent / 100 < meta.free_thresh)
    occupancy = shade if meta.negate else 1.0 - shade
    free = occupancy < meta.free_thresh
    if meta.mode == "scale" and alpha is not None:
        free &= alpha == white
    return np.asarray(free)


def coarse_grid(free_pixels: ArrayLike, resolution: float, origin: tuple[float, float],
                cell_m: float, robot_radius_m: float
                ) -> tuple[NDArray[np.bool_], tuple[float, float]]:
    """The waypoints every ``cell_m`` where a disc of ``robot_radius_m`` can stand: their free
    mask (row 0 at the bottom, as in :class:`covplan.Grid`) and the world position of waypoint
    (0, 0). :class:`covplan.Grid` builds itself from them (this module sits below it).

    ``free_pixels`` is the map's free mask, top row first; see the module docstring for the rule.

    Examples
    --------
    >>> free = np.ones((40, 60), dtype=bool)          # a 2 m x 3 m room at 5 cm per pixel
    >>> cells, origin = coarse_grid(free, 0.05, (0.0, 0.0), 0.5, 0.2)
    >>> cells.shape, bool(cells.all()), origin
    ((4, 6), True, (0.25, 0.25))
    """
    from scipy import ndimage

    free = np.asarray(free_pixels, dtype=bool)
    for name, value in (("cell_m", cell_m), ("resolution", resolution)):
        if not (math.isfinite(value) and value > 0):
            raise InvalidGridError(f"{name} must be a positive number of metres, got {value!r}")
    if not (math.isfinite(robot_radius_m) and robot_radius_m >= 0):
        raise InvalidGridError(f"robot_radius_m must be a finite number >= 0, got "
                               f"{robot_radius_m!r}")
    height, width = free.shape
    rows, cols = (math.floor(n * resolution / cell_m + 1e-9) for n in (height, width))
    if rows < 1 or cols < 1:
        raise InvalidGridError(f"cell_m must fit in the map ({width * resolution:g} x "
                               f"{height * resolution:g} m), got {cell_m!r}")
    # Distance (pixels) to the nearest blocked pixel centre; beyond the edge counts as blocked.
    clearance = ndimage.distance_transform_edt(np.pad(free, 1))[1:-1, 1:-1]
    stand = clearance > robot_radius_m / resolution

    def pixel(x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[Any, Any]:
        # the pixel holding each point; a point on a pixel edge belongs to the pixel above it
        col = np.clip(np.floor(x / resolution + 1e-9).astype(int), 0, width - 1)
        row = np.clip(height - 1 - np.floor(y / resolution + 1e-9).astype(int), 0, height - 1)
        return row, col

    ys, xs = np.meshgrid((np.arange(rows) + 0.5) * cell_m, (np.arange(cols) + 0.5) * cell_m,
                         indexing="ij")
    cells = stand[pixel(xs, ys)]
    steps = np.linspace(0.0, cell_m / 2, max(2, math.ceil(cell_m / 2 / resolution) + 1))
    keep = cells.copy()
    for drow, dcol in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        arm = stand[pixel(xs[..., None] + dcol * steps, ys[..., None] + drow * steps)].all(axis=2)
        neighbour = np.pad(cells, 1)[1 + drow:1 + drow + rows, 1 + dcol:1 + dcol + cols]
        keep &= arm | ~neighbour
    if not keep.any():
        raise InvalidGridError(f"the map has no {cell_m:g} m cell where a robot of radius "
                               f"{robot_radius_m:g} m can stand")
    half = cell_m / 2
    return keep, (origin[0] + half, origin[1] + half)


def cells_from_ros_map(yaml_path: str | Path, cell_m: float, robot_radius_m: float
                       ) -> tuple[NDArray[np.bool_], tuple[float, float]]:
    """The waypoints of a ROS ``map_server`` map as :func:`coarse_grid` gives them; see
    :meth:`covplan.Grid.from_ros_map`."""
    meta = read_map_yaml(yaml_path)
    pixels, white = read_image(meta.image)
    return coarse_grid(known_free(pixels, white, meta), meta.resolution, meta.origin, cell_m,
                       robot_radius_m)


def cells_from_image(path: str | Path, resolution: float, cell_m: float, robot_radius_m: float,
                     origin: tuple[float, float] = (0.0, 0.0), negate: bool = False,
                     occupied_thresh: float = 0.65, free_thresh: float = 0.196
                     ) -> tuple[NDArray[np.bool_], tuple[float, float]]:
    """The waypoints of a floor-plan image as :func:`coarse_grid` gives them; see
    :meth:`covplan.Grid.from_image`."""
    meta = MapMeta(image=Path(path), resolution=resolution, origin=origin, negate=negate,
                   occupied_thresh=occupied_thresh, free_thresh=free_thresh)
    pixels, white = read_image(meta.image)
    return coarse_grid(known_free(pixels, white, meta), resolution, origin, cell_m,
                       robot_radius_m)


def write_ros_map(free: NDArray[np.bool_], spacing: tuple[float, float],
                  origin: tuple[float, float], yaml_path: str | Path,
                  route_xy: NDArray[np.float64] | None = None,
                  resolution: float | None = None) -> Path:
    """Write a grid's free mask, waypoint spacing (dx, dy) and origin (and a route over it, in
    world metres) as a ``map_server`` map; see :meth:`covplan.Grid.to_ros_map`."""
    yaml_path = Path(yaml_path)
    dx, dy = spacing
    if resolution is None:
        resolution = min(dx, dy) / 10
    if not (math.isfinite(resolution) and 0 < resolution <= min(dx, dy)):
        raise InvalidGridError(f"resolution must be a positive number of metres per pixel no "
                               f"larger than the grid spacing, got {resolution!r}")
    rows, cols = free.shape
    x0, y0 = origin[0] - dx / 2, origin[1] - dy / 2
    width = round(cols * dx / resolution)
    height = round(rows * dy / resolution)
    # Each pixel takes the class of the cell its centre lies in (top image row = top grid row).
    col = np.minimum(((np.arange(width) + 0.5) * resolution / dx).astype(int), cols - 1)
    row = np.minimum(((np.arange(height)[::-1] + 0.5) * resolution / dy).astype(int),
                     rows - 1)
    image = np.where(free[np.ix_(row, col)], _FREE_PIXEL, _OCCUPIED_PIXEL).astype(np.uint8)
    if route_xy is not None:
        xy = route_xy
        for (xa, ya), (xb, yb) in zip(xy[:-1], xy[1:], strict=True):
            n = max(2, math.ceil(math.hypot(xb - xa, yb - ya) / resolution * 2) + 1)
            px = np.floor((np.linspace(xa, xb, n) - x0) / resolution).astype(int)
            py = height - 1 - np.floor((np.linspace(ya, yb, n) - y0) / resolution).astype(int)
            image[np.clip(py, 0, height - 1), np.clip(px, 0, width - 1)] = _ROUTE_PIXEL
    image_path = yaml_path.with_suffix(".pgm")
    image_path.write_bytes(b"P5\n%d %d\n255\n" % (width, height) + image.tobytes())
    # mode scale: the route's 50 % occupancy shows as a grey line in RViz and Foxglove.
    yaml_path.write_text(
        f"image: {image_path.name}\nresolution: {resolution!r}\n"
        f"origin: [{x0!r}, {y0!r}, 0.0]\nnegate: 0\noccupied_thresh: 0.65\n"
        f"free_thresh: 0.196\nmode: {'scale' if route_xy is not None else 'trinary'}\n")
    return yaml_path
