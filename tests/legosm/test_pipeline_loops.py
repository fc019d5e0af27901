"""LegoSM with Euclidean loop closure on a synthetic circuit of the box room (known truth)."""
import importlib.util
from pathlib import Path

import numpy as np

from legosm.config import LegoSMConfig
from legosm.lie import se3_exp
from legosm.metrics.trajectory import ate
from legosm.pipeline import LegoSM
from legosm.sensors import sensor_preset
from legosm.types import Trajectory

_spec = importlib.util.spec_from_file_location("synthetic", Path(__file__).parent / "synthetic.py")
synthetic = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(synthetic)

VLP16 = sensor_preset("vlp16")


def test_a_revisit_closes_a_loop_and_keeps_the_trajectory_accurate():
    """1.2 laps of a 2 m radius circle at 0.5 m/s; loops allowed after 12 s: at least one is accepted."""
    n, v, radius = 180, 0.5, 2.0
    step = se3_exp(np.array([v * 0.1, 0.0, 0.0, 0.0, 0.0, v * 0.1 / radius]))
    start = se3_exp(np.array([0.0, -radius, 0.0, 0.0, 0.0, 0.0]))
    cfg = LegoSMConfig().with_overrides({"loop": {"method": "euclidean", "euclidean": {"min_time_gap_s": 12.0}}})
    slam = LegoSM(cfg, VLP16)
    T, truth = start, []
    for i in range(n):
        slam.process(synthetic.cast(VLP16, T, step, noise_m=0.005, seed=i), 0.1 * i)
        truth.append(T)
        T = T @ step
    assert len(slam.loops) >= 1
    for scan_idx, lc in slam.loops:
        assert lc.method == "euclidean" and lc.fitness_m2 <= 0.3
        assert slam.keyframes[lc.query].stamp - slam.keyframes[lc.match].stamp > 12.0
    gt = Trajectory(np.arange(n) * 0.1, np.linalg.inv(start) @ np.array(truth))
    assert ate(gt, slam.trajectory()).rmse < 0.05


def test_detector_clouds_are_freed_far_behind_only():
    """Bounded memory: a keyframe's SegMatch cloud is freed once it is 3 windows of travel behind, never inside
    the window SegMatch segments (legosm.loops.segmatch.segments.local_map); kept when asked for."""
    from legosm.loops.segmatch.segments import local_map
    from legosm.pipeline import POINTS_RELEASE_WINDOWS
    from legosm.types import Keyframe

    cfg = LegoSMConfig().with_overrides({"loop": {"method": "segmatch"}})
    for keep, slam in ((False, LegoSM(cfg, "vlp16")), (True, LegoSM(cfg, "vlp16", keyframe_points_leaf_m=0.2))):
        window = cfg.loop.segmatch.window_m
        for k in range(600):  # 0.3 m apart along x: 180 m
            T = np.eye(4)
            T[0, 3] = 0.3 * k
            slam._add_keyframe(Keyframe(id=k, scan_index=k, stamp=0.1 * k, T_world_lidar=T,
                                        corner=np.zeros((0, 3), np.float32), surf=np.zeros((0, 3), np.float32),
                                        points=np.zeros((5, 3), np.float32)))
            _, used = local_map(slam.keyframes, cfg.loop.segmatch)
            assert all(slam.keyframes[i].points is not None for i in used)
        kept = [kf.points is not None for kf in slam.keyframes]
        if keep:
            assert all(kept)
        else:
            behind = 0.3 * (599 - np.arange(600))
            assert kept == list(behind <= POINTS_RELEASE_WINDOWS * window + 1e-6) and not all(kept)
