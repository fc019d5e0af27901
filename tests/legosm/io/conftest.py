"""Synthetic data for the legosm.io tests: random scans, SE(3) trajectories, small sequences."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from legosm.io.sequence import SequenceWriter
from legosm.sensors import sensor_preset
from legosm.types import Trajectory, make_scan


def random_scan(rng: np.random.Generator, n: int) -> np.ndarray:
    xyz = rng.normal(size=(n, 3)) * np.array([20.0, 20.0, 2.0])
    return make_scan(xyz, intensity=rng.random(n), ring=rng.integers(0, 16, n), time=rng.random(n) * 0.1)


def random_trajectory(rng: np.random.Generator, n: int, t0: float = 0.0) -> Trajectory:
    stamps = t0 + np.cumsum(rng.uniform(0.05, 0.15, n))
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.random(n, random_state=int(rng.integers(1 << 31))).as_matrix()
    poses[:, :3, 3] = rng.normal(size=(n, 3)) * 100.0
    return Trajectory(stamps, poses)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def make_trajectory(rng):
    """Factory: a random SE(3) Trajectory of n poses starting after t0 seconds."""
    return lambda n, t0=0.0: random_trajectory(rng, n, t0)


@pytest.fixture
def make_scan_random(rng):
    """Factory: a random Scan of n points."""
    return lambda n: random_scan(rng, n)


@pytest.fixture
def vlp16():
    return sensor_preset("vlp16")


@pytest.fixture
def make_sequence(tmp_path, rng, vlp16):
    """Factory: write a small sequence folder and return (path, scans, trajectory, labels)."""

    def make(name="seq", n=4, points=(300, 0, 500, 200), labels=True, gt=True, objects=True):
        traj = random_trajectory(rng, n)
        scans = [random_scan(rng, points[i % len(points)]) for i in range(n)]
        labs = [rng.integers(-1, 3, len(s)).astype(np.int64) for s in scans]
        path = tmp_path / name
        with SequenceWriter(path, vlp16, {"world": "box_room", "scenario": "unit", "seed": 7}) as w:
            for i in range(n):
                w.add(scans[i], traj.stamps[i], traj.poses[i] if gt else None, labs[i] if labels else None)
            if objects:
                w.set_objects({0: {"name": "floor", "class": "ground"}, 1: {"name": "wall", "class": "static"},
                               2: {"name": "walker", "class": "dynamic"}})
        return path, scans, traj, labs

    return make
