"""The map-keyframe recorder: the whole deskewed clouds kept for the map products, anchored to keyframes.

A scan's cloud is kept when it is ``maps.keyframe_spacing_m`` or ``maps.keyframe_interval_s`` from the last one
kept (points within ``maps.max_range_m``, voxelised at ``maps.keyframe_leaf_m``, float32, lidar frame); its pose
is anchored to the latest keyframe, so loop corrections move it (:mod:`legosm.keyframes`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legosm.config import MapsConfig
from legosm.keyframes import Anchor, KeyframeStore
from legosm.lie import pose_distance
from legosm.voxel import voxel_downsample

__all__ = ["MapCloud", "MapKeyframeRecorder"]


@dataclass
class MapCloud:
    """One kept cloud: its scan, stamp (s), anchor and points (N, 3) float32 in its lidar frame."""

    scan_index: int
    stamp: float
    anchor: Anchor
    points: np.ndarray


class MapKeyframeRecorder:
    def __init__(self, cfg: MapsConfig):
        self.cfg = cfg
        self.clouds: list[MapCloud] = []
        self._last: tuple[np.ndarray, float] | None = None  # (SLAM-frame pose, stamp) of the last cloud kept

    def offer(self, scan_index: int, stamp: float, T_slam_lidar: np.ndarray, xyz_in_range, store: KeyframeStore):
        """Keep this scan's cloud when it is due. ``xyz_in_range()`` returns the deskewed points (N, 3) within
        ``maps.max_range_m``, lidar frame; called only when the cloud is kept."""
        mc = self.cfg
        if self._last is not None:
            T_last, t_last = self._last
            if pose_distance(T_last, T_slam_lidar)[0] < mc.keyframe_spacing_m and stamp - t_last < mc.keyframe_interval_s:
                return
        self._last = (T_slam_lidar.copy(), stamp)
        cloud = voxel_downsample(xyz_in_range(), mc.keyframe_leaf_m).astype(np.float32)
        self.clouds.append(MapCloud(scan_index, stamp, store.anchor_of(T_slam_lidar), cloud))

    def map_keyframes(self, store: KeyframeStore, T_out: np.ndarray):
        """The kept clouds under their current poses, ``T_out`` (output world <- SLAM frame) applied
        (:class:`legosm.maps.MapKeyframes`)."""
        from legosm.maps.pointcloud import MapKeyframes

        poses = T_out @ store.resolve([m.anchor for m in self.clouds])
        return MapKeyframes.from_clouds([m.scan_index for m in self.clouds], [m.stamp for m in self.clouds], poses,
                                        [m.points for m in self.clouds])
