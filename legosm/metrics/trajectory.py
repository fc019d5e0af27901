"""Trajectory accuracy: alignment, ATE, RPE, lengths, end drift, the KITTI odometry protocol, association.

Poses are (N, 4, 4) T_world_frame; positions and translations in metres, rotation errors in degrees unless a
name says otherwise. The error functions match poses by index and demand equal stamps; :func:`associate`
pairs two trajectories by stamp first (as evo's ``sync.associate_trajectories``). Definitions follow evo
(the reference the tests compare against; never imported here):

* :func:`ate`: the translation APE after aligning the estimate onto the reference with the least-squares
  rigid transform of Umeyama (1991) (``evo_ape -a``), or unaligned (``align=False``);
* :func:`rpe`: E = (gt_i^-1 gt_j)^-1 (est_i^-1 est_j) over pairs (i, j) chosen as evo's RPE chooses them,
  ``delta`` in scans or in metres of path;
* :func:`kitti_odometry`: the KITTI odometry devkit (``evaluate_odometry.cpp``), in percent and deg / 100 m;
* :func:`trajectory_metrics`: all of the above as the flat dict of ``metrics.json`` (ARCHITECTURE §6).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from legosm.errors import TrajectoryError
from legosm.polyline import arc_length
from legosm.types import Trajectory, se3_inverse

__all__ = ["umeyama", "umeyama_poses", "align_se3", "ate", "rpe", "ErrorStats", "AteStats", "path_length", "length_deviation",
           "end_drift", "end_drift_components", "KittiStats", "kitti_odometry", "KITTI_LENGTHS_M", "associate",
           "trajectory_metrics"]

#: Segment lengths of the KITTI odometry benchmark, metres.
KITTI_LENGTHS_M = (100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0)
_STATS = ("rmse", "mean", "median", "std", "min", "max")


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


def umeyama_poses(src: np.ndarray, dst: np.ndarray, lever_m: float = 0.1) -> np.ndarray:
    """(4, 4) rigid T fitting (N, 4, 4) poses ``src`` onto ``dst``: :func:`umeyama` on the positions plus, per
    pose, the points ``lever_m`` along its x, y and z axes. The positions of a static trajectory (or one along a
    perfect line) leave the rotation (about the line) free, and Umeyama fits it to noise; the axes fix it. With
    ``lever_m`` = 0.1 m a trajectory spread over metres is aligned mostly by its positions (the axes weigh as a
    0.1 m spread), but not exactly as by :func:`umeyama`."""
    src, dst = np.asarray(src, float), np.asarray(dst, float)
    if src.shape != dst.shape or src.ndim != 3 or src.shape[1:] != (4, 4):
        raise TrajectoryError(f"umeyama_poses needs two (N, 4, 4) arrays, got {src.shape} and {dst.shape}")

    def points(P):
        return np.concatenate([P[:, :3, 3], *(P[:, :3, 3] + lever_m * P[:, :3, k] for k in range(3))])

    return umeyama(points(src), points(dst))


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


def _angle_rad(R: np.ndarray) -> np.ndarray:
    """Rotation angle in radians, [0, pi], of (..., 3, 3) rotations (atan2 form: exact near 0 and pi)."""
    skew = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    return np.arctan2(0.5 * np.linalg.norm(skew, axis=-1), 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0))


def _relative_error(P_gt: np.ndarray, P_est: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(M, 4, 4) E = (gt_i^-1 gt_j)^-1 (est_i^-1 est_j) for index arrays ``i``, ``j``."""
    rel_gt = se3_inverse(P_gt[i]) @ P_gt[j]
    return se3_inverse(rel_gt) @ (se3_inverse(P_est[i]) @ P_est[j])


def _pairs_by_path(xyz: np.ndarray, delta_m: float, tol_m: float, all_pairs: bool) -> tuple[np.ndarray, np.ndarray]:
    """Pose pairs (i, j) about ``delta_m`` metres of path apart, as evo's ``filters.filter_pairs_by_path``.

    Consecutive: from pose 0, the next pose once the running path sum (reset at every chosen pose) is
    >= delta. All pairs: for every i the j > i whose path distance is nearest to delta, kept if within
    ``tol_m``; evaluated in blocks of rows over a column window that holds every candidate within tol.
    """
    n = len(xyz)
    if n < 2:
        return np.zeros(0, int), np.zeros(0, int)
    if all_pairs:
        d = np.concatenate(([0.0], np.cumsum(np.linalg.norm(xyz[:-1] - xyz[1:], axis=1))))
        slack = 1e-9 * (1.0 + d[-1] + delta_m)
        I, J = [], []
        for r0 in range(0, n - 1, 64):
            rows = np.arange(r0, min(r0 + 64, n - 1))
            lo = max(r0 + 1, int(np.searchsorted(d, d[rows[0]] + delta_m - tol_m - slack, "left")))
            hi = int(np.searchsorted(d, d[rows[-1]] + delta_m + tol_m + slack, "right"))
            if hi <= lo:
                continue
            cols = np.arange(lo, hi)
            f = np.abs((d[cols][None, :] - d[rows][:, None]) - delta_m)
            f[cols[None, :] <= rows[:, None]] = np.inf
            c = np.argmin(f, axis=1)
            ok = f[np.arange(len(rows)), c] <= tol_m
            I.append(rows[ok])
            J.append(cols[c[ok]])
        return (np.concatenate(I), np.concatenate(J)) if I else (np.zeros(0, int), np.zeros(0, int))
    steps = np.linalg.norm(np.diff(xyz, axis=0), axis=1)  # steps[k]: pose k -> k + 1
    cum = np.concatenate(([0.0], np.cumsum(steps)))
    ids, s = [0], 0
    while s < n - 1:  # one iteration per pair
        e = min(n - 1, int(np.searchsorted(cum, cum[s] + delta_m, "left")) + 8)
        while True:
            hit = np.flatnonzero(np.cumsum(steps[s:e]) >= delta_m)  # evo's running sum from pose s
            if len(hit) or e == n - 1:
                break
            e = min(n - 1, 2 * e - s)
        if not len(hit):
            break
        s += 1 + int(hit[0])
        ids.append(s)
    ids = np.asarray(ids)
    return ids[:-1], ids[1:]


def rpe(gt: Trajectory, est: Trajectory, delta: float = 1, unit: str = "scans", all_pairs: bool | None = None, *,
        pairs_from_reference: bool = False, rel_delta_tol: float = 0.1) -> tuple[ErrorStats, ErrorStats]:
    """Relative pose error: (translation in metres, rotation angle in degrees) statistics, as evo's RPE.

    For every pair (i, j): E = (gt_i^-1 gt_j)^-1 (est_i^-1 est_j). Pairs are chosen as evo's
    ``metrics.RPE(delta=delta, delta_unit=..., all_pairs=all_pairs)`` chooses them:

    * ``unit="scans"``: j = i + delta; ``all_pairs`` defaults to True here (every i), else i = 0, d, 2d, ...;
    * ``unit="m"``: metres of path; ``all_pairs`` defaults to False, evo's default (``evo_rpe --delta_unit m``
      without ``--all_pairs``): from pose 0, the next pose once the path since the last chosen pose is
      >= delta, consecutive pairs of those. With ``all_pairs`` every i is paired with the j whose path
      distance is nearest to delta, dropped when further than ``rel_delta_tol * delta`` from it.

    As in evo, path distances are those of the estimate unless ``pairs_from_reference``.
    """
    P_gt, P_est = _pair(gt, est)
    P_sel = P_gt if pairs_from_reference else P_est
    if unit == "scans":
        if not float(delta).is_integer() or delta < 1:
            raise TrajectoryError(f"RPE delta must be an integer >= 1 scan, got {delta}")
        k, n = int(delta), len(P_sel)
        i = np.arange(max(n - k, 0)) if all_pairs in (None, True) else np.arange(0, n, k)[:-1]
        j = i + k
    elif unit == "m":
        if not (math.isfinite(delta) and delta > 0):
            raise TrajectoryError(f"RPE delta must be a finite distance > 0 m, got {delta}")
        i, j = _pairs_by_path(P_sel[:, :3, 3], float(delta), float(delta) * rel_delta_tol, bool(all_pairs))
    else:
        raise TrajectoryError(f"RPE unit must be 'scans' or 'm', got {unit!r}")
    if len(i) == 0:
        which = "reference" if pairs_from_reference else "estimate"
        raise TrajectoryError(f"RPE delta {delta:g} {unit}: no pose pair in {len(P_sel)} poses "
                              f"({which} path {Trajectory(gt.stamps, P_sel).path_length():.2f} m); lower the delta")
    E = _relative_error(P_gt, P_est, i, j)
    return ErrorStats.of(np.linalg.norm(E[:, :3, 3], axis=1)), ErrorStats.of(np.degrees(_angle_rad(E[:, :3, :3])))


def path_length(traj: Trajectory) -> float:
    """Sum of distances between consecutive positions, metres."""
    return traj.path_length()


def end_drift(gt: Trajectory, est: Trajectory) -> tuple[float, float]:
    """(metres, degrees) error of the last pose relative to the first, estimate vs truth.

    Both trajectories are expressed relative to their own first pose, so no alignment is used.
    """
    P_gt, P_est = _pair(gt, est)
    E = _relative_error(P_gt, P_est, np.array([0]), np.array([len(P_gt) - 1]))[0]
    return float(np.linalg.norm(E[:3, 3])), float(np.degrees(_angle_rad(E[:3, :3])))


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


def length_deviation(gt: Trajectory, est: Trajectory) -> float:
    """Path length of the estimate minus that of the reference, metres (paper Table 1)."""
    return est.path_length() - gt.path_length()


@dataclass(frozen=True)
class KittiStats:
    """KITTI odometry errors: mean over all segments of translation (%) and rotation (deg / 100 m).

    ``per_length`` maps each segment length (metres) to (trans_pct, rot_deg_per_100m, segments); NaN and 0
    when the path is too short for a length.
    """

    trans_pct: float
    rot_deg_per_100m: float
    n_segments: int
    per_length: dict = field(default_factory=dict)


def kitti_odometry(gt: Trajectory, est: Trajectory, lengths=KITTI_LENGTHS_M, step: int = 10) -> KittiStats:
    """The KITTI odometry devkit's errors (``evaluate_odometry.cpp``, ``calcSequenceErrors``).

    For first frames 0, step, 2 step, ... and each length L (metres): the last frame is the first whose
    reference path distance is > dist[first] + L; E = (est_f^-1 est_l)^-1 (gt_f^-1 gt_l); t_err = |t(E)| / L,
    r_err = angle(E) / L. Results are the means over all segments (and per length), translation in percent
    and rotation in degrees per 100 m; NaN with 0 segments when the path is shorter than every length.
    Float64 throughout (the devkit uses float32).
    """
    P_gt, P_est = _pair(gt, est)
    lengths = tuple(float(L) for L in lengths)
    if not lengths or not all(math.isfinite(L) and L > 0 for L in lengths):
        raise TrajectoryError(f"KITTI segment lengths must be finite and > 0 m, got {lengths}")
    if int(step) != step or step < 1:
        raise TrajectoryError(f"KITTI step must be an integer >= 1 frame, got {step}")
    n = len(P_gt)
    dist = arc_length(P_gt[:, :3, 3])[:n]
    first = np.arange(0, n, int(step))
    t_all, r_all, per = [], [], {}
    for L in lengths:
        last = np.searchsorted(dist, dist[first] + L, side="right")
        f, last = first[last < n], last[last < n]
        E = _relative_error(P_est, P_gt, f, last)  # (est_f^-1 est_l)^-1 (gt_f^-1 gt_l)
        t, r = np.linalg.norm(E[:, :3, 3], axis=1) / L, _angle_rad(E[:, :3, :3]) / L
        t_all.append(t)
        r_all.append(r)
        per[L] = (float(t.mean() * 100), float(np.degrees(r.mean()) * 100), len(t)) if len(t) else (
            math.nan, math.nan, 0)
    t, r = np.concatenate(t_all), np.concatenate(r_all)
    if not len(t):
        return KittiStats(math.nan, math.nan, 0, per)
    return KittiStats(float(t.mean() * 100), float(np.degrees(r.mean()) * 100), len(t), per)


def _matching_time_indices(s1: np.ndarray, s2: np.ndarray, max_diff: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices (into s1, into s2) of each s1 stamp's nearest s2 stamp within max_diff: evo's
    ``sync.matching_time_indices`` for sorted stamps, vectorised (ties go to the earlier s2 stamp)."""
    if len(s1) == 0 or len(s2) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    inside = (s1 >= s2[0] - max_diff) & (s1 <= s2[-1] + max_diff)
    idx = np.minimum(np.searchsorted(s2, s1, side="right"), len(s2) - 1)
    ub = s2[idx] - s1
    lb = np.where(idx > 0, s1 - s2[np.maximum(idx - 1, 0)], np.inf)
    up = (ub <= max_diff) & (ub < lb)
    low = ~up & (lb <= max_diff) & (lb <= ub)
    ok = inside & (up | low)
    return np.flatnonzero(ok), np.where(up, idx, idx - 1)[ok]


def associate(gt: Trajectory, est: Trajectory, max_diff_s: float = 0.01, *,
              restamp: bool = True) -> tuple[Trajectory, Trajectory]:
    """(reference, estimate) reduced to the poses matched by stamp, as evo's ``sync.associate_trajectories``.

    Each pose of the trajectory with fewer poses (the estimate when both are as long) is matched to the
    nearest stamp of the other within ``max_diff_s`` seconds; unmatched poses are dropped. With ``restamp``
    the matched estimate carries the reference's stamps, so the index-matched metrics accept the pair (evo
    keeps each trajectory's own stamps: ``restamp=False``).
    """
    if not (math.isfinite(max_diff_s) and max_diff_s >= 0):
        raise TrajectoryError(f"max_diff_s must be finite and >= 0 s, got {max_diff_s}")
    second_longer = len(est) > len(gt)
    short, long_ = (gt, est) if second_longer else (est, gt)
    i_s, i_l = _matching_time_indices(short.stamps, long_.stamps, max_diff_s)
    if len(i_s) == 0:
        def span(t):
            return f"{len(t)} poses" + (f", {t.stamps[0]:.3f}..{t.stamps[-1]:.3f} s" if len(t) else "")

        raise TrajectoryError(f"no estimate stamp is within {max_diff_s:g} s of a reference stamp (reference "
                              f"{span(gt)}; estimate {span(est)}): check the time bases or --max-diff")
    if np.any(np.diff(i_l) <= 0):
        k = int(np.argmax(np.diff(i_l) <= 0))
        raise TrajectoryError(f"stamps {short.stamps[i_s[k]]!r} and {short.stamps[i_s[k + 1]]!r} both match stamp "
                              f"{long_.stamps[i_l[k]]!r} within {max_diff_s:g} s: lower max_diff_s")
    ms, ml = Trajectory(short.stamps[i_s], short.poses[i_s]), Trajectory(long_.stamps[i_l], long_.poses[i_l])
    g, e = (ms, ml) if second_longer else (ml, ms)
    return (g, Trajectory(g.stamps, e.poses)) if restamp else (g, e)


def trajectory_metrics(gt: Trajectory, est: Trajectory, *, rpe_delta: float = 1, rpe_unit: str = "scans",
                       kitti_lengths=None, align: bool = True) -> dict:
    """The flat trajectory keys of ``metrics.json``: plain floats and ints, metres and degrees.

    ``ate_*_m``: translation APE after SE(3) Umeyama alignment (``evo_ape -a``; unaligned when
    ``align=False``); ``ate_{rmse,mean,max}_unaligned_m``; ``rpe_trans_*_m`` and ``rpe_rot_*_deg`` of
    :func:`rpe` (``rpe_delta`` in ``rpe_unit``, default pairs); path lengths and their deviation
    (``ate_rmse_pct`` and ``length_error_pct``: the ATE RMSE and the unsigned length deviation in % of the
    true path, the scale-free goals of the scenarios); end drift
    and its components ``return_*`` (:func:`end_drift_components`); ``kitti_*`` of :func:`kitti_odometry`
    (``kitti_lengths`` default :data:`KITTI_LENGTHS_M`; NaN with 0 segments on short paths).
    """
    a, u = ate(gt, est, align=align), ate(gt, est, align=False)
    trans, rot = rpe(gt, est, rpe_delta, rpe_unit)
    k = kitti_odometry(gt, est, KITTI_LENGTHS_M if kitti_lengths is None else kitti_lengths)
    drift_m, drift_deg = end_drift(gt, est)
    m = {f"ate_{s}_m": getattr(a, s) for s in _STATS}
    m.update(ate_rmse_unaligned_m=u.rmse, ate_mean_unaligned_m=u.mean, ate_max_unaligned_m=u.max)
    m.update({f"rpe_trans_{s}_m": getattr(trans, s) for s in _STATS})
    m.update({f"rpe_rot_{s}_deg": getattr(rot, s) for s in _STATS})
    m.update(length_est_m=est.path_length(), length_gt_m=gt.path_length(), length_deviation_m=length_deviation(gt, est),
             end_drift_m=drift_m, end_drift_deg=drift_deg)
    m.update({f"return_{key}": v for key, v in end_drift_components(gt, est).items()})
    L = m["length_gt_m"]
    m.update(ate_rmse_pct=100.0 * a.rmse / L if L > 0 else float("nan"),
             length_error_pct=100.0 * abs(m["length_deviation_m"]) / L if L > 0 else float("nan"))
    m.update(kitti_trans_pct=k.trans_pct, kitti_rot_deg_per_100m=k.rot_deg_per_100m, kitti_segments=k.n_segments)
    return {key: (int(v) if isinstance(v, (int, np.integer)) else float(v)) for key, v in m.items()}
