"""LeGO-LOAM's own loop closure: radius search over keyframe positions + ICP (ALGORITHM §4 "Loop closure").

Among the keyframe positions (current estimates), the nearest one within ``search_radius_m`` of the
newest keyframe whose stamp differs by more than ``min_time_gap_s`` is the candidate; it is verified by
:func:`legosm.loops.icp.icp_verify` from the identity, i.e. the drifted poses as they are.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from legosm.config import EuclideanLoopConfig
from legosm.loops.closure import LoopClosure
from legosm.loops.icp import icp_verify
from legosm.types import Keyframe

__all__ = ["EuclideanLoopDetector"]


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
        found = self.candidate(keyframes)
        if found is None:
            return None
        cand, dist = found
        verified = icp_verify(keyframes, cand, self.cfg)
        if verified is None:
            return None
        T_query_match, fitness = verified
        return LoopClosure(query=int(keyframes[-1].id), match=int(keyframes[cand].id), T_query_match=T_query_match,
                           fitness_m2=fitness, score=dist, method=self.method)
