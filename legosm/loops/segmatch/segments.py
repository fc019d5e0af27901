"""The segment map: segments of the recent non-ground local map, stored relative to their keyframes.

Every ``segmentation_interval_m`` of travel, the non-ground clouds of the keyframes of the last
``window_m`` metres (LeGO-LOAM's ground mask removed; body frame, ``points_leaf_m`` voxels) are put
into the newest keyframe's frame (the *anchor*) under their current pose estimates, merged on the
same voxel grid, cropped to a ``radius_m`` cylinder, and segmented (:mod:`.clustering`). Each
segment keeps its centroid in its anchor's frame, so its world position follows the pose graph
when a loop corrects the keyframes. A new segment whose world centroid lies within
``duplicate_distance_m`` of a segment seen in the last ``min_time_between_s`` is the same segment
seen again: the stored copy is replaced by the more complete view (more points) and its
``last_seen`` updated. Older segments are the target map that new places are matched against.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from legosm.config import SegMatchConfig
from legosm.loops.segmatch.clustering import cluster_points
from legosm.loops.segmatch.descriptors import FEATURE_NAMES, describe_segments
from legosm.types import Keyframe, se3_inverse, transform_points
from legosm.voxel import voxel_downsample

__all__ = ["SegmentBatch", "SegmentMap", "local_map"]


@dataclass
class SegmentBatch:
    """The segments of one segmentation of the local map (anchor keyframe frame)."""

    anchor: int  # keyframe id whose frame holds the centroids
    stamp: float  # s, the anchor keyframe's stamp
    centroids: np.ndarray  # (S, 3) anchor frame
    features: np.ndarray  # (S, D)
    n_points: np.ndarray  # (S,)
    ids: np.ndarray  # (S,) ids in the SegmentMap's store
    points: list | None = None  # per segment (n_i, 3) float32 anchor frame, when the map keeps points

    def __len__(self) -> int:
        return len(self.centroids)


def local_map(keyframes: Sequence[Keyframe], cfg: SegMatchConfig) -> tuple[np.ndarray, list[int]]:
    """(points (N, 3) in the newest keyframe's frame, keyframe ids used): the window's non-ground clouds."""
    pos = np.array([kf.T_world_lidar[:3, 3] for kf in keyframes], dtype=np.float64)
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    back = np.concatenate([np.cumsum(step[::-1])[::-1], [0.0]])  # travel from each keyframe to the newest
    window = np.flatnonzero(back <= cfg.window_m)
    # Thin the window to keyframes >= window_spacing_m apart (from the newest back): neighbours 0.3 m apart
    # see nearly the same surfaces, so every third keyframe gives the same voxel map at a third of the cost.
    ids, last = [], None
    for i in window[::-1]:
        if keyframes[i].points is None:
            continue
        if last is None or back[i] - back[last] >= cfg.window_spacing_m - 1e-9:
            ids.append(int(i))
            last = i
    if not ids:
        return np.zeros((0, 3)), []
    T_anchor_world = se3_inverse(keyframes[-1].T_world_lidar)
    clouds = [transform_points(T_anchor_world @ keyframes[i].T_world_lidar,
                               np.asarray(keyframes[i].points, dtype=np.float64)) for i in ids]
    xyz = voxel_downsample(np.concatenate(clouds), cfg.points_leaf_m)
    xyz = xyz[np.hypot(xyz[:, 0], xyz[:, 1]) <= cfg.radius_m]
    return xyz, [int(i) for i in ids]


class SegmentMap:
    """Incremental segment map over keyframes (see the module docstring). ``keep_points`` also keeps each
    stored segment's points (anchor frame, float32) for training and inspection."""

    def __init__(self, cfg: SegMatchConfig | None = None, keep_points: bool = False):
        self.cfg = cfg if cfg is not None else SegMatchConfig()
        self.keep_points = keep_points
        d = len(FEATURE_NAMES)
        self.anchor = np.zeros(0, dtype=np.int64)
        self.centroid = np.zeros((0, 3))  # anchor frame
        self.features = np.zeros((0, d))
        self.n_points = np.zeros(0, dtype=np.int64)
        self.first_seen = np.zeros(0)
        self.last_seen = np.zeros(0)
        self.points: list = []
        self._last_position: np.ndarray | None = None
        self._travel = 0.0
        self._travel_at_segmentation = -np.inf

    def __len__(self) -> int:
        return len(self.anchor)

    def world_centroids(self, keyframes: Sequence[Keyframe], ids: np.ndarray | None = None) -> np.ndarray:
        """(S, 3) world centroids of the stored segments ``ids`` (all by default) under the current poses."""
        ids = np.arange(len(self)) if ids is None else np.asarray(ids, dtype=np.int64)
        if len(ids) == 0:
            return np.zeros((0, 3))
        T = np.array([keyframes[a].T_world_lidar for a in self.anchor[ids]], dtype=np.float64)
        return transform_points(T, self.centroid[ids])

    def due(self, keyframes: Sequence[Keyframe]) -> bool:
        """Track travel; True when the local map should be segmented again."""
        p = np.asarray(keyframes[-1].T_world_lidar[:3, 3], dtype=np.float64)
        if self._last_position is not None:
            self._travel += float(np.linalg.norm(p - self._last_position))
        self._last_position = p
        return self._travel - self._travel_at_segmentation >= self.cfg.segmentation_interval_m - 1e-9

    def segment(self, keyframes: Sequence[Keyframe]) -> SegmentBatch:
        """Segment the local map around ``keyframes[-1]`` now and merge the segments into the store."""
        cfg = self.cfg
        self._travel_at_segmentation = self._travel
        xyz, _ = local_map(keyframes, cfg)
        labels, n = cluster_points(xyz, tolerance_m=cfg.tolerance_m, min_points=cfg.min_points,
                                   max_points=cfg.max_points, method=cfg.segmenter,
                                   max_normal_angle_deg=cfg.max_normal_angle_deg, max_curvature=cfg.max_curvature)
        # Boundary filter: a segment reaching the cylinder's edge is cut and would not match.
        if n:
            r = np.hypot(xyz[:, 0], xyz[:, 1])
            cut = np.zeros(n, dtype=bool)
            seg = labels >= 0
            cut[np.unique(labels[seg & (r > cfg.radius_m - cfg.boundary_margin_m)])] = True
            remap = np.full(n, -1, dtype=np.int64)
            remap[~cut] = np.arange(int((~cut).sum()))
            labels = np.where(seg, remap[np.maximum(labels, 0)], -1)
            n = int((~cut).sum())
        feats, cents = describe_segments(xyz, labels, n)
        counts = np.bincount(labels[labels >= 0], minlength=n)
        pts = None
        if self.keep_points and n:
            order = np.argsort(labels, kind="stable")
            starts = np.searchsorted(labels[order], np.arange(n + 1))
            pts = [xyz[order[starts[i]:starts[i + 1]]].astype(np.float32) for i in range(n)]
        kf = keyframes[-1]
        ids = self._merge(keyframes, int(kf.id), float(kf.stamp), cents, feats, counts, pts)
        return SegmentBatch(anchor=int(kf.id), stamp=float(kf.stamp), centroids=cents, features=feats,
                            n_points=counts, ids=ids, points=pts)

    def _merge(self, keyframes, anchor, stamp, cents, feats, counts, pts) -> np.ndarray:
        cfg = self.cfg
        n = len(cents)
        ids = np.full(n, -1, dtype=np.int64)
        recent = np.flatnonzero(self.last_seen > stamp - cfg.min_time_between_s)
        if n and len(recent) and cfg.duplicate_distance_m > 0:
            world = transform_points(np.asarray(keyframes[anchor].T_world_lidar, dtype=np.float64), cents)
            d, j = cKDTree(self.world_centroids(keyframes, recent)).query(world, k=1,
                                                                       distance_upper_bound=cfg.duplicate_distance_m)
            hit = np.isfinite(d)
            # One stored segment takes at most one new segment (the nearest).
            order = np.argsort(d[hit])
            src = np.flatnonzero(hit)[order]
            _, first = np.unique(j[src], return_index=True)
            ii = src[first]
            sid = recent[j[ii]]
            ids[ii] = sid
            self.last_seen[sid] = stamp
            better = counts[ii] >= self.n_points[sid]
            ii, sid = ii[better], sid[better]
            self.anchor[sid], self.centroid[sid], self.features[sid] = anchor, cents[ii], feats[ii]
            self.n_points[sid] = counts[ii]
            if self.keep_points:
                for i, k in zip(ii, sid):
                    self.points[k] = pts[i]
        new = np.flatnonzero(ids < 0)
        if len(new):
            start = len(self)
            ids[new] = np.arange(start, start + len(new))
            self.anchor = np.concatenate([self.anchor, np.full(len(new), anchor, dtype=np.int64)])
            self.centroid = np.concatenate([self.centroid, cents[new]])
            self.features = np.concatenate([self.features, feats[new]])
            self.n_points = np.concatenate([self.n_points, counts[new]])
            self.first_seen = np.concatenate([self.first_seen, np.full(len(new), stamp)])
            self.last_seen = np.concatenate([self.last_seen, np.full(len(new), stamp)])
            if self.keep_points:
                self.points.extend(pts[i] for i in new)
        return ids
