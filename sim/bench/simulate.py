"""The simulation stage: scenario -> physics + LiDAR + pedestrians -> sequence folder.

Time line: the robot settles for ``WARMUP_S`` with the tracks stopped (not recorded), then
sweeps are recorded back to back; physics runs at ``PHYSICS_TIMESTEP_S`` and the LiDAR is
sampled after every physics step, so every column is cast at its own firing time. The run
ends at ``duration_s`` of recorded time, or one second after the route controller has
stopped the robot at its last waypoint. Seeds: one ``SeedSequence(seed)`` spawns the
LiDAR-noise and pedestrian streams, so a seed fixes every scan byte.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from legosm.errors import SimulationError
from legosm.progress import ProgressBar
from sim.physics.assembly import assemble_world
from sim.physics.control import RouteController, resolve_route
from sim.physics.drive import step_driven
from sim.physics.pedestrians import expand_pedestrians
from sim.physics.rig import RigMotion
from sim.physics.robot import Crawler, CrawlerParams
from sim.physics.world import PHYSICS_TIMESTEP_S, ground_height, load_world
from sim.sensor.lidar import Lidar, LidarConfig, LidarImperfections, SweepResult

__all__ = ["Simulation", "SimSummary", "simulate", "WARMUP_S"]

WARMUP_S = 0.5


@dataclass
class SimSummary:
    """What one simulate run produced and what it cost."""

    out: Path | None
    n_scans: int
    sim_seconds: float
    wall_seconds: float
    route_done: bool
    physics_steps: int
    sweep_wall_ms: list[float] = field(default_factory=list)

    @property
    def realtime_factor(self) -> float:
        return self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else float("inf")


class Simulation:
    """A scenario instantiated: MuJoCo model, crawler (driven, or carried as a rig), pedestrians and LiDAR."""

    def __init__(self, scenario, *, seed: int | None = None, distortion: bool | None = None,
                 duration_s: float | None = None):

        self.scenario = scenario
        self.seed = int(scenario.seed if seed is None else seed)
        self.duration_s = float(scenario.duration_s if duration_s is None else duration_s)
        ss = np.random.SeedSequence(self.seed)
        lidar_ss, ped_ss, fault_ss = ss.spawn(3)  # spawn keys (0,), (1,): the same streams as spawn(2)
        self.faults = scenario.faults
        self._fault_rng = np.random.default_rng(fault_ss)
        world_ref = scenario.world_path if scenario.world_path is not None else scenario.world
        desc = load_world(world_ref, seed=self.seed)
        people = expand_pedestrians(scenario.pedestrians, np.random.default_rng(ped_ss))
        r = scenario.robot
        start = desc.start if r.start is None else (r.start.x, r.start.y, np.deg2rad(r.start.yaw_deg))
        label = str(scenario.source_file or scenario.name)
        route = np.asarray(resolve_route(r.route, desc, label), dtype=np.float64).reshape(-1, 2)
        if len(route) == 1 or (r.kind == "rig" and len(route)
                               and np.linalg.norm(route[0] - np.asarray(start[:2])) > 1e-6):
            route = np.vstack([start[:2], route])  # drive from the start to the route
        self.rig = None
        if r.kind == "rig":

            # The rig's start places the carrier in the world; its ground is probed once assembled.
            rig_path = RigMotion(route, r.speed_mps, corner_radius_m=r.corner_radius_m,
                                 max_yaw_rate=np.deg2rad(r.max_yaw_rate_deg_s), max_accel_mps2=r.max_accel_mps2,
                                 vibration_deg=r.vibration_deg, label=label)
            start = rig_path.start
        self.world, self.pedestrians = assemble_world(desc, start, CrawlerParams(lidar_height_m=r.lidar_height_m),
                                                      people)
        self.model, self.data = self.world.model, self.world.data
        self.crawler = Crawler(self.model, self.data)
        self.controller = None
        if r.kind == "rig":

            self.rig = rig_path
            rig_path.follow_ground(lambda xy: ground_height(self.model, self.data, xy))
            root = self.crawler.root_body_id
            self._rig_qpos = int(self.model.jnt_qposadr[self.model.body_jntadr[root]])
            self._rig_t0 = None  # the rig's clock starts with the first recorded sweep
        elif len(route):
            self.controller = RouteController(route, r.speed_mps, lookahead_m=r.lookahead_m)
        lc = scenario.lidar
        imperfections = lc.model_dump(include=set(LidarImperfections.model_fields))
        if distortion is not None:
            imperfections["distortion"] = bool(distortion)
        self.lidar_config = LidarConfig(sensor=scenario.sensor_spec(), **imperfections)
        self.lidar = Lidar(self.model, self.data, self.lidar_config, "crawler/lidar", np.random.default_rng(lidar_ss),
                           self.world.geom_object, self.world.geom_reflectivity)
        self.physics_steps = 0
        self._stopped_since = None
        self._t0 = None  # start of the recording (sim time)
        self._bumps = [(b.at_s, b.lateral_m, b.duration_s) for b in self.faults.bumps]
        self._bump_dir = {}
        self.injector = None
        if self.faults.active:
            from sim.sensor.faults import FaultInjector

            static = [oid for oid, o in self.world.objects.items() if o["class"] != "dynamic"]
            self.injector = FaultInjector(self.faults, self.lidar_config.sensor, self._fault_rng, static)

    # -- physics
    def _step(self):
        m, d = self.model, self.data
        if self.rig is not None:
            # Kinematic carrier: no dynamics, the free joint is set to the rig's pose at the new time.
            d.time += m.opt.timestep
            t = 0.0 if self._rig_t0 is None else d.time - self._rig_t0
            pos, quat = self.rig.pose(t)
            d.qpos[self._rig_qpos:self._rig_qpos + 3] = pos
            d.qpos[self._rig_qpos + 3:self._rig_qpos + 7] = quat
            d.qvel[:] = 0.0
        else:
            step_driven(m, d, self.crawler, self.controller, self.physics_steps)
        if self._bumps and self._t0 is not None:
            self._apply_bumps()
        self.physics_steps += 1
        if self.pedestrians is not None:
            self.pedestrians.update(d.time)
        mujoco.mj_kinematics(m, d)

    def _root_qpos(self) -> int:
        root = self.crawler.root_body_id
        return int(self.model.jnt_qposadr[self.model.body_jntadr[root]])

    def _apply_bumps(self):
        """Slide the robot sideways during each bump's window (:class:`sim.sensor.faults.Bump`), unseen by any
        motion model: the free joint's position moves ``lateral_m / duration_s`` per second along the robot's
        left axis at the bump's start, with the contacts and tracks still acting."""
        d, m = self.data, self.model
        t = d.time - self._t0
        adr = self._root_qpos()
        for k, (at, lat, dur) in enumerate(self._bumps):
            if at <= t < at + dur:
                if k not in self._bump_dir:
                    w, x, y, z = d.qpos[adr + 3:adr + 7]
                    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
                    self._bump_dir[k] = np.array([-np.sin(yaw), np.cos(yaw)])
                step = lat * min(m.opt.timestep, at + dur - t) / dur
                d.qpos[adr:adr + 2] += step * self._bump_dir[k]
                if self.rig is not None:
                    self.rig.shift(step * self._bump_dir[k])

    def warmup(self, seconds: float = WARMUP_S):
        """Let the robot settle on the ground with the tracks stopped."""
        self.crawler.set_twist(0.0, 0.0)
        if self.pedestrians is not None:
            self.pedestrians.update(self.data.time)
            mujoco.mj_kinematics(self.model, self.data)
        ctrl = self.controller
        self.controller = None
        n = int(round(seconds / PHYSICS_TIMESTEP_S))
        for _ in range(n):
            self._step()
        self.controller = ctrl

    def _record_sweep(self):
        """Step the physics through one LiDAR period, recording the sensor at every step."""
        d = self.data
        stamp = d.time
        self.lidar.begin(stamp)
        end = stamp + self.lidar.period - 0.5 * PHYSICS_TIMESTEP_S
        while d.time < end:
            self._step()
            self.lidar.sample(d.time)
        if not np.all(np.isfinite(d.qpos)):
            raise SimulationError(f"physics diverged during the sweep at t={stamp:.3f} s (NaN state)")

    def sweep(self) -> SweepResult:
        """Simulate one LiDAR period and return the scan taken during it."""
        self._record_sweep()
        return self.lidar.finish()

    def route_done(self, t0: float) -> bool:
        """True once the rig has reached its route's end, or the route controller has stopped at its last waypoint."""
        if self.rig is not None:
            return self.rig.done(self.data.time - t0)
        return bool(self.controller is not None and self.controller.done)

    def finished(self, t0: float) -> bool:
        """True when the recorded time is used up or the route is done and the robot has stopped."""
        if self.data.time - t0 >= self.duration_s - 1e-9:
            return True
        if self.rig is not None:
            return self.route_done(t0)
        if self.route_done(t0):
            if self._stopped_since is None:
                self._stopped_since = self.data.time
            return self.data.time - self._stopped_since >= 1.0
        return False

    def run(self, on_sweep=None):
        """Warm up, then sweep until finished; ``on_sweep(result, sim)`` is called per sweep, in order.

        Sweep k's static-world ray cast runs on a worker thread while the physics of sweep
        k + 1 is stepped; the results are identical to calling :meth:`sweep` in a loop.
        """
        self.warmup()
        t0 = self.data.time
        self._t0 = t0
        if self.rig is not None:
            self._rig_t0 = t0
        n = 0
        pending = None
        while not self.finished(t0):
            self._record_sweep()
            launched = self.lidar.launch()
            if pending is not None and on_sweep is not None:
                on_sweep(pending.result(), self)
            pending = launched
            n += 1
        if pending is not None and on_sweep is not None:
            on_sweep(pending.result(), self)
        return n, self.data.time - t0


def simulate_once(scenario, out: Path | str, *, progress: bool = False) -> Path:
    """``out`` as a sequence folder: simulated from ``scenario`` unless one is already there (reused as is)."""
    from legosm.io.sequence import is_sequence

    out = Path(out)
    if not is_sequence(out):
        simulate(scenario, out, overwrite=True, progress=progress)
    return out


def simulate(scenario, out: Path | str, *, seed: int | None = None, duration_s: float | None = None,
             distortion: bool | None = None, rosbag: Path | str | None = None, rosbag_version: int = 2,
             overwrite: bool = False, progress: bool = True) -> SimSummary:
    """Run ``scenario`` and write the sequence folder ``out`` (atomically) and optionally a ROS bag."""
    from legosm.io.sequence import SequenceWriter

    out = Path(out)
    sim = Simulation(scenario, seed=seed, distortion=distortion, duration_s=duration_s)
    source = {
        "world": scenario.world if scenario.world_path is None else str(scenario.world_path),
        "scenario": scenario.name, "scenario_file": str(scenario.source_file) if scenario.source_file else None,
        "seed": sim.seed, "distortion": sim.lidar_config.distortion, "backend": sim.lidar_config.backend,
        "noise_sigma_m": sim.lidar_config.noise_sigma_m, "noise_clip_m": sim.lidar_config.noise_clip_m,
        "generator": "legosm-bench simulate",
    }
    wall_ms: list[float] = []
    wall0 = _time.perf_counter()
    bar = ProgressBar("simulate", sim.duration_s, enabled=progress, count="{task.completed:.1f}/{task.total:.0f} s",
                      fields="{task.fields[scans]} scans", scans=0)
    out.parent.mkdir(parents=True, exist_ok=True)
    inj = sim.injector
    if inj is not None:
        source["faults"] = sim.faults.families
    with SequenceWriter(out, sim.lidar_config.sensor, source=source, overwrite=overwrite,
                        strict_stamps=inj is None) as writer:
        writer.set_objects(sim.world.objects)
        last = [_time.perf_counter()]

        def write(items):
            for scan, labels, recorded, true, T in items:
                writer.add(scan, recorded, T_world_lidar=T, labels=labels, true_stamp=true)

        def on_sweep(res: SweepResult, s: Simulation):
            if inj is None:
                writer.add(res.scan, res.stamp, T_world_lidar=res.T_world_lidar, labels=res.labels)
            else:
                write(inj.apply(res, res.stamp - s._t0))
            now = _time.perf_counter()
            wall_ms.append((now - last[0]) * 1e3)
            last[0] = now
            bar.update(s.data.time - WARMUP_S, scans=len(wall_ms))

        with bar:
            n, sim_s = sim.run(on_sweep)
        if inj is not None:
            write(inj.flush())
            writer.set_faults(inj.log.as_dict())
    if rosbag is not None:
        from legosm.io.rosbag import write_rosbag
        from legosm.io.sequence import SequenceReader

        write_rosbag(SequenceReader(out), rosbag, version=rosbag_version)
    wall = _time.perf_counter() - wall0
    return SimSummary(out=out, n_scans=n, sim_seconds=sim_s, wall_seconds=wall,
                      route_done=sim.route_done(WARMUP_S),
                      physics_steps=sim.physics_steps, sweep_wall_ms=wall_ms)
