"""Loop-closure candidates and their verification (ALGORITHM §4 "Loop closure", §8).

A detector looks at the keyframes so far and returns at most one :class:`LoopClosure` between the
newest keyframe (the query) and an older one (the match). The pipeline adds it to the pose graph as
``BetweenFactor(query, match, T_query_match)`` and then corrects the keyframe poses.

Detectors: :class:`~legosm.loops.euclidean.EuclideanLoopDetector` (LeGO-LOAM's radius search + ICP) and
:class:`~legosm.loops.segmatch.SegMatchLoopDetector` (segment place recognition + ICP seeded with its
alignment); both pass the same check, :func:`legosm.loops.icp.icp_verify`.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from legosm.errors import ConfigError
from legosm.loops.closure import LoopClosure, LoopDetector
from legosm.loops.euclidean import EuclideanLoopDetector
from legosm.loops.icp import pcl_fitness

if TYPE_CHECKING:
    from legosm.config import LoopConfig

__all__ = ["LoopClosure", "LoopDetector", "make_detectors", "EuclideanLoopDetector", "pcl_fitness"]


def make_detectors(cfg: LoopConfig) -> list[LoopDetector]:
    """The detectors selected by ``cfg.method``: 'none' -> [], 'euclidean', 'segmatch', or 'both'
    (LeGO-LOAM-SM: SegMatch and the Euclidean radius search as independent sources, ALGORITHM §8).

    The pipeline runs every detector at each attempt and adds every closure found.
    """
    if cfg.method == "none":
        return []
    out: list[LoopDetector] = []
    if cfg.method in ("segmatch", "both"):
        from legosm.loops.segmatch import SegMatchLoopDetector  # lazily: its model and sklearn load only when used

        out.append(SegMatchLoopDetector(cfg.segmatch, cfg.euclidean))
    if cfg.method in ("euclidean", "both"):
        out.append(EuclideanLoopDetector(cfg.euclidean))
    if not out:
        raise ConfigError(f"unknown loop method {cfg.method!r}; valid: 'none', 'euclidean', 'segmatch', 'both'")
    return out
