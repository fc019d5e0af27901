"""The 3-D OctoMap of the map keyframes (pyoctomap: the real OctoMap library, ``.bt`` files).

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

With ``clearing`` off, only the obstacle endpoints are inserted (occupancy without rays), so
nothing ever becomes free: the comparison that shows what free-space clearing removes.

With OctoMap's ``prob_hit`` 0.7 / ``prob_miss`` 0.4 (log-odds +0.85 / -0.41), a voxel hit in n
keyframes is free again after more than 2.09 n later keyframes whose rays cross it (a person seen
in 3 keyframes needs 7, tests/legosm/maps/test_octomap.py); with legosm's default ``prob_hit``
0.55 (+0.20), after more than n / 2.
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
    tree.setClampingThresMin(float(cfg.clamping_min))
    tree.setClampingThresMax(float(cfg.clamping_max))
    world = keyframes.world_points()
    origins = keyframes.origins
    res = float(cfg.resolution_m)
    to_miss = _logit(cfg.prob_miss) - _logit(cfg.prob_hit)
    centres = lambda keys: np.ascontiguousarray((keys + 0.5) * res)  # noqa: E731
    for k in range(len(keyframes)):
        a, b = keyframes.offsets[k], keyframes.offsets[k + 1]
        pts, lab, o = world[a:b], label[a:b], origins[k]
        obstacle = pts[lab == POINT_OBSTACLE]
        ok = np.unique(np.floor(obstacle / res).astype(np.int64), axis=0)  # obstacle endpoint voxels
        if cfg.clearing:
            ground = pts[lab == POINT_GROUND]
            rays = np.concatenate([obstacle, ground])
            if len(rays):
                # one insertion: every voxel this keyframe's rays cross gets one miss, however many cross it
                tree.insertPointCloud(np.ascontiguousarray(rays), o, -1.0, True)
                gk = np.unique(np.floor(ground / res).astype(np.int64), axis=0)
                if len(ok) and len(gk):
                    gk = gk[~_rows_in(gk, ok)]
                if len(gk):  # floor endpoints are not obstacles: their hit becomes a miss
                    tree.updateNodes(centres(gk), float(to_miss), True)
        elif len(ok):
            tree.updateNodes(centres(ok), True, True)  # one hit per voxel and keyframe
        if progress is not None:
            progress(k + 1, len(keyframes))
    tree.updateInnerOccupancy()
    return tree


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
    """Every leaf of ``tree``; or only those in a z slab; or in ``boxes`` (B, 6) [x0 y0 z0 x1 y1 z1] (a leaf
    overlapping two boxes is listed twice)."""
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
