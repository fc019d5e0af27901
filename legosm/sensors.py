"""Spinning-LiDAR geometry: beam elevations, columns, rate and range limits.

Azimuths are angles ``atan2(y, x)`` in the lidar frame (REP-103: 0 = forward,
+90 deg = left). A real Velodyne spins clockwise seen from above, so firing time
grows as the azimuth *decreases*; column 0 fires at ``scan_start_deg`` at the scan
stamp and column k at ``k / (columns * rate_hz)`` seconds later.
"""
from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from legosm.errors import ConfigError

__all__ = ["SensorSpec", "SENSOR_PRESETS", "sensor_preset"]


class SensorSpec(BaseModel):
    """Geometry and timing of a spinning multi-beam LiDAR (angles in degrees)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = "custom"
    rings: int = Field(gt=0)
    elevations_deg: tuple[float, ...]
    columns: int = Field(gt=0)
    rate_hz: float = Field(gt=0)
    min_range_m: float = Field(ge=0)
    max_range_m: float = Field(gt=0)
    scan_start_deg: float = 180.0
    rotation: Literal["cw", "ccw"] = "cw"

    @model_validator(mode="after")
    def _check(self):
        if len(self.elevations_deg) != self.rings:
            raise ValueError(f"elevations_deg has {len(self.elevations_deg)} values for {self.rings} rings")
        if any(b <= a for a, b in zip(self.elevations_deg, self.elevations_deg[1:])):
            raise ValueError("elevations_deg must increase strictly (ring 0 = lowest beam)")
        if self.max_range_m <= self.min_range_m:
            raise ValueError(f"max_range_m ({self.max_range_m}) must exceed min_range_m ({self.min_range_m})")
        return self

    @property
    def period_s(self) -> float:
        """Duration of one sweep, seconds."""
        return 1.0 / self.rate_hz

    @property
    def column_step_rad(self) -> float:
        """Azimuth step between consecutive columns, radians (positive)."""
        return 2.0 * np.pi / self.columns

    def column_times(self) -> np.ndarray:
        """(columns,) firing time of each column since the scan stamp, seconds."""
        return np.arange(self.columns) * (self.period_s / self.columns)

    def column_azimuths(self) -> np.ndarray:
        """(columns,) azimuth atan2(y, x) of each column in firing order, radians in (-pi, pi]."""
        sign = -1.0 if self.rotation == "cw" else 1.0
        az = np.deg2rad(self.scan_start_deg) + sign * np.arange(self.columns) * self.column_step_rad
        return np.angle(np.exp(1j * az))

    def time_from_azimuth(self, azimuth_rad: np.ndarray) -> np.ndarray:
        """Firing time (s since stamp) implied by a point's azimuth, as a driver would derive it."""
        sign = -1.0 if self.rotation == "cw" else 1.0
        swept = np.mod(sign * (np.asarray(azimuth_rad) - np.deg2rad(self.scan_start_deg)), 2.0 * np.pi)
        return swept / (2.0 * np.pi) * self.period_s

    def beam_directions(self) -> np.ndarray:
        """(columns, rings, 3) unit ray directions in the lidar frame, firing order."""
        az = self.column_azimuths()[:, None]
        el = np.deg2rad(np.asarray(self.elevations_deg))[None, :]
        return np.stack(
            [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el) * np.ones_like(az)], axis=-1
        )


def _linspace(lo: float, hi: float, n: int) -> tuple[float, ...]:
    return tuple(float(v) for v in np.round(np.linspace(lo, hi, n), 6))


SENSOR_PRESETS: dict[str, SensorSpec] = {
    # Velodyne VLP-16: 16 beams -15..+15 deg every 2 deg, 0.2 deg azimuth step at 10 Hz.
    "vlp16": SensorSpec(name="vlp16", rings=16, elevations_deg=_linspace(-15, 15, 16), columns=1800,
                        rate_hz=10.0, min_range_m=0.5, max_range_m=100.0),
    # Velodyne HDL-32E: 32 beams -30.67..+10.67 deg (1.333 deg), as LeGO-LOAM's preset.
    "hdl32e": SensorSpec(name="hdl32e", rings=32, elevations_deg=_linspace(-30.67, 10.67, 32), columns=1800,
                         rate_hz=10.0, min_range_m=1.0, max_range_m=100.0),
    # Ouster OS1-64: 64 beams -16.6..+16.6 deg, 1024 columns at 10 Hz, as LeGO-LOAM's preset.
    "os1-64": SensorSpec(name="os1-64", rings=64, elevations_deg=_linspace(-16.6, 16.6, 64), columns=1024,
                         rate_hz=10.0, min_range_m=0.3, max_range_m=120.0),
}


def sensor_preset(name: str, **overrides) -> SensorSpec:
    """A preset by name ('vlp16', 'hdl32e', 'os1-64'), with optional field overrides."""
    key = name.lower().replace("_", "").replace("-", "")
    table = {k.replace("-", ""): v for k, v in SENSOR_PRESETS.items()}
    if key not in table:
        raise ConfigError(f"unknown sensor preset {name!r}; valid: {', '.join(SENSOR_PRESETS)}")
    base = table[key]
    if not overrides:
        return base
    return SensorSpec(**{**base.model_dump(), **overrides})
