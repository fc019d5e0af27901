"""Trajectory files of every supported kind, detected per file: what ``legosm eval`` reads.

* **TUM** file: 8 values a line, ``t x y z qx qy qz qw`` (:mod:`legosm.io.tum`).
* **KITTI poses** file: 12 values a line, the row-major top 3x4 of T_world_frame
  (:mod:`legosm.io.kitti`). It has no stamps of its own: they come from a ``times.txt``
  given explicitly, else from the ``times.txt`` next to the file, else from the official
  odometry layout (``ROOT/poses/NN.txt`` with ``ROOT/sequences/NN/times.txt``). Without
  any, the poses are unstamped (stamps 0, 1, 2, ...) and can only be matched by index.
* **KITTI odometry folder**: ``poses.txt`` (or the official ``../../poses/NN.txt`` of a
  ``sequences/NN`` folder), ``times.txt`` and optionally ``calib.txt``, whose ``Tr``
  turns the cam0 poses into T_world_lidar as :class:`~legosm.io.kitti.KittiSequence` does.
* **ROS bag**: a ROS 1 ``.bag`` file or a ROS 2 bag folder; the poses of one
  ``nav_msgs/Odometry`` topic (default: the only one in the bag), stamped by their headers.

Files are told apart by their content (8 or 12 numbers on the first pose line), folders
by their files, bags as :func:`legosm.io.rosbag.is_rosbag` does.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from pathlib import Path

import numpy as np

from legosm.errors import FormatError, SequenceError, TrajectoryError
from legosm.io.kitti import lidar_poses_from_cam0, read_kitti_poses, read_kitti_times, read_kitti_tr
from legosm.io.tum import _QUAT_NORM_TOL, read_tum
from legosm.types import Trajectory, matrix_from_quat_wxyz

__all__ = ["TrajectoryFormat", "TrajectoryKind", "TrajectoryFile", "detect_trajectory_kind", "read_trajectory"]

_TUM_LAYOUT = "TUM 't x y z qx qy qz qw'"
_KITTI_LAYOUT = "KITTI poses, the row-major top 3x4 of a pose"
_ROS2_STORAGE = (".db3", ".mcap")  # a ROS 2 bag's data file, given instead of its folder


class TrajectoryFormat(str, Enum):
    """The format asked for: detect it per file, or force TUM / KITTI (poses file or folder)."""

    AUTO = "auto"
    TUM = "tum"
    KITTI = "kitti"


class TrajectoryKind(str, Enum):
    """What a path was read as."""

    TUM = "tum"
    KITTI_POSES = "kitti-poses"
    KITTI_FOLDER = "kitti-folder"
    ROSBAG1 = "rosbag1"
    ROSBAG2 = "rosbag2"

    @property
    def label(self) -> str:
        """In words, with an article: 'a TUM file', 'a ROS 2 bag', ..."""
        return _LABELS[self]


_LABELS = {TrajectoryKind.TUM: "a TUM file", TrajectoryKind.KITTI_POSES: "a KITTI poses file",
           TrajectoryKind.KITTI_FOLDER: "a KITTI odometry folder", TrajectoryKind.ROSBAG1: "a ROS 1 bag",
           TrajectoryKind.ROSBAG2: "a ROS 2 bag"}


@dataclass(frozen=True)
class TrajectoryFile:
    """A trajectory read from ``path`` and how it was read.

    ``stamped`` is False only for KITTI poses without a times file: their stamps are the
    pose indices 0, 1, 2, ... and they can be matched by index only. ``description`` says
    in words what the path was read as (for the CLI's output).
    """

    path: Path
    trajectory: Trajectory
    kind: TrajectoryKind
    stamped: bool
    description: str


def _first_row_width(path: Path) -> int:
    """Number of values on the first pose line of a text file (comments and blank lines skipped)."""
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise FormatError(f"{path}: not a text file: expected a trajectory file ({_TUM_LAYOUT} or "
                          f"{_KITTI_LAYOUT} a line), a KITTI folder or a ROS bag") from None
    except OSError as e:
        raise FormatError(f"{path}: cannot read trajectory file: {e.strerror or e}") from None
    for lineno, line in enumerate(text.splitlines(), start=1):
        parts = line.split("#", 1)[0].replace(",", " ").split()
        if not parts:
            continue
        if len(parts) in (8, 12):
            return len(parts)
        raise FormatError(f"{path}:{lineno}: {len(parts)} values on the first pose line; expected 8 "
                          f"({_TUM_LAYOUT}) or 12 ({_KITTI_LAYOUT})")
    raise FormatError(f"{path}: no poses: expected one pose a line, 8 values ({_TUM_LAYOUT}) or 12 ({_KITTI_LAYOUT})")


def _bag_path(path: Path) -> Path | None:
    """The bag of ``path`` (a ``.bag`` file, a ROS 2 bag folder or its data file), or None."""
    if path.is_file() and path.suffix == ".bag":
        return path
    if path.is_dir() and (path / "metadata.yaml").is_file():
        return path
    if path.is_file() and path.suffix in _ROS2_STORAGE and (path.parent / "metadata.yaml").is_file():
        return path.parent
    return None


def _official_poses(folder: Path) -> Path:
    """``ROOT/poses/NN.txt`` of the KITTI odometry folder ``ROOT/sequences/NN``."""
    return folder.parent.parent / "poses" / f"{folder.name}.txt"


def detect_trajectory_kind(path) -> TrajectoryKind:
    """What :func:`read_trajectory` reads ``path`` as with ``kind="auto"``; raises if it is none of them."""
    path = Path(path)
    if not path.exists():
        raise FormatError(f"{path}: no such file or folder")
    bag = _bag_path(path)
    if bag is not None:
        return TrajectoryKind.ROSBAG1 if bag.is_file() else TrajectoryKind.ROSBAG2
    if path.is_dir():
        if (path / "poses.txt").is_file() or _official_poses(path).is_file():
            return TrajectoryKind.KITTI_FOLDER
        raise FormatError(f"{path}: a folder that is neither a KITTI odometry folder (poses.txt, times.txt, "
                          f"optional calib.txt) nor a ROS 2 bag (metadata.yaml)")
    return TrajectoryKind.TUM if _first_row_width(path) == 8 else TrajectoryKind.KITTI_POSES


def _times_next_to(poses: Path) -> Path | None:
    """The times file a KITTI poses file implies: ``times.txt`` beside it, or the official layout's."""
    beside = poses.parent / "times.txt"
    if beside.is_file():
        return beside
    official = poses.parent.parent / "sequences" / poses.stem / "times.txt"
    if poses.parent.name == "poses" and official.is_file():
        return official
    return None


def _nonempty(traj: Trajectory, path: Path) -> Trajectory:
    if not len(traj):
        raise FormatError(f"{path}: no poses")
    return traj


def _read_stamped_kitti(poses: Path, times: Path | None, implied: Path | None) -> tuple[Trajectory, bool, str]:
    """(trajectory, stamped, words) of the KITTI poses file ``poses`` with stamps from ``times``, else ``implied``."""
    traj = _nonempty(read_kitti_poses(poses), poses)
    source = times if times is not None else implied
    if source is None:
        return traj, False, "no stamps (matched by index)"
    stamps = read_kitti_times(source)
    if len(stamps) != len(traj):
        how = " (found next to it: pass the right times file explicitly)" if times is None else ""
        raise TrajectoryError(f"{poses}: {len(traj)} poses but {source} has {len(stamps)} stamps{how}; "
                              f"a KITTI times file needs one stamp per pose")
    return Trajectory(stamps, traj.poses), True, f"stamps from {source}"


def _read_kitti_poses_file(path: Path, times: Path | None) -> TrajectoryFile:
    traj, stamped, stamps = _read_stamped_kitti(path, times, _times_next_to(path))
    return TrajectoryFile(path, traj, TrajectoryKind.KITTI_POSES, stamped,
                          description=f"KITTI poses file (3x4 a line), {stamps}")


def _read_kitti_folder(folder: Path, times: Path | None) -> TrajectoryFile:
    poses = folder / "poses.txt"
    if not poses.is_file():
        poses = _official_poses(folder)
        if not poses.is_file():
            raise FormatError(f"{folder}: KITTI odometry folder without poses.txt (nor {poses})")
    implied = folder / "times.txt"
    traj, stamped, stamps = _read_stamped_kitti(poses, times, implied if implied.is_file() else None)
    calib = folder / "calib.txt"
    if calib.is_file():
        traj = lidar_poses_from_cam0(traj, read_kitti_tr(calib))
        frame = f"cam0 poses of {poses.name} turned into lidar poses with Tr of {calib.name}"
    else:
        frame = f"poses of {poses.name} taken as they are (no calib.txt)"
    where = "" if poses.parent == folder else f" ({poses})"
    return TrajectoryFile(folder, traj, TrajectoryKind.KITTI_FOLDER, stamped,
                          description=f"KITTI odometry folder{where}: {frame}, {stamps}")


def _read_bag(path: Path, bag: Path, topic: str | None) -> TrajectoryFile:
    from legosm.io.rosbag import ODOMETRY_TYPE, odometry_arrays, open_reader

    reader = open_reader(bag)
    try:
        topics = reader.topics
        odom = sorted(t for t, i in topics.items() if i.msgtype == ODOMETRY_TYPE)
        listing = ", ".join(f"{t} ({topics[t].msgcount} msgs)" for t in odom) or "none"
        if topic is None:
            if not odom:
                every = ", ".join(f"{t} ({i.msgtype})" for t, i in sorted(topics.items())) or "none"
                raise SequenceError(f"{bag}: no {ODOMETRY_TYPE} topic; topics in the bag: {every}")
            if len(odom) > 1:
                raise SequenceError(f"{bag}: {len(odom)} {ODOMETRY_TYPE} topics, name the one to read: {listing}")
            topic = odom[0]
        elif topic not in topics:
            raise SequenceError(f"{bag}: no topic {topic!r}; {ODOMETRY_TYPE} topics in the bag: {listing}")
        elif topics[topic].msgtype != ODOMETRY_TYPE:
            raise FormatError(f"{bag}: topic {topic!r} has type {topics[topic].msgtype}, expected {ODOMETRY_TYPE}; "
                              f"{ODOMETRY_TYPE} topics in the bag: {listing}")
        stamps, xyz, q_wxyz = odometry_arrays(reader, [c for c in reader.connections if c.topic == topic])
    finally:
        reader.close()
    if not len(stamps):
        raise SequenceError(f"{bag}: topic {topic!r} has no messages")
    norms = np.linalg.norm(q_wxyz, axis=1)
    bad = ~(np.abs(norms - 1.0) <= _QUAT_NORM_TOL)
    if bad.any():
        i = int(np.argmax(bad))
        raise FormatError(f"{bag}: topic {topic!r} message {i}: orientation quaternion has norm {norms[i]:.6g}, "
                          f"expected 1")
    poses = np.tile(np.eye(4), (len(stamps), 1, 1))
    poses[:, :3, :3] = matrix_from_quat_wxyz(q_wxyz / norms[:, None])
    poses[:, :3, 3] = xyz
    try:
        traj = Trajectory(stamps, poses)
    except TrajectoryError as e:
        raise TrajectoryError(f"{bag}: topic {topic!r} (header stamps): {e}") from None
    kind = TrajectoryKind.ROSBAG1 if bag.is_file() else TrajectoryKind.ROSBAG2
    what = "ROS 1 bag" if bag.is_file() else "ROS 2 bag" + (f" {bag}" if bag != path else "")
    return TrajectoryFile(bag, traj, kind, stamped=True,
                          description=f"{what}, {ODOMETRY_TYPE} on {topic} (header stamps)")


def read_trajectory(path, times=None, topic: str | None = None,
                    kind: TrajectoryFormat | str = TrajectoryFormat.AUTO) -> TrajectoryFile:
    """Read the trajectory at ``path``: a TUM or KITTI poses file, a KITTI odometry folder or a ROS bag.

    ``kind="auto"`` detects the kind of ``path`` (:func:`detect_trajectory_kind`); ``"tum"``
    reads it as a TUM file and ``"kitti"`` as KITTI poses (a file, or the folder's poses).
    ``times``: a KITTI ``times.txt`` (seconds, one per pose) for KITTI poses, overriding the
    one found next to them. ``topic``: the ``nav_msgs/Odometry`` topic of a bag (default: the
    only one). Poses are T_world_frame (T_world_lidar for a KITTI folder with ``calib.txt``).
    Raises :class:`~legosm.errors.FormatError` (and other LegosmErrors) naming the path.
    """
    path = Path(path)
    try:
        kind = TrajectoryFormat(kind)
    except ValueError:
        raise FormatError(f"{path}: unknown trajectory format {kind!r}; expected one of "
                          f"{[k.value for k in TrajectoryFormat]}") from None
    times = None if times is None else Path(times)
    if kind is TrajectoryFormat.TUM:
        found = TrajectoryKind.TUM
    elif kind is TrajectoryFormat.KITTI:
        found = TrajectoryKind.KITTI_FOLDER if path.is_dir() else TrajectoryKind.KITTI_POSES
    else:
        found = detect_trajectory_kind(path)
    if times is not None and found not in (TrajectoryKind.KITTI_POSES, TrajectoryKind.KITTI_FOLDER):
        raise FormatError(f"{path}: is {found.label}, which has its own stamps; a times file ({times}) "
                          f"applies only to KITTI poses")
    if topic is not None and found not in (TrajectoryKind.ROSBAG1, TrajectoryKind.ROSBAG2):
        raise FormatError(f"{path}: is {found.label}, not a ROS bag; an odometry topic ({topic!r}) "
                          f"applies only to bags")
    if found is TrajectoryKind.TUM:
        return TrajectoryFile(path, _nonempty(read_tum(path), path), found, stamped=True,
                              description="TUM file (t x y z qx qy qz qw)")
    if found is TrajectoryKind.KITTI_POSES:
        return _read_kitti_poses_file(path, times)
    if found is TrajectoryKind.KITTI_FOLDER:
        return _read_kitti_folder(path, times)
    return _read_bag(path, _bag_path(path), topic)
