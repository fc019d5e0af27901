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

from legosm.errors import ConfigError, WorldError
from sim.world import WORLDS_DIR

__all__ = [
    "CRAWLER_XML",
    "CHASSIS_TOP_Z_M",
    "ROBOT_GEOM_GROUP",
    "CrawlerParams",
    "load_crawler_spec",
    "add_crawler",
    "Crawler",
    "RouteController",
    "distance_to_polyline",
]

CRAWLER_XML: Path = WORLDS_DIR / "robots" / "crawler.xml"

#: Height of the chassis top above the ground-contact plane (paper: 395 mm overall).
CHASSIS_TOP_Z_M = 0.395

#: Robot geoms live in this geom group; the LiDAR excludes it.
ROBOT_GEOM_GROUP = 3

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


def _ground_height(spec: mujoco.MjSpec, xy_world: np.ndarray, probe_top_z: float) -> float:
    """Highest ground hit of vertical rays cast down from ``probe_top_z`` at ``xy_world``."""
    try:
        model = spec.copy().compile()
    except Exception as exc:  # mujoco raises ValueError with the compiler message
        raise WorldError(f"cannot compile the world to find the ground under the robot: {exc}") from exc
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    groups = np.ones(6, dtype=np.uint8)
    groups[ROBOT_GEOM_GROUP] = 0
    geomid = np.zeros(1, dtype=np.int32)
    down = np.array([0.0, 0.0, -1.0])
    heights = []
    for x, y in xy_world:
        dist = mujoco.mj_ray(model, data, np.array([x, y, probe_top_z]), down, groups, 1, -1, geomid)
        if dist >= 0.0:
            heights.append(probe_top_z - dist)
    if not heights:
        raise WorldError(f"no ground under the crawler start pose (vertical rays from z={probe_top_z} m "
                         f"at {np.round(xy_world, 2).tolist()} hit nothing); pass z explicitly")
    return max(heights)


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
    c, s = math.cos(yaw), math.sin(yaw)
    if z is None:
        local = np.array([[0.0, 0.0], [0.5925, 0.3825], [0.5925, -0.3825],
                          [-0.5925, 0.3825], [-0.5925, -0.3825]])
        xy_world = np.array([x, y]) + local @ np.array([[c, s], [-s, c]])
        z = _ground_height(spec, xy_world, probe_top_z) + _GROUND_DROP_M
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


# -------------------------------------------------------------------- route control

#: Corner cut / lookahead of pure pursuit on a polyline corner, by turn angle (deg); measured
#: with an ideal unicycle at constant speed and lookahead (as tests/sim/test_robot.py::_unicycle).
_CORNER_CUT_PER_LOOKAHEAD = (np.array([0.0, 20.0, 45.0, 60.0, 90.0, 120.0, 150.0, 180.0]),
                             np.array([0.0, 0.067, 0.141, 0.176, 0.213, 0.245, 0.45, 0.6]))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def distance_to_polyline(xy: np.ndarray, waypoints: np.ndarray) -> np.ndarray:
    """Distance of each of the (N, 2) points ``xy`` to the polyline ``waypoints`` (M, 2)."""
    xy = np.atleast_2d(np.asarray(xy, dtype=np.float64))[:, :2]
    w = np.asarray(waypoints, dtype=np.float64)
    a, b = w[:-1], w[1:]
    ab = b - a
    len2 = np.maximum((ab**2).sum(axis=1), 1e-18)
    t = np.clip(np.einsum("nmk,mk->nm", xy[:, None, :] - a[None], ab) / len2, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.sqrt(((xy[:, None, :] - closest) ** 2).sum(axis=2)).min(axis=1)


FIRST_TIE_M = 0.25


class RouteController:
    """Pure pursuit along a 2-D polyline with a speed profile; reads only the pose it is given.

    The lookahead point lies ``L`` metres of arc length ahead of the robot's projection on
    the route, ``L = clip(lookahead_gain_s * v, min_lookahead_m, lookahead_m)``
    (``min_lookahead_m`` defaults to min(0.35 m, lookahead_m)). The speed
    set-point ``speed_mps`` is limited by

    * the curvature of the pursuit arc (``max_lat_accel_mps2`` and ``max_yaw_rate``),
    * every corner: a corner of turn angle theta is taken with the lookahead whose corner
      cut (about 0.21 L at 90 deg, see ``_CORNER_CUT_PER_LOOKAHEAD``) is
      ``max_corner_cut_m``, at the speed that gives that lookahead and respects the
      lateral-acceleration and yaw-rate limits on the pursuit arc, from a
      constant-deceleration ramp to one lookahead before the corner until one after it,
    * the distance left to the final waypoint (the robot stops there), and
    * ``max_accel_mps2`` / ``max_decel_mps2`` on the commanded speed.

    When the lookahead point is more than ``pivot_angle_rad`` off the heading (a start
    facing away, a hairpin) the robot brakes and turns on the spot first.

    ``command(T_world_base, t)`` returns (v m/s, omega rad/s); ``done`` becomes True once
    the robot is within ``goal_tolerance_m`` of the final waypoint and stopped (speed
    estimated from the given poses). A start off the first segment is fine: the first
    call projects onto the whole route (the earliest segment within ``FIRST_TIE_M`` = 0.25 m
    of the nearest); later calls search forward from the last projection only, so closed
    loops (end = start) work.
    """

    def __init__(self, waypoints, speed_mps: float, lookahead_m: float = 1.0, *,
                 min_lookahead_m: float | None = None, lookahead_gain_s: float = 1.0,
                 max_accel_mps2: float = 0.4, max_decel_mps2: float = 0.6,
                 max_lat_accel_mps2: float = 0.4, max_yaw_rate: float = 1.0,
                 max_corner_cut_m: float = 0.08, pivot_angle_rad: float = math.radians(60.0),
                 pivot_gain: float = 2.0, goal_tolerance_m: float = 0.15,
                 stop_distance_m: float = 0.03, min_speed_mps: float = 0.05):
        w = np.asarray(waypoints, dtype=np.float64)
        if w.ndim != 2 or w.shape[1] != 2 or len(w) < 2 or not np.all(np.isfinite(w)):
            raise ConfigError(f"waypoints must be a finite (N >= 2, 2) array of x, y in metres, "
                              f"got shape {w.shape}")
        keep = np.concatenate([[True], np.linalg.norm(np.diff(w, axis=0), axis=1) > 1e-9])
        w = w[keep]
        if len(w) < 2:
            raise ConfigError("waypoints must contain at least two distinct points")
        if min_lookahead_m is None:
            min_lookahead_m = min(0.35, lookahead_m) if lookahead_m > 0 else 0.35
        if not (isinstance(lookahead_gain_s, (int, float)) and math.isfinite(lookahead_gain_s)
                and lookahead_gain_s >= 0):
            raise ConfigError(f"RouteController lookahead_gain_s must be >= 0 s, got {lookahead_gain_s!r}")
        positive = dict(speed_mps=speed_mps, lookahead_m=lookahead_m, min_lookahead_m=min_lookahead_m,
                        max_accel_mps2=max_accel_mps2, max_decel_mps2=max_decel_mps2,
                        max_lat_accel_mps2=max_lat_accel_mps2, max_yaw_rate=max_yaw_rate,
                        max_corner_cut_m=max_corner_cut_m, pivot_angle_rad=pivot_angle_rad,
                        goal_tolerance_m=goal_tolerance_m, min_speed_mps=min_speed_mps)
        for name, value in positive.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"RouteController {name} must be a positive number, got {value!r}")
        if min_lookahead_m > lookahead_m:
            raise ConfigError(f"min_lookahead_m ({min_lookahead_m}) must be <= lookahead_m ({lookahead_m})")
        if not 0 <= stop_distance_m < goal_tolerance_m:
            raise ConfigError(f"need 0 <= stop_distance_m < goal_tolerance_m, got {stop_distance_m}, "
                              f"{goal_tolerance_m}")
        self.waypoints = w
        self.speed_mps = float(speed_mps)
        self.lookahead_m = float(lookahead_m)
        self.min_lookahead_m = float(min_lookahead_m)
        self.lookahead_gain_s = float(lookahead_gain_s)
        self.max_accel_mps2 = float(max_accel_mps2)
        self.max_decel_mps2 = float(max_decel_mps2)
        self.max_lat_accel_mps2 = float(max_lat_accel_mps2)
        self.max_yaw_rate = float(max_yaw_rate)
        self.max_corner_cut_m = float(max_corner_cut_m)
        self.pivot_angle_rad = float(pivot_angle_rad)
        self.pivot_gain = float(pivot_gain)
        self.goal_tolerance_m = float(goal_tolerance_m)
        self.stop_distance_m = float(stop_distance_m)
        self.min_speed_mps = float(min_speed_mps)

        seg = np.diff(w, axis=0)
        self._seg_len = np.linalg.norm(seg, axis=1)
        self._seg_dir = seg / self._seg_len[:, None]
        self._s0 = np.concatenate([[0.0], np.cumsum(self._seg_len)])  # arc length at each vertex
        self.length_m = float(self._s0[-1])
        corners = []
        for k in range(1, len(w) - 1):
            h0 = math.atan2(self._seg_dir[k - 1, 1], self._seg_dir[k - 1, 0])
            h1 = math.atan2(self._seg_dir[k, 1], self._seg_dir[k, 0])
            theta = abs(_wrap(h1 - h0))
            if theta < math.radians(1.0):
                continue
            corners.append((self._s0[k], *self._corner(theta)))
        self._corners = np.array(corners, dtype=np.float64).reshape(-1, 3)  # s, speed, lookahead

        self._seg: int | None = None  # segment of the last projection
        self._s = 0.0                 # arc length of the last projection
        self._v = 0.0                 # last commanded speed
        self._t: float | None = None
        self._p: np.ndarray | None = None
        self._speed_est = 0.0
        self._stopping = False
        self.done = False
        self.pivoting = False
        self.cross_track_m = 0.0      # distance to the route at the last command

    def _lookahead(self, v: float) -> float:
        return float(np.clip(self.lookahead_gain_s * v, self.min_lookahead_m, self.lookahead_m))

    def _corner(self, theta: float) -> tuple[float, float]:
        """(speed, lookahead) for a corner of turn angle ``theta`` (rad) with a bounded cut."""
        ratio = float(np.interp(math.degrees(theta), *_CORNER_CUT_PER_LOOKAHEAD))
        L = float(np.clip(self.max_corner_cut_m / ratio, self.min_lookahead_m, self.lookahead_m))
        radius = L / (2.0 * math.sin(min(theta, math.pi) / 2.0))  # tightest pursuit arc
        v = min(self.speed_mps, math.sqrt(self.max_lat_accel_mps2 * radius), self.max_yaw_rate * radius)
        if self.lookahead_gain_s > 0.0:
            v = min(v, L / self.lookahead_gain_s)
        return max(v, self.min_speed_mps), L

    # -- geometry
    def _project(self, p: np.ndarray) -> None:
        if self._seg is None:
            candidates = range(len(self._seg_len))
        else:
            hi = int(np.searchsorted(self._s0, self._s + max(2.0 * self.lookahead_m, 1.0), side="right"))
            candidates = range(self._seg, min(hi, len(self._seg_len)))
        best_d, best_k, best_s = math.inf, self._seg or 0, self._s
        found = []
        for k in candidates:
            u = float(np.clip((p - self.waypoints[k]) @ self._seg_dir[k], 0.0, self._seg_len[k]))
            s = self._s0[k] + u
            if self._seg is not None and s < self._s - 0.05:
                continue
            d = float(np.linalg.norm(p - (self.waypoints[k] + u * self._seg_dir[k])))
            found.append((d, k, s))
            if d < best_d - 1e-9:
                best_d, best_k, best_s = d, k, s
        if self._seg is None and found:
            # First projection: a closed route's start touches both its first and last segment;
            # take the earliest segment within FIRST_TIE_M of the nearest (a robot that crept
            # 1 mm towards the last leg must not start "done").
            best_d, best_k, best_s = next(f for f in found if f[0] <= best_d + FIRST_TIE_M)
        if math.isinf(best_d):
            best_d = float(np.linalg.norm(p - self._point_at(self._s)))
        self.cross_track_m, self._seg = best_d, best_k
        self._s = best_s if self._t is None else max(best_s, self._s)

    def _point_at(self, s: float) -> np.ndarray:
        if s >= self.length_m:  # beyond the end: extend the last segment, so the pursuit stays straight
            return self.waypoints[-1] + (s - self.length_m) * self._seg_dir[-1]
        k = int(np.clip(np.searchsorted(self._s0, s, side="right") - 1, 0, len(self._seg_len) - 1))
        return self.waypoints[k] + (s - self._s0[k]) * self._seg_dir[k]

    @property
    def progress_m(self) -> float:
        """Arc length of the robot's projection on the route, metres."""
        return self._s

    @property
    def remaining_m(self) -> float:
        """Arc length left to the final waypoint, metres."""
        return max(self.length_m - self._s, 0.0)

    # -- control
    def command(self, T_world_base: np.ndarray, t: float) -> tuple[float, float]:
        """(v m/s, omega rad/s) for the base pose ``T_world_base`` (4x4) at time ``t`` (s)."""
        T = np.asarray(T_world_base, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ConfigError(f"T_world_base must be a finite 4x4 pose, got shape {T.shape}")
        p = T[:2, 3].copy()
        heading = math.atan2(T[1, 0], T[0, 0])
        dt = 0.0 if self._t is None else max(float(t) - self._t, 0.0)
        if dt > 0.0:
            inst = float(np.linalg.norm(p - self._p)) / dt
            self._speed_est += min(dt / 0.1, 1.0) * (inst - self._speed_est)
        self._project(p)
        self._t, self._p = float(t), p

        remaining = self.remaining_m
        if remaining <= self.stop_distance_m:
            self._stopping = True
        if self._stopping:
            self.pivoting = False
            self._v = max(self._v - 2.0 * self.max_decel_mps2 * dt, 0.0)
            goal_dist = float(np.linalg.norm(p - self.waypoints[-1]))
            if self._v == 0.0 and self._speed_est < 0.02 and goal_dist <= self.goal_tolerance_m:
                self.done = True
            return self._v, 0.0

        # Pure pursuit: lookahead point and the curvature of the arc through it.
        target = self._point_at(self._s + self._lookahead(self._v))
        dx, dy = target - p
        c, s = math.cos(heading), math.sin(heading)
        x_r, y_r = c * dx + s * dy, -s * dx + c * dy
        alpha = math.atan2(y_r, x_r)
        kappa = 2.0 * math.sin(alpha) / max(math.hypot(x_r, y_r), 1e-6)

        if abs(alpha) > self.pivot_angle_rad or (self.pivoting and abs(alpha) > 0.1):
            # Turn on the spot: brake first, then rotate towards the lookahead point.
            self.pivoting = True
            self._v = max(self._v - self.max_decel_mps2 * dt, 0.0)
            if self._v > 0.0:
                return self._v, float(np.clip(self._v * kappa, -self.max_yaw_rate, self.max_yaw_rate))
            return 0.0, float(np.clip(self.pivot_gain * alpha, -self.max_yaw_rate, self.max_yaw_rate))
        self.pivoting = False

        v_target = self.speed_mps
        if abs(kappa) > 1e-9:
            v_target = min(v_target, math.sqrt(self.max_lat_accel_mps2 / abs(kappa)),
                           self.max_yaw_rate / abs(kappa))
        # Ramps down to each corner ahead and to the goal, planned with the (smaller)
        # acceleration limit so the deceleration limit never cuts them short.
        a = min(self.max_accel_mps2, self.max_decel_mps2)
        if len(self._corners):
            # A corner holds its speed from one corner lookahead before it (where the pursuit
            # starts turning) to one after it, with a braking ramp before that zone.
            near = self._corners[self._corners[:, 0] + self._corners[:, 2] > self._s]
            if len(near):
                to_go = np.maximum(near[:, 0] - near[:, 2] - self._s, 0.0)
                v_target = min(v_target, float(np.min(np.sqrt(near[:, 1] ** 2 + 2.0 * a * to_go))))
        v_target = min(v_target, math.sqrt(2.0 * a * max(remaining - self.stop_distance_m, 0.0)))
        v_target = max(v_target, self.min_speed_mps)
        if v_target > self._v:
            self._v = min(v_target, self._v + self.max_accel_mps2 * dt)
        else:
            self._v = max(v_target, self._v - self.max_decel_mps2 * dt)
        omega = float(np.clip(self._v * kappa, -self.max_yaw_rate, self.max_yaw_rate))
        return self._v, omega
