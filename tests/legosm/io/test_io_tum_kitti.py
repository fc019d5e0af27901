"""TUM and KITTI trajectory files, KITTI sequence folders, Trajectory validation."""
from __future__ import annotations

import numpy as np
import pytest

from legosm.errors import FormatError, SequenceError, TrajectoryError
from legosm.io.kitti import (
    KITTI_HDL64,
    KittiSequence,
    read_kitti_bin,
    read_kitti_poses,
    read_kitti_times,
    write_kitti_poses,
)
from legosm.io.source import ScanSource
from legosm.io.tum import read_tum, write_tum
from legosm.types import Trajectory, se3, se3_inverse


@pytest.mark.parametrize("t0", [0.0, 1.6e9])
def test_tum_round_trip(tmp_path, make_trajectory, t0):
    traj = make_trajectory(200, t0)
    write_tum(tmp_path / "t.tum", traj)
    back = read_tum(tmp_path / "t.tum")
    np.testing.assert_allclose(back.stamps, traj.stamps, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.poses, traj.poses, rtol=0, atol=1e-9)
    assert not list(tmp_path.glob(".*"))  # no temp file left


def test_tum_xyzw_order_comments_and_blank_lines(tmp_path):
    s = np.sqrt(0.5)
    (tmp_path / "t.tum").write_text(f"# t x y z qx qy qz qw\n\n1.0 1 2 3 0 0 {s} {s}\n  # note\n2.5, 0, 0, 0, 0, 0, 0, 1\n")
    traj = read_tum(tmp_path / "t.tum")
    np.testing.assert_allclose(traj.stamps, [1.0, 2.5])
    np.testing.assert_allclose(traj.poses[0][:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-12)  # yaw +90 deg
    np.testing.assert_allclose(traj.positions_xyz[0], [1, 2, 3])
    np.testing.assert_allclose(traj.orientations_quat_wxyz[0], [s, 0, 0, s])
    write_tum(tmp_path / "o.tum", traj)
    first = (tmp_path / "o.tum").read_text().splitlines()[1].split()
    np.testing.assert_allclose([float(v) for v in first[4:]], [0, 0, s, s], atol=1e-15)  # file order xyzw


@pytest.mark.parametrize("body, cls, needle", [
    ("0 1 2 3 0 0 0 1\n1 1 2 3 0 0 1\n", FormatError, ":2: expected 8 values"),
    ("0 1 2 3 0 0 0 1\n\n1 1 2 x 0 0 0 1\n", FormatError, ":3: not a number"),
    ("0 1 2 3 0 0 0 2\n", FormatError, ":1: quaternion"),
    ("0 1 2 3 0 0 0 1\n1 nan 2 3 0 0 0 1\n", FormatError, ":2: NaN"),
    ("# c\n0 1 2 3 0 0 0 1\n0 1 2 3 0 0 0 1\n", TrajectoryError, ":3: timestamp"),
])
def test_tum_errors_name_file_and_line(tmp_path, body, cls, needle):
    p = tmp_path / "bad.tum"
    p.write_text(body)
    with pytest.raises(cls, match=needle) as e:
        read_tum(p)
    assert "bad.tum" in str(e.value)


def test_tum_missing_file(tmp_path):
    with pytest.raises(FormatError, match="no such TUM file"):
        read_tum(tmp_path / "nope.tum")


def test_trajectory_validation():
    eye = np.tile(np.eye(4), (3, 1, 1))
    with pytest.raises(TrajectoryError, match="strictly increasing"):
        Trajectory([0.0, 1.0, 1.0], eye)
    with pytest.raises(TrajectoryError, match="3 stamps but 2 poses"):
        Trajectory([0.0, 1.0, 2.0], eye[:2])
    with pytest.raises(TrajectoryError, match=r"\(N, 4, 4\)"):
        Trajectory([0.0], np.eye(4))
    with pytest.raises(TrajectoryError, match="NaN"):
        Trajectory([0.0, np.nan, 2.0], eye)
    bad = eye.copy()
    bad[1, :3, :3] *= 2.0
    with pytest.raises(TrajectoryError, match="SE\\(3\\)"):
        Trajectory([0.0, 1.0, 2.0], bad)
    with pytest.raises(TrajectoryError):
        write_tum("x.tum", eye)  # not a Trajectory


def test_kitti_poses_round_trip(tmp_path, make_trajectory):
    traj = make_trajectory(50)
    write_kitti_poses(tmp_path / "poses.txt", traj)
    assert all(len(line.split()) == 12 for line in (tmp_path / "poses.txt").read_text().splitlines())
    back = read_kitti_poses(tmp_path / "poses.txt", stamps=traj.stamps)
    np.testing.assert_allclose(back.poses, traj.poses, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(back.stamps, traj.stamps)
    np.testing.assert_array_equal(read_kitti_poses(tmp_path / "poses.txt").stamps, np.arange(50.0))
    with pytest.raises(TrajectoryError, match="50 poses but 3 stamps"):
        read_kitti_poses(tmp_path / "poses.txt", stamps=[0.0, 1.0, 2.0])


def test_kitti_pose_and_times_errors(tmp_path):
    p = tmp_path / "poses.txt"
    p.write_text("1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1\n")
    with pytest.raises(FormatError, match=r"poses.txt:2: expected 12 values"):
        read_kitti_poses(p)
    p.write_text("1 0 0 0 0 1 0 0 0 0 1 0\n2 0 0 0 0 1 0 0 0 0 1 0\n")
    with pytest.raises(TrajectoryError, match=r"poses.txt:2: rotation"):
        read_kitti_poses(p)
    t = tmp_path / "times.txt"
    t.write_text("0.000000e+00\n1.036200e-01\n1.036200e-01\n")
    with pytest.raises(TrajectoryError, match=r"times.txt:3"):
        read_kitti_times(t)
    t.write_text("0.000000e+00\n1.036200e-01\n")
    np.testing.assert_allclose(read_kitti_times(t), [0.0, 0.10362])


def _write_bin(path, xyzr):
    np.asarray(xyzr, dtype="<f4").tofile(path)


def test_kitti_sequence(tmp_path, rng, make_trajectory):
    folder = tmp_path / "00"
    (folder / "velodyne").mkdir(parents=True)
    el = np.deg2rad(np.array(KITTI_HDL64.elevations_deg))
    rings = rng.integers(0, 64, (3, 500))
    for i in range(3):
        az, r = rng.uniform(-np.pi, np.pi, 500), rng.uniform(2, 60, 500)
        e = el[rings[i]]
        xyz = np.stack([r * np.cos(e) * np.cos(az), r * np.cos(e) * np.sin(az), r * np.sin(e)], axis=1)
        _write_bin(folder / "velodyne" / f"{i:06d}.bin", np.column_stack([xyz, rng.random(500)]))
    (folder / "times.txt").write_text("0.000000e+00\n1.000000e-01\n2.000000e-01\n")
    traj = make_trajectory(3)
    cam = Trajectory([0.0, 0.1, 0.2], traj.poses)
    write_kitti_poses(folder / "poses.txt", cam)
    Tr = se3(np.array([[0, -1, 0], [0, 0, -1], [1, 0, 0]], float), [0.1, -0.05, -0.3])  # T_cam0_velo
    (folder / "calib.txt").write_text("P0: " + " ".join(["1"] * 12) + "\nTr: " + " ".join(map(repr, Tr[:3].ravel().tolist())) + "\n")

    seq = KittiSequence(folder)
    assert isinstance(seq, ScanSource) and len(seq) == 3 and seq.sensor is KITTI_HDL64
    np.testing.assert_allclose(seq.stamps, [0.0, 0.1, 0.2])
    scans = list(seq)
    assert [len(s) for s in scans] == [500, 500, 500]
    np.testing.assert_array_equal(scans[1]["ring"], rings[1])
    assert np.all(scans[0]["time"] == 0)
    expected = se3_inverse(Tr) @ cam.poses @ Tr
    np.testing.assert_allclose(seq.ground_truth.poses, expected, atol=1e-9)

    (folder / "velodyne" / "000003.bin").write_bytes(b"\0" * 20)
    with pytest.raises(SequenceError, match="3 scans|4 scans"):
        KittiSequence(folder)
    with pytest.raises(FormatError, match=r"000003.bin: size 20 bytes is not a multiple of 16"):
        read_kitti_bin(folder / "velodyne" / "000003.bin")
    _write_bin(folder / "velodyne" / "000003.bin", [[np.nan, 0, 0, 0.5]])
    from legosm.errors import ScanError
    with pytest.raises(ScanError, match="000003.bin: field 'x'"):
        read_kitti_bin(folder / "velodyne" / "000003.bin")
