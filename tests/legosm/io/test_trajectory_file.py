"""read_trajectory: TUM, KITTI poses (+ times.txt), KITTI odometry folders and Odometry in ROS bags, per path."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from legosm.errors import FormatError, LegosmError, SequenceError, TrajectoryError
from legosm.io.kitti import KittiSequence, read_kitti_tr, write_kitti_poses
from legosm.io.trajectory_file import TrajectoryFormat, TrajectoryKind, detect_trajectory_kind, read_trajectory
from legosm.io.tum import write_tum
from legosm.types import Trajectory, se3_inverse

_spec = importlib.util.spec_from_file_location("trajectory_samples", Path(__file__).parent / "trajectory_samples.py")
samples = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(samples)


@pytest.fixture
def traj():
    return samples.smooth_trajectory(50)  # KITTI times start at 0 s


def _same(a: Trajectory, b: Trajectory, atol=1e-9):
    np.testing.assert_allclose(a.stamps, b.stamps, rtol=0, atol=1e-6)
    np.testing.assert_allclose(a.poses, b.poses, rtol=0, atol=atol)


def test_tum_and_kitti_files_are_told_apart_by_their_values(tmp_path, traj):
    write_tum(tmp_path / "a.txt", traj)
    write_kitti_poses(tmp_path / "b.tum", traj)  # the suffix does not matter, the number of values does
    a, b = read_trajectory(tmp_path / "a.txt"), read_trajectory(tmp_path / "b.tum")
    assert (a.kind, a.stamped, a.path) == (TrajectoryKind.TUM, True, tmp_path / "a.txt")
    assert a.description.startswith("TUM file")
    _same(a.trajectory, traj)
    assert (b.kind, b.stamped) == (TrajectoryKind.KITTI_POSES, False)
    assert "no stamps" in b.description
    np.testing.assert_array_equal(b.trajectory.stamps, np.arange(len(traj)))
    np.testing.assert_allclose(b.trajectory.poses, traj.poses, atol=1e-12)
    assert detect_trajectory_kind(tmp_path / "a.txt") is TrajectoryKind.TUM


def test_kitti_times_next_to_the_file_explicit_and_official_layout(tmp_path, traj):
    (tmp_path / "seq").mkdir()
    write_kitti_poses(tmp_path / "seq" / "poses.txt", traj)
    samples.write_times(tmp_path / "seq" / "times.txt", traj.stamps)
    f = read_trajectory(tmp_path / "seq" / "poses.txt")
    assert f.stamped and f.kind is TrajectoryKind.KITTI_POSES and str(tmp_path / "seq" / "times.txt") in f.description
    _same(f.trajectory, traj, atol=1e-12)

    # official layout: ROOT/poses/07.txt and ROOT/sequences/07/times.txt
    (tmp_path / "kitti" / "poses").mkdir(parents=True)
    write_kitti_poses(tmp_path / "kitti" / "poses" / "07.txt", traj)
    samples.write_times(tmp_path / "kitti" / "sequences" / "07" / "times.txt", traj.stamps)
    f = read_trajectory(tmp_path / "kitti" / "poses" / "07.txt")
    assert f.stamped and "sequences/07/times.txt" in f.description
    _same(f.trajectory, traj, atol=1e-12)

    # an explicit times file wins over the one found
    other = samples.write_times(tmp_path / "other.txt", traj.stamps + 100.0)
    f = read_trajectory(tmp_path / "seq" / "poses.txt", times=other)
    assert f.stamped and str(other) in f.description
    np.testing.assert_allclose(f.trajectory.stamps, traj.stamps + 100.0, rtol=0, atol=1e-6)


def test_kitti_times_count_mismatch_names_both_files(tmp_path, traj):
    (tmp_path / "seq").mkdir()
    write_kitti_poses(tmp_path / "seq" / "poses.txt", traj)
    samples.write_times(tmp_path / "seq" / "times.txt", traj.stamps[:-3])
    with pytest.raises(TrajectoryError, match=r"poses.txt: 50 poses but .*times.txt has 47 stamps \(found next to "
                                              r"it: pass the right times file explicitly\)"):
        read_trajectory(tmp_path / "seq" / "poses.txt")
    explicit = samples.write_times(tmp_path / "t.txt", traj.stamps[:10])
    with pytest.raises(TrajectoryError, match=r"50 poses but .*t.txt has 10 stamps; a KITTI times file"):
        read_trajectory(tmp_path / "seq" / "poses.txt", times=explicit)


def test_kitti_folder_with_calib_gives_lidar_poses(tmp_path, traj):
    folder = samples.write_kitti_folder(tmp_path / "00", traj)
    f = read_trajectory(folder)
    assert (f.kind, f.stamped, f.path) == (TrajectoryKind.KITTI_FOLDER, True, folder)
    assert "turned into lidar poses with Tr of calib.txt" in f.description and "times.txt" in f.description
    _same(f.trajectory, traj, atol=1e-6)  # KITTI's Tr is orthonormal to 1e-7 only
    # the same conversion as KittiSequence (which also needs scans)
    (folder / "velodyne").mkdir()
    for i in range(len(traj)):
        np.zeros((3, 4), "<f4").tofile(folder / "velodyne" / f"{i:06d}.bin")
    np.testing.assert_allclose(KittiSequence(folder).ground_truth.poses, f.trajectory.poses, atol=1e-12)
    np.testing.assert_allclose(read_kitti_tr(folder / "calib.txt"), samples.T_cam0_velo())


def test_kitti_folder_without_calib_or_times(tmp_path, traj):
    folder = samples.write_kitti_folder(tmp_path / "00", traj, calib=False, times=False)
    f = read_trajectory(folder)
    assert not f.stamped and "no calib.txt" in f.description and "no stamps" in f.description
    Tr = samples.T_cam0_velo()
    np.testing.assert_allclose(f.trajectory.poses, Tr @ traj.poses @ se3_inverse(Tr), atol=1e-12)  # cam0 poses


def test_kitti_sequences_folder_finds_the_official_poses(tmp_path, traj):
    folder = samples.write_kitti_folder(tmp_path / "kitti" / "sequences" / "05", traj)
    (tmp_path / "kitti" / "poses").mkdir()
    (folder / "poses.txt").rename(tmp_path / "kitti" / "poses" / "05.txt")
    f = read_trajectory(folder)
    assert f.kind is TrajectoryKind.KITTI_FOLDER and "poses/05.txt" in f.description
    _same(f.trajectory, traj, atol=1e-6)


@pytest.mark.parametrize("version", [1, 2], ids=["ros1", "ros2"])
def test_rosbag_odometry(tmp_path, traj, version):
    path = tmp_path / ("odom.bag" if version == 1 else "odom_bag")
    samples.write_odom_bag(path, version, {"/odom": traj})
    f = read_trajectory(path)
    assert f.kind is (TrajectoryKind.ROSBAG1 if version == 1 else TrajectoryKind.ROSBAG2) and f.stamped
    assert f"ROS {version} bag" in f.description and "nav_msgs/msg/Odometry on /odom" in f.description
    _same(f.trajectory, traj)
    assert read_trajectory(path, topic="/odom").trajectory.poses.shape == traj.poses.shape
    if version == 2:  # the bag's data file names the bag too
        db = next(path.glob("*.db3"))
        assert read_trajectory(db).path == path


@pytest.mark.parametrize("version", [1, 2], ids=["ros1", "ros2"])
def test_rosbag_topic_choice_and_errors(tmp_path, traj, version):
    path = tmp_path / ("odom.bag" if version == 1 else "odom_bag")
    shifted = Trajectory(traj.stamps + 0.05, traj.poses)
    samples.write_odom_bag(path, version, {"/odom": traj, "/gt": shifted})
    with pytest.raises(SequenceError, match=r"2 nav_msgs/msg/Odometry topics, name the one to read: "
                                            r"/gt \(50 msgs\), /odom \(50 msgs\)"):
        read_trajectory(path)
    _same(read_trajectory(path, topic="/gt").trajectory, shifted)
    with pytest.raises(SequenceError, match=r"no topic '/nope'; nav_msgs/msg/Odometry topics in the bag: /gt"):
        read_trajectory(path, topic="/nope")
    with pytest.raises(FormatError, match=r"topic '/note' has type std_msgs/msg/String, expected nav_msgs"):
        read_trajectory(path, topic="/note")
    none = tmp_path / ("none.bag" if version == 1 else "none_bag")
    samples.write_odom_bag(none, version, {})
    with pytest.raises(SequenceError, match=r"no nav_msgs/msg/Odometry topic; topics in the bag: /note "
                                            r"\(std_msgs/msg/String\)"):
        read_trajectory(none)


def test_forced_format(tmp_path, traj):
    write_tum(tmp_path / "a.tum", traj)
    write_kitti_poses(tmp_path / "b.txt", traj)
    assert read_trajectory(tmp_path / "a.tum", kind="tum").kind is TrajectoryKind.TUM
    assert read_trajectory(tmp_path / "b.txt", kind=TrajectoryFormat.KITTI).kind is TrajectoryKind.KITTI_POSES
    with pytest.raises(FormatError, match=r"b.txt:1: expected 8 values"):
        read_trajectory(tmp_path / "b.txt", kind="tum")
    with pytest.raises(FormatError, match=r"a.tum:2: expected 12 values"):
        read_trajectory(tmp_path / "a.tum", kind="kitti")
    with pytest.raises(FormatError, match=r"unknown trajectory format 'csv'"):
        read_trajectory(tmp_path / "a.tum", kind="csv")


@pytest.mark.parametrize("case, needle", [
    ("missing", r"nope.txt: no such file or folder"),
    ("columns", r"bad.txt:2: 7 values on the first pose line; expected 8 \(TUM"),
    ("empty", r"bad.txt: no poses"),
    ("binary", r"bad.txt: not a text file"),
    ("folder", r"a folder that is neither a KITTI odometry folder .* nor a ROS 2 bag"),
    ("junk_bag", r"junk.bag: cannot read ROS bag"),
    ("times_for_tum", r"a.tum: is a TUM file, which has its own stamps; a times file .* applies only to KITTI"),
    ("topic_for_kitti", r"b.txt: is a KITTI poses file, not a ROS bag; an odometry topic \('/odom'\)"),
])
def test_bad_inputs_name_the_path(tmp_path, traj, case, needle):
    write_tum(tmp_path / "a.tum", traj)
    write_kitti_poses(tmp_path / "b.txt", traj)
    bad = tmp_path / "bad.txt"
    kw = {}
    if case == "missing":
        bad = tmp_path / "nope.txt"
    elif case == "columns":
        bad.write_text("# header\n1 2 3 4 5 6 7\n")
    elif case == "empty":
        bad.write_text("# nothing\n\n")
    elif case == "binary":
        bad.write_bytes(b"\xff\xfe\x00\x81" * 10)
    elif case == "folder":
        bad = tmp_path / "empty_dir"
        bad.mkdir()
    elif case == "junk_bag":
        bad = tmp_path / "junk.bag"
        bad.write_bytes(b"not a bag")
    elif case == "times_for_tum":
        bad, kw = tmp_path / "a.tum", {"times": samples.write_times(tmp_path / "t.txt", traj.stamps)}
    elif case == "topic_for_kitti":
        bad, kw = tmp_path / "b.txt", {"topic": "/odom"}
    with pytest.raises(LegosmError, match=needle):
        read_trajectory(bad, **kw)
