"""The keyframe store of the pipeline: keyframes in the SLAM frame, and poses anchored to them.

The SLAM frame is the first scan's lidar frame at the deskew reference time (REP-103, metres). An *anchor* is
(keyframe id, T_keyframe_pose): a pose that moves with its keyframe when a loop closure corrects the graph
(id -1: before the first keyframe, the pose itself).
"""
from __future__ import annotations

import numpy as np

from legosm.types import Keyframe, se3_inverse

__all__ = ["Anchor", "KeyframeStore"]

Anchor = tuple[int, np.ndarray]


class KeyframeStore:
    """``keyframes[i]`` is keyframe id i with its current pose ``T_world_lidar`` (SLAM frame)."""

    def __init__(self):
        self.keyframes: list[Keyframe] = []
        self._travel: list[float] = []  # travel (m) at each keyframe, from the poses at its creation
        self._released = 0  # keyframes before this id have had their points freed

    def __len__(self) -> int:
        return len(self.keyframes)

    def add(self, kf: Keyframe) -> None:
        prev = self.keyframes[-1] if self.keyframes else None
        step = 0.0 if prev is None else float(np.linalg.norm(kf.T_world_lidar[:3, 3] - prev.T_world_lidar[:3, 3]))
        self._travel.append((self._travel[-1] if self._travel else 0.0) + step)
        self.keyframes.append(kf)

    def release_points(self, behind_m: float) -> None:
        """Free ``Keyframe.points`` of the keyframes more than ``behind_m`` of travel (at creation) behind the
        newest one; the newest always keeps its own."""
        now = self._travel[-1]
        while self._released < len(self.keyframes) - 1 and now - self._travel[self._released] > behind_m:
            self.keyframes[self._released].points = None
            self._released += 1

    @property
    def last(self) -> Keyframe | None:
        return self.keyframes[-1] if self.keyframes else None

    def anchor_of(self, T: np.ndarray) -> Anchor:
        """(latest keyframe id, T_keyframe_pose), so the pose follows that keyframe's corrections."""
        if self.keyframes:
            kf = self.keyframes[-1]
            return kf.id, se3_inverse(kf.T_world_lidar) @ T
        return -1, T.copy()

    def resolve(self, anchors) -> np.ndarray:
        """(N, 4, 4) SLAM-frame poses of ``anchors`` under the current keyframe poses."""
        out = np.empty((len(anchors), 4, 4))
        for i, (k, rel) in enumerate(anchors):
            out[i] = rel if k < 0 else self.keyframes[k].T_world_lidar @ rel
        return out

    def set_poses(self, poses) -> None:
        """Every keyframe takes its new pose (after a loop closure)."""
        for kf, T in zip(self.keyframes, poses):
            kf.T_world_lidar = T
