"""ROS 1 / ROS 2 bags with ``sensor_msgs/PointCloud2`` or raw ``velodyne_msgs/VelodyneScan``
scans (via the pure-Python ``rosbags``).

Writing uses the Velodyne driver's point layout (``velodyne_pointcloud`` PointXYZIRT):
x 0, y 4, z 8, intensity 12 (FLOAT32), ring 16 (UINT16), time 18 (FLOAT32, s since the
header stamp), point_step 22, little endian, height 1. It is exactly the byte layout of
:data:`legosm.types.SCAN_DTYPE`. Points are in the lidar frame (``frame_id``); the true
pose T_world_lidar goes as ``nav_msgs/Odometry`` (frame ``world_frame``, child
``frame_id``). A ``std_msgs/String`` on ``/legosm/info`` carries the sensor geometry as
YAML so that a bag converts back into a sequence losslessly; ROS tools ignore it.

Reading decodes PointCloud2 by field *names and offsets*, so clouds from other drivers
work: fields ``x y z`` are required; ``intensity``, ``ring`` and ``time`` (seconds) or
``t`` (nanoseconds, Ouster) are used when present. Non-finite and all-zero points
(no-returns of organised clouds) are dropped. Intensities are passed through unscaled.

A ``velodyne_msgs/VelodyneScan`` topic (raw packets, ROS 1 or ROS 2) is decoded message by
message with velodyne-decoder (:mod:`legosm.io.velodyne_packets`): the scan stamp is the
``header.stamp`` and ``time`` counts from it (drivers that stamp a scan with its *last*
packet, such as older ROS 1 ``velodyne_driver``, thus give times in about [-0.1, 0] s).
velodyne_msgs is not in rosbags' typestores, so its two types are registered from their
``.msg`` definitions whenever a bag is opened.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from legosm.errors import ConfigError, FormatError, SequenceError, TrajectoryError
from legosm.io.atomic import atomic_path
from legosm.io.source import poses_at
from legosm.io.velodyne_packets import (
    VELODYNE_SCAN,
    new_scan_decoder,
    register_velodyne_types,
    scan_from_packets,
    sensor_for_model,
)
from legosm.sensors import SensorSpec, ring_from_elevation
from legosm.types import (
    SCAN_DTYPE,
    Trajectory,
    matrix_from_quat_wxyz,
    quat_wxyz_from_matrix,
    validate_scan,
)

__all__ = ["write_rosbag", "RosbagSource", "decode_pointcloud2", "is_rosbag", "bag_topics", "INFO_TOPIC",
           "ODOMETRY_TYPE", "open_reader", "odometry_arrays"]

INFO_TOPIC = "/legosm/info"
_INFO_FORMAT = "legosm-bag-info/1"
_PC2 = "sensor_msgs/msg/PointCloud2"
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
_STRING = "std_msgs/msg/String"
_ROS2_BAG_VERSION = 8  # metadata version of ROS 2 Jazzy and later

# sensor_msgs/PointField datatypes -> numpy type codes
_PF_TYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
_FLOAT32, _UINT16 = 7, 4
_VELODYNE_FIELDS = (("x", 0, _FLOAT32), ("y", 4, _FLOAT32), ("z", 8, _FLOAT32),
                    ("intensity", 12, _FLOAT32), ("ring", 16, _UINT16), ("time", 18, _FLOAT32))
_WIRE_DTYPE = SCAN_DTYPE.newbyteorder("<")
assert _WIRE_DTYPE.itemsize == 22 and [_WIRE_DTYPE.fields[n][1] for n, _, _ in _VELODYNE_FIELDS] == \
    [o for _, o, _ in _VELODYNE_FIELDS]


def is_rosbag(path) -> bool:
    """True for a ROS 1 ``.bag`` file or a ROS 2 bag folder (with ``metadata.yaml``)."""
    path = Path(path)
    return (path.is_file() and path.suffix == ".bag") or (path.is_dir() and (path / "metadata.yaml").is_file())


def _typestore(version: int):
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if version == 1 else Stores.ROS2_JAZZY)


def _split_stamp(stamp: float, what: str) -> tuple[int, int]:
    """(sec, nanosec) of a stamp in seconds, exact to the 9 printed decimals."""
    if not np.isfinite(stamp) or stamp < 0 or stamp >= 2**31:
        raise SequenceError(f"{what}: stamp {stamp!r} s cannot be stored as a ROS time (0 <= t < 2^31 s)")
    sec, frac = f"{stamp:.9f}".split(".")
    return int(sec), int(frac)


def write_rosbag(source, path, version: int = 2, points_topic: str = "/velodyne_points",
                 odom_topic: str = "/ground_truth", frame_id: str = "velodyne", world_frame: str = "map",
                 *, overwrite: bool = False) -> Path:
    """Write every scan of ``source`` (a ScanSource) as PointCloud2 into a ROS bag at ``path``.

    ``version=1``: a ROS 1 ``.bag`` file (path must end in ``.bag``); ``version=2``: a
    ROS 2 bag folder (sqlite3 storage, metadata version 8). The bag log time and
    ``header.stamp`` are the scan stamps. Ground truth, when the source has it, is
    written as Odometry on ``odom_topic`` (poses T_world_lidar at the scan stamps,
    interpolated if needed; at the scans' ``true_stamps`` when the source has them, a
    faulted sequence). The bag appears at ``path`` only once complete.
    """
    path = Path(path)
    if version not in (1, 2):
        raise ConfigError(f"rosbag version must be 1 or 2, got {version!r}")
    if version == 1 and path.suffix != ".bag":
        raise ConfigError(f"{path}: a ROS 1 bag file name must end in '.bag'")
    if path.exists() and not overwrite:
        raise SequenceError(f"{path}: already exists (pass overwrite=True to replace it)")
    if not path.parent.is_dir():
        raise SequenceError(f"{path.parent}: output parent folder does not exist")
    stamps = np.asarray(source.stamps, dtype=np.float64)
    if len(stamps) != len(source):
        raise SequenceError(f"{path}: source has {len(source)} scans but {len(stamps)} stamps")
    # A source whose recorded stamps are faulty (a faulted simulation) knows the true time of each scan: the
    # ground truth is written at those, so the odometry topic stays a trajectory.
    true = np.asarray(getattr(source, "true_stamps", stamps), dtype=np.float64)
    gt_poses = None
    if source.ground_truth is not None:
        gt_poses = source.true_poses() if hasattr(source, "true_poses") else poses_at(source.ground_truth, stamps,
                                                                                     str(path))
    ts = _typestore(version)
    T = ts.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    PointField, PointCloud2 = T["sensor_msgs/msg/PointField"], T[_PC2]
    fields = [PointField(name=n, offset=o, datatype=d, count=1) for n, o, d in _VELODYNE_FIELDS]
    serialize = ts.serialize_ros1 if version == 1 else ts.serialize_cdr

    def header(i: int, sec: int, nsec: int, frame: str):
        if version == 1:
            return Header(seq=i, stamp=Time(sec=sec, nanosec=nsec), frame_id=frame)
        return Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=frame)

    info = {"format": _INFO_FORMAT, "points_topic": points_topic, "frame_id": frame_id,
            "odom_topic": odom_topic if gt_poses is not None else None,
            "sensor": None if source.sensor is None else source.sensor.model_dump(mode="json")}
    src_info = getattr(source, "source", None)  # SequenceReader's free metadata, if any
    if isinstance(src_info, dict):
        info["source"] = src_info

    if version == 1:
        from rosbags.rosbag1 import Writer as Writer1

        def make_writer(p):
            return Writer1(p)
    else:
        from rosbags.rosbag2 import Writer as Writer2

        def make_writer(p):
            return Writer2(p, version=_ROS2_BAG_VERSION)

    def connect(w, topic, msgtype):
        return w.add_connection(topic, msgtype, typestore=ts)

    with atomic_path(path, overwrite=overwrite, nested=(version == 2)) as tmp:
        with make_writer(tmp) as w:
            c_info = connect(w, INFO_TOPIC, _STRING)
            c_pts = connect(w, points_topic, _PC2)
            c_odom = connect(w, odom_topic, ODOMETRY_TYPE) if gt_poses is not None else None
            t0 = _split_stamp(float(stamps[0]), str(path)) if len(stamps) else (0, 0)
            w.write(c_info, t0[0] * 10**9 + t0[1],
                    serialize(T[_STRING](data=yaml.safe_dump(info, sort_keys=False)), _STRING))
            written = 0
            for i, scan in zip(range(len(stamps)), source):  # iterate: one pass over bag sources
                sec, nsec = _split_stamp(float(stamps[i]), f"{path}: scan {i}")
                log_ns = sec * 10**9 + nsec
                scan = validate_scan(scan, source=f"{path}: scan {i}", allow_empty=True)
                data = np.ascontiguousarray(scan.astype(_WIRE_DTYPE, copy=False)).view(np.uint8)
                msg = PointCloud2(header=header(i, sec, nsec, frame_id), height=1, width=len(scan),
                                  fields=fields, is_bigendian=False, point_step=22, row_step=22 * len(scan),
                                  data=data, is_dense=True)
                w.write(c_pts, log_ns, serialize(msg, _PC2))
                if c_odom is not None:
                    tsec, tnsec = _split_stamp(float(true[i]), f"{path}: scan {i}")
                    w.write(c_odom, tsec * 10**9 + tnsec, serialize(_odometry(T, header(i, tsec, tnsec, world_frame),
                                                                              frame_id, gt_poses[i]), ODOMETRY_TYPE))
                written = i + 1
            if written != len(stamps):
                raise SequenceError(f"{path}: the source yielded {written} of its {len(stamps)} scans")
    return path


def _odometry(T, header, child_frame_id: str, pose: np.ndarray):
    q = quat_wxyz_from_matrix(pose[:3, :3])
    P = T["geometry_msgs/msg/Point"](x=float(pose[0, 3]), y=float(pose[1, 3]), z=float(pose[2, 3]))
    Q = T["geometry_msgs/msg/Quaternion"](x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0]))
    V3 = T["geometry_msgs/msg/Vector3"]
    return T[ODOMETRY_TYPE](
        header=header,
        child_frame_id=child_frame_id,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=T["geometry_msgs/msg/Pose"](position=P, orientation=Q),
                                                        covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=V3(x=0.0, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36)),
    )


def odometry_arrays(reader, connections) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(stamps (N,) s from the headers, positions (N, 3), quaternions (N, 4) wxyz as stored) of the
    ``nav_msgs/Odometry`` messages on ``connections`` of an open rosbags reader, in bag order."""
    stamps, xyz, q_wxyz = [], [], []
    for c, _, raw in reader.messages(connections):
        m = reader.deserialize(raw, c.msgtype)
        p, q = m.pose.pose.position, m.pose.pose.orientation
        stamps.append(_stamp_s(m.header.stamp))
        xyz.append((p.x, p.y, p.z))
        q_wxyz.append((q.w, q.x, q.y, q.z))
    return (np.array(stamps, dtype=np.float64), np.array(xyz, dtype=np.float64).reshape(-1, 3),
            np.array(q_wxyz, dtype=np.float64).reshape(-1, 4))


def _stamp_s(stamp) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def decode_pointcloud2(msg, elevations_deg=None, name: str = "PointCloud2") -> np.ndarray:
    """Scan from a deserialised ``sensor_msgs/PointCloud2``, located by field names and offsets.

    ``ring`` falls back to the nearest of ``elevations_deg`` (else 0) and ``time`` to 0.
    """
    fields = {f.name: f for f in msg.fields}
    missing = [n for n in ("x", "y", "z") if n not in fields]
    if missing:
        raise FormatError(f"{name}: cloud lacks field(s) {missing}; fields are {sorted(fields)}")
    step, width, height = int(msg.point_step), int(msg.width), int(msg.height)
    order = ">" if msg.is_bigendian else "<"
    wanted = [n for n in ("x", "y", "z", "intensity", "ring", "time", "t") if n in fields]
    formats, offsets = [], []
    for n in wanted:
        f = fields[n]
        if f.datatype not in _PF_TYPES:
            raise FormatError(f"{name}: field '{n}' has unknown PointField datatype {f.datatype}")
        base = np.dtype(order + _PF_TYPES[f.datatype])
        if f.offset + base.itemsize * max(f.count, 1) > step:
            raise FormatError(f"{name}: field '{n}' (offset {f.offset}) extends past point_step {step}")
        formats.append(base if f.count <= 1 else (base, (f.count,)))
        offsets.append(int(f.offset))
    dtype = np.dtype({"names": wanted, "formats": formats, "offsets": offsets, "itemsize": step})
    raw = np.frombuffer(memoryview(msg.data), dtype=np.uint8)
    row_bytes = width * step
    if height * width and (int(msg.row_step) < row_bytes or len(raw) < int(msg.row_step) * (height - 1) + row_bytes):
        raise FormatError(f"{name}: {len(raw)} data bytes do not hold {height}x{width} points of "
                          f"{step} bytes (row_step {msg.row_step})")
    if height * width == 0:
        pts = np.zeros(0, dtype=dtype)
    elif height == 1 or int(msg.row_step) == row_bytes:
        pts = np.frombuffer(raw, dtype=dtype, count=height * width)
    else:
        rows = np.lib.stride_tricks.as_strided(raw, shape=(height, row_bytes), strides=(int(msg.row_step), 1))
        pts = np.ascontiguousarray(rows).reshape(-1).view(dtype)  # drops the row padding

    def col(n):
        c = pts[n]
        return c[:, 0] if c.ndim > 1 else c

    x, y, z = (col(n).astype(np.float32) for n in ("x", "y", "z"))
    keep = np.isfinite(x) & np.isfinite(y) & np.isfinite(z) & ((x != 0) | (y != 0) | (z != 0))
    scan = np.zeros(int(keep.sum()), dtype=SCAN_DTYPE)
    scan["x"], scan["y"], scan["z"] = x[keep], y[keep], z[keep]
    if "intensity" in fields:
        scan["intensity"] = col("intensity")[keep]
    if "ring" in fields:
        ring = col("ring")[keep]
        if len(ring) and (ring.min() < 0 or ring.max() > np.iinfo(np.uint16).max):
            raise FormatError(f"{name}: field 'ring' outside 0..65535")
        scan["ring"] = ring
    elif elevations_deg is not None:
        scan["ring"] = ring_from_elevation(scan["x"], scan["y"], scan["z"], elevations_deg)
    if "time" in fields:
        scan["time"] = col("time")[keep]
    elif "t" in fields:
        scan["time"] = col("t")[keep].astype(np.float64) * 1e-9
    return validate_scan(scan, source=name, allow_empty=True)


def _raw_header_stamp(raw: bytes, is2: bool) -> float:
    """Header stamp (s) read from a serialised message without decoding the rest."""
    if is2:  # CDR: 4-byte encapsulation header, then int32 sec, uint32 nanosec
        order = "<" if raw[1] & 1 else ">"
        sec, nsec = np.frombuffer(raw, dtype=order + "i4", count=1, offset=4)[0], \
            np.frombuffer(raw, dtype=order + "u4", count=1, offset=8)[0]
    else:  # ROS 1: uint32 seq, uint32 sec, uint32 nsec
        sec, nsec = np.frombuffer(raw, dtype="<u4", count=2, offset=4)
    return float(sec) + float(nsec) * 1e-9


def open_reader(path: Path):
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    if not path.exists():
        raise SequenceError(f"{path}: no such ROS bag (a ROS 1 .bag file or a ROS 2 bag folder)")
    if path.is_file() and path.suffix != ".bag":
        raise FormatError(f"{path}: not a ROS bag (ROS 1 bags end in '.bag'; ROS 2 bags are folders)")
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise FormatError(f"{path}: not a ROS 2 bag folder (no metadata.yaml)")
    typestore = get_typestore(Stores.ROS1_NOETIC if path.suffix == ".bag" else Stores.LATEST)
    register_velodyne_types(typestore)  # used by bags without embedded message definitions
    reader = AnyReader([path], default_typestore=typestore)
    try:
        reader.open()
    except (AnyReaderError, OSError, ValueError, KeyError) as e:
        raise FormatError(f"{path}: cannot read ROS bag: {e}") from None
    return reader


def bag_topics(path) -> dict[str, tuple[str, int]]:
    """{topic: (message type, message count)} of a ROS 1 or ROS 2 bag."""
    reader = open_reader(Path(path))
    try:
        return {t: (i.msgtype, i.msgcount) for t, i in reader.topics.items()}
    finally:
        reader.close()


class RosbagSource:
    """A ROS 1 ``.bag`` or ROS 2 bag folder as a :class:`~legosm.io.source.ScanSource`.

    Scans come from the PointCloud2 or VelodyneScan (raw packets) messages on
    ``points_topic`` in bag order; stamps are their ``header.stamp`` (s). ``ground_truth``
    is read from Odometry messages on ``odom_topic`` (their pose taken as T_world_lidar);
    with ``odom_topic=None`` a bag written by :func:`write_rosbag` supplies its own
    ground-truth topic, other bags none. ``sensor`` overrides the geometry stored by
    :func:`write_rosbag` and gives rings to clouds without a ``ring`` field; for packets it
    defaults to the preset of the model the decoder detects (VLP-16, HDL-32E), else None.
    The bag stays open: call :meth:`close` or use ``with``. Iterating reads the bag once;
    ``source[i]`` seeks by log time (on ROS 1 bags this walks the index, so prefer
    iteration for whole passes).
    """

    def __init__(self, path, points_topic: str = "/velodyne_points", odom_topic: str | None = None,
                 sensor: SensorSpec | None = None):
        self.path = Path(path)
        self.points_topic = points_topic
        self._reader = open_reader(self.path)
        try:
            self._init(points_topic, odom_topic, sensor)
        except BaseException:
            self.close()
            raise

    def _topic_error(self, topic: str, what: str) -> SequenceError:
        listing = ", ".join(f"{t} ({i.msgtype}, {i.msgcount} msgs)" for t, i in sorted(self._reader.topics.items()))
        return SequenceError(f"{self.path}: no {what} topic {topic!r}; topics in the bag: {listing or 'none'}")

    def _connections(self, topic: str, msgtypes: tuple[str, ...], what: str):
        conns = [c for c in self._reader.connections if c.topic == topic]
        if not conns:
            raise self._topic_error(topic, what)
        types = sorted({c.msgtype for c in conns})
        if len(types) > 1 or types[0] not in msgtypes:
            raise FormatError(f"{self.path}: topic {topic!r} has type {' and '.join(types)}, "
                              f"expected {' or '.join(msgtypes)}")
        return conns

    def _init(self, points_topic, odom_topic, sensor) -> None:
        r = self._reader
        info = {}
        info_conns = [c for c in r.connections if c.topic == INFO_TOPIC and c.msgtype == _STRING]
        for c, _, raw in (r.messages(info_conns) if info_conns else ()):  # no filter would yield all
            try:
                doc = yaml.safe_load(r.deserialize(raw, c.msgtype).data)
            except yaml.YAMLError as e:
                raise FormatError(f"{self.path}: topic {INFO_TOPIC}: invalid YAML: {e}") from None
            if isinstance(doc, dict) and doc.get("format") == _INFO_FORMAT:
                info = doc
            break
        if sensor is None and info.get("sensor"):
            try:
                sensor = SensorSpec.model_validate(info["sensor"])
            except ValueError as e:
                raise FormatError(f"{self.path}: topic {INFO_TOPIC}: invalid sensor: {e}") from None
        self.source: dict = info.get("source") or {}

        self._conns = self._connections(points_topic, (_PC2, VELODYNE_SCAN), "points")
        self._msgtype = self._conns[0].msgtype
        self._decoder = new_scan_decoder() if self._msgtype == VELODYNE_SCAN else None
        index, stamps = [], []
        last_ns, k = None, 0
        for _, log_ns, raw in r.messages(self._conns):
            k = k + 1 if log_ns == last_ns else 0
            last_ns = log_ns
            index.append((log_ns, k))
            stamps.append(_raw_header_stamp(raw, r.is2))
        self._index = index
        self.stamps = np.array(stamps, dtype=np.float64)
        # Header stamps that repeat or go backwards (a clock fault) are kept: the SLAM's ingest orders them.
        if sensor is None and self._decoder is not None and len(self):
            self[0]  # the decoder detects the model from the packets
            sensor = sensor_for_model(self._decoder.model_id)
        self.sensor: SensorSpec | None = sensor

        if odom_topic is None and info.get("odom_topic") in r.topics:
            odom_topic = info["odom_topic"]
        self.odom_topic = odom_topic
        self.ground_truth: Trajectory | None = None
        if odom_topic is not None:
            t_odom, xyz, q_wxyz = odometry_arrays(r, self._connections(odom_topic, (ODOMETRY_TYPE,), "odometry"))
            poses = np.tile(np.eye(4), (len(t_odom), 1, 1))
            if len(t_odom):
                poses[:, :3, :3] = matrix_from_quat_wxyz(q_wxyz)
                poses[:, :3, 3] = xyz
            try:
                self.ground_truth = Trajectory(t_odom, poses)
            except TrajectoryError as e:
                raise TrajectoryError(f"{self.path}: topic {odom_topic!r}: {e}") from None

    def __len__(self) -> int:
        return len(self._index)

    def _decode(self, raw: bytes, i: int) -> np.ndarray:
        name = f"{self.path}: {self.points_topic} message {i}"
        msg = self._reader.deserialize(raw, self._msgtype)
        if self._decoder is not None:
            packets = ((_stamp_s(p.stamp), p.data) for p in msg.packets)
            return scan_from_packets(self._decoder, packets, self.stamps[i], name=name)[0]
        return decode_pointcloud2(msg, None if self.sensor is None else self.sensor.elevations_deg, name=name)

    def __getitem__(self, i: int) -> np.ndarray:
        """Scan ``i`` (lidar frame)."""
        i = int(i)
        if not -len(self) <= i < len(self):
            raise IndexError(f"scan index {i} out of range for {len(self)} scans in {self.path}")
        i %= len(self)
        log_ns, k = self._index[i]
        for j, (_, _, raw) in enumerate(self._reader.messages(self._conns, start=log_ns, stop=log_ns + 1)):
            if j == k:
                return self._decode(raw, i)
        raise FormatError(f"{self.path}: message {i} on {self.points_topic!r} vanished while reading")

    def __iter__(self):
        """Scans in order, reading the bag once."""
        for i, (_, _, raw) in enumerate(self._reader.messages(self._conns)):
            yield self._decode(raw, i)

    def close(self) -> None:
        """Close the bag file(s)."""
        reader, self._reader = getattr(self, "_reader", None), None
        if reader is not None:
            reader.close()

    def __enter__(self) -> "RosbagSource":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    def __repr__(self) -> str:
        return f"RosbagSource({str(self.path)!r}, points_topic={self.points_topic!r}, n_scans={len(self)})"
