"""k-nearest-neighbour queries on 3-D points: small_gicp's kd-tree, one thread.

The scan-matching hot path makes several kd-tree queries per scan (plane normals of the odometry's
reference walls, point-to-plane / point-to-line correspondences, scan-to-map neighbourhoods).
small_gicp's tree answers them about twice as fast as ``scipy.spatial.cKDTree`` with the same
neighbours (tests/legosm/test_knn.py checks it against brute force). Metres, any frame.
"""
from __future__ import annotations

import numpy as np
import small_gicp

__all__ = ["KnnIndex"]


class KnnIndex:
    """Index of (N, 3) points; :meth:`query` gives the ``k`` nearest, nearest first."""

    def __init__(self, points: np.ndarray):
        self.points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        self._tree = small_gicp.KdTree(self.points, num_threads=1) if len(self.points) else None

    def __len__(self) -> int:
        return len(self.points)

    def query(self, q: np.ndarray, k: int, max_distance: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(distances (M, k'), indices (M, k') int64) of the k' = min(k, N) nearest points of each query, sorted.

        With ``max_distance`` a neighbour further than it gets distance inf and index N (cKDTree's convention).
        """
        q = np.ascontiguousarray(q, dtype=np.float64).reshape(-1, 3)
        k = min(int(k), len(self.points))
        if self._tree is None or k < 1 or not len(q):
            return np.zeros((len(q), max(k, 0))), np.zeros((len(q), max(k, 0)), dtype=np.int64)
        idx, d2 = self._tree.batch_knn_search(q, k, num_threads=1)
        d = np.sqrt(np.asarray(d2, dtype=np.float64))
        idx = np.asarray(idx).astype(np.int64)
        if max_distance is not None:
            far = d > max_distance
            d[far] = np.inf
            idx[far] = len(self.points)
        return d, idx
