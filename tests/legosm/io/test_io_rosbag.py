"""ROS 1 / ROS 2 bags: writing the Velodyne layout, reading it back, and foreign layouts."""
from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from legosm.errors import FormatError, SequenceError
from legosm.io.rosbag import RosbagSource, decode_pointcloud2, write_rosbag
from legosm.io.sequence import SequenceReader, write_sequence
from legosm.io.source import ScanSource
from legosm.types import SCAN_DTYPE, make_scan

_FIELDS = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("intensity", 12, 7), ("ring", 16, 4), ("time", 18, 7)]


@pytest.fixture(params=[1, 2], ids=["ros1", "ros2"])
def bag(request, make_sequence, tmp_path):
    """(bag path, version, SequenceReader of the sequence it was written from)."""
    path, *_ = make_sequence()
    seq = SequenceReader(path)
    out = tmp_path / ("out.bag" if request.param == 1 else "out_bag")
    assert write_rosbag(seq, out, version=request.param) == out
    return out, request.param, seq


def test_written_bag_read_with_rosbags(bag):
    out, version, seq = bag
    assert out.is_file() if version == 1 else (out / "metadata.yaml").is_file()
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]
    with AnyReader([out], default_typestore=get_typestore(Stores.LATEST)) as r:
        assert r.is2 == (version == 2)
        topics = {t: i.msgtype for t, i in r.topics.items()}
        assert topics["/velodyne_points"] == "sensor_msgs/msg/PointCloud2"
        assert topics["/ground_truth"] == "nav_msgs/msg/Odometry"
        clouds = [(c, t, r.deserialize(raw, c.msgtype)) for c, t, raw in
                  r.messages([c for c in r.connections if c.topic == "/velodyne_points"])]
        odoms = [r.deserialize(raw, c.msgtype) for c, _, raw in
                 r.messages([c for c in r.connections if c.topic == "/ground_truth"])]
    assert len(clouds) == len(seq) == len(odoms)
    for i, (_, log_ns, m) in enumerate(clouds):
        scan = seq[i]
        assert [(f.name, f.offset, f.datatype, f.count) for f in m.fields] == [(*f, 1) for f in _FIELDS]
        assert (m.height, m.width, m.point_step, m.row_step) == (1, len(scan), 22, 22 * len(scan))
        assert m.is_dense and not m.is_bigendian and m.header.frame_id == "velodyne"
        stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        assert abs(stamp - seq.stamps[i]) < 1e-9 and abs(log_ns * 1e-9 - seq.stamps[i]) < 1e-9
        dt = np.dtype({"names": [f[0] for f in _FIELDS], "formats": ["<f4"] * 4 + ["<u2", "<f4"],
                       "offsets": [f[1] for f in _FIELDS], "itemsize": 22})
        pts = np.frombuffer(m.data.tobytes(), dtype=dt)
        for name in SCAN_DTYPE.names:
            np.testing.assert_array_equal(pts[name], scan[name])
        o = odoms[i]
        assert o.header.frame_id == "map" and o.child_frame_id == "velodyne"
        p, q = o.pose.pose.position, o.pose.pose.orientation
        np.testing.assert_allclose([p.x, p.y, p.z], seq.ground_truth.poses[i][:3, 3], atol=1e-12)
        np.testing.assert_allclose([q.w, q.x, q.y, q.z], seq.ground_truth.orientations_quat_wxyz[i], atol=1e-12)


def test_rosbag_source_round_trip(bag, tmp_path):
    out, _, seq = bag
    with RosbagSource(out) as src:
        assert isinstance(src, ScanSource)
        assert len(src) == len(seq) and src.sensor == seq.sensor and src.source == seq.source
        np.testing.assert_allclose(src.stamps, seq.stamps, rtol=0, atol=1e-9)
        for i in (2, 0, 3, 1, -1):
            assert src[i].tobytes() == seq[i].tobytes()
        assert [s.tobytes() for s in src] == [s.tobytes() for s in seq]
        np.testing.assert_allclose(src.ground_truth.poses, seq.ground_truth.poses, atol=1e-12)
        back = SequenceReader(write_sequence(src, tmp_path / "back"))
    assert back.sensor == seq.sensor and [s.tobytes() for s in back] == [s.tobytes() for s in seq]
    with pytest.raises(SequenceError, match=r"no odometry topic '/nope'; topics in the bag: /ground_truth"):
        RosbagSource(out, odom_topic="/nope")
    with pytest.raises(SequenceError, match=r"no points topic '/lidar'; topics in the bag: .*/velodyne_points "
                                            r"\(sensor_msgs/msg/PointCloud2, 4 msgs\)"):
        RosbagSource(out, points_topic="/lidar")


def test_write_rosbag_is_atomic_and_checks(tmp_path, make_sequence):
    path, *_ = make_sequence()
    seq = SequenceReader(path)

    class Broken:
        stamps, sensor, ground_truth = seq.stamps, seq.sensor, seq.ground_truth

        def __len__(self):
            return len(seq)

        def __getitem__(self, i):
            if i == 2:
                raise RuntimeError("sensor unplugged")
            return seq[i]

    for version, name in ((1, "x.bag"), (2, "x_bag")):
        with pytest.raises(RuntimeError):
            write_rosbag(Broken(), tmp_path / name, version=version)
        assert not (tmp_path / name).exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["seq"]
    write_rosbag(seq, tmp_path / "y_bag")
    with pytest.raises(SequenceError, match="already exists"):
        write_rosbag(seq, tmp_path / "y_bag")
    write_rosbag(seq, tmp_path / "y_bag", overwrite=True)
    from legosm.errors import ConfigError
    with pytest.raises(ConfigError, match="must end in '.bag'"):
        write_rosbag(seq, tmp_path / "z.db", version=1)


def _cloud(fields, point_step, data, width, height=1, row_step=None, big=False):
    return SimpleNamespace(
        fields=[SimpleNamespace(name=n, offset=o, datatype=d, count=1) for n, o, d in fields],
        point_step=point_step, width=width, height=height, row_step=row_step or point_step * width,
        is_bigendian=big, data=np.frombuffer(data, np.uint8), header=None)


def test_decode_foreign_layout(rng):
    # Ouster-like: x y z pad intensity(f4) t(u4 ns) reflectivity(u2) ring(u8), point_step 32
    n = 50
    dt = np.dtype({"names": ["x", "y", "z", "intensity", "t", "reflectivity", "ring"],
                   "formats": ["<f4", "<f4", "<f4", "<f4", "<u4", "<u2", "u1"],
                   "offsets": [0, 4, 8, 16, 20, 24, 26], "itemsize": 32})
    a = np.zeros(n, dt)
    a["x"], a["y"], a["z"] = rng.normal(size=(3, n)) * 10
    a["intensity"], a["t"], a["ring"] = rng.random(n) * 255, rng.integers(0, 10**8, n), rng.integers(0, 64, n)
    a["x"][3] = np.nan  # no-return
    a["x"][7] = a["y"][7] = a["z"][7] = 0.0  # no-return as zeros
    fields = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("intensity", 16, 7), ("t", 20, 6),
              ("reflectivity", 24, 4), ("ring", 26, 2)]
    scan = decode_pointcloud2(_cloud(fields, 32, a.tobytes(), n))
    keep = np.ones(n, bool)
    keep[[3, 7]] = False
    assert scan.dtype == SCAN_DTYPE and len(scan) == n - 2
    np.testing.assert_array_equal(scan["x"], a["x"][keep])
    np.testing.assert_array_equal(scan["ring"], a["ring"][keep])
    np.testing.assert_allclose(scan["time"], a["t"][keep] * 1e-9, rtol=1e-6)
    np.testing.assert_array_equal(scan["intensity"], a["intensity"][keep])


def test_decode_xyz_only_organised_padded_big_endian(vlp16, rng):
    # 2 rows x 3 points, x y z big-endian float32 at offsets 0 4 8, point_step 16, 8 padding bytes per row
    el = np.deg2rad(np.array(vlp16.elevations_deg))
    rings = rng.integers(0, 16, 6)
    r, az = rng.uniform(2, 50, 6), rng.uniform(-np.pi, np.pi, 6)
    xyz = np.stack([r * np.cos(el[rings]) * np.cos(az), r * np.cos(el[rings]) * np.sin(az), r * np.sin(el[rings])], 1)
    rows = []
    for row in range(2):
        pts = np.zeros((3, 4), ">f4")
        pts[:, :3] = xyz[3 * row: 3 * row + 3]
        rows.append(pts.tobytes() + b"\xff" * 8)
    msg = _cloud([("x", 0, 7), ("y", 4, 7), ("z", 8, 7)], 16, b"".join(rows), 3, height=2, row_step=56, big=True)
    scan = decode_pointcloud2(msg, vlp16.elevations_deg)
    np.testing.assert_allclose(np.stack([scan["x"], scan["y"], scan["z"]], 1), xyz, rtol=1e-6)
    np.testing.assert_array_equal(scan["ring"], rings)
    assert np.all(scan["time"] == 0) and np.all(scan["intensity"] == 0)
    assert np.all(decode_pointcloud2(msg)["ring"] == 0)  # no sensor: ring 0
    with pytest.raises(FormatError, match=r"lacks field\(s\) \['z'\]"):
        decode_pointcloud2(_cloud([("x", 0, 7), ("y", 4, 7)], 8, b"", 0))
    with pytest.raises(FormatError, match="do not hold"):
        decode_pointcloud2(_cloud([("x", 0, 7), ("y", 4, 7), ("z", 8, 7)], 12, b"\0" * 20, 2))


def test_foreign_ros2_bag(tmp_path, rng):
    """A bag not written by legosm: other topic names, layout, no info topic, odometry named explicitly."""
    from rosbags.rosbag2 import Writer

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    fields = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("intensity", 16, 7), ("ring", 20, 4), ("time", 24, 7)]
    dt = np.dtype({"names": [f[0] for f in fields], "formats": ["<f4"] * 4 + ["<u2", "<f4"],
                   "offsets": [f[1] for f in fields], "itemsize": 28})
    clouds = []
    path = tmp_path / "foreign"
    with Writer(path, version=8) as w:
        c_pts = w.add_connection("/os_cloud", "sensor_msgs/msg/PointCloud2", typestore=ts)
        c_odom = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        for i in range(3):
            a = np.zeros(40, dt)
            for k in ("x", "y", "z", "intensity", "time"):
                a[k] = rng.random(40) + 0.5
            a["ring"] = rng.integers(0, 32, 40)
            clouds.append(a)
            stamp = T["builtin_interfaces/msg/Time"](sec=1700000000 + i, nanosec=5)
            hdr = T["std_msgs/msg/Header"](stamp=stamp, frame_id="os_sensor")
            msg = T["sensor_msgs/msg/PointCloud2"](
                header=hdr, height=1, width=40, is_bigendian=False, point_step=28, row_step=28 * 40,
                fields=[T["sensor_msgs/msg/PointField"](name=n, offset=o, datatype=d, count=1) for n, o, d in fields],
                data=np.frombuffer(a.tobytes(), np.uint8), is_dense=True)
            w.write(c_pts, (1700000000 + i) * 10**9 + 5, ts.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2"))
            V3, cov = T["geometry_msgs/msg/Vector3"], np.zeros(36)
            odom = T["nav_msgs/msg/Odometry"](
                header=hdr, child_frame_id="os_sensor",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=float(i), y=0.0, z=0.0),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)), covariance=cov),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=V3(x=0.0, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.0)),
                    covariance=cov))
            w.write(c_odom, (1700000000 + i) * 10**9 + 5, ts.serialize_cdr(odom, "nav_msgs/msg/Odometry"))

    with RosbagSource(path, points_topic="/os_cloud") as src:
        assert src.sensor is None and src.ground_truth is None and len(src) == 3
        np.testing.assert_allclose(src.stamps, 1700000000 + np.arange(3) + 5e-9, rtol=0, atol=1e-6)
        for i in range(3):
            for k in SCAN_DTYPE.names:
                np.testing.assert_array_equal(src[i][k], clouds[i][k])
    with RosbagSource(path, points_topic="/os_cloud", odom_topic="/odom") as src:
        np.testing.assert_allclose(src.ground_truth.positions_xyz[:, 0], [0, 1, 2])
    with pytest.raises(SequenceError, match="no odometry topic '/gt'.*/odom"):
        RosbagSource(path, points_topic="/os_cloud", odom_topic="/gt")
    with pytest.raises(FormatError, match="has type sensor_msgs/msg/PointCloud2, expected nav_msgs/msg/Odometry"):
        RosbagSource(path, points_topic="/os_cloud", odom_topic="/os_cloud")


def test_not_a_bag(tmp_path):
    with pytest.raises(SequenceError, match="no such ROS bag"):
        RosbagSource(tmp_path / "missing.bag")
    (tmp_path / "junk.bag").write_bytes(b"not a bag at all")
    with pytest.raises(FormatError, match="junk.bag: cannot read ROS bag"):
        RosbagSource(tmp_path / "junk.bag")
    (tmp_path / "d").mkdir()
    with pytest.raises(FormatError, match="no metadata.yaml"):
        RosbagSource(tmp_path / "d")


def test_empty_scan_in_bag(tmp_path, vlp16):
    class One:
        stamps, sensor, ground_truth = np.array([0.0, 0.1]), vlp16, None

        def __len__(self):
            return 2

        def __getitem__(self, i):
            return make_scan(np.zeros((0, 3))) if i == 0 else make_scan(np.ones((2, 3)))

    for version, name in ((1, "e.bag"), (2, "e_bag")):
        write_rosbag(One(), tmp_path / name, version=version)
        with RosbagSource(tmp_path / name) as src:
            assert [len(s) for s in src] == [0, 2] and src.ground_truth is None
    assert Path(tmp_path / "e_bag" / "e_bag.db3").is_file()
