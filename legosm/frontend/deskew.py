"""Motion compensation ("deskew") from the per-point ``time`` field, constant-velocity model.

A point measured ``t`` seconds after the scan stamp sits in the lidar frame of that moment.
With ``T_motion`` the lidar motion over one sweep period (pose at stamp + period in the frame
at the stamp), LOAM's model places the point in the frame at the stamp as
``p_stamp = T(s) p`` with ``s = t / period`` and ``T(s) = (Exp(s Log R), s t)``.

The pipeline deskews to the middle of the sweep instead (``reference`` 0.5): a motion error
then twists the cloud symmetrically about the registration frame instead of biasing it by half
the error. What removed the measured period-2 oscillation (2 cm lateral, 0.3 deg yaw RPE per
scan on loop_corridor_short) was the velocity source, not the reference: re-deskewing a
cloud with its own scan-to-scan estimate feeds the error back with gain about -1, so the
pipeline uses the mean velocity of the last few map-corrected poses. With that, references
0.5 and 0 measured within 0.01 m ATE of each other there (0.06-0.07 m).
"""
from __future__ import annotations

import numpy as np

from legosm.config import DeskewConfig
from legosm.lie import interpolate_motion, se3_exp, se3_log, so3_log
from legosm.sensors import SensorSpec

__all__ = ["point_times", "motion_per_period", "deskew_points", "reference_to_stamp"]


def point_times(scan: np.ndarray, sensor: SensorSpec, cfg: DeskewConfig) -> tuple[np.ndarray, bool]:
    """(N,) float64 time of each point since the stamp (s), and whether it was derived from azimuth.

    ``auto`` uses the ``time`` field unless it is all zero (a source without per-point time,
    e.g. KITTI or a PointCloud2 without ``time``); then times follow from the azimuth and the
    sensor's spin direction and start angle, as a driver would stamp them.
    """
    t = scan["time"].astype(np.float64)
    use_azimuth = cfg.time_source == "azimuth" or (cfg.time_source == "auto" and len(t) > 0 and not np.any(t))
    if not use_azimuth:
        return t, False
    az = np.arctan2(scan["y"].astype(np.float64), scan["x"].astype(np.float64))
    return sensor.time_from_azimuth(az), True


def motion_per_period(T_prev_cur: np.ndarray, dt_s: float, period_s: float) -> np.ndarray:
    """Constant-velocity motion over one ``period_s`` from a motion ``T_prev_cur`` that took ``dt_s``."""
    if dt_s <= 0:
        return np.eye(4)
    if abs(dt_s - period_s) < 1e-9:
        return T_prev_cur
    return se3_exp(se3_log(T_prev_cur) * (period_s / dt_s))


def deskew_points(xyz: np.ndarray, time_s: np.ndarray, T_motion: np.ndarray, period_s: float,
                  reference: float = 0.0) -> np.ndarray:
    """(N, 3) points moved into the lidar frame at ``stamp + reference * period`` (metres).

    ``reference`` 0 is the scan stamp (LOAM), 0.5 the middle of the sweep.
    """
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    if len(xyz) == 0:
        return xyz
    s = np.asarray(time_s, dtype=np.float64).reshape(-1) / period_s - reference
    # Exactly interpolate_motion's Exp(s Log R) x + s t, as Rodrigues' formula on the points (no (N, 3, 3) stack:
    # 100 k points of a 64-beam sweep took 40 ms that way).
    phi = so3_log(np.asarray(T_motion, dtype=np.float64)[:3, :3])
    out = xyz + s[:, None] * np.asarray(T_motion, dtype=np.float64)[:3, 3][None, :]
    theta = float(np.linalg.norm(phi))
    if theta < 1e-12:
        return out
    k = phi / theta
    a = s * theta
    c, sn = np.cos(a)[:, None], np.sin(a)[:, None]
    kx = np.cross(k[None, :], xyz)
    kdx = (xyz @ k)[:, None]
    return out + xyz * (c - 1.0) + kx * sn + k[None, :] * kdx * (1.0 - c)


def reference_to_stamp(T_motion: np.ndarray, reference: float) -> np.ndarray:
    """(4, 4) T_ref_stamp: the lidar pose at the stamp in the frame at ``stamp + reference * period``."""
    R, t = interpolate_motion(T_motion, np.array([-reference]))
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R[0], t[0]
    return T
