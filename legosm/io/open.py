"""Open any supported recording as a :class:`~legosm.io.source.ScanSource`, by looking at what the path is.

Kinds: ``sequence`` (a folder with ``sequence.yaml``, :mod:`legosm.io.sequence`), ``rosbag1`` (a ``.bag``
file) / ``rosbag2`` (a folder with ``metadata.yaml``) (:mod:`legosm.io.rosbag`), ``kitti`` (a folder with
``velodyne/`` and ``times.txt``, :mod:`legosm.io.kitti`), ``pcap`` (raw Velodyne packets,
:mod:`legosm.io.velodyne_packets`).
"""
from __future__ import annotations

from pathlib import Path

from legosm.errors import SequenceError
from legosm.sensors import SensorSpec, sensor_preset

__all__ = ["DEFAULT_POINTS_TOPIC", "SOURCE_KINDS", "source_kind", "open_source"]

DEFAULT_POINTS_TOPIC = "/velodyne_points"
SOURCE_KINDS = ("sequence", "rosbag1", "rosbag2", "kitti", "pcap")


def source_kind(path: str | Path) -> str:
    """The kind of recording at ``path`` (one of :data:`SOURCE_KINDS`); SequenceError when it is none."""
    path = Path(path)
    from legosm.io.rosbag import is_rosbag
    from legosm.io.sequence import is_sequence

    if is_sequence(path):
        return "sequence"
    if path.is_file() and path.suffix.lower() == ".pcap":  # legosm.io.velodyne_packets.is_pcap, without its import
        return "pcap"
    if is_rosbag(path):
        return "rosbag1" if path.is_file() else "rosbag2"
    if (path / "velodyne").is_dir() and (path / "times.txt").is_file():
        return "kitti"
    if not path.exists():
        raise SequenceError(f"{path}: no such file or folder")
    raise SequenceError(f"{path}: not a sequence folder (sequence.yaml), ROS bag (.bag file or folder with "
                      f"metadata.yaml), KITTI folder (velodyne/, times.txt) or Velodyne .pcap file")


def open_source(path: str | Path, sensor: SensorSpec | str | None = None, *, topic: str = DEFAULT_POINTS_TOPIC,
                odom_topic: str | None = None, nonfinite: str = "error", kind: str | None = None):
    """The recording at ``path`` as a ScanSource (scans in the LiDAR frame, REP-103, metres, seconds).

    ``sensor``: a :class:`SensorSpec`, a preset name (``"vlp16"``, ...), or None for the recording's own (else
    the reader's default). ``topic`` / ``odom_topic``: a bag's scan topic (PointCloud2 or VelodyneScan packets)
    and optional odometry topic. ``nonfinite="keep"`` lets NaN/inf points through (default: an error).
    Close bag and pcap sources with ``source.close()`` when done.
    """
    path = Path(path)
    kind = kind or source_kind(path)
    if isinstance(sensor, str):
        sensor = sensor_preset(sensor)
    if kind == "sequence":
        from legosm.io.sequence import SequenceReader

        return SequenceReader(path, nonfinite=nonfinite)
    if kind == "kitti":
        from legosm.io.kitti import KittiSequence

        kw = {"nonfinite": nonfinite} if sensor is None else {"sensor": sensor, "nonfinite": nonfinite}
        return KittiSequence(path, **kw)
    if kind == "pcap":
        from legosm.io.velodyne_packets import PcapSource

        return PcapSource(path, sensor=sensor)
    from legosm.io.rosbag import RosbagSource

    return RosbagSource(path, points_topic=topic, odom_topic=odom_topic, sensor=sensor)
