"""Trajectory files of every kind ``read_trajectory`` reads, written from known trajectories (not a test module).

Loaded by file path (``importlib``) from tests/legosm/io/test_trajectory_file.py and tests/legosm/test_eval_cli.py.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from legosm.io.kitti import write_kitti_poses
from legosm.types import Trajectory, quat_wxyz_from_matrix, se3_inverse

#: ``Tr`` (T_cam0_velo) of KITTI odometry sequence 00, as printed in its calib.txt.
TR_00 = ("4.276802385584e-04 -9.999672484946e-01 -8.084491683471e-03 -1.198459927713e-02 -7.210626507497e-03 "
         "8.081198471645e-03 -9.999413164504e-01 -5.403984729748e-02 9.999738645903e-01 4.859485810390e-04 "
         "-7.206933692422e-03 -2.921968648686e-01")
P0_00 = ("7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 0.000000000000e+00 0.000000000000e+00 "
         "7.188560000000e+02 1.852157000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 "
         "1.000000000000e+00 0.000000000000e+00")


def T_cam0_velo() -> np.ndarray:
    T = np.eye(4)
    T[:3, :] = np.array(TR_00.split(), dtype=np.float64).reshape(3, 4)
    return T


def smooth_trajectory(n: int = 200, t0: float = 0.0, rate_hz: float = 10.0) -> Trajectory:
    """T_world_lidar along an S-curve at ~1 m/s with gentle roll and pitch; the first pose is the identity."""
    t = np.arange(n) / rate_hz
    xyz = np.stack([t, 3.0 * np.sin(0.2 * t), 0.2 * np.sin(0.1 * t)], axis=1)
    rpy = np.stack([0.02 * np.sin(0.5 * t), 0.03 * np.sin(0.3 * t), 0.6 * np.cos(0.2 * t)], axis=1)
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    poses[:, :3, 3] = xyz
    poses = se3_inverse(poses[0]) @ poses
    return Trajectory(t0 + t, poses)


def write_times(path: Path, stamps) -> Path:
    """A KITTI times.txt (the dataset's '%e' format)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(f"{s:e}\n" for s in stamps))
    return path


def write_tum_rows(path: Path, traj: Trajectory) -> Path:
    q = quat_wxyz_from_matrix(traj.poses[:, :3, :3])
    rows = [f"{s:.6f} " + " ".join(repr(float(v)) for v in (*p[:3, 3], *q[i, [1, 2, 3, 0]]))
            for i, (s, p) in enumerate(zip(traj.stamps, traj.poses))]
    path.write_text("# timestamp x y z qx qy qz qw\n" + "\n".join(rows) + "\n")
    return path


def write_kitti_folder(folder: Path, T_world_lidar: Trajectory, calib: bool = True, times: bool = True) -> Path:
    """A KITTI odometry folder whose poses.txt holds the cam0 poses of ``T_world_lidar`` (first pose = I)."""
    folder.mkdir(parents=True, exist_ok=True)
    Tr = T_cam0_velo()
    cam0 = Tr @ T_world_lidar.poses @ se3_inverse(Tr)
    write_kitti_poses(folder / "poses.txt", Trajectory(T_world_lidar.stamps, cam0))
    if times:
        write_times(folder / "times.txt", T_world_lidar.stamps)
    if calib:
        (folder / "calib.txt").write_text("".join(f"P{i}: {P0_00}\n" for i in range(4)) + f"Tr: {TR_00}\n")
    return folder


def write_odom_bag(path: Path, version: int, topics: dict, extra_topic: bool = True) -> Path:
    """A ROS 1 (.bag) or ROS 2 bag with nav_msgs/Odometry on each of ``topics`` ({topic: Trajectory})."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if version == 1 else Stores.ROS2_HUMBLE)
    T = ts.types
    serialize = ts.serialize_ros1 if version == 1 else ts.serialize_cdr
    if version == 1:
        from rosbags.rosbag1 import Writer

        writer = Writer(path)
    else:
        from rosbags.rosbag2 import Writer

        writer = Writer(path, version=8)
    odom, V3, cov = "nav_msgs/msg/Odometry", T["geometry_msgs/msg/Vector3"], np.zeros(36)
    with writer as w:
        if extra_topic:
            c = w.add_connection("/note", "std_msgs/msg/String", typestore=ts)
            w.write(c, 1, serialize(T["std_msgs/msg/String"](data="hello"), "std_msgs/msg/String"))
        for topic, traj in topics.items():
            c = w.add_connection(topic, odom, typestore=ts)
            q = quat_wxyz_from_matrix(traj.poses[:, :3, :3])
            for i, (s, p) in enumerate(zip(traj.stamps, traj.poses)):
                sec, nsec = int(s), int(round((s - int(s)) * 1e9))
                stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
                kw = {"seq": i} if version == 1 else {}
                hdr = T["std_msgs/msg/Header"](stamp=stamp, frame_id="map", **kw)
                msg = T[odom](
                    header=hdr, child_frame_id="base",
                    pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=T["geometry_msgs/msg/Pose"](
                        position=T["geometry_msgs/msg/Point"](x=float(p[0, 3]), y=float(p[1, 3]), z=float(p[2, 3])),
                        orientation=T["geometry_msgs/msg/Quaternion"](x=float(q[i, 1]), y=float(q[i, 2]),
                                                                      z=float(q[i, 3]), w=float(q[i, 0]))),
                        covariance=cov),
                    twist=T["geometry_msgs/msg/TwistWithCovariance"](
                        twist=T["geometry_msgs/msg/Twist"](linear=V3(x=0.0, y=0.0, z=0.0),
                                                           angular=V3(x=0.0, y=0.0, z=0.0)), covariance=cov))
                w.write(c, sec * 10**9 + nsec + 1, serialize(msg, odom))
    return path
