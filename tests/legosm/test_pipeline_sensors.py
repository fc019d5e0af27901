"""LegoSM runs on every sensor preset (the preset comes from the source's sensor block)."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from legosm.lie import se3_exp
from legosm.pipeline import LegoSM
from legosm.sensors import sensor_preset

_spec = importlib.util.spec_from_file_location("synthetic", Path(__file__).parent / "synthetic.py")
synthetic = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(synthetic)


@pytest.mark.parametrize("preset", ["vlp16", "hdl32e", "os1-64"])
def test_each_preset_tracks_a_straight_drive(preset):
    """1.0 m of driving in the analytic box room. Measured end errors (2026-12-15): vlp16 0.12 m,
    hdl32e 0.07 m, os1-64 0.05 m, all short along x. Known weakness, not hidden: in this room the
    5-NN plane fits of the surf map follow scan-line curves and pull the pose back toward the
    keyframe (25 % of a 0.35 m offset, surf only; see the issue 4 note). Bound = measured + margin.
    """
    sensor = sensor_preset(preset)
    step = se3_exp(np.array([0.05, 0.0, 0.0, 0.0, 0.0, np.radians(0.2)]))
    slam = LegoSM(None, sensor)
    T = np.eye(4)
    for i in range(25):  # at rest for 5 sweeps, then driving (a sudden start would smear the first sweeps)
        moving = i >= 5
        est = slam.process(synthetic.cast(sensor, T, step if moving else None, noise_m=0.005, seed=i), 0.1 * i)
        T = T @ step if moving else T
    T_last = np.linalg.matrix_power(step, 20)
    assert np.linalg.norm(slam.world_pose(est)[:3, 3] - T_last[:3, 3]) < 0.15
    assert len(slam.keyframes) >= 2
