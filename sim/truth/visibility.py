"""Which truth cells the sensor could observe: the real beam geometry cast in 3-D through the static world.

A cell of the truth grid is **observable** when some beam of the sensor, fired from the true pose of a map
keyframe (the only scans the map is built from), ends on static, non-ground geometry

* at a range the map keeps: ``[max(sensor.min_range_m, projection.min_range_m), min(sensor.max_range_m,
  maps.max_range_m)]`` (a return closer than the range image's 1 m cut never reaches the map),
* at a height above that cell's local floor inside the grid's band, and
* in that cell (the hit point nudged 1 mm along the beam, onto the solid side, as the truth grid attributes a
  surface to the cell behind it).

The beams are the sensor's own: every ring's elevation (so its vertical field of view) times every column's
azimuth, each column fired from the true 6-DoF pose at its own firing time (pitch and roll on a grade or a bump
included, the sweep's motion too). Occlusion is 3-D and exact: Embree's first hit over every static triangle,
floors, ceilings and the ground-class geometry included (a speed bump shadows the wall behind it for the low rings). Cells no beam could
reach (a face against a wall, a slot under a car, a wall behind a parked car, the part of a band below the
lowest ring's shadow, a wheel stop face in a bump's shadow, anything beyond the range) are neither hits nor
misses of the built grid.

The sensor's noise and dropouts are left out (they change where a return lands by centimetres, not whether the
surface was in view), and so are the moving objects: a cell a person hid from every keyframe that could see it
still counts (11 of 2112 cells in the CI crowd). ``tests/integration/test_dynamic_filtering_short.py`` checks the
model against the simulator's own scans of the same keyframes: every in-band static return falls within a cell
of an observable cell, and all but those hidden cells lie within a cell of a return.
"""
from __future__ import annotations

import numpy as np

from legosm.io.mapserver import OccupancyGrid
from legosm.sensors import SensorSpec

__all__ = ["beam_directions", "column_poses", "observable_cells"]

_NUDGE_M = 1e-3
_RAYS_PER_CALL = 1 << 20


def beam_directions(sensor: SensorSpec) -> np.ndarray:
    """(rings * columns, 3) unit beam directions in the lidar frame (x forward, y left, z up)."""
    el = np.deg2rad(np.asarray(sensor.elevations_deg, dtype=np.float64))[:, None]
    az = np.asarray(sensor.column_azimuths(), dtype=np.float64)[None, :]
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.broadcast_to(np.sin(el), (el.size, az.size))],
                    axis=-1).reshape(-1, 3)


def column_poses(trajectory, stamps, sensor: SensorSpec) -> np.ndarray:
    """(K, columns, 4, 4) true T_world_lidar of every column of the sweeps starting at ``stamps`` (K,), from a
    :class:`legosm.types.Trajectory` (ground truth)."""
    from legosm.types import interpolate_poses

    t = (np.asarray(stamps, dtype=np.float64)[:, None] + sensor.column_times()[None, :]).ravel()
    t = np.clip(t, trajectory.stamps[0], trajectory.stamps[-1])
    return interpolate_poses(trajectory.stamps, trajectory.poses, t).reshape(len(stamps), sensor.columns, 4, 4)


def observable_cells(world, grid: OccupancyGrid, floor_z: np.ndarray, sensor: SensorSpec, poses: np.ndarray,
                     band_m, max_range_m: float | None = None, min_range_m: float | None = None) -> np.ndarray:
    """(H, W) bool over ``grid``: the cells some beam could observe in the band ``band_m`` above ``floor_z``
    (H, W) (module docstring). ``poses``: true T_world_lidar per sweep and column (K, columns, 4, 4, see
    :func:`column_poses`) or one per sweep (K, 4, 4). ``max_range_m`` / ``min_range_m`` narrow the sensor's range
    to the map's own cuts (``maps.max_range_m``; the range image's ``projection.min_range_m``)."""
    from sim.sensor.lidar import embree_scene
    from sim.truth.grid import _geometry

    geo = _geometry(world)
    scene, off = embree_scene(geo.tris)
    static = ~geo.ground
    dirs_l = beam_directions(sensor).reshape(sensor.rings, sensor.columns, 3)
    lo_r = float(max(sensor.min_range_m, min_range_m or 0.0))
    hi_r = float(sensor.max_range_m if max_range_m is None else min(sensor.max_range_m, max_range_m))
    lo, hi = float(band_m[0]), float(band_m[1])
    h, w = grid.shape
    out = np.zeros(h * w, dtype=bool)
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim == 3:
        poses = np.broadcast_to(poses[:, None], (len(poses), sensor.columns, 4, 4))
    per = max(1, _RAYS_PER_CALL // dirs_l[..., 0].size)
    for k0 in range(0, len(poses), per):
        P = poses[k0:k0 + per]  # (k, C, 4, 4)
        d = np.einsum("kcij,rcj->krci", P[:, :, :3, :3], dirs_l).reshape(-1, 3)
        o = np.broadcast_to(P[:, None, :, :3, 3], (len(P), sensor.rings, sensor.columns, 3)).reshape(-1, 3)
        res = scene.run((o - off).astype(np.float32), d.astype(np.float32), None, "INTERSECT", 1)
        t, prim = res["tfar"].astype(np.float64), res["primID"].astype(np.int64)
        ok = prim >= 0
        ok[ok] = static[prim[ok]]
        ok &= (t >= lo_r) & (t <= hi_r)
        p = o[ok] + d[ok] * (t[ok] + _NUDGE_M)[:, None]
        ij = grid.world_to_cell(p[:, :2])
        inside = (ij[:, 0] >= 0) & (ij[:, 0] < h) & (ij[:, 1] >= 0) & (ij[:, 1] < w)
        ij, p = ij[inside], p[inside]
        rel = p[:, 2] - floor_z[ij[:, 0], ij[:, 1]]
        band = (rel >= lo) & (rel <= hi)
        out[ij[band, 0] * w + ij[band, 1]] = True
    return out.reshape(h, w)
