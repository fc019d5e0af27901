"""``legosm eval`` on mixed inputs: TUM, KITTI poses + times.txt, KITTI folders with calib, ROS bag odometry."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from legosm.io.kitti import write_kitti_poses
from legosm.metrics.trajectory import associate, ate
from legosm.types import Trajectory, se3

_spec = importlib.util.spec_from_file_location("trajectory_samples",
                                               Path(__file__).parent / "io" / "trajectory_samples.py")
samples = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(samples)

N = 200


def _eval(args, capsys):
    from legosm.cli import main

    code = main(["eval", *map(str, args)])
    out = capsys.readouterr()
    return code, out.out, out.err


def _one_error_line(code, err, *needles):
    assert code == 1 and len(err.strip().splitlines()) == 1 and err.startswith("legosm: error: "), err
    for n in needles:
        assert str(n) in err, (n, err)


@pytest.fixture
def truth():
    return samples.smooth_trajectory(N)


@pytest.fixture
def estimate(truth):
    """The truth drifted by a small rotation and offset, with 1 cm noise: an SLAM output in the same frame."""
    rng = np.random.default_rng(7)
    T = se3(Rotation.from_euler("z", 0.01).as_matrix(), [0.05, -0.02, 0.0])
    poses = T @ truth.poses
    poses[:, :3, 3] += rng.normal(scale=0.01, size=(N, 3))
    return Trajectory(truth.stamps, poses)


def test_tum_estimate_against_kitti_poses_with_times_next_to_them(tmp_path, truth, estimate, capsys):
    seq = tmp_path / "seq"
    seq.mkdir()
    write_kitti_poses(seq / "poses.txt", truth)
    samples.write_times(seq / "times.txt", truth.stamps)
    keep = np.flatnonzero(np.arange(N) % 5 != 2)  # the estimate lost every 5th scan
    est_tum = samples.write_tum_rows(tmp_path / "est.tum", Trajectory(estimate.stamps[keep], estimate.poses[keep]))
    code, out, err = _eval(["--gt", seq / "poses.txt", "--est", est_tum, "--json", tmp_path / "m.json"], capsys)
    assert code == 0, err
    lines = out.splitlines()
    assert f"gt:  {seq / 'poses.txt'} read as KITTI poses file (3x4 a line), stamps from {seq / 'times.txt'}, " \
           f"{N} poses" in lines
    assert f"est: {est_tum} read as TUM file (t x y z qx qy qz qw), {len(keep)} poses" in lines
    assert f"matched: {len(keep)} poses by stamp (within 0.01 s)" in lines
    doc = json.loads((tmp_path / "m.json").read_text())
    g, e = associate(Trajectory(truth.stamps, truth.poses), Trajectory(estimate.stamps[keep], estimate.poses[keep]))
    assert doc["ate_rmse_m"] == pytest.approx(ate(g, e).rmse, abs=1e-6)
    assert 0.005 < doc["ate_rmse_m"] < 0.03


def test_official_kitti_layout_and_explicit_times(tmp_path, truth, estimate, capsys):
    root = tmp_path / "dataset"
    (root / "poses").mkdir(parents=True)
    write_kitti_poses(root / "poses" / "07.txt", truth)
    times = samples.write_times(root / "sequences" / "07" / "times.txt", truth.stamps)
    est_tum = samples.write_tum_rows(tmp_path / "est.tum", estimate)
    for extra in ([], ["--gt-times", times]):  # found by the layout, or given
        code, out, err = _eval(["--gt", root / "poses" / "07.txt", "--est", est_tum, *extra], capsys)
        assert code == 0, err
        assert f"stamps from {times}" in out and f"matched: {N} poses by stamp" in out


def test_kitti_folder_with_calib_against_a_lidar_frame_tum_estimate(tmp_path, truth, capsys):
    folder = samples.write_kitti_folder(tmp_path / "00", truth)  # cam0 poses + Tr in calib.txt
    est_tum = samples.write_tum_rows(tmp_path / "est.tum", truth)  # T_world_lidar
    code, out, err = _eval(["--gt", folder, "--est", est_tum, "--align", "none", "--json", tmp_path / "m.json"],
                           capsys)
    assert code == 0, err
    assert f"gt:  {folder} read as KITTI odometry folder: cam0 poses of poses.txt turned into lidar poses with Tr " \
           f"of calib.txt, stamps from {folder / 'times.txt'}, {N} poses" in out.splitlines()
    assert json.loads((tmp_path / "m.json").read_text())["ate_rmse_m"] < 1e-5
    (folder / "calib.txt").unlink()  # now the cam0 poses are compared as they are: far off
    code, out, err = _eval(["--gt", folder, "--est", est_tum, "--align", "none", "--json", tmp_path / "m.json"],
                           capsys)
    assert code == 0, err
    assert "taken as they are (no calib.txt)" in out
    assert json.loads((tmp_path / "m.json").read_text())["ate_rmse_m"] > 0.5


@pytest.mark.parametrize("side", ["gt", "est"])
def test_kitti_without_times_against_tum_asks_for_times(tmp_path, truth, estimate, capsys, side):
    write_kitti_poses(tmp_path / "poses.txt", truth if side == "gt" else estimate)
    tum = samples.write_tum_rows(tmp_path / "other.tum", estimate if side == "gt" else truth)
    gt, est = (tmp_path / "poses.txt", tum) if side == "gt" else (tum, tmp_path / "poses.txt")
    code, out, err = _eval(["--gt", gt, "--est", est], capsys)
    _one_error_line(code, err, tmp_path / "poses.txt", f"without stamps cannot be matched by time to {tum} (a TUM "
                    f"file): pass --{side}-times")
    times = samples.write_times(tmp_path / "times_elsewhere" / "t.txt", truth.stamps)
    code, out, err = _eval(["--gt", gt, "--est", est, f"--{side}-times", times], capsys)
    assert code == 0, err
    assert f"matched: {N} poses by stamp" in out


def test_unstamped_kitti_estimate_against_a_kitti_folder_by_index(tmp_path, truth, estimate, capsys):
    folder = samples.write_kitti_folder(tmp_path / "00", truth)
    write_kitti_poses(tmp_path / "est.txt", estimate)
    code, out, err = _eval(["--gt", folder, "--est", tmp_path / "est.txt"], capsys)
    assert code == 0, err
    assert "no stamps (matched by index)" in out and f"matched: {N} poses by index" in out
    write_kitti_poses(tmp_path / "short.txt", Trajectory(estimate.stamps[:150], estimate.poses[:150]))
    code, out, err = _eval(["--gt", folder, "--est", tmp_path / "short.txt"], capsys)
    _one_error_line(code, err, tmp_path / "short.txt", f"150 poses but {folder} has {N}", "equal counts",
                    "or pass --est-times")


@pytest.mark.parametrize("version", [1, 2], ids=["ros1", "ros2"])
def test_bag_odometry_estimate_against_tum(tmp_path, truth, estimate, capsys, version):
    bag = tmp_path / ("slam.bag" if version == 1 else "slam_bag")
    t0 = 1.7e9  # ROS stamps are absolute
    samples.write_odom_bag(bag, version, {"/odom": Trajectory(estimate.stamps + t0, estimate.poses),
                                          "/ekf": Trajectory(estimate.stamps + t0, truth.poses)})
    gt_tum = samples.write_tum_rows(tmp_path / "gt.tum", Trajectory(truth.stamps + t0, truth.poses))
    code, out, err = _eval(["--gt", gt_tum, "--est", bag], capsys)
    _one_error_line(code, err, bag, "2 nav_msgs/msg/Odometry topics", "/ekf (200 msgs), /odom (200 msgs)")
    code, out, err = _eval(["--gt", gt_tum, "--est", bag, "--est-topic", "/odom", "--json", tmp_path / "m.json"],
                           capsys)
    assert code == 0, err
    assert f"est: {bag} read as ROS {version} bag, nav_msgs/msg/Odometry on /odom (header stamps), {N} poses" in out
    assert f"matched: {N} poses by stamp" in out
    assert json.loads((tmp_path / "m.json").read_text())["ate_rmse_m"] == pytest.approx(ate(truth, estimate).rmse,
                                                                                         abs=1e-6)
    code, out, err = _eval(["--gt", gt_tum, "--est", bag, "--est-topic", "/missing"], capsys)
    _one_error_line(code, err, bag, "no topic '/missing'")


def test_format_forces_both_and_old_kitti_pairs_still_match_by_index(tmp_path, truth, estimate, capsys):
    write_kitti_poses(tmp_path / "gt.txt", truth)
    write_kitti_poses(tmp_path / "est.txt", estimate)
    code, out, err = _eval(["--gt", tmp_path / "gt.txt", "--est", tmp_path / "est.txt", "--format", "kitti"], capsys)
    assert code == 0, err
    assert f"matched: {N} poses by index" in out
    code, out, err = _eval(["--gt", tmp_path / "gt.txt", "--est", tmp_path / "est.txt", "--format", "tum"], capsys)
    _one_error_line(code, err, f"{tmp_path / 'gt.txt'}:1: expected 8 values")


@pytest.mark.parametrize("case", ["missing", "columns", "folder", "times_for_tum", "topic_for_tum", "bad_times"])
def test_bad_inputs_are_one_line_naming_the_file(tmp_path, truth, capsys, case):
    gt = samples.write_tum_rows(tmp_path / "gt.tum", truth)
    est, extra, needles = tmp_path / "est.txt", [], []
    if case == "missing":
        needles = [est, "no such file or folder"]
    elif case == "columns":
        est.write_text("0 1 2 3 4 5 6 7 8 9\n")
        needles = [f"{est}:1: 10 values", "expected 8", "or 12"]
    elif case == "folder":
        est = tmp_path / "run"
        est.mkdir()
        needles = [est, "neither a KITTI odometry folder"]
    elif case == "times_for_tum":
        samples.write_tum_rows(est, truth)
        extra, needles = ["--est-times", tmp_path / "t.txt"], [est, "times file", "only to KITTI"]
    elif case == "topic_for_tum":
        samples.write_tum_rows(est, truth)
        extra, needles = ["--est-topic", "/odom"], [est, "not a ROS bag"]
    elif case == "bad_times":
        write_kitti_poses(est, truth)
        (tmp_path / "t.txt").write_text("0.0\n0.1\nzero\n")
        extra, needles = ["--est-times", tmp_path / "t.txt"], [f"{tmp_path / 't.txt'}:3: not a number"]
    code, out, err = _eval(["--gt", gt, "--est", est, *extra], capsys)
    _one_error_line(code, err, *needles)
