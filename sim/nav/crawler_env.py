"""``legosm/CrawlerNav-v0``: the task of ``legosm/GridNav-v0`` driven by the MuJoCo crawler.

World frame (REP-103), metres, seconds, radians. One env step = one (v, omega) set-point held for
``DT_S`` = 0.1 s of physics (the crawler's skid-steer velocity actuators, :meth:`sim.physics.robot.Crawler.set_twist`),
in the world the built grid was made in (a bench run's world and seed; static: no pedestrians).

* **Start and goal** come from an inner :class:`~sim.nav.env.GridNavEnv` on the run's built / truth grids, so
  ``CrawlerNavEnv.reset(seed=s)`` draws the same episodes as ``GridNavEnv.reset(seed=s)`` on those grids. The
  crawler is put there (level, 5 mm above the ground under its footprint) and settles for ``settle_s``.
* **Observation**: the keys of ``GridNav-v0`` (``patch``, ``goal``, ``velocity``, ``waypoint``: the built grid and the
  goal at the crawler's true pose; ``velocity`` is the set-point of the last step) except ``scan``, which here comes
  from the simulated 16-beam LiDAR: every ring is cast at the ``scan_beams`` azimuths (Embree, the static world),
  returns are moved to the base frame, those ``scan_band_m`` above the ground-contact plane kept (the truth grid's
  band) and the nearest horizontal range per azimuth taken (what ``pointcloud_to_laserscan`` does), with the
  sensor's truncated Gaussian range noise; ``scan_max_range_m`` where nothing returns.
* **Collisions** are MuJoCo contacts between a crawler geom and a geom of a non-ground world object, checked
  after every physics step; the episode ends on one. **Success**: the base within ``goal_tolerance_m`` of the
  goal, no contact. **Reward**: as ``GridNav-v0`` (geodesic progress on the built grid, time penalty, goal
  reward, collision penalty).
* **Physics step** ``physics_timestep_s`` (default 10 ms; the bench drives at 2 ms): the crawler's contacts
  (18 ellipsoid road wheels) and its 16 wheel couplings cost ~0.15 ms per MuJoCo step on one core here, so
  10 ms is what makes the env run at 500+ steps/s; ``benchmarks/bench_crawler_nav.py`` measures the speed and
  how far the same set-points take the crawler from its 2 ms path (10 ms: 0.15 m and 4 deg after 7.5 m of
  arcs and turns on the spot; 5 ms: 0.03 m, 0.9 deg at 350 steps/s).

Construct with ``run=`` (a bench run folder: ``grid.yaml``, ``truth_grid.yaml``, ``metrics.json`` naming the world
and seed) or with ``world=``, ``world_seed=``, ``map_yaml=`` and ``truth_yaml=``. Other keyword arguments go to
the inner ``GridNavEnv`` (``observation``, ``goal_tolerance_m``, rewards, goal distances, ...).
"""
from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np

from legosm.errors import ConfigError, FormatError, WorldError
from legosm.sensors import sensor_preset
from sim.nav.env import DT_S, GridNavEnv
from sim.nav.map_set import run_grids
from sim.physics.assembly import assemble_world
from sim.physics.robot import Crawler, CrawlerParams, ground_under_footprint
from sim.physics.world import load_world
from sim.sensor.lidar import embree_scene, static_world_triangles

__all__ = ["CrawlerNavEnv"]

_NOISE_SIGMA_M, _NOISE_CLIP_M = 0.01, 0.02   # the bench LiDAR's default range noise (LidarConfig)


class CrawlerNavEnv(gym.Env):
    """Navigation with the physics crawler (module docstring). Keyword-only arguments:

    ====================  ===========  =========================================================
    run                   None         bench run folder (grid, truth grid, world and seed)
    world, world_seed     None, 0      the world (bundled name or MJCF path) without ``run``
    map_yaml, truth_yaml  None         the built / truth grids without ``run``
    physics_timestep_s    0.01         MuJoCo step (s); must divide 0.1 s
    settle_s              0.2          zero-twist physics after placing the crawler (s)
    scan_band_m           0.1, 2.0     height band of the 2-D scan above the base plane (m)
    lidar                 "vlp16"      sensor preset of the rings (legosm.sensors)
    max_episode_steps     None         truncate after this many steps (direct construction)
    render_mode           None         None or "rgb_array" (the inner grid env's picture)
    ====================  ===========  =========================================================
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1.0 / DT_S))}

    def __init__(self, *, run=None, world=None, world_seed: int = 0, map_yaml=None, truth_yaml=None,
                 physics_timestep_s: float = 0.01, settle_s: float = 0.2, scan_band_m=(0.1, 2.0),
                 lidar: str = "vlp16", max_episode_steps: int | None = None, render_mode: str | None = None,
                 observation=("patch", "goal", "velocity", "scan"), scan_beams: int = 64,
                 scan_max_range_m: float = 8.0, **grid_kwargs):
        if run is not None:
            if world is not None or map_yaml is not None:
                raise ConfigError("CrawlerNav: give run, or world + map_yaml, not both")
            map_yaml, truth_yaml, metrics = run_grids(run)
            world, world_seed = metrics.get("world"), metrics.get("seed")
            if not world or not isinstance(world_seed, int):
                raise FormatError(f"{run}/metrics.json: needs the fields 'world' and 'seed' (a legosm-bench run)")
        if world is None or map_yaml is None:
            raise ConfigError("CrawlerNav: run (a bench run folder), or world and map_yaml, is required")
        if not (isinstance(physics_timestep_s, (int, float)) and 0 < physics_timestep_s <= DT_S):
            raise ConfigError(f"CrawlerNav: physics_timestep_s must be in (0, {DT_S}] s, got {physics_timestep_s!r}")
        substeps = DT_S / physics_timestep_s
        if abs(substeps - round(substeps)) > 1e-6:
            raise ConfigError(f"CrawlerNav: physics_timestep_s {physics_timestep_s} must divide {DT_S} s")
        if not (isinstance(settle_s, (int, float)) and settle_s >= 0):
            raise ConfigError(f"CrawlerNav: settle_s must be >= 0 s, got {settle_s!r}")
        lo, hi = (float(v) for v in scan_band_m)
        if not lo < hi:
            raise ConfigError(f"CrawlerNav: scan_band_m must be (low, high) with low < high, got {scan_band_m!r}")
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"CrawlerNav: render_mode must be None or 'rgb_array', got {render_mode!r}")
        obs_keys = (observation,) if isinstance(observation, str) else tuple(observation)
        self.obs_keys = obs_keys
        self.render_mode = render_mode
        self.max_episode_steps = max_episode_steps
        # the inner grid env samples episodes and gives every observation but the scan
        self.grid = GridNavEnv(map_yaml=map_yaml, truth_yaml=truth_yaml, observation=obs_keys,
                               scan_beams=scan_beams, scan_max_range_m=scan_max_range_m,
                               render_mode=render_mode, **grid_kwargs)
        self.observation_space = self.grid.observation_space
        self.action_space = self.grid.action_space
        self.world, self.world_seed = str(world), int(world_seed)

        desc = load_world(world, seed=int(world_seed))
        _, info = self.grid.reset(seed=0)
        start = tuple(float(v) for v in info["pose"])
        params = CrawlerParams(max_speed_mps=self.grid.max_speed_mps, max_yaw_rate=self.grid.max_yaw_rate)
        aw, _ = assemble_world(desc, start, params)
        self._aw, self.model, self.data = aw, aw.model, aw.data
        self.model.opt.timestep = float(physics_timestep_s)
        self.substeps = int(round(substeps))
        self._settle_steps = int(round(settle_s / physics_timestep_s))
        self.crawler = Crawler(self.model, self.data, params=params)
        root = self.crawler.root_body_id
        jnt = int(self.model.body_jntadr[root])
        if jnt < 0 or self.model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise WorldError("CrawlerNav: the crawler's root body has no free joint")
        self._qadr = int(self.model.jnt_qposadr[jnt])
        self._robot_geom = aw.geom_object < 0
        cls = aw.geom_classes()
        self._obstacle = (cls != "") & (cls != "ground")
        r, ob = self._robot_geom, self._obstacle
        self._bad_pair = (r[:, None] & ob[None, :]) | (ob[:, None] & r[None, :])   # (ngeom, ngeom)

        # the 2-D scan: every ring of the sensor at the scan's azimuths, lidar frame (= base axes)
        sensor = sensor_preset(lidar)
        el = np.deg2rad(np.asarray(sensor.elevations_deg, dtype=np.float64))
        az = np.linspace(-math.pi, math.pi, scan_beams, endpoint=False)
        E, A = np.meshgrid(el, az, indexing="ij")                   # (rings, beams)
        self._dirs_local = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], -1).reshape(-1, 3)
        self._n_rings, self._scan_beams = len(el), scan_beams
        self._scan_max = float(scan_max_range_m)
        self._band = (lo, hi)
        self._lidar_z = float(self.crawler.T_base_lidar()[2, 3])
        tris, _ = static_world_triangles(self.model, self.data)
        self._scene, self._scene_offset = embree_scene(tris)

        self._v = self._w = 0.0
        self._steps = 0
        self.contacts: list[tuple[float, str]] = []

    # ------------------------------------------------------------------ physics
    def _base_pose(self) -> tuple[float, float, float]:
        T = self.crawler.T_world_base()
        return float(T[0, 3]), float(T[1, 3]), math.atan2(T[1, 0], T[0, 0])

    def _place(self, x: float, y: float, yaw: float) -> None:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        mujoco.mj_kinematics(m, d)
        z = ground_under_footprint(m, d, x, y, yaw)
        if np.all(np.isnan(z)):
            raise WorldError(f"CrawlerNav: no ground under the start ({x:.2f}, {y:.2f}) in world {self.world!r}")
        q = self._qadr
        d.qpos[q + 3:q + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        for _ in range(2):  # the free joint's origin need not be the base site: correct by the difference
            mujoco.mj_kinematics(m, d)
            T = self.crawler.T_world_base()
            d.qpos[q:q + 3] += np.array([x, y, float(np.nanmax(z)) + 0.005]) - T[:3, 3]
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        self.crawler.stop()
        for _ in range(self._settle_steps):
            mujoco.mj_step(m, d)
        d.time = 0.0

    def _contacts_now(self) -> set[str]:
        """Names of the world objects a crawler geom touches now (the per-step test: one table lookup)."""
        d = self.data
        n = d.ncon
        if n == 0:
            return set()
        g1 = d.contact.geom1[:n]
        g2 = d.contact.geom2[:n]
        hit = self._bad_pair[g1, g2]
        if not hit.any():
            return set()
        objs = self._aw.objects
        return {objs[int(self._aw.geom_object[b if self._robot_geom[a] else a])]["name"]
                for a, b in zip(g1[hit], g2[hit])}

    def _scan(self) -> np.ndarray:
        T = self.crawler.T_world_lidar()
        R = T[:3, :3]
        d_world = (self._dirs_local @ R.T).astype(np.float32)
        o = np.broadcast_to((T[:3, 3] - self._scene_offset).astype(np.float32), d_world.shape).copy()
        dist = np.asarray(self._scene.run(o, d_world, None, "DISTANCE"), dtype=np.float64)
        hit = np.isfinite(dist) & (dist < 1e30)     # a miss is +inf (or Embree's 1e37)
        noise = np.clip(self.np_random.normal(0.0, _NOISE_SIGMA_M, dist.shape), -_NOISE_CLIP_M, _NOISE_CLIP_M)
        dist = np.where(hit, dist, 0.0) + noise
        p = dist[:, None] * self._dirs_local                      # lidar frame = base axes
        z = p[:, 2] + self._lidar_z
        r = np.hypot(p[:, 0], p[:, 1])
        keep = hit & (z >= self._band[0]) & (z <= self._band[1]) & (r <= self._scan_max)
        r = np.where(keep, r, self._scan_max).reshape(self._n_rings, self._scan_beams)
        return r.min(axis=0).astype(np.float32)

    def _observe(self, path_step_m: float = 0.0) -> dict:
        obs = self.grid.place(self._base_pose(), (self._v, self._w), path_step_m=path_step_m)
        if "scan" in obs:
            obs["scan"] = self._scan()
        return obs

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        _, info = self.grid.reset(seed=seed, options=options)
        x, y, yaw = (float(v) for v in info["pose"])
        self._place(x, y, yaw)
        self._v = self._w = 0.0
        self._steps = 0
        self.contacts = []
        self.grid._trace = []
        obs = self._observe()
        self.grid.score_step(*self._base_pose()[:2], False)  # progress counts from where the crawler settled
        return obs, self._info(False, False)

    def step(self, action):
        v, w = self.grid._twist(action)
        self._v, self._w = v, w
        self.crawler.set_twist(v, w)
        m, d = self.model, self.data
        x0, y0, _ = self._base_pose()
        touching: set[str] = set()
        for _ in range(self.substeps):
            mujoco.mj_step(m, d)
            now = self._contacts_now()
            for name in now - touching:
                self.contacts.append((float(d.time), name))
            touching |= now
        ok = bool(np.all(np.isfinite(d.qpos)))
        x, y, _ = self._base_pose() if ok else (x0, y0, 0.0)
        self._steps += 1
        collision = bool(touching)
        obs = self._observe(path_step_m=math.hypot(x - x0, y - y0))
        reward, success = self.grid.score_step(x, y, collision)
        terminated = collision or success or not ok
        truncated = (not terminated and self.max_episode_steps is not None and self._steps >= self.max_episode_steps)
        info = self._info(collision, success)
        info["physics_error"] = not ok
        return obs, float(reward), terminated, truncated, info

    def _info(self, collision: bool, success: bool) -> dict:
        info = self.grid._info(collision, success)
        info["pose"] = np.array(self._base_pose())
        info["contacts"] = list(self.contacts)
        info["sim_time_s"] = float(self.data.time)
        return info

    def render(self):
        return self.grid.render()

    @property
    def pose(self) -> np.ndarray:
        return np.array(self._base_pose())

    @property
    def goal_xy(self) -> np.ndarray:
        return self.grid.goal_xy
