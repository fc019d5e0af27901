"""The reference: the same OctoMap built by pyoctomap itself (``insertPointCloud`` + ``updateNodes``), as
legosm built it before its numba insertion. Tests compare legosm's ``.bt`` and leaves with it byte for byte."""
from __future__ import annotations

import numpy as np

from legosm.config import OctoMapConfig
from legosm.maps.octomap import POINT_GROUND, POINT_OBSTACLE, _logit, _rows_in


def pyoctomap_tree(keyframes, label: np.ndarray, cfg: OctoMapConfig = OctoMapConfig()):
    import pyoctomap

    tree = pyoctomap.OcTree(float(cfg.resolution_m))
    tree.setProbHit(float(cfg.prob_hit))
    tree.setProbMiss(float(cfg.prob_miss))
    tree.setClampingThresMin(float(cfg.clamping_min))
    tree.setClampingThresMax(float(cfg.clamping_max))
    world, origins, res = keyframes.world_points(), keyframes.origins, float(cfg.resolution_m)
    to_miss = _logit(cfg.prob_miss) - _logit(cfg.prob_hit)
    centres = lambda keys: np.ascontiguousarray((keys + 0.5) * res)  # noqa: E731
    for k in range(len(keyframes)):
        a, b = keyframes.offsets[k], keyframes.offsets[k + 1]
        pts, lab, o = world[a:b], label[a:b], origins[k]
        obstacle = pts[lab == POINT_OBSTACLE]
        ok = np.unique(np.floor(obstacle / res).astype(np.int64), axis=0)
        if cfg.clearing:
            ground = pts[lab == POINT_GROUND]
            rays = np.concatenate([obstacle, ground])
            if len(rays):
                tree.insertPointCloud(np.ascontiguousarray(rays), o, -1.0, True)
                gk = np.unique(np.floor(ground / res).astype(np.int64), axis=0)
                if len(ok) and len(gk):
                    gk = gk[~_rows_in(gk, ok)]
                if len(gk):
                    tree.updateNodes(centres(gk), float(to_miss), True)
        elif len(ok):
            tree.updateNodes(centres(ok), True, True)
    tree.updateInnerOccupancy()
    return tree
