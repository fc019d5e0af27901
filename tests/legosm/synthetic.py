"""Analytic ray casting of box worlds for tests with known answers (numpy only, no MuJoCo).

A world is a room (the inside of an axis-aligned box) plus solid axis-aligned boxes, world
frame z up. ``cast`` fires the sensor's beams column by column from poses that may move
during the sweep, so scans are distorted exactly as a real spinning LiDAR's.
"""
from __future__ import annotations

import numpy as np

from legosm.lie import interpolate_motion
from legosm.sensors import SensorSpec
from legosm.types import make_scan

ROOM = (np.array([-12.0, -4.0, -0.8]), np.array([12.0, 4.0, 2.2]))
BOXES = [  # (min, max) corners: pillars, cabinets, a door frame, a low box
    (np.array([3.0, 3.2, -0.8]), np.array([3.4, 4.0, 2.2])),
    (np.array([-5.0, -4.0, -0.8]), np.array([-4.4, -3.3, 1.2])),
    (np.array([6.5, -4.0, -0.8]), np.array([7.3, -3.5, 0.7])),
    (np.array([-8.0, 2.9, -0.8]), np.array([-7.2, 4.0, 1.8])),
    (np.array([9.0, -1.0, -0.8]), np.array([9.6, 0.2, 0.4])),
    (np.array([-2.0, 3.5, 0.5]), np.array([0.5, 4.0, 1.0])),
    (np.array([0.0, -4.0, -0.8]), np.array([0.15, -3.6, 2.2])),
]


def _slab(o, d, lo, hi):
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1, t2 = (lo - o) * inv, (hi - o) * inv
    return np.nanmax(np.minimum(t1, t2), axis=-1), np.nanmin(np.maximum(t1, t2), axis=-1)


def cast(sensor: SensorSpec, T_world_lidar: np.ndarray, motion: np.ndarray | None = None,
         room=ROOM, boxes=BOXES, noise_m: float = 0.0, seed: int = 0) -> np.ndarray:
    """A Scan (lidar frame at each point's own time) of the world from ``T_world_lidar`` at the stamp.

    ``motion`` is the lidar motion over one period (pose at stamp + period in the stamp frame);
    column k fires at sensor.column_times()[k]. Ranges outside the sensor's limits are dropped.
    """
    dirs = sensor.beam_directions()  # (C, R, 3) lidar frame
    C, R = dirs.shape[:2]
    times = sensor.column_times()
    if motion is None:
        Rs, ts = np.broadcast_to(np.eye(3), (C, 3, 3)), np.zeros((C, 3))
    else:
        Rs, ts = interpolate_motion(motion, times / sensor.period_s)
    Rw = T_world_lidar[:3, :3] @ Rs                      # (C, 3, 3) world_R_lidar(t)
    ow = ts @ T_world_lidar[:3, :3].T + T_world_lidar[:3, 3]  # (C, 3)
    dw = np.einsum("cij,crj->cri", Rw, dirs)            # (C, R, 3)
    o = np.broadcast_to(ow[:, None, :], dw.shape)
    _, t_exit = _slab(o, dw, *room)
    t = t_exit
    for lo, hi in boxes:
        tn, tf = _slab(o, dw, lo, hi)
        hit = (tn <= tf) & (tn > 1e-6)
        t = np.where(hit & (tn < t), tn, t)
    if noise_m:
        t = t + np.random.default_rng(seed).normal(0.0, noise_m, t.shape)
    keep = (t >= sensor.min_range_m) & (t <= sensor.max_range_m)
    xyz = dirs * t[..., None]  # in the lidar frame of each column's own time
    ring = np.broadcast_to(np.arange(R), (C, R))
    tt = np.broadcast_to(times[:, None], (C, R))
    return make_scan(xyz[keep], ring=ring[keep], time=tt[keep].astype(np.float32))


def street(length_m: float = 120.0, seed: int = 3):
    """(room, boxes) of a 14 m wide, 7.8 m high street of ``length_m`` along +x from x = -30 m, both sides lined
    with random boxes (parked cars, pillars, doorways) every 9 m: a drive at car speed."""
    rng = np.random.default_rng(seed)
    room = (np.array([-30.0, -7.0, -1.8]), np.array([length_m, 7.0, 6.0]))
    boxes = []
    for x in np.arange(-20.0, length_m - 10.0, 9.0):
        for side in (-1.0, 1.0):
            x0, w, d, h = x + rng.uniform(0, 6), rng.uniform(0.3, 2.5), rng.uniform(0.3, 1.5), rng.uniform(0.5, 4.0)
            y0 = side * 7.0
            boxes.append((np.array([x0, min(y0, y0 - side * d), -1.8]),
                          np.array([x0 + w, max(y0, y0 - side * d), -1.8 + h])))
    return room, boxes
