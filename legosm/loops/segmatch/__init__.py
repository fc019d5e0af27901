"""SegMatch loop closure (ALGORITHM §5, §8): place recognition from segments of the non-ground map.

At each attempt on a new keyframe:

1. :class:`~.segments.SegmentMap` re-segments the recent local map when due (every
   ``segmentation_interval_m``) and stores the segments relative to their keyframes;
2. the new segments (source) are compared with the segments last seen more than
   ``min_time_between_s`` ago (target): the ``knn`` nearest targets in standardised descriptor
   space (:mod:`.descriptors`) are candidates, and the random forest (:mod:`.classifier`; the
   descriptor-distance threshold without a model) keeps the likely ones;
3. the maximum clique of the centroid consistency graph (:mod:`.verification`) with at least
   ``min_cluster_size`` matches gives the alignment of the source segments onto the target map;
4. the match keyframe is the old keyframe nearest to the matched target centroids; ICP seeded
   with the SegMatch alignment (not the drifted poses) verifies it with the same fitness check as
   the Euclidean detector (:func:`legosm.loops.icp.icp_verify`).
"""
from __future__ import annotations

import logging
import time
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from legosm.config import EuclideanLoopConfig, SegMatchConfig
from legosm.loops.closure import LoopClosure
from legosm.loops.icp import icp_verify
from legosm.loops.segmatch.classifier import ForestModel, load_model, pair_features
from legosm.loops.segmatch.segments import SegmentBatch, SegmentMap
from legosm.loops.segmatch.verification import Consensus, consistent_set
from legosm.types import Keyframe, se3_inverse

__all__ = ["SegMatchLoopDetector", "SegmentMap", "match_segments"]

_log = logging.getLogger("legosm.loops")


def match_segments(src_feats: np.ndarray, tgt_feats: np.ndarray, cfg: SegMatchConfig,
                   model: ForestModel | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Candidate matches (source idx, target idx, score in [0, 1]) after retrieval and the second stage."""
    ok_s = np.flatnonzero(np.all(np.isfinite(src_feats), axis=1))
    ok_t = np.flatnonzero(np.all(np.isfinite(tgt_feats), axis=1))
    empty = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0))
    if len(ok_s) == 0 or len(ok_t) == 0:
        return empty
    if model is not None:
        mean, std = model.feature_mean, model.feature_std
    else:
        mean, std = tgt_feats[ok_t].mean(axis=0), tgt_feats[ok_t].std(axis=0)
    std = np.where(std > 1e-9, std, 1.0)
    zs, zt = (src_feats[ok_s] - mean) / std, (tgt_feats[ok_t] - mean) / std
    k = min(cfg.knn, len(ok_t))
    dist, j = cKDTree(zt).query(zs, k=k)
    dist, j = dist.reshape(len(ok_s), k), j.reshape(len(ok_s), k)
    si = np.repeat(ok_s, k)
    ti = ok_t[j.ravel()]
    if model is not None:
        score = model.predict_proba(pair_features(src_feats[si], tgt_feats[ti]))
        keep = score >= cfg.min_match_probability
    else:
        score = np.exp(-dist.ravel())
        keep = dist.ravel() <= cfg.max_feature_distance
    si, ti, score = si[keep], ti[keep], score[keep]
    if len(si) > cfg.max_candidates:
        best = np.argsort(-score, kind="stable")[:cfg.max_candidates]
        si, ti, score = si[best], ti[best], score[best]
    return si, ti, score


class SegMatchLoopDetector:
    """SegMatch candidates verified by ICP. ``last`` holds the latest attempt's diagnostics."""

    method = "segmatch"

    def __init__(self, cfg: SegMatchConfig | None = None, icp: EuclideanLoopConfig | None = None,
                 keep_points: bool = False):
        self.cfg = cfg if cfg is not None else SegMatchConfig()
        self.icp = icp if icp is not None else EuclideanLoopConfig()
        self.model = load_model(self.cfg.model)
        self.map = SegmentMap(self.cfg, keep_points=keep_points)
        self.points_leaf_m = self.cfg.points_leaf_m
        self.robust = self.cfg.robust
        self.last: dict = {}

    def propose(self, keyframes: Sequence[Keyframe]) -> tuple[int, np.ndarray, Consensus] | None:
        """(match keyframe, T_init for ICP, consensus) when the segments recognise an old place, else None."""
        cfg = self.cfg
        self.last = {}
        if not self.map.due(keyframes):
            return None
        t0 = time.perf_counter()
        batch: SegmentBatch = self.map.segment(keyframes)
        now = float(keyframes[-1].stamp)
        target = np.flatnonzero(self.map.last_seen <= now - cfg.min_time_between_s)
        self.last = {"source": len(batch), "target": len(target), "segment_ms": 1e3 * (time.perf_counter() - t0)}
        if len(batch) < cfg.min_cluster_size or len(target) < cfg.min_target_segments:
            return None
        t0 = time.perf_counter()
        si, ti, _ = match_segments(batch.features, self.map.features[target], cfg, self.model)
        self.last["candidates"] = len(si)
        tgt_world = self.map.world_centroids(keyframes, target)
        t1 = time.perf_counter()
        cons = consistent_set(batch.centroids, tgt_world, si, ti, resolution_m=cfg.consistency_m,
                              min_size=cfg.min_cluster_size)
        self.last.update(match_ms=1e3 * (t1 - t0), verify_ms=1e3 * (time.perf_counter() - t1))
        if cons is None:
            return None
        self.last["clique"], self.last["rmse_m"] = len(cons.members), cons.rmse_m
        if cons.rmse_m > cfg.max_alignment_rmse_m:
            return None
        # T_target_source maps the query (anchor) frame into the world of the target map; ICP works on
        # world clouds placed with the drifted query pose, so its seed is T_world_query' T_world_query^-1.
        T_init = cons.T_target_source @ se3_inverse(keyframes[-1].T_world_lidar)
        # The match keyframe: the old keyframe nearest to where the alignment puts the query (SegMatch takes
        # the one nearest the matched target centroids, which can be 20 m away along a corridor: little overlap).
        stamps = np.array([kf.stamp for kf in keyframes])
        old = np.flatnonzero(stamps <= now - cfg.min_time_between_s)
        if len(old) == 0:
            return None
        pos = np.array([keyframes[i].T_world_lidar[:3, 3] for i in old])
        match = int(old[np.argmin(np.linalg.norm(pos - cons.T_target_source[:3, 3], axis=1))])
        return match, T_init, cons

    def detect(self, keyframes: Sequence[Keyframe]) -> LoopClosure | None:
        """A verified loop closure between ``keyframes[-1]`` and an older keyframe, or None."""
        found = self.propose(keyframes)
        if found is None:
            return None
        match, T_init, cons = found
        verified = icp_verify(keyframes, match, self.icp, T_init)
        if verified is None:
            self.last["icp"] = "rejected"
            return None
        T_query_match, fitness = verified
        return LoopClosure(query=int(keyframes[-1].id), match=match, T_query_match=T_query_match,
                           fitness_m2=fitness, score=float(len(cons.members)), method=self.method)
