"""True loop pairs of a sequence: scan pairs whose true sensor positions are closer than ``radius_m``
(3 m) and whose stamps are more than ``min_gap_s`` (30 s) apart. World frame, metres, seconds."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from legosm.errors import WorldError

__all__ = ["LoopPairs", "true_loop_pairs"]


@dataclass
class LoopPairs:
    """True loop pairs: ``query`` (the later scan) and ``match`` (the earlier), 0-based scan indices."""

    query: np.ndarray
    match: np.ndarray
    distance_m: np.ndarray
    dt_s: np.ndarray
    radius_m: float
    min_gap_s: float

    def __len__(self) -> int:
        return len(self.query)

    def to_csv(self) -> str:
        lines = ["query_scan,match_scan,distance_m,dt_s"]
        lines += [f"{q},{m},{d:.4f},{t:.3f}" for q, m, d, t in zip(self.query, self.match, self.distance_m, self.dt_s)]
        return "\n".join(lines) + "\n"

    @property
    def query_scans(self) -> np.ndarray:
        """Scans that have at least one true loop partner (sorted)."""
        return np.unique(self.query)


def true_loop_pairs(stamps, positions_xyz, radius_m: float = 3.0, min_gap_s: float = 30.0) -> LoopPairs:
    """All scan pairs closer than ``radius_m`` (3-D sensor positions) and more than ``min_gap_s`` apart."""
    t = np.asarray(stamps, dtype=np.float64)
    p = np.asarray(positions_xyz, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) != len(t):
        raise WorldError(f"loop pairs need (N,) stamps and (N, 3) positions, got {t.shape} and {p.shape}")
    if len(t) < 2:
        e = np.zeros(0, dtype=np.int64)
        return LoopPairs(e, e, np.zeros(0), np.zeros(0), radius_m, min_gap_s)
    pairs = cKDTree(p).query_pairs(radius_m, output_type="ndarray")
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        q, m = np.maximum(i, j), np.minimum(i, j)
        dt = t[q] - t[m]
        keep = dt > min_gap_s
        q, m, dt = q[keep], m[keep], dt[keep]
        order = np.lexsort((m, q))
        q, m, dt = q[order], m[order], dt[order]
    else:
        q = m = np.zeros(0, dtype=np.int64)
        dt = np.zeros(0)
    d = np.linalg.norm(p[q] - p[m], axis=1)
    return LoopPairs(q.astype(np.int64), m.astype(np.int64), d, dt, float(radius_m), float(min_gap_s))
