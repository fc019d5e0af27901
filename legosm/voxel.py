"""Voxel-grid downsampling (PCL VoxelGrid semantics: one centroid per occupied voxel)."""
from __future__ import annotations

import numpy as np

__all__ = ["voxel_downsample", "voxel_keys"]


def voxel_keys(xyz: np.ndarray, leaf_m: float) -> np.ndarray:
    """(N,) int64 key of the voxel of edge ``leaf_m`` (metres) holding each point."""
    ijk = np.floor(np.asarray(xyz, dtype=np.float64) / leaf_m).astype(np.int64)
    ijk -= ijk.min(axis=0)
    dims = ijk.max(axis=0) + 1
    return (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]


def voxel_downsample(xyz: np.ndarray, leaf_m: float, *extra: np.ndarray,
                     keys: np.ndarray | None = None) -> tuple[np.ndarray, ...] | np.ndarray:
    """Centroid of the points in each occupied voxel, ordered by voxel key.

    ``extra`` arrays (N,) or (N, k) are averaged the same way and returned after the
    centroids. ``keys`` may give precomputed voxel keys (e.g. to keep rings apart).
    """
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    if len(xyz) == 0:
        return (xyz, *[np.asarray(e)[:0] for e in extra]) if extra else xyz
    if keys is None:
        keys = voxel_keys(xyz, leaf_m)
    uniq, inv, counts = np.unique(keys, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)

    def mean(v):
        v = np.asarray(v, dtype=np.float64)
        flat = v.reshape(len(v), -1)
        out = np.empty((len(uniq), flat.shape[1]))
        for c in range(flat.shape[1]):
            out[:, c] = np.bincount(inv, weights=flat[:, c], minlength=len(uniq)) / counts
        return out.reshape((len(uniq),) + v.shape[1:])

    centroids = mean(xyz)
    if not extra:
        return centroids
    return (centroids, *[mean(e) for e in extra])
