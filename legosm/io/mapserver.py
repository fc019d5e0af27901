"""2-D occupancy grids in ROS ``map_server`` format (YAML + binary PGM).

Convention shared by every grid legosm writes (the SLAM grid and the bench's truth grid), so
two grids of the same resolution can be compared cell by cell:

* ``data[i, j]`` (int8) is the cell whose lower-left corner is
  ``origin_xy + (j, i) * resolution`` in the world frame (x right, y up, metres): row ``i``
  grows with +y, column ``j`` with +x. Values: 100 occupied, 0 free, -1 unknown.
* ``origin_xy`` is the world position of the lower-left corner of cell (0, 0) (ROS: "the
  2-D pose of the lower-left pixel in the map"), yaw always 0, and is a whole multiple of the
  resolution: all grids of one resolution share one lattice of cell boundaries, so aligning
  two of them is an integer shift (:meth:`OccupancyGrid.cell_offset`).
* The PGM is written top row first (max y at the top, as map_server expects, ``negate: 0``):
  occupied = 0 (black), free = 254 (white), unknown = 205 (grey); ``mode: trinary``.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from legosm.errors import FormatError
from legosm.io.atomic import atomic_write_bytes, atomic_write_text

__all__ = ["OccupancyGrid", "OCCUPIED", "FREE", "UNKNOWN", "read_map_server", "write_map_server",
           "snap_origin"]

OCCUPIED, FREE, UNKNOWN = 100, 0, -1
_PGM_OCC, _PGM_FREE, _PGM_UNKNOWN = 0, 254, 205
_OCC_THRESH, _FREE_THRESH = 0.65, 0.196


def snap_origin(min_xy, resolution: float) -> np.ndarray:
    """The lattice-aligned origin at or below ``min_xy`` (whole multiples of ``resolution``)."""
    return np.floor(np.asarray(min_xy, dtype=np.float64) / resolution + 1e-9) * resolution


@dataclass
class OccupancyGrid:
    """An occupancy grid: ``data`` (H, W) int8 in {100, 0, -1}; metres; world frame (see module doc)."""

    data: np.ndarray
    resolution: float
    origin_xy: np.ndarray

    def __post_init__(self):
        self.data = np.asarray(self.data, dtype=np.int8)
        self.origin_xy = np.asarray(self.origin_xy, dtype=np.float64).reshape(2)
        if self.data.ndim != 2 or self.data.size == 0:
            raise FormatError(f"occupancy grid data must be a non-empty (H, W) array, got shape {self.data.shape}")
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise FormatError(f"occupancy grid resolution must be a positive number of metres, got {self.resolution}")
        bad = ~np.isin(self.data, (OCCUPIED, FREE, UNKNOWN))
        if bad.any():
            raise FormatError(f"occupancy grid values must be 100, 0 or -1, found {int(self.data[bad][0])}")

    @property
    def shape(self) -> tuple[int, int]:
        return self.data.shape

    @property
    def extent_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """(min_xy, max_xy) world corners of the grid, metres."""
        h, w = self.data.shape
        return self.origin_xy.copy(), self.origin_xy + np.array([w, h]) * self.resolution

    def world_to_cell(self, xy) -> np.ndarray:
        """(N, 2) int (row i, column j) of world points (N, 2); may lie outside the grid."""
        ij = np.floor((np.asarray(xy, dtype=np.float64).reshape(-1, 2) - self.origin_xy) / self.resolution)
        return ij[:, ::-1].astype(np.int64)

    def cell_centers(self) -> tuple[np.ndarray, np.ndarray]:
        """(H, W) world x and y of every cell centre."""
        h, w = self.data.shape
        xs = self.origin_xy[0] + (np.arange(w) + 0.5) * self.resolution
        ys = self.origin_xy[1] + (np.arange(h) + 0.5) * self.resolution
        return np.meshgrid(xs, ys)

    def cell_offset(self, other: OccupancyGrid) -> tuple[int, int]:
        """(di, dj) such that cell (i, j) of ``self`` is cell (i + di, j + dj) of ``other``.

        Both grids must have the same resolution and lattice-aligned origins.
        """
        if not math.isclose(self.resolution, other.resolution, rel_tol=1e-9):
            raise FormatError(f"grids have different resolutions: {self.resolution} and {other.resolution} m")
        d = (self.origin_xy - other.origin_xy) / self.resolution
        if np.any(np.abs(d - np.round(d)) > 1e-6):
            raise FormatError("grid origins are not on a common lattice of the resolution")
        return int(round(d[1])), int(round(d[0]))

    def counts(self) -> dict[str, int]:
        return {"occupied": int((self.data == OCCUPIED).sum()), "free": int((self.data == FREE).sum()),
                "unknown": int((self.data == UNKNOWN).sum())}


def write_map_server(grid: OccupancyGrid, yaml_path: str | Path) -> Path:
    """Write ``grid`` as ``<name>.yaml`` + ``<name>.pgm`` next to it (each atomically)."""
    yaml_path = Path(yaml_path)
    pgm_path = yaml_path.with_suffix(".pgm")
    img = np.full(grid.data.shape, _PGM_UNKNOWN, dtype=np.uint8)
    img[grid.data == OCCUPIED] = _PGM_OCC
    img[grid.data == FREE] = _PGM_FREE
    img = img[::-1]  # top row = max y
    h, w = img.shape
    atomic_write_bytes(pgm_path, f"P5\n# legosm occupancy grid\n{w} {h}\n255\n".encode() + img.tobytes())
    meta = {
        "image": pgm_path.name,
        "mode": "trinary",
        "resolution": float(grid.resolution),
        "origin": [float(grid.origin_xy[0]), float(grid.origin_xy[1]), 0.0],
        "negate": 0,
        "occupied_thresh": _OCC_THRESH,
        "free_thresh": _FREE_THRESH,
    }
    atomic_write_text(yaml_path, yaml.safe_dump(meta, sort_keys=False))
    return yaml_path


def _read_pgm(path: Path) -> np.ndarray:
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise FormatError(f"{path}: cannot read map image: {exc.strerror}") from None
    # Header: magic, width, height, maxval, separated by whitespace, '#' comments allowed.
    tokens: list[bytes] = []
    pos = 0
    pattern = re.compile(rb"\s*(?:#[^\n]*\n\s*)*(\S+)")
    for _ in range(4):
        m = pattern.match(raw, pos)
        if m is None:
            raise FormatError(f"{path}: not a PGM image (truncated header)")
        tokens.append(m.group(1))
        pos = m.end()
    if tokens[0] != b"P5":
        raise FormatError(f"{path}: not a binary PGM (magic {tokens[0][:4]!r}, expected b'P5')")
    try:
        w, h, maxval = (int(t) for t in tokens[1:])
    except ValueError:
        raise FormatError(f"{path}: PGM header has a non-integer width, height or maxval") from None
    if w <= 0 or h <= 0 or not 0 < maxval < 256:
        raise FormatError(f"{path}: PGM header width {w}, height {h}, maxval {maxval}: expected positive "
                          "sizes and an 8-bit maxval")
    body = raw[pos + 1:]
    if len(body) != w * h:
        raise FormatError(f"{path}: PGM says {w} x {h} = {w * h} pixels, the file holds {len(body)} bytes")
    return np.frombuffer(body, dtype=np.uint8).reshape(h, w)


def _number(meta: dict, key: str, path: Path, default: float | None = None) -> float:
    """A finite real number field of a map YAML (``default`` when absent)."""
    v = meta.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise FormatError(f"{path}: field {key!r} must be a finite number, got {v!r}")
    return float(v)


def read_map_server(yaml_path: str | Path) -> OccupancyGrid:
    """Read a map_server YAML + PGM pair (trinary or scale; ``negate`` honoured)."""
    yaml_path = Path(yaml_path)
    try:
        meta = yaml.safe_load(yaml_path.read_text())
    except OSError as exc:
        raise FormatError(f"{yaml_path}: cannot read map YAML: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise FormatError(f"{yaml_path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
    except yaml.YAMLError as exc:
        raise FormatError(f"{yaml_path}: malformed YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(meta, dict):
        raise FormatError(f"{yaml_path}: a map YAML must be a mapping with image, resolution and origin")
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise FormatError(f"{yaml_path}: missing field {key!r}")
    res = _number(meta, "resolution", yaml_path)
    origin = meta["origin"]
    if (not isinstance(origin, list) or len(origin) != 3
            or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in origin)):
        raise FormatError(f"{yaml_path}: field 'origin' must be [x, y, yaw], got {origin!r}")
    if abs(origin[2]) > 1e-12:
        raise FormatError(f"{yaml_path}: field 'origin': rotated maps (yaw {origin[2]}) are not supported")
    if not (math.isfinite(res) and res > 0):
        raise FormatError(f"{yaml_path}: field 'resolution' must be positive, got {res}")
    if not isinstance(meta["image"], str) or not meta["image"]:
        raise FormatError(f"{yaml_path}: field 'image' must be the PGM file's path, got {meta['image']!r}")
    negate = meta.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, float):
        raise FormatError(f"{yaml_path}: field 'negate' must be 0 or 1, got {negate!r}")
    occ_t = _number(meta, "occupied_thresh", yaml_path, _OCC_THRESH)
    free_t = _number(meta, "free_thresh", yaml_path, _FREE_THRESH)
    if not 0.0 <= free_t <= occ_t <= 1.0:
        raise FormatError(f"{yaml_path}: fields 'free_thresh' ({free_t}) and 'occupied_thresh' ({occ_t}) must "
                          f"satisfy 0 <= free_thresh <= occupied_thresh <= 1")
    img_path = Path(meta["image"])
    if not img_path.is_absolute():
        img_path = yaml_path.parent / img_path
    try:
        img = _read_pgm(img_path)[::-1].astype(np.float64)
    except FormatError as exc:
        raise FormatError(f"{yaml_path}: field 'image': {exc}") from None
    occ_p = (img / 255.0) if negate else (255.0 - img) / 255.0
    data = np.full(img.shape, UNKNOWN, dtype=np.int8)
    data[occ_p > occ_t] = OCCUPIED
    data[occ_p < free_t] = FREE
    try:
        return OccupancyGrid(data=data, resolution=res, origin_xy=np.array(origin[:2], dtype=np.float64))
    except FormatError as exc:
        raise FormatError(f"{yaml_path}: {exc}") from None
