"""The drivable floor: ground the robot could roll onto from the fitted floor, no step higher than ``step_m``.

GPF (:mod:`legosm.maps.ground_plane`) calls ground everything within ``distance_m`` (the paper's 0.12 m) of a
piece's plane. That takes the top of a 0.12 m wheel stop, a 0.15 m kerb or a raised walkway for floor, so they
vanish from the grid, whose band starts at 0.1 m. This pass keeps as ground only what is continuous with the
floor, cell by cell (world frame, metres):

0. GPF ground points on a steep planar surface (the local normal of their 12 nearest map points, when those
   span a plane, tilted more than ``_FACE_TILT_DEG`` from vertical: a kerb's or a wheel stop's face) are not
   floor; linear neighbourhoods (a far ring's arc on the floor) keep GPF's word;
1. per grid cell (``resolution_m``) of the GPF ground points, the **cell floor**: their lowest height;
2. **seeds**: cells within ``_SEED_RADIUS_M`` of the route whose floor lies within ``step_m`` / 2 of their GPF
   piece's plane (certainly floor: the robot drove there);
3. **growth**: a cell joins when an 8-neighbour has joined and their floors differ by at most ``step_m`` (a speed
   bump's flank rises 0.04 m per 5 cm cell, a wheel stop 0.12 m at once); a cell whose ground points span more
   than ``step_m`` in height (it holds a step's face: a kerb, a wheel stop's side) may join but passes the growth
   on to no neighbour, so a step climbed voxel by voxel up its face is still a step;
4. a ground point stays ground when its cell joined and it lies at most ``step_m`` above the cell floor (for a
   cell holding a face: above the floor of the neighbour it joined from, so the top of a kerb face is not floor); a point of a cell that never joined stays ground only when that cell lies
   no more than ``step_m`` above the nearest joined cell's floor (floor cut off by an unseen strip; a drain
   channel or a pit: not obstacles in the band above the floor).

Everything else GPF called ground is an obstacle surface (the top of a wheel stop, of a kerb, a walkway) and
goes to the OctoMap as such. One numba flood fill over the cells; the rest is vectorised numpy.
"""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["drivable_ground", "steep_faces"]

_SEED_RADIUS_M = 3.0
_FACE_TILT_DEG = 55.0  # a speed bump's flank: 39 deg
_FACE_K = 12
_PLANAR = 0.1  # middle / largest eigenvalue of a neighbourhood that spans a plane


def steep_faces(xyz: np.ndarray, query: np.ndarray) -> np.ndarray:
    """(M,) bool: points ``xyz[query]`` whose neighbourhood in ``xyz`` (N, 3) is planar and steeper than
    ``_FACE_TILT_DEG``."""
    from legosm.knn import KnnIndex
    from legosm.pca import neighbourhood_pca

    if len(query) == 0 or len(xyz) < _FACE_K:
        return np.zeros(len(query), dtype=bool)
    _, nb = KnnIndex(xyz).query(xyz[query], _FACE_K)
    _, lam, normal, _, _ = neighbourhood_pca(xyz[nb])
    planar = lam[:, 1] > _PLANAR * lam[:, 2]
    return planar & (np.abs(normal[:, 2]) < np.cos(np.radians(_FACE_TILT_DEG)))


@numba.njit(cache=True, nogil=True)
def _grow(floor, seen, flat, seed, step):  # pragma: no cover - compiled
    h, w = floor.shape
    joined = seed.copy()
    ref = floor.copy()
    stack = np.empty(h * w, dtype=np.int64)
    n = 0
    for i in range(h):
        for j in range(w):
            if joined[i, j] and flat[i, j]:
                stack[n] = i * w + j
                n += 1
    while n > 0:
        n -= 1
        i, j = stack[n] // w, stack[n] % w
        z = floor[i, j]
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                a, b = i + di, j + dj
                if a < 0 or a >= h or b < 0 or b >= w or joined[a, b] or not seen[a, b]:
                    continue
                if abs(floor[a, b] - z) <= step:
                    joined[a, b] = True
                    if not flat[a, b]:
                        ref[a, b] = z
                    if flat[a, b]:
                        stack[n] = a * w + b
                        n += 1
    return joined, ref


def drivable_ground(xyz: np.ndarray, ground: np.ndarray, plane_height: np.ndarray, resolution_m: float,
                    step_m: float, route_xyz: np.ndarray | None = None) -> np.ndarray:
    """(N,) bool: the GPF ``ground`` points of ``xyz`` (N, 3) that are drivable floor (module docstring).
    ``plane_height`` (N,): each point's signed height above its GPF piece's plane (m); ``route_xyz`` (K, 3): the
    sensor positions (None: seeds anywhere)."""
    from scipy import ndimage

    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    out = np.asarray(ground, dtype=bool).copy()
    idx = np.flatnonzero(out)
    out[idx[steep_faces(xyz, idx)]] = False
    idx = np.flatnonzero(out)
    if len(idx) == 0:
        return out
    p = xyz[idx]
    cell = np.floor(p[:, :2] / resolution_m).astype(np.int64)
    c0 = cell.min(axis=0)
    cell -= c0
    w, h = cell.max(axis=0) + 1
    flat = cell[:, 1] * w + cell[:, 0]
    floor = np.full(h * w, np.inf)
    np.minimum.at(floor, flat, p[:, 2])
    top = np.full(h * w, -np.inf)
    np.maximum.at(top, flat, p[:, 2])
    seen = np.isfinite(floor)
    # the plane height of each cell's lowest point: seeds are cells whose floor sits on the fitted plane
    lowest = np.full(h * w, -1, dtype=np.int64)
    order = np.lexsort((p[:, 2], flat))
    first = np.r_[True, flat[order][1:] != flat[order][:-1]]
    lowest[flat[order][first]] = order[first]
    seed = np.zeros(h * w, dtype=bool)
    has = lowest >= 0
    seed[has] = np.abs(np.asarray(plane_height, dtype=np.float64)[idx][lowest[has]]) <= 0.5 * step_m
    if route_xyz is not None and len(route_xyz):
        from scipy.spatial import cKDTree

        cells = np.flatnonzero(has)
        centre = (np.column_stack([cells % w, cells // w]) + c0 + 0.5) * resolution_m
        d, _ = cKDTree(np.asarray(route_xyz, dtype=np.float64).reshape(-1, 3)[:, :2]).query(centre, workers=-1)
        seed[cells[d > _SEED_RADIUS_M]] = False
    floor2, seen2 = np.where(seen, floor, 0.0).reshape(h, w), seen.reshape(h, w)
    level = (top - floor <= step_m).reshape(h, w)
    joined, ref = _grow(floor2, seen2, level, seed.reshape(h, w), float(step_m))
    if not joined.any():
        return out
    # cells that never joined: compare with the nearest joined cell's floor
    _, (ii, jj) = ndimage.distance_transform_edt(~joined, return_indices=True)
    near_floor = floor2[ii, jj].ravel()
    joined = joined.ravel()
    ref = np.where(joined, ref.ravel(), floor)
    low = joined[flat] | (floor[flat] <= near_floor[flat] + step_m)
    keep = low & (p[:, 2] <= ref[flat] + step_m)
    out[idx] = keep
    return out
