"""File formats and scan sources: sequence folders, TUM, KITTI, ROS bags, Velodyne pcaps.

Submodules import lazily heavy dependencies (``rosbags``, ``velodyne_decoder``) only when used.
"""
from legosm.io.atomic import atomic_dir, atomic_path, atomic_write_bytes, atomic_write_text
from legosm.io.kitti import KittiSequence, read_kitti_poses, read_kitti_times, write_kitti_poses
from legosm.io.sequence import SequenceReader, SequenceWriter, write_sequence
from legosm.io.source import ScanSource
from legosm.io.tum import read_tum, write_tum
from legosm.sensors import ring_from_elevation

__all__ = [
    "atomic_dir", "atomic_path", "atomic_write_bytes", "atomic_write_text",
    "KittiSequence", "read_kitti_poses", "read_kitti_times", "write_kitti_poses",
    "SequenceReader", "SequenceWriter", "write_sequence",
    "ScanSource", "ring_from_elevation",
    "read_tum", "write_tum",
    "RosbagSource", "write_rosbag",
    "PcapSource", "is_pcap",
    "read_trajectory",
]


def __getattr__(name):  # lazy: rosbags / velodyne_decoder are imported only when used
    if name in ("RosbagSource", "write_rosbag"):
        from legosm.io import rosbag

        return getattr(rosbag, name)
    if name in ("PcapSource", "is_pcap"):
        from legosm.io import velodyne_packets

        return getattr(velodyne_packets, name)
    if name == "read_trajectory":
        from legosm.io.trajectory_file import read_trajectory

        return read_trajectory
    raise AttributeError(f"module 'legosm.io' has no attribute {name!r}")
