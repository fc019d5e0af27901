"""PoseGraph (iSAM2 over keyframe poses) with known answers."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from legosm.backend import PoseGraph
from legosm.config import BackendConfig
from legosm.errors import GraphError
from legosm.types import se3, se3_inverse


def _random_increments(rng, n):
    """n small random SE(3) steps (~0.3 m, a few degrees)."""
    out = []
    for _ in range(n):
        R = Rotation.from_rotvec(rng.normal(0, 0.03, 3)).as_matrix()
        out.append(se3(R, rng.normal([0.3, 0, 0], 0.05)))
    return out


def _chain(T0, increments):
    poses = [np.asarray(T0, dtype=np.float64)]
    for D in increments:
        poses.append(poses[-1] @ D)
    return np.array(poses)


def _square(n_side=50, step_m=0.3, drift=np.eye(4)):
    """True and odometry poses around a square (4 sides of n_side steps, 90 deg left turns).

    The odometry composes each true step with ``drift`` (body frame), so its error grows along the chain.
    """
    turn = se3(Rotation.from_euler("z", np.pi / 2).as_matrix(), [step_m, 0, 0])
    straight = se3(None, [step_m, 0, 0])
    steps = [turn if i == n_side - 1 else straight for _ in range(4) for i in range(n_side)]
    return _chain(np.eye(4), steps), _chain(np.eye(4), [D @ drift for D in steps])


def _feed(pg, T_odo):
    """As the mapping does: the odometry increment applied to the latest estimate of the previous keyframe."""
    for k in range(len(T_odo)):
        T = T_odo[0] if k == 0 else pg.pose(k - 1) @ se3_inverse(T_odo[k - 1]) @ T_odo[k]
        pg.add_keyframe(k, T)
        pg.update()


def _rot_deg(R):
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))


def test_chain_of_exact_relative_poses_is_reproduced():
    rng = np.random.default_rng(0)
    T0 = se3(Rotation.from_euler("xyz", [0.1, -0.2, 1.0]).as_matrix(), [5.0, -2.0, 1.0])
    truth = _chain(T0, _random_increments(rng, 40))
    pg = PoseGraph(BackendConfig())
    for k, T in enumerate(truth):
        pg.add_keyframe(k, T)
        if k % 3 == 0:  # batches of 1 to 3 keyframes
            assert pg.update() is False
    pg.update()
    assert len(pg) == len(truth)
    est = pg.poses()
    assert est.shape == (len(truth), 4, 4)
    np.testing.assert_allclose(est, truth, atol=1e-6)
    np.testing.assert_allclose(pg.pose(17), truth[17], atol=1e-6)


def test_only_new_factors_are_sent_to_isam():
    pg = PoseGraph(BackendConfig())
    truth = _chain(np.eye(4), _random_increments(np.random.default_rng(1), 29))
    for k, T in enumerate(truth):
        pg.add_keyframe(k, T)
        pg.update()
        assert pg.n_factors == k + 1
        assert pg.isam.getFactorsUnsafe().size() == k + 1  # a resend would double the count
    pg.add_loop(29, 0, se3_inverse(truth[29]) @ truth[0], 0.01)
    assert pg.n_loops == 1 and pg.n_factors == 31
    assert pg.update() is True
    assert pg.isam.getFactorsUnsafe().size() == 31
    assert pg.update() is False  # nothing queued: no-op
    assert pg.isam.getFactorsUnsafe().size() == 31
    assert len(pg) == 30 and pg.n_loops == 1


def test_queued_keyframes_read_back_their_initial_value():
    truth = _chain(np.eye(4), _random_increments(np.random.default_rng(2), 5))
    pg = PoseGraph()
    for k in range(3):
        pg.add_keyframe(k, truth[k])
    pg.update()
    pg.add_keyframe(3, truth[3])
    np.testing.assert_allclose(pg.pose(3), truth[3])
    np.testing.assert_allclose(pg.poses(), truth[:4], atol=1e-6)
    with pytest.raises(IndexError):
        pg.pose(4)


def test_odometry_factor_uses_the_latest_estimate_of_the_previous_keyframe():
    """BetweenFactor(k-1, k, T_last^-1 T_k) with T_last the optimised pose of k-1, as LeGO-LOAM."""
    truth = _chain(np.eye(4), _random_increments(np.random.default_rng(3), 3))
    pg = PoseGraph()
    pg.add_keyframe(0, truth[0])
    pg.add_keyframe(1, truth[1])
    pg.update()
    T_last = pg.pose(1)
    T_new = T_last @ se3(None, [0.5, 0.0, 0.0])
    pg.add_keyframe(2, T_new)
    pg.update()
    factor = pg.isam.getFactorsUnsafe().at(2)
    np.testing.assert_allclose(factor.measured().matrix(), se3_inverse(T_last) @ T_new, atol=1e-9)


def test_loop_pulls_a_drifted_square_back_and_spreads_the_correction():
    """200 keyframes 0.3 m apart around a 15 m square; odometry drifts 0.02 deg of yaw per keyframe (0.73 m
    at the end). One loop factor (LeGO-LOAM's, no robust kernel) end -> start with the true relative pose."""
    drift = se3(Rotation.from_euler("z", np.deg2rad(0.02)).as_matrix())
    truth, odo = _square(drift=drift)
    n = len(truth) - 1
    assert np.allclose(truth[n], truth[0], atol=1e-9)
    pg = PoseGraph(BackendConfig(loop_robust="none"))
    _feed(pg, odo)
    before = pg.poses()
    err_before = np.linalg.norm(before[:, :3, 3] - truth[:, :3, 3], axis=1)
    assert err_before[n] > 0.7

    pg.add_loop(n, 0, se3_inverse(truth[n]) @ truth[0], variance=1e-4)
    assert pg.update() is True
    after = pg.poses()
    err_after = np.linalg.norm(after[:, :3, 3] - truth[:, :3, 3], axis=1)
    assert err_after[n] < 0.02  # the end is pulled back onto the start
    assert _rot_deg(se3_inverse(truth[n])[:3, :3] @ after[n][:3, :3]) < 1.0  # was 4 deg
    assert np.all(err_after <= err_before + 1e-6)  # every keyframe is at least as close to the truth ...
    assert err_after.max() < 0.2 * err_before.max()  # ... the worst by a factor of 5
    np.testing.assert_allclose(after[0], truth[0], atol=1e-6)  # the prior holds keyframe 0
    # The correction is spread over the chain (half-way round it is already a third of the end's)
    # and smooth: no jump between neighbouring keyframes.
    shift = np.linalg.norm(after[:, :3, 3] - before[:, :3, 3], axis=1)
    assert shift[n // 2] > 0.3 * shift[n]
    assert np.max(np.abs(np.diff(shift))) < 0.02


def test_cauchy_kernel_shrugs_off_a_wrong_loop():
    """With loop_robust='cauchy' a loop that is 5 m off barely moves an exact chain; without it, it does."""
    truth, _ = _square()
    n = len(truth) - 1
    wrong = se3_inverse(truth[n]) @ truth[0] @ se3(None, [5.0, 0.0, 0.0])
    moved = {}
    for robust in ("cauchy", "none"):
        pg = PoseGraph(BackendConfig(loop_robust=robust))
        _feed(pg, truth)
        pg.add_loop(n, 0, wrong, variance=0.01)
        pg.update()
        moved[robust] = np.linalg.norm(pg.poses()[:, :3, 3] - truth[:, :3, 3], axis=1).max()
    assert moved["cauchy"] < 0.02
    assert moved["none"] > 1.0


def test_keys_must_be_consecutive_and_inputs_valid():
    pg = PoseGraph()
    with pytest.raises(GraphError, match="consecutive"):
        pg.add_keyframe(1, np.eye(4))
    pg.add_keyframe(0, np.eye(4))
    with pytest.raises(GraphError, match="consecutive"):
        pg.add_keyframe(0, np.eye(4))
    with pytest.raises(GraphError, match="consecutive"):
        pg.add_keyframe(2, np.eye(4))
    with pytest.raises(GraphError, match="SE\\(3\\)"):
        pg.add_keyframe(1, np.full((4, 4), np.nan))
    with pytest.raises(GraphError, match="\\(4, 4\\)"):
        pg.add_keyframe(1, np.eye(3))
    pg.add_keyframe(1, se3(None, [1.0, 0, 0]))
    with pytest.raises(GraphError, match="not a keyframe"):
        pg.add_loop(1, 2, np.eye(4), 0.1)
    with pytest.raises(GraphError, match="different"):
        pg.add_loop(1, 1, np.eye(4), 0.1)
    with pytest.raises(GraphError, match="variance"):
        pg.add_loop(1, 0, np.eye(4), 0.0)
    assert len(pg) == 2 and pg.n_factors == 2 and pg.n_loops == 0
    assert pg.update() is False
    assert len(pg.poses()) == 2


def test_long_chain_with_lego_noise_stays_solvable():
    """400 keyframes 0.3 m apart in 3-D with the default (LeGO-LOAM) variances, then a loop: no
    IndeterminantLinearSystemException (GTSAM's default Cholesky raises near keyframe 180)."""
    rng = np.random.default_rng(4)
    truth = _chain(np.eye(4), _random_increments(rng, 399))
    pg = PoseGraph(BackendConfig())
    _feed(pg, truth)
    np.testing.assert_allclose(pg.poses(), truth, atol=1e-5)
    pg.add_loop(399, 0, se3_inverse(truth[399]) @ truth[0], 0.05)
    assert pg.update() is True
    np.testing.assert_allclose(pg.poses(), truth, atol=1e-4)
