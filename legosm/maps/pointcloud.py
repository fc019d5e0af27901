"""Map keyframes (the input of every map product) and the global point-cloud map.

A *map keyframe* is a mapped scan that keeps its whole deskewed cloud (ground included),
voxelised at ``maps.keyframe_leaf_m`` and cut at ``maps.max_range_m``, in the lidar frame at
its deskew reference time, taken every ``maps.keyframe_spacing_m`` of travel or
``maps.keyframe_interval_s``; its final pose ``T_world_lidar`` follows the SLAM keyframe it is
anchored to through every loop correction. ``OUT/map_keyframes.npz``
stores them so ``legosm map OUT`` can rebuild the products with other parameters:

=============  ==============  ===============================================
key            dtype, shape    meaning
=============  ==============  ===============================================
format         str             ``legosm-map-keyframes/1``
scan_index     int64 (K,)      0-based scan of the source
stamp          float64 (K,)    seconds
T_world_lidar  float64 (K,4,4) final pose
offsets        int64 (K+1,)    keyframe k's points are ``points[offsets[k]:offsets[k+1]]``
points         float32 (N,3)   metres, lidar frame
=============  ==============  ===============================================

The global map (``map.pcd``) is every map keyframe's cloud in the world frame, one centroid
per ``maps.pcd_leaf_m`` voxel (PCL VoxelGrid), ground and people included, as the paper's
point-cloud map.
"""
from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from legosm.errors import FormatError
from legosm.io.atomic import atomic_write_bytes
from legosm.voxel import voxel_keys

__all__ = ["MapKeyframes", "GlobalMap", "global_map", "MAP_KEYFRAMES_FORMAT"]

MAP_KEYFRAMES_FORMAT = "legosm-map-keyframes/1"


@dataclass
class MapKeyframes:
    """K map keyframes: poses (K, 4, 4) world <- lidar and their clouds (lidar frame, float32)."""

    scan_index: np.ndarray
    stamp: np.ndarray
    T_world_lidar: np.ndarray
    offsets: np.ndarray
    points: np.ndarray

    def __len__(self) -> int:
        return len(self.scan_index)

    @classmethod
    def from_clouds(cls, scan_index, stamp, poses, clouds) -> "MapKeyframes":
        clouds = [np.asarray(c, dtype=np.float32).reshape(-1, 3) for c in clouds]
        offsets = np.concatenate([[0], np.cumsum([len(c) for c in clouds])]).astype(np.int64)
        pts = np.concatenate(clouds) if clouds else np.zeros((0, 3), np.float32)
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
        return cls(np.asarray(scan_index, dtype=np.int64), np.asarray(stamp, dtype=np.float64), poses, offsets, pts)

    def cloud(self, k: int) -> np.ndarray:
        return self.points[self.offsets[k]:self.offsets[k + 1]]

    @property
    def origins(self) -> np.ndarray:
        """(K, 3) sensor positions, world frame."""
        return self.T_world_lidar[:, :3, 3].copy()

    def keyframe_of_point(self) -> np.ndarray:
        """(N,) int64 map keyframe of every stored point."""
        return np.repeat(np.arange(len(self)), np.diff(self.offsets))

    def world_points(self) -> np.ndarray:
        """(N, 3) float64 every stored point in the world frame (same order as ``points``)."""
        k = self.keyframe_of_point()
        R, t = self.T_world_lidar[k, :3, :3], self.T_world_lidar[k, :3, 3]
        return np.einsum("nij,nj->ni", R, self.points.astype(np.float64)) + t

    def with_poses(self, poses: np.ndarray) -> "MapKeyframes":
        return MapKeyframes(self.scan_index, self.stamp, np.asarray(poses, dtype=np.float64), self.offsets,
                            self.points)

    def save(self, path: str | Path) -> Path:
        buf = io.BytesIO()
        np.savez(buf, format=np.array(MAP_KEYFRAMES_FORMAT), scan_index=self.scan_index, stamp=self.stamp,
                 T_world_lidar=self.T_world_lidar, offsets=self.offsets, points=self.points)
        atomic_write_bytes(Path(path), buf.getvalue())
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> "MapKeyframes":
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except FileNotFoundError:
            raise FormatError(f"{path}: no map keyframes (run `legosm slam` with maps enabled)") from None
        except (OSError, ValueError) as e:
            raise FormatError(f"{path}: not a map keyframes file: {e}") from None
        need = ("format", "scan_index", "stamp", "T_world_lidar", "offsets", "points")
        missing = [k for k in need if k not in data]
        if missing:
            raise FormatError(f"{path}: map keyframes file lacks {missing}")
        if str(data["format"]) != MAP_KEYFRAMES_FORMAT:
            raise FormatError(f"{path}: format {str(data['format'])!r}, expected {MAP_KEYFRAMES_FORMAT!r}")
        kf = cls(data["scan_index"].astype(np.int64), data["stamp"].astype(np.float64),
                 data["T_world_lidar"].astype(np.float64), data["offsets"].astype(np.int64),
                 data["points"].astype(np.float32))
        k = len(kf.scan_index)
        if (kf.stamp.shape != (k,) or kf.T_world_lidar.shape != (k, 4, 4) or kf.offsets.shape != (k + 1,)
                or kf.points.ndim != 2 or kf.points.shape[1] != 3 or kf.offsets[-1] != len(kf.points)
                or np.any(np.diff(kf.offsets) < 0)):
            raise FormatError(f"{path}: map keyframes arrays have inconsistent shapes")
        if not (np.isfinite(kf.points).all() and np.isfinite(kf.T_world_lidar).all()):
            raise FormatError(f"{path}: map keyframes hold NaN or infinite values")
        return kf


@dataclass
class GlobalMap:
    """The voxelised world-frame map: ``xyz`` (V, 3) centroids and each stored point's voxel ``point_voxel``."""

    xyz: np.ndarray
    point_voxel: np.ndarray
    leaf_m: float


def global_map(world_points: np.ndarray, leaf_m: float) -> GlobalMap:
    """One centroid per ``leaf_m`` voxel of ``world_points`` (N, 3); ``point_voxel[i]`` = voxel of point i."""
    if len(world_points) == 0:
        return GlobalMap(np.zeros((0, 3)), np.zeros(0, dtype=np.int64), leaf_m)
    keys = voxel_keys(world_points, leaf_m)
    _, inv, counts = np.unique(keys, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    xyz = np.empty((len(counts), 3))
    for c in range(3):
        xyz[:, c] = np.bincount(inv, weights=world_points[:, c], minlength=len(counts)) / counts
    return GlobalMap(xyz, inv.astype(np.int64), float(leaf_m))
