"""Dynamic-object filters of the map, side by side: which stored map point each one keeps.

A *stored point* is a point of a map keyframe (:class:`~legosm.maps.pointcloud.MapKeyframes`, world frame
under its pose): the accumulated cloud every map product is made from. Each filter returns, per stored point,
whether the final map keeps it:

``none``
    every point.
``sor``
    ground (the drivable floor of :mod:`legosm.maps.drivable_floor`) and the non-ground points SOR keeps
    (:mod:`legosm.maps.outliers`).
``clearing``
    ground and the non-ground points whose OctoMap voxel, or one of its 26 neighbours, ends occupied (log-odds
    > 0) once every keyframe's rays were cast (free-space clearing: a voxel a person stood in is crossed by
    later rays). The neighbours: a surface's noisy returns 1-2 cm in front of it fall in the voxel in front,
    which the rays ending on that surface clear; they are still that surface's points.
``sor+clearing``
    the paper's chain: SOR first, then the OctoMap of what SOR kept.
``dufomap``
    DUFOMap (Duberg et al., RA-L 2024, ``dufomap`` on PyPI) as a peer: every keyframe integrated with its
    pose, then each stored point judged static or dynamic (resolution 0.1 m, d_s 0.2 m, d_p 1: its
    published defaults). It judges ground points too.

:func:`filter_maps` also builds the 2-D grid of each filter's map (OctoMap of the points it keeps, in the grid
band above the floor), so its ghost cells and static-obstacle recall can be scored. Frames: world, metres.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from legosm.config import MapsConfig
from legosm.io.mapserver import OccupancyGrid

__all__ = ["FILTERS", "FilteredMap", "filter_maps", "dufomap_dynamic", "occupied_near"]

FILTERS = ("none", "sor", "clearing", "sor+clearing", "dufomap")

#: DUFOMap's published defaults (its repository's config): voxel 0.1 m, d_s 0.2 m, d_p 1 voxel
DUFOMAP_PARAMS = {"resolution": 0.1, "d_s": 0.2, "d_p": 1}


@dataclass
class FilteredMap:
    """One filter's map: ``kept`` (N,) bool per stored point and its occupancy ``grid``."""

    name: str
    kept: np.ndarray
    grid: OccupancyGrid


def dufomap_dynamic(keyframes, world: np.ndarray | None = None, params: dict | None = None) -> np.ndarray:
    """(N,) bool: the stored points DUFOMap labels dynamic, after integrating every keyframe (one thread)."""
    import os

    os.environ.setdefault("GLOG_minloglevel", "2")  # DUFOMap logs its config and every step through glog
    from dufomap import dufomap

    p = {**DUFOMAP_PARAMS, **(params or {})}
    world = keyframes.world_points() if world is None else world
    m = dufomap(float(p["resolution"]), float(p["d_s"]), int(p["d_p"]), num_threads=1)
    for k in range(len(keyframes)):
        m.run(np.asarray(keyframes.cloud(k), dtype=np.float32), np.asarray(keyframes.T_world_lidar[k]),
              cloud_transform=True)
    m.oncePropagateCluster(if_propagate=True, if_cluster=False)
    return m.segment(np.asarray(world, dtype=np.float32), np.eye(4), cloud_transform=False).astype(bool)


def occupied_near(tree, xyz: np.ndarray) -> np.ndarray:
    """(N,) bool: the voxel of each point ``xyz`` (N, 3) or one of its 26 neighbours is occupied in ``tree``
    (an :class:`~legosm.maps.octomap.OctoMap` built with its log-odds kept)."""
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    out = np.zeros(len(xyz), dtype=bool)
    r = tree.resolution
    for dx in (-r, 0.0, r):
        for dy in (-r, 0.0, r):
            for dz in (-r, 0.0, r):
                todo = np.flatnonzero(~out)
                if not len(todo):
                    return out
                out[todo] = tree.log_odds(xyz[todo] + (dx, dy, dz)) > 0
    return out


def filter_maps(keyframes, cfg: MapsConfig = MapsConfig(), names=FILTERS) -> dict[str, FilteredMap]:
    """Each named filter's map of ``keyframes`` (module docstring), sharing the ground fit and SOR."""
    from legosm.maps.grid import band_boxes, floor_map, project_grid
    from legosm.maps.octomap import POINT_DROP, POINT_GROUND, POINT_OBSTACLE, build_octomap, octree_leaves
    from legosm.maps.pointcloud import global_map
    from legosm.maps.products import ground_and_sor

    unknown = [n for n in names if n not in FILTERS]
    if unknown:
        raise ValueError(f"unknown dynamic filter(s) {unknown}; valid: {', '.join(FILTERS)}")
    world = keyframes.world_points()
    gm = global_map(world, cfg.pcd_leaf_m)
    ground_v, sor_v = ground_and_sor(gm.xyz, keyframes.origins, cfg, sor=True)
    ground, sor = ground_v[gm.point_voxel], sor_v[gm.point_voxel]
    floor = floor_map(gm.xyz[ground_v], gm.xyz[~ground_v], cfg.grid.resolution_m)
    boxes = band_boxes(floor, cfg.grid.band_m)

    def octomap(obstacle: np.ndarray, clearing: bool):
        label = np.full(len(world), POINT_DROP, dtype=np.int8)
        label[ground] = POINT_GROUND
        label[obstacle & ~ground] = POINT_OBSTACLE
        oc = cfg.octomap.model_copy(update={"clearing": clearing})
        tree = build_octomap(keyframes, label, oc, keep_log_odds=clearing, world=world)
        grid = project_grid(octree_leaves(tree, boxes=boxes), floor, cfg.grid.band_m)
        occupied = occupied_near(tree, world) if clearing else obstacle
        return occupied, grid

    out = {}
    everything = np.ones(len(world), dtype=bool)
    for name in names:
        if name == "dufomap":
            static = ~dufomap_dynamic(keyframes, world)
            _, grid = octomap(static, clearing=False)
            out[name] = FilteredMap(name, static, grid)
            continue
        base = sor if name.startswith("sor") else everything
        occupied, grid = octomap(base, clearing=name.endswith("clearing"))
        out[name] = FilteredMap(name, ground | (base & occupied), grid)
    return out
