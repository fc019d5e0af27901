"""Ground marking between vertically adjacent pixels of a range image (ALGORITHM §2)."""
from __future__ import annotations

import numpy as np

from legosm.config import GroundConfig
from legosm.errors import ScanError
from legosm.frontend.projection import RangeImage
from legosm.sensors import SensorSpec

__all__ = ["ground_rows_for", "mark_ground", "GROUND_ROWS_PRESETS"]

#: LeGO-LOAM's groundScanInd of its sensor presets, by SensorSpec.name.
GROUND_ROWS_PRESETS: dict[str, int] = {"vlp16": 7, "hdl32e": 20, "os164": 15}


def ground_rows_for(sensor: SensorSpec, cfg: GroundConfig) -> int:
    """Number of row pairs (i, i+1), i < n, tested for ground (LeGO-LOAM's groundScanInd).

    ``cfg.ground_rows``, else the preset of ``sensor.name`` (vlp16 7, hdl32e 20, os1-64 15), else
    (beams with elevation < 0) - 1; clamped to 1..rings-1 (0 for a single-ring sensor: no pairs).
    """
    if cfg.ground_rows is not None:
        n = int(cfg.ground_rows)
    else:
        key = sensor.name.lower().replace("_", "").replace("-", "")
        if key in GROUND_ROWS_PRESETS:
            n = GROUND_ROWS_PRESETS[key]
        else:
            n = int(np.count_nonzero(np.asarray(sensor.elevations_deg) < 0.0)) - 1
    return int(min(max(n, 1), sensor.rings - 1))


def mark_ground(image: RangeImage, sensor: SensorSpec, cfg: GroundConfig) -> np.ndarray:
    """(R, C) bool ground mask.

    For rows i < ground_rows and every column, the pair (i, j)-(i+1, j) is ground (both pixels)
    when both hold a point and the slope alpha = atan2(dz, hypot(dx, dy)) between them is within
    ``tolerance_deg`` of ``mount_angle_deg`` (lidar frame, radians internally).
    """
    if image.rows != sensor.rings:
        raise ScanError(f"mark_ground: image has {image.rows} rows but sensor {sensor.name!r} "
                        f"has {sensor.rings} rings")
    g = ground_rows_for(sensor, cfg)
    ground = np.zeros((image.rows, image.cols), dtype=bool)
    if g <= 0:
        return ground
    lo = image.xyz[:g].astype(np.float64)
    hi = image.xyz[1:g + 1].astype(np.float64)
    valid = image.valid
    both = valid[:g] & valid[1:g + 1]
    d = hi - lo
    alpha = np.arctan2(d[..., 2], np.hypot(d[..., 0], d[..., 1]))
    ok = both & (np.abs(alpha - np.deg2rad(cfg.mount_angle_deg)) <= np.deg2rad(cfg.tolerance_deg))
    ground[:g] |= ok
    ground[1:g + 1] |= ok
    return ground
