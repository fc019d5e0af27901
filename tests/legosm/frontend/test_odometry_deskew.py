"""Scan-to-scan odometry and deskew against analytic ray-cast scans with known motion."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from legosm.config import DeskewConfig, LegoSMConfig
from legosm.frontend import extract_features, ground_rows_for, mark_ground, project, segment
from legosm.frontend.deskew import deskew_points, motion_per_period, point_times
from legosm.frontend.odometry import ScanToScanOdometry, degeneracy_projection
from legosm.lie import se3_exp, se3_log
from legosm.sensors import sensor_preset
from legosm.types import scan_xyz

_spec = importlib.util.spec_from_file_location("synthetic", Path(__file__).parents[1] / "synthetic.py")
synthetic = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(synthetic)

VLP16 = sensor_preset("vlp16")
CFG = LegoSMConfig()
START = np.eye(4)


def frontend(scan, motion, cfg=None):
    """Sharp/flat (for the solve) and less-sharp/less-flat (reference) clouds, deskewed by ``motion``."""
    cfg = cfg or CFG
    img = project(scan, VLP16, cfg.projection)
    cloud = segment(img, mark_ground(img, VLP16, cfg.ground), ground_rows_for(VLP16, cfg.ground),
                    cfg.segmentation, VLP16)
    f = extract_features(cloud, cfg.features)
    d = lambda idx: deskew_points(cloud.xyz[idx], cloud.time_s[idx], motion, VLP16.period_s)  # noqa: E731
    lf = deskew_points(f.less_flat_xyz, f.less_flat_time_s, motion, VLP16.period_s)
    return (d(f.sharp), cloud.ring[f.sharp], d(f.flat), cloud.ring[f.flat],
            d(f.less_sharp), cloud.ring[f.less_sharp], lf, f.less_flat_ring, f.less_flat_ground)


def pose_error(T_est, T_true):
    e = se3_log(np.linalg.inv(T_true) @ T_est)
    return np.linalg.norm(e[:3]), np.degrees(np.linalg.norm(e[3:]))


@pytest.mark.parametrize("parallel_ratio, bound_m", [(0.02, 0.01), (0.008, 0.012)])
def test_odometry_recovers_a_known_motion(parallel_ratio, bound_m):
    """One sweep's motion (8 cm forward, 1 cm left, 0.4 deg yaw, small roll/pitch/z) within ~1 cm and 0.05 deg.

    Measured: 8.0 mm / 0.031 deg with LeGO-LOAM's grazing-beam ratio 0.02, limited by the edge step (a
    corner is sampled only every 0.2 deg of azimuth, 1.7 cm at 5 m); 10.2 mm / 0.028 deg with legosm's
    default 0.008, which drops a few corner points seen at grazing incidence here but removes the fake
    edges that stalled the narrow corridor (config.FeatureConfig.parallel_ratio). The same pair swept
    while moving (deskewed) gives 23 mm / 0.13 deg. Those are edges-only figures (LeGO-LOAM's step 2); with
    the wall planes (issue 17, as the pipeline runs it) 4.7 mm / 0.013 deg and 3.9 mm / 0.016 deg, from a
    zero guess with the default prior_weight 10 (2.6-3.4 mm at 0).
    """
    cfg = CFG.with_overrides({"features": {"parallel_ratio": parallel_ratio}})
    M = se3_exp(np.array([0.08, 0.01, 0.004, np.radians(0.05), np.radians(-0.05), np.radians(0.4)]))
    a = synthetic.cast(VLP16, START)
    b = synthetic.cast(VLP16, START @ M)
    fa, fb = frontend(a, np.eye(4), cfg), frontend(b, np.eye(4), cfg)
    odo = ScanToScanOdometry(cfg.odometry)
    odo.set_reference(*fa[4:])
    walls = fb[6][~fb[8]]  # the non-ground less-flat points, as the pipeline passes them (wall_planes)
    res = odo.register(fb[0], fb[2], T_guess=np.eye(4), wall_xyz=walls)
    assert res.ok
    dt, dr = pose_error(res.T_prev_cur, M)
    assert dt < bound_m and dr < 0.05, (dt, dr)


def test_odometry_without_reference_or_with_too_few_features_keeps_the_guess():
    odo = ScanToScanOdometry(CFG.odometry)
    guess = se3_exp(np.array([0.1, 0, 0, 0, 0, 0]))
    assert not odo.register(np.zeros((5, 3)), np.zeros((5, 3)), guess).ok
    odo.set_reference(np.zeros((3, 3)), np.zeros(3), np.zeros((3, 3)), np.zeros(3))
    res = odo.register(np.zeros((5, 3)), np.zeros((5, 3)), guess)
    assert not res.ok and np.allclose(res.T_prev_cur, guess)


def test_degeneracy_projection_removes_only_weak_directions():
    H = np.diag([1000.0, 500.0, 2.0])
    P, lam_min, degenerate = degeneracy_projection(H, threshold=10.0)
    assert degenerate and lam_min == pytest.approx(2.0)
    assert np.allclose(P, np.diag([1.0, 1.0, 0.0]))
    P, _, degenerate = degeneracy_projection(H, threshold=1.0)
    assert not degenerate and np.allclose(P, np.eye(3))


def _wall_planarity(xyz):
    """RMS distance (m) of points to their best-fit plane."""
    c = xyz - xyz.mean(0)
    return float(np.sqrt(np.linalg.eigvalsh(c.T @ c / len(c))[0]))


def test_deskew_restores_a_flat_wall():
    """A wall seen while driving 1.5 m/s and turning 40 deg/s is curved in the raw scan, flat once deskewed."""
    motion = se3_exp(np.array([0.15, 0.0, 0.0, 0.0, 0.0, np.radians(4.0)]))
    wall_only = (np.array([-1e3, -1e3, -1e3]), np.array([6.0, 1e3, 1e3]))  # the plane x = 6 in front
    scan = synthetic.cast(VLP16, START, motion, room=wall_only, boxes=[])
    xyz = scan_xyz(scan)
    front = np.abs(np.arctan2(xyz[:, 1], xyz[:, 0])) < np.radians(45.0)
    raw = _wall_planarity(xyz[front])
    fixed = deskew_points(xyz, scan["time"], motion, VLP16.period_s)[front]
    assert raw > 0.01  # 1.5 cm RMS off-plane in the raw sweep
    assert _wall_planarity(fixed) < 1e-6
    assert np.allclose(fixed[:, 0], 6.0, atol=1e-6)  # the wall in the frame at the stamp


def test_point_times_fall_back_to_azimuth_when_the_field_is_empty():
    scan = synthetic.cast(VLP16, START)
    t_true = scan["time"].astype(np.float64).copy()
    t, derived = point_times(scan, VLP16, DeskewConfig())
    assert not derived and np.array_equal(t, t_true)
    scan["time"] = 0.0
    t, derived = point_times(scan, VLP16, DeskewConfig())
    assert derived
    assert np.max(np.abs(t - t_true)) < VLP16.period_s / VLP16.columns + 1e-6


def test_motion_per_period_scales_a_motion_in_time():
    M = se3_exp(np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.1]))
    half = motion_per_period(M, dt_s=0.2, period_s=0.1)
    assert np.allclose(half @ half, M, atol=1e-12)
    assert np.allclose(motion_per_period(M, 0.0, 0.1), np.eye(4))


def test_lego_loam_step_scale_takes_five_percent_of_each_step():
    """LeGO-LOAM takes 5 % of each Gauss-Newton step (``odometry.step_scale`` 0.05): one iteration of the edge
    step moves the estimate exactly 0.05 of the full step's way (same correspondences, same Jacobian), and its
    25 damped iterations from a guess 10 cm off end closer to the truth than the guess."""
    from legosm.presets import preset_config

    cfg = preset_config("lego-loam")
    M = se3_exp(np.array([0.08, 0.01, 0.004, np.radians(0.05), np.radians(-0.05), np.radians(0.4)]))
    fa = frontend(synthetic.cast(VLP16, START), np.eye(4), cfg)
    fb = frontend(synthetic.cast(VLP16, START @ M), np.eye(4), cfg)
    guess = M @ se3_exp(np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0]))

    def moved(**update):
        odo = ScanToScanOdometry(cfg.odometry.model_copy(update=update))
        odo.set_reference(*fa[4:])
        return se3_log(np.linalg.inv(guess) @ odo.register(fb[0], fb[2], T_guess=guess, gate=False).T_prev_cur)

    full, damped = moved(max_iterations=1, step_scale=1.0), moved(max_iterations=1)
    assert np.linalg.norm(full[:3]) > 0.01
    np.testing.assert_allclose(damped, 0.05 * full, rtol=0.02, atol=5e-5)  # step 2 starts from step 1
    odo = ScanToScanOdometry(cfg.odometry)
    odo.set_reference(*fa[4:])
    res = odo.register(fb[0], fb[2], T_guess=guess, gate=False)
    assert pose_error(res.T_prev_cur, M)[0] < 0.5 * pose_error(guess, M)[0]
