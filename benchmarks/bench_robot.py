"""Speed and capability benchmark of the crawler robot (worlds/robots/crawler.xml).

    .venv/bin/python benchmarks/bench_robot.py            # full table, ~1 min
    .venv/bin/python benchmarks/bench_robot.py --quick    # physics cost only

Prints the mj_step cost on flat ground (and the real-time factor of the physics alone),
step and slope climbing, speed-bump pitching, the skid-steer ICR factor and square-route
tracking. Everything is driven through physics (wheel speeds / twists + mj_step).
"""
from __future__ import annotations

import argparse
import math
import time

import mujoco
import numpy as np

from legosm.polyline import distance_to_polyline
from sim.physics.control import RouteController
from sim.physics.robot import Crawler, CrawlerParams, add_crawler
from sim.physics.world import PHYSICS_TIMESTEP_S


def _floor():
    spec = mujoco.MjSpec()
    spec.option.timestep = PHYSICS_TIMESTEP_S
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[30, 30, 0.1])
    return spec


def _step_world(h, x_edge=1.0):
    spec = _floor()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[2, 2, h / 2], pos=[x_edge + 2, 0, h / 2])
    return spec


def _ramp_world(deg=30.0, x_foot=1.0, top=0.6):
    spec = _floor()
    a = math.radians(deg)
    L, th = top / math.sin(a), 0.1
    c = np.array([x_foot + 0.5 * L * math.cos(a), 0, 0.5 * L * math.sin(a)]) + th / 2 * np.array([math.sin(a), 0, -math.cos(a)])
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[L / 2, 2, th / 2], pos=c,
                            quat=[math.cos(-a / 2), 0, math.sin(-a / 2), 0])
    xc = x_foot + L * math.cos(a)
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[2, 2, top / 2], pos=[xc + 2, 0, top / 2])
    return spec, xc


def _bump_world(h=0.08, x=1.5, r=0.25):
    spec = _floor()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, 2, 0], pos=[x, 0, h - r],
                            quat=[math.cos(math.pi / 4), math.sin(math.pi / 4), 0, 0])
    return spec


def _make(spec, params=None, **kw):
    add_crawler(spec, kw.get("x", 0.0), kw.get("y", 0.0), kw.get("yaw", 0.0), params)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data, Crawler(model, data, params=params)


def _elev(T):
    return math.degrees(math.asin(np.clip(T[2, 0], -1, 1)))


def bench_cost(reps=5, n=1000):
    model, data, robot = _make(_floor())
    rows = []
    for name, (v, w) in {"rest": (0, 0), "straight 1.0 m/s": (1.0, 0), "turn 0.5 m/s, 0.5 rad/s": (0.5, 0.5),
                         "pivot 1.0 rad/s": (0, 1.0)}.items():
        robot.set_twist(v, w)
        for _ in range(500):
            mujoco.mj_step(model, data)
        best = math.inf
        for _ in range(reps):
            t0 = time.perf_counter()
            for _ in range(n):
                mujoco.mj_step(model, data)
            best = min(best, (time.perf_counter() - t0) / n)
        rows.append((f"mj_step, flat, {name}", f"{best * 1e6:.0f} us  (RTF {PHYSICS_TIMESTEP_S / best:.0f}x, "
                                                 f"ncon {data.ncon}, nefc {data.nefc})"))
    rows.append(("model size", f"nq {model.nq}, nv {model.nv}, nu {model.nu}, neq {model.neq}, "
                               f"ngeom {model.ngeom}"))
    return rows


def bench_step(h, v, t_max=15.0):
    model, data, robot = _make(_step_world(h))
    robot.set_twist(v, 0.0)
    t_touch, pmax = None, 0.0
    front_x = 0.5925
    for _ in range(int(t_max / PHYSICS_TIMESTEP_S)):
        mujoco.mj_step(model, data)
        T = robot.T_world_base()
        pmax = max(pmax, _elev(T))
        if t_touch is None and T[0, 3] + front_x >= 1.0 - 0.01:
            t_touch = data.time
        if T[0, 3] > 1.7 and abs(_elev(T)) < 1.0 and T[2, 3] > h - 0.02:
            return data.time - t_touch, pmax
    return None, pmax


def bench_slope(v=0.5):
    """Seconds from the ramp foot to 0.6 m past the crest, and the creep (m/s) when holding on it."""
    spec, xc = _ramp_world()
    model, data, robot = _make(spec)
    robot.set_twist(v, 0.0)
    t_foot, creep, held = None, None, 0.0
    for _ in range(int(20 / PHYSICS_TIMESTEP_S)):
        mujoco.mj_step(model, data)
        T = robot.T_world_base()
        if t_foot is None and T[0, 3] + 0.5925 >= 1.0:
            t_foot = data.time
        if creep is None and T[0, 3] > 1.6:  # on the slope: hold still for 2.5 s
            robot.set_twist(0.0, 0.0)
            t_hold = data.time
            for _ in range(250):
                mujoco.mj_step(model, data)
            p0 = robot.T_world_base()[:3, 3].copy()
            for _ in range(1000):
                mujoco.mj_step(model, data)
            creep = float(np.linalg.norm(robot.T_world_base()[:3, 3] - p0)) / 2.0
            held = data.time - t_hold
            robot.set_twist(v, 0.0)
        if T[0, 3] > xc + 0.6:
            return data.time - t_foot - held, creep
    return None, creep


def bench_bump(v=0.6):
    model, data, robot = _make(_bump_world())
    robot.set_twist(v, 0.0)
    p = []
    while robot.T_world_base()[0, 3] < 2.9 and data.time < 10:
        mujoco.mj_step(model, data)
        p.append(_elev(robot.T_world_base()))
    return min(p), max(p)


def bench_icr():
    model, data, robot = _make(_floor(), CrawlerParams(track_separation_factor=1.0))
    out = []
    for dw in (3.0, 6.0):
        robot.set_wheel_speeds(-dw, dw)
        for _ in range(500):
            mujoco.mj_step(model, data)
        w = []
        for _ in range(500):
            mujoco.mj_step(model, data)
            w.append(robot.base_velocity()[1])
        ideal = dw * robot.wheel_radius_m / (robot.track_separation_m / 2)
        out.append(ideal / np.mean(w))
    return out


def bench_square(speed, side=6.0):
    wp = np.array([[0, 0], [side, 0], [side, side], [0, side], [0, 0]], float)
    model, data, robot = _make(_floor())
    route = RouteController(wp, speed)
    next_t, travelled, prev, err = 0.0, 0.0, robot.T_world_base()[:2, 3].copy(), []
    t0 = time.perf_counter()
    while not route.done and data.time < 120:
        if data.time >= next_t - 1e-9:
            robot.set_twist(*route.command(robot.T_world_base(), data.time))
            next_t += 0.02
        mujoco.mj_step(model, data)
        p = robot.T_world_base()[:2, 3].copy()
        travelled += np.linalg.norm(p - prev)
        prev = p
        if travelled > 1.0:
            err.append(distance_to_polyline(p, wp)[0])
    wall = time.perf_counter() - t0
    err = np.array(err)
    return data.time, err.max(), err.mean(), np.linalg.norm(prev - wp[-1]), data.time / wall


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="physics cost only")
    args = ap.parse_args(argv)
    rows = bench_cost()
    if not args.quick:
        for h in (0.15, 0.20, 0.22, 0.25):
            for v in (0.3, 0.6):
                t, pmax = bench_step(h, v)
                rows.append((f"step {h:.2f} m at {v} m/s", "FAILED" if t is None else
                             f"{t:.1f} s from touching the edge to level on top (nominal {(1.7 + 0.5925 - 1.0) / v:.1f} s),"
                             f" max nose-up {pmax:.0f} deg"))
        t, creep = bench_slope()
        rows.append(("30 deg slope at 0.5 m/s", "FAILED" if t is None else
                     f"{t:.1f} s from the foot to 0.6 m past the crest; holding on it creeps {creep * 1000:.0f} mm/s"))
        lo, hi = bench_bump()
        rows.append(("0.08 m speed bump at 0.6 m/s", f"pitch {lo:.1f} .. {hi:.1f} deg"))
        chi = bench_icr()
        rows.append(("skid-steer ICR factor (pivot)", ", ".join(f"{c:.2f}" for c in chi) + "  (track_separation_factor)"))
        for speed in (0.5, 1.0, 1.5):
            t, emax, emean, eend, rtf = bench_square(speed)
            rows.append((f"6 x 6 m square at {speed} m/s", f"{t:.1f} s, cross-track max {emax:.3f} m mean {emean:.3f} m, "
                                                           f"stop error {eend:.3f} m, RTF incl. control {rtf:.0f}x"))
    width = max(len(r[0]) for r in rows)
    for name, value in rows:
        print(f"{name:<{width}}  {value}")


if __name__ == "__main__":
    main()
