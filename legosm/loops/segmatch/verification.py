"""Geometric verification of segment matches (ALGORITHM §5.8, SegMatch HEAD "Incremental").

Candidate matches (source segment i -> target segment a) are nodes of a consistency graph; two
matches are joined when they use different segments on both sides and their centroid distances
agree: | |s_i - s_j| - |t_a - t_b| | <= ``resolution_m``. The largest set of mutually consistent
matches is a maximum clique (networkx, exact, after a k-core prune); a loop candidate needs at
least ``min_size`` matches. The transform between the two centroid sets is a 4-DoF Umeyama fit
(yaw about z plus translation): roll and pitch are observable from gravity-aligned odometry and
the centroids of a straight roadway are nearly collinear, which leaves a full 6-DoF fit free to
spin about the roadway axis. ICP refines all six degrees of freedom afterwards.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Consensus", "consistent_set", "fit_yaw_translation"]


@dataclass(frozen=True)
class Consensus:
    """The largest consistent set of matches and its transform T_target_source (4, 4)."""

    members: np.ndarray  # indices into the candidate match list
    T_target_source: np.ndarray
    rmse_m: float  # centroid residual after the fit


def fit_yaw_translation(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(4, 4) T = [Rz(yaw) | t] minimising sum |dst - T src|^2 over (N, 3) pairs, N >= 2."""
    src, dst = np.asarray(src, dtype=np.float64), np.asarray(dst, dtype=np.float64)
    ms, md = src.mean(axis=0), dst.mean(axis=0)
    a, b = src[:, :2] - ms[:2], dst[:, :2] - md[:2]
    yaw = np.arctan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]), np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = md - T[:3, :3] @ ms
    return T


def consistent_set(src: np.ndarray, dst: np.ndarray, src_idx: np.ndarray, dst_idx: np.ndarray, *,
                   resolution_m: float = 0.4, min_size: int = 6) -> Consensus | None:
    """The maximum clique of the consistency graph of matches ``src_idx[m] -> dst_idx[m]``.

    ``src`` (S, 3) source centroids and ``dst`` (T, 3) target centroids, each in its own frame.
    None when the largest consistent set has fewer than ``min_size`` matches.
    """
    import networkx as nx

    si, ti = np.asarray(src_idx, dtype=np.int64), np.asarray(dst_idx, dtype=np.int64)
    m = len(si)
    if m < min_size:
        return None
    ps, pt = src[si], dst[ti]
    ds = np.linalg.norm(ps[:, None] - ps[None], axis=-1)
    dt = np.linalg.norm(pt[:, None] - pt[None], axis=-1)
    ok = (np.abs(ds - dt) <= resolution_m) & (si[:, None] != si[None]) & (ti[:, None] != ti[None])
    a, b = np.nonzero(np.triu(ok, 1))
    graph = nx.Graph()
    graph.add_nodes_from(range(m))
    graph.add_edges_from(zip(a.tolist(), b.tolist()))
    core = nx.k_core(graph, min_size - 1)
    if core.number_of_nodes() < min_size:
        return None
    clique, _ = nx.max_weight_clique(core, weight=None)
    if len(clique) < min_size:
        return None
    members = np.array(sorted(clique), dtype=np.int64)
    T = fit_yaw_translation(ps[members], pt[members])
    res = pt[members] - (ps[members] @ T[:3, :3].T + T[:3, 3])
    return Consensus(members=members, T_target_source=T, rmse_m=float(np.sqrt(np.mean(np.sum(res**2, axis=1)))))
