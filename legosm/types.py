"""Shared vocabulary of legosm: the Scan dtype, SE(3) helpers and Trajectory.

Frames follow REP-103 (x forward, y left, z up); metres, seconds, radians.
Poses are 4x4 float64 ``T_a_b`` matrices mapping points of frame b into frame a.
Quaternions are (w, x, y, z) inside the code; I/O converts at the boundary.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from legosm.errors import ScanError, TrajectoryError

__all__ = [
    "SCAN_DTYPE",
    "first_unordered",
    "make_scan",
    "validate_scan",
    "scan_xyz",
    "Trajectory",
    "se3",
    "se3_inverse",
    "transform_points",
    "is_se3",
    "quat_wxyz_from_matrix",
    "matrix_from_quat_wxyz",
    "interpolate_poses",
    "Keyframe",
]

#: One row per return, in the lidar frame at the time the point was measured.
SCAN_DTYPE = np.dtype(
    [
        ("x", np.float32),  # m, lidar frame
        ("y", np.float32),  # m
        ("z", np.float32),  # m
        ("intensity", np.float32),  # 0..1
        ("ring", np.uint16),  # beam index, 0 = lowest elevation
        ("time", np.float32),  # s since the scan stamp (sweep start), in [0, period)
    ]
)


def make_scan(xyz, intensity=None, ring=None, time=None) -> np.ndarray:
    """Build a Scan structured array from (N, 3) coordinates and optional fields."""
    xyz = np.asarray(xyz)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise ScanError(f"xyz must be (N, 3), got shape {xyz.shape}")
    n = len(xyz)
    scan = np.zeros(n, dtype=SCAN_DTYPE)
    scan["x"], scan["y"], scan["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    if intensity is not None:
        scan["intensity"] = intensity
    if ring is not None:
        scan["ring"] = ring
    if time is not None:
        scan["time"] = time
    return scan


def validate_scan(scan, *, source: str = "scan", allow_empty: bool = False,
                  allow_nonfinite: bool = False) -> np.ndarray:
    """Check that ``scan`` is a Scan array with finite coordinates; return it.

    ``source`` names the file or stream in the error message. ``allow_nonfinite`` lets NaN/inf
    values through (a consumer such as :class:`legosm.pipeline.LegoSM` drops and counts them).
    """
    if not isinstance(scan, np.ndarray) or scan.dtype.names is None:
        raise ScanError(f"{source}: expected a structured array with dtype {SCAN_DTYPE.descr}, "
                        f"got {type(scan).__name__}")
    missing = [f for f in SCAN_DTYPE.names if f not in scan.dtype.names]
    if missing:
        raise ScanError(f"{source}: missing field(s) {missing}; fields are {list(scan.dtype.names)}")
    if scan.ndim != 1:
        raise ScanError(f"{source}: expected a 1-D array of points, got shape {scan.shape}")
    if len(scan) == 0 and not allow_empty:
        raise ScanError(f"{source}: empty scan (0 points)")
    for f in () if allow_nonfinite else ("x", "y", "z", "intensity", "time"):
        col = scan[f]
        if not np.all(np.isfinite(col)):
            bad = int(np.count_nonzero(~np.isfinite(col)))
            raise ScanError(f"{source}: field '{f}' has {bad} NaN/inf value(s)")
    ring = scan["ring"]
    if ring.dtype != np.uint16 and len(ring):
        ok = np.isfinite(ring) & (ring >= 0) & (ring <= np.iinfo(np.uint16).max) & (ring == np.round(ring))
        if not np.all(ok):
            raise ScanError(f"{source}: field 'ring' must hold integers 0..65535, got "
                            f"{int(np.count_nonzero(~ok))} other value(s) (dtype {ring.dtype})")
    if scan.dtype != SCAN_DTYPE:
        # Copy field by field: ndarray.astype maps structured fields by *position*, which
        # would scramble an array whose fields are in another order or has extra fields.
        out = np.empty(len(scan), dtype=SCAN_DTYPE)
        for f in SCAN_DTYPE.names:
            out[f] = scan[f]
        scan = out
    return scan


def scan_xyz(scan: np.ndarray, dtype=np.float64) -> np.ndarray:
    """(N, 3) coordinates of a scan, metres, lidar frame."""
    return np.stack([scan["x"], scan["y"], scan["z"]], axis=-1).astype(dtype, copy=False)


# ---------------------------------------------------------------- SE(3) helpers

def se3(R=None, t=None) -> np.ndarray:
    """4x4 pose from a 3x3 rotation and a translation (either may be None)."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = t
    return T


def se3_inverse(T: np.ndarray) -> np.ndarray:
    """Inverse of one (4, 4) or many (N, 4, 4) rigid transforms."""
    T = np.asarray(T, dtype=np.float64)
    Ti = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    Ti[..., :3, :3] = Rt
    Ti[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    Ti[..., 3, 3] = 1.0
    return Ti


def transform_points(T: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """Apply one 4x4 pose to (N, 3) points, or N poses (N, 4, 4) to N points."""
    T = np.asarray(T)
    if T.ndim == 2:
        return xyz @ T[:3, :3].T + T[:3, 3]
    return np.einsum("nij,nj->ni", T[:, :3, :3], xyz) + T[:, :3, 3]


def is_se3(T: np.ndarray, atol: float = 1e-6) -> bool:
    """True when every pose in ``T`` (4x4 or Nx4x4) is a proper rigid transform."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape[-2:] != (4, 4) or not np.all(np.isfinite(T)):
        return False
    R = T[..., :3, :3]
    eye = np.broadcast_to(np.eye(3), R.shape)
    ok_R = np.allclose(np.swapaxes(R, -1, -2) @ R, eye, atol=atol)
    ok_det = np.allclose(np.linalg.det(R), 1.0, atol=atol)
    ok_row = np.allclose(T[..., 3, :], np.array([0.0, 0.0, 0.0, 1.0]), atol=atol)
    return bool(ok_R and ok_det and ok_row)


def quat_wxyz_from_matrix(R: np.ndarray) -> np.ndarray:
    """(…, 4) unit quaternions (w, x, y, z) with w >= 0 from (…, 3, 3) rotations."""
    q = Rotation.from_matrix(np.asarray(R).reshape(-1, 3, 3)).as_quat()  # xyzw
    q = np.concatenate([q[:, 3:], q[:, :3]], axis=1)
    q[q[:, 0] < 0] *= -1.0
    return q.reshape(np.shape(R)[:-2] + (4,))


def matrix_from_quat_wxyz(q: np.ndarray) -> np.ndarray:
    """(…, 3, 3) rotation matrices from (…, 4) quaternions (w, x, y, z); normalises."""
    q = np.asarray(q, dtype=np.float64)
    R = Rotation.from_quat(q.reshape(-1, 4)[:, [1, 2, 3, 0]]).as_matrix()
    return R.reshape(q.shape[:-1] + (3, 3))


def interpolate_poses(stamps: np.ndarray, poses: np.ndarray, t_query: np.ndarray) -> np.ndarray:
    """Poses at ``t_query`` by linear translation and slerp rotation between ``stamps``.

    Queries outside [stamps[0], stamps[-1]] are clamped to the ends.
    """
    stamps = np.asarray(stamps, dtype=np.float64)
    t_query = np.clip(np.asarray(t_query, dtype=np.float64), stamps[0], stamps[-1])
    out = np.tile(np.eye(4), (len(t_query), 1, 1))
    if len(stamps) == 1:
        out[:] = poses[0]
        return out
    slerp = Slerp(stamps, Rotation.from_matrix(poses[:, :3, :3]))
    out[:, :3, :3] = slerp(t_query).as_matrix()
    for k in range(3):
        out[:, k, 3] = np.interp(t_query, stamps, poses[:, k, 3])
    return out


# ------------------------------------------------------------------ Trajectory

def first_unordered(stamps) -> int | None:
    """Index of the first stamp that is not after its predecessor (stamps must increase strictly), or None."""
    d = np.diff(np.asarray(stamps, dtype=np.float64).reshape(-1))
    bad = np.flatnonzero(~(d > 0))
    return int(bad[0]) + 1 if len(bad) else None


@dataclass(frozen=True)
class Trajectory:
    """Timestamped poses: ``stamps`` (N,) float64 seconds, ``poses`` (N, 4, 4) T_world_frame.

    Stamps must be strictly increasing and poses proper rigid transforms.
    File I/O lives in :mod:`legosm.io.tum` (TUM) and :mod:`legosm.io.kitti` (KITTI).
    """

    stamps: np.ndarray
    poses: np.ndarray

    def __post_init__(self):
        stamps = np.ascontiguousarray(self.stamps, dtype=np.float64).reshape(-1)
        poses = np.ascontiguousarray(self.poses, dtype=np.float64)
        if poses.ndim != 3 or poses.shape[1:] != (4, 4):
            raise TrajectoryError(f"poses must be (N, 4, 4), got shape {poses.shape}")
        if len(stamps) != len(poses):
            raise TrajectoryError(f"{len(stamps)} stamps but {len(poses)} poses")
        if not np.all(np.isfinite(stamps)):
            raise TrajectoryError("stamps contain NaN/inf")
        j = first_unordered(stamps)
        if j is not None:
            raise TrajectoryError(f"stamps must be strictly increasing: stamp[{j}]={stamps[j]!r} "
                                  f"<= stamp[{j - 1}]={stamps[j - 1]!r}")
        if len(poses) and not is_se3(poses, atol=1e-5):
            raise TrajectoryError("poses are not all proper SE(3) transforms (R^T R = I, det R = 1)")
        object.__setattr__(self, "stamps", stamps)
        object.__setattr__(self, "poses", poses)

    def __len__(self) -> int:
        return len(self.stamps)

    @property
    def positions_xyz(self) -> np.ndarray:
        """(N, 3) translations, metres, world frame."""
        return self.poses[:, :3, 3]

    @property
    def orientations_quat_wxyz(self) -> np.ndarray:
        """(N, 4) unit quaternions (w, x, y, z)."""
        return quat_wxyz_from_matrix(self.poses[:, :3, :3])

    @classmethod
    def from_positions_quats(cls, stamps, xyz, quat_wxyz) -> "Trajectory":
        """Build from (N,) stamps, (N, 3) positions and (N, 4) wxyz quaternions."""
        xyz = np.asarray(xyz, dtype=np.float64)
        poses = np.tile(np.eye(4), (len(xyz), 1, 1))
        if len(xyz):
            poses[:, :3, :3] = matrix_from_quat_wxyz(np.asarray(quat_wxyz).reshape(-1, 4))
            poses[:, :3, 3] = xyz
        return cls(np.asarray(stamps, dtype=np.float64), poses)

    def path_length(self) -> float:
        """Sum of the distances between consecutive positions, metres."""
        if len(self) < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(self.positions_xyz, axis=0), axis=1).sum())

    def interpolate(self, t_query) -> np.ndarray:
        """(M, 4, 4) poses at ``t_query`` (clamped to the trajectory's time span)."""
        return interpolate_poses(self.stamps, self.poses, np.atleast_1d(t_query))


# -------------------------------------------------------------------- Keyframe

@dataclass
class Keyframe:
    """A mapping keyframe: pose T_world_lidar (4x4, updated on loop correction) and its downsampled feature clouds
    in the lidar (body) frame at the scan stamp."""

    id: int  # 0-based keyframe id = graph key index
    scan_index: int  # index of the scan in the input sequence
    stamp: float  # seconds
    T_world_lidar: np.ndarray  # (4, 4) float64
    corner: np.ndarray  # (N, 3) float32 body frame
    surf: np.ndarray  # (M, 3) float32 body frame (surf + outlier points)
    points: np.ndarray | None = None
    """(K, 3) float32 body frame: every non-ground point of the scan (LeGO-LOAM's ground mask), deskewed and
    voxelised; kept only when SegMatch runs (its local-map input)."""

