"""The map-keyframe recorder: the whole deskewed clouds kept for the map products, anchored to keyframes.

A scan's cloud is kept when it is ``maps.keyframe_spacing_m`` or ``maps.keyframe_interval_s`` from the last one
kept (points within ``maps.max_range_m``, voxelised at ``maps.keyframe_leaf_m``, float32, lidar frame); its pose
is anchored to the latest keyframe, so loop corrections move it (:mod:`legosm.keyframes`).

A scan is not kept while the sensor tilts fast: when the roll/pitch rate (the angle between the z axes of
consecutive mapped poses over their time apart) before or after it exceeds ``maps.keyframe_max_tilt_rate_dps``,
the next calm scan is taken instead. A crawler rolling over a 0.08 m speed bump pitches at up to 58 deg/s;
the constant-velocity deskew then bends the sweep (parking garage, seed 0: one keyframe on a bump put a ring
of floor 0.9 m under the floor 18 m away, which tilted that stretch's ground plane). So the decision on a
due scan waits for the next mapped scan.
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
        self._prev: tuple[np.ndarray, float, float] | None = None  # (pose, stamp, tilt rate into it) last offered
        self._pending = None  # a due scan waiting for the tilt rate after it: (MapCloud fields..., pose, cloud fn)

    def _tilt_rate(self, T: np.ndarray, stamp: float) -> float:
        if self._prev is None or stamp <= self._prev[1]:
            return 0.0
        c = float(np.clip(self._prev[0][:3, 2] @ T[:3, 2], -1.0, 1.0))
        return float(np.degrees(np.arccos(c))) / (stamp - self._prev[1])

    def offer(self, scan_index: int, stamp: float, T_slam_lidar: np.ndarray, xyz_in_range, store: KeyframeStore):
        """Keep this scan's cloud when it is due and the sensor was not tilting fast around it (module
        docstring). ``xyz_in_range()`` returns the deskewed points (N, 3) within ``maps.max_range_m``, lidar frame;
        called only when the cloud is kept."""
        mc = self.cfg
        rate = self._tilt_rate(T_slam_lidar, stamp)
        limit = mc.keyframe_max_tilt_rate_dps
        if self._pending is not None:
            if limit is None or rate <= limit:
                self._commit()
            self._pending = None
        self._prev = (T_slam_lidar.copy(), stamp, rate)
        if self._last is not None:
            T_last, t_last = self._last
            if pose_distance(T_last, T_slam_lidar)[0] < mc.keyframe_spacing_m and stamp - t_last < mc.keyframe_interval_s:
                return
        if limit is not None and rate > limit:
            return
        self._pending = (scan_index, stamp, store.anchor_of(T_slam_lidar), T_slam_lidar.copy(), xyz_in_range)
        if limit is None:
            self._commit()
            self._pending = None

    def _commit(self) -> None:
        scan_index, stamp, anchor, T, xyz_in_range = self._pending
        self._last = (T, stamp)
        cloud = voxel_downsample(xyz_in_range(), self.cfg.keyframe_leaf_m).astype(np.float32)
        self.clouds.append(MapCloud(scan_index, stamp, anchor, cloud))

    def map_keyframes(self, store: KeyframeStore, T_out: np.ndarray):
        """The kept clouds under their current poses, ``T_out`` (output world <- SLAM frame) applied
        (:class:`legosm.maps.MapKeyframes`)."""
        from legosm.maps.pointcloud import MapKeyframes

        if self._pending is not None:  # the last due scan: nothing came after it to judge it by
            self._commit()
            self._pending = None
        poses = T_out @ store.resolve([m.anchor for m in self.clouds])
        return MapKeyframes.from_clouds([m.scan_index for m in self.clouds], [m.stamp for m in self.clouds], poses,
                                        [m.points for m in self.clouds])
