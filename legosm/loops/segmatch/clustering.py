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

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

__all__ = ["cluster_points", "normals_and_curvature"]


def _smallest_eigenpairs(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed form for many symmetric 3x3 matrices: (smallest eigenvalue, its unit eigenvector, trace)."""
    a00, a11, a22 = cov[:, 0, 0], cov[:, 1, 1], cov[:, 2, 2]
    a01, a02, a12 = cov[:, 0, 1], cov[:, 0, 2], cov[:, 1, 2]
    tr = a00 + a11 + a22
    q = tr / 3.0
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    p2 = (a00 - q) ** 2 + (a11 - q) ** 2 + (a22 - q) ** 2 + 2.0 * p1
    p = np.sqrt(np.maximum(p2, 0.0) / 6.0)
    ps = np.where(p > 1e-18, p, 1.0)
    b00, b11, b22 = (a00 - q) / ps, (a11 - q) / ps, (a22 - q) / ps
    b01, b02, b12 = a01 / ps, a02 / ps, a12 / ps
    r = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02))
    phi = np.arccos(np.clip(r, -1.0, 1.0)) / 3.0
    lam = np.where(p > 1e-18, q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0), q)
    # Eigenvector: the largest cross product of two rows of (A - lam I).
    m = cov - lam[:, None, None] * np.eye(3)
    c = np.stack([np.cross(m[:, 0], m[:, 1]), np.cross(m[:, 0], m[:, 2]), np.cross(m[:, 1], m[:, 2])], axis=1)
    norm = np.linalg.norm(c, axis=2)
    best = np.argmax(norm, axis=1)
    rows = np.arange(len(cov))
    v = c[rows, best] / np.maximum(norm[rows, best], 1e-300)[:, None]
    return np.maximum(lam, 0.0), v, tr


def normals_and_curvature(xyz: np.ndarray, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (N, 3) and curvature e3 / (e1 + e2 + e3) (N,) of each point's radius neighbourhood.

    ``pairs`` (P, 2): the radius graph (each pair once); a point's neighbourhood is itself and its
    neighbours. The neighbourhood sums of [1, p, p p^T] are one sparse product. Points with fewer than
    3 neighbours get curvature 1 (not smooth).
    """
    n = len(xyz)
    rows = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(n)])
    cols = np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(n)])
    adj = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    c = xyz - xyz.mean(axis=0)
    x, y, z = c[:, 0], c[:, 1], c[:, 2]
    sums = adj @ np.stack([np.ones(n), x, y, z, x * x, x * y, x * z, y * y, y * z, z * z], axis=1)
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
    lam, normal, tr = _smallest_eigenpairs(cov)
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
    graph = coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    size = np.bincount(comp)
    good = (size >= min_points) & (size <= max_points)
    remap = np.full(len(size), -1, dtype=np.int64)
    remap[good] = np.arange(int(good.sum()))
    return remap[comp], int(good.sum())
