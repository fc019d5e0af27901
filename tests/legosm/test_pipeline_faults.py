"""The pipeline through faults (issue 23), on the analytic box room with known motion: a blackout is bridged
(re-localised against the map, the blind poses interpolated), a gap of lost scans is crossed, a sideways bump is
followed, dust and multipath returns never reach the features."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from legosm.config import LegoSMConfig
from legosm.lie import se3_exp
from legosm.pipeline import LegoSM
from legosm.sensors import sensor_preset
from legosm.types import make_scan

_spec = importlib.util.spec_from_file_location("synthetic", Path(__file__).parent / "synthetic.py")
synthetic = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(synthetic)

V = sensor_preset("vlp16")
STEP = se3_exp(np.array([0.06, 0.0, 0.0, 0.0, 0.0, np.radians(0.5)]))  # per sweep: 0.6 m/s, 5 deg/s
START = np.eye(4)
START[:3, 3] = [-6.0, 0.0, 0.0]


TURN = se3_exp(np.array([0.09, 0.0, 0.0, 0.0, 0.0, np.radians(2.5)]))  # faster and turning: 0.9 m/s, 25 deg/s


def drive(n, bump_at=None, bump_m=0.0, turn=()):
    """True poses of n sweeps and the motion during each, with a lateral jump before sweep ``bump_at`` and the
    sweeps ``turn`` driven faster, turning (what a constant-velocity extrapolation misses)."""
    poses, motions, T = [], [], START.copy()
    for i in range(n):
        if i == bump_at:
            T = T @ se3_exp(np.array([0.0, bump_m, 0.0, 0.0, 0.0, 0.0]))
        poses.append(T.copy())
        motions.append(TURN if i in turn else STEP)
        T = T @ motions[-1]
    return poses, motions


def run(drove, empty=(), skip=(), dust=None, config=None):
    poses, motions = drove
    pipe = LegoSM(config, sensor=V)
    rng = np.random.default_rng(0)
    for i, T in enumerate(poses):
        if i in skip:
            continue
        scan = synthetic.cast(V, T, motions[i], noise_m=0.005, seed=i)
        if i in empty:
            scan = scan[:0]
        elif dust:
            n = dust
            az, el = rng.uniform(-np.pi, np.pi, n), np.deg2rad(rng.choice(V.elevations_deg, n))
            r = rng.uniform(1.2, 4.0, n)
            xyz = np.column_stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el)])
            ring = np.searchsorted(V.elevations_deg, np.rad2deg(el).round(3) - 1e-6)
            scan = np.concatenate([scan, make_scan(xyz, ring=ring, time=(az + np.pi) / (2 * np.pi) * 0.1)])
        pipe.process(scan, 0.1 * i)
    return pipe


def errors(pipe, drove, processed):
    poses = drove[0]
    traj = pipe.trajectory()
    true = np.stack([poses[i] for i in processed])
    T0 = START @ np.linalg.inv(traj.poses[0])  # outputs start at identity; the truth at START
    est = T0 @ traj.poses
    return np.linalg.norm(est[:, :3, 3] - true[:, :3, 3], axis=1)


def test_a_blackout_is_bridged_by_relocalisation():
    blind = set(range(15, 35))  # 2 s without a return while the robot speeds up and turns 50 deg
    poses = drive(50, turn=blind)
    pipe = run(poses, empty=blind)
    c = pipe.counters
    assert c["skipped_scans"] == 20 and c["gaps"] == 1 and c["gap_s"] == pytest.approx(2.1)
    assert c["relocalised"] == 1 and c["relocalise_failed"] == 0
    e = errors(pipe, poses, range(50))
    seen = [i for i in range(50) if i not in blind]
    assert e[seen].max() < 0.06, e.round(3)
    assert e[sorted(blind)].max() < 0.3, e.round(3)  # interpolated once the robot is found again (a 50 deg arc)
    assert pipe.estimates[35].relocalised and pipe.estimates[35].gap_s == pytest.approx(2.1)
    # without the gap handling (gated steps from the constant-velocity extrapolation) the robot is lost
    lost = run(poses, empty=blind, config=LegoSMConfig().with_overrides({"ingest": {"max_gap_s": 100.0}}))
    assert errors(lost, poses, range(50))[seen].max() > 1.0


def test_lost_scans_are_crossed():
    poses = drive(40, turn=set(range(12, 20)))
    kept = [i for i in range(40) if not 12 <= i < 20]  # 0.8 s of scans lost: the next one arrives 0.9 s on
    pipe = run(poses, skip=set(range(12, 20)))
    assert pipe.counters["gaps"] == 1 and pipe.counters["relocalised"] == 1
    assert errors(pipe, poses, kept).max() < 0.05


def test_a_sideways_bump_is_followed():
    poses = drive(40, bump_at=20, bump_m=0.35)
    pipe = run(poses)
    e = errors(pipe, poses, range(40))
    assert e[22:].max() < 0.05, e.round(3)
    assert pipe.counters["bumps_detected"] >= 1


def test_dust_never_reaches_the_features():
    poses = drive(30)
    clean, dusty = run(poses), run(poses, dust=400)
    assert dusty.counters["despeckled_points"] > 0.9 * 400 * 30
    assert errors(dusty, poses, range(30)).max() < 2 * max(errors(clean, poses, range(30)).max(), 0.01)
