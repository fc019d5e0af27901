"""The 2-D occupancy grid, projected from the OctoMap in the robot's height band above the local floor.

* **Local floor** (:class:`FloorMap`): per cell, the mean height of the ground points (GPF)
  in it; a cell without ground (under a car, on a walkway's top) takes the nearest ground cell's
  value, or the median floor of the nearest 0.5 m block with ground where that lies more than
  5 cm lower (a grade or a bump changes less over a block): a few floor
  points on a kerb's edge must not lift the floor of the whole walkway behind it out of the band
  (parking garage: walkway recall 0.40 -> 0.99).
* A cell is **occupied** when an occupied leaf voxel's centre lies in the band
  ``[floor + band_m[0], floor + band_m[1]]`` over it, **free** when not occupied and either a
  free leaf overlaps the band over it (a ray crossed it) or the floor was seen in it (ground
  points), **unknown** otherwise. Pruned leaves larger than one cell cover all their cells.

Same convention as every legosm grid (:mod:`legosm.io.mapserver`): world frame, lattice-aligned
origin, ``data[i, j]`` row i along +y, column j along +x.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legosm.io.mapserver import FREE, OCCUPIED, UNKNOWN, OccupancyGrid, snap_origin

__all__ = ["FloorMap", "floor_map", "project_grid", "band_boxes"]


@dataclass
class FloorMap:
    """Local floor height ``z`` (H, W) float64 per cell and ``seen`` (H, W) bool (ground points in the cell)."""

    z: np.ndarray
    seen: np.ndarray
    resolution: float
    origin_xy: np.ndarray

    def cells(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(i, j, inside) of world points (N, 2)."""
        ij = np.floor((np.asarray(xy, dtype=np.float64).reshape(-1, 2) - self.origin_xy) / self.resolution)
        i, j = ij[:, 1].astype(np.int64), ij[:, 0].astype(np.int64)
        h, w = self.z.shape
        inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        return i, j, inside

    def height_above(self, xyz: np.ndarray) -> np.ndarray:
        """Height (m) of world points above the local floor (NaN outside the grid)."""
        xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
        i, j, inside = self.cells(xyz[:, :2])
        out = np.full(len(xyz), np.nan)
        out[inside] = xyz[inside, 2] - self.z[i[inside], j[inside]]
        return out


def floor_map(ground_xyz: np.ndarray, extent_xyz: np.ndarray, resolution: float, margin_m: float = 0.5) -> FloorMap:
    """The local floor over the xy extent of ``extent_xyz`` (+ ``margin_m``), from ground points (N, 3)."""
    from scipy import ndimage

    from legosm.errors import MapError

    ground_xyz = np.asarray(ground_xyz, dtype=np.float64).reshape(-1, 3)
    if len(ground_xyz) == 0:
        raise MapError("no ground points: the floor cannot be fitted, so no height band exists for the grid")
    ext = np.concatenate([np.asarray(extent_xyz, dtype=np.float64).reshape(-1, 3)[:, :2], ground_xyz[:, :2]])
    origin = snap_origin(ext.min(axis=0) - margin_m, resolution)
    w, h = np.ceil((ext.max(axis=0) + margin_m - origin) / resolution - 1e-9).astype(int)
    if w * h > 100_000_000:
        raise MapError(f"grid of {w} x {h} cells at {resolution} m is too large; use a coarser maps.grid.resolution_m")
    fm = FloorMap(np.zeros((h, w)), np.zeros((h, w), dtype=bool), float(resolution), origin)
    i, j, _ = fm.cells(ground_xyz[:, :2])
    flat = i * w + j
    cnt = np.bincount(flat, minlength=h * w)
    zsum = np.bincount(flat, weights=ground_xyz[:, 2], minlength=h * w)
    seen = (cnt > 0).reshape(h, w)
    z = np.where(seen, zsum.reshape(h, w) / np.maximum(cnt.reshape(h, w), 1), 0.0)
    _, (ii, jj) = ndimage.distance_transform_edt(~seen, return_indices=True)
    fill = z[ii, jj]
    block = _block_floor(z, seen, resolution)
    fill = np.where(fill - block > _KERB_M, block, fill)
    fm.z, fm.seen = np.where(seen, z, fill), seen
    return fm


_KERB_M = 0.05  # the nearest cell lies this much above its block's median: it is a kerb's edge, not the floor


def _block_floor(z: np.ndarray, seen: np.ndarray, resolution: float, block_m: float = 0.5) -> np.ndarray:
    """(H, W): per cell, the median floor height of the nearest ``block_m`` block holding seen cells (a block's
    median ignores a drain channel or a kerb's edge inside it; a grade moves it by a block's rise only)."""
    from scipy import ndimage

    h, w = z.shape
    b = max(1, int(round(block_m / resolution)))
    hb, wb = -(-h // b), -(-w // b)
    ii, jj = np.nonzero(seen)
    blk = (ii // b) * wb + jj // b
    order = np.lexsort((z[ii, jj], blk))
    blk_s, z_s = blk[order], z[ii, jj][order]
    starts = np.flatnonzero(np.r_[True, blk_s[1:] != blk_s[:-1]])
    counts = np.diff(np.r_[starts, len(blk_s)])
    med = np.zeros(hb * wb)
    has = np.zeros(hb * wb, dtype=bool)
    med[blk_s[starts]] = z_s[starts + (counts - 1) // 2]
    has[blk_s[starts]] = True
    _, (bi, bj) = ndimage.distance_transform_edt(~has.reshape(hb, wb), return_indices=True)
    near = med.reshape(hb, wb)[bi, bj]
    return np.repeat(np.repeat(near, b, axis=0), b, axis=1)[:h, :w]


def band_boxes(floor: FloorMap, band_m: tuple[float, float], tile_m: float = 4.0) -> np.ndarray:
    """(B, 6) boxes [x0 y0 z0 x1 y1 z1] that cover the height band over the floor, one per ``tile_m`` tile
    (its floor's min + low .. max + high), so the octree is read only where the grid looks."""
    h, w = floor.z.shape
    n = max(1, int(round(tile_m / floor.resolution)))
    out = []
    for i0 in range(0, h, n):
        for j0 in range(0, w, n):
            z = floor.z[i0:i0 + n, j0:j0 + n]
            x0, y0 = floor.origin_xy + np.array([j0, i0]) * floor.resolution
            x1, y1 = floor.origin_xy + np.array([min(j0 + n, w), min(i0 + n, h)]) * floor.resolution
            out.append([x0, y0, z.min() + band_m[0], x1 - 1e-6, y1 - 1e-6, z.max() + band_m[1]])
    return np.asarray(out, dtype=np.float64)


def project_grid(leaves, floor: FloorMap, band_m: tuple[float, float]) -> OccupancyGrid:
    """The occupancy grid of octree ``leaves`` (:class:`~legosm.maps.octomap.OctreeLeaves`) over ``floor``."""
    res = floor.resolution
    h, w = floor.z.shape
    occ = np.zeros(h * w, dtype=bool)
    free = np.zeros(h * w, dtype=bool)
    lo, hi = float(band_m[0]), float(band_m[1])
    m = np.maximum(np.rint(leaves.size / res).astype(np.int64), 1)
    for mm in np.unique(m):
        sel = m == mm
        c, occupied = leaves.center[sel], leaves.occupied[sel]
        half = 0.5 * mm * res
        # lower-left cell of each leaf, then every cell it covers
        base = np.floor((c[:, :2] - half - floor.origin_xy) / res + 0.5).astype(np.int64)
        off = np.stack(np.meshgrid(np.arange(mm), np.arange(mm), indexing="ij"), axis=-1).reshape(-1, 2)
        jj = (base[:, None, 0] + off[None, :, 0]).ravel()
        ii = (base[:, None, 1] + off[None, :, 1]).ravel()
        zc = np.repeat(c[:, 2], len(off))
        oc = np.repeat(occupied, len(off))
        inside = (ii >= 0) & (ii < h) & (jj >= 0) & (jj < w)
        ii, jj, zc, oc = ii[inside], jj[inside], zc[inside], oc[inside]
        rel = zc - floor.z[ii, jj]
        flat = ii * w + jj
        if mm == 1:
            in_band = (rel >= lo) & (rel <= hi)
        else:
            in_band = (rel + half > lo) & (rel - half < hi)
        occ[flat[in_band & oc]] = True
        free[flat[in_band & ~oc]] = True
    occ = occ.reshape(h, w)
    free = (free.reshape(h, w) | floor.seen) & ~occ
    data = np.full((h, w), UNKNOWN, dtype=np.int8)
    data[free] = FREE
    data[occ] = OCCUPIED
    return OccupancyGrid(data=data, resolution=res, origin_xy=floor.origin_xy.copy())
