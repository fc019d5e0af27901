"""What a loop detector returns and the interface every detector has (ALGORITHM §4 "Loop closure")."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, Sequence, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from legosm.types import Keyframe

__all__ = ["LoopClosure", "LoopDetector"]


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
