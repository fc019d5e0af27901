"""Ground segmentation on the bench's labelled truth: legosm's map-level GPF + drivable floor against Patchwork++.

For every map point of a bench run (a map keyframe's stored point), the truth is the class of the object its
nearest raw return hit (``sim.truth.dynamic_scoring.map_point_labels``): ``ground`` (floors, speed bumps,
drains, ramps) or not. Each method labels the same points:

* ``gpf``: GPF piecewise along the route (the paper's Th_dist 0.12 m) on the map voxels;
* ``gpf+drivable``: legosm's default, GPF then the drivable floor (:mod:`legosm.maps.drivable_floor`);
* ``patchwork++``: Patchwork++ (Lee et al., RA-L 2022, ``pypatchworkpp``) on every map keyframe's cloud in its
  lidar frame, sensor height = the median keyframe height above legosm's fitted floor, range 1-25 m (the map's),
  the rest its defaults.

Prints per run and method the per-point ground precision, recall, F1, the recall of the static obstacles' points
(1 - the share of them called ground: a wheel stop taken for floor) and the time::

    .venv/bin/python benchmarks/bench_ground_segmentation.py runs/garage runs/corridor ...
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np


def _patchwork(keyframes, floor_height: np.ndarray) -> np.ndarray:
    import pypatchworkpp

    out = np.zeros(len(keyframes.points), dtype=bool)
    p = pypatchworkpp.Parameters()
    p.verbose = False
    p.sensor_height = float(np.median(floor_height))
    p.min_range, p.max_range = 1.0, 25.0
    pp = pypatchworkpp.patchworkpp(p)
    for k in range(len(keyframes)):
        a, b = keyframes.offsets[k], keyframes.offsets[k + 1]
        cloud = np.asarray(keyframes.points[a:b], dtype=np.float64)
        pp.estimateGround(np.column_stack([cloud, np.zeros(len(cloud))]))
        idx = np.asarray(pp.getGroundIndices(), dtype=np.int64)
        out[a + idx] = True
    return out


def evaluate(run: Path) -> list[tuple]:
    from legosm.config import LegoSMConfig
    from legosm.io.sequence import SequenceReader
    from legosm.io.tum import read_tum
    from legosm.maps.drivable_floor import drivable_ground
    from legosm.maps.ground_plane import fit_ground
    from legosm.maps.pointcloud import MapKeyframes, global_map
    from sim.truth.dynamic_scoring import map_point_labels
    from sim.truth.map_scoring import aligned_keyframes

    seq = SequenceReader(run / "sequence")
    kf = MapKeyframes.load(run / "map_keyframes.npz")
    kf, _ = aligned_keyframes(kf, read_tum(run / "trajectory.tum"), seq.ground_truth)
    mc = LegoSMConfig().maps
    lab = map_point_labels(seq, kf)
    cls = {oid: o["class"] for oid, o in seq.objects.items()}
    known = lab >= 0
    truth_ground = np.array([cls.get(int(i)) == "ground" for i in lab])
    static = np.array([cls.get(int(i)) == "static" for i in lab])
    world = kf.world_points()
    rows = []
    t0 = time.perf_counter()
    gm = global_map(world, mc.pcd_leaf_m)
    gf = fit_ground(gm.xyz, kf.origins, mc.ground)
    t_gpf = time.perf_counter() - t0
    t0 = time.perf_counter()
    dg = drivable_ground(gm.xyz, gf.ground, gf.height_above(gm.xyz, gf.piece), mc.grid.resolution_m, mc.ground.step_m,
                         kf.origins)
    t_drv = time.perf_counter() - t0
    plane_h = gf.height_above(kf.origins, gf.piece[_nearest(gm.xyz, kf.origins)])
    t0 = time.perf_counter()
    pw = _patchwork(kf, plane_h)
    t_pw = time.perf_counter() - t0
    for name, pred, t in (("gpf", gf.ground[gm.point_voxel], t_gpf), ("gpf+drivable", dg[gm.point_voxel], t_gpf + t_drv),
                          ("patchwork++", pw, t_pw)):
        tp = int((pred & truth_ground & known).sum())
        p = tp / max(int((pred & known).sum()), 1)
        r = tp / max(int((truth_ground & known).sum()), 1)
        f1 = 2 * p * r / (p + r) if p + r else float("nan")
        obstacle_kept = 1.0 - (pred & static).sum() / max(int(static.sum()), 1)
        rows.append(("/".join(run.parts[-2:]), name, p, r, f1, obstacle_kept, t))
    return rows


def _nearest(xyz: np.ndarray, q: np.ndarray) -> np.ndarray:
    from scipy.spatial import cKDTree

    return cKDTree(xyz).query(q)[1]


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__)
        return 2
    print(f"{'run':34s} {'method':14s} {'precision':>9s} {'recall':>7s} {'F1':>6s} {'obst kept':>9s} {'s':>6s}")
    for run in argv:
        for r in evaluate(Path(run)):
            print(f"{r[0]:34s} {r[1]:14s} {r[2]:9.4f} {r[3]:7.4f} {r[4]:6.4f} {r[5]:9.4f} {r[6]:6.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
