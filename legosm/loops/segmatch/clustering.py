"""Segmenting a local map into segments (ALGORITHM §5.3), vectorised.

``euclidean``: points closer than ``tolerance_m`` are connected (PCL EuclideanClusterExtraction,
i.e. the connected components of the radius graph). ``smoothness``: the same radius graph, but an
edge is kept only when both points are smooth (curvature below ``max_curvature``) and their normals
agree within ``max_normal_angle_deg`` (SegMatch's SmoothnessConstraints segmenter, order-free: the
components of the smooth-edge graph instead of seeded region growing). Normals and curvature come
from each point's own radius neighbourhood (closed-form 3x3 eigen-decomposition, vectorised). Components of
``min_points``..``max_points`` points become segments.
"""
from __future__ import annotations

import numba
import numpy as np
from scipy.spatial import cKDTree

from legosm.pca import smallest_eigenpairs

__all__ = ["cluster_points", "normals_and_curvature"]


@numba.njit(cache=True, nogil=True)
def _components(n, pairs):  # pragma: no cover - compiled
    """Component label of each of ``n`` nodes of the undirected graph ``pairs`` (P, 2), numbered in the order
    of each component's lowest node: the labels of scipy's ``connected_components`` (a depth-first sweep over
    the nodes in index order), by union-find."""
    parent = np.arange(n)
    for e in range(pairs.shape[0]):
        a, b = pairs[e, 0], pairs[e, 1]
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        if a != b:
            if a < b:
                parent[b] = a
            else:
                parent[a] = b
    label = np.full(n, -1, dtype=np.int64)
    root_label = np.full(n, -1, dtype=np.int64)
    m = 0
    for v in range(n):
        r = v
        while parent[r] != r:
            r = parent[r]
        if root_label[r] < 0:
            root_label[r] = m
            m += 1
        label[v] = root_label[r]
    return label


@numba.njit(cache=True, nogil=True)
def _add_pairs(f, pairs, out):
    """out[i] += f[j] and out[j] += f[i] for every pair (i, j)."""
    for e in range(pairs.shape[0]):
        i, j = pairs[e, 0], pairs[e, 1]
        for c in range(f.shape[1]):
            out[i, c] += f[j, c]
            out[j, c] += f[i, c]


def normals_and_curvature(xyz: np.ndarray, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (N, 3) and curvature e3 / (e1 + e2 + e3) (N,) of each point's radius neighbourhood.

    ``pairs`` (P, 2): the radius graph (each pair once); a point's neighbourhood is itself and its
    neighbours. The neighbourhood sums of [1, p, p p^T] are one scatter-add over the pairs. Points with fewer than
    3 neighbours get curvature 1 (not smooth).
    """
    n = len(xyz)
    c = xyz - xyz.mean(axis=0)
    x, y, z = c[:, 0], c[:, 1], c[:, 2]
    f = np.stack([np.ones(n), x, y, z, x * x, x * y, x * z, y * y, y * z, z * z], axis=1)
    sums = f.copy()  # each point's own term, then both ends of every pair (a scatter-add, 10x the sparse product)
    if len(pairs):
        _add_pairs(f, np.ascontiguousarray(pairs, dtype=np.int64), sums)
    cnt = sums[:, 0]
    m = sums[:, 1:4] / cnt[:, None]
    e = sums[:, 4:] / cnt[:, None]
    cov = np.empty((n, 3, 3))
    cov[:, 0, 0] = e[:, 0] - m[:, 0] * m[:, 0]
    cov[:, 0, 1] = cov[:, 1, 0] = e[:, 1] - m[:, 0] * m[:, 1]
    cov[:, 0, 2] = cov[:, 2, 0] = e[:, 2] - m[:, 0] * m[:, 2]
    cov[:, 1, 1] = e[:, 3] - m[:, 1] * m[:, 1]
    cov[:, 1, 2] = cov[:, 2, 1] = e[:, 4] - m[:, 1] * m[:, 2]
    cov[:, 2, 2] = e[:, 5] - m[:, 2] * m[:, 2]
    lam, normal, tr = smallest_eigenpairs(cov)
    curv = np.where((cnt >= 4) & (tr > 0), lam / np.where(tr > 0, tr, 1.0), 1.0)
    return normal, curv


def cluster_points(xyz: np.ndarray, *, tolerance_m: float, min_points: int, max_points: int,
                   method: str = "euclidean", max_normal_angle_deg: float = 10.0,
                   max_curvature: float = 0.1) -> tuple[np.ndarray, int]:
    """(labels (N,) int64 with -1 = no segment, number of segments) for the points ``xyz`` (N, 3)."""
    xyz = np.asarray(xyz, dtype=np.float64)
    n = len(xyz)
    if n == 0:
        return np.zeros(0, dtype=np.int64), 0
    pairs = cKDTree(xyz).query_pairs(tolerance_m, output_type="ndarray")
    if method == "smoothness" and len(pairs):
        normal, curv = normals_and_curvature(xyz, pairs)
        smooth = curv < max_curvature
        cos = np.abs(np.einsum("ij,ij->i", normal[pairs[:, 0]], normal[pairs[:, 1]]))
        ok = smooth[pairs[:, 0]] & smooth[pairs[:, 1]] & (cos >= np.cos(np.radians(max_normal_angle_deg)))
        pairs = pairs[ok]
    elif method not in ("euclidean", "smoothness"):
        raise ValueError(f"unknown segmenter {method!r}; valid: 'euclidean', 'smoothness'")
    comp = _components(n, np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 2))
    size = np.bincount(comp)
    good = (size >= min_points) & (size <= max_points)
    remap = np.full(len(size), -1, dtype=np.int64)
    remap[good] = np.arange(int(good.sum()))
    return remap[comp], int(good.sum())
