"""Statistical outlier removal (SOR, Rusu et al. 2008) through open3d, as the seed paper §5.1 (k = 15, eps = 0.2).

For every point, the mean distance to its ``neighbours`` nearest points; a point is an
outlier when that mean exceeds the mean over all points + ``std_ratio`` standard deviations.
Run on the voxelised non-ground map, so the density it judges is the map's, not the scan
pattern's. Isolated returns (dust, a person glimpsed once) go; dense surfaces stay.
"""
from __future__ import annotations

import numpy as np

__all__ = ["sor_inliers"]


def sor_inliers(xyz: np.ndarray, neighbours: int = 15, std_ratio: float = 0.2) -> np.ndarray:
    """(N,) bool: True for the points SOR keeps. Fewer than ``neighbours`` + 1 points: all kept."""
    import open3d as o3d

    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    keep = np.ones(len(xyz), dtype=bool)
    if len(xyz) <= neighbours:
        return keep
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
    _, idx = pc.remove_statistical_outlier(nb_neighbors=int(neighbours), std_ratio=float(std_ratio))
    keep[:] = False
    keep[np.asarray(idx, dtype=np.int64)] = True
    return keep
