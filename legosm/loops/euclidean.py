"""LeGO-LOAM's own loop closure: radius search over keyframe positions + ICP (ALGORITHM §4 "Loop closure").

1. Among the keyframe positions (current estimates), the nearest one within ``search_radius_m`` of the
   newest keyframe whose stamp differs by more than ``min_time_gap_s`` is the candidate.
2. Source: newest keyframe corner + surf in the world frame. Target: candidate ± ``submap_keyframes``
   keyframes (only those older than the time gap), corner + surf in world, voxel grid ``leaf_m``.
3. Point-to-point ICP (Open3D), identity initial guess, i.e. the drifted poses as they are.
4. Reject when the PCL fitness (mean squared NN distance of the aligned source) > ``max_fitness_m2``.
5. T_corr = T_icp T_world_query; T_query_match = T_corr^-1 T_world_match.

open3d is imported on the first ICP.
"""
from __future__ import annotations

import logging
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from legosm.config import EuclideanLoopConfig
from legosm.loops import LoopClosure
from legosm.types import Keyframe, se3_inverse, transform_points
from legosm.voxel import voxel_downsample

__all__ = ["EuclideanLoopDetector", "pcl_fitness"]

_log = logging.getLogger(__name__)
_O3D = None


def _open3d():
    global _O3D
    if _O3D is None:
        import open3d as o3d

        o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
        _O3D = o3d
    return _O3D


def pcl_fitness(source_xyz: np.ndarray, target_tree_or_xyz) -> float:
    """Mean squared nearest-neighbour distance (m^2) from each source point to the target.

    PCL's getFitnessScore with max range inf; ``target_tree_or_xyz`` is a cKDTree or (M, 3) points
    (same frame as the source). inf when either cloud is empty.
    """
    src = np.asarray(source_xyz, dtype=np.float64).reshape(-1, 3)
    tree = target_tree_or_xyz
    if not isinstance(tree, cKDTree):
        tgt = np.asarray(tree, dtype=np.float64).reshape(-1, 3)
        if len(tgt) == 0:
            return float("inf")
        tree = cKDTree(tgt)
    if len(src) == 0 or tree.n == 0:
        return float("inf")
    d, _ = tree.query(src, k=1)
    return float(np.mean(d * d))


def _world_cloud(kf: Keyframe) -> np.ndarray:
    """(N + M, 3) float64 corner + surf of a keyframe in the world frame."""
    body = np.concatenate([np.asarray(kf.corner, dtype=np.float64).reshape(-1, 3),
                           np.asarray(kf.surf, dtype=np.float64).reshape(-1, 3)])
    return transform_points(np.asarray(kf.T_world_lidar, dtype=np.float64), body)


class EuclideanLoopDetector:
    """LeGO-LOAM's loop closure: nearest old keyframe within a radius, verified by ICP on a submap."""

    method = "euclidean"

    def __init__(self, cfg: EuclideanLoopConfig | None = None):
        self.cfg = cfg if cfg is not None else EuclideanLoopConfig()

    def candidate(self, keyframes: Sequence[Keyframe]) -> tuple[int, float] | None:
        """(index, distance m) of the nearest keyframe within the radius and outside the time gap, or None."""
        if len(keyframes) < 2:
            return None
        pos = np.array([kf.T_world_lidar[:3, 3] for kf in keyframes], dtype=np.float64)
        stamps = np.array([kf.stamp for kf in keyframes], dtype=np.float64)
        dist = np.linalg.norm(pos - pos[-1], axis=1)
        hits = np.flatnonzero((dist <= self.cfg.search_radius_m)
                              & (np.abs(stamps - stamps[-1]) > self.cfg.min_time_gap_s))
        if len(hits) == 0:
            return None
        best = int(hits[np.argmin(dist[hits])])  # ties: the oldest
        return best, float(dist[best])

    def detect(self, keyframes: Sequence[Keyframe]) -> LoopClosure | None:
        """A verified loop closure between ``keyframes[-1]`` and an older keyframe, or None.

        ``keyframes[i]`` must be keyframe id i, posed with its current estimate T_world_lidar.
        """
        cfg = self.cfg
        found = self.candidate(keyframes)
        if found is None:
            return None
        cand, dist = found
        query = keyframes[-1]
        stamps = np.array([kf.stamp for kf in keyframes], dtype=np.float64)
        lo, hi = max(cand - cfg.submap_keyframes, 0), min(cand + cfg.submap_keyframes, len(keyframes) - 1)
        ids = np.arange(lo, hi + 1)
        ids = ids[np.abs(stamps[ids] - query.stamp) > cfg.min_time_gap_s]
        source = _world_cloud(query)
        target = voxel_downsample(np.concatenate([_world_cloud(keyframes[i]) for i in ids]), cfg.leaf_m)
        if len(source) == 0 or len(target) == 0:
            return None

        o3d = _open3d()
        reg = o3d.pipelines.registration
        src_pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(source))
        tgt_pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target))
        result = reg.registration_icp(
            src_pc, tgt_pc, cfg.icp_max_correspondence_m, np.eye(4),
            reg.TransformationEstimationPointToPoint(),
            reg.ICPConvergenceCriteria(relative_fitness=1e-6, relative_rmse=1e-6,
                                       max_iteration=cfg.icp_max_iterations))
        T_icp = np.array(result.transformation, dtype=np.float64)
        if result.fitness <= 0.0 or not np.all(np.isfinite(T_icp)):  # no correspondence at all
            return None
        fitness = pcl_fitness(transform_points(T_icp, source), target)
        if not fitness <= cfg.max_fitness_m2:
            _log.debug("loop %d -> %d rejected: fitness %.4f m^2 > %.4f", query.id, keyframes[cand].id,
                       fitness, cfg.max_fitness_m2)
            return None
        T_corr = T_icp @ np.asarray(query.T_world_lidar, dtype=np.float64)
        T_query_match = se3_inverse(T_corr) @ np.asarray(keyframes[cand].T_world_lidar, dtype=np.float64)
        return LoopClosure(query=int(query.id), match=int(keyframes[cand].id), T_query_match=T_query_match,
                           fitness_m2=fitness, score=dist, method=self.method)
