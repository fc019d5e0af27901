"""LiDAR emulator against closed-form truth: ranges, angles, rolling sweep, backends, pedestrians."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import truncnorm

from legosm.types import scan_xyz, transform_points
from sim.bench.scenario import scenario_from_dict
from sim.bench.simulate import Simulation

ROOM = dict(x0=-4.0, x1=6.0, y0=-5.0, y1=3.0, z0=0.0, z1=3.0)  # worlds/calibration_room.py


def room_scenario(**lidar):
    return scenario_from_dict({"world": "calibration_room", "duration_s": 1.0, "lidar": lidar})


def ray_box_range(origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Distance from points inside the room along unit directions to the first wall/floor/ceiling."""
    lo = np.array([ROOM["x0"], ROOM["y0"], ROOM["z0"]])
    hi = np.array([ROOM["x1"], ROOM["y1"], ROOM["z1"]])
    with np.errstate(divide="ignore", invalid="ignore"):
        t_hi = (hi - origins) / dirs
        t_lo = (lo - origins) / dirs
    t = np.where(dirs > 0, t_hi, np.where(dirs < 0, t_lo, np.inf))
    return t.min(axis=1)


def world_rays(sim: Simulation, res):
    """Per point: origin and unit direction in the world at the point's firing time (truth)."""
    lidar = sim.lidar
    cols = np.rint(res.scan["time"] / (lidar.period / lidar.n_cols)).astype(int)
    pos, rot = res.column_pos, res.column_rot
    local = scan_xyz(res.scan)
    rng = np.linalg.norm(local, axis=1)
    d_local = local / rng[:, None]
    d_world = np.einsum("nij,nj->ni", rot[cols], d_local)
    return pos[cols], d_world, rng


@pytest.fixture(scope="module")
def room_sweep():
    sim = Simulation(room_scenario())
    sim.warmup()
    sim.sweep()
    return sim, sim.sweep()


def test_calibration_room_ranges_match_geometry(room_sweep):
    sim, res = room_sweep
    origins, dirs, measured = world_rays(sim, res)
    err = measured - ray_box_range(origins, dirs)
    sigma, clip = 0.01, 0.02
    model_std = truncnorm.std(-clip / sigma, clip / sigma, scale=sigma)  # 0.88 sigma
    assert np.all(np.abs(err) <= clip + 1e-4)
    ring = res.scan["ring"]
    assert set(np.unique(ring)) == set(range(16))
    for r in range(16):
        e = err[ring == r]
        assert len(e) > 1500, f"ring {r}: only {len(e)} returns"
        assert abs(e.mean()) < 0.002, f"ring {r}: mean error {e.mean():.4f} m"
        assert abs(e.std() - model_std) < 0.1 * model_std, f"ring {r}: std {e.std():.5f} vs {model_std:.5f}"


def test_calibration_room_angles_and_columns(room_sweep):
    sim, res = room_sweep
    xyz = scan_xyz(res.scan)
    elev = np.rad2deg(np.arctan2(xyz[:, 2], np.hypot(xyz[:, 0], xyz[:, 1])))
    expected = np.asarray(sim.lidar.sensor.elevations_deg)[res.scan["ring"]]
    assert np.max(np.abs(elev - expected)) < 0.05
    az = np.rad2deg(np.arctan2(xyz[:, 1], xyz[:, 0]))
    cols = np.unique(np.mod(np.rint(az / 0.2), 1800).astype(int))
    assert len(cols) == 1800


def test_time_field_matches_azimuth(room_sweep):
    sim, res = room_sweep
    xyz = scan_xyz(res.scan)
    t_az = sim.lidar.sensor.time_from_azimuth(np.arctan2(xyz[:, 1], xyz[:, 0]))
    dt = np.abs(t_az - res.scan["time"])
    dt = np.minimum(dt, sim.lidar.period - dt)  # the wrap at the scan start
    assert dt.max() < 1e-5
    assert res.scan["time"].min() >= 0 and res.scan["time"].max() < sim.lidar.period


def test_backends_agree():
    scans = []
    for backend in ("embree", "mujoco"):
        sim = Simulation(room_scenario(backend=backend, noise_sigma_m=0.0))
        sim.warmup(0.2)
        scans.append(sim.sweep().scan)
    a, b = scans
    assert len(a) == len(b)
    assert np.array_equal(a["ring"], b["ring"]) and np.array_equal(a["time"], b["time"])
    assert np.max(np.abs(scan_xyz(a) - scan_xyz(b))) < 2e-4


def _moving_sweeps(distortion: bool):
    sc = scenario_from_dict({
        "world": "calibration_room", "duration_s": 6.0,
        "robot": {"start": {"x": -3.0, "y": -1.0, "yaw_deg": 0.0}, "route": [[-3.0, -1.0], [5.5, -1.0]],
                  "speed_mps": 1.0},
        "lidar": {"noise_sigma_m": 0.0, "distortion": distortion},
    })
    sim = Simulation(sc)
    sim.warmup()
    t0 = sim.data.time
    while sim.data.time - t0 < 3.0:  # accelerate to the set-point
        sim.sweep()
    return sim, sim.sweep()


@pytest.mark.parametrize("distortion", [True, False])
def test_rolling_sweep_distance_driven(distortion):
    sim, res = _moving_sweeps(distortion)
    lidar = sim.lidar
    v, _ = sim.crawler.base_velocity()
    assert 0.9 < v < 1.1, f"robot not at 1 m/s ({v:.2f})"
    # Middle ring (elevation -1 deg) looks at the wall behind the robot in the first and last columns.
    ring = res.scan["ring"] == 7
    col = np.rint(res.scan["time"] / (lidar.period / lidar.n_cols)).astype(int)
    rng = np.linalg.norm(scan_xyz(res.scan), axis=1)
    first = rng[ring & (col == 0)][0]
    last = rng[ring & (col == lidar.n_cols - 1)][0]
    pos = res.column_pos[[0, lidar.n_cols - 1]]
    if distortion:
        driven = pos[1, 0] - pos[0, 0]  # the wall behind is x = const; the robot drives +x
        assert driven > 0.08
        cos_el = np.cos(np.deg2rad(lidar.sensor.elevations_deg[7]))
        assert abs((last - first) - driven / cos_el) < 2e-3
    else:
        assert abs(last - first) < 1e-3


def test_pedestrians_seen_labelled_and_moving():
    sc = scenario_from_dict({
        "world": "calibration_room", "duration_s": 1.0,
        "pedestrians": [{"path": [[2.0, -2.0], [2.0, 2.0]], "speed_mps": 1.2, "mode": "back_and_forth"}],
    })
    sim = Simulation(sc)
    sim.warmup()
    dynamic = [i for i, o in sim.world.objects.items() if o["class"] == "dynamic"]
    assert len(dynamic) == 1
    centroids = []
    for _ in range(5):
        res = sim.sweep()
        on_ped = np.isin(res.labels, dynamic)
        assert on_ped.sum() > 50, "pedestrian not seen"
        pts = transform_points(res.T_world_lidar, scan_xyz(res.scan[on_ped]))
        assert np.all(pts[:, 2] < 1.8) and np.all(np.abs(pts[:, 0] - 2.0) < 0.5)
        centroids.append(pts[:, :2].mean(axis=0))
    step = np.linalg.norm(np.diff(np.asarray(centroids), axis=0), axis=1)
    assert np.all(step > 0.05) and np.all(step < 0.25)  # ~1.2 m/s x 0.1 s


def test_robot_never_returns(room_sweep):
    sim, res = room_sweep
    assert np.all(res.labels >= 0)
    assert np.linalg.norm(scan_xyz(res.scan), axis=1).min() > 0.5


def test_analytic_primitives_equal_mujoco_rays():
    """The pedestrians' (and vehicles') exact ray-primitive code agrees with MuJoCo's own ray casting."""
    import mujoco

    from sim.sensor.lidar import ray_primitive_distance

    xml = """<mujoco><worldbody>
      <body pos="2 0.3 1.2" quat="0.9 0.1 0.3 0.2"><geom type="ellipsoid" size="0.13 0.21 0.3"/></body>
      <body pos="3 -0.4 0.5" quat="0.8 0.5 0.1 0.3"><geom type="capsule" size="0.07 0.4"/></body>
      <body pos="2.5 0.9 1.7"><geom type="sphere" size="0.1"/></body>
      <body pos="-3 -1 1.2" quat="0.95 0.05 0.1 0.28"><geom type="box" size="0.9 0.4 0.5"/></body>
    </worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rng = np.random.default_rng(1)
    origin = np.array([0.0, 0.0, 1.0])
    for g in range(m.ngeom):
        target = d.geom_xpos[g] + rng.normal(scale=0.7 * m.geom_rbound[g], size=(2000, 3))
        dirs = target - origin
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        dist = np.empty(len(dirs))
        gid = np.empty(len(dirs), dtype=np.int32)
        mujoco.mj_multiRay(m, d, origin, dirs.ravel(), None, 1, -1, gid, dist, None, len(dirs), 100.0)
        n = len(dirs)
        t = ray_primitive_distance(np.tile(origin, (n, 1)), dirs, np.full(n, m.geom_type[g]),
                                   np.tile(m.geom_size[g], (n, 1)), np.tile(d.geom_xpos[g], (n, 1)),
                                   np.tile(d.geom_xmat[g].reshape(3, 3), (n, 1, 1)))
        mine = np.isfinite(t)
        theirs = gid == g
        assert mine.sum() > 250 and np.array_equal(mine, theirs)
        assert np.max(np.abs(t[mine] - dist[theirs])) < 1e-9
