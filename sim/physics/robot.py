"""The crawler robot of the LeGO-LOAM-SM paper (skid-steer tracks) and a route controller.

The model is ``worlds/robots/crawler.xml``: chassis 1.185 x 0.765 x 0.395 m, 0.2 m
ground clearance, 0.15 m wide tracks, 120 kg. Each track is 9 driven wheels (7 sprung,
overlapping road wheels and a raised front and rear idler) coupled like a belt, with
velocity actuators. It moves only through physics: the caller sets wheel speeds (or a
twist), MuJoCo does the rest. It climbs the paper's 0.15 m step (tests: up to 0.22 m)
and a 30 deg slope; the design and tuning notes are in the XML header.

Typical use::

    spec = ...                                   # the world's MjSpec (floor at z = 0)
    add_crawler(spec, x=0.0, y=0.0, yaw=0.0)     # attached as "crawler/..."
    model = spec.compile(); data = mujoco.MjData(model)
    robot = Crawler(model, data)
    route = RouteController(waypoints_xy, speed_mps=0.8)
    while not route.done:
        robot.set_twist(*route.command(robot.T_world_base(), data.time))
        mujoco.mj_step(model, data)

Frames (REP-103, x forward, y left, z up): ``base`` is on the ground-contact plane
(the bottom of the road wheels) under the chassis centre; ``lidar`` is
``CHASSIS_TOP_Z_M + lidar_height_m`` above it with the same axes.

Pose accessors read ``data.site_xpos/site_xmat``, i.e. the kinematics of the last
``mj_forward``/``mj_step`` position stage. After ``mj_step`` that is the state at the
start of the step (one step behind ``qpos``), the same state ``mj_multiRay`` sees, so
poses and LiDAR rays stay consistent.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

import worlds
from legosm.errors import ConfigError, WorldError
from sim.physics.groups import ROBOT_GROUP
from sim.physics.world import ground_height

__all__ = [
    "CRAWLER_XML",
    "CHASSIS_TOP_Z_M",
    "ROBOT_GEOM_GROUP",
    "CrawlerParams",
    "load_crawler_spec",
    "add_crawler",
    "Crawler",
    "FOOTPRINT_PROBE_XY",
    "ground_under_footprint",
]

CRAWLER_XML: Path = worlds.robot_mjcf("crawler")

#: Height of the chassis top above the ground-contact plane (paper: 395 mm overall).
CHASSIS_TOP_Z_M = 0.395

#: Robot geoms live in this geom group; the LiDAR excludes it.
ROBOT_GEOM_GROUP = ROBOT_GROUP

#: Where the ground is probed under the crawler (base frame x, y, m): the chassis centre and the track
#: corners (1.185 x 0.765 m chassis, rounded out to 1.2 x 0.78 m).
FOOTPRINT_PROBE_XY = np.array([[0.0, 0.0], [0.6, 0.39], [0.6, -0.39], [-0.6, 0.39], [-0.6, -0.39]])

# Solver options the robot was tuned with (copied onto the world spec by add_crawler).
_OPTION_FIELDS = ("integrator", "cone", "impratio", "solver", "jacobian", "iterations", "ls_iterations",
                  "tolerance", "ls_tolerance", "noslip_iterations", "noslip_tolerance")
# Every option field MuJoCo compares when attaching (the parent's value is kept).
_ALL_OPTION_FIELDS = ("timestep", "impratio", "tolerance", "ls_tolerance", "noslip_tolerance",
                      "ccd_tolerance", "sleep_tolerance", "density", "viscosity", "gravity", "wind",
                      "magnetic", "o_margin", "o_solref", "o_solimp", "o_friction", "integrator",
                      "cone", "jacobian", "solver", "iterations", "ls_iterations",
                      "noslip_iterations", "ccd_iterations", "disableflags", "enableflags",
                      "disableactuator", "sdf_initpoints", "sdf_iterations")

_MAST_RADIUS_M = 0.02
_PUCK_HALF_HEIGHT_M = 0.036      # VLP-16: 71.7 mm tall, optical centre at mid height
_GROUND_DROP_M = 0.005           # z=None: start this far above the highest ground point


@dataclass(frozen=True)
class CrawlerParams:
    """Knobs of the crawler model and its twist limits.

    lidar_height_m          LiDAR site above the chassis top (paper-like mast: 0.35 m).
    max_speed_mps           |v| limit of ``Crawler.set_twist``.
    max_yaw_rate            |omega| limit of ``Crawler.set_twist``, rad/s.
    payload_kg              extra mass on the deck (paper: max load 100 kg), CoM 0.1 m above the top.
    track_friction          sliding friction of the tracks on the world (rubber on rock). The
                            wheels have geom priority 1, so this value is used for the pair,
                            not the max of both; a world geom with priority >= 2 overrides it.
    track_separation_factor effective / geometric track separation for the skid-steer mapping
                            (lateral track slip makes a skid-steer vehicle turn slower than
                            the ideal differential-drive mapping; calibrated on flat ground).
    """

    lidar_height_m: float = 0.35
    max_speed_mps: float = 1.5
    max_yaw_rate: float = 1.0
    payload_kg: float = 0.0
    track_friction: float = 0.8
    track_separation_factor: float = 1.8

    def __post_init__(self):
        checks = {
            "lidar_height_m": (0.05, 3.0),
            "max_speed_mps": (0.01, 2.0),
            "max_yaw_rate": (0.01, 3.0),
            "payload_kg": (0.0, 150.0),
            "track_friction": (0.05, 3.0),
            "track_separation_factor": (0.5, 4.0),
        }
        for name, (lo, hi) in checks.items():
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or not lo <= value <= hi:
                raise ConfigError(f"CrawlerParams.{name} must be a number in [{lo}, {hi}], got {value!r}")


# ----------------------------------------------------------------- model assembly

def load_crawler_spec(params: CrawlerParams | None = None) -> mujoco.MjSpec:
    """The crawler MjSpec from ``worlds/robots/crawler.xml`` with ``params`` applied."""
    params = params or CrawlerParams()
    if not CRAWLER_XML.is_file():
        raise WorldError(f"crawler model not found: {CRAWLER_XML}")
    child = mujoco.MjSpec.from_file(str(CRAWLER_XML))
    # Mast from the chassis top to the bottom of the LiDAR puck; the site at the puck centre.
    z_site = CHASSIS_TOP_Z_M + params.lidar_height_m
    mast_len = max(params.lidar_height_m - _PUCK_HALF_HEIGHT_M, 0.01)
    mast = child.geom("mast")
    mast.size = [_MAST_RADIUS_M, mast_len / 2.0, 0.0]
    mast.pos = [0.0, 0.0, CHASSIS_TOP_Z_M + mast_len / 2.0]
    child.geom("lidar_puck").pos = [0.0, 0.0, z_site]
    child.site("lidar").pos = [0.0, 0.0, z_site]
    for geom in child.geoms:
        if geom.name.startswith(("left_road", "right_road", "left_idler", "right_idler")):
            geom.friction = [params.track_friction, geom.friction[1], geom.friction[2]]
    if params.payload_kg > 0.0:
        # A 0.6 x 0.4 x 0.2 m load strapped on the deck.
        m = params.payload_kg
        lx, ly, lz = 0.6, 0.4, 0.2
        child.body("crawler").add_body(
            name="payload", pos=[0.0, 0.0, CHASSIS_TOP_Z_M + lz / 2.0], ipos=[0.0, 0.0, 0.0], mass=m,
            inertia=[m * (ly**2 + lz**2) / 12, m * (lx**2 + lz**2) / 12, m * (lx**2 + ly**2) / 12],
            explicitinertial=True)
    return child


def _copy_options(dst: mujoco.MjSpec, src: mujoco.MjSpec, fields) -> None:
    for name in fields:
        if not hasattr(src.option, name):  # a field this MuJoCo version does not have
            continue
        value = getattr(src.option, name)
        setattr(dst.option, name, value.copy() if isinstance(value, np.ndarray) else value)


def ground_under_footprint(model: mujoco.MjModel, data: mujoco.MjData, x: float, y: float, yaw: float,
                           top_z: float = 1000.0, groups=None) -> np.ndarray:
    """(5,) ground heights under the crawler's :data:`FOOTPRINT_PROBE_XY` at (x, y, yaw); NaN where none.

    One probe for the bench (:func:`sim.physics.world.ground_height`); ``groups`` as there."""
    c, s = np.cos(yaw), np.sin(yaw)
    xy = np.array([x, y]) + FOOTPRINT_PROBE_XY @ np.array([[c, s], [-s, c]])
    return ground_height(model, data, xy, top_z=top_z, groups=groups)


def add_crawler(spec: mujoco.MjSpec, x: float, y: float, yaw: float,
                params: CrawlerParams | None = None, z: float | None = None, *,
                prefix: str = "crawler/", apply_options: bool = True,
                probe_top_z: float = 1.5) -> None:
    """Attach the crawler to the world ``spec`` at pose (x, y, yaw), names prefixed ``prefix``.

    ``z`` is the height of the base frame (ground-contact plane). ``z=None`` finds the
    ground: the world spec is compiled once and vertical rays are cast down from
    ``probe_top_z`` (world z, default 1.5 m, i.e. below any tunnel roof) at the
    chassis centre and the four track corners; the robot starts 5 mm above the highest
    hit (level, so on sloped ground it settles during the warm-up). For the usual floor
    at z = 0 that is z = 0.005.

    With ``apply_options`` the robot's solver options (implicitfast, elliptic cones,
    Newton; see crawler.xml) are copied onto the world spec, whose options otherwise
    win on attach. The world keeps its own timestep and gravity.
    """
    params = params or CrawlerParams()
    child = load_crawler_spec(params)
    if apply_options:
        _copy_options(spec, child, _OPTION_FIELDS)
    # Make the child agree with the parent everywhere so attach() reports no conflicts.
    _copy_options(child, spec, _ALL_OPTION_FIELDS)
    if z is None:
        try:
            model = spec.copy().compile()
        except Exception as exc:  # mujoco raises ValueError with the compiler message
            raise WorldError(f"cannot compile the world to find the ground under the robot: {exc}") from exc
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        hit = ground_under_footprint(model, data, x, y, yaw, top_z=probe_top_z,
                                     groups=[g for g in range(6) if g != ROBOT_GROUP])
        if np.all(np.isnan(hit)):
            raise WorldError(f"no ground under the crawler start pose ({x:.2f}, {y:.2f}): vertical rays from "
                             f"z={probe_top_z} m hit nothing; pass z explicitly")
        z = float(np.nanmax(hit)) + _GROUND_DROP_M
    frame = spec.worldbody.add_frame(pos=[x, y, z], quat=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    frame.attach_body(child.body("crawler"), prefix, "")


# ------------------------------------------------------------------ runtime access

class Crawler:
    """Named accessors and skid-steer commands for an attached crawler.

    ``wheel_radius_m`` and ``track_separation_m`` are read from the compiled model.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, prefix: str = "crawler/",
                 params: CrawlerParams | None = None):
        self.model, self.data, self.prefix = model, data, prefix
        self.params = params or CrawlerParams()
        try:
            self.root_body_id = model.body(prefix + "crawler").id
            self._base_site = model.site(prefix + "base").id
            self._lidar_site = model.site(prefix + "lidar").id
        except KeyError as exc:
            raise WorldError(f"no crawler with prefix {prefix!r} in the model ({exc})") from exc
        names = [model.actuator(i).name for i in range(model.nu)]
        self.left_actuator_ids = np.array([i for i, n in enumerate(names) if n.startswith(prefix + "left_")])
        self.right_actuator_ids = np.array([i for i, n in enumerate(names) if n.startswith(prefix + "right_")])
        if len(self.left_actuator_ids) == 0 or len(self.right_actuator_ids) == 0:
            raise WorldError(f"crawler {prefix!r} has no left_/right_ drive actuators")
        self.geom_ids = np.flatnonzero(model.body_rootid[model.geom_bodyid] == self.root_body_id)
        self.body_ids = np.flatnonzero(model.body_rootid == self.root_body_id)
        wheel = model.geom(prefix + "left_road5")
        self.wheel_radius_m = float(wheel.size[0])
        y_left = model.body_pos[model.body(prefix + "left_road5").id][1]
        y_right = model.body_pos[model.body(prefix + "right_road5").id][1]
        self.track_separation_m = float(abs(y_left - y_right))
        self._ctrl_lo = model.actuator_ctrlrange[self.left_actuator_ids[0], 0]
        self._ctrl_hi = model.actuator_ctrlrange[self.left_actuator_ids[0], 1]
        self.mass_kg = float(model.body_subtreemass[self.root_body_id])

    def _site_pose(self, site_id: int) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[site_id].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[site_id]
        return T

    def T_world_base(self) -> np.ndarray:
        """4x4 pose of the base site (ground-contact plane under the chassis centre)."""
        return self._site_pose(self._base_site)

    def T_world_lidar(self) -> np.ndarray:
        """4x4 pose of the LiDAR site (REP-103 axes)."""
        return self._site_pose(self._lidar_site)

    def T_base_lidar(self) -> np.ndarray:
        """Fixed mounting pose of the LiDAR in the base frame."""
        T = np.eye(4)
        T[:3, 3] = self.model.site_pos[self._lidar_site] - self.model.site_pos[self._base_site]
        return T

    def base_velocity(self) -> tuple[float, float]:
        """(forward speed m/s, yaw rate rad/s), both in the base frame."""
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self._base_site, vel, 1)
        return float(vel[3]), float(vel[2])

    def wheel_speeds(self) -> tuple[float, float]:
        """Mean measured (left, right) wheel speeds, rad/s."""
        jl = self.model.actuator_trnid[self.left_actuator_ids, 0]
        jr = self.model.actuator_trnid[self.right_actuator_ids, 0]
        dl, dr = self.model.jnt_dofadr[jl], self.model.jnt_dofadr[jr]
        return float(self.data.qvel[dl].mean()), float(self.data.qvel[dr].mean())

    def set_wheel_speeds(self, left_rad_s: float, right_rad_s: float) -> None:
        """Velocity set-points of all left / all right wheels (clipped to the ctrl range)."""
        self.data.ctrl[self.left_actuator_ids] = np.clip(left_rad_s, self._ctrl_lo, self._ctrl_hi)
        self.data.ctrl[self.right_actuator_ids] = np.clip(right_rad_s, self._ctrl_lo, self._ctrl_hi)

    def set_twist(self, v_mps: float, omega_rad_s: float) -> None:
        """Skid-steer command: forward speed and yaw rate, clipped to the params' limits."""
        p = self.params
        v = float(np.clip(v_mps, -p.max_speed_mps, p.max_speed_mps))
        w = float(np.clip(omega_rad_s, -p.max_yaw_rate, p.max_yaw_rate))
        half_b = 0.5 * self.track_separation_m * p.track_separation_factor
        r = self.wheel_radius_m
        self.set_wheel_speeds((v - w * half_b) / r, (v + w * half_b) / r)

    def stop(self) -> None:
        """Hold all wheels (zero speed set-point)."""
        self.set_wheel_speeds(0.0, 0.0)
