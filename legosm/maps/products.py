"""Build and write the map products of a SLAM run (ARCHITECTURE §5).

``build_map_products(keyframes, cfg)``:

1. ``map.pcd``: every map keyframe's cloud under its final pose, one centroid per
   ``pcd_leaf_m`` voxel (world frame, ground and people included);
2. GPF on those voxels, piecewise along the keyframe route: ground / non-ground, then the drivable floor
   (:mod:`legosm.maps.drivable_floor`: the tops of wheel stops and kerbs are not floor);
3. SOR (k, eps) on the non-ground voxels;
4. OctoMap: keyframes inserted from their sensor origins (obstacle endpoints, clearing rays); points seen
   through the map's own surfaces (multipath phantoms behind wet walls) are dropped and the OctoMap rebuilt
   without them (``octomap.see_through``);
5. the 2-D grid: occupied / free leaves in the height band above the local floor.

Each stored point takes the label of its map voxel. ``write_map_products`` writes
``map.pcd``, ``octomap.bt``, ``grid.yaml`` + ``grid.pgm`` (each atomically).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from legosm.config import MapsConfig
from legosm.errors import MapError
from legosm.io.atomic import atomic_write_bytes
from legosm.io.mapserver import OccupancyGrid, write_map_server
from legosm.io.pcd import write_pcd
from legosm.maps.drivable_floor import drivable_ground
from legosm.maps.grid import FloorMap, band_boxes, floor_map, project_grid
from legosm.maps.ground_plane import fit_ground
from legosm.maps.octomap import (
    POINT_DROP,
    POINT_GROUND,
    POINT_OBSTACLE,
    build_octomap,
    grazing_stops,
    octree_leaves,
    see_through_points,
    serialise_bt,
)
from legosm.maps.outliers import sor_inliers
from legosm.maps.pointcloud import MapKeyframes, global_map

__all__ = ["MapProducts", "build_map_products", "write_map_products", "ground_and_sor", "MAP_FILES"]

MAP_FILES = ("map.pcd", "octomap.bt", "grid.yaml", "grid.pgm")


@dataclass
class MapProducts:
    """Everything the map stage made, from ``keyframes``. ``map_xyz``: map.pcd voxels; ``ground`` / ``kept``: per
    voxel, GPF ground and (non-ground) kept by SOR; ``obstacle_xyz``: the kept non-ground voxels (world, metres)."""

    keyframes: MapKeyframes
    map_xyz: np.ndarray
    ground: np.ndarray
    kept: np.ndarray
    tree: object
    bt: bytes
    floor: FloorMap
    grid: OccupancyGrid
    timing_s: dict = field(default_factory=dict)
    see_through_points: int = 0
    """Stored points dropped as seen through the map's surfaces (``octomap.see_through``)."""

    @property
    def obstacle_xyz(self) -> np.ndarray:
        return self.map_xyz[self.kept]

    def summary(self) -> dict:
        return {"map_points": int(len(self.map_xyz)), "ground_points": int(self.ground.sum()),
                "obstacle_points": int(self.kept.sum()),
                "sor_removed": int((~self.ground & ~self.kept).sum()), "see_through_points": self.see_through_points,
                "octree_leaves": int(self.tree.getNumLeafNodes()), **self.grid.counts(),
                "timing_s": {k: round(v, 3) for k, v in self.timing_s.items()}}


def ground_and_sor(xyz: np.ndarray, origins: np.ndarray, cfg: MapsConfig, sor: bool = True):
    """(ground, kept) (N,) bool per map voxel ``xyz`` (N, 3): the drivable floor (GPF along the keyframe
    ``origins``, then :mod:`legosm.maps.drivable_floor`) and the non-ground voxels SOR keeps (all of them when
    ``sor`` is False)."""
    gfit = fit_ground(xyz, origins, cfg.ground)
    ground = gfit.ground
    if cfg.ground.step_m is not None:
        ground = drivable_ground(xyz, ground, gfit.height_above(xyz, gfit.piece), cfg.grid.resolution_m,
                                 cfg.ground.step_m, origins)
    kept = ~ground
    if sor and kept.any():
        idx = np.flatnonzero(kept)
        kept[idx] = sor_inliers(xyz[idx], cfg.outliers.neighbours, cfg.outliers.std_ratio,
                                origins=origins if cfg.outliers.range_normalised else None)
    return ground, kept


def build_map_products(keyframes: MapKeyframes, cfg: MapsConfig = MapsConfig(), progress=None) -> MapProducts:
    """The map products of ``keyframes`` (see the module docstring). ``progress(k, K)`` during the OctoMap."""
    if len(keyframes) == 0 or len(keyframes.points) == 0:
        raise MapError("no map keyframes with points: nothing to map")
    tm: dict[str, float] = {}
    t0 = time.perf_counter()
    world = keyframes.world_points()
    gm = global_map(world, cfg.pcd_leaf_m)
    tm["pointcloud"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    ground, kept = ground_and_sor(gm.xyz, keyframes.origins, cfg, sor=cfg.outliers.enabled)
    tm["ground+outliers"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    oc = cfg.octomap
    vox_label = np.full(len(gm.xyz), POINT_DROP, dtype=np.int8)
    vox_label[ground] = POINT_GROUND
    vox_label[kept] = POINT_OBSTACLE
    label = vox_label[gm.point_voxel]
    short = grazing_stops(world, keyframes, label != POINT_DROP, oc) if oc.clearing and oc.grazing_margin_m > 0 \
        else None
    n_phantom = 0
    if oc.see_through:
        phantom = see_through_points(world, keyframes, label != POINT_DROP, short, oc)
        n_phantom = int(phantom.sum())
        if n_phantom:
            # A map voxel most of whose points were seen through a surface is a phantom: out of the map products.
            n_vox = np.bincount(gm.point_voxel, minlength=len(gm.xyz))
            n_ph = np.bincount(gm.point_voxel[phantom], minlength=len(gm.xyz))
            gone = 2 * n_ph > n_vox
            ground, kept = ground & ~gone, kept & ~gone
            label = np.where(phantom | gone[gm.point_voxel], POINT_DROP, label).astype(np.int8)
    tm["see_through"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    tree = build_octomap(keyframes, label, oc, progress, keep_log_odds=False, world=world, short=short)
    bt = serialise_bt(tree)  # maximum-likelihood and pruned, as OctoMap writes it: the grid reads that tree
    tm["octomap"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    floor = floor_map(gm.xyz[ground], gm.xyz[kept], cfg.grid.resolution_m)
    leaves = octree_leaves(tree, boxes=band_boxes(floor, cfg.grid.band_m))
    grid = project_grid(leaves, floor, cfg.grid.band_m)
    tm["grid"] = time.perf_counter() - t0
    return MapProducts(keyframes, gm.xyz, ground, kept, tree, bt, floor, grid, tm, see_through_points=n_phantom)


def write_map_products(products: MapProducts, out: str | Path) -> dict[str, int]:
    """Write map.pcd, octomap.bt, grid.yaml/.pgm into ``out``; returns their sizes in bytes."""
    out = Path(out)
    write_pcd(out / "map.pcd", products.map_xyz)
    atomic_write_bytes(out / "octomap.bt", products.bt)
    write_map_server(products.grid, out / "grid.yaml")
    return {name: (out / name).stat().st_size for name in MAP_FILES}
