"""KITTI odometry files: ``poses.txt`` (3x4 row-major per line), ``times.txt`` and folders.

A KITTI sequence folder holds ``velodyne/NNNNNN.bin`` (float32 x, y, z, reflectance per
point, metres, lidar frame), ``times.txt`` (seconds) and optionally ``poses.txt`` and
``calib.txt``. KITTI's ground-truth poses are those of the left camera (cam0) relative to
its first pose; when ``calib.txt`` holds ``Tr`` (T_cam0_velo), :class:`KittiSequence`
converts them to T_world_lidar with world = the lidar frame of the first scan.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from legosm.errors import FormatError, SequenceError, TrajectoryError
from legosm.io.atomic import atomic_write_text
from legosm.io.source import nonfinite_allowed
from legosm.io.tum import check_stamps, rows_from_text
from legosm.sensors import SENSOR_PRESETS, SensorSpec, ring_from_elevation
from legosm.types import SCAN_DTYPE, Trajectory, is_se3, se3_inverse, validate_scan

__all__ = [
    "read_kitti_poses",
    "write_kitti_poses",
    "read_kitti_times",
    "read_kitti_bin",
    "read_kitti_calib",
    "read_kitti_tr",
    "lidar_poses_from_cam0",
    "KittiSequence",
    "KITTI_HDL64",
]

#: Velodyne HDL-64E of KITTI: the ``hdl64e`` preset (two blocks of 32 beams, 1/3 and 1/2 deg apart).
#: ``columns`` (2048) is the usual range-image width for KITTI, not a driver constant.
KITTI_HDL64 = SENSOR_PRESETS["hdl64e"]


def _read_text(path: Path, what: str) -> str:
    try:
        return path.read_text()
    except FileNotFoundError:
        raise FormatError(f"{path}: no such {what} file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise FormatError(f"{path}: cannot read {what} file: {e}") from None


def read_kitti_times(path) -> np.ndarray:
    """(N,) float64 stamps in seconds, one per line of a KITTI ``times.txt``."""
    path = Path(path)
    values, lines = rows_from_text(_read_text(path, "KITTI times"), str(path), 1, "t")
    stamps = values[:, 0]
    check_stamps(stamps, lines, str(path))
    return stamps


def read_kitti_poses(path, stamps=None) -> Trajectory:
    """Read a KITTI poses file: 12 values per line, the row-major top 3x4 of T_world_frame.

    ``stamps`` (seconds, one per pose) default to 0, 1, 2, ...; pass the array from
    :func:`read_kitti_times` for real time stamps.
    """
    path = Path(path)
    values, lines = rows_from_text(_read_text(path, "KITTI poses"), str(path), 12,
                                    "r11 r12 r13 tx r21 r22 r23 ty r31 r32 r33 tz")
    n = len(values)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :] = values.reshape(n, 3, 4)
    bad = [i for i in range(n) if not is_se3(poses[i], atol=1e-5)] if not is_se3(poses, atol=1e-5) else []
    if bad:
        raise TrajectoryError(f"{path}:{lines[bad[0]]}: rotation part is not a proper rotation (R^T R = I, det R = 1)")
    if stamps is None:
        stamps = np.arange(n, dtype=np.float64)
    stamps = np.asarray(stamps, dtype=np.float64).reshape(-1)
    if len(stamps) != n:
        raise TrajectoryError(f"{path}: {n} poses but {len(stamps)} stamps were given")
    try:
        return Trajectory(stamps, poses)
    except TrajectoryError as e:
        raise TrajectoryError(f"{path}: {e}") from None


def write_kitti_poses(path, traj: Trajectory) -> None:
    """Write ``traj`` as a KITTI poses file (stamps are not stored), full float precision."""
    if not isinstance(traj, Trajectory):
        raise TrajectoryError(f"expected a Trajectory, got {type(traj).__name__}")
    rows = traj.poses[:, :3, :].reshape(-1, 12).tolist()
    atomic_write_text(path, "".join(" ".join(map(repr, r)) + "\n" for r in rows))


def read_kitti_calib(path) -> dict[str, np.ndarray]:
    """Matrices of a KITTI ``calib.txt`` (``P0: ...``, ``Tr: ...``) as 4x4 arrays (3x4 padded)."""
    path = Path(path)
    out: dict[str, np.ndarray] = {}
    for lineno, line in enumerate(_read_text(path, "KITTI calib").splitlines(), start=1):
        if not line.strip():
            continue
        key, sep, rest = line.partition(":")
        try:
            vals = np.array(rest.split(), dtype=np.float64)
        except ValueError:
            raise FormatError(f"{path}:{lineno}: not a number in entry {key.strip()!r}") from None
        if not sep or vals.size != 12:
            raise FormatError(f"{path}:{lineno}: expected 'KEY: 12 values', got {line[:60]!r}")
        T = np.eye(4)
        T[:3, :] = vals.reshape(3, 4)
        out[key.strip()] = T
    return out


def read_kitti_tr(path) -> np.ndarray:
    """T_cam0_velo (4x4): the ``Tr`` entry of a KITTI ``calib.txt``."""
    mats = read_kitti_calib(path)
    if "Tr" not in mats:
        raise FormatError(f"{path}: no 'Tr' entry (T_cam0_velo); keys are {sorted(mats)}")
    T_cam0_velo = mats["Tr"]
    if not is_se3(T_cam0_velo, atol=1e-5):
        raise FormatError(f"{path}: 'Tr' is not a proper rigid transform (R^T R = I, det R = 1)")
    return T_cam0_velo


def lidar_poses_from_cam0(traj: Trajectory, T_cam0_velo: np.ndarray) -> Trajectory:
    """KITTI ground truth (cam0 poses relative to the first cam0 pose) as T_world_lidar, world = first lidar frame.

    T_world_lidar = T_cam0_velo^-1 @ T_cam0start_cam0 @ T_cam0_velo; stamps are kept.
    """
    return Trajectory(traj.stamps, se3_inverse(T_cam0_velo) @ traj.poses @ T_cam0_velo)


def read_kitti_bin(path, elevations_deg=KITTI_HDL64.elevations_deg, allow_nonfinite: bool = False) -> np.ndarray:
    """Scan from a KITTI ``.bin`` (float32 x, y, z, reflectance); ring from elevation, time 0."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise FormatError(f"{path}: cannot read KITTI scan: {e}") from None
    if len(raw) % 16:
        raise FormatError(f"{path}: size {len(raw)} bytes is not a multiple of 16 "
                          f"(4 float32 x, y, z, reflectance per point): truncated or not a KITTI scan")
    pts = np.frombuffer(raw, dtype="<f4").reshape(-1, 4)
    scan = np.zeros(len(pts), dtype=SCAN_DTYPE)
    scan["x"], scan["y"], scan["z"], scan["intensity"] = pts[:, 0], pts[:, 1], pts[:, 2], pts[:, 3]
    scan = validate_scan(scan, source=str(path), allow_empty=True, allow_nonfinite=allow_nonfinite)
    with np.errstate(invalid="ignore"):
        scan["ring"] = ring_from_elevation(pts[:, 0], pts[:, 1], pts[:, 2], elevations_deg)
    return scan


class KittiSequence:
    """A KITTI odometry sequence folder as a :class:`~legosm.io.source.ScanSource`.

    ``folder/velodyne/*.bin`` and ``folder/times.txt`` are required. Ground truth comes
    from ``poses`` (default ``folder/poses.txt`` if present), converted to T_world_lidar
    with ``Tr`` from ``calib`` (default ``folder/calib.txt`` if present); without a calib
    file the poses are taken as lidar poses unchanged.
    """

    def __init__(self, folder, poses=None, calib=None, sensor: SensorSpec = KITTI_HDL64, nonfinite: str = "error"):
        self._allow_nonfinite = nonfinite_allowed(nonfinite)
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise SequenceError(f"{self.folder}: no such KITTI sequence folder")
        vel = self.folder / "velodyne"
        self.files = sorted(vel.glob("*.bin"))
        if not self.files:
            raise SequenceError(f"{vel}: no .bin scans (expected velodyne/000000.bin, ...)")
        times = self.folder / "times.txt"
        if not times.is_file():
            raise SequenceError(f"{times}: missing (one stamp in seconds per scan)")
        self.stamps = read_kitti_times(times)
        if len(self.stamps) != len(self.files):
            raise SequenceError(f"{self.folder}: {len(self.files)} scans in velodyne/ but "
                                f"{len(self.stamps)} stamps in times.txt")
        self.sensor = sensor
        self.ground_truth = None
        poses = Path(poses) if poses is not None else self.folder / "poses.txt"
        if poses.is_file():
            gt = read_kitti_poses(poses, self.stamps)
            calib = Path(calib) if calib is not None else self.folder / "calib.txt"
            if calib.is_file():
                gt = lidar_poses_from_cam0(gt, read_kitti_tr(calib))
            self.ground_truth = gt
        elif poses != self.folder / "poses.txt":
            raise SequenceError(f"{poses}: no such KITTI poses file")

    def __len__(self) -> int:
        return len(self.files)

    def __getitem__(self, i: int) -> np.ndarray:
        if not -len(self) <= i < len(self):
            raise IndexError(f"scan index {i} out of range for {len(self)} scans")
        return read_kitti_bin(self.files[i], self.sensor.elevations_deg, allow_nonfinite=self._allow_nonfinite)

    def __iter__(self):
        return (self[i] for i in range(len(self)))
