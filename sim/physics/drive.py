"""The physics step loop of the driven crawler (`step_driven`, used by the simulator too) and `drive_route`:
drive a world's route with the physics crawler, no LiDAR: reached the goal? touched anything?

Used by the world tests (every route must be drivable without collision) and by world authors
while they tune a route. A collision is any contact between a robot geom and a geom of a
non-ground world object, including invisible collision proxies (group 5). Contacts with
ground-class objects (floors, ramps, speed bumps) are driving, not collisions. World frame,
metres, seconds.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from legosm.polyline import Polyline
from sim.physics.assembly import assemble_world
from sim.physics.control import CONTROL_EVERY_STEPS, RouteController, resolve_route
from sim.physics.robot import Crawler, CrawlerParams
from sim.physics.world import PHYSICS_TIMESTEP_S, load_world

__all__ = ["DriveReport", "drive_route", "step_driven"]


@dataclass
class DriveReport:
    """Result of :func:`drive_route`. ``collisions``: (time s, object name) of first contacts."""

    world: str
    route: str
    goal_xy: np.ndarray
    final_xy: np.ndarray
    done: bool
    sim_seconds: float
    path_length_m: float
    collisions: list[tuple[float, str]] = field(default_factory=list)
    min_z_m: float = 0.0
    max_z_m: float = 0.0

    @property
    def goal_error_m(self) -> float:
        return float(np.linalg.norm(self.final_xy - self.goal_xy))

    def __str__(self) -> str:
        hit = ", ".join(f"{n}@{t:.1f}s" for t, n in self.collisions[:5]) or "none"
        return (f"{self.world}/{self.route}: done={self.done} goal_error={self.goal_error_m:.3f} m "
                f"t={self.sim_seconds:.1f} s path={self.path_length_m:.1f} m z=[{self.min_z_m:.2f}, "
                f"{self.max_z_m:.2f}] collisions: {hit}")


def step_driven(model: mujoco.MjModel, data: mujoco.MjData, crawler: Crawler, controller: RouteController | None,
                step_index: int) -> None:
    """One physics step of the driven crawler (the bench's one step loop body): every
    ``CONTROL_EVERY_STEPS``-th step the route controller turns the base pose into a twist, then ``mj_step``."""
    if controller is not None and step_index % CONTROL_EVERY_STEPS == 0:
        v, w = controller.command(crawler.T_world_base(), data.time)
        crawler.set_twist(v, w)
    mujoco.mj_step(model, data)


def drive_route(world: str, route: str | None = None, *, seed: int = 0, speed_mps: float = 0.8,
                lookahead_m: float = 1.0, waypoints=None, start=None, timeout_s: float | None = None,
                lidar_height_m: float = 0.35) -> DriveReport:
    """Drive ``world``'s route ``route`` (default: its first) from its start; physics only.

    ``waypoints`` (N, 2) and ``start`` (x, y, yaw) override the world's. Stops when the
    controller reports done or after ``timeout_s`` (default: twice the route length at
    ``speed_mps`` plus 30 s).
    """

    desc = load_world(world, seed=seed)
    if waypoints is None:
        if route is None:
            route = next(iter(desc.routes))
        waypoints = resolve_route(route, desc, f"drive_route({world!r})")
    wp = np.asarray(waypoints, dtype=np.float64)
    start = desc.start if start is None else start
    aw, _ = assemble_world(desc, start, CrawlerParams(lidar_height_m=lidar_height_m))
    m, d = aw.model, aw.data
    crawler = Crawler(m, d)
    ctrl = RouteController(wp, speed_mps, lookahead_m=lookahead_m)
    length = Polyline(wp).length
    if timeout_s is None:
        timeout_s = 2.0 * length / speed_mps + 30.0
    robot_geom = aw.geom_object < 0
    cls = aw.geom_classes()
    obstacle = (cls != "") & (cls != "ground")
    touching: set[str] = set()
    collisions: list[tuple[float, str]] = []
    steps = 0
    xy_prev = crawler.T_world_base()[:2, 3].copy()
    path = 0.0
    zmin = zmax = float(crawler.T_world_base()[2, 3])
    n_max = int(timeout_s / PHYSICS_TIMESTEP_S)
    while steps < n_max and not ctrl.done:
        if steps % CONTROL_EVERY_STEPS == 0:
            T = crawler.T_world_base()
            path += float(np.linalg.norm(T[:2, 3] - xy_prev))
            xy_prev = T[:2, 3].copy()
            zmin, zmax = min(zmin, T[2, 3]), max(zmax, T[2, 3])
        step_driven(m, d, crawler, ctrl, steps)
        steps += 1
        if d.ncon:
            g1 = d.contact.geom1[:d.ncon]
            g2 = d.contact.geom2[:d.ncon]
            hit = (robot_geom[g1] & obstacle[g2]) | (robot_geom[g2] & obstacle[g1])
            now = set()
            for a, b in zip(g1[hit], g2[hit]):
                other = b if robot_geom[a] else a
                now.add(aw.objects[int(aw.geom_object[other])]["name"])
            for name in now - touching:
                collisions.append((float(d.time), name))
            touching = now
        if steps % 5000 == 0 and not np.all(np.isfinite(d.qpos)):
            break
    final = crawler.T_world_base()[:2, 3].copy()
    return DriveReport(world=desc.name, route=str(route), goal_xy=wp[-1].copy(), final_xy=final, done=ctrl.done,
                       sim_seconds=float(d.time), path_length_m=path, collisions=collisions,
                       min_z_m=zmin, max_z_m=zmax)
