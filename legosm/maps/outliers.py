"""Statistical outlier removal (SOR, Rusu et al. 2008), as the seed paper §5.1, optionally range-normalised.

For every point, the mean distance ``d`` to its ``neighbours`` nearest points; a point is an
outlier when its statistic exceeds the mean over all points + ``std_ratio`` standard deviations.
Run on the voxelised non-ground map. Isolated returns (dust, a person glimpsed once) go; dense
surfaces stay.

The plain statistic (``origins=None``: open3d's ``remove_statistical_outlier``, the paper's k 15,
eps 0.2) judges every point against one global density. A LiDAR map is not uniform: a surface
r metres from the nearest sensor position is sampled about r times more sparsely, so plain SOR
removes far walls, a walkway 9 m off the route, the far side of a parked car (parking garage,
seed 0: 29 % of the non-ground voxels, grid recall 0.93 -> 0.66). With the keyframe ``origins``
the statistic is ``d / max(r, min_range_m)``, ``r`` the distance to the nearest origin: each point
is judged against the spacing expected at its range. With eps 2.0 that keeps 97 % there (recall
0.93) and still removes what has no neighbours at its range.
"""
from __future__ import annotations

import numpy as np

__all__ = ["sor_inliers"]


def sor_inliers(xyz: np.ndarray, neighbours: int = 15, std_ratio: float = 0.2, origins: np.ndarray | None = None,
                min_range_m: float = 0.5) -> np.ndarray:
    """(N,) bool: True for the points SOR keeps (module docstring). Fewer than ``neighbours`` + 1 points: all
    kept. ``origins`` (K, 3): sensor positions (world frame, metres) for the range-normalised statistic."""
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    keep = np.ones(len(xyz), dtype=bool)
    if len(xyz) <= neighbours:
        return keep
    if origins is None:
        import open3d as o3d

        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
        _, idx = pc.remove_statistical_outlier(nb_neighbors=int(neighbours), std_ratio=float(std_ratio))
        keep[:] = False
        keep[np.asarray(idx, dtype=np.int64)] = True
        return keep
    from scipy.spatial import cKDTree

    from legosm.knn import KnnIndex

    d, _ = KnnIndex(xyz).query(xyz, int(neighbours) + 1)
    stat = d[:, 1:].mean(axis=1)
    r, _ = cKDTree(np.asarray(origins, dtype=np.float64).reshape(-1, 3)).query(xyz, workers=-1)
    stat /= np.maximum(r, min_range_m)
    return stat <= stat.mean() + std_ratio * stat.std()
