"""Ground truth from world geometry, never from the LiDAR: occupancy grid and object boxes.

**Truth grid** (:func:`truth_grid`): a 2-D occupancy grid of the static world (no robot, no
pedestrians) in the robot-relevant height band, by default 0.1-2.0 m above the *local* floor
(``band_m``): a cell is

* **occupied** (100) if any static, non-ground geometry lies inside the band above that
  cell's floor: a surface crossing the band (sampled at <= resolution / 2, every surface
  attributed to the cell on its solid side, i.e. behind its normal), or a closed primitive
  (box, cylinder, sphere, capsule, ellipsoid) the cell centre is inside of at the band's
  bottom (tested analytically);
* **free** (0) if it is not occupied, has a ground-class surface under it and is 4-connected
  through free cells to ``reachable_from`` (the robot start), so rock behind a tunnel wall or
  the inside of a closed block is not "free";
* **unknown** (-1) otherwise.

The local floor is the top-most ground-class surface under the cell centre (a vertical ray);
it follows grades, speed bumps and drain channels. Ground-class geometry itself (floors,
bumps) is never an obstacle; invisible collision proxies (group 5) are not geometry the
robot could see and are ignored. The grid uses the map_server convention of
:mod:`legosm.io.mapserver` (lattice-aligned origin), the same as the SLAM grid.

**Objects** (:func:`object_boxes`): per named object its class, world AABB and the oriented
minimum-area footprint rectangle (length >= width, yaw of the length axis), for Table 4
style dimension checks.

Loop pairs are in :mod:`sim.truth.loops`. World frame, metres, seconds.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from legosm.errors import WorldError
from legosm.io.mapserver import FREE, OCCUPIED, UNKNOWN, OccupancyGrid, snap_origin
from sim.physics.description import AssembledWorld
from sim.physics.world import compile_static, load_world
from sim.sensor.lidar import embree_scene, static_geom_ids, static_world_triangles
from sim.truth.loops import true_loop_pairs

__all__ = ["DEFAULT_RESOLUTION_M", "DEFAULT_BAND_M", "truth_grid", "object_boxes", "write_truth", "world_stats"]

DEFAULT_RESOLUTION_M = 0.05
DEFAULT_BAND_M = (0.1, 2.0)
_SURFACE_EPS_M = 1e-4  # surfaces are pushed this far behind their normal: a wall on a cell edge is the solid's
_EDGE_SHRINK = 1e-5  # relative pull of samples towards their triangle's centroid
_SUBDIVIDE_M = 0.5  # triangles are bisected to this edge length before band culling and sampling
_SAMPLE_BUDGET = 4_000_000  # sample points per batch


def _cast(scene, offset, origins: np.ndarray, direction) -> tuple[np.ndarray, np.ndarray]:
    """(tfar, primID) of rays from ``origins`` (N, 3) along one ``direction``; primID -1 = miss."""
    o = (origins - offset).astype(np.float32)
    d = np.broadcast_to(np.asarray(direction, dtype=np.float32), o.shape).copy()
    res = scene.run(o, d, None, "INTERSECT", 1)
    return res["tfar"].astype(np.float64), res["primID"].astype(np.int64)


def _subdivide(tris: np.ndarray, max_edge: float) -> np.ndarray:
    """Bisect triangles on their longest edge until every edge is <= ``max_edge`` (orientation kept)."""
    done = []
    cur = tris
    while len(cur):
        e = np.stack([np.linalg.norm(cur[:, 1] - cur[:, 0], axis=1), np.linalg.norm(cur[:, 2] - cur[:, 1], axis=1),
                      np.linalg.norm(cur[:, 0] - cur[:, 2], axis=1)], axis=1)
        big = e.max(axis=1) > max_edge
        done.append(cur[~big])
        cur, e = cur[big], e[big]
        if not len(cur):
            break
        r = _rotate_vertices(cur, np.argmax(e, axis=1))  # the longest edge is now v0 -> v1
        m = 0.5 * (r[:, 0] + r[:, 1])
        cur = np.concatenate([np.stack([r[:, 0], m, r[:, 2]], axis=1), np.stack([m, r[:, 1], r[:, 2]], axis=1)])
    return np.concatenate(done) if done else tris[:0]


def _rotate_vertices(tris: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Triangles with vertices cycled so vertex ``k`` comes first (orientation kept)."""
    idx = (np.arange(3)[None, :] + k[:, None]) % 3
    return np.take_along_axis(tris, idx[:, :, None], axis=1)


@dataclass
class _Geometry:
    tris: np.ndarray  # (T, 3, 3) world
    geom: np.ndarray  # (T,) geom id
    ground: np.ndarray  # (T,) bool


def _geometry(world: AssembledWorld) -> _Geometry:
    tris, geom = static_world_triangles(world.model, world.data)
    cls = world.geom_classes()[geom]
    keep = cls != "dynamic"
    return _Geometry(tris[keep], geom[keep], (cls == "ground")[keep])


def truth_grid(world: AssembledWorld, resolution_m: float = DEFAULT_RESOLUTION_M,
               band_m: tuple[float, float] = DEFAULT_BAND_M, reachable_from=None,
               margin_m: float = 1.0, with_floor: bool = False):
    """The truth occupancy grid of ``world``'s static geometry (see the module docstring).

    ``reachable_from``: world (x, y) the free space must connect to (default: the world's
    robot start; ``False`` keeps every unoccupied floor cell free). The grid covers the
    non-ground geometry's footprint plus ``margin_m``, origin snapped to the resolution.
    ``with_floor``: return ``(grid, floor)`` with the local floor height (H, W) of every cell (m).
    """
    lo_band, hi_band = float(band_m[0]), float(band_m[1])
    if not (0 <= lo_band < hi_band):
        raise WorldError(f"truth grid band must satisfy 0 <= low < high metres above the floor, got {band_m}")
    if not resolution_m > 0:
        raise WorldError(f"truth grid resolution must be positive, got {resolution_m}")
    res = float(resolution_m)
    geo = _geometry(world)
    if not geo.ground.any():
        raise WorldError(f"world {world.name!r} has no ground-class geometry: cannot find the floor")
    solid = geo.tris[~geo.ground]
    ground = geo.tris[geo.ground]
    ref = solid if len(solid) else ground
    xy = ref[:, :, :2].reshape(-1, 2)
    xy_min, xy_max = xy.min(axis=0) - margin_m, xy.max(axis=0) + margin_m
    origin = snap_origin(xy_min, res)
    w, h = (np.ceil((xy_max - origin) / res - 1e-9).astype(int))
    if w * h > 60_000_000:
        raise WorldError(f"truth grid of {w} x {h} cells at {res} m is too large; use a coarser resolution")
    xs = origin[0] + (np.arange(w) + 0.5) * res
    ys = origin[1] + (np.arange(h) + 0.5) * res
    cx, cy = np.meshgrid(xs, ys)
    centers = np.stack([cx.ravel(), cy.ravel()], axis=1)

    # Local floor: the top-most ground surface under every cell centre.
    z_top = float(geo.tris[:, :, 2].max()) + 1.0
    g_scene, g_off = embree_scene(ground)
    tfar, prim = _cast(g_scene, g_off, np.column_stack([centers, np.full(len(centers), z_top)]), (0, 0, -1))
    has_floor = prim >= 0
    floor = np.where(has_floor, z_top - tfar, np.nan).reshape(h, w)
    floor_any = _fill_nearest(floor)

    occ = np.zeros(h * w, dtype=bool)
    if len(solid):
        _mark_surfaces(occ, solid, floor_any, origin, res, (w, h), lo_band, hi_band)
        _mark_insides(occ, world, origin, res, (w, h), floor_any, lo_band)
    occ = occ.reshape(h, w)
    free = ~occ & has_floor.reshape(h, w)
    if reachable_from is None:
        reachable_from = world.description.start[:2]
    if reachable_from is not False:
        free = _connected_to(free, reachable_from, origin, res, world.name)
    data = np.full((h, w), UNKNOWN, dtype=np.int8)
    data[free] = FREE
    data[occ] = OCCUPIED
    grid = OccupancyGrid(data=data, resolution=res, origin_xy=origin)
    return (grid, floor_any) if with_floor else grid


def _fill_nearest(a: np.ndarray) -> np.ndarray:
    """``a`` with NaNs replaced by the nearest finite value (cells off the floor's edge)."""
    from scipy import ndimage

    bad = np.isnan(a)
    if not bad.any():
        return a
    idx = ndimage.distance_transform_edt(bad, return_distances=False, return_indices=True)
    return a[tuple(idx)]


def _mark_surfaces(occ, solid, floor, origin, res, wh, lo, hi):
    """Mark cells crossed, within the band, by the (sampled) static surfaces.

    Triangles are culled against the floor range under their own footprint (a ramp far away
    does not pull the ceiling into the band), bisected to <= 0.5 m, then sampled on a lattice
    of two step counts along their two longest edges (thin cylinder facets get few points)
    plus their third edge, at <= resolution / 2.
    """
    from scipy import ndimage

    w, h = wh
    win = int(np.ceil(2 * _SUBDIVIDE_M / res)) + 1
    fmin = ndimage.minimum_filter(floor, size=win, mode="nearest")
    fmax = ndimage.maximum_filter(floor, size=win, mode="nearest")

    def cull(tris, lo_f, hi_f):
        z = tris[:, :, 2]
        return tris[(z.max(axis=1) >= lo_f + lo) & (z.min(axis=1) <= hi_f + hi)]

    def footprint_range(tris):
        c = tris[:, :, :2].mean(axis=1)
        j = np.clip(np.floor((c[:, 0] - origin[0]) / res).astype(np.int64), 0, w - 1)
        i = np.clip(np.floor((c[:, 1] - origin[1]) / res).astype(np.int64), 0, h - 1)
        return fmin[i, j], fmax[i, j]

    tris = cull(solid, float(np.min(floor)), float(np.max(floor)))
    tris = _subdivide(tris, _SUBDIVIDE_M)
    if not len(tris):
        return
    tris = cull(tris, *footprint_range(tris))
    if not len(tris):
        return
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-15)
    # Rotate each triangle (orientation kept) so v1 - v0 and v2 - v0 are its two longest edges.
    e = np.stack([np.linalg.norm(tris[:, (k + 2) % 3] - tris[:, (k + 1) % 3], axis=1) for k in range(3)], axis=1)
    tris = _rotate_vertices(tris, np.argmin(e, axis=1))  # v0 = the vertex opposite the shortest edge
    spacing = 0.5 * res
    ku = np.maximum(1, np.ceil(np.linalg.norm(tris[:, 1] - tris[:, 0], axis=1) / spacing)).astype(np.int64)
    kv = np.maximum(1, np.ceil(np.linalg.norm(tris[:, 2] - tris[:, 0], axis=1) / spacing)).astype(np.int64)
    kw = np.maximum(1, np.ceil(np.linalg.norm(tris[:, 2] - tris[:, 1], axis=1) / spacing)).astype(np.int64)
    key = (ku * 4096 + kv) * 4096 + kw
    order = np.argsort(key, kind="stable")
    ks = key[order]
    starts = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
    ends = np.r_[starts[1:], len(ks)]
    for a, b in zip(starts, ends):
        sel = order[a:b]
        W = _lattice2(int(ku[sel[0]]), int(kv[sel[0]]), int(kw[sel[0]]))
        step = max(1, _SAMPLE_BUDGET // len(W))
        for c in range(0, len(sel), step):
            part = sel[c:c + step]
            pts = np.matmul(W, tris[part]) - _SURFACE_EPS_M * n[part][:, None, :]
            pts = pts.reshape(-1, 3)
            j = np.floor((pts[:, 0] - origin[0]) / res).astype(np.int64)
            i = np.floor((pts[:, 1] - origin[1]) / res).astype(np.int64)
            ok = (i >= 0) & (i < h) & (j >= 0) & (j < w)
            i, j, zz = i[ok], j[ok], pts[ok, 2]
            f = floor[i, j]
            inband = (zz >= f + lo) & (zz <= f + hi)
            occ[i[inband] * w + j[inband]] = True


_LATTICES: dict = {}


def _lattice2(ku: int, kv: int, kw: int) -> np.ndarray:
    """(M, 3) barycentric weights: the (a/ku, b/kv) lattice inside the triangle plus kw steps on edge v1-v2."""
    key = (ku, kv, kw)
    if key not in _LATTICES:
        a, b = np.meshgrid(np.arange(ku + 1) / ku, np.arange(kv + 1) / kv, indexing="ij")
        keep = a + b <= 1 + 1e-12
        a, b = a[keep], b[keep]
        t = np.arange(kw + 1) / kw
        a = np.concatenate([a, 1 - t])
        b = np.concatenate([b, t])
        W = np.stack([np.clip(1 - a - b, 0, 1), a, b], axis=1)
        # Pull samples a hair towards the centroid: an edge on a cell boundary (a box corner)
        # then counts for the solid's side, like the faces pushed behind their normals.
        _LATTICES[key] = W * (1.0 - _EDGE_SHRINK) + _EDGE_SHRINK / 3.0
    return _LATTICES[key]


def _mark_insides(occ, world: AssembledWorld, origin, res, wh, floor, lo):
    """Mark cells whose centre, at the band's bottom, lies inside a closed static primitive.

    Analytic per geom (box, cylinder, sphere, capsule, ellipsoid), so touching solids and
    their coincident faces do not matter. Meshes and height fields are surfaces: their
    outline comes from :func:`_mark_surfaces`, and what they enclose is left to the
    reachability rule.
    """
    import mujoco


    G = mujoco.mjtGeom
    w, h = wh
    m, d = world.model, world.data
    cls = world.geom_classes()
    for g in static_geom_ids(m):
        if cls[g] != "static":
            continue
        t = int(m.geom_type[g])
        if t not in (G.mjGEOM_BOX, G.mjGEOM_CYLINDER, G.mjGEOM_SPHERE, G.mjGEOM_CAPSULE, G.mjGEOM_ELLIPSOID):
            continue
        c, R, sz = d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3), m.geom_size[g]
        r = float(m.geom_rbound[g])
        j0, i0 = np.floor((c[:2] - r - origin) / res).astype(int)
        j1, i1 = np.floor((c[:2] + r - origin) / res).astype(int) + 1
        j0, i0, j1, i1 = max(j0, 0), max(i0, 0), min(j1, w), min(i1, h)
        if j0 >= j1 or i0 >= i1:
            continue
        jj, ii = np.meshgrid(np.arange(j0, j1), np.arange(i0, i1))
        p = np.column_stack([origin[0] + (jj.ravel() + 0.5) * res, origin[1] + (ii.ravel() + 0.5) * res,
                             floor[ii.ravel(), jj.ravel()] + lo])
        q = (p - c) @ R  # local frame
        if t == G.mjGEOM_BOX:
            inside = np.all(np.abs(q) <= sz, axis=1)
        elif t == G.mjGEOM_CYLINDER:
            inside = (q[:, 0] ** 2 + q[:, 1] ** 2 <= sz[0] ** 2) & (np.abs(q[:, 2]) <= sz[1])
        elif t == G.mjGEOM_SPHERE:
            inside = np.einsum("ij,ij->i", q, q) <= sz[0] ** 2
        elif t == G.mjGEOM_CAPSULE:
            zc = np.clip(q[:, 2], -sz[1], sz[1])
            inside = q[:, 0] ** 2 + q[:, 1] ** 2 + (q[:, 2] - zc) ** 2 <= sz[0] ** 2
        else:
            inside = np.sum((q / sz) ** 2, axis=1) <= 1.0
        occ[ii.ravel()[inside] * w + jj.ravel()[inside]] = True


def _connected_to(free: np.ndarray, xy, origin, res, name) -> np.ndarray:
    from scipy import ndimage

    labels, _ = ndimage.label(free)  # 4-connectivity
    j = int(np.floor((xy[0] - origin[0]) / res))
    i = int(np.floor((xy[1] - origin[1]) / res))
    h, w = free.shape
    if not (0 <= i < h and 0 <= j < w):
        raise WorldError(f"world {name!r}: reachable_from ({xy[0]:.2f}, {xy[1]:.2f}) is outside the truth grid")
    lab = labels[i, j]
    if lab == 0:  # the start cell itself may touch an obstacle cell; take the nearest free component
        near = labels[max(0, i - 10):i + 11, max(0, j - 10):j + 11]
        vals = near[near > 0]
        if not len(vals):
            raise WorldError(f"world {name!r}: no free floor near ({xy[0]:.2f}, {xy[1]:.2f}) in the truth grid")
        lab = np.bincount(vals).argmax()
    return labels == lab


# ------------------------------------------------------------------ objects

def object_boxes(world: AssembledWorld, classes=("static", "ground")) -> dict[str, dict]:
    """Per object (of the given classes): class, AABB, oriented footprint (length >= width) and height.

    Sizes come from the geometry's triangulation (cylinders as 96-gons), world frame, metres.
    """
    from scipy.spatial import ConvexHull, QhullError

    geo = _geometry(world)
    obj = world.geom_object[geo.geom]
    out = {}
    order = np.argsort(obj, kind="stable")
    obj_sorted = obj[order]
    starts = np.flatnonzero(np.r_[True, obj_sorted[1:] != obj_sorted[:-1]])
    ends = np.r_[starts[1:], len(obj_sorted)]
    for a, b in zip(starts, ends):
        info = world.objects[int(obj_sorted[a])]
        if info["class"] not in classes:
            continue
        v = geo.tris[order[a:b]].reshape(-1, 3)
        lo, hi = v.min(axis=0), v.max(axis=0)
        xy = np.unique(np.round(v[:, :2], 9), axis=0)
        length, width, yaw, center_xy = hi[0] - lo[0], hi[1] - lo[1], 0.0, 0.5 * (lo[:2] + hi[:2])
        try:
            hull = xy[ConvexHull(xy).vertices] if len(xy) >= 3 else xy
            length, width, yaw, center_xy = _min_area_rect(hull)
        except QhullError:  # degenerate (flat in xy): keep the AABB
            pass
        out[info["name"]] = {
            "class": info["class"],
            "aabb_min": [float(x) for x in lo], "aabb_max": [float(x) for x in hi],
            "center": [float(center_xy[0]), float(center_xy[1]), float(0.5 * (lo[2] + hi[2]))],
            "footprint_m": [float(length), float(width)], "yaw_rad": float(yaw), "height_m": float(hi[2] - lo[2]),
        }
    return dict(sorted(out.items()))


def _min_area_rect(hull: np.ndarray):
    """(length, width, yaw, centre) of the minimum-area rectangle around a convex polygon (rotating calipers)."""
    if len(hull) < 3:
        d = hull[-1] - hull[0]
        return float(np.linalg.norm(d)), 0.0, float(np.arctan2(d[1], d[0])), hull.mean(axis=0)
    e = np.roll(hull, -1, axis=0) - hull
    ang = np.unique(np.mod(np.arctan2(e[:, 1], e[:, 0]), np.pi / 2))
    c, s = np.cos(ang), np.sin(ang)
    u = hull @ np.stack([c, s])  # (P, A) along each angle
    v = hull @ np.stack([-s, c])
    ext_u, ext_v = u.max(axis=0) - u.min(axis=0), v.max(axis=0) - v.min(axis=0)
    k = int(np.argmin(ext_u * ext_v))
    cu, cv = 0.5 * (u[:, k].max() + u[:, k].min()), 0.5 * (v[:, k].max() + v[:, k].min())
    center = np.array([cu * c[k] - cv * s[k], cu * s[k] + cv * c[k]])
    length, width, yaw = ext_u[k], ext_v[k], ang[k]
    if width > length:
        length, width, yaw = width, length, yaw + np.pi / 2
    yaw = (yaw + np.pi / 2) % np.pi - np.pi / 2
    return float(length), float(width), float(yaw), center


# ------------------------------------------------------------------ files and stats

def write_truth(world_name: str, out: str | Path, *, seed: int = 0, resolution_m: float = DEFAULT_RESOLUTION_M,
                band_m: tuple[float, float] = DEFAULT_BAND_M, sequence: str | Path | None = None,
                loop_radius_m: float = 3.0, loop_min_gap_s: float = 30.0) -> dict:
    """Write ``truth_grid.yaml/.pgm``, ``objects.yaml`` (and ``loop_pairs.csv`` for a sequence) into ``out``.

    Each file is written atomically. Returns a summary dict.
    """
    import yaml

    from legosm.io.atomic import atomic_write_text
    from legosm.io.mapserver import write_map_server

    desc = load_world(world_name, seed=seed)
    world = compile_static(desc)
    # Compute everything first, then write: a failure leaves no partial set of files.
    grid = truth_grid(world, resolution_m, band_m)
    boxes = _rounded(object_boxes(world))
    pairs = None
    if sequence is not None:
        from legosm.io.sequence import SequenceReader

        gt = SequenceReader(sequence).ground_truth
        if gt is None:
            raise WorldError(f"{sequence}: the sequence has no ground_truth.tum; loop pairs need true poses")
        pairs = true_loop_pairs(gt.stamps, gt.positions_xyz, loop_radius_m, loop_min_gap_s)
    meta = {"world": desc.name, "seed": int(seed), "band_m": [float(band_m[0]), float(band_m[1])],
            "resolution_m": float(resolution_m), "objects": boxes}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_map_server(grid, out / "truth_grid.yaml")
    atomic_write_text(out / "objects.yaml", yaml.safe_dump(meta, sort_keys=False, default_flow_style=None, width=120))
    summary = {"world": desc.name, "grid_shape": list(grid.shape), **grid.counts(), "objects": len(boxes)}
    if pairs is not None:
        atomic_write_text(out / "loop_pairs.csv", pairs.to_csv())
        summary["loop_pairs"] = len(pairs)
        summary["loop_query_scans"] = int(len(pairs.query_scans))
    return summary


def _rounded(x, nd: int = 5):
    if isinstance(x, dict):
        return {k: _rounded(v, nd) for k, v in x.items()}
    if isinstance(x, list):
        return [_rounded(v, nd) for v in x]
    if isinstance(x, float):
        return round(x, nd)
    return x


def world_stats(world_name: str, seed: int = 0) -> dict:
    """Size (AABB of the non-ground static geometry), geom count, triangle count, object counts by class."""

    desc = load_world(world_name, seed=seed)
    world = compile_static(desc)
    geo = _geometry(world)
    ref = geo.tris[~geo.ground] if (~geo.ground).any() else geo.tris
    v = ref.reshape(-1, 3)
    classes = [o["class"] for o in world.objects.values()]
    return {"name": desc.name, "size_m": [float(x) for x in v.max(axis=0) - v.min(axis=0)],
            "geoms": int(world.model.ngeom), "faces": int(len(geo.tris)),
            "objects": {c: classes.count(c) for c in ("static", "ground")},
            "routes": {k: float(np.sum(np.linalg.norm(np.diff(np.asarray(r), axis=0), axis=1)))
                       for k, r in desc.routes.items()}}
