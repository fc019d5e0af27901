"""The default config tracks a sensor that is already moving fast at its first scan (issue 18): no fixed
metre gate rejects the motion, the second scan gets its own pose, and the drive stays within the real-data goal
(end drift <= 1 % of the path)."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from legosm.config import LegoSMConfig
from legosm.lie import se3_exp
from legosm.pipeline import LegoSM
from legosm.sensors import sensor_preset

_spec = importlib.util.spec_from_file_location("synthetic", Path(__file__).parent / "synthetic.py")
synthetic = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(synthetic)


def _drive(speed_mps: float, scans: int, sensor: str = "vlp16"):
    spec = sensor_preset(sensor)
    room, boxes = synthetic.street(length_m=speed_mps * 0.1 * scans + 40.0)
    step = se3_exp(np.array([speed_mps * 0.1, 0.0, 0.0, 0.0, 0.0, np.radians(0.3)]))
    slam = LegoSM(LegoSMConfig().with_overrides({"maps": {"enabled": False}}, source="test"), spec)
    T, truth = np.eye(4), []
    for i in range(scans):
        slam.process(synthetic.cast(spec, T, step, room=room, boxes=boxes, noise_m=0.01, seed=i), 0.1 * i)
        truth.append(T.copy())
        T = T @ step
    truth = np.array(truth)
    est = slam.trajectory().poses
    path = float(np.sum(np.linalg.norm(np.diff(truth[:, :3, 3], axis=0), axis=1)))
    err = np.linalg.norm(est[:, :3, 3] - truth[:, :3, 3], axis=1)
    return slam, err, path


@pytest.mark.parametrize("speed_mps", [14.0, 30.0])
def test_drive_that_starts_at_speed(speed_mps):
    """Measured (2026-12-18, 30 scans, VLP-16): 14 m/s scan-1 error 0.072 m, end 0.316 m = 0.78 % of 40.6 m; 30 m/s
    0.239 m, 0.769 m = 0.88 % of 87.0 m. Before issue 18 the 0.3 m step gate rejected the steps silently and scan 1
    took scan 0's pose (scan-1 error 1.40 / 2.97 m, end 31.7 m = 78 % / 85.8 m = 99 %)."""
    slam, err, path = _drive(speed_mps, 30)
    assert slam.counters["rejected_odometry"] == 0 and slam.counters["rejected_mapping"] == 0
    assert err[1] < 0.1 * speed_mps * 0.1, "the second scan needs its own pose"
    assert err[-1] <= 0.01 * path, f"end error {err[-1]:.3f} m on a {path:.1f} m drive"


def test_dense_sensor_runs_on_32_rings():
    """A 64-beam HDL-64E is processed on every other ring (projection.max_rings 32) and still tracks (measured: end
    error 0.015 m = 0.15 % of 9.8 m)."""
    slam, err, path = _drive(14.0, 8, "hdl64e")
    assert slam.sensor.rings == 32 and slam.input_sensor.rings == 64
    assert err[-1] <= 0.01 * path
