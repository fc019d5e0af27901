"""Our trajectory metrics equal evo's (GPL, used here only as the reference)."""
import numpy as np
import pytest

from legosm.errors import TrajectoryError
from legosm.lie import se3_exp
from legosm.metrics.trajectory import (
    KITTI_LENGTHS_M,
    associate,
    ate,
    end_drift,
    kitti_odometry,
    length_deviation,
    rpe,
    trajectory_metrics,
)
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


# --------------------------------------------------------------------------- evo parity: APE and RPE

def corridor(n=600, rate_hz=10.0, seed=0, estimate=False):
    """A planar corridor drive: 1 m/s for 60 s (~60 m) with a 90 deg left turn over 5 s, pitch/roll wobble.

    ``estimate``: yaw drift growing as 1.5 deg * (t / T)^2, 0.5 % long steps, 1 cm / 0.05 deg noise, and the
    whole estimate expressed in a frame 2 m / 20 deg off (as a SLAM run started at identity).
    """
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    k = np.arange(n)
    t = k / rate_hz
    yaw_rate = np.where((k >= 250) & (k < 300), np.radians(90.0) / 50, 0.0)
    yaw = np.concatenate(([0.0], np.cumsum(yaw_rate)[:-1]))
    pitch, roll = np.radians(0.5) * np.sin(2 * np.pi * t / 3.0), np.radians(0.4) * np.sin(2 * np.pi * t / 4.3)
    step = np.full(n, 0.1)
    if estimate:
        yaw = yaw + np.radians(1.5) * (t / t[-1]) ** 2 + rng.normal(0, np.radians(0.05), n)
        pitch, roll = pitch + rng.normal(0, np.radians(0.05), n), roll + rng.normal(0, np.radians(0.05), n)
        step = step * 1.005 + rng.normal(0, 0.002, n)
    xyz = np.zeros((n, 3))
    xyz[1:, 0] = np.cumsum(step[:-1] * np.cos(yaw[:-1]))
    xyz[1:, 1] = np.cumsum(step[:-1] * np.sin(yaw[:-1]))
    if estimate:
        xyz += rng.normal(0, 0.01, (n, 3))
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.from_euler("ZYX", np.stack([yaw, pitch, roll], 1)).as_matrix()
    poses[:, :3, 3] = xyz
    if estimate:
        poses = se3_exp(np.array([2.0, -1.0, 0.1, 0.0, 0.0, np.radians(20.0)])) @ poses
    return Trajectory(t, poses)


def _datasets():
    walk_gt = random_walk(seed=3)
    walk_est = Trajectory(walk_gt.stamps, se3_exp(np.array([3.0, -2.0, 0.5, 0.1, 0.2, 1.0]))
                          @ random_walk(seed=3, noise=0.003).poses)
    return {"random_walk": (walk_gt, walk_est), "corridor": (corridor(), corridor(estimate=True))}


DATASETS = _datasets()
STATS = ("rmse", "mean", "median", "std", "min", "max")


@pytest.mark.parametrize("name", list(DATASETS))
def test_ape_aligned_and_unaligned_equal_evo(name):
    from evo.core import metrics
    from evo.core.metrics import PoseRelation

    gt, est = DATASETS[name]
    ref, e_al = to_evo(gt), to_evo(est)
    e_al.align(ref, correct_scale=False)
    for ours, e in ((ate(gt, est), e_al), (ate(gt, est, align=False), to_evo(est))):
        ape = metrics.APE(PoseRelation.translation_part)
        ape.process_data((ref, e))
        st = ape.get_all_statistics()
        for k in STATS:
            assert getattr(ours, k) == pytest.approx(st[k], abs=1e-6), k
        np.testing.assert_allclose(ours.errors, ape.error, rtol=0, atol=1e-6)


RPE_CASES = [  # (delta, our unit, evo unit name, all_pairs passed to both, pairs from reference)
    (1, "scans", "frames", True, False),
    (10, "scans", "frames", True, False),
    (10, "scans", "frames", False, False),
    (2.0, "m", "meters", None, False),  # None: each library's default (consecutive pairs)
    (5.0, "m", "meters", None, False),
    (2.0, "m", "meters", True, False),
    (5.0, "m", "meters", True, True),
]


@pytest.mark.parametrize("name", list(DATASETS))
@pytest.mark.parametrize("delta, unit, evo_unit, all_pairs, from_ref", RPE_CASES)
def test_rpe_equals_evo_pair_by_pair(name, delta, unit, evo_unit, all_pairs, from_ref):
    from evo.core import metrics
    from evo.core.metrics import PoseRelation, Unit

    gt, est = DATASETS[name]
    ours = rpe(gt, est, delta, unit, all_pairs, pairs_from_reference=from_ref)
    kw = {} if all_pairs is None else {"all_pairs": all_pairs}
    for rel, o in ((PoseRelation.translation_part, ours[0]), (PoseRelation.rotation_angle_deg, ours[1])):
        r = metrics.RPE(rel, delta=delta, delta_unit=Unit[evo_unit], pairs_from_reference=from_ref, **kw)
        r.process_data((to_evo(gt), to_evo(est)))
        assert len(o.errors) == len(r.error)  # the same pairs ...
        np.testing.assert_allclose(o.errors, r.error, rtol=0, atol=1e-6)  # ... in the same order
        st = r.get_all_statistics()
        for k in STATS:
            assert getattr(o, k) == pytest.approx(st[k], abs=1e-6), k


def test_rpe_metres_with_a_stop_and_a_too_large_delta():
    """Zero-length steps (the robot waits) tie path distances; evo's argmin keeps the first pose of a tie."""
    from evo.core import metrics
    from evo.core.metrics import PoseRelation, Unit

    gt, est = DATASETS["corridor"]
    keep = np.r_[np.arange(300), np.full(40, 299), np.arange(300, 600)]
    stamps = np.arange(len(keep)) * 0.1
    gt, est = Trajectory(stamps, gt.poses[keep]), Trajectory(stamps, est.poses[keep])
    for all_pairs in (False, True):
        r = metrics.RPE(PoseRelation.translation_part, delta=3.0, delta_unit=Unit.meters, all_pairs=all_pairs)
        r.process_data((to_evo(gt), to_evo(est)))
        np.testing.assert_allclose(rpe(gt, est, 3.0, "m", all_pairs)[0].errors, r.error, rtol=0, atol=1e-6)
    with pytest.raises(TrajectoryError, match="no pose pair"):
        rpe(gt, est, 500.0, "m")
    with pytest.raises(TrajectoryError, match="integer"):
        rpe(gt, est, 1.5, "scans")


# --------------------------------------------------------------------------- association

def _evo_associate(gt, est, max_diff):
    from evo.core import sync

    r, e = sync.associate_trajectories(to_evo(gt), to_evo(est), max_diff=max_diff)
    return r, e


@pytest.mark.parametrize("case", ["offset_and_missing_est", "missing_gt", "dense_est"])
def test_associate_equals_evo(case):
    gt = random_walk(n=300, seed=4)
    est = random_walk(n=300, seed=4, noise=0.002)
    if case == "offset_and_missing_est":  # est a few ms late, every 7th pose lost, 5 extra poses after the end
        keep = np.flatnonzero(np.arange(300) % 7 != 3)
        stamps = np.r_[gt.stamps[keep] + 0.004, gt.stamps[-1] + 0.1 * np.arange(1, 6)]
        est = Trajectory(stamps, np.concatenate([est.poses[keep], est.poses[-5:]]))
    elif case == "missing_gt":  # est longer: gt drops a block, est is 6 ms early
        keep = np.r_[np.arange(100), np.arange(150, 300)]
        gt = Trajectory(gt.stamps[keep], gt.poses[keep])
        est = Trajectory(est.stamps - 0.006, est.poses)
    else:  # est at 100 Hz with a 3 ms offset: only the est stamps nearest each gt stamp are kept
        dense = Trajectory(np.arange(3000) * 0.01 + 0.003, np.repeat(est.poses, 10, axis=0))
        est = dense
    r, e = _evo_associate(gt, est, 0.01)
    g2, e2 = associate(gt, est, 0.01, restamp=False)
    np.testing.assert_array_equal(g2.stamps, r.timestamps)
    np.testing.assert_array_equal(e2.stamps, e.timestamps)
    np.testing.assert_allclose(g2.poses, np.array(r.poses_se3), atol=1e-12)
    np.testing.assert_allclose(e2.poses, np.array(e.poses_se3), atol=1e-12)
    g3, e3 = associate(gt, est, 0.01)  # restamped: the metrics accept the pair
    np.testing.assert_array_equal(e3.stamps, g3.stamps)
    np.testing.assert_array_equal(e3.poses, e2.poses)
    assert ate(g3, e3).rmse >= 0.0


def test_associate_without_any_match_is_a_clear_error():
    gt = random_walk(n=50, seed=5)
    late = Trajectory(gt.stamps + 100.0, gt.poses)
    with pytest.raises(TrajectoryError, match=r"no estimate stamp is within 0.01 s of a reference stamp"):
        associate(gt, late)


# --------------------------------------------------------------------------- KITTI devkit protocol

def straight(n_steps=1000, step_m=1.0, scale=1.0, yaw_deg_per_m=0.0):
    """Poses along x every ``step_m`` (times ``scale``), yawed by ``yaw_deg_per_m`` per metre of truth."""
    i = np.arange(n_steps + 1)
    poses = np.tile(np.eye(4), (len(i), 1, 1))
    yaw = np.radians(yaw_deg_per_m * step_m * i)
    poses[:, 0, 0], poses[:, 0, 1], poses[:, 1, 0], poses[:, 1, 1] = np.cos(yaw), -np.sin(yaw), np.sin(yaw), np.cos(yaw)
    poses[:, 0, 3] = step_m * scale * i
    return Trajectory(i * 0.1, poses)


def _kitti_expected(per_segment, n_steps=1000, lengths=KITTI_LENGTHS_M, step=10):
    """Mean of ``per_segment(L)`` over the devkit's segments on a path of 1 m steps.

    ``lastFrameFromSegmentLength`` takes the first frame *strictly* beyond L: with 1 m steps every segment
    is L + 1 m long, so a 2 % scale error gives 2 % * (L + 1) / L, not exactly 2 %.
    """
    vals = [per_segment(L) for L in lengths for f in range(0, n_steps + 1, step) if f + L + 1 <= n_steps]
    return float(np.mean(vals)), len(vals)


def test_kitti_translation_error_of_a_2_percent_scale_drift():
    gt, est = straight(), straight(scale=1.02)
    k = kitti_odometry(gt, est)
    want, n = _kitti_expected(lambda L: 2.0 * (L + 1) / L)
    assert k.n_segments == n and k.trans_pct == pytest.approx(want, abs=1e-6)
    assert abs(k.trans_pct - 2.0) < 0.01 and k.rot_deg_per_100m == pytest.approx(0.0, abs=1e-9)
    for L, (t, r, m) in k.per_length.items():
        assert t == pytest.approx(2.0 * (L + 1) / L, abs=1e-6) and m == len(range(0, 1000 - int(L), 10))


def test_kitti_rotation_error_of_a_constant_yaw_rate():
    gt, est = straight(), straight(yaw_deg_per_m=0.01)
    k = kitti_odometry(gt, est)
    want, n = _kitti_expected(lambda L: 0.01 * (L + 1) / L * 100)  # deg per 100 m
    assert k.n_segments == n and k.rot_deg_per_100m == pytest.approx(want, abs=1e-6)
    assert k.rot_deg_per_100m == pytest.approx(1.0, abs=0.01)


def test_kitti_short_path_is_nan_not_an_error_and_short_lengths_work():
    gt, est = straight(50), straight(50, scale=1.02)
    k = kitti_odometry(gt, est)
    assert np.isnan(k.trans_pct) and np.isnan(k.rot_deg_per_100m) and k.n_segments == 0
    assert all(np.isnan(v[0]) and v[2] == 0 for v in k.per_length.values())
    k = kitti_odometry(gt, est, lengths=(10, 20, 30, 40))
    want, n = _kitti_expected(lambda L: 2.0 * (L + 1) / L, n_steps=50, lengths=(10, 20, 30, 40))
    assert k.n_segments == n and k.trans_pct == pytest.approx(want, abs=1e-6)


# --------------------------------------------------------------------------- the flat metrics dict

METRIC_KEYS = {
    *(f"ate_{s}_m" for s in STATS), "ate_rmse_unaligned_m", "ate_mean_unaligned_m", "ate_max_unaligned_m",
    *(f"rpe_trans_{s}_m" for s in STATS), *(f"rpe_rot_{s}_deg" for s in STATS),
    "length_est_m", "length_gt_m", "length_deviation_m", "ate_rmse_pct", "length_error_pct",
    "end_drift_m", "end_drift_deg", "return_x_m", "return_y_m", "return_z_m", "return_roll_deg", "return_pitch_deg", "return_yaw_deg",
    "kitti_trans_pct", "kitti_rot_deg_per_100m", "kitti_segments",
}


def test_trajectory_metrics_is_flat_plain_and_consistent():
    gt, est = DATASETS["corridor"]
    m = trajectory_metrics(gt, est)
    assert set(m) == METRIC_KEYS
    assert all(type(v) is (int if k == "kitti_segments" else float) for k, v in m.items())
    assert m["ate_rmse_m"] == ate(gt, est).rmse and m["ate_rmse_unaligned_m"] == ate(gt, est, align=False).rmse
    assert m["rpe_rot_max_deg"] == rpe(gt, est)[1].max
    assert m["length_deviation_m"] == pytest.approx(length_deviation(gt, est)) == pytest.approx(
        est.path_length() - gt.path_length())
    L = gt.path_length()
    assert m["ate_rmse_pct"] == pytest.approx(100 * m["ate_rmse_m"] / L)
    assert m["length_error_pct"] == pytest.approx(100 * abs(m["length_deviation_m"]) / L)
    assert np.isnan(m["kitti_trans_pct"]) and m["kitti_segments"] == 0  # 60 m < 100 m
    short = trajectory_metrics(gt, est, kitti_lengths=(10, 20), rpe_delta=2.0, rpe_unit="m", align=False)
    assert short["kitti_segments"] > 0 and np.isfinite(short["kitti_trans_pct"])
    assert short["ate_rmse_m"] == m["ate_rmse_unaligned_m"]
    assert short["rpe_trans_rmse_m"] == rpe(gt, est, 2.0, "m")[0].rmse


# --------------------------------------------------------------------------- legosm eval

def _eval(args, capsys):
    from legosm.cli import main

    code = main(["eval", *map(str, args)])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture
def tum_pair(tmp_path):
    """Corridor truth and estimate as TUM files, the estimate's stamps 3 ms late and every 9th pose lost."""
    from legosm.io.tum import write_tum

    gt, est = DATASETS["corridor"]
    keep = np.flatnonzero(np.arange(len(est)) % 9 != 4)
    write_tum(tmp_path / "gt.tum", gt)
    write_tum(tmp_path / "est.tum", Trajectory(est.stamps[keep] + 0.003, est.poses[keep]))
    return tmp_path / "gt.tum", tmp_path / "est.tum"


def test_eval_prints_the_alignment_and_writes_the_json(tum_pair, tmp_path, capsys):
    import json

    from legosm.io.tum import read_tum

    gt_path, est_path = tum_pair
    code, out, err = _eval(["--gt", gt_path, "--est", est_path, "--json", tmp_path / "m.json"], capsys)
    assert code == 0, err
    assert "alignment: SE(3) Umeyama (as evo_ape -a)" in out.splitlines()
    for word in ("ATE", "RPE trans", "RPE rot", "length deviation", "end drift", "return roll / pitch / yaw",
                 "n/a (path shorter than 100 m)"):
        assert word in out, word
    doc = json.loads((tmp_path / "m.json").read_text())
    assert set(doc) == METRIC_KEYS | {"alignment"} and doc["alignment"] == "SE(3) Umeyama (as evo_ape -a)"
    assert doc["kitti_trans_pct"] is None and doc["kitti_segments"] == 0  # NaN is written as null
    g, e = associate(read_tum(gt_path), read_tum(est_path))
    assert len(g) == len(DATASETS["corridor"][0]) - len(range(4, 600, 9))
    assert doc["ate_rmse_m"] == pytest.approx(ate(g, e).rmse, abs=1e-12)
    assert not list(tmp_path.glob(".m.json*"))  # atomic: no temporary left


def test_eval_align_none_metres_delta_and_kitti_lengths(tum_pair, tmp_path, capsys):
    import json

    from legosm.io.tum import read_tum

    gt_path, est_path = tum_pair
    code, out, err = _eval(["--gt", gt_path, "--est", est_path, "--align", "none", "--delta", "2", "--delta-unit",
                            "m", "--kitti-lengths", "10,20,30,40", "--json", tmp_path / "m.json"], capsys)
    assert code == 0, err
    assert "alignment: none" in out.splitlines() and "deg/100 m" in out
    doc = json.loads((tmp_path / "m.json").read_text())
    g, e = associate(read_tum(gt_path), read_tum(est_path))
    assert doc["alignment"] == "none" and doc["ate_rmse_m"] == pytest.approx(ate(g, e, align=False).rmse, abs=1e-12)
    assert doc["rpe_trans_rmse_m"] == pytest.approx(rpe(g, e, 2.0, "m")[0].rmse, abs=1e-12)
    assert doc["kitti_segments"] > 0


def test_eval_kitti_format_pair(tmp_path, capsys):
    import json

    from legosm.io.kitti import write_kitti_poses

    gt, est = straight(300), straight(300, scale=1.02)
    write_kitti_poses(tmp_path / "gt.txt", gt)
    write_kitti_poses(tmp_path / "est.txt", est)
    code, out, err = _eval(["--gt", tmp_path / "gt.txt", "--est", tmp_path / "est.txt", "--format", "kitti",
                            "--json", tmp_path / "m.json"], capsys)
    assert code == 0, err
    doc = json.loads((tmp_path / "m.json").read_text())
    assert doc["kitti_trans_pct"] == pytest.approx(kitti_odometry(gt, est).trans_pct, abs=1e-9)
    write_kitti_poses(tmp_path / "short.txt", straight(200))
    code, out, err = _eval(["--gt", tmp_path / "gt.txt", "--est", tmp_path / "short.txt", "--format", "kitti"],
                           capsys)
    assert code == 1 and len(err.strip().splitlines()) == 1 and "short.txt" in err and "equal counts" in err


@pytest.mark.parametrize("broken", ["missing", "garbage"])
def test_eval_bad_input_is_one_line_naming_the_file(tum_pair, tmp_path, capsys, broken):
    gt_path, est_path = tum_pair
    bad = tmp_path / "bad.tum"
    if broken == "garbage":
        bad.write_text(est_path.read_text() + "12.5 1 2 three 0 0 0 1\n")
    code, out, err = _eval(["--gt", gt_path, "--est", bad], capsys)
    assert code != 0 and len(err.strip().splitlines()) == 1
    assert err.startswith("legosm: error: ") and str(bad) in err
    if broken == "garbage":
        assert f"{bad}:{len(est_path.read_text().splitlines()) + 1}:" in err
