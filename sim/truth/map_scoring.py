"""Score a run's map products against the world's truth (issue 6; used by the bench and the tests).

Truth comes from the world geometry and the sequence's labels, never from the map:

* the truth grid (:func:`sim.truth.grid.truth_grid`) in the *same height band* as the built grid;
* ``pedestrian_cells``: every cell a LiDAR return labelled with a dynamic object fell in,
  placed with the true pose at the point's own time (so it is where the person really was);
* ``obstacle_cells``: truth-occupied cells inside the footprint of the world's named static
  obstacles (``info["obstacles"]``; all static objects when the world names none);
* ``dimension_targets``: Table 4 rectangles: the narrow corridor's free space (a cavity) and
  each named obstacle (solid), with their true sizes;
* ``visible``: truth-occupied cells some beam of the real sensor geometry could reach in the band from
  the true poses of the map keyframes (:func:`sim.truth.visibility.observable_cells`: rings, vertical
  field of view, min/max range, 3-D occlusion). Recall counts only these (a face against a wall, a wall
  behind a parked car, was never seen and is neither a hit nor a miss).

:func:`score_maps` returns the flat ``metrics.json`` keys of ARCHITECTURE §6 plus a
``dimensions`` dict; :func:`score_map_variants` scores the grid of every dynamic filter of
:mod:`legosm.maps.dynamic_filter` (none, SOR, clearing, both, DUFOMap) to show what each removes.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from legosm.io.mapserver import OCCUPIED, OccupancyGrid
from legosm.maps.dynamic_filter import FILTERS
from legosm.metrics.registry import section_keys
from sim.physics.world import compile_static, load_world
from sim.truth.grid import object_boxes, truth_grid
from sim.truth.visibility import column_poses, observable_cells

__all__ = ["MapTruth", "map_truth", "object_cells", "missing_objects", "pedestrian_cells", "obstacle_cells",
           "dimension_targets", "score_grid_against", "score_maps", "score_map_variants", "score_run",
           "aligned_keyframes", "aligned_products", "storage_bytes", "VARIANTS"]

VARIANTS = FILTERS


class MapTruth:
    """The truth a built map is scored against: grid, pedestrian mask, obstacle mask, dimension targets."""

    def __init__(self, grid: OccupancyGrid, dynamic: np.ndarray, obstacle: np.ndarray, targets: list[dict],
                 visible: np.ndarray | None = None, objects: dict | None = None):
        self.grid, self.dynamic, self.obstacle, self.targets, self.visible = grid, dynamic, obstacle, targets, visible
        self.objects = objects or {}
        """Per named static object: the flat indices of its visible cells (footprint within half a cell)."""


def pedestrian_cells(sequence, grid: OccupancyGrid) -> np.ndarray:
    """(H, W) bool in ``grid``: cells a return labelled with a dynamic object fell in (true pose at point time)."""
    from legosm.types import interpolate_poses

    seq = sequence
    mask = np.zeros(grid.shape, dtype=bool)
    gt = seq.ground_truth
    if gt is None or not seq.has_labels:
        return mask
    dyn = np.array([oid for oid, o in (seq.objects or {}).items() if o["class"] == "dynamic"], dtype=np.int64)
    if not len(dyn):
        return mask
    h, w = grid.shape
    for i in range(len(seq)):
        lab = seq.labels(i)
        sel = np.isin(lab, dyn)
        if not sel.any():
            continue
        scan = seq[i][sel]
        T = interpolate_poses(gt.stamps, gt.poses, float(seq.true_stamps[i]) + scan["time"].astype(np.float64))
        p = np.column_stack([scan["x"], scan["y"], scan["z"]]).astype(np.float64)
        xy = (np.einsum("nij,nj->ni", T[:, :3, :3], p) + T[:, :3, 3])[:, :2]
        ij = grid.world_to_cell(xy)
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < h) & (ij[:, 1] >= 0) & (ij[:, 1] < w)
        mask[ij[ok, 0], ij[ok, 1]] = True
    return mask


def _in_rect(grid: OccupancyGrid, center, yaw, length, width, pad: float = 0.0) -> np.ndarray:
    cx, cy = grid.cell_centers()
    dx, dy = cx - center[0], cy - center[1]
    c, s = np.cos(yaw), np.sin(yaw)
    u, v = dx * c + dy * s, -dx * s + dy * c
    return (np.abs(u) <= 0.5 * length + pad) & (np.abs(v) <= 0.5 * width + pad)


def _obstacle_names(desc, boxes: dict) -> list[str]:
    named = desc.info.get("obstacles") if isinstance(desc.info, dict) else None
    if named:
        return sorted(named)
    return sorted(n for n, b in boxes.items() if b["class"] == "static")


def obstacle_cells(grid: OccupancyGrid, boxes: dict, names: list[str]) -> np.ndarray:
    """(H, W) bool: truth-occupied cells within half a cell of a named obstacle's footprint rectangle."""
    mask = np.zeros(grid.shape, dtype=bool)
    for n in names:
        b = boxes[n]
        mask |= _in_rect(grid, b["center"], b["yaw_rad"], *b["footprint_m"], pad=0.5 * grid.resolution)
    return mask & (grid.data == OCCUPIED)


def dimension_targets(desc, boxes: dict) -> list[dict]:
    """Table 4 rectangles of a world: its corridor (``info`` free_x/y_range) and its named obstacles."""
    info = desc.info if isinstance(desc.info, dict) else {}
    out = []
    if "free_x_range" in info and "free_y_range" in info:
        (x0, x1), (y0, y1) = info["free_x_range"], info["free_y_range"]
        out.append({"name": "corridor", "kind": "cavity", "center": [(x0 + x1) / 2, (y0 + y1) / 2], "yaw": 0.0,
                    "length_m": x1 - x0, "width_m": y1 - y0, "top_m": None, "search_m": 0.3})
    for n in sorted(info.get("obstacles") or {}):
        b = boxes[n]
        out.append({"name": n, "kind": "solid", "center": b["center"][:2], "yaw": b["yaw_rad"],
                    "length_m": b["footprint_m"][0], "width_m": b["footprint_m"][1], "top_m": b["height_m"],
                    "search_m": 0.1})
    return out


def map_truth(sequence, band_m, resolution_m: float, keyframes=None, max_range_m: float = 25.0,
              min_range_m: float | None = None) -> MapTruth:
    """Truth for a simulated ``sequence`` (a SequenceReader whose source names the world and seed); with the run's
    ``keyframes`` (MapKeyframes) also the cells visible from their true sensor poses, at ranges the map keeps
    (``min_range_m``: the run's ``projection.min_range_m``, by default legosm's)."""
    from legosm.errors import WorldError

    src = sequence.source or {}
    if "world" not in src:
        raise WorldError(f"{sequence.path}: sequence.yaml source has no world: cannot score its map against truth")
    desc = load_world(src["world"], seed=int(src.get("seed", 0)))
    world = compile_static(desc)
    grid, floor = truth_grid(world, resolution_m, tuple(band_m), with_floor=True)
    boxes = object_boxes(world)
    visible = None
    if keyframes is not None and sequence.ground_truth is not None:
        # The keyframes' stamps are the SLAM's; the truth is timed by when the scan was really taken.
        true_t = np.asarray(sequence.true_stamps)[keyframes.scan_index]
        poses = column_poses(sequence.ground_truth, true_t, sequence.sensor)
        if min_range_m is None:
            from legosm.config import ProjectionConfig

            min_range_m = ProjectionConfig().min_range_m
        visible = observable_cells(world, grid, floor, sequence.sensor, poses, band_m, max_range_m, min_range_m)
        visible &= grid.data == OCCUPIED
    return MapTruth(grid, pedestrian_cells(sequence, grid), obstacle_cells(grid, boxes, _obstacle_names(desc, boxes)),
                    dimension_targets(desc, boxes), visible, object_cells(grid, boxes, visible))


def object_cells(grid: OccupancyGrid, boxes: dict, visible: np.ndarray | None) -> dict[str, np.ndarray]:
    """Per static object of ``boxes`` with visible cells: the flat indices of those within half a cell of its
    footprint rectangle (every wheel stop, column, car, conveyor stand the sensor could see in the band)."""
    if visible is None:
        return {}
    out = {}
    for name, b in boxes.items():
        if b["class"] != "static":
            continue
        m = _in_rect(grid, b["center"], b["yaw_rad"], *b["footprint_m"], pad=0.5 * grid.resolution) & visible
        if m.any():
            out[name] = np.flatnonzero(m)
    return out


def missing_objects(built: OccupancyGrid, truth: MapTruth, tol_cells: int = 1) -> list[str]:
    """Names of the objects of ``truth.objects`` with no built-occupied cell within ``tol_cells`` of their visible
    cells."""
    from legosm.metrics.maps import grid_cells

    near = grid_cells(built, truth.grid, tol_cells).near_built.ravel()
    return sorted(n for n, idx in truth.objects.items() if not near[idx].any())


def score_grid_against(grid: OccupancyGrid, truth: MapTruth) -> dict:
    """One built grid's scores: ``score_grid``'s (grid_* and cell counts), ``dynamic_ghost_cells``,
    ``static_obstacle_recall``, ``objects_missing`` (null when the truth names no object) and
    ``objects_missing_names``."""
    from legosm.metrics.maps import dynamic_ghost_cells, score_grid, static_obstacle_recall

    out = score_grid(grid, truth.grid, visible=truth.visible)
    out["dynamic_ghost_cells"] = dynamic_ghost_cells(grid, truth.grid, truth.dynamic)
    out["static_obstacle_recall"] = static_obstacle_recall(grid, truth.grid, truth.obstacle, visible=truth.visible)
    missing = missing_objects(grid, truth)
    out["objects_missing"] = len(missing) if truth.objects else None
    out["objects_missing_names"] = missing
    return out


def score_maps(products, truth: MapTruth, band_m) -> dict:
    """metrics.json map keys (:func:`score_grid_against` of the products' grid) and ``dimensions``."""
    from legosm.metrics.maps import rectangle_dimensions

    out = score_grid_against(products.grid, truth)
    pts = products.obstacle_xyz
    hgt = products.floor.height_above(pts)
    band = (hgt >= band_m[0]) & (hgt <= band_m[1])
    dims = {}
    for t in truth.targets:
        est = rectangle_dimensions(pts[band, :2], t["center"], t["yaw"], t["length_m"], t["width_m"], kind=t["kind"],
                                   heights=hgt[band], top_m=t["top_m"], search_m=t["search_m"])
        dims[t["name"]] = {"true_length_m": t["length_m"], "true_width_m": t["width_m"],
                           "length_m": est["length_m"], "width_m": est["width_m"],
                           "length_error_m": est["length_m"] - t["length_m"],
                           "width_error_m": est["width_m"] - t["width_m"],
                           "methods": {k: v["method"] for k, v in est["sides"].items()}}
    out["dimensions"] = dims
    return out


#: The true positions must spread at least this far (m, standard deviation) in a second direction for their SE(3)
#: alignment to fix the rotation; a static or perfectly straight run's is fixed by its orientations instead.
MIN_ALIGN_SPREAD_M = 0.001


def aligned_keyframes(keyframes, trajectory, ground_truth):
    """``keyframes`` moved by the SE(3) Umeyama transform of ``trajectory`` onto ``ground_truth`` (as ATE's
    ``evo_ape -a``): the transform comes from the trajectory, never from the map. Returns (keyframes, T).

    When the true positions do not determine the rotation (a static run, or one along a perfect line: their second
    spread < :data:`MIN_ALIGN_SPREAD_M`), the positions' Umeyama rotation is noise (a static 1.5 s run's map came out
    tilted until it had no floor); then the poses' axes join the fit (:func:`legosm.metrics.trajectory.
    umeyama_poses`)."""
    from legosm.metrics.trajectory import umeyama, umeyama_poses

    p = ground_truth.positions_xyz
    spread = np.linalg.svd(p - p.mean(axis=0), compute_uv=False) / np.sqrt(max(len(p), 1)) if len(p) else [0, 0]
    if len(p) >= 3 and spread[1] >= MIN_ALIGN_SPREAD_M:
        T = umeyama(trajectory.positions_xyz, p)
    else:
        T = umeyama_poses(trajectory.poses, ground_truth.poses)
    return keyframes.with_poses(T @ keyframes.T_world_lidar), T


def aligned_products(keyframes, trajectory, ground_truth, maps_cfg):
    """The map products rebuilt from ``keyframes`` after the trajectory's SE(3) alignment
    (:func:`aligned_keyframes`): the map scored "as ATE"."""
    from legosm.maps import build_map_products

    return build_map_products(aligned_keyframes(keyframes, trajectory, ground_truth)[0], maps_cfg)


def score_run(sequence, keyframes, trajectory, maps_cfg, *, align: str = "se3", variants=None,
              truth: MapTruth | None = None, products=None) -> dict:
    """Scores of one run's map. ``align``: ``se3`` (the map rebuilt after the trajectory's Umeyama alignment, as
    ATE) or ``start`` (the map as built, anchored at the first true pose: ``products`` when given). ``truth``
    (from :func:`map_truth` with these keyframes) does not depend on the alignment and may be passed in."""
    from legosm.maps import build_map_products

    if align not in ("se3", "start"):
        raise ValueError(f"align must be 'se3' or 'start', got {align!r}")
    if truth is None:
        truth = map_truth(sequence, maps_cfg.grid.band_m, maps_cfg.grid.resolution_m, keyframes,
                          maps_cfg.max_range_m)
    if align == "se3":
        products = aligned_products(keyframes, trajectory, sequence.ground_truth, maps_cfg)
    elif products is None:
        products = build_map_products(keyframes, maps_cfg)
    out = {"map_alignment": align, **score_maps(products, truth, maps_cfg.grid.band_m)}
    if variants:
        out["variants"] = score_map_variants(products.keyframes, maps_cfg, truth, variants)
    return out


def score_map_variants(keyframes, maps_cfg, truth: MapTruth, variants=None) -> dict:
    """The grid scores (``grid_*``, ghost cells, static-obstacle recall) of each dynamic filter's map
    (:mod:`legosm.maps.dynamic_filter`; names of :data:`VARIANTS`)."""
    from legosm.maps.dynamic_filter import filter_maps

    rows = {}
    for name, fm in filter_maps(keyframes, maps_cfg, variants or VARIANTS).items():
        r = score_grid_against(fm.grid, truth)
        rows[name] = {k: r[k] for k in section_keys("map")}
    return rows


def storage_bytes(out: str | Path) -> dict:
    """Table 5: bytes of map.pcd, octomap.bt and grid.pgm + grid.yaml in a run folder."""
    out = Path(out)
    size = lambda n: (out / n).stat().st_size if (out / n).exists() else None  # noqa: E731
    grid = [size("grid.pgm"), size("grid.yaml")]
    return {"bytes_pcd": size("map.pcd"), "bytes_octomap": size("octomap.bt"),
            "bytes_grid": None if None in grid else sum(grid)}
