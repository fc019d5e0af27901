"""Our trajectory metrics equal evo's (GPL, used here only as the reference)."""
import numpy as np
import pytest

from legosm.lie import se3_exp
from legosm.metrics.trajectory import ate, end_drift, rpe
from legosm.types import Trajectory

evo = pytest.importorskip("evo")


def random_walk(n=200, seed=0, noise=0.0):
    rng = np.random.default_rng(seed)
    T, poses = np.eye(4), []
    for _ in range(n):
        xi = np.concatenate([rng.normal([0.1, 0, 0], 0.02), rng.normal(0, 0.02, 3)])
        if noise:
            xi = xi + rng.normal(0, noise, 6)
        T = T @ se3_exp(xi)
        poses.append(T)
    return Trajectory(np.arange(n) * 0.1, np.array(poses))


def to_evo(traj):
    from evo.core.trajectory import PoseTrajectory3D

    return PoseTrajectory3D(poses_se3=list(traj.poses), timestamps=traj.stamps)


def test_ate_and_rpe_equal_evo():
    from evo.core import metrics, sync  # noqa: F401
    from evo.core.metrics import PoseRelation, Unit

    gt = random_walk(seed=1)
    est = random_walk(seed=1, noise=0.003)
    moved = Trajectory(est.stamps, se3_exp(np.array([3.0, -2.0, 0.5, 0.1, 0.2, 1.0])) @ est.poses)
    ref, e = to_evo(gt), to_evo(moved)
    e_al = to_evo(moved)
    e_al.align(ref, correct_scale=False)
    ape = metrics.APE(PoseRelation.translation_part)
    ape.process_data((ref, e_al))
    ours = ate(gt, moved)
    st = ape.get_all_statistics()
    for k in ("rmse", "mean", "median", "std", "min", "max"):
        assert getattr(ours, k) == pytest.approx(st[k], abs=1e-6)
    ape_u = metrics.APE(PoseRelation.translation_part)
    ape_u.process_data((ref, e))
    assert ate(gt, moved, align=False).rmse == pytest.approx(ape_u.get_statistic(metrics.StatisticsType.rmse), abs=1e-6)
    for rel, idx, unit in ((PoseRelation.translation_part, 0, Unit.meters), (PoseRelation.rotation_angle_deg, 1, None)):
        r = metrics.RPE(rel, delta=1, delta_unit=Unit.frames, all_pairs=True)
        r.process_data((ref, e))
        assert rpe(gt, moved, 1)[idx].rmse == pytest.approx(r.get_statistic(metrics.StatisticsType.rmse), abs=1e-6)


def test_end_drift_of_a_rigidly_moved_trajectory_is_zero():
    gt = random_walk(seed=2)
    moved = Trajectory(gt.stamps, se3_exp(np.array([1.0, 2.0, 0.0, 0.0, 0.0, 0.5])) @ gt.poses)
    assert end_drift(gt, moved)[0] == pytest.approx(0.0, abs=1e-9)
