"""Loop-closure candidates and their verification (ALGORITHM §4 "Loop closure", §8).

A detector looks at the keyframes so far and returns at most one :class:`LoopClosure` between the
newest keyframe (the query) and an older one (the match). The pipeline adds it to the pose graph as
``BetweenFactor(query, match, T_query_match)`` and then corrects the keyframe poses.

Detectors: :class:`~legosm.loops.euclidean.EuclideanLoopDetector` (LeGO-LOAM's radius search + ICP) and
:class:`~legosm.loops.segmatch.SegMatchLoopDetector` (segment place recognition + ICP seeded with its
alignment); both pass the same check, :func:`legosm.loops.icp.icp_verify`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, Sequence, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from legosm.config import LoopConfig
    from legosm.types import Keyframe

__all__ = ["LoopClosure", "LoopDetector", "make_detectors", "EuclideanLoopDetector", "pcl_fitness"]


@dataclass(frozen=True)
class LoopClosure:
    """An accepted loop closure between the newest keyframe and an older place."""

    query: int  # keyframe id of the newest keyframe
    match: int  # keyframe id of the older place
    T_query_match: np.ndarray  # (4, 4) measured relative pose T_world_query^-1 T_world_match, after correction
    fitness_m2: float  # PCL-style fitness: mean squared NN distance of the aligned source, m^2
    score: float  # method-specific score (euclidean: candidate distance before ICP, m)
    method: str  # 'euclidean' or 'segmatch'


@runtime_checkable
class LoopDetector(Protocol):
    """Finds at most one loop closure for the newest keyframe, ``keyframes[-1]``.

    ``keyframes[i]`` is keyframe id i, with its current pose estimate T_world_lidar.
    """

    method: str

    def detect(self, keyframes: Sequence[Keyframe]) -> LoopClosure | None: ...


def make_detectors(cfg: LoopConfig) -> list[LoopDetector]:
    """The detectors selected by ``cfg.method``: 'none' -> [], 'euclidean', 'segmatch', or 'both'
    (LeGO-LOAM-SM: SegMatch and the Euclidean radius search as independent sources, ALGORITHM §8).

    The pipeline runs every detector at each attempt and adds every closure found.
    """
    if cfg.method == "none":
        return []
    out: list[LoopDetector] = []
    if cfg.method in ("segmatch", "both"):
        from legosm.loops.segmatch import SegMatchLoopDetector

        out.append(SegMatchLoopDetector(cfg.segmatch, cfg.euclidean))
    if cfg.method in ("euclidean", "both"):
        out.append(EuclideanLoopDetector(cfg.euclidean))
    if not out:
        raise ValueError(f"unknown loop method {cfg.method!r}; valid: 'none', 'euclidean', 'segmatch', 'both'")
    return out


# At the bottom: euclidean.py imports LoopClosure from this (then partly initialised) package.
from legosm.loops.euclidean import EuclideanLoopDetector  # noqa: E402
from legosm.loops.icp import pcl_fitness  # noqa: E402
