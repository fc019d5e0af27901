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
    ``tolerance_deg`` of ``mount_angle_deg`` (lidar frame, radians internally). With ``cfg.upper_check``
    the upper pixel of a ground pair whose pair above (tested up to row ground_rows + 1) is steep needs its
    own pair to rise at most ``upper_max_rise_m``: otherwise it is the foot of a wall, not floor.
    """
    if image.rows != sensor.rings:
        raise ScanError(f"mark_ground: image has {image.rows} rows but sensor {sensor.name!r} "
                        f"has {sensor.rings} rings")
    g = ground_rows_for(sensor, cfg)
    ground = np.zeros((image.rows, image.cols), dtype=bool)
    if g <= 0:
        return ground
    # Pairs (i, i+1) for i < n: the tested ones, plus the one above the top tested row when the sensor has it.
    n = min(g + 1, image.rows - 1) if cfg.upper_check else g
    lo = image.xyz[:n].astype(np.float64)
    hi = image.xyz[1:n + 1].astype(np.float64)
    valid = image.valid
    both = valid[:n] & valid[1:n + 1]
    d = hi - lo
    alpha = np.arctan2(d[..., 2], np.hypot(d[..., 0], d[..., 1]))
    ok = both & (np.abs(alpha - np.deg2rad(cfg.mount_angle_deg)) <= np.deg2rad(cfg.tolerance_deg))
    ground[:g] |= ok[:g]
    if cfg.upper_check:
        # The upper pixel of a ground pair is ground only if the pair above it is not steep: a floor point
        # and a wall-base point 15 cm up, 1 m on, pass the slope test from 7 m away, and that wall point
        # tilts every plane triple it joins (issue 18: 1 deg of roll per step at 1 m per sweep).
        # A pair that rises at most ``upper_max_rise_m`` stays ground: that is floor up to the wall. (An angle
        # would not do: from 24 m a wall foot 33 cm up and the floor 10 m nearer are 2 deg apart.)
        steep = both & ~ok
        rise = d[..., 2] - np.hypot(d[..., 0], d[..., 1]) * np.tan(np.deg2rad(cfg.mount_angle_deg))
        level = np.abs(rise) <= cfg.upper_max_rise_m
        upper = ok[:g].copy()
        upper[:n - 1] &= ~steep[1:n] | level[:n - 1]
        ground[1:g + 1] |= upper
    else:
        ground[1:g + 1] |= ok[:g]
    return ground
