"""The 3-D OctoMap of the map keyframes (pyoctomap: the real OctoMap library, ``.bt`` files).

Each map keyframe is inserted from its sensor origin (world frame, final pose):

* obstacle points (non-ground, kept by SOR) are ray endpoints: the voxels the ray crosses get
  a miss (``prob_miss``), the endpoint voxel a hit (``prob_hit``); among one keyframe's
  obstacle rays a hit wins over a miss (OctoMap's rule within one insertion);
* ground points only clear: their rays are cut up to ``ground_ray_margin_m`` short of the floor
  and have no endpoint (OctoMap's max-range rule, applied per range bin, one insertion per bin,
  so a voxel an obstacle ray ends in and a floor ray crosses gets one hit and one miss), so the
  octree keeps the free space over the floor but no floor voxels ("ground removed");
* points SOR rejected are not inserted at all.

With ``clearing`` off, only the obstacle endpoints are inserted (occupancy without rays), so
nothing ever becomes free: the comparison that shows what free-space clearing removes.

With the default ``prob_hit`` 0.7 / ``prob_miss`` 0.4 (log-odds +0.85 / -0.41), a voxel hit in n
keyframes is free again after more than 2.09 n later keyframes whose rays cross it: a person
seen in 3 keyframes needs 7 crossing keyframes (tests/legosm/maps/test_octomap.py).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from legosm.config import OctoMapConfig
from legosm.errors import FormatError

__all__ = ["POINT_DROP", "POINT_GROUND", "POINT_OBSTACLE", "build_octomap", "OctreeLeaves", "octree_leaves",
           "serialise_bt", "read_bt"]

POINT_DROP, POINT_GROUND, POINT_OBSTACLE = 0, 1, 2


def build_octomap(keyframes, label: np.ndarray, cfg: OctoMapConfig = OctoMapConfig(), progress=None):
    """A ``pyoctomap.OcTree`` of the map keyframes; ``label`` (N,) is POINT_* per stored point.

    ``progress(k, K)`` is called after every keyframe when given.
    """
    import pyoctomap

    tree = pyoctomap.OcTree(float(cfg.resolution_m))
    tree.setProbHit(float(cfg.prob_hit))
    tree.setProbMiss(float(cfg.prob_miss))
    world = keyframes.world_points()
    origins = keyframes.origins
    bin_m = float(cfg.ground_ray_margin_m)
    for k in range(len(keyframes)):
        a, b = keyframes.offsets[k], keyframes.offsets[k + 1]
        pts, lab, o = world[a:b], label[a:b], origins[k]
        obstacle = np.ascontiguousarray(pts[lab == POINT_OBSTACLE])
        if cfg.clearing:
            if len(obstacle):
                tree.insertPointCloud(obstacle, o, -1.0, True)
            ground = pts[lab == POINT_GROUND]
            if len(ground):
                rng = np.linalg.norm(ground - o, axis=1)
                bins = np.floor(rng / bin_m).astype(np.int64)
                order = np.argsort(bins, kind="stable")
                bins, ground = bins[order], ground[order]
                starts = np.flatnonzero(np.r_[True, bins[1:] != bins[:-1]])
                ends = np.r_[starts[1:], len(bins)]
                for s, e in zip(starts, ends):
                    if bins[s] == 0:
                        continue
                    # every ray of this bin is at least bins*bin_m long: cut just short of that, no endpoint
                    cut = float(bins[s] * bin_m) - 1e-4
                    tree.insertPointCloud(np.ascontiguousarray(ground[s:e]), o, cut, True)
        elif len(obstacle):
            tree.updateNodes(obstacle, True, True)
        if progress is not None:
            progress(k + 1, len(keyframes))
    tree.updateInnerOccupancy()
    return tree


@dataclass
class OctreeLeaves:
    """Leaves of an octree: ``center`` (L, 3) world metres, ``size`` (L,) edge metres, ``occupied`` (L,) bool."""

    center: np.ndarray
    size: np.ndarray
    occupied: np.ndarray


def octree_leaves(tree, z_range: tuple[float, float] | None = None) -> OctreeLeaves:
    """Every leaf of ``tree`` (optionally only those in a z slab), as arrays."""
    if z_range is not None and tree.size() > 0:
        lo, hi = np.array(tree.getMetricMin(), dtype=np.float64), np.array(tree.getMetricMax(), dtype=np.float64)
        lo[2], hi[2] = max(lo[2], z_range[0]), min(hi[2], z_range[1])
        if lo[2] > hi[2]:
            return OctreeLeaves(np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=bool))
        it = tree.begin_leafs_bbx(lo, hi)
    else:
        it = tree.begin_leafs()
    center, size, occ = [], [], []
    for leaf in it:
        center.append(leaf.getCoordinate())
        size.append(leaf.getSize())
        occ.append(tree.isNodeOccupied(leaf))
    if not center:
        return OctreeLeaves(np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=bool))
    return OctreeLeaves(np.asarray(center, dtype=np.float64), np.asarray(size, dtype=np.float64),
                        np.asarray(occ, dtype=bool))


def serialise_bt(tree) -> bytes:
    """The OctoMap binary ``.bt`` of ``tree``. OctoMap first turns the tree maximum-likelihood and prunes it
    (in place), as ``octomap_server`` and ``binvox2bt`` write it."""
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
