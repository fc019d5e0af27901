"""The 3-D OctoMap of the map keyframes: OctoMap's insertion, pruning and ``.bt``, bit for bit, from numba kernels.

The insertion arithmetic (:mod:`legosm.maps.voxel_logodds`) and the maximum-likelihood pruned tree with its
``.bt`` (:mod:`legosm.maps.octree_bt`) reproduce OctoMap 1.10 exactly: the ``.bt`` bytes and the grid equal those
pyoctomap builds from the same calls (``tests/legosm/maps/test_octomap_equivalence.py``; parking garage short,
36 map keyframes: 3.3 MB ``.bt`` identical, 48 s with pyoctomap, 2.4 s here). pyoctomap still reads ``.bt`` files
(:func:`read_bt`) and is the reference in the tests.

Each map keyframe is inserted from its sensor origin (world frame, final pose):

* obstacle points (non-ground, kept by SOR) are ray endpoints: the voxels the ray crosses get
  a miss (``prob_miss``), the endpoint voxel a hit (``prob_hit``); among one keyframe's
  obstacle rays a hit wins over a miss (OctoMap's rule within one insertion);
* ground points only clear: they are inserted in the same call (so every voxel the keyframe's
  rays cross gets one miss, however many rays cross it), then the hit OctoMap gave each floor
  endpoint voxel is turned into a miss (log-odds ``logit(prob_miss) - logit(prob_hit)``) unless
  an obstacle ray of the keyframe ends there too: the octree keeps the free space over the floor
  and no occupied floor voxels ("ground removed");
* points SOR rejected are not inserted at all.

Casting rays to fewer points (one per 0.1-0.2 m voxel) was measured slower, not faster: the sparser
rays leave the free space speckled, so OctoMap prunes less (parking garage short: 7.9-9.2 M leaves
against 6.3 M) and the insertion and the grid projection both grow.

**Grazing rays** (``grazing_margin_m`` > 0, legosm's default; 0 is OctoMap's insertion exactly): a ray that
meets its surface at a small incidence angle runs within a voxel of that surface for a long stretch before
its endpoint, and OctoMap's walk marks those surface voxels free: the walls of a corridor, a walkway's top
and the ceiling wear away under the far rays (narrow corridor with a crowd: 36 % of the static map points
ended in free voxels). Each ray therefore stops clearing ``grazing_margin_m / sin(incidence)`` before its
endpoint (:func:`grazing_stops`, at most ``grazing_max_m``): it still clears everything more than the margin
off the surface it ends on, so a person standing 0.1 m from a wall is crossed and cleared by the rays that hit
the wall behind them, at any angle.

With ``clearing`` off, only the obstacle endpoints are inserted (occupancy without rays), so
nothing ever becomes free: the comparison that shows what free-space clearing removes.

With OctoMap's ``prob_hit`` 0.7 / ``prob_miss`` 0.4 (log-odds +0.85 / -0.41), a voxel hit in n
keyframes is free again after more than 2.09 n later keyframes whose rays cross it (a person seen
in 3 keyframes needs 7, tests/legosm/maps/test_octomap.py); with legosm's default ``prob_hit``
0.6 (+0.41), after more than n.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from legosm.config import OctoMapConfig
from legosm.errors import FormatError
from legosm.maps.octree_bt import PrunedOctree, prune_octree
from legosm.maps.voxel_logodds import TREE_MAX_KEY, VoxelLogOdds, octomap_keys

__all__ = ["POINT_DROP", "POINT_GROUND", "POINT_OBSTACLE", "build_octomap", "grazing_stops", "see_through_points",
           "OctoMap", "OctreeLeaves", "octree_leaves", "serialise_bt", "read_bt"]

POINT_DROP, POINT_GROUND, POINT_OBSTACLE = 0, 1, 2


def build_octomap(keyframes, label: np.ndarray, cfg: OctoMapConfig = OctoMapConfig(), progress=None,
                  keep_log_odds: bool = True, world: np.ndarray | None = None,
                  short: np.ndarray | None = None) -> "OctoMap":
    """The :class:`OctoMap` of the map keyframes; ``label`` (N,) is POINT_* per stored point.

    ``progress(k, K)`` is called after every keyframe when given. ``keep_log_odds`` False frees the voxel
    log-odds once the pruned tree is made (``OctoMap.log_odds`` is then unavailable). ``world``: the stored
    points in the world frame when the caller has them (``keyframes.world_points()``); ``short``: their grazing
    stops when already computed (:func:`grazing_stops`).
    """
    world = keyframes.world_points() if world is None else world
    origins = keyframes.origins
    res = float(cfg.resolution_m)
    vox = _voxels_for(world, origins, cfg)
    if short is None and cfg.clearing and cfg.grazing_margin_m > 0:
        short = grazing_stops(world, keyframes, label != POINT_DROP, cfg)
    to_miss = np.float32(_logit(cfg.prob_miss) - _logit(cfg.prob_hit))  # as pyoctomap's updateNodes casts it
    for k in range(len(keyframes)):
        a, b = keyframes.offsets[k], keyframes.offsets[k + 1]
        pts, lab, o = world[a:b], label[a:b], origins[k]
        obstacle = pts[lab == POINT_OBSTACLE]
        ok = _unique_rows(np.floor(obstacle / res).astype(np.int64))  # obstacle endpoint voxels
        if cfg.clearing:
            ground = pts[lab == POINT_GROUND]
            rays = np.concatenate([obstacle, ground])
            if len(rays):
                # one insertion: every voxel this keyframe's rays cross gets one miss, however many cross it
                sh = None
                if short is not None:
                    s_k = short[a:b]
                    sh = np.concatenate([s_k[lab == POINT_OBSTACLE], s_k[lab == POINT_GROUND]])
                vox.insert(rays, o, sh, cfg.min_crossing_m)
                gk = _unique_rows(np.floor(ground / res).astype(np.int64))
                if len(ok) and len(gk):
                    gk = gk[~_rows_in(gk, ok)]
                if len(gk):  # floor endpoints are not obstacles: their hit becomes a miss
                    vox.update(gk + TREE_MAX_KEY, float(to_miss))
        elif len(ok):
            vox.update(ok + TREE_MAX_KEY, float(vox.hit))  # one hit per voxel and keyframe
        if progress is not None:
            progress(k + 1, len(keyframes))
    pruned = prune_octree(vox, release=not keep_log_odds)
    return OctoMap(vox if keep_log_odds else None, pruned, res)


def see_through_points(world: np.ndarray, keyframes, use: np.ndarray, short: np.ndarray | None,
                       cfg: OctoMapConfig, surface: np.ndarray | None = None) -> np.ndarray:
    """(N,) bool: stored points (``use``) whose ray from their keyframe's origin crossed, between
    ``see_through_depth_m`` and ``max(see_through_margin_m, grazing stop)`` before the endpoint, a voxel holding
    the endpoints of at least ``see_through_views`` keyframes: returns seen through a surface of the map, as a
    wet wall's multipath phantoms are (:class:`legosm.config.OctoMapConfig`). Views, not log-odds: a wall
    voxel's log-odds swing with the +-2 cm range noise (the returns of one sweep fall in it or in the voxel behind),
    its count of keyframes that saw something there does not. ``surface`` (default ``use``): the points whose
    voxels count as surfaces."""
    out = np.zeros(len(world), dtype=bool)
    res = float(cfg.resolution_m)
    # Voxels holding endpoints of >= see_through_views keyframes. Not grown by a voxel: rays to the far floor run
    # within a voxel of it for metres, and a grown floor flagged 40 % of a clean corridor's points.
    surface = use if surface is None else surface
    packed = [_pack(_unique_rows(np.floor(world[a:b][surface[a:b]] / res).astype(np.int64)))
              for a, b in zip(keyframes.offsets[:-1], keyframes.offsets[1:])]
    u, n = np.unique(np.concatenate(packed) if packed else np.zeros(0, np.int64), return_counts=True)
    surf = _unpack(u[n >= cfg.see_through_views])
    if not len(surf):
        return out
    solid = _voxels_for(world, keyframes.origins, cfg, hit=1.0, miss=0.0, clamp=(0.0, 1.0))
    solid.update(surf + TREE_MAX_KEY, 1.0)
    thr = 0.5
    origins = keyframes.origins
    for k in range(len(keyframes)):
        a, b = keyframes.offsets[k], keyframes.offsets[k + 1]
        sel = np.flatnonzero(use[a:b]) + a
        if not len(sel):
            continue
        r = np.linalg.norm(world[sel] - origins[k], axis=1)
        stop = np.full(len(sel), cfg.see_through_margin_m) if short is None else np.maximum(short[sel],
                                                                                         cfg.see_through_margin_m)
        out[sel] = solid.occupied_along(world[sel], origins[k], np.maximum(r - cfg.see_through_depth_m, 0.3),
                                        r - stop, thr)
    return out


def grazing_stops(world: np.ndarray, keyframes, use: np.ndarray, cfg: OctoMapConfig) -> np.ndarray:
    """(N,) metres before its endpoint at which each stored point's ray stops clearing: ``grazing_margin_m`` /
    sin(incidence), the stretch over which the ray runs within the margin of the surface it ends on (surface
    normal from the 12 nearest map voxels; a neighbourhood that spans no plane gets the bare margin), capped
    at ``grazing_max_m`` (module docstring)."""
    from legosm.knn import KnnIndex
    from legosm.maps.pointcloud import global_map
    from legosm.pca import neighbourhood_pca

    out = np.full(len(world), float(cfg.grazing_margin_m))
    gm = global_map(world[use], cfg.resolution_m)
    if len(gm.xyz) < 12:
        return out
    _, nb = KnnIndex(gm.xyz).query(gm.xyz, 12)
    _, lam, normal, _, _ = neighbourhood_pca(gm.xyz[nb])
    planar = lam[:, 1] > 0.1 * lam[:, 2]
    idx = np.flatnonzero(use)
    n = normal[gm.point_voxel]
    k_of = np.repeat(np.arange(len(keyframes)), np.diff(keyframes.offsets))[idx]
    d = world[idx] - keyframes.origins[k_of]
    d /= np.maximum(np.linalg.norm(d, axis=1), 1e-9)[:, None]
    sin_inc = np.abs(np.einsum("ij,ij->i", d, n))
    short = cfg.grazing_margin_m / np.maximum(sin_inc, 1e-3)
    short = np.where(planar[gm.point_voxel], np.minimum(short, cfg.grazing_max_m), cfg.grazing_margin_m)
    out[idx] = short
    return out


def _voxels_for(world: np.ndarray, origins: np.ndarray, cfg: OctoMapConfig, hit: float | None = None,
                miss: float | None = None, clamp: tuple[float, float] | None = None) -> VoxelLogOdds:
    """An empty :class:`VoxelLogOdds` whose key box holds every ray and endpoint of ``world`` from ``origins``,
    with OctoMap's float32 log-odds of ``cfg``. The box is that of all the points (dropped ones too: a box is
    only an allocation bound) from their coordinate extremes, so no per-point key array is made."""
    res = float(cfg.resolution_m)
    ext = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
    if len(world):
        ext = np.concatenate([ext, world.min(axis=0)[None], world.max(axis=0)[None]])
    f32 = lambda p: float(np.float32(_logit(p)))  # noqa: E731 OctoMap stores log-odds as float
    # floor is monotonic: the keys of the extremes bound every point's key (float32 as OctoMap, float64 as numpy)
    keys = np.concatenate([octomap_keys(ext, res), np.floor(ext / res).astype(np.int64) + TREE_MAX_KEY])
    lo, hi = keys.min(axis=0) - 1, keys.max(axis=0) + 1
    if hit is not None:  # a plain counter (see_through_points)
        return VoxelLogOdds(res, lo, hi, hit, miss, clamp[0], clamp[1])
    return VoxelLogOdds(res, lo, hi, f32(cfg.prob_hit), f32(cfg.prob_miss), f32(cfg.clamping_min),
                        f32(cfg.clamping_max))


@dataclass
class OctoMap:
    """An OctoMap built by :func:`build_octomap`: the voxel log-odds (``voxels``) and the pruned
    maximum-likelihood octree ``writeBinary`` makes of them (``pruned``; leaves, ``.bt``)."""

    voxels: VoxelLogOdds | None
    pruned: PrunedOctree
    resolution: float

    def getNumLeafNodes(self) -> int:  # noqa: N802 pyoctomap's name, so a read .bt and a built map answer alike
        return self.pruned.num_leaves

    def getResolution(self) -> float:  # noqa: N802
        return self.resolution

    def log_odds(self, xyz: np.ndarray) -> np.ndarray:
        """(N,) float32 log-odds of the voxels holding world points ``xyz`` (N, 3) (NaN: never observed)."""
        if self.voxels is None:
            raise ValueError("this OctoMap was built with keep_log_odds=False")
        return self.voxels.log_odds(xyz)


def _pack(keys: np.ndarray) -> np.ndarray:
    """int64 codes of int (N, 3) voxel indices (|index| < 2**19), as :func:`_unique_rows` packs them."""
    b = keys + (1 << 20)
    return (b[:, 0] << 42) | (b[:, 1] << 21) | b[:, 2]


def _unpack(u: np.ndarray) -> np.ndarray:
    return np.stack([(u >> 42) & 0x1FFFFF, (u >> 21) & 0x1FFFFF, u & 0x1FFFFF], axis=1) - (1 << 20)


def _unique_rows(keys: np.ndarray) -> np.ndarray:
    """The distinct rows of int (N, 3) voxel indices (|index| < 2**20), by a 1-D unique of packed keys (the
    order differs from ``np.unique(axis=0)``; the updates of distinct voxels commute)."""
    if len(keys) == 0:
        return keys.reshape(0, 3)
    if np.abs(keys).max() >= 1 << 19:
        raise ValueError("voxel index beyond +-2**19: outside every OctoMap")
    return _unpack(np.unique(_pack(keys)))


def _logit(p: float) -> float:
    return float(np.log(p / (1.0 - p)))


def _rows_in(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(a),) bool: rows of the int (N, 3) ``a`` that also occur in ``b``."""
    lo = np.minimum(a.min(axis=0), b.min(axis=0))
    span = np.maximum(a.max(axis=0), b.max(axis=0)) - lo + 1
    enc = lambda k: ((k[:, 0] - lo[0]) * span[1] + (k[:, 1] - lo[1])) * span[2] + (k[:, 2] - lo[2])  # noqa: E731
    return np.isin(enc(a), enc(b))


@dataclass
class OctreeLeaves:
    """Leaves of an octree: ``center`` (L, 3) world metres, ``size`` (L,) edge metres, ``occupied`` (L,) bool."""

    center: np.ndarray
    size: np.ndarray
    occupied: np.ndarray


def octree_leaves(tree, z_range: tuple[float, float] | None = None, boxes: np.ndarray | None = None) -> OctreeLeaves:
    """Every leaf of ``tree`` (an :class:`OctoMap` or a ``pyoctomap.OcTree``); or only those in a z slab; or in
    ``boxes`` (B, 6) [x0 y0 z0 x1 y1 z1] (from a pyoctomap tree a leaf overlapping two boxes is listed twice)."""
    if isinstance(tree, OctoMap):
        sel = tree.pruned.select(boxes, z_range)
        centre, size = tree.pruned.centres(sel)
        return OctreeLeaves(centre, size, tree.pruned.leaf_occ[sel])
    if tree.size() == 0:
        return OctreeLeaves(np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=bool))
    if boxes is None and z_range is not None:
        lo, hi = np.array(tree.getMetricMin(), dtype=np.float64), np.array(tree.getMetricMax(), dtype=np.float64)
        boxes = np.array([[lo[0], lo[1], z_range[0], hi[0], hi[1], z_range[1]]])
    iters = [tree.begin_leafs()] if boxes is None else [
        tree.begin_leafs_bbx(np.asarray(b[:3], dtype=np.float64), np.asarray(b[3:], dtype=np.float64))
        for b in boxes if b[2] <= b[5]]
    center, size, occ = [], [], []
    for it in iters:
        for leaf in it:
            center.append(leaf.getCoordinate())
            size.append(leaf.getSize())
            occ.append(tree.isNodeOccupied(leaf))
    if not center:
        return OctreeLeaves(np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=bool))
    return OctreeLeaves(np.asarray(center, dtype=np.float64), np.asarray(size, dtype=np.float64),
                        np.asarray(occ, dtype=bool))


def serialise_bt(tree) -> bytes:
    """The OctoMap binary ``.bt`` of ``tree`` (an :class:`OctoMap` or a ``pyoctomap.OcTree``): maximum-likelihood and
    pruned, as ``octomap_server`` and ``binvox2bt`` write it (a pyoctomap tree is changed so in place)."""
    if isinstance(tree, OctoMap):
        return tree.pruned.to_bt()
    data = tree.writeBinary()
    if not data:
        raise FormatError("OctoMap could not serialise the tree")
    return bytes(data)


def read_bt(path: str | Path):
    """Read an OctoMap ``.bt`` file into a ``pyoctomap.OcTree``."""
    import pyoctomap

    path = Path(path)
    if not path.is_file():
        raise FormatError(f"{path}: no OctoMap file")
    tree = pyoctomap.OcTree(0.1)
    if not tree.readBinary(str(path)):
        raise FormatError(f"{path}: not a readable OctoMap binary tree (.bt)")
    return tree
