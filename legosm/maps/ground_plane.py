"""Ground-plane fitting (GPF, Zermas et al. 2017), piecewise along the route, world frame.

Every map point belongs to its nearest map keyframe (xy); keyframes are grouped into pieces
of ``segment_m`` travel; each piece fits its own plane, so grades, steps and bumps are
followed piece by piece. A piece's plane is fitted to its points within ``fit_radius_m`` of the
route (the floor the robot drives on; a piece reaches 25 m across a garage, where a ramp down
to the next level or a few misregistered returns below the floor would otherwise be its
"lowest points" and tilt the plane by 5-10 deg), then judges all its points. Per piece
(Zermas' Algorithm 1, with the paper's Th_dist):

1. LPR: the mean height of the ``lpr_points`` lowest points;
2. seeds: the points lower than LPR + ``seed_height_m``;
3. ``iterations`` times: fit a plane to the current ground set by PCA (normal = least
   eigenvector, oriented up), then take as ground every point within ``distance_m`` of it;
4. a plane further than ``distance_m`` from its own lowest points was dragged up by the bases of
   the walls (a piece of floor seen from one scan between tall walls: loop corridor, 2 s, the
   plane 0.13 m above the floor): steps 3 again from the points lower than LPR + ``distance_m``,
   and the plane with more points within ``distance_m`` is kept.

A plane tilted more than ``max_tilt_deg`` (a piece whose lowest points are a wall, e.g. a
short last piece at a dead end) is not a floor: that piece uses the plane of the nearest
piece (along the route) that has one. The last piece joins the one before when it covers
less than half a ``segment_m``.

Vectorised: the only Python loop is over pieces (one per ``segment_m`` of route).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legosm.config import GroundPlaneConfig
from legosm.polyline import arc_length

__all__ = ["GroundFit", "fit_ground", "route_pieces"]


@dataclass
class GroundFit:
    """``ground`` (N,) bool per input point; ``planes`` (P, 4) [nx ny nz d] per piece (n·p + d = 0, n up,
    NaN where a piece had too few points); ``piece`` (N,) piece of every point."""

    ground: np.ndarray
    planes: np.ndarray
    piece: np.ndarray

    def height_above(self, xyz: np.ndarray, piece: np.ndarray) -> np.ndarray:
        """Signed height (m) of points above their piece's plane (NaN for a piece without a plane)."""
        pl = self.planes[piece]
        return np.einsum("ij,ij->i", pl[:, :3], xyz) + pl[:, 3]


def route_pieces(route_xyz: np.ndarray, segment_m: float) -> np.ndarray:
    """(K,) piece index of every route position: cumulative travel // ``segment_m`` (a last piece shorter than
    half a segment joins the previous one)."""
    route_xyz = np.asarray(route_xyz, dtype=np.float64).reshape(-1, 3)
    if len(route_xyz) == 0:
        return np.zeros(0, dtype=np.int64)
    s = arc_length(route_xyz)
    piece = (s // segment_m).astype(np.int64)
    last = piece[-1]
    if last > 0 and s[-1] - last * segment_m < 0.5 * segment_m:
        piece[piece == last] = last - 1
    return piece


def _gpf(p: np.ndarray, sel: np.ndarray, cfg: GroundPlaneConfig) -> np.ndarray | None:
    """Zermas' iterations from the seed set ``sel``: fit a plane, take the points within ``distance_m``, again."""
    if sel.sum() < 3:
        return None
    plane = None
    for _ in range(cfg.iterations):
        plane = _plane(p[sel])
        sel = np.abs(p @ plane[:3] + plane[3]) < cfg.distance_m
        if sel.sum() < 3:
            break
    return plane


def _inliers(p: np.ndarray, plane: np.ndarray, cfg: GroundPlaneConfig) -> int:
    return int((np.abs(p @ plane[:3] + plane[3]) < cfg.distance_m).sum())


def _plane(p: np.ndarray) -> np.ndarray:
    c = p.mean(axis=0)
    w, v = np.linalg.eigh(np.cov((p - c).T))
    n = v[:, 0]
    if n[2] < 0:
        n = -n
    return np.r_[n, -n @ c]


def fit_ground(xyz: np.ndarray, route_xyz: np.ndarray, cfg: GroundPlaneConfig = GroundPlaneConfig()) -> GroundFit:
    """GPF of world points ``xyz`` (N, 3) along the route ``route_xyz`` (K, 3) (see the module docstring)."""
    from scipy.spatial import cKDTree

    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    route_xyz = np.asarray(route_xyz, dtype=np.float64).reshape(-1, 3)
    ground = np.zeros(len(xyz), dtype=bool)
    if len(xyz) == 0 or len(route_xyz) == 0:
        return GroundFit(ground, np.full((0, 4), np.nan), np.zeros(len(xyz), dtype=np.int64))
    dist, nearest = cKDTree(route_xyz[:, :2]).query(xyz[:, :2], workers=-1)
    piece = route_pieces(route_xyz, cfg.segment_m)[nearest]
    n_pieces = int(piece.max()) + 1
    planes = np.full((n_pieces, 4), np.nan)
    order = np.argsort(piece, kind="stable")
    bounds = np.searchsorted(piece[order], np.arange(n_pieces + 1))
    min_nz = np.cos(np.radians(cfg.max_tilt_deg))
    for s in range(n_pieces):
        idx = order[bounds[s]:bounds[s + 1]]
        if cfg.fit_radius_m is not None:
            idx = idx[dist[idx] <= cfg.fit_radius_m]
        if len(idx) < 3:
            continue
        p = xyz[idx]
        z = p[:, 2]
        k = min(cfg.lpr_points, len(z))
        lpr = np.partition(z, k - 1)[:k].mean()
        sel = z < lpr + cfg.seed_height_m
        if sel.sum() < 3:
            continue
        plane = _gpf(p, sel, cfg)
        low = np.argpartition(z, k - 1)[:k]
        if plane is not None and np.abs(p[low] @ plane[:3] + plane[3]).mean() > cfg.distance_m:
            # the plane passes above its own lowest points: dragged up by the bases of the walls (a floor seen
            # from one scan, a few metres of it between tall walls); seeded again from the lowest band only,
            # the fit with more points within distance_m wins
            tight = _gpf(p, z < lpr + cfg.distance_m, cfg)
            if tight is not None and _inliers(p, tight, cfg) > _inliers(p, plane, cfg):
                plane = tight
        if plane is not None and plane[2] >= min_nz:
            planes[s] = plane
    valid = np.flatnonzero(np.isfinite(planes[:, 0]))
    if len(valid) == 0:
        return GroundFit(ground, planes, piece)
    # pieces without a floor plane borrow the nearest piece's (along the route)
    src = valid[np.abs(np.arange(n_pieces)[:, None] - valid[None, :]).argmin(axis=1)]
    planes = planes[src]
    pl = planes[piece]
    ground = np.abs(np.einsum("ij,ij->i", pl[:, :3], xyz) + pl[:, 3]) < cfg.distance_m
    return GroundFit(ground, planes, piece)
