"""Peer odometry on the same scans, for comparison columns: KISS-ICP (Vizzo et al. 2023) and GenZ-ICP
(Lee et al. 2024, an ICP odometry for degenerate corridors: point-to-plane and point-to-point weighted by
the planarity of the map around each point).

A peer sees exactly what LegoSM sees (the sequence's scans, with per-point times for deskewing)
and nothing else. Its poses start at identity in its first lidar frame; :func:`run_peer`
anchors them at the given first pose (the bench passes the true first pose, as it does for
LegoSM), so both are in the world frame. Both run with their default configuration, deskew on,
the sensor's range limits. They are optional dependencies (``pip install kiss-icp genz-icp``, part
of the ``test`` and ``bench`` extras). GenZ-ICP's Python binding exposes no thread count; run it
with ``OMP_NUM_THREADS=1`` for a one-core figure (the bench's regressions do).
"""
from __future__ import annotations

import time

import numpy as np

from legosm.errors import LegosmError
from legosm.types import Trajectory, scan_xyz

__all__ = ["PEERS", "run_peer"]

PEERS = ("kiss-icp", "genz-icp")


def _odometry(name: str, seq):
    """The peer's odometry object with its default config, deskew on, the sensor's range limits, one thread."""
    try:
        if name == "kiss-icp":
            from kiss_icp.config import load_config
            from kiss_icp.kiss_icp import KissICP as Odometry
        else:
            from genz_icp.config import load_config
            from genz_icp.genz_icp import GenZICP as Odometry
    except ImportError:
        raise LegosmError(f"peer {name} is not installed (pip install {name})") from None
    cfg = load_config(None)
    cfg.data.deskew, cfg.data.max_range, cfg.data.min_range = True, seq.sensor.max_range_m, seq.sensor.min_range_m
    cfg.registration.max_num_threads = 1
    return Odometry(cfg)


def _poses(name: str, seq) -> list[np.ndarray]:
    odo = _odometry(name, seq)
    poses = []
    for i in range(len(seq)):
        s = seq[i]
        odo.register_frame(scan_xyz(s).astype(np.float64), s["time"].astype(np.float64) / seq.sensor.period_s)
        poses.append(np.array(odo.last_pose, dtype=np.float64))
    return poses


def run_peer(name: str, seq, initial_pose: np.ndarray | None = None) -> tuple[Trajectory, float]:
    """(trajectory T_world_lidar per scan, scans per second) of peer ``name`` on SequenceReader ``seq``."""
    if name not in PEERS:
        raise LegosmError(f"unknown peer {name!r}; peers: {', '.join(PEERS)}")
    t0 = time.perf_counter()
    poses = np.array(_poses(name, seq))
    sps = len(seq) / max(time.perf_counter() - t0, 1e-9)
    if initial_pose is not None:
        poses = np.asarray(initial_pose, dtype=np.float64) @ poses
    return Trajectory(np.asarray(seq.stamps, dtype=np.float64), poses), sps
