"""Scan-to-map refinement against a local map of keyframes (LeGO-LOAM mapOptimization).

Frames: keyframe clouds are stored in their lidar frame at the scan stamp; the local map is
in the world frame; the unknown is ``T_world_lidar`` of the current scan, refined with
right perturbations ``T <- T @ Exp(xi)`` (``xi = (rho, phi)`` in the lidar frame).
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from legosm.config import MappingConfig
from legosm.frontend.odometry import degeneracy_projection, point_to_line, solve_projected
from legosm.knn import KnnIndex
from legosm.lie import pose_distance, residual_jacobian, se3_exp
from legosm.pca import neighbourhood_pca
from legosm.types import Keyframe, transform_points
from legosm.voxel import voxel_centroids, voxel_downsample

__all__ = ["MapMatchResult", "ScanToMapMatcher", "LocalMap", "VoxelLocalMap", "FirstComeVoxels", "keyframe_due"]


@dataclass
class MapMatchResult:
    """One scan-to-map registration."""

    T_world_lidar: np.ndarray
    ok: bool
    """False when the map or the correspondences were too few: T is the guess."""
    degenerate: bool = False
    min_eigen: float = float("nan")
    iterations: int = 0
    correspondences: int = 0
    rejected: bool = False
    """The refinement moved further than the correction gate: T is the guess."""


class ScanToMapMatcher:
    """Edge (point-to-line) and planar (point-to-plane) matching against kd-trees of a local map."""

    def __init__(self, cfg: MappingConfig | None = None):
        self.cfg = cfg or MappingConfig()
        self._corner = self._surf = None

    def set_map(self, corner_world: np.ndarray, surf_world: np.ndarray) -> None:
        """Local map clouds (N, 3), world frame, metres (already downsampled)."""
        self._corner = np.asarray(corner_world, dtype=np.float64).reshape(-1, 3)
        self._surf = np.asarray(surf_world, dtype=np.float64).reshape(-1, 3)
        self._corner_tree = KnnIndex(self._corner) if len(self._corner) >= self.cfg.knn else None
        self._surf_tree = KnnIndex(self._surf) if len(self._surf) >= self.cfg.knn else None

    @property
    def map_ready(self) -> bool:
        c = self.cfg
        return (self._corner is not None and self._corner_tree is not None and self._surf_tree is not None
                and len(self._corner) > c.min_map_corners and len(self._surf) > c.min_map_surfs)

    def _edges(self, q: np.ndarray):
        """Query indices and line points (a, b) for corner points q (world)."""
        c = self.cfg
        d2, idx = self._corner_tree.query(q, c.knn)
        ok = d2[:, -1] ** 2 < c.max_sq_dist_m2
        mu, lam, _, v, _ = neighbourhood_pca(self._corner[idx[ok]])  # lam ascending
        line = lam[:, 2] > c.line_ratio * lam[:, 1]
        sel = np.nonzero(ok)[0][line]
        v = v[line]
        mu = mu[line]
        return sel, mu + 0.1 * v, mu - 0.1 * v

    def _planes(self, q: np.ndarray):
        """Query indices, unit normals and offsets (n . x + off = 0) for surf points q (world)."""
        c = self.cfg
        d2, idx = self._surf_tree.query(q, c.knn)
        ok = d2[:, -1] ** 2 < c.max_sq_dist_m2
        # Total least squares (PCA normal) on the neighbours. LeGO-LOAM solves [x y z] w = -1,
        # which is ill-conditioned for planes passing near the world origin.
        mu, lam, n, _, resid = neighbourhood_pca(self._surf[idx[ok]])
        off = -np.sum(n * mu, axis=1)
        # Neighbours along one scan line (far walls: rings 1 m apart, columns 10 cm) pass any
        # residual test for every plane through their line: require a second direction of spread.
        spread = lam[:, 1] > 9.0 * lam[:, 0]
        flat = (resid <= c.plane_tolerance_m) & spread
        sel = np.nonzero(ok)[0][flat]
        return sel, n[flat], off[flat]

    def refine(self, corner_lidar: np.ndarray, surf_lidar: np.ndarray, T_guess: np.ndarray,
               motion: tuple[float, float] = (0.0, 0.0)) -> MapMatchResult:
        """T_world_lidar of a scan from its corner and surf clouds (lidar frame, metres). ``motion`` (m, deg):
        the odometry's travel since the last mapped scan, which widens the correction gate."""
        c = self.cfg
        T = np.array(T_guess, dtype=np.float64)
        if not self.map_ready:
            return MapMatchResult(T, ok=False)
        pc = np.asarray(corner_lidar, dtype=np.float64).reshape(-1, 3)
        ps = np.asarray(surf_lidar, dtype=np.float64).reshape(-1, 3)
        rs = np.sqrt(np.maximum(np.linalg.norm(ps, axis=1), 1e-9))
        P = None
        min_eig, degenerate, n_corr, it, done = np.nan, False, 0, 0, False
        for it in range(c.max_iterations):
            R, t = T[:3, :3], T[:3, 3]
            rows, res = [], []
            if len(pc):
                qc = pc @ R.T + t
                sel, a, b = self._edges(qc)
                d, g = point_to_line(qc[sel], a, b)
                s = 1.0 - c.weight_slope * d
                k = s > c.weight_min
                rows.append(residual_jacobian(g[k], R, pc[sel][k]) * s[k, None])
                res.append(d[k] * s[k])
            if len(ps):
                qs = ps @ R.T + t
                sel, n, off = self._planes(qs)
                d = np.sum(n * qs[sel], axis=1) + off
                s = 1.0 - c.weight_slope * np.abs(d) / rs[sel]
                k = s > c.weight_min
                rows.append(residual_jacobian(n[k], R, ps[sel][k]) * s[k, None])
                res.append(d[k] * s[k])
            J = np.concatenate(rows) if rows else np.zeros((0, 6))
            r = np.concatenate(res) if res else np.zeros(0)
            n_corr = len(r)
            if n_corr < c.min_correspondences:
                break
            if P is None:
                P, min_eig, degenerate = degeneracy_projection(J.T @ J, c.degeneracy_eigen)
            xi = solve_projected(J, r, P)
            if not np.all(np.isfinite(xi)):
                break
            T = T @ se3_exp(xi)
            done = True
            if np.degrees(np.linalg.norm(xi[3:])) < c.converge_rot_deg and np.linalg.norm(xi[:3]) < c.converge_trans_m:
                break
        moved_m, turned_deg = pose_distance(T_guess, T)
        if (moved_m > c.max_correction_m + c.max_correction_fraction * motion[0]
                or turned_deg > c.max_correction_deg + c.max_correction_fraction * motion[1]):
            return MapMatchResult(np.array(T_guess, dtype=np.float64), ok=False, degenerate=degenerate,
                                  min_eigen=min_eig, iterations=it + 1, correspondences=n_corr, rejected=True)
        return MapMatchResult(T, ok=done, degenerate=degenerate, min_eigen=min_eig, iterations=it + 1,
                              correspondences=n_corr)

    def inlier_share(self, surf_lidar: np.ndarray, T: np.ndarray, radius_m: float = 0.2) -> np.ndarray:
        """Share of ``surf_lidar`` points (lidar frame) within ``radius_m`` of a surf map point at the pose ``T``
        (4, 4) -> float, or at each of the poses ``T`` (K, 4, 4) -> (K,), in one nearest-neighbour query."""
        p = np.asarray(surf_lidar, dtype=np.float64).reshape(-1, 3)
        Ts = np.asarray(T, dtype=np.float64)
        poses = Ts.reshape(-1, 4, 4)
        if not len(p) or self._surf_tree is None:
            out = np.zeros(len(poses))
        else:
            q = p @ poses[:, :3, :3].transpose(0, 2, 1) + poses[:, None, :3, 3]
            d, _ = self._surf_tree.query(q.reshape(-1, 3), 1)
            out = np.mean(np.asarray(d).reshape(len(poses), len(p)) <= radius_m, axis=1)
        return float(out[0]) if Ts.ndim == 2 else out

    def relocalise(self, corner_lidar: np.ndarray, surf_lidar: np.ndarray, T_guess: np.ndarray, cfg,
                   top: int = 3) -> tuple[np.ndarray | None, bool]:
        """(T_world_lidar found by a search around ``T_guess`` after a gap or a bump, or None; whether a start
        pose of the grid search beat the plain refinement from the guess).

        Start poses: a square grid of ``cfg.relocalise_search_m`` half-width (0.5 m apart) in the guess's
        horizontal frame, at the guess's heading and +-``cfg.relocalise_yaw_deg``; each scored by the share of
        (at most 600) surf points within 0.2 m of the map; the ``top`` best (and the guess) refined ungated and
        re-scored. Taken when the best has at least ``cfg.relocalise_min_inliers`` and beats the plain refinement
        from the guess."""
        if not self.map_ready:
            return None, False
        surf = np.asarray(surf_lidar, dtype=np.float64).reshape(-1, 3)
        if len(surf) < self.cfg.min_correspondences:
            return None, False
        probe = surf[:: max(1, len(surf) // 600)]
        h = cfg.relocalise_search_m
        steps = np.arange(-h, h + 1e-9, 0.5)
        yaws = np.deg2rad([0.0, cfg.relocalise_yaw_deg, -cfg.relocalise_yaw_deg] if cfg.relocalise_yaw_deg else [0.0])
        cands = []
        Rg = T_guess[:3, :3]
        for yaw in yaws:
            cz, sz = np.cos(yaw), np.sin(yaw)
            Rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
            for dx in steps:
                for dy in steps:
                    T = T_guess.copy()
                    T[:3, :3] = Rg @ Rz
                    T[:3, 3] = T_guess[:3, 3] + Rg @ np.array([dx, dy, 0.0])
                    cands.append(T)
        scores = self.inlier_share(probe, np.stack(cands))
        best = [cands[i] for i in np.argsort(-scores, kind="stable")[:top]]
        free = (1e3, 1e3)  # no correction gate: the search is the point
        base = self.refine(corner_lidar, surf, T_guess, free).T_world_lidar
        base_score = self.inlier_share(probe, base)
        found, found_score = None, base_score
        for T0 in best:
            T = self.refine(corner_lidar, surf, T0, free).T_world_lidar
            sc = self.inlier_share(probe, T)
            if sc > found_score + 0.02:
                found, found_score = T, sc
        won = found is not None
        if found is None:
            found = base  # the plain, ungated refinement was the best start
        return (found if found_score >= cfg.relocalise_min_inliers else None), won


def keyframe_due(T_last: np.ndarray | None, T_now: np.ndarray, cfg: MappingConfig) -> bool:
    """True for the first scan, or once the lidar moved ``keyframe_distance_m`` (or turned
    ``keyframe_angle_deg`` when set) since the last keyframe."""
    if T_last is None:
        return True
    moved_m, turned_deg = pose_distance(T_last, T_now)
    if moved_m >= cfg.keyframe_distance_m:
        return True
    return cfg.keyframe_angle_deg is not None and bool(turned_deg >= cfg.keyframe_angle_deg)


class LocalMap:
    """The keyframes around the robot, as world-frame corner and surf clouds.

    ``recent=True`` (loop closure on): the last ``local_map_keyframes`` keyframes, so the map
    never mixes in drifted old passes before a loop fixes them. Otherwise the keyframes within
    ``local_map_radius_m``, thinned to the newest one per ``keypose_leaf_m`` voxel. World
    clouds are cached per keyframe until :meth:`clear` (after a pose correction).
    """

    def __init__(self, cfg: MappingConfig | None = None, recent: bool = False):
        self.cfg = cfg or MappingConfig()
        self.recent = recent
        self._cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._ids: tuple[int, ...] = ()
        self._clouds = (np.zeros((0, 3)), np.zeros((0, 3)))

    def clear(self) -> None:
        self._cache.clear()
        self._ids = ()

    def select(self, keyframes: list[Keyframe], position: np.ndarray) -> list[int]:
        """Ids of the keyframes that form the local map around ``position`` (world, metres)."""
        c = self.cfg
        if not keyframes:
            return []
        if self.recent:
            return [kf.id for kf in keyframes[-c.local_map_keyframes:]]
        xyz = np.array([kf.T_world_lidar[:3, 3] for kf in keyframes])
        near = np.nonzero(np.sum((xyz - position) ** 2, axis=1) <= c.local_map_radius_m**2)[0]
        if len(near) == 0:
            return [keyframes[-1].id]
        keys = np.floor(xyz[near] / c.keypose_leaf_m).astype(np.int64)
        # Newest keyframe per voxel: unique on the reversed order keeps the last occurrence.
        _, first = np.unique(keys[::-1], axis=0, return_index=True)
        chosen = np.sort(near[::-1][first])
        return [keyframes[i].id for i in chosen]

    def build(self, keyframes: list[Keyframe], position: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """(corner_world, surf_world, changed): the downsampled local map around ``position``."""
        ids = tuple(self.select(keyframes, position))
        if ids == self._ids:
            return (*self._clouds, False)
        corners, surfs = [], []
        for i in ids:
            if i not in self._cache:
                kf = keyframes[i]  # keyframe ids are their list positions
                self._cache[i] = (transform_points(kf.T_world_lidar, kf.corner),
                                  transform_points(kf.T_world_lidar, kf.surf))
            corners.append(self._cache[i][0])
            surfs.append(self._cache[i][1])
        keep = set(ids)
        for stale in [k for k in self._cache if k not in keep]:
            del self._cache[stale]
        corner = voxel_downsample(np.concatenate(corners), self.cfg.corner_leaf_m)
        surf = voxel_downsample(np.concatenate(surfs), self.cfg.surf_leaf_m)
        self._ids = ids
        self._clouds = (corner, surf)
        return corner, surf, True


_KEY_BIAS = 1 << 20  # voxel indices within +-2^20 (+-210 km at 0.2 m) pack into one int64


def _world_keys(xyz: np.ndarray, leaf_m: float) -> np.ndarray:
    """(N,) int64 key of the world-fixed voxel (edge ``leaf_m``) of each point (world frame, metres)."""
    ijk = np.floor(np.asarray(xyz, dtype=np.float64) / leaf_m).astype(np.int64) + _KEY_BIAS
    return (ijk[:, 0] << 42) | (ijk[:, 1] << 21) | ijk[:, 2]


@numba.njit(cache=True, nogil=True)
def _first_sums(cent, starts, max_clouds):  # pragma: no cover - compiled
    """Per group of rows ``cent[starts[g]:starts[g + 1]]`` (a voxel's contributions in insertion order): the
    sum of the first ``max_clouds`` rows, added one by one in that order (as :meth:`FirstComeVoxels.insert`
    does), and how many were added."""
    m = starts.shape[0] - 1
    sums = np.empty((m, 3))
    n = np.empty(m, dtype=np.int64)
    for g in range(m):
        a = starts[g]
        k = min(starts[g + 1] - a, max_clouds)
        for c in range(3):
            s = cent[a, c]
            for j in range(1, k):
                s = s + cent[a + j, c]
            sums[g, c] = s
        n[g] = k
    return sums, n


class FirstComeVoxels:
    """A world-frame voxel map whose voxels hold the mean of the first ``max_clouds`` clouds that reached them.

    Each inserted cloud contributes its own centroid per voxel; a voxel that already holds ``max_clouds``
    contributions ignores later clouds, so what the map says about a place is fixed by its first
    observations and cannot be dragged along by the newest (drifting) keyframes (the idea of iVox in
    Faster-LIO and of ikd-tree's insertion in FAST-LIO2: add where the map has little). ``max_clouds=1`` keeps
    the first cloud only; a few (keyframes 0.3 m apart) average the range noise of single sweeps away.
    """

    def __init__(self, leaf_m: float, max_clouds: int = 1):
        if max_clouds < 1:
            raise ValueError(f"max_clouds must be >= 1, got {max_clouds}")
        self.leaf_m = float(leaf_m)
        self.max_clouds = int(max_clouds)
        self.clear()

    def clear(self) -> None:
        self._keys = np.zeros(0, dtype=np.int64)  # sorted
        self._sum = np.zeros((0, 3))               # sum of the contributing centroids, in key order
        self._n = np.zeros(0, dtype=np.int64)      # contributions per voxel
        self._xyz = np.zeros((0, 3))

    def __len__(self) -> int:
        return len(self._keys)

    def insert(self, xyz_world: np.ndarray) -> int:
        """Add the voxel centroids of ``xyz_world`` (N, 3) to voxels with fewer than ``max_clouds``
        contributions; returns how many voxels changed."""
        xyz = np.asarray(xyz_world, dtype=np.float64).reshape(-1, 3)
        if len(xyz) == 0:
            return 0
        uk, cent = voxel_centroids(xyz, _world_keys(xyz, self.leaf_m))  # centroids in the order of uk
        pos = np.searchsorted(self._keys, uk)
        if len(self._keys):
            hit = (pos < len(self._keys)) & (self._keys[np.minimum(pos, len(self._keys) - 1)] == uk)
        else:
            hit = np.zeros(len(uk), bool)
        room = hit.copy()
        room[hit] = self._n[pos[hit]] < self.max_clouds
        grow = pos[room]  # distinct voxels (uk is unique)
        if len(grow):
            self._sum[grow] += cent[room]
            self._n[grow] += 1
        new = ~hit
        if new.any():
            self._keys = np.insert(self._keys, pos[new], uk[new])
            self._sum = np.insert(self._sum, pos[new], cent[new], axis=0)
            self._n = np.insert(self._n, pos[new], 1)
        changed = int(np.count_nonzero(new)) + len(grow)
        if changed:
            self._xyz = self._sum / self._n[:, None]
        return changed

    def insert_all(self, clouds_world) -> None:
        """Into an empty map: the clouds ``clouds_world`` (each (N, 3), world frame) inserted in order, in one
        pass. The same map as calling :meth:`insert` on each in turn (tests), without re-sorting the whole map
        per cloud: the rebuild after a loop correction re-inserts every keyframe of the run."""
        if len(self._keys):
            raise ValueError("insert_all needs an empty map")
        uks, cents = [], []
        for xyz in clouds_world:
            xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
            if len(xyz) == 0:
                continue
            uk, cent = voxel_centroids(xyz, _world_keys(xyz, self.leaf_m))
            uks.append(uk)
            cents.append(cent)
        if not uks:
            return
        allk, allc = np.concatenate(uks), np.concatenate(cents)
        order = np.argsort(allk, kind="stable")  # within a voxel: insertion order
        k, c = allk[order], np.ascontiguousarray(allc[order])
        first = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
        self._sum, self._n = _first_sums(c, np.r_[first, len(k)].astype(np.int64), self.max_clouds)
        self._keys = k[first]
        self._xyz = self._sum / self._n[:, None]

    def within(self, position: np.ndarray, radius_m: float) -> np.ndarray:
        """(M, 3) voxel centroids within ``radius_m`` of ``position`` (world, metres)."""
        if len(self._xyz) == 0:
            return self._xyz
        return self._xyz[np.sum((self._xyz - np.asarray(position)[None, :3]) ** 2, axis=1) <= radius_m**2]


class VoxelLocalMap:
    """The local map as first-come world voxel maps of the keyframes' corner and surf clouds (``local_map:
    voxel``, the default), cropped to ``local_map_radius_m`` around the robot.

    Keyframes are inserted in id order as they appear (only new ones: incremental); :meth:`clear` (after a
    loop correction) re-inserts all of them under their corrected poses at the next :meth:`build`. The crop
    is redone when a keyframe was inserted or the robot moved ``local_map_recrop_m`` since the last crop.

    Why not the keyframe-selection map (``radius``): it kept the newest keyframe per 1 m cell while keyframes
    come every 0.3 m, so the cell under the robot kept switching to the newest (drifting) keyframe and
    scan-to-map degraded to scan-to-last-keyframe.
    """

    def __init__(self, cfg: MappingConfig | None = None):
        self.cfg = cfg or MappingConfig()
        self._corner = FirstComeVoxels(self.cfg.corner_leaf_m, self.cfg.voxel_keyframes)
        self._surf = FirstComeVoxels(self.cfg.surf_leaf_m, self.cfg.voxel_keyframes)
        self._inserted = 0
        self._crop_at: np.ndarray | None = None
        self._clouds = (np.zeros((0, 3)), np.zeros((0, 3)))

    def clear(self) -> None:
        self._corner.clear()
        self._surf.clear()
        self._inserted = 0
        self._crop_at = None

    def build(self, keyframes: list[Keyframe], position: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """(corner_world, surf_world, changed): the local map around ``position`` (world, metres)."""
        c = self.cfg
        added = False
        if self._inserted == 0 and len(keyframes) > 1:  # the first build, or the rebuild after a loop: one pass
            self._corner.insert_all(transform_points(kf.T_world_lidar, kf.corner) for kf in keyframes)
            self._surf.insert_all(transform_points(kf.T_world_lidar, kf.surf) for kf in keyframes)
            added = True
        else:
            for kf in keyframes[self._inserted:]:
                self._corner.insert(transform_points(kf.T_world_lidar, kf.corner))
                self._surf.insert(transform_points(kf.T_world_lidar, kf.surf))
                added = True
        self._inserted = len(keyframes)
        position = np.asarray(position, dtype=np.float64)[:3]
        moved = self._crop_at is None or np.linalg.norm(position - self._crop_at) >= c.local_map_recrop_m
        if not (added or moved):
            return (*self._clouds, False)
        self._crop_at = position.copy()
        self._clouds = (self._corner.within(position, c.local_map_radius_m),
                        self._surf.within(position, c.local_map_radius_m))
        return (*self._clouds, True)
