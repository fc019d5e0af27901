"""Range-image projection of a scan (LeGO-LOAM imageProjection, ALGORITHM §2).

Lidar frame, REP-103 (x forward, y left, z up); metres, radians, seconds since the scan stamp.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.recfunctions import structured_to_unstructured

from legosm.config import ProjectionConfig
from legosm.errors import ScanError
from legosm.sensors import SensorSpec, ring_from_elevation
from legosm.types import validate_scan

__all__ = ["RangeImage", "project", "column_of_azimuth", "rows_of", "decimated"]


@dataclass(frozen=True)
class RangeImage:
    """A scan as a (rings x columns) image.

    rows = rings (row 0 = lowest beam); column = (round(az / step) + cols // 2) % cols with
    az = atan2(y, x), step = 2*pi/cols; so forward (az=0) is column cols//2 and columns grow
    leftward (counter-clockwise).
    """

    range_m: np.ndarray  # (R, C) float32, metres, 0 where empty
    xyz: np.ndarray  # (R, C, 3) float32, lidar frame, raw (not deskewed), 0 where empty
    time_s: np.ndarray  # (R, C) float32, point time since the scan stamp, 0 where empty
    index: np.ndarray  # (R, C) int32 index of the point in the input scan, -1 = empty

    @property
    def rows(self) -> int:
        return int(self.range_m.shape[0])

    @property
    def cols(self) -> int:
        return int(self.range_m.shape[1])

    @property
    def valid(self) -> np.ndarray:
        """(R, C) bool: the pixel holds a point."""
        return self.index >= 0


def column_of_azimuth(azimuth_rad: np.ndarray, cols: int) -> np.ndarray:
    """(N,) int64 image column of azimuths atan2(y, x) (radians); C-style round (half away from 0)."""
    v = np.asarray(azimuth_rad, dtype=np.float64) / (2.0 * np.pi / cols)
    rounded = np.trunc(v + np.copysign(0.5, v)).astype(np.int64)
    return (rounded + cols // 2) % cols


def rows_of(scan: np.ndarray, sensor: SensorSpec, cfg: ProjectionConfig) -> np.ndarray:
    """(N,) int64 range-image row (ring, 0 = lowest beam) of each point, by ``cfg.ring_source``."""
    source = cfg.ring_source
    if source == "auto":
        source = "elevation" if (sensor.rings > 1 and len(scan) and not np.any(scan["ring"])) else "field"
    if source == "field":
        return scan["ring"].astype(np.int64)
    if source == "elevation":
        return ring_from_elevation(scan["x"], scan["y"], scan["z"], sensor.elevations_deg).astype(np.int64)
    raise ScanError(f"project: unknown ring_source {cfg.ring_source!r}")  # pragma: no cover - Literal forbids it


def decimated(sensor: SensorSpec, cfg: ProjectionConfig) -> tuple[SensorSpec, int, int]:
    """(processing sensor, ring stride, column stride) for ``cfg.max_rings`` / ``cfg.max_columns``.

    A dense sensor is processed on every k-th ring from the lowest (k = ceil(rings / max_rings)) and a range image
    of columns / m columns (m = ceil(columns / max_columns)), one point per pixel as LeGO-LOAM's fixed-size image
    keeps: a 64-beam HDL-64E becomes a 32 x 1024 image."""
    k = -(-sensor.rings // cfg.max_rings) if cfg.max_rings else 1
    m = -(-sensor.columns // cfg.max_columns) if cfg.max_columns else 1
    if k == 1 and m == 1:
        return sensor, 1, 1
    el = sensor.elevations_deg[::k]
    name = f"{sensor.name}/{k}x{m}"
    return SensorSpec(**{**sensor.model_dump(), "name": name, "rings": len(el), "elevations_deg": el,
                         "columns": sensor.columns // m}), k, m


def project(scan: np.ndarray, sensor: SensorSpec, cfg: ProjectionConfig) -> RangeImage:
    """Project a Scan (:data:`legosm.types.SCAN_DTYPE`, lidar frame) onto a ``sensor.rings`` x
    ``sensor.columns`` range image.

    Row: the ``ring`` field, the nearest beam elevation, or ``auto`` (the field unless every ring
    is 0 on a multi-beam sensor). Points with a row outside 0..R-1, range 0, range < ``min_range_m``
    or range > ``max_range_m`` (None: ``sensor.max_range_m``) are dropped. When several points fall
    in one pixel the last one in scan order wins (as LeGO-LOAM).
    """
    scan = validate_scan(scan, source="project", allow_empty=True)
    R, C = sensor.rings, sensor.columns
    n = len(scan)
    x = scan["x"].astype(np.float64)
    y = scan["y"].astype(np.float64)
    z = scan["z"].astype(np.float64)

    row = rows_of(scan, sensor, cfg)

    rng = np.sqrt(x * x + y * y + z * z)
    max_range = cfg.max_range_m if cfg.max_range_m is not None else sensor.max_range_m
    keep = (row < R) & (rng > 0.0) & (rng >= cfg.min_range_m) & (rng <= max_range)
    sel = np.flatnonzero(keep)
    col = column_of_azimuth(np.arctan2(y[sel], x[sel]), C)
    pix = row[sel] * C + col

    # Last point in scan order wins: the largest input index per pixel (defined, unlike a
    # fancy assignment with repeated indices). Empty pixels gather an extra all-zero row n.
    winner = np.full(R * C, -1, dtype=np.int64)
    np.maximum.at(winner, pix, sel)
    src = np.where(winner < 0, n, winner)
    xyz = np.zeros((n + 1, 3), dtype=np.float32)
    xyz[:n] = structured_to_unstructured(scan[["x", "y", "z"]], copy=False)
    rng32 = np.zeros(n + 1, dtype=np.float32)
    rng32[:n] = rng
    time32 = np.zeros(n + 1, dtype=np.float32)
    time32[:n] = scan["time"]
    return RangeImage(range_m=np.take(rng32, src).reshape(R, C), xyz=np.take(xyz, src, axis=0).reshape(R, C, 3),
                      time_s=np.take(time32, src).reshape(R, C), index=winner.astype(np.int32).reshape(R, C))
