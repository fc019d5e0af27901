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

__all__ = ["SensorSpec", "SENSOR_PRESETS", "sensor_preset", "infer_sensor", "ring_from_elevation"]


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

    def column_of_time(self, time_s) -> np.ndarray:
        """(N,) int64 column whose firing time (:meth:`column_times`) is nearest each point time ``time_s`` (s)."""
        col = np.round(np.asarray(time_s, dtype=np.float64) * (self.columns * self.rate_hz)).astype(np.int64)
        return np.minimum(col, self.columns - 1)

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


def _hdl64e_elevations() -> tuple[float, ...]:
    """HDL-64E (S2/S3) datasheet: upper block 32 lasers +2.0 .. -8.33 deg every 1/3 deg, lower block 32 lasers
    -8.83 .. -24.33 deg every 1/2 deg (the non-uniform beam pattern of KITTI's sensor)."""
    upper = 2.0 - np.arange(32) / 3.0
    lower = -8.83 - 0.5 * np.arange(32)
    return tuple(float(v) for v in np.round(np.sort(np.concatenate([upper, lower])), 4))


#: Velodyne VLP-32C (Ultra Puck) datasheet beam elevations, degrees (denser near the horizon).
_VLP32C_ELEVATIONS = (-25.0, -15.639, -11.31, -8.843, -7.254, -6.148, -5.333, -4.667, -4.0, -3.667, -3.333, -3.0,
                      -2.667, -2.333, -2.0, -1.667, -1.333, -1.0, -0.667, -0.333, 0.0, 0.333, 0.667, 1.0, 1.333,
                      1.667, 2.333, 3.333, 4.667, 7.0, 10.333, 15.0)

SENSOR_PRESETS: dict[str, SensorSpec] = {
    # Velodyne VLP-16: 16 beams -15..+15 deg every 2 deg, 0.2 deg azimuth step at 10 Hz.
    "vlp16": SensorSpec(name="vlp16", rings=16, elevations_deg=_linspace(-15, 15, 16), columns=1800,
                        rate_hz=10.0, min_range_m=0.5, max_range_m=100.0),
    # Velodyne VLP-32C: 32 beams -25..+15 deg (non-uniform), 0.2 deg at 10 Hz, 1-200 m.
    "vlp32c": SensorSpec(name="vlp32c", rings=32, elevations_deg=_VLP32C_ELEVATIONS, columns=1800,
                         rate_hz=10.0, min_range_m=1.0, max_range_m=200.0),
    # Velodyne HDL-32E: 32 beams -30.67..+10.67 deg (1.333 deg), as LeGO-LOAM's preset.
    "hdl32e": SensorSpec(name="hdl32e", rings=32, elevations_deg=_linspace(-30.67, 10.67, 32), columns=1800,
                         rate_hz=10.0, min_range_m=1.0, max_range_m=100.0),
    # Velodyne HDL-64E (KITTI): 64 beams +2..-24.33 deg in two blocks (1/3 and 1/2 deg), about 0.17 deg
    # (2083 firings per turn at 10 Hz, rounded to 2048 columns as usual for KITTI range images), 0.9-120 m.
    "hdl64e": SensorSpec(name="hdl64e", rings=64, elevations_deg=_hdl64e_elevations(), columns=2048,
                         rate_hz=10.0, min_range_m=0.9, max_range_m=120.0),
    # Ouster OS1-64 (Gen 1): 64 beams -16.6..+16.6 deg, 1024 columns at 10 Hz, as LeGO-LOAM's preset.
    "os1-64": SensorSpec(name="os1-64", rings=64, elevations_deg=_linspace(-16.6, 16.6, 64), columns=1024,
                         rate_hz=10.0, min_range_m=0.3, max_range_m=120.0),
    # Ouster OS1-32 / OS1-128 (Rev 6/7, uniform beams): 45 deg vertical field (-22.5..+22.5), 1024 columns at
    # 10 Hz (the 1024x10 mode), 0.3-120 m (OS1-32 90 m at 10 % reflectivity; 120 m kept as a range cut).
    "os1-32": SensorSpec(name="os1-32", rings=32, elevations_deg=_linspace(-22.5, 22.5, 32), columns=1024,
                         rate_hz=10.0, min_range_m=0.3, max_range_m=120.0),
    "os1-128": SensorSpec(name="os1-128", rings=128, elevations_deg=_linspace(-22.5, 22.5, 128), columns=1024,
                          rate_hz=10.0, min_range_m=0.3, max_range_m=120.0),
    # Hesai Pandar XT32: 32 beams -16..+15 deg every 1 deg, 0.18 deg at 10 Hz (2000 columns), 0.05-120 m.
    "pandar-xt32": SensorSpec(name="pandar-xt32", rings=32, elevations_deg=_linspace(-16, 15, 32), columns=2000,
                              rate_hz=10.0, min_range_m=0.05, max_range_m=120.0),
}


def sensor_preset(name: str, **overrides) -> SensorSpec:
    """A preset by name (one of :data:`SENSOR_PRESETS`: vlp16, vlp32c, hdl32e, hdl64e, os1-32, os1-64, os1-128,
    pandar-xt32; case, '-' and '_' ignored), with optional field overrides."""
    key = name.lower().replace("_", "").replace("-", "")
    table = {k.replace("-", ""): v for k, v in SENSOR_PRESETS.items()}
    if key not in table:
        raise ConfigError(f"unknown sensor preset {name!r}; valid: {', '.join(SENSOR_PRESETS)}")
    base = table[key]
    if not overrides:
        return base
    return SensorSpec(**{**base.model_dump(), **overrides})


def _elevation_peaks(elev_deg: np.ndarray) -> np.ndarray:
    """Beam elevations (deg, increasing) as the peaks of a 0.02 deg histogram of point elevations."""
    from scipy.ndimage import gaussian_filter1d
    from scipy.signal import find_peaks

    lo, hi = float(elev_deg.min()) - 0.2, float(elev_deg.max()) + 0.2
    bins = max(int((hi - lo) / 0.02), 10)
    hist, edges = np.histogram(elev_deg, bins=bins, range=(lo, hi))
    smooth = gaussian_filter1d(hist.astype(np.float64), 1.5)
    # Beams are >= 0.3 deg apart on every common sensor (VLP-32C centre 0.333, HDL-64E upper block 1/3).
    peaks, _ = find_peaks(smooth, distance=max(int(0.25 / 0.02), 1), height=0.02 * smooth.max())
    centres = 0.5 * (edges[:-1] + edges[1:])
    out = []
    for p in peaks:  # refine each peak to the mean elevation within +-0.1 deg
        near = np.abs(elev_deg - centres[p]) <= 0.1
        out.append(float(np.mean(elev_deg[near])) if near.any() else float(centres[p]))
    return np.unique(np.round(out, 3))


def infer_sensor(scans, stamps=None) -> tuple[SensorSpec, str]:
    """Infer a spinning LiDAR's geometry from a few of its scans (``--sensor auto``).

    Rings: the ``ring`` field when it holds more than one value (elevation per ring = the median of its points),
    else the peaks of the elevation histogram of points beyond 3 m (closer, the beams' vertical offsets blur the
    elevations), with the closer points' peaks below those (steep beams that hit the floor nearby). Columns: the
    median azimuth step along a ring. Rate: from ``stamps`` (s), else 10 Hz. Spin: from the ``time`` field when it
    varies, else clockwise (Velodyne, Hesai). The result is the preset with the same
    ring count whose elevations lie within 0.3 deg (RMS), else a custom spec. Returns (spec, what was chosen).
    """
    xyz, ring, tim = [], [], []
    for s in scans:
        ok = np.isfinite(s["x"]) & np.isfinite(s["y"]) & np.isfinite(s["z"])
        xyz.append(np.stack([s["x"][ok], s["y"][ok], s["z"][ok]], axis=1).astype(np.float64))
        names = s.dtype.names or ()
        ring.append(np.asarray(s["ring"][ok], dtype=np.int64) if "ring" in names else np.zeros(ok.sum(), np.int64))
        tim.append(np.asarray(s["time"][ok], dtype=np.float64) if "time" in names else np.zeros(ok.sum()))
    xyz, ring, tim = np.concatenate(xyz), np.concatenate(ring), np.concatenate(tim)
    rng = np.linalg.norm(xyz, axis=1)
    keep = rng > 0.1
    xyz, ring, tim, rng = xyz[keep], ring[keep], tim[keep], rng[keep]
    if len(xyz) < 100:
        raise ConfigError(f"--sensor auto: only {len(xyz)} points in the first scans; pass a preset "
                          f"({', '.join(SENSOR_PRESETS)})")
    elev = np.degrees(np.arctan2(xyz[:, 2], np.hypot(xyz[:, 0], xyz[:, 1])))
    az = np.arctan2(xyz[:, 1], xyz[:, 0])
    far = rng > 3.0
    has_ring = np.unique(ring).size > 1
    if has_ring:
        n = int(ring.max()) + 1
        el = np.full(n, np.nan)
        for r in np.unique(ring):
            m = ring == r
            el[r] = np.median(elev[m & far] if np.count_nonzero(m & far) >= 10 else elev[m])
        idx = np.arange(n)
        good = np.isfinite(el)
        el = np.interp(idx, idx[good], el[good])  # rings that saw nothing: interpolated
        how = f"{n} rings from the ring field"
    else:
        el = _elevation_peaks(elev[far] if np.count_nonzero(far) >= 100 else elev)
        # Steep beams may hit the floor within 3 m: add the peaks of the closer points below the far ones.
        low = ~far & (rng > 0.5) & (elev < el[0] - 0.25)
        if np.count_nonzero(low) >= 100:
            el = np.unique(np.concatenate([_elevation_peaks(elev[low]), el]))
        n = len(el)
        how = f"{n} rings from the elevation histogram"
    # Columns: median azimuth step between neighbouring returns of the best-filled ring.
    ring_of = ring if has_ring else ring_from_elevation(xyz[:, 0], xyz[:, 1], xyz[:, 2], el)
    best = ring_of == int(np.argmax(np.bincount(ring_of, minlength=n)))
    a = np.sort(az[best])
    steps = np.diff(a)
    steps = steps[steps > 1e-5]
    columns = int(round(2 * np.pi / np.median(steps))) if len(steps) else 1800
    rate = 10.0
    if stamps is not None and len(stamps) > 1:
        dt = np.median(np.diff(np.asarray(stamps, dtype=np.float64)))
        rate = float(np.round(1.0 / dt, 2)) if dt > 0 else 10.0
    rotation = "cw"
    if np.ptp(tim) > 0:
        # Unwrapped azimuth against time along the best ring: the slope sign gives the spin.
        o = np.argsort(tim[best])
        slope = np.median(np.diff(np.unwrap(az[best][o])))
        rotation = "cw" if slope < 0 else "ccw"
    for name, p in SENSOR_PRESETS.items():
        if p.rings == n and np.sqrt(np.mean((np.asarray(p.elevations_deg) - el) ** 2)) < 0.3:
            cols = p.columns if abs(columns - p.columns) <= 0.03 * p.columns else columns
            spec = p if (cols == p.columns and rate == p.rate_hz and rotation == p.rotation) else \
                SensorSpec(**{**p.model_dump(), "columns": cols, "rate_hz": rate, "rotation": rotation})
            return spec, f"preset {name} ({how}, {spec.columns} columns, {spec.rate_hz:g} Hz, {rotation} spin)"
    el = np.round(np.sort(el), 4)
    if np.any(np.diff(el) <= 0):
        raise ConfigError("--sensor auto: two rings share one elevation; pass a preset "
                          f"({', '.join(SENSOR_PRESETS)})")
    spec = SensorSpec(name="auto", rings=n, elevations_deg=tuple(float(v) for v in el), columns=columns,
                      rate_hz=rate, min_range_m=0.3, max_range_m=float(max(100.0, 1.2 * rng.max())),
                      rotation=rotation)
    return spec, (f"custom ({how}, {el[0]:g}..{el[-1]:g} deg, {columns} columns, {rate:g} Hz, "
                  f"{rotation} spin; no preset matched)")


def ring_from_elevation(x, y, z, elevations_deg) -> np.ndarray:
    """(N,) uint16 ring index of each point: the beam whose elevation is nearest.

    ``x, y, z`` are coordinates in the lidar frame (metres); ``elevations_deg`` are the
    beam elevations in increasing order (ring 0 = lowest), degrees.
    """
    el = np.asarray(elevations_deg, dtype=np.float64)
    x, y, z = (np.asarray(v, dtype=np.float64) for v in (x, y, z))
    elev_deg = np.degrees(np.arctan2(z, np.hypot(x, y)))
    if len(el) == 1:
        return np.zeros(len(elev_deg), dtype=np.uint16)
    edges = 0.5 * (el[1:] + el[:-1])
    return np.searchsorted(edges, elev_deg).astype(np.uint16)
