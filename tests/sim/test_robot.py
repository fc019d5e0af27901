"""Tests of the crawler robot (worlds/robots/crawler.xml, sim/physics/robot.py).

Every test builds a small world with MjSpec (a floor plane plus a step, a 30 deg ramp or a
speed bump), attaches the crawler and drives it through physics only: the test sets
wheel speeds / twists and calls mj_step, it never writes qpos.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from legosm.errors import ConfigError  # noqa: E402
from legosm.polyline import distance_to_polyline  # noqa: E402
from sim.physics.control import RouteController  # noqa: E402
from sim.physics.robot import CHASSIS_TOP_Z_M, Crawler, CrawlerParams, add_crawler  # noqa: E402
from sim.physics.world import PHYSICS_TIMESTEP_S  # noqa: E402

DT = PHYSICS_TIMESTEP_S


# ------------------------------------------------------------------ test worlds

def _floor() -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.option.timestep = DT
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[30, 30, 0.1])
    return spec


def _step_world(height: float, x_edge: float) -> mujoco.MjSpec:
    spec = _floor()
    spec.worldbody.add_geom(name="step", type=mujoco.mjtGeom.mjGEOM_BOX, size=[2.0, 2.0, height / 2],
                            pos=[x_edge + 2.0, 0.0, height / 2])
    return spec


def _ramp_world(slope_deg: float, x_foot: float, top_z: float) -> tuple[mujoco.MjSpec, float]:
    """A ramp (rotated box) from (x_foot, 0) up to top_z, then a flat top; returns x of the crest."""
    spec = _floor()
    a = math.radians(slope_deg)
    length, thick = top_z / math.sin(a), 0.1
    centre = (np.array([x_foot + 0.5 * length * math.cos(a), 0.0, 0.5 * length * math.sin(a)])
              + 0.5 * thick * np.array([math.sin(a), 0.0, -math.cos(a)]))
    spec.worldbody.add_geom(name="ramp", type=mujoco.mjtGeom.mjGEOM_BOX, size=[length / 2, 2.0, thick / 2],
                            pos=centre, quat=[math.cos(-a / 2), 0.0, math.sin(-a / 2), 0.0])
    x_crest = x_foot + length * math.cos(a)
    spec.worldbody.add_geom(name="top", type=mujoco.mjtGeom.mjGEOM_BOX, size=[2.0, 2.0, top_z / 2],
                            pos=[x_crest + 2.0, 0.0, top_z / 2])
    return spec, x_crest


def _bump_world(height: float, x_bump: float, radius: float = 0.25) -> mujoco.MjSpec:
    """A round speed bump: a cylinder across the path, ``height`` above the floor."""
    spec = _floor()
    spec.worldbody.add_geom(name="bump", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[radius, 2.0, 0.0],
                            pos=[x_bump, 0.0, height - radius],
                            quat=[math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0])
    return spec


def _make(spec, x=0.0, y=0.0, yaw=0.0, params=None, z=None):
    add_crawler(spec, x, y, yaw, params, z=z)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data, Crawler(model, data, params=params)


def _elevation_deg(T: np.ndarray) -> float:
    """Angle of the body x axis above the horizontal (nose up > 0)."""
    return math.degrees(math.asin(np.clip(T[2, 0], -1.0, 1.0)))


def _roll_deg(T: np.ndarray) -> float:
    return math.degrees(math.asin(np.clip(T[2, 1], -1.0, 1.0)))


def _run(model, data, seconds: float, until=None) -> float:
    """Step the physics for ``seconds`` or until ``until()`` is true; returns the time used."""
    t0 = data.time
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, data)
        if until is not None and until():
            break
    return data.time - t0


# ------------------------------------------------------------------ model checks

def test_model_geometry_mass_and_collision_groups():
    model, data, robot = _make(_floor(), z=0.0)
    assert robot.mass_kg == pytest.approx(120.0, abs=0.5)
    assert robot.track_separation_m == pytest.approx(0.615)
    assert robot.wheel_radius_m == pytest.approx(0.125)
    assert len(robot.left_actuator_ids) >= 5 and len(robot.left_actuator_ids) == len(robot.right_actuator_ids)
    ids = robot.geom_ids
    assert np.all(model.geom_group[ids] == 3)
    # Robot geoms collide with the default world geoms (contype = conaffinity = 1) ...
    assert np.all((model.geom_contype[ids] & 1) | (model.geom_conaffinity[ids] & 1))
    # ... and never with each other.
    ct, ca = model.geom_contype[ids], model.geom_conaffinity[ids]
    assert not np.any((ct[:, None] & ca[None, :]) | (ca[:, None] & ct[None, :]))
    # Overall size against the paper (1185 x 765 x 395 mm, 200 mm clearance), from the
    # world-frame extents of the boxes and ellipsoids at the start pose (base at z = 0).
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for g in ids:
        gtype = model.geom_type[g]
        if gtype in (int(mujoco.mjtGeom.mjGEOM_BOX), int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)):
            half = np.abs(data.geom_xmat[g].reshape(3, 3)) @ model.geom_size[g]
            lo, hi = np.minimum(lo, data.geom_xpos[g] - half), np.maximum(hi, data.geom_xpos[g] + half)
    np.testing.assert_allclose(hi[:2] - lo[:2], [1.185, 0.765], atol=2e-3)
    assert lo[2] == pytest.approx(0.0, abs=2e-3)
    hull = model.geom("crawler/hull").id
    assert data.geom_xpos[hull][2] - model.geom_size[hull][2] == pytest.approx(0.200, abs=1e-6)
    assert data.geom_xpos[hull][2] + model.geom_size[hull][2] == pytest.approx(CHASSIS_TOP_Z_M, abs=1e-6)
    # The robot's solver options were copied onto the world.
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert model.opt.timestep == DT


@pytest.mark.parametrize("apply_options", [True, False])
def test_attach_reports_no_option_conflicts(apply_options):
    spec = _floor()
    spec.option.impratio = 3.0  # a world with its own solver settings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        add_crawler(spec, 0.0, 0.0, 0.0, apply_options=apply_options)
        model = spec.compile()
    assert not [w for w in caught if "conflict" in str(w.message).lower()]
    assert model.opt.impratio == (1.0 if apply_options else 3.0)


def test_params_are_validated():
    with pytest.raises(ConfigError, match="lidar_height_m"):
        CrawlerParams(lidar_height_m=-0.1)
    with pytest.raises(ConfigError, match="max_speed_mps"):
        CrawlerParams(max_speed_mps=float("nan"))
    with pytest.raises(ConfigError, match="waypoints"):
        RouteController(np.zeros((1, 2)), speed_mps=1.0)
    with pytest.raises(ConfigError, match="speed_mps"):
        RouteController([[0, 0], [1, 0]], speed_mps=0.0)


# ------------------------------------------------------------------ standing, frames

@pytest.mark.parametrize("lidar_height_m", [0.35, 0.6])
def test_lidar_height_on_flat_ground(lidar_height_m):
    params = CrawlerParams(lidar_height_m=lidar_height_m)
    model, data, robot = _make(_floor(), x=1.0, y=-2.0, yaw=0.7, params=params)
    _run(model, data, 0.6)
    T = robot.T_world_lidar()
    assert T[2, 3] == pytest.approx(CHASSIS_TOP_Z_M + lidar_height_m, abs=0.01)
    # REP-103: the lidar frame has the body axes (x forward along the yaw, z up).
    np.testing.assert_allclose(T[:3, 0], [math.cos(0.7), math.sin(0.7), 0.0], atol=5e-3)
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, 1.0], atol=5e-3)
    np.testing.assert_allclose(robot.T_base_lidar()[:3, 3], [0.0, 0.0, CHASSIS_TOP_Z_M + lidar_height_m])
    # The base frame is on the ground-contact plane; it stays put when not driven.
    Tb = robot.T_world_base()
    np.testing.assert_allclose(Tb[:3, 3], [1.0, -2.0, 0.0], atol=5e-3)
    v, omega = robot.base_velocity()
    assert abs(v) < 0.01 and abs(omega) < 0.01


def test_start_height_found_on_a_platform():
    spec = _step_world(0.15, x_edge=-1.0)  # robot starts on the 0.15 m platform
    model, data, robot = _make(spec, x=0.5)
    assert robot.T_world_base()[2, 3] == pytest.approx(0.155, abs=1e-6)
    _run(model, data, 0.5)
    assert robot.T_world_base()[2, 3] == pytest.approx(0.15, abs=5e-3)


def test_twist_tracking_on_flat_ground():
    model, data, robot = _make(_floor())
    robot.set_twist(0.5, 0.0)
    _run(model, data, 1.5)
    v, omega = robot.base_velocity()
    assert v == pytest.approx(0.5, abs=0.02) and abs(omega) < 0.02
    robot.set_twist(0.0, 0.5)
    _run(model, data, 1.5)
    v, omega = robot.base_velocity()
    assert abs(v) < 0.03
    assert omega == pytest.approx(0.5, abs=0.06)  # skid slip: calibrated track_separation_factor
    robot.set_twist(5.0, 0.0)  # clipped to max_speed_mps
    left, right = data.ctrl[robot.left_actuator_ids[0]], data.ctrl[robot.right_actuator_ids[0]]
    assert left == right == pytest.approx(robot.params.max_speed_mps / robot.wheel_radius_m)


# ------------------------------------------------------------------ terrain

def test_climbs_a_150mm_step():
    model, data, robot = _make(_step_world(0.15, x_edge=1.0))
    _run(model, data, 0.2)
    z0 = robot.T_world_base()[2, 3]
    robot.set_twist(0.5, 0.0)
    pitch = []

    def on_top():
        T = robot.T_world_base()
        pitch.append(_elevation_deg(T))
        return T[0, 3] > 1.7 and abs(pitch[-1]) < 1.0

    t = _run(model, data, 6.0, until=on_top)
    T = robot.T_world_base()
    assert T[0, 3] > 1.7, f"stuck at x={T[0, 3]:.2f} after {t:.1f} s"
    assert T[2, 3] - z0 == pytest.approx(0.15, abs=0.01)
    assert max(pitch) > 5.0  # it really went over the edge nose-up
    assert abs(_roll_deg(T)) < 2.0


def test_climbs_a_30deg_slope():
    spec, x_crest = _ramp_world(30.0, x_foot=1.0, top_z=0.6)
    model, data, robot = _make(spec)
    robot.set_twist(0.5, 0.0)
    pitch = []

    def on_top():
        T = robot.T_world_base()
        pitch.append(_elevation_deg(T))
        return T[0, 3] > x_crest + 0.7

    t = _run(model, data, 9.0, until=on_top)
    T = robot.T_world_base()
    assert T[0, 3] > x_crest + 0.7, f"stuck at x={T[0, 3]:.2f}, z={T[2, 3]:.2f} after {t:.1f} s"
    assert T[2, 3] == pytest.approx(0.6, abs=0.01)
    assert max(pitch) == pytest.approx(30.0, abs=3.0)  # it was on the slope, not flying


def test_rocks_over_a_speed_bump():
    model, data, robot = _make(_bump_world(0.08, x_bump=1.5))
    robot.set_twist(0.6, 0.0)
    pitch, roll, z_lidar = [], [], []

    def past():
        T = robot.T_world_base()
        pitch.append(_elevation_deg(T))
        roll.append(_roll_deg(T))
        z_lidar.append(robot.T_world_lidar()[2, 3])
        return T[0, 3] > 2.9

    _run(model, data, 6.0, until=past)
    assert robot.T_world_base()[0, 3] > 2.9
    assert max(pitch) > 3.0 and min(pitch) < -3.0  # nose up onto the bump, nose down off it
    assert max(np.abs(roll)) < 1.0
    assert max(z_lidar) - min(z_lidar) > 0.02


def test_pushing_a_wall_stalls_without_climbing_it():
    spec = _floor()
    spec.worldbody.add_geom(name="wall", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 3.0, 1.0], pos=[1.5, 0.0, 1.0])
    model, data, robot = _make(spec)
    robot.set_twist(1.0, 0.0)
    _run(model, data, 3.0)
    T = robot.T_world_base()
    assert T[0, 3] == pytest.approx(1.4 - 0.5925, abs=0.02)  # bumper against the wall
    assert abs(_elevation_deg(T)) < 5.0 and T[2, 3] < 0.02
    assert np.all(np.isfinite(data.qpos))


# ------------------------------------------------------------------ route following

def test_follows_a_square_route_and_stops():
    side = 6.0
    waypoints = np.array([[0, 0], [side, 0], [side, side], [0, side], [0, 0]], dtype=float)
    model, data, robot = _make(_floor())
    route = RouteController(waypoints, speed_mps=1.0)
    control_dt, next_t = 0.02, 0.0
    travelled, prev, errors = 0.0, robot.T_world_base()[:2, 3].copy(), []
    while not route.done and data.time < 45.0:
        if data.time >= next_t - 1e-9:  # 50 Hz controller on the true pose
            robot.set_twist(*route.command(robot.T_world_base(), data.time))
            next_t += control_dt
        mujoco.mj_step(model, data)
        p = robot.T_world_base()[:2, 3].copy()
        travelled += float(np.linalg.norm(p - prev))
        prev = p
        if travelled > 1.0:
            errors.append(distance_to_polyline(p, waypoints)[0])
    assert route.done, f"not done after {data.time:.1f} s, {route.remaining_m:.2f} m left"
    assert max(errors) < 0.2
    assert np.linalg.norm(prev - waypoints[-1]) < 0.15
    assert travelled == pytest.approx(4 * side, rel=0.05)
    v, omega = robot.base_velocity()
    assert abs(v) < 0.02 and abs(omega) < 0.05


def _unicycle(route: RouteController, x, y, yaw, dt=0.02, t_max=120.0):
    """Drive an ideal unicycle with the controller (no physics); returns the xy path."""
    path, t = [(x, y)], 0.0
    while not route.done and t < t_max:
        T = np.eye(4)
        T[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
        T[:2, 3] = x, y
        v, omega = route.command(T, t)
        x, y, yaw, t = x + v * math.cos(yaw) * dt, y + v * math.sin(yaw) * dt, yaw + omega * dt, t + dt
        path.append((x, y))
    return np.array(path)


def test_route_controller_kinematics_start_off_route():
    waypoints = np.array([[0, 0], [8, 0], [8, 5], [2, 5]], dtype=float)
    # Start beside the second segment, facing away from it: pivot, join, finish the route.
    route = RouteController(waypoints, speed_mps=1.2)
    path = _unicycle(route, 9.0, 2.0, math.pi)
    assert route.done
    assert np.linalg.norm(path[-1] - waypoints[-1]) < 0.15
    joined = np.flatnonzero(distance_to_polyline(path, waypoints) < 0.05)[0]
    assert distance_to_polyline(path[joined:], waypoints).max() < 0.12
    assert route.remaining_m < 0.05
    # Speed limits: never faster than the set-point, accelerations bounded.
    speeds = np.linalg.norm(np.diff(path, axis=0), axis=1) / 0.02
    assert speeds.max() <= 1.2 + 1e-6
    assert np.abs(np.diff(speeds)).max() / 0.02 <= max(route.max_accel_mps2, route.max_decel_mps2) * 2.0 + 1e-6


def test_closed_route_start_next_to_the_last_leg_drives_the_whole_loop():
    """A robot that crept 1 mm towards a closed route's last leg still starts at the beginning."""
    square = np.array([[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]], dtype=float)
    route = RouteController(square, speed_mps=1.0)
    path = _unicycle(route, 0.0005, 0.001, 0.0, t_max=200.0)  # nearer the last leg (x = 0) than the first
    assert route.done
    length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    assert length > 18.0, f"drove only {length:.2f} m of the 20 m loop"
