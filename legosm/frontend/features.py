"""Curvature features of a segmented cloud (LeGO-LOAM featureAssociation, ALGORITHM §3).

Indices refer to the :class:`~legosm.frontend.segmentation.SegmentedCloud`; coordinates are
in the lidar frame (REP-103), metres; times in seconds since the scan stamp.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from legosm.config import FeatureConfig
from legosm.errors import ScanError
from legosm.frontend.segmentation import CURVATURE_MARGIN, SegmentedCloud

__all__ = ["Features", "extract_features", "curvature", "sector_bounds"]

#: A neighbour exclusion stops at a column gap larger than this (LeGO-LOAM's hard-coded 10).
NEIGHBOUR_MAX_COLUMN_GAP = 10
#: Neighbours excluded on each side of a picked feature (LeGO-LOAM's 5).
NEIGHBOUR_SPAN = 5


@dataclass(frozen=True)
class Features:
    """Edge and planar features of one scan; index arrays point into the SegmentedCloud."""

    curvature: np.ndarray  # (N,) float64 over the segmented cloud, m^2 (0 outside ring ranges)
    sharp: np.ndarray  # (a,) int64 indices into the SegmentedCloud
    less_sharp: np.ndarray  # (b,) int64 indices, includes the sharp ones
    flat: np.ndarray  # (c,) int64 indices (ground points only)
    less_flat_xyz: np.ndarray  # (d, 3) float64 voxel centroids of the non-edge sector points, per ring
    less_flat_time_s: np.ndarray  # (d,) float64 mean time of the points in each voxel
    less_flat_ring: np.ndarray  # (d,) int32
    less_flat_ground: np.ndarray  # (d,) bool: the voxel holds ground points (ground and other points never share one)


def _in_ranges(cloud: SegmentedCloud) -> np.ndarray:
    """(N,) bool: the point lies in its ring's range [ring_start, ring_end)."""
    n = len(cloud.range_m)
    delta = np.zeros(n + 1, dtype=np.int64)
    s = np.asarray(cloud.ring_start, dtype=np.int64)
    e = np.asarray(cloud.ring_end, dtype=np.int64)
    ok = e > s
    np.add.at(delta, s[ok], 1)
    np.add.at(delta, e[ok], -1)
    return np.cumsum(delta[:n]) > 0


def curvature(cloud: SegmentedCloud) -> np.ndarray:
    """(N,) c_i = (sum_{k=-5..5, k!=0} r_{i+k} - 10 r_i)^2 (m^2) inside the ring ranges, else 0."""
    return _curvature(np.asarray(cloud.range_m, dtype=np.float64), _in_ranges(cloud))


def _curvature(r: np.ndarray, in_range: np.ndarray) -> np.ndarray:
    w = CURVATURE_MARGIN
    c = np.zeros(len(r))
    if len(r) < 2 * w + 1:
        return c
    kernel = np.ones(2 * w + 1)
    kernel[w] = -2.0 * w
    c[w:len(r) - w] = np.convolve(r, kernel, mode="valid") ** 2
    c[~in_range] = 0.0
    return c


def sector_bounds(ring_start: np.ndarray, ring_end: np.ndarray, sectors: int) -> tuple[np.ndarray, np.ndarray]:
    """(R, sectors) int64 inclusive index bounds sp, ep of each ring sector, LeGO-LOAM style.

    With S = ring_start and E = ring_end - 1 (inclusive): sp_j = (S (n - j) + E j) // n and
    ep_j = (S (n - 1 - j) + E (j + 1)) // n - 1. All terms are >= 0, so // equals C++'s
    truncating division. The sectors tile S .. E - 1: as in LeGO-LOAM the last point E is in
    none, and a sector with sp >= ep (one point or less) is skipped by the caller.
    """
    S = np.asarray(ring_start, dtype=np.int64)[:, None]
    E = np.asarray(ring_end, dtype=np.int64)[:, None] - 1
    n = int(sectors)
    j = np.arange(n, dtype=np.int64)[None, :]
    sp = (S * (n - j) + E * j) // n
    ep = (S * (n - 1 - j) + E * (j + 1)) // n - 1
    empty = (E < S) | (sp >= ep)
    sp = np.where(empty, 0, sp)
    ep = np.where(empty, -1, ep)
    return sp, ep


def _excluded(cloud: SegmentedCloud, cfg: FeatureConfig, in_range: np.ndarray) -> np.ndarray:
    """(N,) bool: occluded or parallel-beam points, tested at i inside the ring ranges."""
    r = np.asarray(cloud.range_m, dtype=np.float64)
    n = len(r)
    out = np.zeros(n, dtype=bool)
    if n < 2:
        return out
    i_ok = in_range.copy()
    i_ok[-1] = False  # needs i + 1
    i_ok[0] = False  # needs i - 1
    col = np.asarray(cloud.col, dtype=np.int64)
    d_next = np.zeros(n)
    d_next[:-1] = r[1:] - r[:-1]  # r_{i+1} - r_i
    gap = np.zeros(n, dtype=np.int64)
    gap[:-1] = np.abs(col[1:] - col[:-1])
    near = i_ok & (gap < cfg.occlusion_max_column_gap)
    farther = near & (-d_next > cfg.occlusion_m)  # r_i - r_{i+1} > occ: exclude i-5 .. i
    closer = near & ~farther & (d_next > cfg.occlusion_m)  # r_{i+1} - r_i > occ: exclude i+1 .. i+6
    span = NEIGHBOUR_SPAN
    for k in range(span + 1):
        out[:n - k] |= farther[k:]  # i - k for k = 0..5
        out[k + 1:] |= closer[:n - k - 1]  # i + 1 + k for k = 0..5
    d_prev = np.zeros(n)
    d_prev[1:] = np.abs(r[1:] - r[:-1])  # |r_i - r_{i-1}|
    thr = cfg.parallel_ratio * r
    out |= i_ok & (d_prev > thr) & (np.abs(d_next) > thr)
    return out


@numba.njit(cache=True, nogil=True)
def _mark_neighbours(ind, picked, col, span, max_gap):  # pragma: no cover - compiled
    n = len(picked)
    for l in range(1, span + 1):
        k = ind + l
        if k >= n or abs(col[k] - col[k - 1]) > max_gap:
            break
        picked[k] = True
    for l in range(1, span + 1):
        k = ind - l
        if k < 0 or abs(col[k] - col[k + 1]) > max_gap:
            break
        picked[k] = True


@numba.njit(cache=True, nogil=True)
def _select(order, length, curv, picked, ground, col, edge_thr, surf_thr, n_sharp, n_less, n_flat,
            span, max_gap):  # pragma: no cover - compiled
    """Sequential per-sector picking; returns (label, sharp, less_sharp, flat).

    order[s, :length[s]]: the point indices of sector s by ascending curvature.
    label: 2 sharp, 1 less-sharp, -1 flat, 0 none; ``picked`` is updated in place.
    """
    n = len(curv)
    label = np.zeros(n, dtype=np.int8)
    sharp = np.empty(n, dtype=np.int64)
    less = np.empty(n, dtype=np.int64)
    flat = np.empty(n, dtype=np.int64)
    ns = 0
    nl = 0
    nf = 0
    for s in range(order.shape[0]):
        m = length[s]
        count = 0
        for k in range(m - 1, -1, -1):
            ind = order[s, k]
            if picked[ind] or not curv[ind] > edge_thr or ground[ind]:
                continue
            count += 1
            if count <= n_sharp:
                label[ind] = 2
                sharp[ns] = ind
                ns += 1
                less[nl] = ind
                nl += 1
            elif count <= n_less:
                label[ind] = 1
                less[nl] = ind
                nl += 1
            else:
                break
            picked[ind] = True
            _mark_neighbours(ind, picked, col, span, max_gap)
        if n_flat <= 0:
            continue
        count = 0
        for k in range(m):
            ind = order[s, k]
            if picked[ind] or not curv[ind] < surf_thr or not ground[ind]:
                continue
            label[ind] = -1
            flat[nf] = ind
            nf += 1
            count += 1
            if count >= n_flat:
                break
            picked[ind] = True
            _mark_neighbours(ind, picked, col, span, max_gap)
    return label, sharp[:ns], less[:nl], flat[:nf]


def _sector_orders(c: np.ndarray, sp: np.ndarray, ep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(S, Lmax) point indices of each non-empty sector by ascending curvature, and (S,) lengths.

    One row-wise argsort of a padded (sector x slot) int64 table. The key is the curvature's IEEE
    bit pattern (ordered like the value, as c >= 0) with its lowest mantissa bits replaced by the
    slot, so keys are unique: equal curvatures (to ~1e-12 relative) keep index order on any sort.
    """
    ok = ep > sp
    a, b = sp[ok], ep[ok]
    if len(a) == 0:
        return np.zeros((0, 0), dtype=np.int64), np.zeros(0, dtype=np.int64)
    length = b - a + 1
    width = int(length.max())
    slot = np.arange(width, dtype=np.int64)
    idx = a[:, None] + slot[None, :]
    bits = max(1, (width - 1).bit_length())
    cbits = (np.ascontiguousarray(c, dtype=np.float64).view(np.int64) >> bits) << bits
    key = np.where(idx > b[:, None], np.iinfo(np.int64).max, cbits[np.minimum(idx, len(c) - 1)] | slot[None, :])
    order = np.take_along_axis(idx, np.argsort(key, axis=1), axis=1)
    return np.ascontiguousarray(order), length


@numba.njit(cache=True, nogil=True)
def _voxel_keys(xyz, ring, inv_leaf):  # pragma: no cover - compiled
    """(N,) int64 voxel key ordered by (ring, z, y, x) voxel, and the key span as float (overflow test)."""
    n = xyz.shape[0]
    ijk = np.empty((n, 3), dtype=np.int64)
    lo = np.full(4, np.iinfo(np.int64).max)
    hi = np.full(4, np.iinfo(np.int64).min)
    for i in range(n):
        for a in range(3):
            v = np.int64(np.floor(xyz[i, a] * inv_leaf))
            ijk[i, a] = v
            lo[a] = min(lo[a], v)
            hi[a] = max(hi[a], v)
        lo[3] = min(lo[3], np.int64(ring[i]))
        hi[3] = max(hi[3], np.int64(ring[i]))
    sx, sy, sz = hi[0] - lo[0] + 1, hi[1] - lo[1] + 1, hi[2] - lo[2] + 1
    span = float(sx) * float(sy) * float(sz) * float(hi[3] - lo[3] + 1)
    key = np.empty(n, dtype=np.int64)
    for i in range(n):
        key[i] = (((ring[i] - lo[3]) * sz + (ijk[i, 2] - lo[2])) * sy + (ijk[i, 1] - lo[1])) * sx + (ijk[i, 0] - lo[0])
    return key, span


@numba.njit(cache=True, nogil=True)
def _voxel_mean(key, order, xyz, time_s, ring):  # pragma: no cover - compiled
    """Centroid, mean time and ring of each run of equal keys along ``order``."""
    n = len(order)
    out = np.zeros((n, 3))
    t = np.zeros(n)
    r = np.zeros(n, dtype=np.int32)
    cnt = np.zeros(n)
    m = -1
    for k in range(n):
        i = order[k]
        if k == 0 or key[i] != key[order[k - 1]]:
            m += 1
            r[m] = ring[i]
        out[m, 0] += xyz[i, 0]
        out[m, 1] += xyz[i, 1]
        out[m, 2] += xyz[i, 2]
        t[m] += time_s[i]
        cnt[m] += 1.0
    m += 1
    for j in range(m):
        out[j, 0] /= cnt[j]
        out[j, 1] /= cnt[j]
        out[j, 2] /= cnt[j]
        t[j] /= cnt[j]
    return out[:m], t[:m], r[:m]


def _voxel_average(xyz: np.ndarray, time_s: np.ndarray, ring: np.ndarray, leaf: float):
    """Per-ring voxel-grid centroids (PCL VoxelGrid: voxel = floor(p * (1 / leaf))), ordered by
    ring, then z, y, x voxel; with the mean time and the ring of each voxel."""
    if len(xyz) == 0:
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=np.int32)
    xyz = np.ascontiguousarray(xyz, dtype=np.float64)
    ring = np.ascontiguousarray(ring, dtype=np.int32)
    key, span = _voxel_keys(xyz, ring, 1.0 / leaf)
    if span >= 2.0 ** 62:  # a key would overflow: rank each axis first (slow, only for absurd leaves)
        ijk = np.floor(xyz * (1.0 / leaf)).astype(np.int64)
        ranks = [np.unique(k, return_inverse=True)[1].reshape(-1) for k in (ijk[:, 0], ijk[:, 1], ijk[:, 2])]
        key, _ = _voxel_keys(np.stack(ranks, axis=1).astype(np.float64), ring, 1.0)
    order = np.argsort(key)  # the order inside a voxel only changes the last bits of its sums
    return _voxel_mean(key, order, xyz, np.ascontiguousarray(time_s, dtype=np.float64), ring)


def extract_features(cloud: SegmentedCloud, cfg: FeatureConfig) -> Features:
    """Sharp / less-sharp edges (non-ground, largest curvature), flat surfaces (ground, smallest
    curvature) per ring sector, and the voxelised less-flat cloud (every sector point not picked as
    an edge), as LeGO-LOAM's featureAssociation. Thresholds compare the curvature in m^2.

    Each sector [sp, ep] (see :func:`sector_bounds`) is sorted whole (LeGO-LOAM sorts [sp, ep),
    leaving ep unsorted); curvature ties keep index order. Edges are taken from the largest
    curvature, flats from the smallest; each pick excludes its +-5 neighbours (a side stops at a
    column gap > 10), except the last flat pick of a sector, as in LeGO-LOAM.
    """
    n = len(cloud.range_m)
    s, e = np.asarray(cloud.ring_start), np.asarray(cloud.ring_end)
    if s.shape != e.shape or np.any((e > s) & ((s < 0) | (e > n))):
        raise ScanError(f"extract_features: ring ranges out of bounds for a cloud of {n} points")
    in_range = _in_ranges(cloud)
    c = _curvature(np.asarray(cloud.range_m, dtype=np.float64), in_range)
    picked = _excluded(cloud, cfg, in_range)
    sp, ep = sector_bounds(cloud.ring_start, cloud.ring_end, cfg.sectors)
    sp, ep = sp.reshape(-1), ep.reshape(-1)
    col = np.ascontiguousarray(cloud.col, dtype=np.int64)
    ground = np.ascontiguousarray(cloud.ground, dtype=np.bool_)
    order, length = _sector_orders(c, sp, ep)
    label, sharp, less, flat = _select(order, length, c, picked, ground, col, float(cfg.edge_threshold),
                                       float(cfg.surf_threshold), int(cfg.sharp_per_sector),
                                       int(cfg.less_sharp_per_sector), int(cfg.flat_per_sector),
                                       NEIGHBOUR_SPAN, NEIGHBOUR_MAX_COLUMN_GAP)
    # Sector membership: +1 at sp, -1 after ep (sectors are disjoint and sp < ep).
    ok = ep > sp
    delta = np.zeros(n + 1, dtype=np.int64)
    np.add.at(delta, sp[ok], 1)
    np.add.at(delta, ep[ok] + 1, -1)
    in_sector = np.cumsum(delta[:n]) > 0
    lf = np.flatnonzero(in_sector & (label <= 0))
    # Key voxels by (ring, ground) so ground voxels stay pure: odometry matches ground to ground.
    ring_ground = np.asarray(cloud.ring, dtype=np.int32)[lf] * 2 + ground[lf]
    lf_xyz, lf_t, lf_rg = _voxel_average(np.asarray(cloud.xyz, dtype=np.float64)[lf],
                                         np.asarray(cloud.time_s, dtype=np.float64)[lf],
                                         ring_ground, float(cfg.less_flat_leaf_m))
    return Features(curvature=c, sharp=sharp, less_sharp=less, flat=flat, less_flat_xyz=lf_xyz,
                    less_flat_time_s=lf_t, less_flat_ring=(lf_rg // 2).astype(np.int32),
                    less_flat_ground=(lf_rg % 2).astype(bool))
