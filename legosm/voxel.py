"""Voxel-grid downsampling (PCL VoxelGrid semantics: one centroid per occupied voxel).

The hot path of mapping, SegMatch's local map and the map keyframes, as numba kernels that give the bytes of
the plain numpy formulation (``np.unique`` on the voxel keys, then ``np.bincount`` sums in input order; the
reference is in ``tests/legosm/test_voxel.py``): voxel keys in one pass, the occupied voxels found with an
open-addressing hash and sorted (``M`` unique keys instead of sorting all ``N``), the sums accumulated point by
point in input order.
"""
from __future__ import annotations

import numba
import numpy as np

__all__ = ["voxel_downsample", "voxel_keys", "voxel_centroids"]


@numba.njit(cache=True, nogil=True)
def _keys(xyz, leaf):  # pragma: no cover - compiled
    n = xyz.shape[0]
    ijk = np.empty((n, 3), dtype=np.int64)
    lo = np.full(3, np.iinfo(np.int64).max, dtype=np.int64)
    hi = np.full(3, np.iinfo(np.int64).min, dtype=np.int64)
    for i in range(n):
        for c in range(3):
            v = np.int64(np.floor(xyz[i, c] / leaf))
            ijk[i, c] = v
            if v < lo[c]:
                lo[c] = v
            if v > hi[c]:
                hi[c] = v
    d1 = hi[1] - lo[1] + 1
    d2 = hi[2] - lo[2] + 1
    keys = np.empty(n, dtype=np.int64)
    for i in range(n):
        keys[i] = ((ijk[i, 0] - lo[0]) * d1 + (ijk[i, 1] - lo[1])) * d2 + (ijk[i, 2] - lo[2])
    return keys


@numba.njit(cache=True, nogil=True)
def _unique_inverse(keys):  # pragma: no cover - compiled
    """(sorted unique keys, inverse (N,), counts) as np.unique(keys, return_inverse=True, return_counts=True)."""
    n = keys.shape[0]
    size = 1
    while size < 2 * n:
        size *= 2
    mask = size - 1
    table_key = np.empty(size, dtype=np.int64)
    table_id = np.full(size, -1, dtype=np.int64)
    first = np.empty(n, dtype=np.int64)  # provisional id (order of first appearance) per point
    uniq = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        k = keys[i]
        h = (k * np.int64(-7046029254386353131)) & mask  # multiplicative hash (wraps)
        while True:
            t = table_id[h]
            if t < 0:
                table_id[h] = m
                table_key[h] = k
                uniq[m] = k
                first[i] = m
                m += 1
                break
            if table_key[h] == k:
                first[i] = t
                break
            h = (h + 1) & mask
    uniq = uniq[:m]
    order = np.argsort(uniq)
    rank = np.empty(m, dtype=np.int64)
    for r in range(m):
        rank[order[r]] = r
    inv = np.empty(n, dtype=np.int64)
    counts = np.zeros(m, dtype=np.int64)
    for i in range(n):
        r = rank[first[i]]
        inv[i] = r
        counts[r] += 1
    return uniq[order], inv, counts


@numba.njit(cache=True, nogil=True)
def _means(values, inv, counts):  # pragma: no cover - compiled
    """Per-voxel mean of each column of ``values`` (N, C): sums in input order, then / counts (np.bincount)."""
    m = counts.shape[0]
    out = np.zeros((m, values.shape[1]))
    for i in range(values.shape[0]):
        r = inv[i]
        for c in range(values.shape[1]):
            out[r, c] += values[i, c]
    for r in range(m):
        for c in range(values.shape[1]):
            out[r, c] = out[r, c] / counts[r]
    return out


def voxel_keys(xyz: np.ndarray, leaf_m: float) -> np.ndarray:
    """(N,) int64 key of the voxel of edge ``leaf_m`` (metres) holding each point (dense over the points' box)."""
    xyz = np.ascontiguousarray(xyz, dtype=np.float64).reshape(-1, 3)
    if len(xyz) == 0:
        return np.zeros(0, dtype=np.int64)
    return _keys(xyz, float(leaf_m))


def voxel_centroids(xyz: np.ndarray, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sorted unique keys (M,), centroid of each key's points (M, 3)) for points ``xyz`` (N, 3) with voxel keys
    ``keys`` (N,): ``np.unique(keys)`` and :func:`voxel_downsample` with those keys, in one pass."""
    xyz = np.ascontiguousarray(xyz, dtype=np.float64).reshape(-1, 3)
    if len(xyz) == 0:
        return np.zeros(0, dtype=np.int64), xyz
    uniq, inv, counts = _unique_inverse(np.ascontiguousarray(keys, dtype=np.int64).reshape(-1))
    return uniq, _means(xyz, inv, counts)


def voxel_downsample(xyz: np.ndarray, leaf_m: float, *extra: np.ndarray) -> tuple[np.ndarray, ...] | np.ndarray:
    """Centroid of the points in each occupied voxel, ordered by voxel key.

    ``extra`` arrays (N,) or (N, k) are averaged the same way and returned after the centroids. With voxel keys of
    your own (other voxels, e.g. world-fixed ones), use :func:`voxel_centroids`.
    """
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    if len(xyz) == 0:
        return (xyz, *[np.asarray(e)[:0] for e in extra]) if extra else xyz
    _, inv, counts = _unique_inverse(voxel_keys(xyz, leaf_m))

    def mean(v):
        v = np.asarray(v, dtype=np.float64)
        flat = np.ascontiguousarray(v.reshape(len(v), -1))
        return _means(flat, inv, counts).reshape((len(counts),) + v.shape[1:])

    centroids = mean(xyz)
    if not extra:
        return centroids
    return (centroids, *[mean(e) for e in extra])
