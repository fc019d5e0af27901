"""Raycast emulator of a spinning multi-beam LiDAR (VLP-16 and friends) in a MuJoCo world.

The sweep rolls: column k fires ``k / (columns * rate)`` s after the scan stamp, from the
sensor pose at that instant (interpolated linearly between the 2 ms physics steps; within
a step that is slerp to < 1e-6 rad), and sees pedestrians where they are at that instant (the columns fired during
a physics step see them as they were after that step). Each return is expressed in the lidar frame *at its own firing time*,
so a moving sensor produces a distorted scan exactly as a real one does. With
``distortion=False`` every column is cast from the pose at the stamp (a snapshot).

Geometry:
- static world geoms (groups 0-2, welded to the world): Embree on a triangle mesh of the
  static world (``backend="embree"``), or MuJoCo ``mj_multiRay`` (``backend="mujoco"``);
- dynamic geoms (group 4: pedestrians' spheres, ellipsoids and capsules): exact analytic
  ray-primitive intersection on the columns whose azimuth spans a geom's bounding sphere;
- the robot (group 3) never returns.

Measurement model: range noise zero-mean Gaussian (sigma) truncated to +-clip by
resampling; returns below min range or beyond max range are dropped, as are returns whose
incidence angle exceeds ``grazing_dropout_deg`` and a random share ``dropout_prob``.
Intensity = reflectivity x cos(incidence), in 0..1. Points are ``range * beam_direction``
in the lidar frame (REP-103, metres); ``time`` is the column's firing time since the stamp.
"""
from __future__ import annotations

from dataclasses import dataclass
from time import perf_counter as _perf
from typing import Literal

import mujoco
import numpy as np
from pydantic import Field, model_validator

from legosm.errors import WorldError
from legosm.sensors import SensorSpec
from legosm.strict_yaml import Bool, Float, StrictModel, cross_error
from legosm.types import SCAN_DTYPE
from sim.physics.groups import DYNAMIC_GROUP, GROUND_GROUP, ROBOT_GROUP, STATIC_GROUPS
from sim.sensor import kernels as _k

__all__ = ["LidarConfig", "Lidar", "SweepResult", "static_world_triangles",
           "STATIC_GROUPS", "GROUND_GROUP", "ROBOT_GROUP", "DYNAMIC_GROUP", "embree_scene"]

_STATIC_MASK = np.array([1, 1, 1, 0, 0, 0], dtype=np.uint8)


class LidarImperfections(StrictModel):
    """The measurement model of the simulated LiDAR (one definition, also the scenario's ``lidar`` section's):
    Gaussian range noise truncated at ``noise_clip_m`` (m), grazing-angle and random drop-out, rolling-sweep
    motion distortion, the ray-cast backend."""

    noise_sigma_m: Float = Field(0.01, ge=0)
    noise_clip_m: Float = Field(0.02, ge=0)
    """Truncation of the Gaussian range noise."""
    grazing_dropout_deg: Float = Field(88.0, gt=0, le=90)
    """Returns with an incidence angle above this are dropped."""
    dropout_prob: Float = Field(0.0, ge=0, le=1)
    """Extra random drop-out probability per return."""
    distortion: Bool = True
    """Rolling-sweep motion distortion on (real per-point times) or off."""
    backend: Literal["embree", "mujoco"] = "embree"

    @model_validator(mode="after")
    def _check_noise(self):
        if self.noise_sigma_m > 0 and self.noise_clip_m == 0:
            raise cross_error("noise_clip_m", "must be > 0 when noise_sigma_m > 0")
        return self


class LidarConfig(LidarImperfections):
    """Sensor geometry plus the measurement model; lengths in metres, angles in degrees."""

    sensor: SensorSpec


@dataclass
class SweepResult:
    """One sweep: the Scan, int32 object label per point, and the true sensor poses.

    ``T_world_lidar`` is the pose at the stamp; ``column_pos`` (C, 3) and ``column_rot``
    (C, 3, 3) are the true sensor position and orientation at each column's firing time
    (world frame), the column of a point being ``round(time * columns * rate)``.
    """

    scan: np.ndarray
    labels: np.ndarray
    stamp: float
    T_world_lidar: np.ndarray
    geom_ids: np.ndarray  # int32 MuJoCo geom id per point (for truth bookkeeping)
    column_pos: np.ndarray
    column_rot: np.ndarray


# ----------------------------------------------------------------- static scene

def _geom_triangles(model: mujoco.MjModel, g: int) -> np.ndarray:
    """(T, 3, 3) triangles of geom ``g`` in its local frame."""
    import trimesh

    gtype = int(model.geom_type[g])
    size = model.geom_size[g]
    G = mujoco.mjtGeom
    if gtype == G.mjGEOM_BOX:
        mesh = trimesh.creation.box(extents=2.0 * size)
    elif gtype == G.mjGEOM_PLANE:
        sx = size[0] if size[0] > 0 else 1000.0
        sy = size[1] if size[1] > 0 else 1000.0
        v = np.array([[-sx, -sy, 0], [sx, -sy, 0], [sx, sy, 0], [-sx, sy, 0]], dtype=np.float64)
        return v[np.array([[0, 1, 2], [0, 2, 3]])]
    elif gtype == G.mjGEOM_SPHERE:
        mesh = trimesh.creation.icosphere(subdivisions=4, radius=size[0])
    elif gtype == G.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
        mesh.apply_scale(size[:3])
    elif gtype == G.mjGEOM_CYLINDER:
        mesh = trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=96)
    elif gtype == G.mjGEOM_CAPSULE:
        mesh = trimesh.creation.capsule(height=2.0 * size[1], radius=size[0], count=[48, 48])
    elif gtype == G.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        va, vn = model.mesh_vertadr[m], model.mesh_vertnum[m]
        fa, fn = model.mesh_faceadr[m], model.mesh_facenum[m]
        verts = model.mesh_vert[va:va + vn].astype(np.float64)
        faces = model.mesh_face[fa:fa + fn]
        return verts[faces]
    elif gtype == G.mjGEOM_HFIELD:
        h = int(model.geom_dataid[g])
        nrow, ncol = int(model.hfield_nrow[h]), int(model.hfield_ncol[h])
        sx, sy, sz, _ = model.hfield_size[h]
        adr = model.hfield_adr[h]
        z = model.hfield_data[adr:adr + nrow * ncol].reshape(nrow, ncol) * sz
        xs = np.linspace(-sx, sx, ncol)
        ys = np.linspace(-sy, sy, nrow)
        X, Y = np.meshgrid(xs, ys)
        verts = np.stack([X, Y, z], axis=-1).reshape(-1, 3)
        idx = np.arange(nrow * ncol).reshape(nrow, ncol)
        a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
        faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
        return verts[faces]
    else:
        raise WorldError(f"geom {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)!r}: "
                         f"type {gtype} is not supported by the embree ray backend")
    return mesh.vertices[mesh.faces]


def static_geom_ids(model: mujoco.MjModel) -> np.ndarray:
    """Ids of the geoms the LiDAR sees as static world: groups 0-2, welded to the world body."""
    welded = model.body_weldid[model.geom_bodyid] == 0
    in_group = np.isin(model.geom_group, STATIC_GROUPS)
    return np.flatnonzero(welded & in_group)


def static_world_triangles(model: mujoco.MjModel, data: mujoco.MjData):
    """(T, 3, 3) float64 world-frame triangles of all static geoms and (T,) int32 geom ids."""
    tris, owners = [], []
    for g in static_geom_ids(model):
        local = _geom_triangles(model, int(g))
        R = data.geom_xmat[g].reshape(3, 3)
        world = local @ R.T + data.geom_xpos[g]
        tris.append(world)
        owners.append(np.full(len(world), g, dtype=np.int32))
    if not tris:
        raise WorldError("the world has no static geometry for the LiDAR to see")
    return np.concatenate(tris), np.concatenate(owners)


_POOL = None


def _thread_pool():
    global _POOL
    if _POOL is None:
        from concurrent.futures import ThreadPoolExecutor

        _POOL = ThreadPoolExecutor(max_workers=2, thread_name_prefix="embree")
    return _POOL


def embree_scene(tris: np.ndarray):
    """(scene, offset): an Embree scene of world triangles (T, 3, 3), shifted by ``offset``.

    The shift to the triangles' mean keeps float32 at sub-0.1 mm precision in big worlds; ray
    origins must be given relative to ``offset``.
    """
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    offset = tris.reshape(-1, 3).mean(axis=0)
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, (tris - offset).astype(np.float32))
    return scene, offset


class _EmbreeStatic:
    """Embree scene of the static world; per-ray origins and directions in one call."""

    def __init__(self, model, data):
        tris, self.tri_geom = static_world_triangles(model, data)
        nrm = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        self.tri_normal = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-15)
        self.scene, self.offset = embree_scene(tris)

    def submit(self, o32, d32, split: bool):
        """Start casting float32 rays (origins relative to ``offset``) on worker threads.

        embreex releases the GIL while tracing: ``split=True`` traces two halves on two
        threads, ``split=False`` one (when the caller is itself a worker beside the physics).
        Returns futures for :meth:`collect`.
        """
        pool = _thread_pool()
        cuts = (0, len(d32) // 2, len(d32)) if split else (0, len(d32))
        return [pool.submit(self.scene.run, o32[a:b], d32[a:b], None, "INTERSECT", 1)
                for a, b in zip(cuts[:-1], cuts[1:])]

    def collect(self, futures, max_range):
        """Distances (-1 = miss), geom ids and unit normals of a :meth:`submit`-ted cast."""
        res = [f.result() for f in futures]
        prim = res[0]["primID"] if len(res) == 1 else np.concatenate([r["primID"] for r in res])
        tfar = res[0]["tfar"] if len(res) == 1 else np.concatenate([r["tfar"] for r in res])
        return _k.lookup_hits(tfar, prim, self.tri_geom, self.tri_normal, max_range)


# ------------------------------------------------------------ analytic primitives

_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
_ELLIPSOID = int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)
_CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
DYNAMIC_GEOM_TYPES = (_SPHERE, _ELLIPSOID, _CAPSULE, int(mujoco.mjtGeom.mjGEOM_BOX))
assert (_k.SPHERE, _k.ELLIPSOID, _k.CAPSULE, _k.BOX) == DYNAMIC_GEOM_TYPES


def _angle_dist(a, b):
    """|a - b| wrapped to [0, pi] (radians)."""
    return np.abs(np.mod(a - b + np.pi, 2.0 * np.pi) - np.pi)


def ray_primitive_distance(origins, dirs, types, sizes, centers, mats) -> np.ndarray:
    """Distance along each unit ray to its paired MuJoCo primitive (sphere, ellipsoid, capsule, box); inf on a miss.

    All arrays are per ray-geom pair: origins/dirs (N, 3) world, types (N,), sizes (N, 3)
    as MuJoCo's geom_size, centers (N, 3), mats (N, 3, 3) geom-to-world rotations.
    Rays start outside the primitives (people keep out of the robot).
    """
    f = np.float64
    return _k.primitive_distances(np.asarray(origins, f), np.asarray(dirs, f), np.asarray(types, np.int64),
                                  np.asarray(sizes, f), np.asarray(centers, f), np.asarray(mats, f))


@dataclass
class _SweepRecord:
    """What a sweep recorded: stamp, sensor poses and dynamic-geom poses after every physics step."""

    stamp: float
    times: list
    pos: list
    rot: list
    dyn_pos: list
    dyn_mat: list
    dyn_mask: np.ndarray | None = None


class PendingSweep:
    """A closed sweep whose casting may still be running; see :meth:`Lidar.launch`."""

    def __init__(self, future):
        self._future = future
        self._result: SweepResult | None = None
        self.wait_s = 0.0

    def result(self) -> SweepResult:
        """The sweep's scan (waits for the worker if needed)."""
        if self._result is None:
            t0 = _perf()
            self._result = self._future.result()
            self.wait_s = _perf() - t0
        return self._result


class Lidar:
    """Rolling-sweep LiDAR mounted at a MuJoCo site.

    Protocol per sweep: ``begin(time)`` at the stamp, then ``sample(time)`` after every
    physics step (kinematics current), then ``finish()`` -> :class:`SweepResult` once the
    sweep period has elapsed (or ``launch()`` to process it on a worker thread). ``sample``
    only records the sensor pose and the dynamic geoms' poses; processing casts every
    column from its own interpolated pose, and casts the columns fired during physics step j
    against the dynamic geoms as they were after step j. ``geom_object`` maps geom id ->
    object id (-1 = none), ``geom_reflectivity`` geom id -> reflectivity 0..1.
    """

    def __init__(self, model, data, config: LidarConfig, site_name: str, rng: np.random.Generator,
                 geom_object: np.ndarray, geom_reflectivity: np.ndarray):
        self.m, self.d, self.cfg, self.rng = model, data, config, rng
        self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site_name)
        if self.site < 0:
            raise WorldError(f"LiDAR site {site_name!r} not found in the model")
        s = config.sensor
        self.sensor = s
        self.col_t = s.column_times()  # (C,)
        self.dirs_local = s.beam_directions()  # (C, R, 3)
        self._dirs_local_flat = np.ascontiguousarray(self.dirs_local.reshape(-1, 3))
        self._ring_el = np.deg2rad(np.asarray(s.elevations_deg))
        self.n_cols, self.n_rings = s.columns, s.rings
        self.col_az = s.column_azimuths()
        self.geom_object = np.asarray(geom_object, dtype=np.int32)
        self.geom_refl = np.asarray(geom_reflectivity, dtype=np.float64)
        self.cos_grazing = float(np.cos(np.deg2rad(config.grazing_dropout_deg)))
        self._embree = _EmbreeStatic(model, data) if config.backend == "embree" else None
        if self._embree is None:
            # The mujoco backend casts on its own MjData: static geoms never move, and casting
            # may then run on the worker thread while the physics steps ``data``.
            self._ray_data = mujoco.MjData(model)
            mujoco.mj_kinematics(model, self._ray_data)
        self.dyn_geoms = np.flatnonzero(model.geom_group == DYNAMIC_GROUP)
        bad = [g for g in self.dyn_geoms if int(model.geom_type[g]) not in DYNAMIC_GEOM_TYPES]
        if bad:
            raise WorldError(f"dynamic geom {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, bad[0])!r}: only "
                             "spheres, ellipsoids, capsules and boxes can move (group 4)")
        self._dyn_type = model.geom_type[self.dyn_geoms].copy()
        self._dyn_size = model.geom_size[self.dyn_geoms].copy()
        self._dyn_rbound = model.geom_rbound[self.dyn_geoms].copy()
        self._all_rays = np.ones(self.n_cols * self.n_rings, dtype=np.bool_)
        self._worker = None
        self._rec: _SweepRecord | None = None
        self.record_cost_s = 0.0  # main-thread time of the last sweep's begin/sample calls
        self.sweep_cost_s = 0.0  # processing time of the last processed sweep

    @property
    def period(self) -> float:
        """Sweep period, seconds."""
        return self.sensor.period_s

    # -- recording (main thread, between physics steps)
    def begin(self, time: float):
        """Start a sweep at ``time`` (the stamp); kinematics must be current."""
        t0 = _perf()
        self._rec = _SweepRecord(float(time), [], [], [], [], [])
        self._record(time)
        self._rec.dyn_mask = self._dynamic_mask(self._rec)
        self.record_cost_s = _perf() - t0

    def sample(self, time: float):
        """Record the sensor pose (and the dynamic geoms' poses) after a physics step."""
        if self.cfg.distortion:
            t0 = _perf()
            self._record(time)
            self.record_cost_s += _perf() - t0

    def _record(self, time: float):
        r, d = self._rec, self.d
        r.times.append(float(time))
        r.pos.append(d.site_xpos[self.site].copy())
        r.rot.append(d.site_xmat[self.site].reshape(3, 3).copy())
        if len(self.dyn_geoms):
            r.dyn_pos.append(d.geom_xpos[self.dyn_geoms].copy())
            r.dyn_mat.append(d.geom_xmat[self.dyn_geoms].copy())

    def _dynamic_mask(self, rec: _SweepRecord) -> np.ndarray:
        """(columns,) bool: azimuths that may see a dynamic geom's bounding sphere during this sweep.

        Computed once at the stamp, with margins for a sweep's motion: people move < 0.3 m,
        the sensor < 0.15 m and < 0.12 rad in 0.1 s (1.2 rad/s yaw rate at most).
        """
        mask = np.zeros(self.n_cols, dtype=bool)
        if len(self.dyn_geoms) == 0:
            return mask
        rel = (rec.dyn_pos[0] - rec.pos[0]) @ rec.rot[0]  # lidar frame at the stamp
        radii = self._dyn_rbound + 0.3 * self.period / 0.1
        dist_xy = np.hypot(rel[:, 0], rel[:, 1])
        reach = dist_xy - radii < self.sensor.max_range_m
        if not np.any(reach):
            return mask
        az_c = np.arctan2(rel[reach, 1], rel[reach, 0])
        inside = dist_xy[reach] <= radii[reach]
        half = np.where(inside, np.pi, np.arcsin(np.clip(radii[reach] / np.maximum(dist_xy[reach], 1e-9), 0, 1)))
        half = half + 0.12 * self.period / 0.1
        return np.any(_angle_dist(self.col_az[:, None], az_c[None, :]) <= half[None, :], axis=1)

    # -- processing (inline, or on the single FIFO worker)
    def finish(self) -> SweepResult:
        """Close the sweep and process it now (cast, merge, noise, drop-outs) -> :class:`SweepResult`."""
        rec, self._rec = self._rec, None
        return self._process(rec, split=True)

    def launch(self) -> PendingSweep:
        """Close the sweep and process it on a worker thread while the caller steps on.

        Sweeps are processed one at a time in launch order on a single worker, so the random
        numbers are drawn in the same order as with :meth:`finish` and the scans are identical.
        Do not mix ``finish`` and ``launch`` while launched sweeps are pending.
        """
        from concurrent.futures import ThreadPoolExecutor

        if self._worker is None:
            self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="lidar")
        rec, self._rec = self._rec, None
        return PendingSweep(future=self._worker.submit(self._process, rec, False))

    def _process(self, rec: _SweepRecord, split: bool) -> SweepResult:
        t0 = _perf()
        s = self.sensor
        n = self.n_cols * self.n_rings
        times, P, R = np.asarray(rec.times), np.asarray(rec.pos), np.asarray(rec.rot)  # one sample without distortion
        offset = self._embree.offset if self._embree is not None else np.zeros(3)
        pos, rot, dirs, org32, dir32, win = _k.column_rays(times, P, R, rec.stamp, self.col_t, self.dirs_local,
                                                          offset)
        if self._embree is not None:
            futures = self._embree.submit(org32, dir32, split=split)
            dist, gid, nrm = self._embree.collect(futures, s.max_range_m + 1.0)
        else:
            dist, gid, nrm = self._cast_mujoco_static(rec, pos, dirs, win)
        if len(self.dyn_geoms):
            cand = np.flatnonzero(rec.dyn_mask)
            if len(cand):
                _k.cast_dynamic(cand, win, pos, rot, dirs, self._ring_el, self.col_az, s.column_step_rad,
                                s.max_range_m, np.asarray(rec.dyn_pos), np.asarray(rec.dyn_mat), self._dyn_type,
                                self._dyn_size, self._dyn_rbound, self.dyn_geoms.astype(np.int32), dist, gid, nrm)
        keep = (self.rng.random(n) >= self.cfg.dropout_prob) if self.cfg.dropout_prob > 0 else self._all_rays
        idx, cos_inc = _k.select_returns(dist, gid, nrm, dirs, s.min_range_m, s.max_range_m, self.cos_grazing, keep)
        noise = self._truncated_noise(len(idx))
        x, y, z, inten, ring, tt, g = _k.pack_points(idx, dist, noise, cos_inc, gid, self._dirs_local_flat,
                                                     self.geom_refl, self.col_t, self.n_rings)
        scan = np.empty(len(idx), dtype=SCAN_DTYPE)
        scan["x"], scan["y"], scan["z"], scan["intensity"], scan["ring"], scan["time"] = x, y, z, inten, ring, tt
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = rec.rot[0], rec.pos[0]
        self.sweep_cost_s = _perf() - t0
        return SweepResult(scan=scan, labels=self.geom_object[g], stamp=rec.stamp, T_world_lidar=T,
                           geom_ids=g, column_pos=pos, column_rot=rot)

    def _cast_mujoco_static(self, rec: _SweepRecord, pos, dirs, win):
        """Static world by mj_multiRay, one call per physics window from the window's origin.

        The range is corrected to each column's own origin o_c: a ray of the same direction
        from o_c meets the same local plane at r + n.(o_w - o_c) / (n.d).
        """
        n = len(dirs)
        dist = np.full(n, -1.0)
        gid = np.full(n, -1, dtype=np.int32)
        nrm = np.zeros((n, 3))
        P = np.asarray(rec.pos)
        for w in np.unique(win):
            cols = np.flatnonzero(win == w)
            rays = (cols[:, None] * self.n_rings + np.arange(self.n_rings)).ravel()
            vec = np.ascontiguousarray(dirs[rays])
            k = len(rays)
            d_w = np.empty(k)
            g_w = np.empty(k, dtype=np.int32)
            n_w = np.empty((k, 3))
            mujoco.mj_multiRay(self.m, self._ray_data, P[w], vec.ravel(), _STATIC_MASK, 1, -1, g_w, d_w, n_w.ravel(),
                               k, self.sensor.max_range_m + 1.0)
            o_c = np.repeat(pos[cols], self.n_rings, axis=0)
            ndotd = np.einsum("ij,ij->i", n_w, vec)
            ok = (g_w >= 0) & (np.abs(ndotd) > 1e-9)
            corr = np.zeros(k)
            corr[ok] = np.einsum("ij,ij->i", n_w[ok], P[w] - o_c[ok]) / ndotd[ok]
            dist[rays] = np.where(ok, d_w + corr, -1.0)
            gid[rays] = np.where(ok, g_w, -1)
            nrm[rays] = n_w
        return dist, gid, nrm

    def _truncated_noise(self, n: int) -> np.ndarray:
        """n range errors: N(0, sigma) truncated to +-clip by resampling (float32, metres)."""
        sigma, clip = self.cfg.noise_sigma_m, self.cfg.noise_clip_m
        if sigma == 0:
            return np.zeros(n, dtype=np.float32)
        x = self.rng.standard_normal(n, dtype=np.float32) * np.float32(sigma)
        bad = np.flatnonzero(np.abs(x) > clip)
        while len(bad):
            x[bad] = self.rng.standard_normal(len(bad), dtype=np.float32) * np.float32(sigma)
            bad = bad[np.abs(x[bad]) > clip]
        return x
