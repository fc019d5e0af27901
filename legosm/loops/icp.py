"""The ICP check every loop candidate passes (ALGORITHM §4 steps 2-5, §8), whatever proposed it.

Source: the query keyframe's corner + surf in the world frame (its current, drifted pose).
Target: the match keyframe ± ``submap_keyframes`` (only those more than ``min_time_gap_s`` from the
query), corner + surf in the world, voxel grid ``leaf_m``. Open3D point-to-point ICP from
``T_init`` (identity for LeGO-LOAM's radius search; the SegMatch alignment for SegMatch), then
:func:`point_to_plane_icp` (numpy Gauss-Newton: deterministic, unlike Open3D's multithreaded
point-to-plane reduction) with the correspondence distances ``refine_correspondence_m`` in turn (coarse to
fine; empty = LeGO-LOAM's check exactly), accepted when the PCL fitness (mean squared NN distance of
the aligned source) is <= ``max_fitness_m2``, the correction it makes to the query pose is within
the drift budget (``max_correction_m + max_correction_per_m * travel`` and the same in degrees, with
the travel along the keyframes from the match to the query), and, for a seeded ICP, the result is
within ``max_seed_change_m`` / ``max_seed_change_deg`` of the seed.
T_corr = T_icp T_world_query; the constraint is T_query_match = T_corr^-1 T_world_match.
open3d is imported on the first ICP.
"""
from __future__ import annotations

import logging
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from legosm.config import EuclideanLoopConfig
from legosm.lie import orthonormalize, pose_distance, se3_exp
from legosm.types import Keyframe, se3_inverse, transform_points
from legosm.voxel import voxel_downsample

__all__ = ["icp_verify", "pcl_fitness", "point_to_plane_icp", "world_cloud"]

_log = logging.getLogger("legosm.loops")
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


def _normals(xyz: np.ndarray, tree: cKDTree, k: int = 10) -> np.ndarray:
    """(N, 3) unit normals from the ``k`` nearest neighbours (smallest covariance eigenvector)."""
    _, nn = tree.query(xyz, k=min(k, len(xyz)))
    nb = xyz[nn.reshape(len(xyz), -1)]
    d = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", d, d)
    return np.linalg.eigh(cov)[1][:, :, 0]


def point_to_plane_icp(source: np.ndarray, target: np.ndarray, normals: np.ndarray, T_init: np.ndarray,
                       max_correspondence_m: float, *, iterations: int = 30, tree: cKDTree | None = None,
                       tol: float = 1e-7) -> tuple[np.ndarray | None, float]:
    """Gauss-Newton point-to-plane ICP of ``source`` onto ``target`` (with unit ``normals``), from ``T_init``.

    Residual n_q . (T p - q) over nearest neighbours closer than ``max_correspondence_m``; the update is
    a left perturbation T <- exp(delta) T. Deterministic (numpy, scipy). Returns (T, observability): the
    translation observability is the smallest eigenvalue of the translation block of J^T J divided by the
    number of correspondences, i.e. the mean squared normal component along the least constrained direction
    (0 = free along it, 1/3 = isotropic). (None, 0) with < 6 correspondences.
    """
    tree = tree if tree is not None else cKDTree(target)
    T = np.asarray(T_init, dtype=np.float64).copy()
    obs = 0.0
    for _ in range(iterations):
        p = source @ T[:3, :3].T + T[:3, 3]
        d, j = tree.query(p, k=1, distance_upper_bound=max_correspondence_m)
        ok = np.isfinite(d)
        if ok.sum() < 6:
            return None, 0.0
        p, n = p[ok], normals[j[ok]]
        r = np.einsum("ij,ij->i", n, p - target[j[ok]])
        J = np.concatenate([n, np.cross(p, n)], axis=1)  # d r / d (rho, phi)
        H = J.T @ J
        delta = np.linalg.lstsq(H, -J.T @ r, rcond=None)[0]
        T = orthonormalize(se3_exp(delta) @ T)
        obs = float(np.linalg.eigvalsh(H[:3, :3])[0] / len(r))
        if np.linalg.norm(delta) < tol:
            break
    return T, obs


def world_cloud(kf: Keyframe) -> np.ndarray:
    """(N + M, 3) float64 corner + surf of a keyframe in the world frame."""
    body = np.concatenate([np.asarray(kf.corner, dtype=np.float64).reshape(-1, 3),
                           np.asarray(kf.surf, dtype=np.float64).reshape(-1, 3)])
    return transform_points(np.asarray(kf.T_world_lidar, dtype=np.float64), body)


def icp_verify(keyframes: Sequence[Keyframe], match: int, cfg: EuclideanLoopConfig,
               T_init: np.ndarray | None = None) -> tuple[np.ndarray, float] | None:
    """(T_query_match, fitness m^2) when ICP of ``keyframes[-1]`` onto the submap of ``match`` passes, else None."""
    query = keyframes[-1]
    stamps = np.array([kf.stamp for kf in keyframes], dtype=np.float64)
    lo, hi = max(match - cfg.submap_keyframes, 0), min(match + cfg.submap_keyframes, len(keyframes) - 1)
    ids = np.arange(lo, hi + 1)
    ids = ids[np.abs(stamps[ids] - query.stamp) > cfg.min_time_gap_s]
    source = world_cloud(query)
    if len(source) == 0 or len(ids) == 0:
        return None
    target = voxel_downsample(np.concatenate([world_cloud(keyframes[i]) for i in ids]), cfg.leaf_m)
    if len(target) == 0:
        return None
    o3d = _open3d()
    reg = o3d.pipelines.registration
    src_pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(source))
    tgt_pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target))
    init = np.eye(4) if T_init is None else np.asarray(T_init, dtype=np.float64)
    result = reg.registration_icp(
        src_pc, tgt_pc, cfg.icp_max_correspondence_m, init,
        reg.TransformationEstimationPointToPoint(),
        reg.ICPConvergenceCriteria(relative_fitness=1e-6, relative_rmse=1e-6, max_iteration=cfg.icp_max_iterations))
    T_icp = np.array(result.transformation, dtype=np.float64)
    if result.fitness <= 0.0 or not np.all(np.isfinite(T_icp)):  # no correspondence at all
        return None
    obs = float("nan")
    if cfg.refine_correspondence_m:
        tree = cKDTree(target)
        normals = _normals(target, tree)
        for dist in cfg.refine_correspondence_m:
            T_icp, obs = point_to_plane_icp(source, target, normals, T_icp, dist, tree=tree)
            if T_icp is None:
                return None
        if obs < cfg.min_observability:
            _log.debug("loop %d -> %d rejected: translation observability %.4f < %.4f (degenerate, e.g. a plain "
                       "corridor)", query.id, match, obs, cfg.min_observability)
            return None
    fitness = pcl_fitness(transform_points(T_icp, source), target)
    if not fitness <= cfg.max_fitness_m2:
        _log.debug("loop %d -> %d rejected: fitness %.4f m^2 > %.4f", query.id, match, fitness, cfg.max_fitness_m2)
        return None
    T_wq = np.asarray(query.T_world_lidar, dtype=np.float64)
    T_corr = T_icp @ T_wq
    # Drift budget: a loop may move the query by no more than odometry can have drifted since the match.
    pos = np.array([kf.T_world_lidar[:3, 3] for kf in keyframes[match:]], dtype=np.float64)
    travel = float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum())
    corr_m, corr_deg = pose_distance(T_wq, T_corr)
    max_m = cfg.max_correction_m + cfg.max_correction_per_m * travel
    max_deg = cfg.max_correction_deg + cfg.max_correction_deg_per_m * travel
    if corr_m > max_m or corr_deg > max_deg:
        _log.debug("loop %d -> %d rejected: correction %.2f m %.1f deg beyond the drift budget %.2f m %.1f deg "
                   "after %.0f m", query.id, match, corr_m, corr_deg, max_m, max_deg, travel)
        return None
    if T_init is not None:  # ICP must confirm the proposal, not slide to another place
        dm, dd = pose_distance(init, T_icp)
        if dm > cfg.max_seed_change_m or dd > cfg.max_seed_change_deg:
            _log.debug("loop %d -> %d rejected: ICP moved %.2f m %.1f deg from its seed", query.id, match, dm, dd)
            return None
    _log.debug("loop %d -> %d accepted: fitness %.4f observability %.4f correction %.2f m %.2f deg", query.id,
               match, fitness, obs, corr_m, corr_deg)
    return se3_inverse(T_corr) @ np.asarray(keyframes[match].T_world_lidar, dtype=np.float64), fitness
