"""Trajectory accuracy: Umeyama SE(3) alignment, absolute trajectory error, path length, end drift.

Poses are (N, 4, 4) T_world_lidar matched by index (same stamps); positions in metres.
Definitions follow evo: ``ate`` is the translation APE, after aligning the estimate to the
reference with the least-squares rigid transform of Umeyama (1991) when ``align``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legosm.errors import TrajectoryError
from legosm.lie import pose_distance
from legosm.types import Trajectory

__all__ = ["umeyama", "align_se3", "ate", "rpe", "ErrorStats", "AteStats", "path_length", "end_drift"]


def umeyama(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(4, 4) rigid T minimising sum |dst - T src|^2 over (N, 3) point pairs (no scale)."""
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3 or len(src) < 3:
        raise TrajectoryError(f"umeyama needs two (N, 3) arrays with N >= 3, got {src.shape} and {dst.shape}")
    mu_s, mu_d = src.mean(0), dst.mean(0)
    cov = (dst - mu_d).T @ (src - mu_s) / len(src)
    U, _, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, mu_d - R @ mu_s
    return T


def _pair(gt: Trajectory, est: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    if len(gt) != len(est):
        raise TrajectoryError(f"trajectories differ in length: reference {len(gt)}, estimate {len(est)} poses")
    if not np.allclose(gt.stamps, est.stamps, rtol=0, atol=1e-6):
        raise TrajectoryError("trajectories have different stamps (associate them first)")
    return gt.poses, est.poses


def align_se3(gt: Trajectory, est: Trajectory) -> Trajectory:
    """``est`` moved by the Umeyama transform that best fits its positions onto ``gt``'s."""
    P_gt, P_est = _pair(gt, est)
    T = umeyama(P_est[:, :3, 3], P_gt[:, :3, 3])
    return Trajectory(est.stamps, T @ P_est)


@dataclass(frozen=True)
class ErrorStats:
    """Statistics of per-pose (or per-pair) errors, in the unit of ``errors``."""

    rmse: float
    mean: float
    median: float
    std: float
    min: float
    max: float
    errors: np.ndarray

    @classmethod
    def of(cls, e: np.ndarray) -> "ErrorStats":
        e = np.asarray(e, dtype=np.float64)
        if len(e) == 0:
            raise TrajectoryError("no errors to summarise (trajectories too short)")
        return cls(rmse=float(np.sqrt(np.mean(e**2))), mean=float(e.mean()), median=float(np.median(e)),
                   std=float(e.std()), min=float(e.min()), max=float(e.max()), errors=e)


AteStats = ErrorStats


def ate(gt: Trajectory, est: Trajectory, align: bool = True) -> AteStats:
    """Translation APE of ``est`` against ``gt`` (aligned by Umeyama SE(3) unless ``align=False``)."""
    if align:
        est = align_se3(gt, est)
    P_gt, P_est = _pair(gt, est)
    return ErrorStats.of(np.linalg.norm(P_gt[:, :3, 3] - P_est[:, :3, 3], axis=1))


def rpe(gt: Trajectory, est: Trajectory, delta: int = 1) -> tuple[ErrorStats, ErrorStats]:
    """Relative pose error over ``delta`` scans: (translation in metres, rotation in degrees).

    For every pair (i, i + delta): E = (gt_i^-1 gt_{i+d})^-1 (est_i^-1 est_{i+d}); as evo_rpe
    with ``--delta delta --delta_unit f`` and all pairs.
    """
    P_gt, P_est = _pair(gt, est)
    if delta < 1:
        raise TrajectoryError(f"delta must be >= 1 scan, got {delta}")
    from legosm.types import se3_inverse

    rel_gt = se3_inverse(P_gt[:-delta]) @ P_gt[delta:]
    rel_est = se3_inverse(P_est[:-delta]) @ P_est[delta:]
    trans_m, rot_deg = pose_distance(rel_gt, rel_est)
    return ErrorStats.of(trans_m), ErrorStats.of(rot_deg)


def path_length(traj: Trajectory) -> float:
    """Sum of distances between consecutive positions, metres."""
    return traj.path_length()


def end_drift(gt: Trajectory, est: Trajectory) -> tuple[float, float]:
    """(metres, degrees) error of the last pose relative to the first, estimate vs truth.

    Both trajectories are expressed relative to their own first pose, so no alignment is used.
    """
    P_gt, P_est = _pair(gt, est)
    trans_m, rot_deg = pose_distance(np.linalg.inv(P_gt[0]) @ P_gt[-1], np.linalg.inv(P_est[0]) @ P_est[-1])
    return float(trans_m), float(rot_deg)


def end_drift_components(gt: Trajectory, est: Trajectory) -> dict:
    """The return-to-start error (paper Table 3) per axis: x, y, z (m) and roll, pitch, yaw (deg).

    E = (gt_0^-1 gt_N)^-1 (est_0^-1 est_N), in the frame of the true last pose; angles are the ZYX
    (yaw-pitch-roll) decomposition of E's rotation.
    """
    from scipy.spatial.transform import Rotation

    P_gt, P_est = _pair(gt, est)
    E = np.linalg.inv(np.linalg.inv(P_gt[0]) @ P_gt[-1]) @ (np.linalg.inv(P_est[0]) @ P_est[-1])
    yaw, pitch, roll = Rotation.from_matrix(E[:3, :3]).as_euler("ZYX", degrees=True)
    return {"x_m": float(E[0, 3]), "y_m": float(E[1, 3]), "z_m": float(E[2, 3]),
            "roll_deg": float(roll), "pitch_deg": float(pitch), "yaw_deg": float(yaw)}
